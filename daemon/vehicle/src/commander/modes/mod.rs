//! The flight modes: the switch between them ([`Commander::set_mode`]'s rules, as PX4's
//! commander has them) and what all of them share — idling on the ground, following a leg,
//! flying a velocity as a moving position. Each mode's navigation is a file of its own, as PX4's
//! navigator has them: `takeoff`, `land`, `hold`, `goto` (DO_REPOSITION, DO_CHANGE_SPEED),
//! `rtl`, `mission`, `offboard`, `orbit` (DO_ORBIT), `follow` (Follow Me) and `stick` (Position, Altitude,
//! Stabilized, Manual).

use t3_core::Estimate;
use t3_core::position_control::PositionSetpoint;
use t3_mission::Progress;

use super::{Commander, Guidance, Outcome, Request, V3, hold_at};

mod follow;
mod goto;
mod hold;
mod land;
mod mission;
mod offboard;
mod orbit;
mod rtl;
mod stick;
mod takeoff;

pub use follow::{COURSE_SPEED, FollowParams, TARGET_LOST, TargetFix};
pub(super) use follow::{Follow, Track};
pub(super) use orbit::Orbit;
pub use orbit::{
    ORBIT_ACC_MAX, ORBIT_DEFAULT_RADIUS, ORBIT_DEFAULT_SPEED, ORBIT_RADIUS, ORBIT_SPEED_MAX,
    OrbitRequest, OrbitStatus, OrbitYaw,
};
pub(super) use rtl::ReturnPhase;

/// A flight mode. The numbers ground stations know it by (PX4's main and sub mode) are the
/// link's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightMode {
    /// Manual (PX4 Manual): sticks set the tilt, throttle the collective.
    Manual,
    /// Stabilized (PX4 Stabilized): as Manual here (the attitude is always stabilised).
    Stabilized,
    /// Altitude (PX4 Altctl): sticks set the tilt, throttle the climb rate; altitude held.
    Altitude,
    /// Position control (PX4 Posctl): sticks set the velocity; position held when centred.
    Position,
    /// Hold (PX4 Auto.Loiter), also the guided go-to (DO_REPOSITION).
    Hold,
    /// Take-off (PX4 Auto.Takeoff).
    Takeoff,
    /// Land (PX4 Auto.Land).
    Land,
    /// Return to launch (PX4 Auto.RTL).
    Return,
    /// Mission (PX4 Auto.Mission).
    Mission,
    /// Offboard: setpoints from a companion computer or a ground station.
    Offboard,
    /// Orbit (PX4 Orbit): a circle about a centre (DO_ORBIT).
    Orbit,
    /// Follow Me (PX4 Auto.FollowTarget): behind (or beside) a moving target (FOLLOW_TARGET).
    FollowTarget,
}

impl FlightMode {
    /// Every mode, in the order AVAILABLE_MODES lists them.
    pub const ALL: [FlightMode; 12] = [
        FlightMode::Manual,
        FlightMode::Stabilized,
        FlightMode::Altitude,
        FlightMode::Position,
        FlightMode::Hold,
        FlightMode::Takeoff,
        FlightMode::Land,
        FlightMode::Return,
        FlightMode::Mission,
        FlightMode::Offboard,
        FlightMode::Orbit,
        FlightMode::FollowTarget,
    ];

    /// The name a ground station shows (PX4's, so QGroundControl keeps its own labels).
    pub fn name(self) -> &'static str {
        match self {
            FlightMode::Manual => "Manual",
            FlightMode::Stabilized => "Stabilized",
            FlightMode::Altitude => "Altitude",
            FlightMode::Position => "Position",
            FlightMode::Hold => "Hold",
            FlightMode::Takeoff => "Takeoff",
            FlightMode::Land => "Land",
            FlightMode::Return => "Return",
            FlightMode::Mission => "Mission",
            FlightMode::Offboard => "Offboard",
            FlightMode::Orbit => "Orbit",
            FlightMode::FollowTarget => "Follow Me",
        }
    }

    /// Modes flown from sticks (they need MANUAL_CONTROL).
    pub fn is_manual(self) -> bool {
        matches!(
            self,
            FlightMode::Manual
                | FlightMode::Stabilized
                | FlightMode::Altitude
                | FlightMode::Position
        )
    }
}

