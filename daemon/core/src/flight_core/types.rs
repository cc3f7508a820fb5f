//! What the flight core takes and gives besides samples and commands: the fuselage and servo
//! modes, the estimate, the status of a tick, the joint's tracking.

use nalgebra::{UnitQuaternion, Vector2};
use t3_hal::types::Timestamp;

use t3_hal::types::ServoOutput;

use super::{Allocation, ForceEstimate, MixerOutput, V3};

/// What the fuselage does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FuselageMode {
    /// Level: zero roll and pitch whatever the TGP does (the default; paper Fig. 7–10).
    Level,
    /// Hold a posture within the joint travel: roll and pitch, rad.
    Hold {
        /// Roll, rad.
        roll: f64,
        /// Pitch, rad.
        pitch: f64,
    },
    /// Servos lock the joint at zero: a conventional quadrotor (paper Fig. 9, top).
    Follow,
}

/// Margin a fuselage posture keeps from the joint's hard stops, rad (2°).
pub const POSTURE_MARGIN: f64 = 2.0 * std::f64::consts::PI / 180.0;

impl FuselageMode {
    /// The range a posture may use: the joint `travel` (roll, pitch, rad) less the margin.
    pub fn posture_limits(travel: [f64; 2]) -> [f64; 2] {
        travel.map(|t| (t - POSTURE_MARGIN).max(0.0))
    }

    /// The posture `roll`, `pitch` (rad) clamped to [`Self::posture_limits`] of `travel`;
    /// level when both are zero.
    pub fn posture(roll: f64, pitch: f64, travel: [f64; 2]) -> Self {
        let [r, p] = Self::posture_limits(travel);
        let (roll, pitch) = (roll.clamp(-r, r), pitch.clamp(-p, p));
        if roll.abs() < 1e-4 && pitch.abs() < 1e-4 {
            FuselageMode::Level
        } else {
            FuselageMode::Hold { roll, pitch }
        }
    }
}

/// How the servos are driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServoMode {
    /// Shaft torque: the paper's allocation law.
    Torque,
    /// Shaft angle through the inverse linkage map, the torque law as feed-forward.
    Position,
}

/// The state estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// TGP attitude.
    pub q_tgp: UnitQuaternion<f64>,
    /// FP attitude.
    pub q_fp: UnitQuaternion<f64>,
    /// TGP body rates, rad/s.
    pub rates_tgp: V3,
    /// FP body rates, rad/s.
    pub rates_fp: V3,
    /// Joint angles (roll, pitch), rad.
    pub joint: Vector2<f64>,
    /// FP position, local NED, m.
    pub position: V3,
    /// FP velocity, NED, m/s.
    pub velocity: V3,
    /// Acceleration, NED, m/s².
    pub acceleration: V3,
    /// Attitude estimators converged and a position fix fused.
    pub healthy: bool,
}

/// Everything one tick computed, for telemetry and logs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CoreStatus {
    /// Time of the tick.
    pub now: Timestamp,
    /// Collective thrust asked for, N.
    pub thrust: f64,
    /// TGP attitude setpoint.
    pub q_tgp_sp: Option<UnitQuaternion<f64>>,
    /// FP attitude setpoint.
    pub q_fp_sp: Option<UnitQuaternion<f64>>,
    /// `τ_t,tot^des`, TGP frame, N·m.
    pub tau_tgp_total: V3,
    /// `τ_f,tot^des`, FP frame, N·m.
    pub tau_fp_total: V3,
    /// The TGP attitude loop's rate setpoint, rad/s (body).
    pub rates_tgp_sp: V3,
    /// The FP attitude loop's rate setpoint, rad/s (body; zero in `follow`).
    pub rates_fp_sp: V3,
    /// Force estimate (eq. 18–19).
    pub forces: ForceEstimate,
    /// Allocation (eq. 20–21).
    pub allocation: Allocation,
    /// Mixer output.
    pub mixer: MixerOutput,
    /// Servo command.
    pub servo: ServoOutput,
    /// How well the joint follows what it is commanded to be (the jammed-joint detector's
    /// evidence).
    pub joint_tracking: JointTracking,
}

