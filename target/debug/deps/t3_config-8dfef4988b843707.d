/work/main/target/debug/deps/t3_config-8dfef4988b843707.d: config/src/lib.rs config/src/error.rs config/src/overlay.rs config/src/validate.rs config/src/vehicle.rs config/src/default_vehicle.toml

/work/main/target/debug/deps/libt3_config-8dfef4988b843707.rlib: config/src/lib.rs config/src/error.rs config/src/overlay.rs config/src/validate.rs config/src/vehicle.rs config/src/default_vehicle.toml

/work/main/target/debug/deps/libt3_config-8dfef4988b843707.rmeta: config/src/lib.rs config/src/error.rs config/src/overlay.rs config/src/validate.rs config/src/vehicle.rs config/src/default_vehicle.toml

config/src/lib.rs:
config/src/error.rs:
config/src/overlay.rs:
config/src/validate.rs:
config/src/vehicle.rs:
config/src/default_vehicle.toml:
