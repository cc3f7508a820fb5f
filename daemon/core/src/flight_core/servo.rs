//! The servo side of a tick: the joint against its command (what the jam detector reads), the
//! shaft torques of the joint torques, and the servo output in torque or position mode.

use super::*;

impl FlightCore {
    /// The joint against its command (see [`JointTracking`]): the fuselage at `q_fp_sp` (none:
    /// `follow`, the joint at its centre), the thrust part asked for `q_tgp_sp`.
    pub(super) fn joint_tracking(
        &self,
        est: &Estimate,
        q_fp_sp: Option<&UnitQuaternion<f64>>,
        q_tgp_sp: &UnitQuaternion<f64>,
    ) -> JointTracking {
        if self.servo_failed || !self.joint_measured {
            return JointTracking::default();
        }
        let wanted = match q_fp_sp {
            Some(q) => {
                let r_rel = (q.inverse() * est.q_tgp).to_rotation_matrix();
                let (roll, pitch) =
                    t3_sim::math::cardan_angles(&t3_sim::math::Mat3::from_fn(|i, j| r_rel[(i, j)]));
                Vector2::new(roll, pitch)
            }
            None => Vector2::zeros(),
        };
        let mut t = JointTracking {
            // The thrust direction's error: yaw is not the joint's business.
            tgp_error: (q_tgp_sp * V3::z())
                .dot(&(est.q_tgp * V3::z()))
                .clamp(-1.0, 1.0)
                .acos(),
            tgp_rate: self.tgp_tilt_rate,
            ..JointTracking::default()
        };
        for k in 0..2 {
            let travel = self.joint_travel[k];
            t.error[k] = wanted[k].clamp(-travel, travel) - self.joint[k];
        }
        t
    }

    /// Shaft torques for joint torques `q` on the Cardan angles (`q = J⁻ᵀ·τ_β` ⇒ `τ_β = Jᵀ·q`).
    pub(super) fn shaft_torque(&self, q: &Vector2<f64>) -> Option<Vector2<f64>> {
        let j = self.linkage.jacobian_at_joint(&self.joint).ok()?;
        Some((j.transpose() * q).map(|t| t.clamp(-self.servo_stall, self.servo_stall)))
    }

    pub(super) fn servo_output(
        &mut self,
        now: Timestamp,
        alloc: &Allocation,
        est: &Estimate,
        q_tgp_sp: &UnitQuaternion<f64>,
        q_fp_sp: &UnitQuaternion<f64>,
    ) -> ServoOutput {
        // Generalised torques on the joint angles: the torque on the FP about each axis is −Q.
        let q = Vector2::new(-alloc.tau_roll, -alloc.tau_pitch);
        let Some(tau_beta) = self.shaft_torque(&q) else {
            return ServoOutput::Off;
        };
        match self.servo_mode {
            ServoMode::Torque => {
                self.servo_goal = None;
                ServoOutput::Torque([tau_beta[0], tau_beta[1]])
            }
            ServoMode::Position => {
                // The joint angles that put the FP at its setpoint under the present TGP attitude,
                // plus the torque law as feed-forward through the servo's own stiffness.
                // During the spool-up the FP stands on the ground: the servos then set the TGP
                // to its setpoint directly (the rotors have too little thrust to do it).
                // Its tilt only: the joint has no yaw, and the setpoint's heading may differ from
                // the fuselage's (the commander's yaw), which read through the Cardan angles
                // would command roll and pitch that grow as the vehicle turns on the ground.
                let q_tgp = if self.thrust_limit.is_some() {
                    let (r, p, _) = q_tgp_sp.euler_angles();
                    UnitQuaternion::from_euler_angles(r, p, est.q_fp.euler_angles().2)
                } else {
                    est.q_tgp
                };
                let r_rel = q_fp_sp.inverse() * q_tgp;
                let (roll, pitch) =
                    t3_sim::math::cardan_angles(&t3_sim::math::Mat3::from_fn(|i, j| {
                        r_rel.to_rotation_matrix()[(i, j)]
                    }));
                match self.linkage.inverse(&Vector2::new(roll, pitch)) {
                    Ok(beta) => {
                        // The goal's own rate through the servo's damping (a part of it, see
                        // [`DAMPING_FF`]): without it the servo's loop (kp·(goal − β) − kd·β̇)
                        // drags on every motion of the thrust part relative to the fuselage, a
                        // torque the allocation does not know of, the thrust part lags its
                        // setpoint and the position loop swings it (±4° at 0.5 Hz).
                        if let Some((at, prev)) = self.servo_goal {
                            let h = now.secs_since(at);
                            if h > 0.0 && h < 0.1 {
                                let raw = (beta - prev) / h;
                                let k = (h / 0.01).min(1.0);
                                self.servo_goal_rate += (raw - self.servo_goal_rate) * k;
                            }
                        } else {
                            self.servo_goal_rate = Vector2::zeros();
                        }
                        self.servo_goal = Some((now, beta));
                        let kp = self.servo_kp.max(1e-6);
                        let ff = tau_beta / kp
                            + self.servo_goal_rate * (DAMPING_FF * self.servo_kd / kp);
                        ServoOutput::Angle([beta[0] + ff[0], beta[1] + ff[1]])
                    }
                    Err(_) => {
                        self.servo_goal = None;
                        ServoOutput::Torque([tau_beta[0], tau_beta[1]])
                    }
                }
            }
        }
    }

    pub(super) fn servo_hold_centre(&self, est: &Estimate) -> ServoOutput {
        match self.servo_mode {
            ServoMode::Position => match self.linkage.inverse(&Vector2::zeros()) {
                Ok(b) => ServoOutput::Angle([b[0], b[1]]),
                Err(_) => ServoOutput::Off,
            },
            ServoMode::Torque => {
                let rel = est.q_tgp * est.rates_tgp - est.q_fp * est.rates_fp;
                let roll_axis = est.q_tgp * V3::x();
                let pitch_axis = est.q_fp * V3::y();
                let rate = Vector2::new(rel.dot(&roll_axis), rel.dot(&pitch_axis));
                let q = -self.joint * 40.0 - rate * 1.0;
                match self.shaft_torque(&q) {
                    Some(t) => ServoOutput::Torque([t[0], t[1]]),
                    None => ServoOutput::Off,
                }
            }
        }
    }
}
