//! Ground truth of the simulation, separate from what the sensors report.

use crate::dynamics::JointReaction;
use crate::linkage::Pair;
use crate::math::{Mat3, Vec3};
use crate::state::JointAngles;

/// Truth of one rigid part.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyTruth {
    /// COM position, NED, m.
    pub position_ned: Vec3,
    /// COM velocity, NED, m/s.
    pub velocity_ned: Vec3,
    /// COM acceleration, NED, m/s².
    pub acceleration_ned: Vec3,
    /// Body-to-world rotation.
    pub rotation: Mat3,
    /// ZYX Euler angles `[roll, pitch, yaw]`, rad.
    pub euler: Vec3,
    /// Angular velocity, body frame, rad/s.
    pub rates_frd: Vec3,
    /// Angular acceleration, body frame, rad/s².
    pub angular_acceleration_frd: Vec3,
}

/// Truth of the joint and what acts through it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointTruth {
    /// Cardan angles of the TGP relative to the FP, rad.
    pub angles: JointAngles,
    /// Their rates, rad/s.
    pub rates: JointAngles,
    /// Constraint (reaction) forces: `F_f`, `F_t` of the paper, and the yaw torque.
    pub reaction: JointReaction,
    /// Torque the servo mechanism applies on the FP about the joint axes (roll, pitch), N·m.
    pub servo_torque_on_fp: Pair,
    /// Torque of the hard stops on the FP about the joint axes, N·m.
    pub stop_torque_on_fp: Pair,
}

/// Truth of the servos.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServoTruth {
    /// Shaft angles (roll servo, pitch servo), rad.
    pub shaft_angle: Pair,
    /// Shaft speeds, rad/s.
    pub shaft_rate: Pair,
    /// Shaft torques delivered, N·m.
    pub shaft_torque: Pair,
}

/// Truth of the battery.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BatteryTruth {
    /// Terminal voltage, V.
    pub voltage: f64,
    /// Current drawn, A.
    pub current: f64,
    /// Charge used, mAh.
    pub consumed_mah: f64,
    /// Remaining fraction of the capacity, 0–1.
    pub remaining: f64,
}

/// Everything true about the world at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Simulation time, s.
    pub t: f64,
    /// Thrust generation part.
    pub tgp: BodyTruth,
    /// Fuselage part.
    pub fp: BodyTruth,
    /// The joint.
    pub joint: JointTruth,
    /// The servos.
    pub servo: ServoTruth,
    /// Rotor thrusts, N.
    pub motor_thrust: [f64; 4],
    /// The battery.
    pub battery: BatteryTruth,
    /// Air velocity, NED, m/s.
    pub wind_ned: Vec3,
    /// Joint point mismatch, m.
    pub residual_point: f64,
    /// Rotational constraint residual (Cardan: cosine of the axis angle; paper-yaw: rad).
    pub residual_rotation: f64,
    /// Total normal ground force, N, and the number of contact points touching.
    pub ground_load: (f64, usize),
}
