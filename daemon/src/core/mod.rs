//! The flight core: synchronous, deterministic, no allocation per tick. Estimation from sensors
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
