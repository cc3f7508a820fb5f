//! `t3-daemon`: the T³ flight stack — the flight core, the commander, the flight thread, the
//! MAVLink links — and the `t3d` binary.
//!
//! Module map. Re-exported from the sans-IO crates under `daemon/` (neither uses tokio or
//! mavlink), so `t3_daemon::…` paths stay whichever crate holds the code:
//! - [`core`] (`t3-core`, `daemon/core`): attitude estimation per IMU, the position/velocity
//!   Kalman filter, the outer loop, the two attitude loops (TGP and FP), force estimation
//!   (eq. 18–19), allocation (eq. 20–21), the quad-X mixer, and [`core::FlightCore`], which runs
//!   them once per HAL tick;
//! - from `t3-vehicle` (`daemon/vehicle`): [`commander`] (arming, the PX4 modes and their
//!   navigation, missions, the geofence), [`failsafe`] (the monitor), [`preflight`] (the pre-arm
//!   checks), [`params`] (the parameter table), [`flight_loop`] ([`flight_loop::FlightLoop::step`],
//!   the one tick order of the flight software) and [`status`] (the state it publishes,
//!   [`status::Snapshot`]);
//! - from `t3-log` (`daemon/log`): [`flight_log`], [`ulog`] and [`replay`], the flight logs;
//! - from `t3-lockstep` (`daemon/lockstep`): [`mission_run`] (`t3d mission run`), [`batch`] (many
//!   plans, JUnit), [`scenario`] (the paper's manoeuvres) and [`report`] (their CSV, plots and
//!   reports).
//!
//! This crate's own, the I/O edge:
//! - [`runtime`]: the flight thread behind a bounded request queue (its `TickEdges`);
//! - [`link`]: MAVLink over UDP, TCP and serial — commands, parameters, missions, offboard, the
//!   fuselage as a gimbal, routing, telemetry streams;
//! - [`daemon`]: starting it all from a [`daemon::DaemonConfig`] (`t3d --config`);
//! - [`persist`]: parameters and state on disk; [`hardware`]: the bench commands;
//! - [`fuzzing`]: the fuzz targets' entry points.

pub use t3_core as core;
pub use t3_lockstep::{batch, campaign, mission_run, report, scenario};
pub use t3_log::{flight_log, replay, ulog};
pub use t3_vehicle::{commander, failsafe, flight_loop, params, preflight, status};

pub mod daemon;
pub mod fuzzing;
pub mod hardware;
pub mod link;
pub mod persist;
pub mod runtime;
