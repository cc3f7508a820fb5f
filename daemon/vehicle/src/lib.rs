//! `t3-vehicle`: the T³ vehicle's flight software above the flight core, sans-IO (no tokio, no
//! mavlink; a tick in, actuator commands and a [`status::Snapshot`] out).
//!
//! - [`commander`]: arming, the flight modes and their navigation, missions, the geofence;
//! - [`failsafe`]: the failsafe monitor (detectors, PX4-like escalation, its parameters);
//! - [`preflight`]: the pre-arm checks, one per file;
//! - [`params`]: the parameter table (PX4's names where PX4 has the parameter, `T3_*` else);
//! - [`flight_loop`]: [`flight_loop::FlightLoop`] and its `step`, the one tick order around a
//!   [`t3_core::FlightCore`], driven by the daemon's flight thread, the lockstep runners and the
//!   tests alike, each with its I/O as [`flight_loop::TickEdges`];
//! - [`status`]: the state the flight loop publishes.

pub mod commander;
pub mod failsafe;
pub mod flight_loop;
pub mod params;
pub mod preflight;
pub mod status;
