//! Mission (PX4 Auto.Mission): the [`t3_mission::Executor`] says where to go, the commander flies
//! it — a take-off first when started on the ground, legs through the waypoints, landings that
//! end in the auto-disarm and complete the mission — and reports where it stands.

use std::sync::Arc;

use t3_core::Estimate;
use t3_mission::{Context, Executor, MissionItem, Nav, Progress, VehicleState};

use crate::commander::{
    Commander, FlightMode, Guidance, MissionState, MissionStatus, Outcome, ReturnPhase, SPOOL_UP,
    V3,
};

impl Commander {
    /// Where the mission stands.
    pub fn mission_status(&self) -> MissionStatus {
        let Some(m) = &self.mission else {
            return MissionStatus::default();
        };
        let (reached_count, reached) = m.reached();
        let state = if m.total() == 0 {
            MissionState::NoMission
        } else {
            match m.progress() {
                Progress::NotStarted => MissionState::NotStarted,
                Progress::Complete => MissionState::Complete,
                Progress::Active if self.mode == FlightMode::Mission && self.armed => {
                    MissionState::Active
                }
                Progress::Active => MissionState::Paused,
            }
        };
        MissionStatus {
            current: m.current(),
            total: m.total(),
            state,
            reached_count,
            reached,
        }
    }

    /// A new mission (validated); an empty one while flying it stops and holds.
    pub(in crate::commander) fn set_mission(
        &mut self,
        items: Arc<[MissionItem]>,
        est: &Estimate,
    ) -> Outcome {
        let cleared = items.is_empty();
        self.mission = Some(Executor::new(items));
        // The mission flown was deleted (MISSION_CLEAR_ALL): stop and hold where it is,
        // as PX4 loiters; never fly the deleted leg on.
        if cleared && self.mode == FlightMode::Mission && self.armed && !self.landed {
            self.takeoff_from = None;
            return self.set_mode(FlightMode::Hold, est);
        }
        Outcome::Accepted
    }

    /// Makes item `seq` current.
    pub(in crate::commander) fn set_mission_current(&mut self, seq: u16) -> Outcome {
        if self.mission.as_mut().is_some_and(|m| m.set_current(seq)) {
            Outcome::Accepted
        } else {
            Outcome::Denied("No such mission item".into())
        }
    }

    pub(in crate::commander) fn fly_mission(
        &mut self,
        now: f64,
        est: &Estimate,
        thrust: f64,
    ) -> Guidance {
        let (Some(frame), Some(home)) = (self.frame, self.home) else {
            return self.fly_hold(now, est);
        };
        // Started on the ground: take off first (to the first item's height if it is a
        // take-off, else MIS_TAKEOFF_ALT), then fly the mission.
        if self.landed && self.takeoff_from.is_none() && self.land_from.is_none() {
            self.takeoff_from = Some((
                now.max(self.arm_time + SPOOL_UP),
                est.position,
                self.params.takeoff_altitude,
            ));
        }
        let Some(mut exec) = self.mission.take() else {
            return self.fly_hold(now, est);
        };
        let ctx = Context {
            frame,
            home,
            utc: self.utc(),
        };
        let vehicle = VehicleState {
            position: est.position,
            landed: self.landed,
        };
        let nav = exec.update(now, &ctx, &vehicle);
        if let Some(p) = exec.take_posture() {
            self.posture = Some(p);
        }
        if let Some(h) = exec.take_home() {
            self.home = Some(h);
        }
        // Facing a region of interest: the heading towards it (not when on top of it).
        if let Some(roi) = exec.roi() {
            let d = roi.xy() - est.position.xy();
            if d.norm() > 1.0 {
                self.yaw = d[1].atan2(d[0]);
            }
        }
        if let Some(s) = exec.speed() {
            self.speed = Some(s);
        }
        self.mission = Some(exec);
        if let Some((t0, from, alt)) = self.takeoff_from {
            if let Nav::Takeoff { position } = nav {
                let a = (from[2] - position[2]).max(0.5);
                if (a - alt).abs() > 1e-6 {
                    self.takeoff_from = Some((t0, from, a));
                }
            }
            let g = self.fly_takeoff(now, est);
            // fly_takeoff switches to Hold when done: the mission goes on.
            self.mode = FlightMode::Mission;
            return g;
        }
        match nav {
            Nav::Takeoff { position } => {
                self.land_from = None;
                self.go_to(now, position)
            }
            Nav::Goto {
                position,
                yaw,
                next,
            } => {
                if let Some(y) = yaw {
                    self.yaw = y;
                }
                self.land_from = None;
                self.go_through(now, position, next)
            }
            Nav::Land { position } => {
                if self.land_from.is_some() {
                    return self.fly_land_in_mission(now, est, thrust);
                }
                let above = V3::new(position[0], position[1], self.sp.position[2]);
                let g = self.go_to(now, above);
                if self.leg.is_some_and(|l| l.eval(now).3) {
                    self.land_from = Some((now, self.sp.position));
                    self.ground_contact = false;
                    self.detector.reset();
                }
                g
            }
            Nav::ReturnToLaunch => {
                if self.ret == ReturnPhase::Land && self.land_from.is_none() {
                    self.ret = ReturnPhase::Climb(None);
                }
                let g = self.fly_return(now, est, thrust);
                if self.armed {
                    self.mode = FlightMode::Mission;
                } else {
                    self.landed_in_mission(now, est);
                }
                g
            }
            Nav::Hold => {
                let (sp, _) = self.follow_leg(now);
                Guidance {
                    setpoint: Some(sp),
                    thrust_limit: None,
                }
            }
        }
    }

