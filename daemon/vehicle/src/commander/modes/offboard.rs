//! Offboard: the setpoints of a companion computer or a ground station (position, velocity,
//! acceleration, heading or its rate, or an attitude with a collective), until they stop coming.

use nalgebra::UnitQuaternion;
use t3_core::Estimate;
use t3_core::position_control::PositionSetpoint;

use crate::commander::{Commander, Guidance, SPOOL_UP, V3};

impl Commander {
    pub(in crate::commander) fn fly_offboard(&mut self, dt: f64, est: &Estimate) -> Guidance {
        let Some(o) = self.offboard_setpoint() else {
            return self.fly_hold(self.now, est);
        };
        if let Some(y) = o.yaw {
            self.yaw = y;
        } else if let Some(r) = o.yaw_rate {
            self.yaw += r * dt;
        }
        if self.landed {
            // A setpoint above the ground takes off from it.
            let wants_up = o.position.is_some_and(|p| p[2] < est.position[2] - 0.5)
                || o.velocity.is_some_and(|v| v[2] < -0.2)
                || o.attitude.is_some_and(|a| a.1 > 0.6);
            if !wants_up {
                return self.idle_on_ground(est.position);
            }
            if self.now - self.arm_time > SPOOL_UP {
                self.landed = false;
            }
        }
        let sp = if let Some((q, thrust)) = o.attitude {
            // The TGP thrust direction and size → the acceleration that gives it.
            self.attitude_setpoint(est, &q, thrust)
        } else {
            let velocity = o.velocity.unwrap_or_else(V3::zeros);
            let position = match o.position {
                Some(p) => p,
                None => self.integrate_velocity(dt, est, velocity),
            };
            PositionSetpoint {
                position,
                velocity,
                acceleration: o.acceleration.unwrap_or_else(V3::zeros),
                yaw: self.yaw,
            }
        };
        Guidance {
            setpoint: Some(sp),
            thrust_limit: (self.now - self.arm_time < SPOOL_UP).then_some(0.3 * self.weight),
        }
    }

    /// Holds the present position and velocity (zero errors) and asks for the acceleration that
    /// a TGP attitude `q` and a collective fraction `thrust` give.
    pub(in crate::commander) fn attitude_setpoint(
        &self,
        est: &Estimate,
        q: &UnitQuaternion<f64>,
        thrust: f64,
    ) -> PositionSetpoint {
        let mass = self.weight / 9.80665;
        let z_b = q * V3::z();
        let acc =
            -z_b * thrust.clamp(0.0, 1.0) * self.max_collective / mass + V3::new(0.0, 0.0, 9.80665);
        let (_, _, yaw) = q.euler_angles();
        PositionSetpoint {
            position: est.position,
            velocity: est.velocity,
            acceleration: acc,
            yaw,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use crate::commander::test_support::Bench;
    use crate::commander::{FlightMode, OffboardSetpoint, Outcome, Request, V3};

    fn position(p: V3) -> Request {
        Request::Offboard(OffboardSetpoint {
            position: Some(p),
            ..OffboardSetpoint::default()
        })
    }

    #[test]
    fn needs_a_recent_setpoint_and_flies_a_position() {
        let mut b = Bench::hovering(3.0);
        assert!(matches!(
            b.ask(Request::SetMode(FlightMode::Offboard)),
            Outcome::Denied(_)
        ));
        let target = V3::new(2.0, 1.0, -4.0);
        b.ask(position(target));
        assert_eq!(
            b.ask(Request::SetMode(FlightMode::Offboard)),
            Outcome::Accepted
        );
        for _ in 0..100 {
            b.ask(position(target));
            b.tick();
        }
        assert_eq!(b.c.mode(), FlightMode::Offboard);
        assert!((b.est.position - target).norm() < 1e-9);
    }

    #[test]
    fn setpoints_that_stop_leave_for_hold_after_the_loss_time() {
        let mut b = Bench::hovering(3.0);
        b.c.params_mut().offboard_loss = 0.5;
        b.ask(position(V3::new(0.0, 0.0, -3.0)));
        b.ask(Request::SetMode(FlightMode::Offboard));
        let took = b
            .run_until(5.0, |b| b.c.mode() == FlightMode::Hold)
            .unwrap();
        assert!((took - 0.5).abs() < 0.02, "left after {took} s");
        assert!(b.c.offboard_lost());
        b.ask(position(V3::new(0.0, 0.0, -3.0)));
        assert!(!b.c.offboard_lost(), "a setpoint again clears the loss");
    }

    #[test]
    fn a_velocity_is_flown_as_a_position_kept_near_the_vehicle() {
        let mut b = Bench::hovering(3.0);
        let v = Request::Offboard(OffboardSetpoint {
            velocity: Some(V3::new(2.0, 0.0, 0.0)),
            yaw_rate: Some(0.5),
            ..OffboardSetpoint::default()
        });
        b.ask(v.clone());
        b.ask(Request::SetMode(FlightMode::Offboard));
        for _ in 0..300 {
            b.ask(v.clone());
            b.tick();
        }
        // 3 s at 2 m/s from where it hovered.
        assert!((b.est.position[0] - 6.0).abs() < 0.05, "{}", b.est.position);
        assert!((b.c.setpoint().velocity[0] - 2.0).abs() < 1e-12);
        // The heading turns at the rate asked for (0.5 rad/s, under the slew limit).
        assert!(
            (b.c.setpoint().yaw - 1.5).abs() < 0.05,
            "{}",
            b.c.setpoint().yaw
        );
    }

    #[test]
    fn an_attitude_setpoint_asks_for_the_acceleration_it_gives() {
        let mut b = Bench::hovering(3.0);
        // Level, at the hover collective: no acceleration.
        let hover = 0.5; // the bench's rotors give twice the weight
        let att = |q, t| {
            Request::Offboard(OffboardSetpoint {
                attitude: Some((q, t)),
                ..OffboardSetpoint::default()
            })
        };
        b.ask(att(nalgebra::UnitQuaternion::identity(), hover));
        b.ask(Request::SetMode(FlightMode::Offboard));
        b.tick();
        assert!(b.c.setpoint().acceleration.norm() < 1e-9);
        // Pitched 10° nose down at the same collective: forward, and down.
        let q = nalgebra::UnitQuaternion::from_euler_angles(0.0, -10f64.to_radians(), 0.0);
        b.ask(att(q, hover));
        b.tick();
        let a = b.c.setpoint().acceleration;
        assert!(
            (a[0] - 9.80665 * 10f64.to_radians().sin()).abs() < 1e-9,
            "{a}"
        );
        assert!(a[2] > 0.0, "{a}");
    }
}
