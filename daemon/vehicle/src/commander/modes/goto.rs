//! The guided go-to (DO_REPOSITION, flown in Hold as PX4 does; armed on the ground, after a
//! take-off to the target's height) and the speed change
//! (DO_CHANGE_SPEED): legs to a target, passing through a waypoint towards the next one at a
//! speed that falls with the turn.

use t3_core::Estimate;

use crate::commander::leg::Leg;
use crate::commander::{Commander, FlightMode, Guidance, Outcome, SpeedChange, V3};

impl Commander {
    /// Go to `target` (local NED) and hold there; a NaN component keeps the present one, all
    /// NaN is a pause.
    pub(in crate::commander) fn reposition(
        &mut self,
        target: V3,
        speed: Option<f64>,
        yaw: Option<f64>,
        est: &Estimate,
    ) -> Outcome {
        if !self.armed {
            return Outcome::Denied("Reposition denied: disarmed".into());
        }
        if self.landed {
            // Armed on the ground, as PX4's navigator does: take off (to the target's height
            // above home, at least MIS_TAKEOFF_ALT), then go there. A pause has nothing to do.
            if target.iter().all(|c| !c.is_finite()) {
                return Outcome::Accepted;
            }
            let base = self.home.map_or(est.position[2], |h| h[2]);
            self.start_takeoff(base - target[2], est);
            self.then_go = Some((target, speed, yaw));
            return Outcome::Accepted;
        }
        let here = self.sp.position;
        let t = V3::new(
            if target[0].is_finite() {
                target[0]
            } else {
                here[0]
            },
            if target[1].is_finite() {
                target[1]
            } else {
                here[1]
            },
            if target[2].is_finite() {
                target[2]
            } else {
                here[2]
            },
        );
        if let Some(y) = yaw {
            self.yaw = y;
        }
        if let Some(s) = speed {
            self.speed = Some(s);
        }
        self.mode = FlightMode::Hold;
        self.land_from = None;
        self.takeoff_from = None;
        // All NaN: a pause where it is now.
        let target = if target.iter().all(|c| !c.is_finite()) {
            est.position
        } else {
            t
        };
        self.leg = Some(Leg::new(here, target, self.now, self.cruise()).joining(self.sp.velocity));
        Outcome::Accepted
    }

    /// A new horizontal speed; the leg in progress goes on at it.
    pub(in crate::commander) fn change_speed(&mut self, change: SpeedChange) -> Outcome {
        let v = match change {
            SpeedChange::Keep => return Outcome::Accepted,
            SpeedChange::Default => {
                self.speed = None;
                self.cruise()
            }
            SpeedChange::To(v) if v.is_finite() && v > 0.0 && v <= 20.0 => {
                self.speed = Some(v);
                v
            }
            SpeedChange::To(_) => {
                return Outcome::Denied("Speed change denied: out of range".into());
            }
        };
        // The leg in progress goes on at the new speed.
        if let Some(l) = self.leg {
            let from = self.sp.position;
            let d = l.to - from;
            let v0 = if d.norm() > 1e-6 {
                self.sp.velocity.dot(&(d / d.norm())).max(0.0)
            } else {
                0.0
            };
            self.leg =
                Some(Leg::with_speeds(from, l.to, self.now, v, v0, l.v1).joining(self.sp.velocity));
        }
        Outcome::Accepted
    }

    /// Moves along a leg to `target`, starting a new leg when the target changes.
    pub(in crate::commander) fn go_to(&mut self, now: f64, target: V3) -> Guidance {
        self.go_through(now, target, None)
    }

