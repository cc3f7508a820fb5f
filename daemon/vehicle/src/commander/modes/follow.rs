//! Follow Me (PX4's Auto.FollowTarget): the vehicle keeps `FLW_TGT_DST` from a moving target
//! (a person with a phone: FOLLOW_TARGET messages, MAVSDK's `FollowMe`), at `FLW_TGT_FA` from
//! the target's course (0° in front, 90° on its right, 180° behind), `FLW_TGT_HT` above home
//! (or above the target: `FLW_TGT_ALT_M` 2), facing it, and the fuselage — the camera's
//! gimbal — looks at it while the thrust part tilts to keep up.
//!
//! The target's track: each fix corrects a prediction from the last (the position and the
//! velocity it gives, or the one its fixes make), by `1 − FLW_TGT_RS` of the difference (PX4's
//! responsiveness: lower follows faster, higher smooths more noise). The course is the
//! direction it moves in while it moves faster than [`COURSE_SPEED`]; standing, the course it
//! had (at first, the one that keeps the vehicle where it is around the target). When the
//! follow angle's place moves (the target turns), the vehicle goes round the target at up to
//! `FLW_TGT_MAX_VEL`. The setpoint runs after the place it should be at, with the target's
//! velocity as feed-forward, no faster than the cruise speed plus the target's, and changes its
//! velocity at most at the legs' acceleration: no jump however far the first fix is.
//!
//! No fix for [`TARGET_LOST`]: the vehicle brakes and holds, says so, and follows again from
//! the next fix. A mode begun without a target holds until one comes.

use t3_core::Estimate;
use t3_core::position_control::PositionSetpoint;

use crate::commander::leg::ACCEL;
use crate::commander::{Commander, FlightMode, Guidance, Outcome, V3, wrap_pi as wrap};

/// No fix for this long: the target is lost, s.
pub const TARGET_LOST: f64 = 3.0;
/// Above this horizontal speed the target's course follows its velocity, m/s.
pub const COURSE_SPEED: f64 = 0.5;
/// The setpoint's gain towards the place it should be at, 1/s (GAIN² · d stays under the legs'
/// acceleration wherever GAIN · d is the speed asked for: it brakes in time).
const GAIN: f64 = 0.6;
/// The setpoint is kept within this of the vehicle, m (it never runs away from a vehicle that
/// cannot keep up).
const LEASH: f64 = 5.0;
/// The fastest the vehicle follows, m/s.
const SPEED_MAX: f64 = 15.0;
/// The lowest the vehicle follows, m above home.
pub const MIN_HEIGHT: f64 = 2.0;

/// A fix of the target: where it is (local NED; z NaN when its altitude is not known) and, when
/// it says, how fast it moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetFix {
    /// Position, local NED, m (north and east finite).
    pub position: V3,
    /// Velocity, NED, m/s, when the fix gives one.
    pub velocity: Option<V3>,
}

/// The follow tunables (FLW_TGT_*).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowParams {
    /// Height, m (FLW_TGT_HT).
    pub height: f64,
    /// Distance, m (FLW_TGT_DST).
    pub distance: f64,
    /// Angle from the target's course, rad, clockwise (FLW_TGT_FA).
    pub angle: f64,
    /// Altitude mode (FLW_TGT_ALT_M): 0 above home, 1 above the terrain (the ground is flat
    /// at home's height here: as 0), 2 above the target.
    pub altitude_mode: i32,
    /// Largest speed round the target, m/s (FLW_TGT_MAX_VEL).
    pub max_tangential_speed: f64,
    /// Responsiveness, 0–1 (FLW_TGT_RS).
    pub responsiveness: f64,
}

/// The target as followed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(in crate::commander) struct Track {
    /// When the last fix came, s.
    at: f64,
    position: V3,
    velocity: V3,
    /// The last fix itself (velocities from successive fixes).
    fix: V3,
    /// Its course, rad from north towards east.
    course: Option<f64>,
    /// Lost (told once).
    lost: bool,
}

/// The follow state of the mode.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(in crate::commander) struct Follow {
    /// The angle (from north, about the target) the vehicle is at now, rad.
    bearing: Option<f64>,
}

impl Track {
    /// Where the target is at `now` (predicted from the last fix, never past the loss).
    fn at(&self, now: f64) -> V3 {
        let dt = (now - self.at).clamp(0.0, TARGET_LOST);
        self.position + self.velocity * dt
    }
}

