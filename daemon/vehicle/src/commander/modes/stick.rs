//! The stick modes: Position (the sticks set the velocity, the position is held when centred),
//! Altitude (the sticks set the tilt, the throttle the climb rate) and Stabilized and Manual (the
//! throttle sets the collective).

use t3_core::Estimate;
use t3_core::position_control::PositionSetpoint;

use crate::commander::leg::{VZ_DOWN, VZ_UP};
use crate::commander::{Commander, FlightMode, Guidance, ManualInput, V3};

impl Commander {
    pub(in crate::commander) fn fly_position(&mut self, dt: f64, est: &Estimate) -> Guidance {
        let input = self.manual_input().unwrap_or(ManualInput {
            z: 0.5,
            ..ManualInput::default()
        });
        if self.landed {
            if input.z < 0.8 {
                return self.idle_on_ground(est.position);
            }
            self.landed = false;
        }
        let (s, c) = self.yaw.sin_cos();
        let vmax = self.params.manual_speed;
        let v = V3::new(
            (input.x * c - input.y * s) * vmax,
            (input.x * s + input.y * c) * vmax,
            -(input.z - 0.5) * 2.0 * if input.z > 0.5 { VZ_UP } else { VZ_DOWN },
        );
        self.yaw += input.r * 1.0 * dt;
        let position = self.integrate_velocity(dt, est, v);
        Guidance {
            setpoint: Some(PositionSetpoint {
                position,
                velocity: v,
                acceleration: V3::zeros(),
                yaw: self.yaw,
            }),
            thrust_limit: None,
        }
    }

    pub(in crate::commander) fn fly_sticks(&mut self, dt: f64, est: &Estimate) -> Guidance {
        let Some(input) = self.manual_input() else {
            return self.fly_hold(self.now, est);
        };
        if self.landed {
            if input.z < 0.6 {
                return self.idle_on_ground(est.position);
            }
            self.landed = false;
        }
        self.yaw += input.r * 1.0 * dt;
        let (s, c) = self.yaw.sin_cos();
        let tilt = self.params.manual_tilt.tan() * 9.80665;
        let a_h = V3::new(
            (input.x * c - input.y * s) * tilt,
            (input.x * s + input.y * c) * tilt,
            0.0,
        );
        let sp = if self.mode == FlightMode::Altitude {
            // Throttle is the climb rate; the height is held when centred.
            let vz = -(input.z - 0.5) * 2.0 * if input.z > 0.5 { VZ_UP } else { VZ_DOWN };
            let mut p = est.position;
            p[2] = self.integrate_velocity(dt, est, V3::new(0.0, 0.0, vz))[2];
            PositionSetpoint {
                position: p,
                velocity: V3::new(est.velocity[0], est.velocity[1], vz),
                acceleration: a_h,
                yaw: self.yaw,
            }
        } else {
            // Throttle is the collective through the thrust curve: hover at MPC_THR_HOVER.
            let mass = self.weight / 9.80665;
            let collective = self.collective_of(input.z);
            let az = 9.80665 - collective.min(self.max_collective) / mass;
            PositionSetpoint {
                position: est.position,
                velocity: est.velocity,
                acceleration: a_h + V3::new(0.0, 0.0, az),
                yaw: self.yaw,
            }
        };
        Guidance {
            setpoint: Some(sp),
            thrust_limit: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::commander::test_support::Bench;
    use crate::commander::{FlightMode, ManualInput, Outcome, Request, V3};

    fn sticks(x: f64, y: f64, z: f64, r: f64) -> Request {
        Request::Manual(ManualInput { x, y, z, r })
    }

    #[test]
    fn position_mode_flies_the_stick_velocity_and_holds_when_centred() {
        let mut b = Bench::hovering(3.0);
        b.ask(sticks(0.0, 0.0, 0.5, 0.0));
        assert_eq!(
            b.ask(Request::SetMode(FlightMode::Position)),
            Outcome::Accepted
        );
        for _ in 0..200 {
            b.ask(sticks(1.0, 0.0, 0.5, 0.0));
            b.tick();
        }
        // Full forward: manual_speed north (the heading is north).
        assert!(
            (b.est.velocity - V3::new(5.0, 0.0, 0.0)).norm() < 1e-9,
            "{}",
            b.est.velocity
        );
        for _ in 0..100 {
            b.ask(sticks(0.0, 0.0, 0.5, 0.0));
            b.tick();
        }
        let here = b.est.position;
        for _ in 0..100 {
            b.ask(sticks(0.0, 0.0, 0.5, 0.0));
            b.tick();
        }
        assert!((b.est.position - here).norm() < 1e-9, "centred: held");
        assert!((b.height() - 3.0).abs() < 1e-6);
    }

    #[test]
    fn altitude_mode_climbs_with_the_throttle_and_tilts_with_the_sticks() {
        let mut b = Bench::hovering(3.0);
        assert!(
            matches!(
                b.ask(Request::SetMode(FlightMode::Altitude)),
                Outcome::Denied(_)
            ),
            "no stick input yet"
        );
        b.ask(sticks(0.0, 0.0, 0.5, 0.0));
        b.ask(Request::SetMode(FlightMode::Altitude));
        for _ in 0..100 {
            b.ask(sticks(0.0, 1.0, 1.0, 0.0));
            b.tick();
        }
        let sp = b.c.setpoint();
        assert!(
            (sp.velocity[2] + 1.5).abs() < 1e-9,
            "full throttle climbs at VZ_UP"
        );
        // Full right: the tilt limit's acceleration east.
        let a = b.c.params_mut().manual_tilt.tan() * 9.80665;
        assert!((sp.acceleration[1] - a).abs() < 1e-9, "{}", sp.acceleration);
        assert!(b.height() > 4.4, "climbed: {}", b.height());
    }

    #[test]
    fn lost_sticks_hold() {
        let mut b = Bench::hovering(3.0);
        b.ask(sticks(0.0, 0.0, 0.5, 0.0));
        b.ask(Request::SetMode(FlightMode::Stabilized));
        let took = b.run_until(5.0, |b| b.c.mode() == FlightMode::Hold);
        assert!(took.is_some_and(|t| (t - 1.0).abs() < 0.02), "{took:?}");
        assert!(b.c.manual_lost());
    }
}
