/work/main/target/debug/deps/t3_config-5ad6edba439aacd3.d: config/src/lib.rs config/src/error.rs config/src/overlay.rs config/src/validate.rs config/src/vehicle.rs config/src/default_vehicle.toml

/work/main/target/debug/deps/t3_config-5ad6edba439aacd3: config/src/lib.rs config/src/error.rs config/src/overlay.rs config/src/validate.rs config/src/vehicle.rs config/src/default_vehicle.toml

config/src/lib.rs:
config/src/error.rs:
config/src/overlay.rs:
config/src/validate.rs:
config/src/vehicle.rs:
config/src/default_vehicle.toml:
