//! `t3-core`, the flight core: synchronous, deterministic, no allocation per tick, no I/O (it
//! depends on the configuration, the HAL's sample and command types and geodesy, and the
//! simulator's linkage and math; never on tokio or mavlink). Estimation from sensors
//! only, the outer loop, the two attitude loops (TGP and FP), force estimation, allocation and the
//! mixer; [`FlightCore::update`] runs them in that order once per HAL tick.

pub mod allocation;
pub mod attitude_control;
pub mod attitude_estimator;
pub mod ekf;
pub mod flight_core;
pub mod land_detector;
pub mod position_control;

pub use flight_core::{CoreStatus, Estimate, FlightCore, FuselageMode, JointTracking, ServoMode};
