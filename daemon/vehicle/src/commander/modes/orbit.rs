//! Orbit (MAV_CMD_DO_ORBIT, PX4's Orbit mode): a circle about a centre at a radius, a speed and a
//! height, the heading as the command asks (towards the centre, the heading it had, left alone,
//! or along the circle). The vehicle first flies straight to the nearest point of the circle at
//! the cruise speed, then goes round, speeding up along it at [`ORBIT_ACC`]. The fuselage does
//! what its mode says (level by default) while the thrust part banks into the turn.
//!
//! What the command leaves out (NaN) keeps what the orbit in progress has, or takes the
//! defaults: the present position as the centre (the MAVLink spec's reading), 10 m, 1 m/s (PX4's
//! default speed), facing the centre, the present height. A speed the radius cannot take
//! (v² > [`ORBIT_ACC_MAX`]·r) or over [`ORBIT_SPEED_MAX`] is limited, and the operator told.

use t3_core::Estimate;
use t3_core::position_control::PositionSetpoint;

use crate::commander::leg::Leg;
use crate::commander::{Commander, FlightMode, Guidance, Outcome, V3};

/// Smallest and largest radius, m (PX4: 1 m to MC_ORBIT_RAD_MAX's 1000 m).
pub const ORBIT_RADIUS: (f64, f64) = (1.0, 1000.0);
/// Fastest orbit, m/s.
pub const ORBIT_SPEED_MAX: f64 = 10.0;
/// Largest centripetal acceleration an orbit asks for, m/s² (PX4's MPC_ACC_HOR default).
pub const ORBIT_ACC_MAX: f64 = 3.0;
/// How fast the speed along the circle builds up once on it, m/s².
pub const ORBIT_ACC: f64 = 1.0;
/// The radius when none is given and none is flown, m.
pub const ORBIT_DEFAULT_RADIUS: f64 = 10.0;
/// The speed when none is given and none is flown, m/s (PX4's).
pub const ORBIT_DEFAULT_SPEED: f64 = 1.0;

/// Where the vehicle points while it orbits (MAVLink's ORBIT_YAW_BEHAVIOUR).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OrbitYaw {
    /// Its front to the centre (the default).
    FaceCentre,
    /// The heading it had when the orbit was commanded.
    InitialHeading,
    /// Left as it is.
    Uncontrolled,
    /// Along the circle, the way it goes.
    Tangent,
}

/// An orbit as commanded: `None` keeps what the orbit in progress has, or takes the default.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OrbitRequest {
    /// Radius, m: positive clockwise (seen from above), negative anticlockwise.
    pub radius: Option<f64>,
    /// Speed along the circle, m/s (its sign is ignored: the radius's gives the direction).
    pub speed: Option<f64>,
    /// The heading behaviour.
    pub yaw: Option<OrbitYaw>,
    /// The centre, local north and east, m.
    pub centre: Option<[f64; 2]>,
    /// The height, local NED z, m.
    pub z: Option<f64>,
    /// Full turns to fly before holding (`None` or 0: until told otherwise).
    pub turns: Option<f64>,
}

/// What ORBIT_EXECUTION_STATUS reports of the orbit in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitStatus {
    /// The centre, local NED (z: the orbit's height), m.
    pub centre: V3,
    /// Radius, m: positive clockwise.
    pub radius: f64,
}

/// An orbit in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(in crate::commander) struct Orbit {
    centre: [f64; 2],
    radius: f64,
    /// Speed along the circle, m/s, positive clockwise.
    speed: f64,
    yaw: OrbitYaw,
    z: f64,
    initial_heading: f64,
    turns: Option<f64>,
    /// On the circle: the angle (from north towards east) and the speed reached; `None` while
    /// flying to it.
    on: Option<(f64, f64)>,
    /// Angle turned on the circle, rad.
    turned: f64,
}

impl Orbit {
    /// The heading at angle `a` of the circle (or the present heading `yaw`).
    fn heading(&self, a: f64, yaw: f64) -> f64 {
        use std::f64::consts::{FRAC_PI_2, PI};
        match self.yaw {
            OrbitYaw::FaceCentre => a + PI,
            OrbitYaw::InitialHeading => self.initial_heading,
            OrbitYaw::Uncontrolled => yaw,
            OrbitYaw::Tangent => a + FRAC_PI_2 * self.speed.signum(),
        }
    }

    fn point(&self, a: f64) -> V3 {
        V3::new(
            self.centre[0] + self.radius * a.cos(),
            self.centre[1] + self.radius * a.sin(),
            self.z,
        )
    }
}

