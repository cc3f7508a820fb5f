//! Land (PX4 Auto.Land): down at [`LAND_SPEED`] from where the setpoint comes to rest (a climb and
//! a horizontal motion braked first),
//! the collective capped and the thrust part level once the ground is touched, and the
//! auto-disarm when the land detector says landed.

use t3_core::Estimate;
use t3_core::position_control::PositionSetpoint;

use crate::commander::{Commander, FlightMode, Guidance, Outcome, V3};

/// Descent rate of a landing, m/s.
const LAND_SPEED: f64 = 0.7;
/// How a landing begun in a climb brakes the setpoint's climb before it descends, m/s².
const LAND_BRAKE: f64 = 1.0;
/// How far the descending setpoint must be below a vehicle that has stopped descending for the
/// ground to be taken as touched, m: 0.2 s after a touchdown at the land speed. (It was 0.3 m:
/// in those 0.43 s on the ground the outer loop's tilt, the direction of an acceleration whose
/// vertical part the sinking setpoint shrinks, reached the 45° limit in GNSS-less landings;
/// at 0.15 m over 240 failsafe landings the thrust part's largest tilt is p95 30°, max 35°,
/// instead of 43° and 45°, and none touched down harder than 0.13 m/s.)
const GROUND_CONTACT_DEPTH: f64 = 0.15;
/// How a landing begun in forward flight brakes the horizontal motion, m/s²: a leg's.
const HORIZONTAL_BRAKE: f64 = crate::commander::leg::ACCEL;

