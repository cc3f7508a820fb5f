//! The outer loop: position and velocity control with feed-forward → the desired acceleration of
//! the whole vehicle (`m_t + m_f`, accelerated by the TGP thrust alone) → the TGP thrust direction
//! (its attitude setpoint) and the collective thrust, within tilt and thrust limits.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};

type V3 = Vector3<f64>;

/// Gains and limits of the outer loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionControlParams {
    /// Position error → velocity, 1/s (horizontal, vertical).
    pub k_pos: [f64; 2],
    /// Velocity error → acceleration, 1/s.
    pub k_vel: [f64; 2],
    /// Integral of the velocity error, 1/s².
    pub k_vel_i: [f64; 2],
    /// Velocity setpoint limits, m/s (horizontal, vertical).
    pub vel_max: [f64; 2],
    /// Largest tilt of the thrust from vertical, rad.
    pub tilt_max: f64,
    /// Collective thrust limits, N.
    pub thrust_min: f64,
    /// Collective thrust limits, N.
    pub thrust_max: f64,
    /// Total mass, kg.
    pub mass: f64,
    /// Gravity, m/s².
    pub gravity: f64,
}

/// What the outer loop is asked to follow (local NED).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionSetpoint {
    /// Position, m.
    pub position: V3,
    /// Velocity feed-forward, m/s.
    pub velocity: V3,
    /// Acceleration feed-forward, m/s².
    pub acceleration: V3,
    /// Heading, rad.
    pub yaw: f64,
}

/// The outer loop's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThrustSetpoint {
    /// TGP attitude wanted.
    pub q_tgp: UnitQuaternion<f64>,
    /// Collective thrust, N.
    pub thrust: f64,
    /// The acceleration asked for, NED, m/s².
    pub acceleration: V3,
}

/// The outer loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionController {
    params: PositionControlParams,
    integral: V3,
}

impl PositionController {
    /// A loop with zeroed integrators.
    pub fn new(params: PositionControlParams) -> Self {
        Self {
            params,
            integral: V3::zeros(),
        }
    }

    /// The gains and limits, to change between ticks.
    pub fn params_mut(&mut self) -> &mut PositionControlParams {
        &mut self.params
    }

    /// Clears the integrators.
    pub fn reset(&mut self) {
        self.integral = V3::zeros();
    }

    /// One update; `thrust_axis_ned` is the direction the TGP thrust pushes now (−z body, in NED),
    /// onto which the thrust vector is projected (the collective acts along it now).
    pub fn update(
        &mut self,
        sp: &PositionSetpoint,
        pos: &V3,
        vel: &V3,
        thrust_axis_ned: &V3,
        dt: f64,
        saturated: bool,
    ) -> ThrustSetpoint {
        let p = &self.params;
        let kp = V3::new(p.k_pos[0], p.k_pos[0], p.k_pos[1]);
        let kv = V3::new(p.k_vel[0], p.k_vel[0], p.k_vel[1]);
        let ki = V3::new(p.k_vel_i[0], p.k_vel_i[0], p.k_vel_i[1]);
        let mut vel_sp = sp.velocity + (sp.position - pos).component_mul(&kp);
        let h = vel_sp.xy().norm();
        if h > p.vel_max[0] {
            let s = p.vel_max[0] / h;
            vel_sp[0] *= s;
            vel_sp[1] *= s;
        }
        vel_sp[2] = vel_sp[2].clamp(-p.vel_max[1], p.vel_max[1]);
        let vel_err = vel_sp - vel;
        if !saturated && dt > 0.0 && dt < 0.1 {
            self.integral += vel_err.component_mul(&ki) * dt;
            let lim = 0.3 * p.gravity;
            self.integral = self.integral.map(|x| x.clamp(-lim, lim));
        }
        let acc = sp.acceleration + vel_err.component_mul(&kv) + self.integral;
        // Thrust force the vehicle needs: m·a = T + m·g.
        let mut force = (acc - V3::new(0.0, 0.0, p.gravity)) * p.mass;
        // Keep some lift: never ask for less than a tenth of the weight upwards.
        force[2] = force[2].min(-0.1 * p.mass * p.gravity);
        // Tilt limit: the horizontal part may be at most tan(tilt_max) of the vertical.
        let max_h = -force[2] * p.tilt_max.tan();
        let fh = force.xy().norm();
        if fh > max_h {
            force[0] *= max_h / fh;
            force[1] *= max_h / fh;
        }
        let z_b = -force.normalize();
        let q_tgp = attitude_from_thrust(&z_b, sp.yaw);
        let thrust = force.dot(thrust_axis_ned).clamp(p.thrust_min, p.thrust_max);
        ThrustSetpoint {
            q_tgp,
            thrust,
            acceleration: force / p.mass + V3::new(0.0, 0.0, p.gravity),
        }
    }
}

