//! The geofence (inclusion and exclusion zones, GF_MAX_VER_DIST) and the rally points, kept in
//! the local frame they were made for, and what a breach does (GF_ACTION).

use std::sync::Arc;

use t3_core::Estimate;
use t3_hal::geo::LocalFrame;
use t3_mission::{Fence, MissionItem};

use super::leg::Leg;
use super::{Commander, FlightMode, Outcome, ReturnPhase, V3};

impl Commander {
    /// Whether the horizontal estimate is aided by position fixes (the failsafe monitor: no
    /// GNSS lost or degraded); the land detector tests the horizontal speed only then.
    pub fn set_horizontal_aided(&mut self, aided: bool) {
        self.horizontal_aided = aided;
    }

    /// The local frame (the estimator's origin), once known: missions need it.
    pub fn set_frame(&mut self, frame: Option<LocalFrame>) {
        self.frame = frame;
        let stale = match (&self.fence, frame) {
            (Some((f, _, _)), Some(now)) => *f != now,
            (None, Some(_)) => true,
            _ => false,
        };
        if stale && let Some(f) = frame {
            self.rebuild_fence(f);
        }
    }

    fn rebuild_fence(&mut self, f: LocalFrame) {
        let fence = Fence::from_items(&self.fence_items, &f);
        let ctx = self.context(f);
        let rally = self
            .rally_items
            .iter()
            .filter_map(|r| ctx.position_of(r, &V3::zeros()))
            .collect();
        self.fence = Some((f, fence, rally));
    }

    /// A new fence list (validated).
    pub(super) fn set_fence(&mut self, items: Arc<[MissionItem]>) -> Outcome {
        self.fence_items = items;
        if let Some(f) = self.frame {
            self.rebuild_fence(f);
        }
        Outcome::Accepted
    }

    /// A new rally list (validated).
    pub(super) fn set_rally(&mut self, items: Arc<[MissionItem]>) -> Outcome {
        self.rally_items = items;
        if let Some(f) = self.frame {
            self.rebuild_fence(f);
        }
        Outcome::Accepted
    }

    /// Is `p` (local NED) allowed by the geofence and its height limit?
    pub(crate) fn fence_allows(&self, p: &V3) -> bool {
        let height_ok = self.params.fence_max_height <= 0.0
            || self
                .home
                .is_none_or(|h| h[2] - p[2] <= self.params.fence_max_height);
        height_ok
            && self
                .fence
                .as_ref()
                .is_none_or(|(_, f, _)| f.allows(p[0], p[1]))
    }

    /// The first mission item outside the fence, if any (a pre-arm check).
    pub(crate) fn mission_outside_fence(&self) -> Option<usize> {
        let (frame, m) = (self.frame?, self.mission.as_ref()?);
        let (_, fence, _) = self.fence.as_ref()?;
        if fence.is_empty() {
            return None;
        }
        m.items().iter().position(|it| {
            let positional = matches!(
                it.command,
                t3_mission::cmd::NAV_WAYPOINT
                    | t3_mission::cmd::NAV_LOITER_TIME
                    | t3_mission::cmd::NAV_LOITER_UNLIM
                    | t3_mission::cmd::NAV_LAND
            ) && t3_mission::frame::is_global(it.frame)
                && !(it.x == 0 && it.y == 0);
            positional
                && self
                    .context(frame)
                    .position_of(it, &V3::zeros())
                    .is_some_and(|n| !fence.allows(n[0], n[1]))
        })
    }

    /// A breach of the geofence (or of its height) does what GF_ACTION says, once per breach.
    pub(super) fn check_fence(&mut self, now: f64, est: &Estimate) {
        let inside = self.fence_allows(&est.position);
        if inside || self.landed {
            self.breached = false;
            return;
        }
        if self.breached {
            return;
        }
        self.breached = true;
        match self.params.fence_action {
            1 => self.tell("Geofence breached"),
            2 => {
                self.tell("Geofence breached: holding");
                self.mode = FlightMode::Hold;
                // At once, where it is: the position loop brakes as hard as the tilt limit lets
                // it, not at the gentle ACCEL of a hold, which would carry it through a zone.
                self.leg = Some(Leg::new(self.sp.position, est.position, now, 1.0));
            }
            3 if self.home.is_some() => {
                self.tell("Geofence breached: returning");
                self.mode = FlightMode::Return;
                self.ret = ReturnPhase::Climb(None);
                self.leg = None;
                self.land_from = None;
            }
            3..=5 => {
                self.tell("Geofence breached: landing");
                self.start_land(est);
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::commander::test_support::Bench;
    use crate::commander::{FlightMode, Request, V3};

    fn climb_through(b: &mut Bench, action: i32, max_height: f64) {
        b.c.params_mut().fence_action = action;
        b.c.params_mut().fence_max_height = max_height;
        b.ask(Request::Reposition {
            target: V3::new(0.0, 0.0, -30.0),
            speed: None,
            yaw: None,
        });
    }

    #[test]
    fn a_height_breach_holds_once_and_says_so() {
        let mut b = Bench::hovering(3.0);
        climb_through(&mut b, 2, 10.0);
        b.run_until(30.0, |b| b.c.fence_breached())
            .expect("breached");
        assert_eq!(b.c.mode(), FlightMode::Hold);
        assert_eq!(b.c.event().1, "Geofence breached: holding");
        let (count, _) = b.c.event();
        b.run(10.0);
        assert!(b.height() < 10.5, "stopped at once: {}", b.height());
        assert_eq!(b.c.event().0, count, "told once per breach");
    }

    #[test]
    fn gf_action_return_and_land_and_warn() {
        let mut b = Bench::hovering(3.0);
        climb_through(&mut b, 3, 10.0);
        b.run_until(30.0, |b| b.c.fence_breached())
            .expect("breached");
        assert_eq!(b.c.mode(), FlightMode::Return);
        let mut b = Bench::hovering(3.0);
        climb_through(&mut b, 5, 10.0);
        b.run_until(30.0, |b| b.c.fence_breached())
            .expect("breached");
        assert_eq!(b.c.mode(), FlightMode::Land);
        let mut b = Bench::hovering(3.0);
        climb_through(&mut b, 1, 10.0);
        b.run_until(30.0, |b| b.c.fence_breached())
            .expect("breached");
        assert_eq!(
            b.c.mode(),
            FlightMode::Hold,
            "warn only: the reposition goes on"
        );
        assert_eq!(b.c.event().1, "Geofence breached");
        b.run(20.0);
        assert!(b.height() > 29.0);
    }

    #[test]
    fn no_height_limit_when_zero() {
        let mut b = Bench::hovering(3.0);
        climb_through(&mut b, 2, 0.0);
        b.run(30.0);
        assert!(!b.c.fence_breached() && b.height() > 29.0);
    }
}
