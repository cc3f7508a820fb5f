//! `t3-tests`: end-to-end tests of the T³ flight stack (not filled yet).
//!
//! It will hold lockstep flights, scripted missions and ground-station interoperability tests
//! driven by the real MAVSDK-Python and pymavlink clients from a pinned venv.
