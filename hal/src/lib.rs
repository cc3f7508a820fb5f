//! `t3-hal`: the hardware abstraction layer of the T³ flight stack (not filled yet).
//!
//! It will hold the timestamped sample types (IMU of each part, GPS, baro, mag, servo feedback,
//! battery, RC) and actuator commands, narrow device traits (IMU, GNSS, servo bus, motor output,
//! battery, RC) gathered in one aggregate with a null device for absent hardware, and the clock:
//! `wait_tick()` waits for the next IMU sample on hardware and steps the physics in simulation.
//! Backends: `sim` (wraps `t3-sim` in lockstep) and `serial` (device drivers over serial ports).
