//! A kinematic stand-in for the vehicle in the commander's unit tests: the estimate is the last
//! setpoint (position and velocity, the heading given), the ground at `z = 0` stops it, and a
//! collective capped under the weight keeps it there — as a spool-up or a landing does. The
//! flying vehicle, with its dynamics, is tested by the scenarios and the daemon's tests.

use nalgebra::{UnitQuaternion, Vector2};
use t3_core::Estimate;
use t3_hal::geo::{GeoPoint, LocalFrame};

use super::{Commander, Guidance, Outcome, Request, V3};

/// Weight of the stand-in, N.
pub(super) const WEIGHT: f64 = 20.0;
/// Tick of the stand-in, s.
pub(super) const DT: f64 = 0.01;

/// A commander flying the stand-in.
pub(super) struct Bench {
    pub(super) c: Commander,
    pub(super) est: Estimate,
    pub(super) now: f64,
    pub(super) thrust: f64,
    /// The guidance of the last tick.
    pub(super) last: Guidance,
}

/// The local frame of the tests' missions and fences (Zurich).
pub(super) fn frame() -> LocalFrame {
    LocalFrame::new(GeoPoint {
        lat_deg: 47.397742,
        lon_deg: 8.545594,
        alt_m: 488.0,
    })
}

impl Bench {
    /// Disarmed on the ground at the origin, the frame known, the clock set.
    pub(super) fn new() -> Self {
        let mut c = Commander::new(WEIGHT, 2.0 * WEIGHT);
        c.set_frame(Some(frame()));
        Self {
            c,
            est: Estimate {
                q_tgp: UnitQuaternion::identity(),
                q_fp: UnitQuaternion::identity(),
                rates_tgp: V3::zeros(),
                rates_fp: V3::zeros(),
                joint: Vector2::zeros(),
                position: V3::zeros(),
                velocity: V3::zeros(),
                acceleration: V3::zeros(),
                healthy: true,
            },
            now: 0.0,
            thrust: 0.0,
            last: Guidance {
                setpoint: None,
                thrust_limit: None,
            },
        }
    }

    /// Armed and hovering at `height` m above the origin, in Hold.
    pub(super) fn hovering(height: f64) -> Self {
        let mut b = Self::new();
        assert_eq!(b.ask(Request::Arm { force: false }), Outcome::Accepted);
        assert_eq!(
            b.ask(Request::Takeoff { altitude: height }),
            Outcome::Accepted
        );
        b.run_until(30.0, |b| b.c.mode() == super::FlightMode::Hold)
            .expect("the take-off ends");
        b.run(1.0);
        b
    }

    /// A request at the present estimate.
    pub(super) fn ask(&mut self, r: Request) -> Outcome {
        self.c.handle(r, &self.est)
    }

    /// Height above the ground, m.
    pub(super) fn height(&self) -> f64 {
        -self.est.position[2]
    }

    /// One tick: the commander, then the stand-in follows its setpoint.
    pub(super) fn tick(&mut self) -> Guidance {
        self.now += DT;
        let g = self.c.update(self.now, &self.est, self.thrust);
        self.last = g;
        match g.setpoint {
            None => {
                self.thrust = 0.0;
                self.est.velocity = V3::zeros();
            }
            Some(sp) => {
                self.thrust = g.thrust_limit.map_or(WEIGHT, |l| l.min(WEIGHT));
                let on_ground = self.est.position[2] >= -1e-9;
                let held_down = g.thrust_limit.is_some_and(|l| l < WEIGHT);
                if on_ground && held_down {
                    self.est.velocity = V3::zeros();
                } else {
                    let mut p = sp.position;
                    let mut v = sp.velocity;
                    if p[2] > 0.0 {
                        p[2] = 0.0;
                        v[2] = v[2].min(0.0);
                    }
                    self.est.position = p;
                    self.est.velocity = v;
                }
                self.est.q_fp = UnitQuaternion::from_euler_angles(0.0, 0.0, sp.yaw);
            }
        }
        g
    }

    /// Ticks for `seconds`.
    pub(super) fn run(&mut self, seconds: f64) {
        let end = self.now + seconds;
        while self.now < end - 1e-9 {
            self.tick();
        }
    }

    /// Ticks until `done` holds (the time it took) or `max` s have passed (`None`).
    pub(super) fn run_until(
        &mut self,
        max: f64,
        mut done: impl FnMut(&Self) -> bool,
    ) -> Option<f64> {
        let t0 = self.now;
        while self.now - t0 < max {
            self.tick();
            if done(self) {
                return Some(self.now - t0);
            }
        }
        None
    }
}
