//! Return (PX4 Auto.RTL): climb to RTL_RETURN_ALT above home from where braking ends, cruise to
//! the nearest of home and the rally points, land there.

use t3_core::Estimate;

use crate::commander::leg::stopping_offset;
use crate::commander::{Commander, Guidance, V3};

/// The phases of Return.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(in crate::commander) enum ReturnPhase {
    /// To the return height, from where the setpoint brakes to a stop (fixed when it starts).
    Climb(Option<V3>),
    Cruise,
    Land,
}

impl Commander {
    pub(in crate::commander) fn fly_return(
        &mut self,
        now: f64,
        est: &Estimate,
        thrust: f64,
    ) -> Guidance {
        let (Some(base), Some(target)) = (self.home, self.return_point(&est.position)) else {
            return self.fly_hold(now, est);
        };
        let home = target;
        // The return height is above home, wherever it lands.
        let return_z = base[2] - self.params.return_altitude;
        let p = self.sp.position;
        match self.ret {
            ReturnPhase::Climb(from) => {
                let stop = from.unwrap_or_else(|| {
                    let v = V3::new(self.sp.velocity[0], self.sp.velocity[1], 0.0);
                    p + stopping_offset(&v)
                });
                self.ret = ReturnPhase::Climb(Some(stop));
                let target = V3::new(stop[0], stop[1], stop[2].min(return_z));
                let g = self.go_to(now, target);
                if self.leg.is_some_and(|l| l.eval(now).3) {
                    self.ret = ReturnPhase::Cruise;
                    self.leg = None;
                }
                g
            }
            ReturnPhase::Cruise => {
                let target = V3::new(home[0], home[1], p[2]);
                let g = self.go_to(now, target);
                if self.leg.is_some_and(|l| l.eval(now).3)
                    && (est.position.xy() - home.xy()).norm() < 1.0
                {
                    self.ret = ReturnPhase::Land;
                    self.land_from = Some((now, self.sp.position));
                    self.ground_contact = false;
                    self.detector.reset();
                }
                g
            }
            ReturnPhase::Land => self.fly_land(now, est, thrust),
        }
    }

    /// Where Return goes: the nearest (horizontally) of home and the rally points.
    pub(in crate::commander) fn return_point(&self, from: &V3) -> Option<V3> {
        let home = self.home?;
        let rally = self
            .fence
            .as_ref()
            .map_or(&[][..], |(_, _, r)| r.as_slice());
        Some(
            std::iter::once(home)
                .chain(rally.iter().copied())
                .min_by(|a, b| {
                    (a.xy() - from.xy())
                        .norm()
                        .total_cmp(&(b.xy() - from.xy()).norm())
                })
                .unwrap_or(home),
        )
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use crate::commander::test_support::Bench;
    use crate::commander::{FlightMode, Outcome, Request, V3};

    #[test]
    fn climbs_to_the_return_altitude_cruises_home_and_lands() {
        let mut b = Bench::hovering(4.0);
        b.c.params_mut().return_altitude = 12.0;
        b.ask(Request::Reposition {
            target: V3::new(40.0, 30.0, -4.0),
            speed: None,
            yaw: None,
        });
        b.run(25.0);
        assert_eq!(
            b.ask(Request::SetMode(FlightMode::Return)),
            Outcome::Accepted
        );
        // The climb comes first, over the point where it stopped.
        b.run_until(30.0, |b| b.height() > 12.0 - 1e-3).unwrap();
        assert!(
            (b.est.position.xy() - V3::new(40.0, 30.0, 0.0).xy()).norm() < 0.1,
            "climbs where it is: {}",
            b.est.position
        );
        let mut lowest_in_cruise = f64::INFINITY;
        b.run_until(60.0, |b| {
            lowest_in_cruise = lowest_in_cruise.min(b.height());
            b.est.position.xy().norm() < 0.5
        })
        .unwrap();
        assert!(
            lowest_in_cruise > 12.0 - 1e-3,
            "cruises at the return altitude"
        );
        b.run_until(60.0, |b| !b.c.armed())
            .expect("lands and disarms");
        assert!(
            b.est.position.xy().norm() < 1.0,
            "at home: {}",
            b.est.position
        );
        assert!(b.c.landed());
    }

    #[test]
    fn already_higher_it_returns_at_its_height() {
        let mut b = Bench::hovering(15.0);
        b.c.params_mut().return_altitude = 10.0;
        b.ask(Request::Reposition {
            target: V3::new(20.0, 0.0, -15.0),
            speed: None,
            yaw: None,
        });
        b.run(15.0);
        b.ask(Request::SetMode(FlightMode::Return));
        let (mut lowest, mut highest) = (f64::INFINITY, 0.0f64);
        b.run_until(60.0, |b| {
            lowest = lowest.min(b.height());
            highest = highest.max(b.height());
            b.est.position.xy().norm() < 0.5
        })
        .unwrap();
        assert!(
            (highest - 15.0).abs() < 0.05 && (lowest - 15.0).abs() < 0.05,
            "{lowest}..{highest} m"
        );
    }

    #[test]
    fn return_is_denied_on_the_ground() {
        let mut b = Bench::new();
        assert!(matches!(
            b.ask(Request::SetMode(FlightMode::Return)),
            Outcome::Denied(_)
        ));
        b.ask(Request::Arm { force: false });
        assert!(matches!(
            b.ask(Request::SetMode(FlightMode::Return)),
            Outcome::Denied(_)
        ));
    }
}
