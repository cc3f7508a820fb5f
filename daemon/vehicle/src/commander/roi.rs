//! Regions of interest (DO_SET_ROI_LOCATION and DO_SET_ROI_NONE, as a command — MAVSDK's
//! `Gimbal.set_roi_location` — or a mission item): the fuselage is the gimbal, so the vehicle
//! faces the point (the gimbal's yaw is the vehicle's heading) and the fuselage pitches to look
//! at it, within the joint's travel, until DO_SET_ROI_NONE releases it (the fuselage level again).

use t3_core::Estimate;
use t3_core::position_control::PositionSetpoint;

use crate::commander::{Commander, FlightMode, Outcome, V3};

/// The fuselage's pitch follows the point once it is off by this much, rad (0.2°): a posture is
/// not asked for at every tick.
const PITCH_STEP: f64 = 0.2 * std::f64::consts::PI / 180.0;

impl Commander {
    /// Looks at `roi` (local NED) from now on, or at nothing.
    pub(in crate::commander) fn set_roi(&mut self, roi: Option<V3>) -> Outcome {
        if roi.is_some_and(|r| !r.iter().all(|c| c.is_finite())) {
            return Outcome::Denied("Region of interest denied: not a place".into());
        }
        self.roi = roi;
        Outcome::Accepted
    }

    /// The region of interest the vehicle looks at now: the commanded one, in Mission the
    /// mission's own, in Follow Me the target.
    pub fn region_of_interest(&self) -> Option<V3> {
        let mission = (self.mode == FlightMode::Mission)
            .then(|| self.mission.as_ref().and_then(|m| m.roi()))
            .flatten();
        mission.or(self.follow_target()).or(self.roi)
    }

    /// Turns `sp` towards the region of interest (in Hold, Mission and Follow Me, the modes
    /// whose heading is free; not on top of it) and pitches the fuselage at it while flying; back to level
    /// once it is released.
    pub(in crate::commander) fn look_at_roi(&mut self, est: &Estimate, sp: &mut PositionSetpoint) {
        let Some(roi) = self.region_of_interest().filter(|_| !self.landed) else {
            if self.roi_pitch.take().is_some() {
                self.posture = Some((0.0, 0.0));
            }
            return;
        };
        let d: V3 = roi - est.position;
        let h = d.xy().norm();
        if h > 1.0
            && matches!(
                self.mode,
                FlightMode::Hold | FlightMode::Mission | FlightMode::FollowTarget
            )
        {
            self.yaw = d[1].atan2(d[0]);
            sp.yaw = self.yaw;
        }
        // Below the horizon (NED z down) is a nose-down pitch.
        let pitch = -d[2].atan2(h);
        if self
            .roi_pitch
            .is_none_or(|p| (p - pitch).abs() > PITCH_STEP)
        {
            self.roi_pitch = Some(pitch);
            self.posture = Some((0.0, pitch));
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use crate::commander::test_support::Bench;
    use crate::commander::{Outcome, Request, V3};

    #[test]
    fn the_vehicle_faces_the_point_and_the_fuselage_looks_down_at_it_until_released() {
        let mut b = Bench::hovering(10.0);
        // 10 m East, on the ground (10 m below): facing East, looking 45° down.
        assert_eq!(
            b.ask(Request::Roi(Some(V3::new(0.0, 10.0, 0.0)))),
            Outcome::Accepted
        );
        b.run(5.0);
        let yaw = b.c.setpoint().yaw;
        assert!(
            (yaw - std::f64::consts::FRAC_PI_2).abs() < 0.01,
            "heading {yaw}"
        );
        let (roll, pitch) = b.c.take_posture().unwrap_or((9.0, 9.0));
        // The posture asked for last (a new one only when the view moves by 0.2°).
        assert!(
            roll.abs() < 1e-12 && (pitch + std::f64::consts::FRAC_PI_4).abs() < 0.01,
            "{pitch}"
        );
        assert_eq!(b.ask(Request::Roi(None)), Outcome::Accepted);
        b.tick();
        assert_eq!(b.c.take_posture(), Some((0.0, 0.0)), "level again");
        b.run(1.0);
        assert_eq!(b.c.take_posture(), None);
        assert!(matches!(
            b.ask(Request::Roi(Some(V3::new(f64::NAN, 0.0, 0.0)))),
            Outcome::Denied(_)
        ));
    }
}
