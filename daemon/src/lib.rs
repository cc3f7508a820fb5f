//! `t3-daemon`: the T³ flight stack — the flight core, the commander, the flight thread, the
//! MAVLink links — and the `t3d` binary.
//!
//! Module map:
//! - [`core`]: the flight core — attitude estimation per IMU, the position/velocity Kalman
//!   filter, the outer loop, the two attitude loops (TGP and FP), force estimation (eq. 18–19),
//!   allocation (eq. 20–21), the quad-X mixer, and [`core::FlightCore`], which runs them once per
//!   HAL tick;
//! - [`commander`]: arming, the ten PX4 modes and their navigation, missions, the geofence;
//! - [`runtime`]: [`runtime::FlightLoop`] (one tick of the flight software) and the flight
//!   thread behind a bounded request queue;
//! - [`link`]: MAVLink over UDP, TCP and serial — commands, parameters, missions, offboard, the
//!   fuselage as a gimbal, routing, telemetry streams;
//! - [`daemon`]: starting it all from a [`daemon::DaemonConfig`] (`t3d --config`);
//! - [`mission_run`]: `t3d mission run`, plans flown in lockstep and graded on truth;
//! - [`scenario`] and [`report`]: the paper's manoeuvres as scenarios (`t3d scenario NAME`),
//!   their CSV and plots, and the mission reports.
//!
//! Still to come (later issues): the serial HAL backend, flight logs and persistent parameters,
//! the failsafes and signing.

pub mod commander;
pub mod core;
pub mod daemon;
pub mod failsafe;
pub mod flight_log;
pub mod fuzzing;
pub mod hardware;
pub mod link;
pub mod mission_run;
pub mod params;
pub mod persist;
pub mod preflight;
pub mod replay;
pub mod report;
pub mod runtime;
pub mod scenario;
pub mod ulog;
