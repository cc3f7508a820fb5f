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
