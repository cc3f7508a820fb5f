//! PX4's numbers for the commander's modes and states, as ground stations expect them: the
//! main/sub modes of HEARTBEAT's `custom_mode` (QGroundControl and MAVSDK decode them as PX4's),
//! the standard modes of MAVLink's mode protocol, and MISSION_STATE. The commander knows modes;
//! only this file knows numbers.

use mavlink::dialects::common as mav;

use crate::commander::{FlightMode, MissionState};

/// PX4 `(main_mode, sub_mode)` of a mode.
pub(super) fn main_sub(m: FlightMode) -> (u8, u8) {
    match m {
        FlightMode::Manual => (1, 0),
        FlightMode::Altitude => (2, 0),
        FlightMode::Position => (3, 0),
        FlightMode::Orbit => (3, 1),
        FlightMode::Takeoff => (4, 2),
        FlightMode::Hold => (4, 3),
        FlightMode::Mission => (4, 4),
        FlightMode::Return => (4, 5),
        FlightMode::Land => (4, 6),
        FlightMode::FollowTarget => (4, 8),
        FlightMode::Offboard => (6, 0),
        FlightMode::Stabilized => (7, 0),
    }
}

/// HEARTBEAT `custom_mode`: `main << 16 | sub << 24`.
pub(super) fn custom_mode(m: FlightMode) -> u32 {
    let (main, sub) = main_sub(m);
    (u32::from(main) << 16) | (u32::from(sub) << 24)
}

/// The mode of PX4 main/sub numbers, if it is one of ours. PX4's Auto.Ready (4/1) is read as
/// Hold.
pub(super) fn mode_of(main: u8, sub: u8) -> Option<FlightMode> {
    if (main, sub) == (4, 1) {
        return Some(FlightMode::Hold);
    }
    FlightMode::ALL
        .into_iter()
        .find(|m| main_sub(*m) == (main, sub))
}

/// The standard mode (MAV_STANDARD_MODE) a mode is, if any.
pub(super) fn standard_mode(m: FlightMode) -> mav::MavStandardMode {
    use mav::MavStandardMode as S;
    match m {
        FlightMode::Position => S::MAV_STANDARD_MODE_POSITION_HOLD,
        FlightMode::Altitude => S::MAV_STANDARD_MODE_ALTITUDE_HOLD,
        FlightMode::Takeoff => S::MAV_STANDARD_MODE_TAKEOFF,
        FlightMode::Land => S::MAV_STANDARD_MODE_LAND,
        FlightMode::Return => S::MAV_STANDARD_MODE_SAFE_RECOVERY,
        FlightMode::Mission => S::MAV_STANDARD_MODE_MISSION,
        FlightMode::Orbit => S::MAV_STANDARD_MODE_ORBIT,
        FlightMode::Manual
        | FlightMode::Stabilized
        | FlightMode::Hold
        | FlightMode::Offboard
        | FlightMode::FollowTarget => S::MAV_STANDARD_MODE_NON_STANDARD,
    }
}

/// MISSION_CURRENT's `mission_state`.
pub(super) fn mission_state(s: MissionState) -> mav::MissionState {
    use mav::MissionState as M;
    match s {
        MissionState::NoMission => M::MISSION_STATE_NO_MISSION,
        MissionState::NotStarted => M::MISSION_STATE_NOT_STARTED,
        MissionState::Active => M::MISSION_STATE_ACTIVE,
        MissionState::Paused => M::MISSION_STATE_PAUSED,
        MissionState::Complete => M::MISSION_STATE_COMPLETE,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_mode_has_its_own_number_and_reads_back() {
        let mut seen = std::collections::HashSet::new();
        for m in FlightMode::ALL {
            assert!(seen.insert(custom_mode(m)), "{m:?} shares its number");
            let (main, sub) = main_sub(m);
            assert_eq!(mode_of(main, sub), Some(m));
        }
        // PX4's numbers, as QGroundControl decodes them: Auto.Loiter, Posctl, Offboard.
        assert_eq!(custom_mode(FlightMode::Hold), (4 << 16) | (3 << 24));
        assert_eq!(custom_mode(FlightMode::Position), 3 << 16);
        assert_eq!(custom_mode(FlightMode::Offboard), 6 << 16);
        assert_eq!(mode_of(4, 1), Some(FlightMode::Hold), "Auto.Ready");
        assert_eq!(custom_mode(FlightMode::FollowTarget), (4 << 16) | (8 << 24));
        assert_eq!(mode_of(4, 7), None, "Auto.RTGS is not ours");
        assert_eq!(mode_of(4, 9), None, "Auto.Precland is not ours");
    }

    #[test]
    fn mission_states_are_the_spec_numbers() {
        let n = |s| mission_state(s) as u8;
        assert_eq!(
            [
                n(MissionState::NoMission),
                n(MissionState::NotStarted),
                n(MissionState::Active),
                n(MissionState::Paused),
                n(MissionState::Complete)
            ],
            [1, 2, 3, 4, 5]
        );
    }
}
