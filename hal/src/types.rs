//! Timestamped sample and command types. Units are SI; frames are in the field names (`_frd`:
//! the body frame of the part that carries the sensor; `_ned`: local north-east-down).

use nalgebra::Vector3;

use crate::geo::GeoPoint;

/// A monotonic time since the HAL started, in whole microseconds (exact, no drift).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Timestamp(pub u64);

impl Timestamp {
    /// From microseconds.
    pub const fn from_micros(us: u64) -> Self {
        Self(us)
    }
    /// From seconds (rounded to the microsecond; negative and non-finite give 0).
    pub fn from_secs_f64(s: f64) -> Self {
        if s.is_finite() && s > 0.0 {
            Self((s * 1e6).round() as u64)
        } else {
            Self(0)
        }
    }
    /// Microseconds.
    pub const fn as_micros(self) -> u64 {
        self.0
    }
    /// Seconds.
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-6
    }
    /// Seconds from `earlier` to `self` (negative if `earlier` is later).
    pub fn secs_since(self, earlier: Timestamp) -> f64 {
        (self.0 as f64 - earlier.0 as f64) * 1e-6
    }
}

/// Which rigid part carries a sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Part {
    /// Thrust generation part.
    Tgp,
    /// Fuselage part.
    Fp,
}

/// One IMU reading (or the mean of the readings within one tick).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Time of validity.
    pub t: Timestamp,
    /// Angular rate, rad/s, body FRD.
    pub gyro_frd: Vector3<f64>,
    /// Specific force, m/s², body FRD.
    pub accel_frd: Vector3<f64>,
    /// How many raw samples were averaged into this one.
    pub count: u32,
}

/// Kind of GNSS fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FixType {
    /// No fix.
    None,
    /// 2-D fix.
    Fix2d,
    /// 3-D fix.
    Fix3d,
    /// RTK float.
    RtkFloat,
    /// RTK fixed.
    RtkFixed,
}

/// One GNSS solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GnssSample {
    /// Time of validity (the measurement epoch; it arrives later by the receiver's latency).
    pub t: Timestamp,
    /// Position (WGS-84, altitude above mean sea level).
    pub position: GeoPoint,
    /// Velocity, m/s, NED.
    pub velocity_ned: Vector3<f64>,
    /// Horizontal accuracy, 1σ, m.
    pub h_acc: f64,
    /// Vertical accuracy, 1σ, m.
    pub v_acc: f64,
    /// Speed accuracy, 1σ, m/s.
    pub s_acc: f64,
    /// Fix kind.
    pub fix: FixType,
    /// Satellites used.
    pub satellites: u8,
}

/// One barometer reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaroSample {
    /// Time of validity.
    pub t: Timestamp,
    /// Static pressure, Pa.
    pub pressure_pa: f64,
    /// Pressure altitude (ISA), m above mean sea level.
    pub altitude_m: f64,
    /// Temperature, °C.
    pub temperature_c: f64,
}

/// One magnetometer reading, FP FRD frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagSample {
    /// Time of validity.
    pub t: Timestamp,
    /// Field, gauss.
    pub field_frd: Vector3<f64>,
}

/// The servos' present positions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoFeedback {
    /// Time of validity.
    pub t: Timestamp,
    /// Shaft angles, rad: `[roll servo, pitch servo]`.
    pub shaft_angle: [f64; 2],
}

/// One battery reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatterySample {
    /// Time of validity.
    pub t: Timestamp,
    /// Terminal voltage, V.
    pub voltage: f64,
    /// Current, A.
    pub current: f64,
}

/// One RC frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RcInput {
    /// Time of reception.
    pub t: Timestamp,
    /// Channels, µs (1000–2000), `count` of them valid.
    pub channels: [u16; 16],
    /// Valid channels.
    pub count: u8,
    /// Link quality, 0–100 %.
    pub link_quality: u8,
    /// The receiver reports failsafe.
    pub failsafe: bool,
}

/// What a tick delivers: `now`, and each sensor's newest sample since the previous tick (IMU
/// samples averaged over the tick).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tick {
    /// The tick's time.
    pub now: Timestamp,
    /// TGP IMU.
    pub imu_tgp: Option<ImuSample>,
    /// FP IMU.
    pub imu_fp: Option<ImuSample>,
    /// GNSS.
    pub gnss: Option<GnssSample>,
    /// Barometer.
    pub baro: Option<BaroSample>,
    /// Magnetometer (FP).
    pub mag: Option<MagSample>,
    /// Servo feedback.
    pub servo: Option<ServoFeedback>,
    /// Battery.
    pub battery: Option<BatterySample>,
    /// RC.
    pub rc: Option<RcInput>,
}

/// The servos' command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ServoOutput {
    /// Torque off.
    #[default]
    Off,
    /// Goal shaft angles, rad: `[roll servo, pitch servo]`.
    Angle([f64; 2]),
    /// Goal shaft torques, N·m: `[roll servo, pitch servo]`.
    Torque([f64; 2]),
}

/// What the actuators are told.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ActuatorCommand {
    /// Disarmed: motors stopped; servos at their neutral position (joint centred).
    #[default]
    Disarmed,
    /// Armed.
    Armed {
        /// Motor commands, normalised thrust 0–1 (PX4 numbering); the backend maps them to its
        /// ESC range. Out-of-range and non-finite values are clamped to 0–1 (NaN → 0).
        motors: [f64; 4],
        /// Servo command.
        servos: ServoOutput,
    },
}

impl ActuatorCommand {
    /// The motor commands clamped to 0–1 (0 when disarmed).
    pub fn motors(&self) -> [f64; 4] {
        match self {
            ActuatorCommand::Disarmed => [0.0; 4],
            ActuatorCommand::Armed { motors, .. } => motors.map(|m| {
                if m.is_finite() {
                    m.clamp(0.0, 1.0)
                } else {
                    0.0
                }
            }),
        }
    }
}
