//! Take-off (PX4 Auto.Takeoff): the spool-up with the collective capped, then a climb at
//! [`CLIMB_RATE`] to the altitude asked for above home (in the air: to it, never by it again),
//! then Hold. Asked for while disarmed, it waits for the arming (QGroundControl's order).

use t3_core::Estimate;

use crate::commander::leg::Leg;
use crate::commander::{Commander, FlightMode, Guidance, Outcome, SPOOL_UP, V3, hold_at};

/// Climb rate of a take-off, m/s.
const CLIMB_RATE: f64 = 1.0;

impl Commander {
    /// A take-off to `altitude` m above home (NaN: MIS_TAKEOFF_ALT).
    pub(in crate::commander) fn takeoff_request(
        &mut self,
        altitude: f64,
        est: &Estimate,
    ) -> Outcome {
        if !self.armed {
            if !est.healthy {
                return Outcome::Denied("Takeoff denied: estimator not ready".into());
            }
            // Armed next (QGroundControl's order): remember the altitude.
            self.takeoff_from = Some((f64::INFINITY, est.position, altitude));
            self.mode = FlightMode::Takeoff;
            return Outcome::Accepted;
        }
        self.start_takeoff(altitude, est);
        Outcome::Accepted
    }

    pub(in crate::commander) fn start_takeoff(&mut self, altitude: f64, est: &Estimate) {
        // Below MIS_TAKEOFF_ALT (the least clearance a take-off gives) it is raised to it, as
        // PX4's navigator does, and says so.
        let least = self.params.takeoff_altitude;
        let alt = if !altitude.is_finite() {
            least
        } else if altitude < least - 0.1 {
            self.tell("Take-off altitude raised to MIS_TAKEOFF_ALT");
            least
        } else {
            altitude.clamp(least, 100.0)
        };
        let (from, climb) = if self.landed {
            (est.position, alt)
        } else {
            // In the air the altitude is above home, as on the ground: climb to it, never by
            // it again; already higher, hold the height (PX4's navigator does the same).
            let from = self.sp.position;
            let base = self.home.map_or(from[2], |h| h[2]);
            (from, (from[2] - (base - alt)).max(0.0))
        };
        self.takeoff_from = Some((self.now.max(self.arm_time + SPOOL_UP), from, climb));
        self.leg = None;
        self.mode = FlightMode::Takeoff;
    }

