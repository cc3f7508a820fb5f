//! `t3-daemon`: the T³ flight stack — the flight core, the commander, the flight thread, the
//! MAVLink links — and the `t3d` binary.
//!
//! Module map:
//! - [`core`]: the flight core, the crate `t3-core` (`daemon/core`, no tokio, no mavlink) —
//!   attitude estimation per IMU, the position/velocity Kalman filter, the outer loop, the two
//!   attitude loops (TGP and FP), force estimation (eq. 18–19), allocation (eq. 20–21), the
//!   quad-X mixer, and [`core::FlightCore`], which runs them once per HAL tick;
//! - [`commander`]: arming, the ten PX4 modes and their navigation, missions, the geofence;
//! - [`flight_loop`]: [`flight_loop::FlightLoop`] (one tick of the flight software) and
//!   [`status`], the state it publishes ([`status::Snapshot`]);
//! - [`runtime`]: the flight thread behind a bounded request queue;
//! - [`link`]: MAVLink over UDP, TCP and serial — commands, parameters, missions, offboard, the
//!   fuselage as a gimbal, routing, telemetry streams;
//! - [`daemon`]: starting it all from a [`daemon::DaemonConfig`] (`t3d --config`);
//! - [`mission_run`]: `t3d mission run`, plans flown in lockstep and graded on truth;
//! - [`scenario`] and [`report`]: the paper's manoeuvres as scenarios (`t3d scenario NAME`),
//!   their CSV and plots, and the mission reports.
//!
//! Issue 14 splits the rest along the same lines (`t3-vehicle`, `t3-log`, `t3-lockstep` under
//! `daemon/`); `t3-core` is the first of them.

pub mod commander;
/// The flight core, its own crate ([`t3_core`]): re-exported so `t3_daemon::core::…` paths stay.
pub use t3_core as core;
pub mod daemon;
pub mod failsafe;
pub mod flight_log;
pub mod flight_loop;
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
pub mod status;
pub mod ulog;