impl Commander {
    /// A fix of the target (FOLLOW_TARGET), kept whatever the mode (so Follow starts from a
    /// known target).
    pub(in crate::commander) fn target_fix(&mut self, fix: TargetFix) -> Outcome {
        let p = fix.position;
        if !(p[0].is_finite() && p[1].is_finite()) || p[2].is_infinite() {
            return Outcome::Denied("Follow target: not a place".into());
        }
        let v = fix.velocity.filter(|v| v.iter().all(|c| c.is_finite()));
        let gain = (1.0 - self.params.follow.responsiveness).clamp(0.05, 1.0);
        let now = self.now;
        let mut track = match self.target {
            Some(t) if !t.lost && now - t.at < TARGET_LOST => {
                let dt = now - t.at;
                let predicted = t.at(now);
                let mut position = predicted + (p - predicted) * gain;
                if !p[2].is_finite() {
                    position[2] = f64::NAN;
                }
                let measured = v.unwrap_or_else(|| {
                    if dt > 0.05 {
                        let mut d = (p - t.fix) / dt;
                        if !d[2].is_finite() {
                            d[2] = 0.0;
                        }
                        d
                    } else {
                        t.velocity
                    }
                });
                let velocity = t.velocity + (measured - t.velocity) * gain;
                Track {
                    at: now,
                    position,
                    velocity,
                    fix: p,
                    course: t.course,
                    lost: false,
                }
            }
            _ => Track {
                at: now,
                position: p,
                velocity: v.unwrap_or_else(V3::zeros),
                fix: p,
                course: self.target.and_then(|t| t.course),
                lost: false,
            },
        };
        if !track.velocity[2].is_finite() {
            track.velocity[2] = 0.0;
        }
        let ground = track.velocity.xy().norm();
        if ground > COURSE_SPEED {
            track.course = Some(track.velocity[1].atan2(track.velocity[0]));
        }
        self.target = Some(track);
        Outcome::Accepted
    }

    /// Starts Follow Me.
    pub(in crate::commander) fn start_follow(&mut self) -> Outcome {
        if !self.armed || self.landed {
            return Outcome::Denied("Follow denied: not flying".into());
        }
        if self.target.is_none_or(|t| self.now - t.at >= TARGET_LOST) {
            self.tell("Follow: waiting for the target's position");
        }
        self.follow = Follow::default();
        self.leg = None;
        self.land_from = None;
        self.takeoff_from = None;
        self.mode = FlightMode::FollowTarget;
        Outcome::Accepted
    }

    /// The target's place now (local NED; z on the ground at home's height unless the altitude
    /// mode tracks the target's), while it is followed.
    pub fn follow_target(&self) -> Option<V3> {
        if self.mode != FlightMode::FollowTarget {
            return None;
        }
        let t = self.target.filter(|t| !t.lost)?;
        let mut p = t.at(self.now);
        if self.params.follow.altitude_mode != 2 || !p[2].is_finite() {
            p[2] = self.home_z();
        }
        Some(p)
    }

    /// Home's height, NED z (the origin's before an arming sets it).
    fn home_z(&self) -> f64 {
        self.home.map_or(0.0, |h| h[2])
    }

