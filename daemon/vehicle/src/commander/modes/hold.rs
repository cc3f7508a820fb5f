//! Hold (PX4 Auto.Loiter): the setpoint brakes to a stop and stays, where braking ends; on the
//! ground, idle.

use t3_core::Estimate;

use crate::commander::leg::{Leg, stopping_offset};
use crate::commander::{Commander, Guidance, V3};

impl Commander {
    pub(in crate::commander) fn fly_hold(&mut self, now: f64, est: &Estimate) -> Guidance {
        if self.landed {
            return self.idle_on_ground(self.home.unwrap_or(est.position));
        }
        let (sp, _) = self.follow_leg(now);
        Guidance {
            setpoint: Some(sp),
            thrust_limit: None,
        }
    }

    /// A leg that stops the setpoint and holds (a hold, a pause, a failsafe): from `from` to `to`,
    /// or, while moving, to where braking at [`ACCEL`] from the setpoint's velocity ends beyond
    /// `to` — as PX4 holds where the vehicle comes to a stop, not where the command found it.
    pub(in crate::commander) fn stop_at(&self, from: V3, to: V3, now: f64) -> Leg {
        let v = self.sp.velocity;
        let to = to + stopping_offset(&v);
        let d = to - from;
        let v0 = if d.norm() > 1e-6 {
            v.dot(&(d / d.norm())).max(0.0)
        } else {
            0.0
        };
        Leg::with_speeds(from, to, now, v.norm().max(1.0), v0, 0.0).joining(v)
    }
}

#[cfg(test)]
mod tests {
    use crate::commander::leg::ACCEL;
    use crate::commander::test_support::Bench;
    use crate::commander::{FlightMode, Request, V3};

    #[test]
    fn a_hold_while_moving_brakes_at_accel_and_stays_where_braking_ends() {
        let mut b = Bench::hovering(5.0);
        b.ask(Request::Reposition {
            target: V3::new(100.0, 0.0, -5.0),
            speed: Some(4.0),
            yaw: None,
        });
        b.run_until(30.0, |b| b.est.velocity[0] > 4.0 - 1e-6)
            .expect("reaches the speed asked for");
        let x0 = b.est.position[0];
        b.ask(Request::SetMode(FlightMode::Hold));
        b.run(10.0);
        let stop = b.est.position[0] - x0;
        // 4 m/s braked at ACCEL: 16/(2·1.5) = 5.3 m.
        assert!(
            (stop - 16.0 / (2.0 * ACCEL)).abs() < 0.2,
            "stopped after {stop} m"
        );
        let here = b.est.position;
        b.run(5.0);
        assert!((b.est.position - here).norm() < 1e-6, "stays");
        assert!(b.est.velocity.norm() < 1e-9);
    }

    #[test]
    fn on_the_ground_hold_idles() {
        let mut b = Bench::new();
        b.ask(Request::Arm { force: false });
        b.run(3.0);
        assert_eq!(b.c.mode(), FlightMode::Hold);
        assert!(b.c.landed() && b.height() < 1e-9);
        assert_eq!(
            b.last.thrust_limit,
            Some(0.2 * crate::commander::test_support::WEIGHT)
        );
    }
}
