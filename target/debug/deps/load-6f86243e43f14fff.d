/work/main/target/debug/deps/load-6f86243e43f14fff.d: config/tests/load.rs

/work/main/target/debug/deps/load-6f86243e43f14fff: config/tests/load.rs

config/tests/load.rs:
