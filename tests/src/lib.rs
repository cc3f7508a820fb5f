//! `t3-tests`: end-to-end tests of the T³ flight stack with the real ground-station clients.
//!
//! The tests in `tests/` build a Python venv in `target/py-venv` from `python/requirements.txt`
//! (pinned pymavlink and MAVSDK-Python) and drive `t3d`, started in-process on free loopback
//! ports, with the scripts in `python/`: MAVSDK's flight (`mavsdk.rs`), the reference example
//! (`mavsdk_example.rs`), a `.plan` through MissionRaw (`mavsdk_plan.rs`), QGroundControl's
//! connection and fly view (`qgc.rs`), two ground stations (`pymavlink.rs`), hostile input
//! (`bad_input.rs`).