/// The joint against its command — the jammed-joint detector's evidence, from both sides of
/// the joint. The servos' side: per axis (roll, pitch), the joint angles the fuselage's setpoint
/// asks for under the estimated TGP attitude (what the servos are commanded towards; clamped to
/// the travel, so a joint at its stop is where it can be) less the measured ones. The rotors'
/// side: how far the thrust part is from its own setpoint, and how fast it turns — a thrust
/// part that stays far from its setpoint without turning is dragging a fuselage it cannot move
/// against (aggressive flying leaves it behind its setpoint too, but turning fast).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointTracking {
    /// Commanded minus measured joint angles, rad (zero without trusted feedback).
    pub error: [f64; 2],
    /// Angle between the thrust part's thrust axis as set and as estimated, rad.
    pub tgp_error: f64,
    /// The thrust part's tilt rate (roll and pitch, not yaw), low-passed over
    /// [`TILT_RATE_TAU`](super::TILT_RATE_TAU), rad/s.
    pub tgp_rate: f64,
}

/// The IMUs' calibration (parameters): each part's gyro offsets, subtracted from its samples
/// (CAL_GYRO0_* the thrust part's, CAL_GYRO1_* the fuselage's), and the fuselage IMU's mounting
/// tilt, roll and pitch (SENS_BOARD_X_OFF / _Y_OFF: the level-horizon calibration), by which its
/// samples are turned into the fuselage's frame. All zero: the samples are used as they come.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuCalibration {
    /// Gyro offsets, rad/s, FRD: the thrust part's, the fuselage's.
    pub gyro_offset: [[f64; 3]; 2],
    /// The fuselage IMU's tilt in the fuselage (roll, pitch), rad.
    pub fp_level: [f64; 2],
}

impl ImuCalibration {
    /// The tick's IMU samples as calibrated (`None`: nothing to change).
    pub fn apply(&self, tick: &t3_hal::types::Tick) -> Option<t3_hal::types::Tick> {
        if *self == Self::default() {
            return None;
        }
        let mut t = *tick;
        let off = |o: &[f64; 3]| nalgebra::Vector3::new(o[0], o[1], o[2]);
        if let Some(s) = t.imu_tgp.as_mut() {
            s.gyro_frd -= off(&self.gyro_offset[0]);
        }
        if let Some(s) = t.imu_fp.as_mut() {
            s.gyro_frd -= off(&self.gyro_offset[1]);
            if self.fp_level != [0.0, 0.0] {
                let r = nalgebra::UnitQuaternion::from_euler_angles(
                    self.fp_level[0],
                    self.fp_level[1],
                    0.0,
                );
                s.gyro_frd = r * s.gyro_frd;
                s.accel_frd = r * s.accel_frd;
            }
        }
        Some(t)
    }
}

#[cfg(test)]
mod tests {
    use super::ImuCalibration;
    use nalgebra::Vector3;
    use t3_hal::types::{ImuSample, Tick, Timestamp};

    #[test]
    fn calibration_subtracts_the_gyro_offsets_and_levels_the_fuselage_imu() {
        let imu = |g: [f64; 3], a: [f64; 3]| ImuSample {
            t: Timestamp::from_micros(0),
            gyro_frd: Vector3::from(g),
            accel_frd: Vector3::from(a),
            count: 1,
        };
        // The fuselage IMU mounted 2° rolled, 1° pitched: level, it reads gravity tilted.
        let (r, p) = (2f64.to_radians(), 1f64.to_radians());
        let g = 9.80665;
        let tilted = [g * p.sin(), -g * p.cos() * r.sin(), -g * p.cos() * r.cos()];
        let tick = Tick {
            imu_tgp: Some(imu([0.01, -0.02, 0.03], [0.0, 0.0, -g])),
            imu_fp: Some(imu([0.0, 0.0, 0.0], tilted)),
            ..Tick::default()
        };
        assert_eq!(
            ImuCalibration::default().apply(&tick),
            None,
            "nothing to do"
        );
        let cal = ImuCalibration {
            gyro_offset: [[0.01, -0.02, 0.03], [0.0; 3]],
            fp_level: [r, p],
        };
        let out = cal.apply(&tick).unwrap_or_default();
        let tgp = out.imu_tgp.map(|s| s.gyro_frd.norm());
        assert!(tgp.is_some_and(|n| n < 1e-15), "{tgp:?}");
        let a = out.imu_fp.map(|s| s.accel_frd).unwrap_or_default();
        assert!((a - Vector3::new(0.0, 0.0, -g)).norm() < 1e-9, "{a}");
    }
}
