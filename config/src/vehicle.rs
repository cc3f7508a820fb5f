//! The vehicle description: typed, with the embedded default.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;
use crate::overlay::overlay;

/// The embedded default vehicle, as TOML. Every key is documented in it.
pub const DEFAULT_VEHICLE_TOML: &str = include_str!("default_vehicle.toml");

/// A complete T³-multirotor description. See `default_vehicle.toml` for every key's meaning and unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    /// Gravitational acceleration, m/s², along world +z (NED down).
    pub gravity: f64,
    /// Thrust generation part (upper, rotors).
    pub tgp: Body,
    /// Fuselage part (lower, landing gear, payload).
    pub fp: Body,
    /// Rotors (quad-X, PX4 numbering).
    pub rotors: Rotors,
    /// The universal joint's travel and hard stops.
    pub joint: Joint,
    /// Servo horn and tie-rod geometry (paper Fig. 3–4).
    pub linkage: Linkage,
    /// The two servos that drive the linkage.
    pub servos: Servos,
    /// Compliant contact points on the FP.
    pub landing_gear: LandingGear,
    /// Linear aerodynamic drag.
    pub aero: Aero,
    /// Battery pack and its power model.
    pub battery: Battery,
    /// Sensor models.
    pub sensors: Sensors,
}

/// One rigid part of the vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Body {
    /// Mass, kg.
    pub mass: f64,
    /// Principal moments of inertia about the COM in the body FRD axes, kg·m².
    pub inertia: [f64; 3],
    /// Distance from the COM to the joint centre along the body z axis, m
    /// (TGP: joint below its COM, `l_ut`; FP: joint above its COM, `l_uf`).
    pub joint_offset: f64,
}

/// Rotor set, quad-X.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rotors {
    /// TGP COM to rotor hub, m.
    pub arm: f64,
    /// `k_m`: yaw reaction torque per newton of thrust, m.
    pub yaw_moment_coeff: f64,
    /// Maximum thrust per rotor, N.
    pub max_thrust: f64,
    /// Minimum (idle) thrust per rotor, N.
    pub min_thrust: f64,
    /// First-order motor lag, s.
    pub time_constant: f64,
    /// Propeller radius, m (tip contact points; battery power model).
    pub prop_radius: f64,
}

/// The universal joint's travel and hard stops.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Joint {
    /// ± relative roll travel, degrees.
    pub roll_travel_deg: f64,
    /// ± relative pitch travel, degrees.
    pub pitch_travel_deg: f64,
    /// Hard-stop stiffness beyond the travel, N·m/rad.
    pub stop_stiffness: f64,
    /// Hard-stop damping beyond the travel, N·m·s/rad.
    pub stop_damping: f64,
}

/// Servo linkage geometry, identical for both axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Linkage {
    /// Horn length `h`, m.
    pub horn: f64,
    /// Tie-rod length `l`, m.
    pub tie_rod: f64,
    /// Distance `L` from the TGP COM to the attach point, m.
    pub attach_radius: f64,
}

/// What a servo's goal is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ServoMode {
    /// Goal shaft angle, held by the servo's own position loop.
    Position,
    /// Goal shaft torque (current control).
    Torque,
}

/// The two linkage servos (same model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Servos {
    /// Position or torque mode.
    pub mode: ServoMode,
    /// Stall torque at the shaft, N·m.
    pub stall_torque: f64,
    /// No-load speed at the shaft, rad/s.
    pub no_load_speed: f64,
    /// ± shaft travel, degrees.
    pub travel_deg: f64,
    /// Position-loop stiffness at the shaft, N·m/rad.
    pub position_gain: f64,
    /// Position-loop damping at the shaft, N·m·s/rad.
    pub damping: f64,
}

/// Landing gear and the contact model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandingGear {
    /// Contact points in the FP frame, from the FP COM, m.
    pub points: Vec<[f64; 3]>,
    /// Normal stiffness per point, N/m.
    pub stiffness: f64,
    /// Normal damping per point, N·s/m.
    pub damping: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Stick-spring stiffness of the friction model per point, N/m.
    pub tangential_stiffness: f64,
    /// Stick damping of the friction model per point, N·s/m.
    pub tangential_damping: f64,
}

/// Linear aerodynamic drag.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aero {
    /// TGP translational drag, N·s/m.
    pub drag_tgp: f64,
    /// FP translational drag, N·s/m.
    pub drag_fp: f64,
    /// Rotational drag on each body, N·m·s/rad.
    pub angular_drag: f64,
    /// Air density, kg/m³.
    pub air_density: f64,
}