impl Commander {
    /// Starts (or changes) an orbit.
    pub(in crate::commander) fn orbit(&mut self, r: OrbitRequest, est: &Estimate) -> Outcome {
        if !self.armed || self.landed {
            return Outcome::Denied("Orbit denied: not flying".into());
        }
        let current = self.orbit.filter(|_| self.mode == FlightMode::Orbit);
        let radius = match r.radius {
            Some(v) if v.is_finite() && v != 0.0 => v,
            Some(_) => return Outcome::Denied("Orbit denied: no radius".into()),
            None => current.map_or(ORBIT_DEFAULT_RADIUS, |o| o.radius * o.speed.signum()),
        };
        let (clockwise, radius) = (radius > 0.0, radius.abs());
        if !(ORBIT_RADIUS.0..=ORBIT_RADIUS.1).contains(&radius) {
            return Outcome::Denied("Orbit denied: radius out of range (1 to 1000 m)".into());
        }
        let speed = match r.speed {
            Some(v) if v.is_finite() && v.abs() > 0.0 => v.abs(),
            Some(_) => return Outcome::Denied("Orbit denied: no speed".into()),
            None => current.map_or(ORBIT_DEFAULT_SPEED, |o| o.speed.abs()),
        };
        let most = ORBIT_SPEED_MAX.min((ORBIT_ACC_MAX * radius).sqrt());
        if speed > most {
            self.tell("Orbit: speed limited (at most sqrt(3 m/s² x radius), 10 m/s)");
        }
        let speed = speed.min(most);
        let centre = r
            .centre
            .or(current.map(|o| o.centre))
            .unwrap_or([est.position[0], est.position[1]]);
        if !centre.iter().all(|c| c.is_finite()) {
            return Outcome::Denied("Orbit denied: no centre".into());
        }
        let z = r.z.or(current.map(|o| o.z)).unwrap_or(self.sp.position[2]);
        let orbit = Orbit {
            centre,
            radius,
            speed: if clockwise { speed } else { -speed },
            yaw: r
                .yaw
                .or(current.map(|o| o.yaw))
                .unwrap_or(OrbitYaw::FaceCentre),
            z,
            initial_heading: current.map_or(self.yaw, |o| o.initial_heading),
            turns: r.turns.filter(|t| t.is_finite() && *t > 0.0),
            on: None,
            turned: 0.0,
        };
        // To the nearest point of the circle (from the centre, the one ahead).
        let off = V3::new(
            est.position[0] - centre[0],
            est.position[1] - centre[1],
            0.0,
        );
        let a = if off.norm() > 0.1 {
            off[1].atan2(off[0])
        } else {
            self.yaw
        };
        let here = self.sp.position;
        self.leg =
            Some(Leg::new(here, orbit.point(a), self.now, self.cruise()).joining(self.sp.velocity));
        self.yaw = orbit.heading(a, self.yaw);
        self.orbit = Some(orbit);
        self.mode = FlightMode::Orbit;
        self.land_from = None;
        self.takeoff_from = None;
        Outcome::Accepted
    }

    /// The orbit in progress, for ORBIT_EXECUTION_STATUS.
    pub fn orbit_status(&self) -> Option<OrbitStatus> {
        let o = self.orbit.filter(|_| self.mode == FlightMode::Orbit)?;
        Some(OrbitStatus {
            centre: V3::new(o.centre[0], o.centre[1], o.z),
            radius: o.radius * o.speed.signum(),
        })
    }

