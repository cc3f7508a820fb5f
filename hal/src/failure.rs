//! Failure injection (MAVLink's MAV_CMD_INJECT_FAILURE, PX4's `failure` command): what a ground
//! station asks to break, in MAVLink's terms, for [`crate::Hal::inject_failure`]. Only the
//! simulator breaks anything; a backend on real devices refuses.

/// What fails (MAVLink's FAILURE_UNIT).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailureUnit {
    /// The gyroscopes (an IMU as a whole here).
    Gyro,
    /// The accelerometers (an IMU as a whole here).
    Accel,
    /// The magnetometer.
    Mag,
    /// The barometer.
    Baro,
    /// The GNSS receiver.
    Gnss,
    /// The battery.
    Battery,
    /// A motor.
    Motor,
    /// The servos.
    Servo,
    /// The RC link.
    Rc,
    /// A unit this vehicle has not (optical flow, VIO, distance sensor, airspeed, avoidance,
    /// the MAVLink link): its MAVLink number.
    Other(u8),
}

/// How it fails (MAVLink's FAILURE_TYPE).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailureKind {
    /// No failure: the unit works again.
    Ok,
    /// Off: nothing from it (or it does nothing).
    Off,
    /// Its output freezes.
    Stuck,
    /// Garbage output.
    Garbage,
    /// Wrong output (plausible but false).
    Wrong,
    /// Slow output.
    Slow,
    /// Delayed output.
    Delayed,
    /// Now and then.
    Intermittent,
}

/// A failure to inject: the unit, how it fails, and which of its instances (1, 2, …; 0 for
/// all).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Failure {
    /// What fails.
    pub unit: FailureUnit,
    /// How.
    pub kind: FailureKind,
    /// Which instance (0: all).
    pub instance: u8,
}

/// Why a failure was not injected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FailureRefused {
    /// This backend breaks nothing (real devices).
    #[error("failure injection is only for the simulator")]
    NotSimulated,
    /// The simulator cannot break that unit that way.
    #[error("the simulator cannot inject that failure")]
    Unsupported,
}
