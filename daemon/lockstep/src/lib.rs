//! `t3-lockstep`: the T³ flight software flown in lockstep with the simulator (no tokio, no
//! mavlink: the simulator's clock paces everything, faster than real time and deterministic).
//!
//! - [`scenario`]: the paper's manoeuvres (`t3d scenario NAME`) and the scenario vehicle preset;
//! - [`mission_run`]: `t3d mission run`, plans flown through
//!   [`t3_vehicle::flight_loop::FlightLoop`] and judged on the simulator's truth, with faults;
//! - [`batch`]: `t3d mission run` over many plans (rayon), their text, JSON and JUnit;
//! - [`report`]: their CSV, plots and reports;
//! - [`edges`]: the lockstep edges of a tick (simulator, script, flight log) for
//!   [`t3_vehicle::flight_loop::FlightLoop::step`].

pub mod batch;
pub mod campaign;
pub mod edges;
pub mod mission_run;
pub mod report;
pub mod scenario;