    /// As [`Self::go_to`]; with `next`, the waypoint is passed through towards it: the leg
    /// ends at a speed that falls with the turn (full for straight on, a quarter at 90°, none
    /// for a reversal), and every leg starts at the speed the setpoint has along it.
    pub(in crate::commander) fn go_through(
        &mut self,
        now: f64,
        target: V3,
        next: Option<V3>,
    ) -> Guidance {
        let new = self.leg.is_none_or(|l| (l.to - target).norm() > 1e-3);
        if new {
            let from = self.sp.position;
            let d = target - from;
            let cruise = self.cruise();
            let (v0, v1) = if d.norm() > 1e-6 {
                let u = d / d.norm();
                let v0 = self.sp.velocity.dot(&u).max(0.0);
                let v1 = next
                    .map(|n| n - target)
                    .filter(|e| e.norm() > 1e-6)
                    .map_or(0.0, |e| {
                        let c = u.dot(&(e / e.norm()));
                        cruise * (0.5 * (1.0 + c)).powi(2)
                    });
                (v0, v1)
            } else {
                (0.0, 0.0)
            };
            self.leg =
                Some(Leg::with_speeds(from, target, now, cruise, v0, v1).joining(self.sp.velocity));
        }
        let (sp, _) = self.follow_leg(now);
        Guidance {
            setpoint: Some(sp),
            thrust_limit: None,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use crate::commander::test_support::Bench;
    use crate::commander::{FlightMode, Outcome, Request, SpeedChange, V3};

    /// Repositions to `target` and flies until it is at `expect` and still: how long it took.
    fn fly_to(b: &mut Bench, target: V3, expect: V3) -> f64 {
        assert_eq!(
            b.ask(Request::Reposition {
                target,
                speed: None,
                yaw: None
            }),
            Outcome::Accepted
        );
        b.run_until(60.0, |b| {
            (b.est.position - expect).norm() < 1e-3 && b.est.velocity.norm() < 1e-6
        })
        .unwrap()
    }

    #[test]
    fn a_reposition_flies_there_at_the_cruise_speed_and_holds() {
        let mut b = Bench::hovering(5.0);
        let target = V3::new(30.0, 0.0, -5.0);
        let mut vmax = 0.0f64;
        let took = fly_to(&mut b, target, target);
        assert_eq!(b.c.mode(), FlightMode::Hold);
        // 30 m at 5 m/s with 1.5 m/s² ramps: 6 s of cruise plus 3.3 s of ramps.
        assert!((took - (30.0 / 5.0 + 5.0 / 1.5)).abs() < 0.1, "{took} s");
        b.ask(Request::Reposition {
            target: V3::new(0.0, 0.0, -5.0),
            speed: Some(2.0),
            yaw: None,
        });
        for _ in 0..2000 {
            b.tick();
            vmax = vmax.max(b.est.velocity.norm());
        }
        assert!((vmax - 2.0).abs() < 1e-6, "at the speed asked for: {vmax}");
    }

    #[test]
    fn nan_components_keep_the_present_ones() {
        let mut b = Bench::hovering(5.0);
        // y stays 0, z stays at the 5 m it holds.
        let took = fly_to(
            &mut b,
            V3::new(10.0, f64::NAN, f64::NAN),
            V3::new(10.0, 0.0, -5.0),
        );
        assert!(took > 2.0, "{took} s");
        // All NaN: a pause where it is.
        let here = b.est.position;
        fly_to(&mut b, V3::repeat(f64::NAN), here);
    }

    #[test]
    fn a_speed_change_applies_to_the_leg_in_progress() {
        let mut b = Bench::hovering(5.0);
        b.ask(Request::Reposition {
            target: V3::new(200.0, 0.0, -5.0),
            speed: None,
            yaw: None,
        });
        b.run(10.0);
        assert!((b.est.velocity[0] - 5.0).abs() < 1e-6);
        assert_eq!(
            b.ask(Request::ChangeSpeed(SpeedChange::To(2.0))),
            Outcome::Accepted
        );
        // The change is blended in (at most BLEND_ACCEL on top of the profile): 9 s for 3 m/s.
        b.run(9.5);
        assert!(
            (b.est.velocity[0] - 2.0).abs() < 1e-6,
            "{}",
            b.est.velocity[0]
        );
        assert!(matches!(
            b.ask(Request::ChangeSpeed(SpeedChange::To(f64::INFINITY))),
            Outcome::Denied(_)
        ));
        assert!(matches!(
            b.ask(Request::ChangeSpeed(SpeedChange::To(25.0))),
            Outcome::Denied(_)
        ));
        b.ask(Request::ChangeSpeed(SpeedChange::Default));
        b.run(9.5);
        assert!(
            (b.est.velocity[0] - 5.0).abs() < 1e-6,
            "back to the cruise speed"
        );
    }

    #[test]
    fn a_reposition_armed_on_the_ground_takes_off_then_goes() {
        let mut b = Bench::new();
        let target = V3::new(10.0, 0.0, -6.0);
        let go = Request::Reposition {
            target,
            speed: None,
            yaw: None,
        };
        assert!(matches!(b.ask(go.clone()), Outcome::Denied(_)), "disarmed");
        b.ask(Request::Arm { force: false });
        // MAVSDK's goto_location: Hold first (which stops a take-off on the ground), then
        // DO_REPOSITION.
        b.ask(Request::Takeoff { altitude: f64::NAN });
        b.run(1.0);
        b.ask(Request::SetMode(FlightMode::Hold));
        assert_eq!(b.ask(go), Outcome::Accepted);
        assert_eq!(b.c.mode(), FlightMode::Takeoff);
        // Straight up first: no horizontal move until at the target's height.
        let mut drift = 0.0f64;
        b.run_until(30.0, |b| {
            drift = drift.max(b.est.position.xy().norm());
            b.c.mode() == FlightMode::Hold
        })
        .expect("the take-off ends");
        assert!(drift < 1e-9, "moved {drift} m while climbing");
        assert!((b.height() - 6.0).abs() < 0.2, "{} m", b.height());
        b.run_until(30.0, |b| (b.est.position - target).norm() < 1e-3)
            .expect("then flies to the target");
        assert_eq!(b.c.mode(), FlightMode::Hold);
        // A target below MIS_TAKEOFF_ALT: the take-off goes to it, then down to the target.
        let mut b = Bench::new();
        b.ask(Request::Arm { force: false });
        let low = V3::new(0.0, 5.0, -1.0);
        b.ask(Request::Reposition {
            target: low,
            speed: None,
            yaw: None,
        });
        let mut top = 0.0f64;
        b.run_until(30.0, |b| {
            top = top.max(b.height());
            (b.est.position - low).norm() < 1e-3
        })
        .expect("reaches the low target");
        assert!((top - 2.5).abs() < 0.25, "climbed to {top} m first");
        // A pause on the ground: nothing to do.
        let mut b = Bench::new();
        b.ask(Request::Arm { force: false });
        assert_eq!(
            b.ask(Request::Reposition {
                target: V3::repeat(f64::NAN),
                speed: None,
                yaw: None
            }),
            Outcome::Accepted
        );
        b.run(2.0);
        assert!(b.c.landed() && b.c.mode() == FlightMode::Hold);
    }
}