impl Commander {
    pub(in crate::commander) fn set_mode(&mut self, mode: FlightMode, est: &Estimate) -> Outcome {
        match mode {
            FlightMode::Land if self.armed => self.start_land(est),
            FlightMode::Land => return Outcome::Denied("Land denied: disarmed".into()),
            FlightMode::Takeoff => {
                return self.handle(Request::Takeoff { altitude: f64::NAN }, est);
            }
            // Orbit as a mode: about where it is, at the defaults (or as it orbits already).
            FlightMode::Orbit => return self.orbit(OrbitRequest::default(), est),
            FlightMode::FollowTarget => return self.start_follow(),
            FlightMode::Hold => {
                self.takeoff_from = None;
                self.leg = Some(self.stop_at(self.sp.position, self.sp.position, self.now));
                if !self.armed || self.landed {
                    self.leg = None;
                }
                self.mode = mode;
            }
            FlightMode::Return => {
                if !self.armed || self.landed {
                    return Outcome::Denied("Return denied: not flying".into());
                }
                if self.home.is_none() {
                    return Outcome::Denied("Return denied: no home position".into());
                }
                self.ret = ReturnPhase::Climb(None);
                self.leg = None;
                self.land_from = None;
                self.mode = mode;
            }
            FlightMode::Mission => {
                let Some(m) = &mut self.mission else {
                    return Outcome::Denied("Mission denied: no mission uploaded".into());
                };
                if m.total() == 0 {
                    return Outcome::Denied("Mission denied: the mission is empty".into());
                }
                if self.frame.is_none() {
                    return Outcome::Denied("Mission denied: no global position".into());
                }
                if m.progress() == Progress::Complete {
                    m.restart();
                }
                self.leg = None;
                self.land_from = None;
                self.mode = mode;
            }
            FlightMode::Offboard => {
                if self.offboard_setpoint().is_none() {
                    return Outcome::Denied("Offboard denied: no recent setpoint".into());
                }
                self.leg = None;
                self.mode = mode;
            }
            FlightMode::Manual
            | FlightMode::Stabilized
            | FlightMode::Altitude
            | FlightMode::Position => {
                if mode != FlightMode::Position && self.manual_input().is_none() {
                    return Outcome::Denied("Mode denied: no manual control input".into());
                }
                self.sp = hold_at(
                    if self.armed {
                        self.sp.position
                    } else {
                        est.position
                    },
                    self.yaw,
                );
                self.leg = None;
                self.mode = mode;
            }
        }
        Outcome::Accepted
    }

    pub(in crate::commander) fn idle_on_ground(&self, p: V3) -> Guidance {
        // Armed on the ground, waiting for a take-off: idle.
        Guidance {
            setpoint: Some(hold_at(p + V3::new(0.0, 0.0, 1.0), self.yaw)),
            thrust_limit: Some(0.2 * self.weight),
        }
    }

    pub(in crate::commander) fn follow_leg(&mut self, now: f64) -> (PositionSetpoint, bool) {
        let Some(leg) = self.leg else {
            return (hold_at(self.sp.position, self.yaw), true);
        };
        let (p, v, a, done) = leg.eval(now);
        (
            PositionSetpoint {
                position: p,
                velocity: v,
                acceleration: a,
                yaw: self.yaw,
            },
            done,
        )
    }

    /// A velocity setpoint flown as a moving position setpoint kept near the vehicle (so an
    /// error never winds up).
    pub(in crate::commander) fn integrate_velocity(
        &mut self,
        dt: f64,
        est: &Estimate,
        v: V3,
    ) -> V3 {
        let mut p = self.sp.position + v * dt;
        let off = p - est.position;
        if off.norm() > 2.0 {
            p = est.position + off.normalize() * 2.0;
        }
        p
    }
}
