//! Arming and disarming. Arming takes home and the heading where the vehicle stands and goes on
//! into the mode asked for before it (QGroundControl's take-off arms after asking); disarming is
//! refused in the air unless forced. The pre-arm checks are the flight loop's
//! (`crate::preflight`), not the commander's.

use t3_core::Estimate;

use super::{Commander, FlightMode, Outcome, hold_at};

impl Commander {
    /// Arms at the present estimate (a forced arming skipped the pre-arm checks, and the
    /// flight loop said so).
    pub(super) fn arm(&mut self, est: &Estimate) -> Outcome {
        if self.armed {
            return Outcome::Accepted;
        }
        self.armed = true;
        self.arm_time = self.now;
        self.idle_since = self.now;
        self.flown = false;
        // Keep the heading it has.
        let (_, _, heading) = est.q_fp.euler_angles();
        self.yaw = heading;
        self.yaw_out = heading;
        self.home = Some(est.position);
        self.sp = hold_at(est.position, self.yaw);
        self.leg = None;
        self.landed = true;
        self.detector.reset();
        match self.mode {
            // Take-off asked for while disarmed (QGroundControl arms after it): climb.
            FlightMode::Takeoff => {
                let alt = self.takeoff_from.map_or(f64::NAN, |t| t.2);
                self.start_takeoff(alt, est);
            }
            FlightMode::Mission
            | FlightMode::Offboard
            | FlightMode::Manual
            | FlightMode::Stabilized
            | FlightMode::Altitude
            | FlightMode::Position => {}
            _ => self.mode = FlightMode::Hold,
        }
        Outcome::Accepted
    }

    /// Disarms on request: refused in the air unless `force`.
    pub(super) fn disarm_request(&mut self, force: bool) -> Outcome {
        if !self.armed {
            return Outcome::Accepted;
        }
        if !force && !self.landed {
            return Outcome::Denied("Disarming denied: not landed".into());
        }
        self.disarm();
        Outcome::Accepted
    }

    pub(in crate::commander) fn disarm(&mut self) {
        self.armed = false;
        self.lost_offboard = false;
        self.lost_manual = false;
        self.takeoff_from = None;
        self.land_from = None;
        self.then_go = None;
        self.lifted = None;
        self.leg = None;
        self.ground_contact = false;
        self.landed = true;
        self.mode = FlightMode::Hold;
    }
}

#[cfg(test)]
mod tests {
    use crate::commander::test_support::Bench;
    use crate::commander::{FlightMode, Outcome, Request, V3};

    #[test]
    fn arming_takes_home_and_the_heading_where_it_stands() {
        let mut b = Bench::new();
        b.est.position = V3::new(3.0, -2.0, 0.0);
        b.est.q_fp = nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, 1.2);
        assert_eq!(b.c.home(), None);
        assert_eq!(b.ask(Request::Arm { force: false }), Outcome::Accepted);
        assert!(b.c.armed() && b.c.landed());
        assert_eq!(b.c.home(), Some(V3::new(3.0, -2.0, 0.0)));
        b.tick();
        assert!(
            (b.c.setpoint().yaw - 1.2).abs() < 1e-12,
            "keeps its heading"
        );
        assert_eq!(
            b.ask(Request::Arm { force: false }),
            Outcome::Accepted,
            "again: no-op"
        );
    }

    #[test]
    fn disarming_in_the_air_needs_force() {
        let mut b = Bench::hovering(3.0);
        assert!(matches!(
            b.ask(Request::Disarm { force: false }),
            Outcome::Denied(_)
        ));
        assert!(b.c.armed());
        assert_eq!(b.ask(Request::Disarm { force: true }), Outcome::Accepted);
        assert!(!b.c.armed());
        assert_eq!(b.c.mode(), FlightMode::Hold);
        assert_eq!(b.tick().setpoint, None, "disarmed: no setpoint");
    }

    #[test]
    fn armed_on_the_ground_without_a_take_off_it_disarms_after_com_disarm_prflt() {
        let mut b = Bench::new();
        assert_eq!(b.c.params_mut().disarm_preflight, 10.0, "PX4's default");
        b.ask(Request::Arm { force: false });
        let told = b.c.events().count();
        let took = b.run_until(30.0, |b| !b.c.armed()).expect("disarms");
        assert!((took - 10.0).abs() < 0.02, "after {took} s");
        assert_eq!(
            b.c.events().since(told).last(),
            Some("Disarmed: no take-off within COM_DISARM_PRFLT")
        );
        // A command that asks it to fly restarts the wait.
        let mut b = Bench::new();
        b.ask(Request::Arm { force: false });
        b.run(8.0);
        b.ask(Request::SetMode(FlightMode::Hold));
        b.run(8.0);
        assert!(b.c.armed(), "8 s after the Hold");
        b.run(2.1);
        assert!(!b.c.armed());
        // Flown and landed by hand (Position, throttle down), it does not apply; nor at 0.
        let mut b = Bench::hovering(3.0);
        b.run(12.0);
        assert!(b.c.armed());
        let mut b = Bench::new();
        b.c.params_mut().disarm_preflight = 0.0;
        b.ask(Request::Arm { force: false });
        b.run(30.0);
        assert!(b.c.armed(), "COM_DISARM_PRFLT 0: never");
    }

    #[test]
    fn armed_in_a_stick_mode_it_stays_in_it() {
        let mut b = Bench::new();
        b.ask(Request::Manual(crate::commander::ManualInput {
            z: 0.0,
            ..Default::default()
        }));
        b.ask(Request::SetMode(FlightMode::Position));
        b.ask(Request::Arm { force: false });
        assert_eq!(b.c.mode(), FlightMode::Position);
        // Return chosen while disarmed is not flown on arming: Hold.
        let mut b = Bench::new();
        b.ask(Request::SetMode(FlightMode::Hold));
        b.ask(Request::Arm { force: false });
        assert_eq!(b.c.mode(), FlightMode::Hold);
    }
}