    pub(in crate::commander) fn fly_takeoff(&mut self, now: f64, est: &Estimate) -> Guidance {
        let Some((t0, from, alt)) = self.takeoff_from else {
            self.mode = FlightMode::Hold;
            return self.fly_hold(now, est);
        };
        let spooling = now < self.arm_time + SPOOL_UP;
        let climbed = ((now - t0) * CLIMB_RATE).clamp(0.0, alt);
        if climbed > 0.3 {
            self.landed = false;
        }
        let mut sp = hold_at(from - V3::new(0.0, 0.0, climbed), self.yaw);
        if climbed < alt {
            sp.velocity[2] = if now > t0 { -CLIMB_RATE } else { 0.0 };
        } else if (est.position[2] - sp.position[2]).abs() < 0.2 {
            self.takeoff_from = None;
            self.leg = Some(Leg::new(sp.position, sp.position, now, 1.0));
            self.mode = FlightMode::Hold;
            // A reposition asked for on the ground: flown now.
            if let Some((target, speed, yaw)) = self.then_go.take() {
                self.sp = sp;
                let _ = self.reposition(target, speed, yaw, est);
            }
        }
        Guidance {
            setpoint: Some(sp),
            thrust_limit: (spooling || now < t0).then_some(0.3 * self.weight),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::CLIMB_RATE;
    use crate::commander::test_support::{Bench, DT, WEIGHT};
    use crate::commander::{FlightMode, Outcome, Request, SPOOL_UP};

    #[test]
    fn spools_up_on_the_ground_then_climbs_at_the_climb_rate_and_holds() {
        let mut b = Bench::new();
        assert_eq!(b.ask(Request::Arm { force: false }), Outcome::Accepted);
        assert_eq!(b.ask(Request::Takeoff { altitude: 5.0 }), Outcome::Accepted);
        assert_eq!(b.c.mode(), FlightMode::Takeoff);
        // The spool-up: the collective capped at 0.3 of the weight, still on the ground.
        b.run(SPOOL_UP - 2.0 * DT);
        assert_eq!(b.last.thrust_limit, Some(0.3 * WEIGHT));
        assert!(b.height() < 1e-9 && b.c.landed());
        let took = b
            .run_until(20.0, |b| b.c.mode() == FlightMode::Hold)
            .unwrap();
        assert!((b.height() - 5.0).abs() < 0.05, "at {} m", b.height());
        assert!(!b.c.landed());
        // 5 m at 1 m/s after the spool-up, give or take the ticks.
        assert!((took - 5.0 / CLIMB_RATE).abs() < 0.1, "climbed in {took} s");
        b.run(2.0);
        assert!((b.height() - 5.0).abs() < 0.05, "holds: {} m", b.height());
    }

    #[test]
    fn without_an_altitude_it_climbs_to_mis_takeoff_alt() {
        let mut b = Bench::new();
        b.c.params_mut().takeoff_altitude = 3.5;
        b.ask(Request::Arm { force: false });
        b.ask(Request::Takeoff { altitude: f64::NAN });
        b.run_until(20.0, |b| b.c.mode() == FlightMode::Hold)
            .unwrap();
        assert!((b.height() - 3.5).abs() < 0.05, "at {} m", b.height());
    }

    #[test]
    fn below_mis_takeoff_alt_it_climbs_to_mis_takeoff_alt_and_says_so() {
        let mut b = Bench::new();
        b.ask(Request::Arm { force: false });
        let told = b.c.events().count();
        b.ask(Request::Takeoff { altitude: 1.0 });
        assert_eq!(
            b.c.events().since(told).last(),
            Some("Take-off altitude raised to MIS_TAKEOFF_ALT")
        );
        b.run_until(20.0, |b| b.c.mode() == FlightMode::Hold)
            .unwrap();
        assert!((b.height() - 2.5).abs() < 0.05, "at {} m", b.height());
    }

    #[test]
    fn asked_before_arming_it_climbs_once_armed() {
        // QGroundControl's order: take-off first, then arm.
        let mut b = Bench::new();
        assert_eq!(b.ask(Request::Takeoff { altitude: 4.0 }), Outcome::Accepted);
        b.run(1.0);
        assert!(!b.c.armed() && b.height() < 1e-9);
        b.ask(Request::Arm { force: false });
        assert_eq!(b.c.mode(), FlightMode::Takeoff);
        b.run_until(20.0, |b| b.c.mode() == FlightMode::Hold)
            .unwrap();
        assert!((b.height() - 4.0).abs() < 0.05);
    }

    #[test]
    fn in_the_air_it_climbs_to_the_altitude_never_by_it() {
        let mut b = Bench::hovering(6.0);
        b.ask(Request::Takeoff { altitude: 8.0 });
        b.run_until(20.0, |b| b.c.mode() == FlightMode::Hold)
            .unwrap();
        assert!((b.height() - 8.0).abs() < 0.05, "to 8 m: {}", b.height());
        // Lower than it is: it holds its height.
        b.ask(Request::Takeoff { altitude: 3.0 });
        b.run(3.0);
        assert!((b.height() - 8.0).abs() < 0.05, "stays: {}", b.height());
    }

    #[test]
    fn unhealthy_estimator_denies_a_takeoff_before_arming() {
        let mut b = Bench::new();
        b.est.healthy = false;
        assert!(matches!(
            b.ask(Request::Takeoff { altitude: 5.0 }),
            Outcome::Denied(_)
        ));
        assert_eq!(b.c.mode(), FlightMode::Hold);
    }
}