    pub(in crate::commander) fn fly_follow(
        &mut self,
        now: f64,
        dt: f64,
        est: &Estimate,
    ) -> Guidance {
        let f = self.params.follow;
        let home_z = self.home_z();
        if let Some(t) = self.target.as_mut()
            && !t.lost
            && now - t.at >= TARGET_LOST
        {
            t.lost = true;
            self.tell("Follow: target lost, holding");
        }
        let target = self.follow_target();
        // Where the vehicle should be, and how fast that place moves.
        let (want, want_v) = match (target, self.target) {
            (Some(p), Some(t)) => {
                let here = est.position - p;
                let course = t.course.unwrap_or_else(|| {
                    // Standing from the start: the course that puts the follow angle where
                    // the vehicle is.
                    let b = if here.xy().norm() > 0.5 {
                        here[1].atan2(here[0])
                    } else {
                        self.yaw + std::f64::consts::PI
                    };
                    wrap(b - f.angle)
                });
                if let Some(t) = self.target.as_mut() {
                    t.course = Some(course);
                }
                let goal = wrap(course + f.angle);
                let dist = f.distance.max(1.0);
                let bearing = self.follow.bearing.unwrap_or(goal);
                // Round the target at FLW_TGT_MAX_VEL at most.
                let step = f.max_tangential_speed.max(0.1) / dist * dt;
                let turn = wrap(goal - bearing).clamp(-step, step);
                let bearing = wrap(bearing + turn);
                self.follow.bearing = Some(bearing);
                let (s, c) = bearing.sin_cos();
                // Above the target's place (its own altitude only in mode 2: see
                // `follow_target`), and never below MIN_HEIGHT over home whatever the target
                // reports (a phone's GNSS altitude, or MAVSDK's 0 m AMSL, can be far below the
                // ground; PX4 keeps a minimum too).
                let z = (p[2] - f.height).min(home_z - MIN_HEIGHT);
                let place = V3::new(p[0] + dist * c, p[1] + dist * s, z);
                let w = if dt > 0.0 { turn / dt } else { 0.0 };
                let v =
                    V3::new(t.velocity[0], t.velocity[1], 0.0) + V3::new(-s, c, 0.0) * (w * dist);
                (place, v)
            }
            // No target (yet, or lost): brake and hold.
            _ => (
                self.sp.position + super::super::leg::stopping_offset(&self.sp.velocity),
                V3::zeros(),
            ),
        };
        if target.is_none() {
            self.follow.bearing = None;
        }
        // The setpoint runs after the place: velocity towards it, limited in speed and in
        // its change.
        let limit = (self.cruise() + want_v.norm()).min(SPEED_MAX);
        // Towards the place at GAIN·d, but never faster than braking at half the legs'
        // acceleration stops in the distance left: no overshoot however far it is.
        let gap = want - self.sp.position;
        let d = gap.norm();
        let closing = (GAIN * d).min((ACCEL * d).sqrt());
        let mut v = want_v
            + if d > 1e-9 {
                gap * (closing / d)
            } else {
                V3::zeros()
            };
        if v.norm() > limit {
            v *= limit / v.norm();
        }
        let dv = v - self.sp.velocity;
        let most = ACCEL * dt;
        let dv = if dv.norm() > most {
            dv * (most / dv.norm())
        } else {
            dv
        };
        let v = self.sp.velocity + dv;
        let mut position = self.sp.position + v * dt;
        let off = position - est.position;
        if off.norm() > LEASH {
            position = est.position + off * (LEASH / off.norm());
        }
        // Facing the target: `look_at_roi`, the target being the region of interest.
        Guidance {
            setpoint: Some(PositionSetpoint {
                position,
                velocity: v,
                acceleration: if dt > 0.0 { dv / dt } else { V3::zeros() },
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
    use crate::commander::{FlightMode, Outcome, Request};

    fn fix(b: &mut Bench, n: f64, e: f64) {
        let r = b.ask(Request::FollowTarget(TargetFix {
            position: V3::new(n, e, f64::NAN),
            velocity: None,
        }));
        assert_eq!(r, Outcome::Accepted);
    }

    #[test]
    fn it_keeps_behind_a_walking_target_at_the_distance_and_height_facing_it() {
        let mut b = Bench::hovering(5.0);
        assert!(matches!(
            Bench::new().ask(Request::SetMode(FlightMode::FollowTarget)),
            Outcome::Denied(_)
        ));
        assert_eq!(
            b.ask(Request::SetMode(FlightMode::FollowTarget)),
            Outcome::Accepted
        );
        // Walking north-east at 1.5 m/s, a fix a second.
        let (vn, ve) = (1.5 * 0.6, 1.5 * 0.8);
        let (mut n, mut e) = (20.0, 10.0);
        for _ in 0..60 {
            fix(&mut b, n, e);
            b.run(1.0);
            n += vn;
            e += ve;
        }
        let t = b.c.follow_target().unwrap();
        let d = b.est.position - t;
        // Behind it (180°: opposite its course), 8 m away, 8 m above home.
        assert!(
            (d.xy().norm() - 8.0).abs() < 0.5,
            "distance {}",
            d.xy().norm()
        );
        let course = ve.atan2(vn);
        let bearing = d[1].atan2(d[0]);
        assert!(
            wrap(bearing - course - std::f64::consts::PI).abs() < 0.05,
            "{bearing}"
        );
        assert!((b.height() - 8.0).abs() < 0.05, "height {}", b.height());
        let speed = b.est.velocity.xy().norm();
        assert!((speed - 1.5).abs() < 0.1, "speed {speed}");
        let yaw = b.c.setpoint().yaw;
        assert!(wrap(yaw - course).abs() < 0.05, "facing it: {yaw}");
        // The fuselage looks down at it: 8 m up, 8 m off.
        assert!(b.c.region_of_interest().is_some());
    }

    #[test]
    fn a_far_target_is_reached_without_overshoot() {
        let mut b = Bench::hovering(8.0);
        b.ask(Request::SetMode(FlightMode::FollowTarget));
        // 40 m East of the vehicle at once (MAVSDK's example's fixes jump so): it goes to 8 m
        // short of it (the course it keeps puts it West of the target) and stops there.
        let mut closest = f64::INFINITY;
        for _ in 0..40 {
            fix(&mut b, 0.0, 40.0);
            for _ in 0..100 {
                b.tick();
                let left = (b.est.position.xy() - V3::new(0.0, 32.0, 0.0).xy()).norm();
                closest = closest.min(left + 8.0);
                // Never faster than it can brake in what is left (a vehicle lags its setpoint:
                // one that arrives too fast overshoots).
                let v = b.est.velocity.norm();
                assert!(
                    v <= (ACCEL * left).sqrt() + 0.02,
                    "{v} m/s with {left} m to go"
                );
            }
        }
        let d = b.est.position - b.c.follow_target().unwrap();
        assert!((d.xy().norm() - 8.0).abs() < 0.05, "{d:?}");
        assert!(
            closest > 8.0 - 0.3,
            "overshot to {closest} m from the target"
        );
        assert!(b.est.velocity.norm() < 0.01);
    }

    #[test]
    fn it_goes_round_at_the_tangential_speed_when_the_angle_changes_and_holds_when_lost() {
        let mut b = Bench::hovering(8.0);
        b.ask(Request::SetMode(FlightMode::FollowTarget));
        // A standing target 8 m north: the vehicle stays on its side of it.
        for _ in 0..15 {
            fix(&mut b, 8.0, 0.0);
            b.run(1.0);
        }
        let d = b.est.position - b.c.follow_target().unwrap();
        assert!((d.xy().norm() - 8.0).abs() < 0.2 && d[0] < -7.8, "{d:?}");
        // To its right (90° from the course it was given: north, so east of it), round at
        // FLW_TGT_MAX_VEL.
        b.c.params_mut().follow.angle = 90f64.to_radians();
        let mut fastest: f64 = 0.0;
        for _ in 0..20 {
            fix(&mut b, 8.0, 0.0);
            for _ in 0..100 {
                b.tick();
                fastest = fastest.max(b.est.velocity.xy().norm());
            }
        }
        let d = b.est.position - b.c.follow_target().unwrap();
        assert!(fastest <= 5.0 + 1e-6 && fastest > 2.0, "fastest {fastest}");
        assert!((d.xy().norm() - 8.0).abs() < 0.5, "{d:?}");
        // No more fixes: lost after 3 s, holding.
        b.run(4.0);
        assert_eq!(b.c.follow_target(), None);
        assert_eq!(b.c.events().last(), "Follow: target lost, holding");
        let here = b.est.position;
        b.run(5.0);
        assert!((b.est.position - here).norm() < 0.5);
        assert_eq!(b.c.mode(), FlightMode::FollowTarget);
        // Tracking the target's altitude (mode 2) with MAVSDK's 0 m AMSL, 488 m below home:
        // held MIN_HEIGHT over home, not flown into the ground.
        b.c.params_mut().follow.altitude_mode = 2;
        for _ in 0..20 {
            b.ask(Request::FollowTarget(TargetFix {
                position: V3::new(8.0, 0.0, 488.0),
                velocity: None,
            }));
            b.run(1.0);
        }
        assert!(
            (b.height() - MIN_HEIGHT).abs() < 0.05,
            "height {}",
            b.height()
        );
        // Absurd fixes are refused.
        assert!(matches!(
            b.ask(Request::FollowTarget(TargetFix {
                position: V3::new(f64::NAN, 0.0, 0.0),
                velocity: None
            })),
            Outcome::Denied(_)
        ));
    }
}
