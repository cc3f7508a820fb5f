//! What comes into the commander: the [`Request`]s of ground stations and scripts and their
//! [`Outcome`], offboard setpoints, stick input (MANUAL_CONTROL or an RC receiver through
//! [`RcSticks`]) — and how long each stays fresh.

use std::sync::Arc;

use nalgebra::UnitQuaternion;
use t3_mission::MissionItem;

use super::{Commander, FlightMode, V3};

/// An offboard setpoint (SET_POSITION_TARGET_* or SET_ATTITUDE_TARGET), local NED. Each part is
/// optional, as the type masks make them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OffboardSetpoint {
    /// Position, m.
    pub position: Option<V3>,
    /// Velocity, m/s.
    pub velocity: Option<V3>,
    /// Acceleration, m/s².
    pub acceleration: Option<V3>,
    /// Heading, rad.
    pub yaw: Option<f64>,
    /// Heading rate, rad/s.
    pub yaw_rate: Option<f64>,
    /// An attitude target: the TGP attitude and the collective as a fraction of the maximum.
    pub attitude: Option<(UnitQuaternion<f64>, f64)>,
}

/// Stick input (MANUAL_CONTROL), each axis in −1…1 (throttle 0…1, 0.5 centred).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ManualInput {
    /// Pitch stick: forward positive.
    pub x: f64,
    /// Roll stick: right positive.
    pub y: f64,
    /// Throttle, 0…1.
    pub z: f64,
    /// Yaw stick: clockwise positive.
    pub r: f64,
}

/// How an RC receiver's channels map onto the sticks ([`ManualInput`]): channels 1000–2000 µs,
/// centred at 1500.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RcSticks {
    /// The channels (1-based) of roll, pitch, throttle and yaw.
    pub channels: [u8; 4],
    /// Reverse roll, pitch, throttle, yaw.
    pub reversed: [bool; 4],
}

impl Default for RcSticks {
    /// AETR: roll 1, pitch 2, throttle 3, yaw 4 (ExpressLRS's and EdgeTX's default).
    fn default() -> Self {
        Self {
            channels: [1, 2, 3, 4],
            reversed: [false; 4],
        }
    }
}

/// Around the centre, this fraction of a stick's half travel reads as centred.
const STICK_DEADBAND: f64 = 0.02;

impl RcSticks {
    /// From the receiver's configuration: `None` when it is not to be flown from.
    pub fn from_settings(s: &t3_config::daemon::CrsfSettings) -> Option<Self> {
        s.sticks.then_some(Self {
            channels: s.channel_map,
            reversed: s.reversed,
        })
    }

    /// The sticks of one RC frame; `None` when a channel is missing or outside 800–2200 µs (a
    /// receiver that is not bound, or garbage).
    pub fn input(&self, rc: &t3_hal::types::RcInput) -> Option<ManualInput> {
        let mut axis = [0.0; 4];
        for (k, a) in axis.iter_mut().enumerate() {
            let ch = usize::from(self.channels[k]).checked_sub(1)?;
            if ch >= usize::from(rc.count) {
                return None;
            }
            let us = f64::from(*rc.channels.get(ch)?);
            if !(800.0..=2200.0).contains(&us) {
                return None;
            }
            let v = ((us - 1500.0) / 500.0).clamp(-1.0, 1.0);
            let v = if self.reversed[k] { -v } else { v };
            *a = if k != 2 && v.abs() < STICK_DEADBAND {
                0.0
            } else {
                v
            };
        }
        Some(ManualInput {
            x: axis[1],
            y: axis[0],
            z: (axis[2] + 1.0) / 2.0,
            r: axis[3],
        })
    }
}

/// What DO_CHANGE_SPEED asks for (its param 2: -1 and -2 are the spec's "no change" and
/// "default").
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedChange {
    /// No change.
    Keep,
    /// Back to the cruise speed (MPC_XY_CRUISE).
    Default,
    /// This horizontal speed, m/s (0–20).
    To(f64),
}

