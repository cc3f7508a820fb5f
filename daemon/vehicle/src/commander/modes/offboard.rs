//! Offboard: the setpoints of a companion computer or a ground station (position, velocity,
//! acceleration, heading or its rate, or an attitude with a normalised thrust), until they stop
//! coming. An attitude's thrust goes through the thrust curve (MPC_THR_HOVER hovers), its tilt
//! is limited by the flight core (MPC_TILTMAX_AIR); from the ground it lifts off level and tilts
//! once 0.5 m up (a tilted thrust part on the ground tips the vehicle), and coming back down onto
//! the ground it is landed — idle and level, still armed — not flying into the ground.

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
                || o.attitude
                    .is_some_and(|a| self.collective_of(a.1) > 1.02 * self.weight);
            if !wants_up {
                return self.idle_on_ground(est.position);
            }
            if self.now - self.arm_time > SPOOL_UP {
                self.landed = false;
                self.lifted = o.attitude.map(|_| (est.position[2], false));
            }
        }
        let sp = if let Some((q, thrust)) = o.attitude {
            match self.lifted {
                Some((z0, false)) if est.position[2] < z0 - 0.5 => self.lifted = Some((z0, true)),
                // Back on the ground (within 0.2 m of where it lifted off, hardly moving
                // vertically): landed, idle and level.
                Some((z0, true)) if est.position[2] > z0 - 0.2 && est.velocity[2].abs() < 0.3 => {
                    self.lifted = None;
                    self.landed = true;
                    self.tell("Offboard: touched down, idling on the ground");
                    return self.idle_on_ground(est.position);
                }
                _ => {}
            }
            // Level until clear of the ground, at the heading asked for.
            let q = match self.lifted {
                Some((_, false)) => {
                    let (_, _, yaw) = q.euler_angles();
                    UnitQuaternion::from_euler_angles(0.0, 0.0, yaw)
                }
                _ => q,
            };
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
    /// a TGP attitude `q` and a normalised thrust `thrust` (through the thrust curve) give.
    pub(in crate::commander) fn attitude_setpoint(
        &self,
        est: &Estimate,
        q: &UnitQuaternion<f64>,
        thrust: f64,
    ) -> PositionSetpoint {
        let mass = self.weight / 9.80665;
        let z_b = q * V3::z();
        let acc = -z_b * self.collective_of(thrust) / mass + V3::new(0.0, 0.0, 9.80665);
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
    fn the_thrust_curve_hovers_at_mpc_thr_hover_and_reaches_the_maximum_at_one() {
        let mut b = Bench::new();
        let (w, max) = (
            crate::commander::test_support::WEIGHT,
            2.0 * crate::commander::test_support::WEIGHT,
        );
        for h in [0.5, 0.3, 0.7] {
            b.c.params_mut().hover_thrust = h;
            assert!(b.c.collective_of(0.0).abs() < 1e-12);
            assert!((b.c.collective_of(h) - w).abs() < 1e-9, "hover at {h}");
            assert!((b.c.collective_of(1.0) - max).abs() < 1e-9);
            assert!((b.c.collective_of(h / 2.0) - w / 2.0).abs() < 1e-9);
            let mut last = -1.0;
            for k in 0..=100 {
                let c = b.c.collective_of(f64::from(k) / 100.0);
                assert!(c > last, "monotonic");
                last = c;
            }
        }
        assert_eq!(b.c.collective_of(f64::NAN), 0.0);
        assert_eq!(b.c.collective_of(7.0), max);
    }

    #[test]
    fn attitude_from_the_ground_lifts_off_level_then_tilts_and_a_touchdown_lands() {
        let mut b = Bench::new();
        let roll30 = Request::Offboard(OffboardSetpoint {
            attitude: Some((
                nalgebra::UnitQuaternion::from_euler_angles(30f64.to_radians(), 0.0, 0.0),
                0.6,
            )),
            ..OffboardSetpoint::default()
        });
        b.ask(Request::Arm { force: false });
        b.ask(roll30.clone());
        assert_eq!(
            b.ask(Request::SetMode(FlightMode::Offboard)),
            Outcome::Accepted
        );
        for _ in 0..150 {
            b.ask(roll30.clone());
            b.tick();
        }
        assert!(!b.c.landed(), "0.6 is over MPC_THR_HOVER (0.5): lifts off");
        let a = b.c.setpoint().acceleration;
        assert!(a.xy().norm() < 1e-9, "level below 0.5 m: {a}");
        assert!(a[2] < 0.0, "climbs: {a}");
        // Clear of the ground: the roll asked for.
        b.est.position[2] = -0.6;
        b.ask(roll30.clone());
        b.tick();
        let a = b.c.setpoint().acceleration;
        assert!(a[1] > 1.0, "tilted: {a}");
        // Back on the ground, still: landed and idle, armed, not flying into it.
        b.est.position[2] = -0.05;
        b.est.velocity = V3::zeros();
        let told = b.c.events().count();
        b.ask(roll30.clone());
        let g = b.tick();
        assert!(b.c.landed() && b.c.armed());
        assert_eq!(
            g.thrust_limit,
            Some(0.2 * crate::commander::test_support::WEIGHT)
        );
        assert_eq!(
            b.c.events().since(told).last(),
            Some("Offboard: touched down, idling on the ground")
        );
        // Under hover thrust on the ground: it stays there.
        let low = Request::Offboard(OffboardSetpoint {
            attitude: Some((nalgebra::UnitQuaternion::identity(), 0.45)),
            ..OffboardSetpoint::default()
        });
        for _ in 0..100 {
            b.ask(low.clone());
            b.tick();
        }
        assert!(b.c.landed());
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
