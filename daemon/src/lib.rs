//! `t3-daemon`: the flight core of the T³ flight stack and (later) the `t3d` MAVLink daemon.
//!
//! Module map:
//! - [`core`]: the flight core — attitude estimation per IMU, the position/velocity Kalman
//!   filter, the outer loop, the two attitude loops (TGP and FP), force estimation (eq. 18–19),
//!   allocation (eq. 20–21), the quad-X mixer, and [`core::FlightCore`], which runs them once per
//!   HAL tick;
//! - [`scenario`]: closed-loop flights in lockstep on the simulator HAL with metrics from truth
//!   (`t3d scenario NAME`).
//!
//! Still to come (later issues): the commander (arming, checks, modes, failsafes), the MAVLink
//! links, router, streams and handlers, and logging.

pub mod commander;
pub mod core;
pub mod daemon;
pub mod link;
pub mod mission_run;
pub mod params;
pub mod report;
pub mod runtime;
pub mod scenario;