    pub(in crate::commander) fn fly_orbit(
        &mut self,
        now: f64,
        dt: f64,
        est: &Estimate,
    ) -> Guidance {
        let Some(mut o) = self.orbit else {
            self.mode = FlightMode::Hold;
            return self.fly_hold(now, est);
        };
        let Some((a, v)) = o.on else {
            // Flying to the circle.
            let target = self.leg.map_or(o.point(0.0), |l| l.to);
            let g = self.go_to(now, target);
            if self.leg.is_some_and(|l| l.eval(now).3) {
                let off = target - V3::new(o.centre[0], o.centre[1], o.z);
                o.on = Some((off[1].atan2(off[0]), 0.0));
                self.orbit = Some(o);
            }
            return g;
        };
        // On the circle: the speed builds up, the angle turns at v / r.
        let v = if o.speed >= 0.0 {
            (v + ORBIT_ACC * dt).min(o.speed)
        } else {
            (v - ORBIT_ACC * dt).max(o.speed)
        };
        let w = v / o.radius;
        let a = a + w * dt;
        o.turned += (w * dt).abs();
        o.on = Some((a, v));
        self.orbit = Some(o);
        if o.turns
            .is_some_and(|n| o.turned >= n * std::f64::consts::TAU)
        {
            self.tell("Orbit: the turns asked for are flown, holding");
            self.mode = FlightMode::Hold;
            let p = o.point(a);
            self.leg = Some(self.stop_at(p, p, now));
            return self.fly_hold(now, est);
        }
        let (s, c) = a.sin_cos();
        self.yaw = o.heading(a, self.yaw);
        Guidance {
            setpoint: Some(PositionSetpoint {
                position: o.point(a),
                velocity: V3::new(-v * s, v * c, 0.0),
                // Centripetal, towards the centre.
                acceleration: V3::new(-v * w * c, -v * w * s, 0.0),
                yaw: self.yaw,
            }),
            thrust_limit: None,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;
    use crate::commander::test_support::Bench;
    use crate::commander::{Outcome, Request};

    fn orbit(r: OrbitRequest) -> Request {
        Request::Orbit(r)
    }

    #[test]
    fn flies_to_the_circle_then_round_it_at_the_speed_and_heading_asked() {
        let mut b = Bench::hovering(5.0);
        let centre = [10.0, 0.0];
        assert_eq!(
            b.ask(orbit(OrbitRequest {
                radius: Some(5.0),
                speed: Some(2.0),
                centre: Some(centre),
                ..OrbitRequest::default()
            })),
            Outcome::Accepted
        );
        assert_eq!(b.c.mode(), FlightMode::Orbit);
        // On the circle after the approach (5 m at the cruise speed), then a lap at 2 m/s is
        // 2π·5/2 ≈ 15.7 s: run 40 s and look at the last 20.
        b.run(20.0);
        let mut worst: f64 = 0.0;
        let mut speed = 0.0;
        let mut facing: f64 = 0.0;
        for _ in 0..2000 {
            b.tick();
            let p = b.est.position;
            let r = ((p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2)).sqrt();
            worst = worst.max((r - 5.0).abs());
            let sp = b.c.setpoint();
            speed = sp.velocity.norm();
            // Facing the centre.
            let to_centre = (centre[1] - p[1]).atan2(centre[0] - p[0]);
            let d = (sp.yaw - to_centre + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            facing = facing.max(d.abs());
        }
        assert!(worst < 0.05, "{worst} m off the radius");
        assert!((speed - 2.0).abs() < 1e-9, "{speed} m/s");
        assert!(facing < 0.05, "{facing} rad off the centre");
        let s = b.c.orbit_status().unwrap();
        assert_eq!(s.radius, 5.0);
        assert_eq!((s.centre[0], s.centre[1]), (10.0, 0.0));
    }

    #[test]
    fn a_negative_radius_goes_anticlockwise_and_turns_end_in_hold() {
        let mut b = Bench::hovering(5.0);
        b.ask(orbit(OrbitRequest {
            radius: Some(-3.0),
            speed: Some(3.0),
            centre: Some([0.0, 3.0]),
            turns: Some(1.0),
            ..OrbitRequest::default()
        }));
        assert_eq!(b.c.orbit_status().unwrap().radius, -3.0);
        // The vehicle (at the origin) is on the circle already: anticlockwise from the west
        // point means going south first.
        let t0 = b.now;
        b.run_until(5.0, |b| b.c.setpoint().velocity.norm() > 0.5)
            .unwrap();
        assert!(
            b.c.setpoint().velocity[0] < -0.4,
            "{}",
            b.c.setpoint().velocity
        );
        b.run_until(30.0, |b| b.c.mode() == FlightMode::Hold)
            .unwrap();
        // One lap of 2π·3 m at 3 m/s after a build-up of 3 s (1.5 s lost): about 7.8 s.
        let took = b.now - t0;
        assert!((7.0..10.0).contains(&took), "held after {took} s");
        assert!(b.c.orbit_status().is_none());
    }

    #[test]
    fn bad_orbits_are_refused_and_fast_ones_limited() {
        let mut b = Bench::new();
        assert!(matches!(
            b.ask(orbit(OrbitRequest::default())),
            Outcome::Denied(_)
        ));
        let mut b = Bench::hovering(5.0);
        for r in [0.0, 0.5, 2000.0, f64::NAN, f64::INFINITY] {
            assert!(
                matches!(
                    b.ask(orbit(OrbitRequest {
                        radius: Some(r),
                        ..OrbitRequest::default()
                    })),
                    Outcome::Denied(_)
                ),
                "radius {r}"
            );
        }
        assert_eq!(
            b.c.mode(),
            FlightMode::Hold,
            "a refused orbit changes nothing"
        );
        // 10 m/s on 4 m would need 25 m/s²: limited to sqrt(3·4) ≈ 3.5 m/s.
        b.ask(orbit(OrbitRequest {
            radius: Some(4.0),
            speed: Some(10.0),
            ..OrbitRequest::default()
        }));
        b.run(20.0);
        let v = b.c.setpoint().velocity.norm();
        assert!((v - 12f64.sqrt()).abs() < 1e-9, "{v} m/s");
        assert!(b.c.events().since(0).any(|t| t.contains("speed limited")));
    }
}
