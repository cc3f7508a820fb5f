//! The servo actuator: a DC-motor servo with stall torque and no-load speed, in position mode
//! (its own PD loop on the shaft angle) or torque (current) mode.

use crate::linkage::Pair;

/// What the servos are told to do. Pairs are in (roll servo, pitch servo) order.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ServoCommand {
    /// Torque off: the linkage is free.
    #[default]
    Off,
    /// Goal shaft angles, rad (position mode), clamped to the travel.
    ShaftAngle(Pair),
    /// Goal shaft torques, N·m (current mode), limited by the motor's torque–speed line.
    ShaftTorque(Pair),
    /// Ideal torques on the FP about the joint axes, N·m (roll about TGP x, pitch about FP y):
    /// the paper's `τ_s` with no servo model in between.
    JointTorque(Pair),
}

/// One servo model, shared by both servos.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoActuator {
    /// Stall torque, N·m.
    pub stall_torque: f64,
    /// No-load speed, rad/s.
    pub no_load_speed: f64,
    /// ± travel, rad.
    pub travel: f64,
    /// Position-loop stiffness, N·m/rad.
    pub kp: f64,
    /// Position-loop damping, N·m·s/rad.
    pub kd: f64,
}

impl ServoActuator {
    /// The servo model of a vehicle description.
    pub fn from_vehicle(v: &t3_config::Vehicle) -> Self {
        Self {
            stall_torque: v.servos.stall_torque,
            no_load_speed: v.servos.no_load_speed,
            travel: v.servos.travel_deg.to_radians(),
            kp: v.servos.position_gain,
            kd: v.servos.damping,
        }
    }

    /// The torque–speed envelope of a DC motor at shaft speed `w`: the torque lies between
    /// `−τ_s·(1 + w/w₀)` and `τ_s·(1 − w/w₀)`, and within ±`τ_s`.
    #[inline]
    fn limit(&self, tau: f64, w: f64) -> f64 {
        let s = self.stall_torque;
        let r = w / self.no_load_speed;
        let hi = (s * (1.0 - r)).clamp(-s, s);
        let lo = (-s * (1.0 + r)).clamp(-s, s);
        tau.clamp(lo, hi)
    }

    /// Shaft torques for `command` at shaft angles `beta` and speeds `beta_dot`; `None` for
    /// [`ServoCommand::JointTorque`], which bypasses the servo.
    pub fn shaft_torque(
        &self,
        command: &ServoCommand,
        beta: &Pair,
        beta_dot: &Pair,
    ) -> Option<Pair> {
        match command {
            ServoCommand::Off => Some(Pair::zeros()),
            ServoCommand::ShaftAngle(goal) => Some(Pair::from_fn(|i, _| {
                let g = if goal[i].is_finite() {
                    goal[i].clamp(-self.travel, self.travel)
                } else {
                    0.0
                };
                self.limit(self.kp * (g - beta[i]) - self.kd * beta_dot[i], beta_dot[i])
            })),
            ServoCommand::ShaftTorque(goal) => Some(Pair::from_fn(|i, _| {
                let g = if goal[i].is_finite() { goal[i] } else { 0.0 };
                self.limit(g, beta_dot[i])
            })),
            ServoCommand::JointTorque(_) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_speed_envelope() {
        let s = ServoActuator::from_vehicle(&t3_config::Vehicle::default());
        let cmd = ServoCommand::ShaftTorque(Pair::new(10.0, -10.0));
        let at_rest = s
            .shaft_torque(&cmd, &Pair::zeros(), &Pair::zeros())
            .unwrap();
        assert_eq!(at_rest, Pair::new(s.stall_torque, -s.stall_torque));
        let half = s.no_load_speed / 2.0;
        let moving = s
            .shaft_torque(&cmd, &Pair::zeros(), &Pair::new(half, half))
            .unwrap();
        assert!(
            (moving[0] - s.stall_torque / 2.0).abs() < 1e-12,
            "driving at half speed: half torque"
        );
        assert!(
            (moving[1] + s.stall_torque).abs() < 1e-12,
            "braking: full stall torque"
        );
        // position mode holds: torque opposes the error
        let hold = s
            .shaft_torque(
                &ServoCommand::ShaftAngle(Pair::new(0.1, f64::NAN)),
                &Pair::zeros(),
                &Pair::zeros(),
            )
            .unwrap();
        assert!(hold[0] > 0.0 && hold[1] == 0.0);
    }
}
