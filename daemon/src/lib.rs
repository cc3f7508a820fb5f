//! `t3-daemon`: the flight core and the `t3d` MAVLink daemon (not filled yet).
//!
//! Its library will hold the flight core (estimator, outer loop, the TGP and FP attitude loops,
//! force estimation, allocation, mixer), the commander (arming, checks, modes, failsafes), the
//! MAVLink links, router, streams and handlers, and logging; its binary is `t3d`.
