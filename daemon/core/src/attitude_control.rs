//! Attitude control, one schema for two instances (TGP and FP, as PX4's VTOL runs two attitude
//! controllers on one message type): a quaternion attitude error → body-rate setpoint, then a PI
//! rate loop with a damping term → angular acceleration → the total torque the part needs,
//! `τ_tot = J·α + ω×(J·ω)`. Integrators stop on the axes the allocation reports saturated
//! (anti-windup).

use nalgebra::{UnitQuaternion, Vector3};

type V3 = Vector3<f64>;

/// Gains and limits of one attitude loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeControlParams {
    /// Attitude error → rate, 1/s per axis.
    pub k_att: V3,
    /// Rate error → angular acceleration, 1/s.
    pub k_rate: V3,
    /// Integral of the rate error, 1/s².
    pub k_rate_i: V3,
    /// Rate setpoint limit, rad/s.
    pub rate_max: V3,
    /// Integrator limit, rad/s².
    pub i_max: V3,
    /// Principal inertia of the part, kg·m².
    pub inertia: V3,
}

/// An attitude setpoint: the attitude and a body-rate feed-forward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeSetpoint {
    /// Body-to-NED attitude wanted.
    pub q: UnitQuaternion<f64>,
    /// Body-rate feed-forward, rad/s.
    pub rate_ff: V3,
}

/// The output of one attitude loop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TorqueSetpoint {
    /// Total torque the part needs about its COM, body frame, N·m (`τ_tot^des`).
    pub torque_frd: V3,
    /// The body-rate setpoint, rad/s.
    pub rate_sp: V3,
}

/// One attitude loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeController {
    params: AttitudeControlParams,
    integral: V3,
}

impl AttitudeController {
    /// A loop with zeroed integrators.
    pub fn new(params: AttitudeControlParams) -> Self {
        Self {
            params,
            integral: V3::zeros(),
        }
    }

    /// The gains.
    pub fn params(&self) -> &AttitudeControlParams {
        &self.params
    }

    /// Clears the integrators (on the ground, at arming).
    pub fn reset(&mut self) {
        self.integral = V3::zeros();
    }

    /// Attitude error as a rotation vector in the body frame: the rotation from `q` to `q_sp`.
    pub fn attitude_error(q: &UnitQuaternion<f64>, q_sp: &UnitQuaternion<f64>) -> V3 {
        let e = q.inverse() * q_sp;
        let e = if e.w < 0.0 {
            UnitQuaternion::new_unchecked(-e.into_inner())
        } else {
            e
        };
        e.scaled_axis()
    }

    /// One update. `saturated[i]`: the allocation could not produce axis `i` last tick.
    pub fn update(
        &mut self,
        sp: &AttitudeSetpoint,
        q: &UnitQuaternion<f64>,
        rates: &V3,
        dt: f64,
        saturated: [bool; 3],
    ) -> TorqueSetpoint {
        let p = &self.params;
        let err = Self::attitude_error(q, &sp.q);
        let rate_sp =
            (err.component_mul(&p.k_att) + sp.rate_ff).zip_map(&p.rate_max, |r, m| r.clamp(-m, m));
        let rate_err = rate_sp - rates;
        if dt > 0.0 && dt < 0.1 {
            for i in 0..3 {
                if !saturated[i] {
                    self.integral[i] = (self.integral[i] + p.k_rate_i[i] * rate_err[i] * dt)
                        .clamp(-p.i_max[i], p.i_max[i]);
                }
            }
        }
        let alpha = rate_err.component_mul(&p.k_rate) + self.integral;
        let jw = p.inertia.component_mul(rates);
        TorqueSetpoint {
            torque_frd: p.inertia.component_mul(&alpha) + rates.cross(&jw),
            rate_sp,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> AttitudeControlParams {
        AttitudeControlParams {
            k_att: V3::new(5.0, 5.0, 3.0),
            k_rate: V3::new(15.0, 15.0, 8.0),
            k_rate_i: V3::new(5.0, 5.0, 2.0),
            rate_max: V3::new(3.0, 3.0, 1.5),
            i_max: V3::new(20.0, 20.0, 10.0),
            inertia: V3::new(0.0123, 0.0123, 0.0224),
        }
    }

    /// Closed loop on a free rigid body: a 20° roll step settles without overshoot beyond 10 %.
    #[test]
    fn step_response_of_a_rigid_body() {
        let p = params();
        let mut c = AttitudeController::new(p);
        let mut q = UnitQuaternion::identity();
        let mut w = V3::zeros();
        let target = UnitQuaternion::from_euler_angles(20f64.to_radians(), 0.0, 0.0);
        let sp = AttitudeSetpoint {
            q: target,
            rate_ff: V3::zeros(),
        };
        let dt = 0.002;
        let mut peak = 0.0f64;
        let mut t_settle = None;
        for k in 0..2000 {
            let tau = c.update(&sp, &q, &w, dt, [false; 3]).torque_frd;
            let wd = (tau - w.cross(&p.inertia.component_mul(&w))).component_div(&p.inertia);
            w += wd * dt;
            q *= UnitQuaternion::from_scaled_axis(w * dt);
            let roll = q.euler_angles().0.to_degrees();
            peak = peak.max(roll);
            if t_settle.is_none() && (roll - 20.0).abs() < 0.4 {
                t_settle = Some(k as f64 * dt);
            }
        }
        let roll = q.euler_angles().0.to_degrees();
        assert!((roll - 20.0).abs() < 0.05, "final {roll}");
        assert!(peak < 22.0, "overshoot to {peak}");
        assert!(t_settle.unwrap() < 1.2, "settled at {t_settle:?}");
    }

    #[test]
    fn rate_setpoint_is_limited_and_saturation_freezes_the_integrator() {
        let mut c = AttitudeController::new(params());
        let sp = AttitudeSetpoint {
            q: UnitQuaternion::from_euler_angles(3.0, 0.0, 0.0),
            rate_ff: V3::zeros(),
        };
        let out = c.update(
            &sp,
            &UnitQuaternion::identity(),
            &V3::zeros(),
            0.002,
            [false; 3],
        );
        assert!((out.rate_sp[0] - 3.0).abs() < 1e-12, "clamped to rate_max");
        let mut c2 = AttitudeController::new(params());
        for _ in 0..100 {
            c2.update(
                &sp,
                &UnitQuaternion::identity(),
                &V3::zeros(),
                0.002,
                [true, false, false],
            );
        }
        assert_eq!(c2.integral[0], 0.0, "frozen while saturated");
    }
}