/// What a ground station or script asks of the vehicle.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// Arm (the pre-arm checks must pass unless `force`).
    Arm {
        /// Skip the pre-arm checks.
        force: bool,
    },
    /// Disarm (refused in the air unless `force`).
    Disarm {
        /// Disarm even in the air.
        force: bool,
    },
    /// Take off to `altitude` m above the arming position (NaN: the default).
    Takeoff {
        /// Relative altitude, m.
        altitude: f64,
    },
    /// Land where it is.
    Land,
    /// Change the flight mode.
    SetMode(FlightMode),
    /// A parameter changed (already validated): index into [`crate::params::PARAMS`] and value.
    Param {
        /// Index in the table.
        index: usize,
        /// New value.
        value: f64,
    },
    /// Go to a position and hold there (DO_REPOSITION), local NED; a NaN component keeps the
    /// present one, all NaN is a pause.
    Reposition {
        /// Target.
        target: V3,
        /// Ground speed, m/s (`None`: the cruise speed).
        speed: Option<f64>,
        /// Heading, rad.
        yaw: Option<f64>,
    },
    /// Change the horizontal speed (DO_CHANGE_SPEED).
    ChangeSpeed(SpeedChange),
    /// Orbit a centre (DO_ORBIT).
    Orbit(crate::commander::OrbitRequest),
    /// Where the Follow Me target is (FOLLOW_TARGET).
    FollowTarget(crate::commander::TargetFix),
    /// Look at a region of interest, local NED (DO_SET_ROI_LOCATION), or at nothing
    /// (DO_SET_ROI_NONE).
    Roi(Option<V3>),
    /// Break (or mend) a unit (MAV_CMD_INJECT_FAILURE, SYS_FAILURE_EN allowing it): the flight
    /// thread hands it to the HAL, which alone can (the simulator does).
    InjectFailure(t3_hal::failure::Failure),
    /// A new mission (validated).
    Mission(Arc<[MissionItem]>),
    /// Make an item current (MISSION_SET_CURRENT, DO_SET_MISSION_CURRENT).
    MissionSetCurrent(u16),
    /// An offboard setpoint.
    Offboard(OffboardSetpoint),
    /// Stick input.
    Manual(ManualInput),
    /// A fuselage posture (gimbal protocol): applied by the flight thread.
    Fuselage(t3_core::FuselageMode),
    /// A new fence list (validated).
    Fence(Arc<[MissionItem]>),
    /// A new rally list (validated): Return goes to the nearest of home and these.
    Rally(Arc<[MissionItem]>),
    /// The ground-station link was lost or regained (heartbeats stopped or resumed).
    GroundStation {
        /// Heard again.
        connected: bool,
    },
}

/// The answer to a request.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Done (or started).
    Accepted,
    /// Refused, with the reason.
    Denied(String),
    /// Not something this vehicle does, with the reason (MAV_RESULT_UNSUPPORTED).
    Unsupported(String),
}

impl Commander {
    /// Is stick input coming (within its loss time)?
    pub(crate) fn has_manual_input(&self) -> bool {
        self.manual_input().is_some()
    }

    pub(in crate::commander) fn manual_input(&self) -> Option<ManualInput> {
        self.manual
            .filter(|(t, _)| self.now - t <= self.params.manual_loss)
            .map(|m| m.1)
    }

    pub(in crate::commander) fn offboard_setpoint(&self) -> Option<OffboardSetpoint> {
        self.offboard
            .filter(|(t, _)| self.now - t <= self.params.offboard_loss)
            .map(|o| o.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commander::test_support::Bench;

    #[test]
    fn stick_input_goes_stale_after_the_loss_time() {
        let mut b = Bench::new();
        b.c.params_mut().manual_loss = 0.3;
        assert!(!b.c.has_manual_input());
        b.ask(Request::Manual(ManualInput::default()));
        assert!(b.c.has_manual_input());
        b.run(0.29);
        assert!(b.c.has_manual_input());
        b.run(0.03);
        assert!(!b.c.has_manual_input());
    }

    #[test]
    fn offboard_setpoints_go_stale_after_the_loss_time() {
        let mut b = Bench::new();
        b.ask(Request::Offboard(OffboardSetpoint::default()));
        assert!(b.c.offboard_setpoint().is_some());
        b.run(b.c.params.offboard_loss + 0.02);
        assert!(b.c.offboard_setpoint().is_none());
    }
}