/// A motion at `speed` (≥ 0) braked at `decel` from τ = 0 to rest: the distance covered, the
/// speed and the acceleration along it at `tau`.
fn braking(speed: f64, decel: f64, tau: f64) -> (f64, f64, f64) {
    let stop = speed / decel;
    if tau < stop {
        (
            speed * tau - 0.5 * decel * tau * tau,
            speed - decel * tau,
            -decel,
        )
    } else {
        (0.5 * speed * stop, 0.0, 0.0)
    }
}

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
        // A landing begun while the setpoint climbs (a failsafe in a climb) first brakes the
        // climb: a setpoint that jumped to descending would run ahead of a vehicle still going
        // up, and look like one resting on the ground.
        let (v0, vh0) = match self.land_climb {
            Some((t, v, vh)) if t == t0 => (v, vh),
            _ => {
                let v = if self.sp.velocity[2] < -0.05 {
                    self.sp.velocity[2]
                } else {
                    0.0
                };
                let vh = V3::new(self.sp.velocity[0], self.sp.velocity[1], 0.0);
                let vh = if vh.iter().all(|x| x.is_finite()) {
                    vh
                } else {
                    V3::zeros()
                };
                self.land_climb = Some((t0, v, vh));
                (v, vh)
            }
        };
        let tau = now - t0;
        // The climb braked (upward speed −v0), then down at the land speed.
        let (up, v_up, a_up) = braking(-v0, LAND_BRAKE, tau);
        let brake = -v0 / LAND_BRAKE;
        let (dz, vz, az) = if tau < brake {
            (-up, -v_up, -a_up)
        } else {
            (-up + LAND_SPEED * (tau - brake), LAND_SPEED, 0.0)
        };
        // A landing begun in forward flight (a failsafe on the way) brakes the horizontal
        // motion as a stop at the end of a leg does, and lands where the setpoint comes to rest:
        // a setpoint that stood still at once would ask for the hardest braking the tilt limit
        // allows (measured: 38° of tilt from 1.8 m/s, and a vehicle flown as one rigid body
        // after an IMU's loss swinging ±30° all the way down).
        let speed = vh0.norm();
        let (dh, vh, ah) = if speed > 1e-3 {
            let dir = vh0 / speed;
            let (along, v, a) = braking(speed, HORIZONTAL_BRAKE, tau);
            (dir * along, dir * v, dir * a)
        } else {
            (V3::zeros(), V3::zeros(), V3::zeros())
        };
        let sp = PositionSetpoint {
            position: from + dh + V3::new(0.0, 0.0, dz),
            velocity: vh + V3::new(0.0, 0.0, vz),
            acceleration: ah + V3::new(0.0, 0.0, az),
            yaw: self.yaw,
        };
        // On the ground: the setpoint below the vehicle and the vehicle not moving up or down.
        if sp.position[2] - est.position[2] > GROUND_CONTACT_DEPTH && est.velocity[2].abs() < 0.15 {
            self.ground_contact = true;
        }
        if self.detector.update(
            now,
            &est.velocity,
            self.horizontal_aided,
            thrust,
            self.weight,
        ) {
            // Landed: disarm (PX4's auto-disarm after landing).
            self.landed = true;
            self.disarm();
            return Guidance {
                setpoint: None,
                thrust_limit: None,
            };
        }
        // On the ground the thrust part stays level: no horizontal correction (a tilted thrust
        // part on the ground tips the vehicle over, and a touchdown with some drift — a landing
        // without GNSS — would ask for one against the jolt the estimate feels).
        let sp = if self.ground_contact {
            PositionSetpoint {
                position: V3::new(est.position[0], est.position[1], sp.position[2]),
                velocity: V3::new(est.velocity[0], est.velocity[1], sp.velocity[2]),
                acceleration: V3::new(0.0, 0.0, sp.acceleration[2]),
                yaw: sp.yaw,
            }
        } else {
            sp
        };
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
        // 5 m at 0.7 m/s, then contact (0.15 m below), the capped collective and 0.5 s still.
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
    fn a_landing_begun_in_forward_flight_brakes_and_lands_where_it_stops() {
        use super::HORIZONTAL_BRAKE;
        let mut b = Bench::hovering(5.0);
        b.ask(Request::Reposition {
            target: crate::commander::V3::new(100.0, 0.0, -5.0),
            speed: None,
            yaw: None,
        });
        b.run_until(30.0, |b| b.c.setpoint().velocity.xy().norm() > 3.0)
            .expect("flying north");
        let v0 = b.c.setpoint().velocity.xy().norm();
        let p0 = b.c.setpoint().position;
        assert_eq!(b.ask(Request::Land), Outcome::Accepted);
        let mut last = b.c.setpoint().velocity.xy();
        for _ in 0..600 {
            b.tick();
            let sp = b.c.setpoint();
            let v = sp.velocity.xy();
            // At a leg's deceleration (10 ms ticks), never a standstill at once.
            assert!(
                (v - last).norm() <= HORIZONTAL_BRAKE * 0.01 + 1e-9,
                "{last} -> {v} m/s in one tick"
            );
            assert!(v.dot(&last) >= 0.0, "no reversal");
            last = v;
        }
        assert!(last.norm() < 1e-9, "at rest: {last}");
        // Where the braking distance puts it, on the line it flew.
        let stop = b.c.setpoint().position - p0;
        let want = v0 * v0 / (2.0 * HORIZONTAL_BRAKE);
        assert!(
            (stop[0] - want).abs() < 0.05 && stop[1].abs() < 1e-6,
            "stopped {stop} from where the landing began, want {want:.2} m north"
        );
        assert!(b.c.setpoint().velocity[2] > 0.0, "descending");
    }

    #[test]
    fn a_landing_begun_in_a_climb_brakes_the_climb_first() {
        let mut b = Bench::hovering(3.0);
        // Climbing to 20 m (a go-to), and a landing asked for on the way up.
        b.ask(Request::Reposition {
            target: crate::commander::V3::new(0.0, 0.0, -20.0),
            speed: None,
            yaw: None,
        });
        b.run_until(20.0, |b| b.c.setpoint().velocity[2] < -1.4)
            .expect("climbing");
        let v0 = b.c.setpoint().velocity[2];
        assert_eq!(b.ask(Request::Land), Outcome::Accepted);
        let mut last = v0;
        for _ in 0..400 {
            b.tick();
            let v = b.c.setpoint().velocity[2];
            // Braked at LAND_BRAKE (1 m/s² over 10 ms ticks) up to the hover; from there on
            // to the land speed, as a landing from a hover does.
            let from_hover = last >= -0.01 - 1e-9 && (v - LAND_SPEED).abs() < 1e-9;
            assert!(
                v - last <= 0.01 + 1e-9 || from_hover,
                "{last} -> {v} m/s in one tick"
            );
            last = v;
            if b.height() > 1.0 {
                assert_eq!(b.last.thrust_limit, None, "no ground contact in the air");
            }
        }
        assert!((last - LAND_SPEED).abs() < 1e-9, "descending at {last}");
        assert!(v0 < -1.4);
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