/// Battery pack.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Battery {
    /// Series cells.
    pub cells: u32,
    /// Capacity, mAh.
    pub capacity_mah: f64,
    /// Cell voltage when full, V.
    pub cell_full_v: f64,
    /// Cell voltage when empty, V.
    pub cell_empty_v: f64,
    /// Pack internal resistance, Ω.
    pub internal_resistance: f64,
    /// Electrical to ideal induced power efficiency (0, 1].
    pub propulsive_efficiency: f64,
    /// Current of everything but the motors, A.
    pub avionics_current: f64,
}

/// All sensor models.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensors {
    /// IMU on the TGP.
    pub imu_tgp: Imu,
    /// IMU on the FP.
    pub imu_fp: Imu,
    /// GNSS receiver.
    pub gps: Gps,
    /// Barometer.
    pub baro: Baro,
    /// Magnetometer on the FP.
    pub mag: Mag,
    /// Servo position readback.
    pub servo_feedback: ServoFeedback,
    /// Battery voltage and current sensor.
    pub battery: BatterySensor,
}

/// Which GNSS a simulated vehicle flies with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GnssGrade {
    /// RTK: σ 0.02 m horizontal, 0.05 m vertical, 0.05 m/s, 10 Hz, 50 ms latency.
    Rtk,
    /// Plain: σ 0.5 m horizontal, 1 m vertical, 5 Hz, 100 ms latency.
    Standard,
}

impl Sensors {
    /// The simulator's sensor set (the scenarios', `t3d mission run`'s and the daemon's
    /// simulator preset): IMUs as PX4's SITL model at 1 kHz, RTK or plain GNSS, a barometer
    /// with drift, a magnetometer; each noise at least the preset's.
    pub fn simulated(&self, gnss: GnssGrade) -> Self {
        let mut s = self.clone();
        for imu in [&mut s.imu_tgp, &mut s.imu_fp] {
            imu.rate_hz = 1000.0;
            imu.gyro_noise_density = imu.gyro_noise_density.max(3.4e-4);
            imu.accel_noise_density = imu.accel_noise_density.max(4.0e-3);
            imu.gyro_bias_walk = imu.gyro_bias_walk.max(3e-5);
            imu.accel_bias_walk = imu.accel_bias_walk.max(3e-4);
            // A calibrated accelerometer: 0.02 m/s² (1σ) of turn-on bias remains. In a steady
            // hover with a level fuselage no filter can tell this bias from a tilt
            // (0.02 m/s² ≈ 0.12°).
            imu.accel_bias_initial = 0.02;
        }
        let g = &mut s.gps;
        match gnss {
            GnssGrade::Rtk => {
                g.horizontal_noise = 0.02;
                g.vertical_noise = 0.05;
                g.velocity_noise = 0.05;
                g.rate_hz = 10.0;
                g.latency = 0.05;
            }
            GnssGrade::Standard => {
                g.horizontal_noise = 0.5;
                g.vertical_noise = 1.0;
                g.velocity_noise = 0.1;
                g.rate_hz = 5.0;
                g.latency = 0.1;
            }
        }
        s.baro.noise = s.baro.noise.max(0.1);
        s.mag.noise = s.mag.noise.max(0.005);
        s
    }
}

/// An IMU (gyroscope and accelerometer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Imu {
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Mount point in the body frame from the body COM, m.
    pub position: [f64; 3],
    /// Gyro white noise density, rad/s/√Hz.
    pub gyro_noise_density: f64,
    /// Gyro bias random walk, rad/s²/√Hz.
    pub gyro_bias_walk: f64,
    /// Gyro turn-on bias, 1σ, rad/s.
    pub gyro_bias_initial: f64,
    /// Gyro range, rad/s.
    pub gyro_range: f64,
    /// Accelerometer white noise density, m/s²/√Hz.
    pub accel_noise_density: f64,
    /// Accelerometer bias random walk, m/s³/√Hz.
    pub accel_bias_walk: f64,
    /// Accelerometer turn-on bias, 1σ, m/s².
    pub accel_bias_initial: f64,
    /// Accelerometer range, m/s².
    pub accel_range: f64,
}

