//! Land (PX4 Auto.Land): down at [`LAND_SPEED`] from where the setpoint is, the collective capped
//! once the ground is touched, and the auto-disarm when the land detector says landed.

use t3_core::Estimate;
use t3_core::position_control::PositionSetpoint;

use crate::commander::{Commander, FlightMode, Guidance, Outcome, V3};

/// Descent rate of a landing, m/s.
const LAND_SPEED: f64 = 0.7;

impl Commander {
    /// Land where it is.
    pub(in crate::commander) fn land_request(&mut self, est: &Estimate) -> Outcome {
        if !self.armed {
            return Outcome::Denied("Land denied: disarmed".into());
        }
        self.start_land(est);
        Outcome::Accepted
    }

    pub(in crate::commander) fn start_land(&mut self, est: &Estimate) {
        let from = if self.landed {
            est.position
        } else {
            self.sp.position
        };
        self.land_from = Some((self.now, from));
        self.ground_contact = false;
        self.detector.reset();
        self.leg = None;
        self.mode = FlightMode::Land;
    }

    pub(in crate::commander) fn fly_land(
        &mut self,
        now: f64,
        est: &Estimate,
        thrust: f64,
    ) -> Guidance {
        let (t0, from) = *self.land_from.get_or_insert((now, self.sp.position));
        let sp = PositionSetpoint {
            position: from + V3::new(0.0, 0.0, LAND_SPEED * (now - t0)),
            velocity: V3::new(0.0, 0.0, LAND_SPEED),
            acceleration: V3::zeros(),
            yaw: self.yaw,
        };
        if sp.position[2] - est.position[2] > 0.3 && est.velocity[2] < 0.15 {
            self.ground_contact = true;
        }
        if self
            .detector
            .update(now, &est.velocity, thrust, self.weight)
        {
            // Landed: disarm (PX4's auto-disarm after landing).
            self.landed = true;
            self.disarm();
            return Guidance {
                setpoint: None,
                thrust_limit: None,
            };
        }
        Guidance {
            setpoint: Some(sp),
            thrust_limit: self.ground_contact.then_some(0.3 * self.weight),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::LAND_SPEED;
    use crate::commander::test_support::{Bench, WEIGHT};
    use crate::commander::{FlightMode, Outcome, Request};

    #[test]
    fn descends_at_the_land_speed_touches_down_and_disarms() {
        let mut b = Bench::hovering(5.0);
        assert_eq!(b.ask(Request::Land), Outcome::Accepted);
        assert_eq!(b.c.mode(), FlightMode::Land);
        b.run(2.0);
        assert!(
            (b.est.velocity[2] - LAND_SPEED).abs() < 1e-9,
            "descending at {} m/s",
            b.est.velocity[2]
        );
        let took = b.run_until(20.0, |b| !b.c.armed()).expect("disarms");
        // 5 m at 0.7 m/s, then contact (0.3 m below), the capped collective and 0.5 s still.
        assert!(
            took > 3.0 - 2.0 && took < 5.0 / LAND_SPEED - 2.0 + 1.5,
            "{took} s"
        );
        assert!(b.c.landed() && b.height() < 1e-9);
        assert_eq!(b.c.mode(), FlightMode::Hold);
    }

    #[test]
    fn after_ground_contact_the_collective_is_capped() {
        let mut b = Bench::hovering(1.0);
        b.ask(Request::Land);
        b.run_until(10.0, |b| b.last.thrust_limit.is_some())
            .expect("ground contact caps the collective");
        assert_eq!(b.last.thrust_limit, Some(0.3 * WEIGHT));
        assert!(b.height() < 1e-9, "on the ground when capped");
    }

    #[test]
    fn land_is_denied_disarmed() {
        let mut b = Bench::new();
        assert!(matches!(b.ask(Request::Land), Outcome::Denied(_)));
        assert!(matches!(
            b.ask(Request::SetMode(FlightMode::Land)),
            Outcome::Denied(_)
        ));
    }
}