/// The attitude whose body z axis is `z_b` (NED) with heading `yaw`.
pub fn attitude_from_thrust(z_b: &V3, yaw: f64) -> UnitQuaternion<f64> {
    let x_c = V3::new(yaw.cos(), yaw.sin(), 0.0);
    let y_b = z_b.cross(&x_c);
    let y_b = if y_b.norm() > 1e-6 {
        y_b.normalize()
    } else {
        V3::new(-yaw.sin(), yaw.cos(), 0.0)
    };
    let x_b = y_b.cross(z_b);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
        nalgebra::Matrix3::from_columns(&[x_b, y_b, *z_b]),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> PositionControlParams {
        PositionControlParams {
            k_pos: [1.0, 1.5],
            k_vel: [2.5, 4.0],
            k_vel_i: [0.5, 1.0],
            vel_max: [5.0, 2.0],
            tilt_max: 35f64.to_radians(),
            thrust_min: 1.0,
            thrust_max: 36.0,
            mass: 2.2,
            gravity: 9.81,
        }
    }

    #[test]
    fn hover_asks_for_the_weight_level() {
        let mut c = PositionController::new(params());
        let sp = PositionSetpoint {
            position: V3::new(0.0, 0.0, -5.0),
            velocity: V3::zeros(),
            acceleration: V3::zeros(),
            yaw: 0.3,
        };
        let out = c.update(
            &sp,
            &V3::new(0.0, 0.0, -5.0),
            &V3::zeros(),
            &V3::new(0.0, 0.0, -1.0),
            0.002,
            false,
        );
        assert!((out.thrust - 2.2 * 9.81).abs() < 1e-9);
        let (r, p, y) = out.q_tgp.euler_angles();
        assert!(r.abs() < 1e-12 && p.abs() < 1e-12 && (y - 0.3).abs() < 1e-12);
    }

    #[test]
    fn acceleration_feed_forward_tilts_the_thrust_and_the_tilt_is_limited() {
        let mut c = PositionController::new(params());
        let sp = PositionSetpoint {
            position: V3::zeros(),
            velocity: V3::zeros(),
            acceleration: V3::new(2.0, 0.0, 0.0),
            yaw: 0.0,
        };
        let out = c.update(
            &sp,
            &V3::zeros(),
            &V3::zeros(),
            &V3::new(0.0, 0.0, -1.0),
            0.002,
            false,
        );
        let (_, pitch, _) = out.q_tgp.euler_angles();
        // nose down to accelerate north: pitch = −atan(a/g)
        assert!((pitch + (2.0f64 / 9.81).atan()).abs() < 1e-9, "{pitch}");
        let far = PositionSetpoint {
            position: V3::new(100.0, 0.0, 0.0),
            ..sp
        };
        let out = c.update(
            &far,
            &V3::zeros(),
            &V3::new(-5.0, 0.0, 0.0),
            &V3::new(0.0, 0.0, -1.0),
            0.002,
            false,
        );
        let tilt = (out.q_tgp * V3::z()).angle(&V3::z());
        assert!(
            (tilt - 35f64.to_radians()).abs() < 1e-9,
            "tilt {}",
            tilt.to_degrees()
        );
    }
}
