//! `t3-tests`: end-to-end tests of the T³ flight stack with the real ground-station clients.
//!
//! The tests in `tests/` build a Python venv in `target/py-venv` from `python/requirements.txt`
//! (pinned pymavlink; MAVSDK-Python comes with its issue) and drive `t3d`, started in-process on
//! free loopback ports, with the scripts in `python/`.