    pub(in crate::commander) fn fly_land_in_mission(
        &mut self,
        now: f64,
        est: &Estimate,
        thrust: f64,
    ) -> Guidance {
        let g = self.fly_land(now, est, thrust);
        if self.armed {
            self.mode = FlightMode::Mission;
        } else {
            self.landed_in_mission(now, est);
        }
        g
    }

    /// The landing of a NAV_LAND or NAV_RETURN_TO_LAUNCH item ended in the auto-disarm: the
    /// executor sees the vehicle on the ground and completes the item (and so the mission).
    pub(in crate::commander) fn landed_in_mission(&mut self, now: f64, est: &Estimate) {
        let utc = self.utc();
        let (Some(frame), Some(home), Some(exec)) = (self.frame, self.home, self.mission.as_mut())
        else {
            return;
        };
        let vehicle = VehicleState {
            position: est.position,
            landed: true,
        };
        let ctx = Context { frame, home, utc };
        exec.update(now, &ctx, &vehicle);
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use std::sync::Arc;

    use t3_mission::{MissionItem, cmd, frame};

    use crate::commander::test_support::{Bench, frame as local_frame};
    use crate::commander::{FlightMode, MissionState, Outcome, Request, V3};

    /// Take-off to 5 m, a waypoint 20 m north, land there.
    fn plan() -> Arc<[MissionItem]> {
        let here = |c| {
            MissionItem::from_float_xy(c, frame::GLOBAL_RELATIVE_ALT_INT, [0.0; 4], 0.0, 0.0, 5.0)
        };
        let north = local_frame().to_geo(&[20.0, 0.0, 0.0]);
        Arc::from(vec![
            here(cmd::NAV_TAKEOFF),
            MissionItem::waypoint(north.lat_deg, north.lon_deg, 5.0),
            here(cmd::NAV_LAND),
        ])
    }

    #[test]
    fn flies_take_off_waypoint_and_landing_to_complete() {
        let mut b = Bench::new();
        assert_eq!(b.c.mission_status().state, MissionState::NoMission);
        assert!(matches!(
            b.ask(Request::SetMode(FlightMode::Mission)),
            Outcome::Denied(_)
        ));
        b.ask(Request::Mission(plan()));
        let st = b.c.mission_status();
        assert_eq!(
            (st.state, st.total, st.current),
            (MissionState::NotStarted, 3, 0)
        );
        b.ask(Request::Arm { force: false });
        assert_eq!(
            b.ask(Request::SetMode(FlightMode::Mission)),
            Outcome::Accepted
        );
        b.run(3.0);
        assert_eq!(b.c.mission_status().state, MissionState::Active);
        let mut highest = 0.0f64;
        b.run_until(90.0, |b| {
            highest = highest.max(b.height());
            !b.c.armed()
        })
        .expect("lands and disarms");
        assert!((highest - 5.0).abs() < 0.1, "flew at {highest} m");
        assert!(
            (b.est.position.xy() - V3::new(20.0, 0.0, 0.0).xy()).norm() < 1.0,
            "landed at the waypoint: {}",
            b.est.position
        );
        let st = b.c.mission_status();
        assert_eq!(st.state, MissionState::Complete);
        assert_eq!(st.reached_count, 3, "{st:?}");
    }

    #[test]
    fn left_for_hold_it_is_paused_and_a_cleared_mission_holds() {
        let mut b = Bench::new();
        b.ask(Request::Mission(plan()));
        b.ask(Request::Arm { force: false });
        b.ask(Request::SetMode(FlightMode::Mission));
        b.run_until(30.0, |b| b.est.position[0] > 5.0).unwrap();
        b.ask(Request::SetMode(FlightMode::Hold));
        assert_eq!(b.c.mission_status().state, MissionState::Paused);
        b.ask(Request::SetMode(FlightMode::Mission));
        b.run(1.0);
        // Deleted in flight: stop and hold, never fly the deleted leg on.
        b.ask(Request::Mission(Arc::from(Vec::new())));
        assert_eq!(b.c.mode(), FlightMode::Hold);
        b.run(8.0);
        let here = b.est.position;
        b.run(3.0);
        assert!((b.est.position - here).norm() < 1e-6 && here[0] < 20.0 - 1.0);
        assert_eq!(b.c.mission_status().state, MissionState::NoMission);
    }

    #[test]
    fn set_current_refuses_an_item_it_does_not_have() {
        let mut b = Bench::new();
        b.ask(Request::Mission(plan()));
        assert_eq!(b.ask(Request::MissionSetCurrent(1)), Outcome::Accepted);
        assert_eq!(b.c.mission_status().current, 1);
        assert!(matches!(
            b.ask(Request::MissionSetCurrent(3)),
            Outcome::Denied(_)
        ));
    }
}