/// A GNSS receiver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gps {
    /// Fix rate, Hz.
    pub rate_hz: f64,
    /// Delivery latency, s.
    pub latency: f64,
    /// Antenna position in the FP frame from the FP COM, m.
    pub position: [f64; 3],
    /// Horizontal position noise, 1σ, m.
    pub horizontal_noise: f64,
    /// Vertical position noise, 1σ, m.
    pub vertical_noise: f64,
    /// Velocity noise per axis, 1σ, m/s.
    pub velocity_noise: f64,
}

/// A barometric altimeter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Baro {
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Altitude noise, 1σ, m.
    pub noise: f64,
    /// Altitude bias random walk, m/√s.
    pub bias_walk: f64,
}

/// A magnetometer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mag {
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Earth's field in NED, gauss.
    pub field_ned: [f64; 3],
    /// Noise per axis, 1σ, gauss.
    pub noise: f64,
}

/// Servo present-position readback.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoFeedback {
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Noise, 1σ, degrees.
    pub noise_deg: f64,
    /// One encoder count, degrees.
    pub resolution_deg: f64,
}

/// Battery voltage and current sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatterySensor {
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Voltage noise, 1σ, V.
    pub voltage_noise: f64,
    /// Current noise, 1σ, A.
    pub current_noise: f64,
}

impl Default for Vehicle {
    /// The embedded default vehicle (`default_vehicle.toml`).
    fn default() -> Self {
        // The embedded document is part of this crate and checked by its tests; failing to parse
        // it is a build defect, not a runtime condition.
        #[allow(clippy::expect_used)]
        Self::from_table(default_table(), Path::new("<embedded default>"), "")
            .expect("the embedded default vehicle is valid")
    }
}

fn default_table() -> toml::Table {
    #[allow(clippy::expect_used)]
    toml::from_str(DEFAULT_VEHICLE_TOML).expect("the embedded default vehicle is valid TOML")
}

impl Vehicle {
    /// This vehicle with the simulator's sensor set ([`Sensors::simulated`]).
    pub fn simulated(&self, gnss: GnssGrade) -> Self {
        Self {
            sensors: self.sensors.simulated(gnss),
            ..self.clone()
        }
    }

    /// Loads a vehicle file, overlaid on the default.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        Self::from_toml_str(&crate::error::read_file(path)?, path)
    }

    /// Parses TOML text overlaid on the default; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let origin = origin.as_ref();
        let user: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Syntax {
            file: origin.to_owned(),
            message: e.to_string().trim_end().to_owned(),
        })?;
        Self::from_user_table(user, origin, "")
    }

    /// A user's table overlaid on the default; `prefix` goes before every key named in an error
    /// (e.g. `vehicle.` when the table is a section of another file).
    pub fn from_user_table(
        user: toml::Table,
        origin: &Path,
        prefix: &str,
    ) -> Result<Self, ConfigError> {
        let mut table = default_table();
        overlay(&mut table, user);
        Self::from_table(table, origin, prefix)
    }

    fn from_table(table: toml::Table, origin: &Path, prefix: &str) -> Result<Self, ConfigError> {
        let value = toml::Value::Table(table);
        let vehicle: Vehicle = serde_path_to_error::deserialize(value).map_err(|e| {
            let key = e.path().to_string();
            ConfigError::Key {
                file: origin.to_owned(),
                key: if key == "." {
                    prefix.trim_end_matches('.').to_owned()
                } else {
                    format!("{prefix}{key}")
                },
                reason: strip_context(&e.into_inner().to_string()),
            }
        })?;
        vehicle
            .validate()
            .map_err(|(key, reason)| ConfigError::Key {
                file: origin.to_owned(),
                key: format!("{prefix}{key}"),
                reason,
            })?;
        Ok(vehicle)
    }

    /// Total mass `m_t + m_f`, kg.
    pub fn total_mass(&self) -> f64 {
        self.tgp.mass + self.fp.mass
    }

    /// Per-rotor thrust that holds the whole vehicle in hover, N.
    pub fn hover_thrust_per_rotor(&self) -> f64 {
        self.total_mass() * self.gravity / 4.0
    }

    /// The vehicle as a TOML document (every key).
    pub fn to_toml_string(&self) -> String {
        // Serialising plain structs of numbers, strings and arrays cannot fail.
        toml::to_string(self).unwrap_or_default()
    }
}

/// The TOML deserialiser appends "in `key`" lines; the key is already named by the error.
pub(crate) fn strip_context(message: &str) -> String {
    let lines: Vec<&str> = message
        .lines()
        .filter(|l| !l.trim_start().starts_with("in `"))
        .collect();
    lines.join(" ").trim().to_owned()
}
