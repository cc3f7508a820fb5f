//! The commander: arming, flight modes (PX4's encoding, as ground stations expect) and the
//! navigation of each mode — take-off (spool-up, climb), hold and guided go-to, land (ground
//! contact, landed detection, auto-disarm), return (climb, cruise home, land), mission (the
//! [`t3_mission::Executor`]), offboard setpoints with their loss timeout, and the stick modes
//! (position, altitude, stabilized, manual) from MANUAL_CONTROL. Pure and synchronous:
//! [`Commander::handle`] takes a request, [`Commander::update`] runs once per tick after the
//! estimator and gives the flight core its setpoint and collective limit.
//!
//! Every mode ends in a position setpoint with feed-forward: a stick or attitude mode holds the
//! present position and velocity (so their errors are zero) and puts what the pilot asks for
//! into the acceleration feed-forward, which the outer loop turns into the TGP's tilt and the
//! collective. So the flight core has one interface, whatever the mode.

use std::sync::Arc;

use nalgebra::{UnitQuaternion, Vector3};
use t3_hal::geo::LocalFrame;
use t3_mission::{Context, Executor, Fence, MissionItem, Nav, Progress, VehicleState};

use t3_core::Estimate;
use t3_core::land_detector::{LandDetector, LandDetectorParams};
use t3_core::position_control::PositionSetpoint;

type V3 = Vector3<f64>;

/// A flight mode, with PX4's main/sub mode numbers.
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
}

impl FlightMode {
    /// PX4 `(main_mode, sub_mode)`.
    pub fn px4(self) -> (u8, u8) {
        match self {
            FlightMode::Manual => (1, 0),
            FlightMode::Altitude => (2, 0),
            FlightMode::Position => (3, 0),
            FlightMode::Takeoff => (4, 2),
            FlightMode::Hold => (4, 3),
            FlightMode::Mission => (4, 4),
            FlightMode::Return => (4, 5),
            FlightMode::Land => (4, 6),
            FlightMode::Offboard => (6, 0),
            FlightMode::Stabilized => (7, 0),
        }
    }

    /// HEARTBEAT `custom_mode`: `main << 16 | sub << 24`.
    pub fn custom_mode(self) -> u32 {
        let (main, sub) = self.px4();
        (u32::from(main) << 16) | (u32::from(sub) << 24)
    }

    /// Every mode, in the order AVAILABLE_MODES lists them.
    pub const ALL: [FlightMode; 10] = [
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
        }
    }

    /// The mode of PX4 main/sub numbers, if it is one of ours. PX4's Auto.Ready (4/1) is read
    /// as Hold.
    pub fn from_px4(main: u8, sub: u8) -> Option<Self> {
        if (main, sub) == (4, 1) {
            return Some(FlightMode::Hold);
        }
        Self::ALL.into_iter().find(|m| m.px4() == (main, sub))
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
}

/// What the commander gives the flight core this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Guidance {
    /// The setpoint, `None` while disarmed.
    pub setpoint: Option<PositionSetpoint>,
    /// Cap on the collective (spool-up, ground contact), N.
    pub thrust_limit: Option<f64>,
}

/// Where the mission stands, for MISSION_CURRENT and MISSION_ITEM_REACHED.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MissionStatus {
    /// Current item.
    pub current: u16,
    /// Items.
    pub total: u16,
    /// MAVLink MISSION_STATE: 1 none, 2 not started, 3 active, 4 paused, 5 complete.
    pub state: u8,
    /// Items reached so far (a counter).
    pub reached_count: u64,
    /// The last up to 16 reached, oldest first.
    pub reached: [u16; 16],
}

/// Tunables of the navigation (parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommanderParams {
    /// Take-off altitude when a command gives none, m (MIS_TAKEOFF_ALT).
    pub takeoff_altitude: f64,
    /// Return altitude above home, m (RTL_RETURN_ALT).
    pub return_altitude: f64,
    /// Horizontal cruise speed, m/s (MPC_XY_CRUISE).
    pub cruise_speed: f64,
    /// Offboard setpoints older than this leave Offboard, s (COM_OF_LOSS_T).
    pub offboard_loss: f64,
    /// Stick input older than this leaves a stick mode, s.
    pub manual_loss: f64,
    /// Largest tilt the sticks ask for, rad.
    pub manual_tilt: f64,
    /// Largest horizontal speed the sticks ask for, m/s.
    pub manual_speed: f64,
    /// What a geofence breach does (GF_ACTION, PX4's numbers): 0 nothing, 1 warn, 2 hold,
    /// 3 return, 5 land.
    pub fence_action: i32,
    /// Largest height above home, m; 0 for none (GF_MAX_VER_DIST).
    pub fence_max_height: f64,
}

impl Default for CommanderParams {
    fn default() -> Self {
        Self {
            takeoff_altitude: 2.5,
            return_altitude: 10.0,
            cruise_speed: 5.0,
            offboard_loss: 1.0,
            manual_loss: 1.0,
            manual_tilt: 30f64.to_radians(),
            manual_speed: 5.0,
            fence_action: 2,
            fence_max_height: 0.0,
        }
    }
}

const SPOOL_UP: f64 = 1.0;
const CLIMB_RATE: f64 = 1.0;
const LAND_SPEED: f64 = 0.7;
const ACCEL: f64 = 1.5;
const VZ_UP: f64 = 1.5;
const VZ_DOWN: f64 = 1.0;
/// Largest heading rate of a setpoint, rad/s.
const YAW_RATE: f64 = 0.8;
/// Largest extra acceleration of the blend that carries the setpoint's velocity into a new
/// leg, m/s².
const BLEND_ACCEL: f64 = 2.0;

/// A straight move from `from` to `to` with a trapezoidal speed profile: it starts at `v0` and
/// ends at `v1` along the line (zero for a stop; more when the next leg carries on, so a
/// pass-through waypoint is not a stop).
///
/// A leg that starts while the setpoint moves across it (a corner, a new target in flight) carries
/// the difference `Δv` between the setpoint's velocity and the profile's through a blend
/// `e(t) = Δv·t·(1 − t/T)³` added to the profile: position, velocity and acceleration join the old
/// motion without a jump in velocity, and `e`, `ė` and `ë` are all zero at `T`. `T` is chosen so
/// that the blend's acceleration stays under [`BLEND_ACCEL`] (its largest, `6|Δv|/T`, is at the
/// start), and is never longer than the leg — except for a leg of no length, a stop, which lasts
/// as long as its blend: the setpoint brakes, overshoots by `0.1·|Δv|·T` at most and comes back.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Leg {
    from: V3,
    to: V3,
    t0: f64,
    speed: f64,
    v0: f64,
    v1: f64,
    blend: Option<(V3, f64)>,
}

impl Leg {
    fn new(from: V3, to: V3, t0: f64, cruise: f64) -> Self {
        Self::with_speeds(from, to, t0, cruise, 0.0, 0.0)
    }

    fn with_speeds(from: V3, to: V3, t0: f64, cruise: f64, v0: f64, v1: f64) -> Self {
        let d = to - from;
        let len = d.norm();
        let mut speed = cruise.max(0.1);
        if len > 1e-6 {
            let vz_max = if d[2] < 0.0 { VZ_UP } else { VZ_DOWN };
            let dz = (d[2] / len).abs();
            if dz > 1e-6 {
                speed = speed.min(vz_max / dz);
            }
        }
        let v0 = v0.clamp(0.0, speed);
        // No faster at the end than the leg lets it accelerate to.
        let v1 = v1
            .clamp(0.0, speed)
            .min((v0 * v0 + 2.0 * ACCEL * len).sqrt());
        Self {
            from,
            to,
            t0,
            speed,
            v0,
            v1,
            blend: None,
        }
    }

    /// This leg, joined to a setpoint moving at `velocity` when it starts (see the type's docs).
    fn joining(mut self, velocity: V3) -> Self {
        let d = self.to - self.from;
        let len = d.norm();
        let profile_v0 = if len > 1e-6 {
            d / len * self.v0
        } else {
            V3::zeros()
        };
        let dv = velocity - profile_v0;
        if dv.norm() > 0.05 && dv.iter().all(|x| x.is_finite()) {
            // A leg of no length (a stop) lasts as long as its blend: it brakes and comes back.
            let cap = if len > 1e-6 {
                self.duration()
            } else {
                f64::INFINITY
            };
            let t = (6.0 * dv.norm() / BLEND_ACCEL).min(cap);
            if t > 0.05 {
                self.blend = Some((dv, t));
            }
        }
        self
    }

    /// How long the profile lasts, s.
    fn duration(&self) -> f64 {
        self.timing().map_or(0.0, |(_, t1, t2, t3)| t1 + t2 + t3)
    }

    /// The profile's peak speed and the durations of its three phases (none for a leg of no
    /// length).
    fn timing(&self) -> Option<(f64, f64, f64, f64)> {
        let len = (self.to - self.from).norm();
        if len < 1e-6 {
            return None;
        }
        let (v, v0, v1, a) = (self.speed, self.v0, self.v1, ACCEL);
        let a_d = self.decel(len);
        // Accelerate v0 → vp, cruise, decelerate vp → v1.
        let full = (v * v - v0 * v0) / (2.0 * a) + (v * v - v1 * v1) / (2.0 * a_d);
        let vp = if full <= len {
            v
        } else {
            ((2.0 * len * a * a_d + a_d * v0 * v0 + a * v1 * v1) / (a + a_d))
                .sqrt()
                .max(v0.max(v1))
        };
        let t1 = (vp - v0) / a;
        let s1 = 0.5 * (v0 + vp) * t1;
        let t3 = (vp - v1) / a_d;
        let s3 = 0.5 * (vp + v1) * t3;
        let t2 = ((len - s1 - s3) / vp).max(0.0);
        Some((vp, t1, t2, t3))
    }

    /// Braking harder than ACCEL only when the leg is too short to stop from v0.
    fn decel(&self, len: f64) -> f64 {
        ACCEL.max((self.v0 * self.v0 - self.v1 * self.v1) / (2.0 * len))
    }

    /// Position, velocity, acceleration at `now`, and whether the profile has ended.
    fn eval(&self, now: f64) -> (V3, V3, V3, bool) {
        let t = (now - self.t0).max(0.0);
        let (p, v, a, done) = self.eval_profile(t);
        match self.blend {
            Some((dv, tb)) if t < tb => {
                let tau = t / tb;
                let r = 1.0 - tau;
                (
                    p + dv * (t * r * r * r),
                    v + dv * (r * r * r - 3.0 * tau * r * r),
                    a + dv * ((-6.0 * r * r + 6.0 * tau * r) / tb),
                    false,
                )
            }
            _ => (p, v, a, done),
        }
    }

    /// The straight profile `t` s after its start.
    fn eval_profile(&self, t: f64) -> (V3, V3, V3, bool) {
        let Some((vp, t1, t2, t3)) = self.timing() else {
            return (self.to, V3::zeros(), V3::zeros(), true);
        };
        let d = self.to - self.from;
        let len = d.norm();
        let u = d / len;
        let (v0, a) = (self.v0, ACCEL);
        let a_d = self.decel(len);
        let s1 = 0.5 * (v0 + vp) * t1;
        let (s, sv, sa) = if t < t1 {
            (v0 * t + 0.5 * a * t * t, v0 + a * t, a)
        } else if t < t1 + t2 {
            (s1 + vp * (t - t1), vp, 0.0)
        } else if t < t1 + t2 + t3 {
            let td = t - t1 - t2;
            (
                s1 + vp * t2 + vp * td - 0.5 * a_d * td * td,
                vp - a_d * td,
                -a_d,
            )
        } else {
            return (self.to, V3::zeros(), V3::zeros(), true);
        };
        (self.from + u * s.min(len), u * sv, u * sa, false)
    }
}

/// The phases of Return.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ReturnPhase {
    /// To the return height, from where the setpoint brakes to a stop (fixed when it starts).
    Climb(Option<V3>),
    Cruise,
    Land,
}

/// The commander.
#[derive(Debug, Clone)]
pub struct Commander {
    armed: bool,
    mode: FlightMode,
    arm_time: f64,
    home: Option<V3>,
    frame: Option<LocalFrame>,
    /// The last setpoint: trajectories start from it, modes hand over through it.
    sp: PositionSetpoint,
    leg: Option<Leg>,
    takeoff_from: Option<(f64, V3, f64)>,
    land_from: Option<(f64, V3)>,
    ret: ReturnPhase,
    ground_contact: bool,
    detector: LandDetector,
    weight: f64,
    max_collective: f64,
    params: CommanderParams,
    speed: Option<f64>,
    yaw: f64,
    /// The heading actually given (slewed towards `yaw`).
    yaw_out: f64,
    mission: Option<Executor>,
    offboard: Option<(f64, OffboardSetpoint)>,
    manual: Option<(f64, ManualInput)>,
    landed: bool,
    gcs_connected: Option<bool>,
    posture: Option<(f64, f64)>,
    fence_items: Arc<[MissionItem]>,
    rally_items: Arc<[MissionItem]>,
    /// The fence and the rally points in the local frame they were made for.
    fence: Option<(LocalFrame, Fence, Vec<V3>)>,
    breached: bool,
    now: f64,
    last_update: f64,
    event: (u32, &'static str),
    utc_at_zero: Option<f64>,
    /// Offboard was left for lack of setpoints (until a setpoint comes again).
    lost_offboard: bool,
    /// A stick mode was left for lack of input (until input comes again).
    lost_manual: bool,
}

/// How far a setpoint moving at `v` goes while braking to a stop at [`ACCEL`].
fn stopping_offset(v: &V3) -> V3 {
    if v.iter().all(|x| x.is_finite()) {
        v * (v.norm() / (2.0 * ACCEL))
    } else {
        V3::zeros()
    }
}

fn hold_at(p: V3, yaw: f64) -> PositionSetpoint {
    PositionSetpoint {
        position: p,
        velocity: V3::zeros(),
        acceleration: V3::zeros(),
        yaw,
    }
}

impl Commander {
    /// A disarmed commander for a vehicle of `weight` N whose rotors give at most
    /// `max_collective` N together.
    pub fn new(weight: f64, max_collective: f64) -> Self {
        Self {
            armed: false,
            mode: FlightMode::Hold,
            arm_time: 0.0,
            home: None,
            frame: None,
            sp: hold_at(V3::zeros(), 0.0),
            leg: None,
            takeoff_from: None,
            land_from: None,
            ret: ReturnPhase::Climb(None),
            ground_contact: false,
            detector: LandDetector::new(LandDetectorParams::default()),
            weight,
            max_collective,
            params: CommanderParams::default(),
            speed: None,
            yaw: 0.0,
            yaw_out: 0.0,
            mission: None,
            offboard: None,
            manual: None,
            landed: true,
            gcs_connected: None,
            posture: None,
            fence_items: Arc::from(Vec::new()),
            rally_items: Arc::from(Vec::new()),
            fence: None,
            breached: false,
            now: 0.0,
            last_update: 0.0,
            event: (0, ""),
            utc_at_zero: None,
            lost_offboard: false,
            lost_manual: false,
        }
    }

    /// Offboard setpoints were lost and have not come back.
    pub fn offboard_lost(&self) -> bool {
        self.lost_offboard
    }

    /// Stick input was lost in a stick mode and has not come back.
    pub fn manual_lost(&self) -> bool {
        self.lost_manual
    }

    /// Outside the geofence now.
    pub fn fence_breached(&self) -> bool {
        self.breached
    }

    /// Acts on a failsafe the monitor raised: says so (STATUSTEXT), and holds, returns (or lands
    /// when it cannot return), lands or disarms. A landing already under way goes on.
    pub fn failsafe(
        &mut self,
        fault: crate::failsafe::Fault,
        action: crate::failsafe::Action,
        est: &Estimate,
    ) {
        use crate::failsafe::Action;
        if !self.armed {
            return;
        }
        let landing = self.mode == FlightMode::Land
            || (self.mode == FlightMode::Return && matches!(self.ret, ReturnPhase::Land));
        let action = match action {
            Action::Return if self.home.is_none() || self.landed || self.frame.is_none() => {
                Action::Land
            }
            a => a,
        };
        match action {
            Action::None => return,
            Action::Warn => {}
            Action::Hold if !landing && !self.landed => {
                self.mode = FlightMode::Hold;
                self.leg = Some(self.stop_at(self.sp.position, est.position, self.now));
            }
            Action::Return if !landing => {
                self.mode = FlightMode::Return;
                self.ret = ReturnPhase::Climb(None);
                self.leg = None;
                self.land_from = None;
            }
            Action::Land if !landing && !self.landed => self.start_land(est),
            Action::Disarm => self.disarm(),
            _ => {}
        }
        self.tell(fault.text(action));
    }

    /// The navigation tunables, to change between ticks.
    pub fn params_mut(&mut self) -> &mut CommanderParams {
        &mut self.params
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

    /// Sets the clock: UTC (Unix seconds) at flight time zero. Flight time is simulated time in
    /// simulation, so the clock runs at the simulator's speed.
    pub fn set_utc_at_zero(&mut self, utc: f64) {
        self.utc_at_zero = utc.is_finite().then_some(utc);
    }

    /// UTC now, Unix seconds, when the clock is set.
    pub fn utc(&self) -> Option<f64> {
        self.utc_at_zero.map(|u| u + self.now)
    }

    /// The frame mission items are placed in: `f`, with home (or the origin before arming).
    fn context(&self, f: LocalFrame) -> Context {
        Context {
            frame: f,
            home: self.home.unwrap_or_else(V3::zeros),
            utc: self.utc(),
        }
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

    /// Armed.
    pub fn armed(&self) -> bool {
        self.armed
    }
    /// The flight mode.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }
    /// On the ground.
    pub fn landed(&self) -> bool {
        self.landed
    }
    /// The arming position (local NED), once armed.
    pub fn home(&self) -> Option<V3> {
        self.home
    }
    /// The last event worth telling the ground station (a counter and the text).
    pub fn event(&self) -> (u32, &'static str) {
        self.event
    }

    fn tell(&mut self, text: &'static str) {
        self.event = (self.event.0.wrapping_add(1), text);
    }

    /// Where the mission stands.
    pub fn mission_status(&self) -> MissionStatus {
        let Some(m) = &self.mission else {
            return MissionStatus {
                state: 1,
                ..MissionStatus::default()
            };
        };
        let (reached_count, reached) = m.reached();
        let state = if m.total() == 0 {
            1
        } else {
            match m.progress() {
                Progress::NotStarted => 2,
                Progress::Complete => 5,
                Progress::Active if self.mode == FlightMode::Mission && self.armed => 3,
                Progress::Active => 4,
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

    /// Handles a request at the present estimate.
    pub fn handle(&mut self, request: Request, est: &Estimate) -> Outcome {
        match request {
            // The pre-arm checks are the flight loop's (crate::preflight); a forced arming
            // skipped them, and the flight loop said so.
            Request::Arm { force: _ } => {
                if self.armed {
                    return Outcome::Accepted;
                }
                self.armed = true;
                self.arm_time = self.now;
                // Keep the heading it has.
                let (_, _, heading) = est.q_fp.euler_angles();
                self.yaw = heading;
                self.yaw_out = heading;
                self.home = Some(est.position);
                self.sp = hold_at(est.position, self.yaw);
                self.leg = None;
                self.landed = true;
                self.detector.reset();
                match self.mode {
                    // Take-off asked for while disarmed (QGroundControl arms after it): climb.
                    FlightMode::Takeoff => {
                        let alt = self.takeoff_from.map_or(f64::NAN, |t| t.2);
                        self.start_takeoff(alt, est);
                    }
                    FlightMode::Mission
                    | FlightMode::Offboard
                    | FlightMode::Manual
                    | FlightMode::Stabilized
                    | FlightMode::Altitude
                    | FlightMode::Position => {}
                    _ => self.mode = FlightMode::Hold,
                }
                Outcome::Accepted
            }
            Request::Disarm { force } => {
                if !self.armed {
                    return Outcome::Accepted;
                }
                if !force && !self.landed {
                    return Outcome::Denied("Disarming denied: not landed".into());
                }
                self.disarm();
                Outcome::Accepted
            }
            Request::Takeoff { altitude } => {
                if !self.armed {
                    if !est.healthy {
                        return Outcome::Denied("Takeoff denied: estimator not ready".into());
                    }
                    // Armed next (QGroundControl's order): remember the altitude.
                    self.takeoff_from = Some((f64::INFINITY, est.position, altitude));
                    self.mode = FlightMode::Takeoff;
                    return Outcome::Accepted;
                }
                self.start_takeoff(altitude, est);
                Outcome::Accepted
            }
            Request::Land => {
                if !self.armed {
                    return Outcome::Denied("Land denied: disarmed".into());
                }
                self.start_land(est);
                Outcome::Accepted
            }
            Request::SetMode(mode) => self.set_mode(mode, est),
            // Parameters and the fuselage are applied by the flight thread, which owns the core.
            Request::Param { .. } | Request::Fuselage(_) => Outcome::Accepted,
            Request::Reposition { target, speed, yaw } => {
                if !self.armed || self.landed {
                    return Outcome::Denied("Reposition denied: not flying".into());
                }
                let here = self.sp.position;
                let t = V3::new(
                    if target[0].is_finite() {
                        target[0]
                    } else {
                        here[0]
                    },
                    if target[1].is_finite() {
                        target[1]
                    } else {
                        here[1]
                    },
                    if target[2].is_finite() {
                        target[2]
                    } else {
                        here[2]
                    },
                );
                if let Some(y) = yaw {
                    self.yaw = y;
                }
                if let Some(s) = speed {
                    self.speed = Some(s);
                }
                self.mode = FlightMode::Hold;
                self.land_from = None;
                self.takeoff_from = None;
                // All NaN: a pause where it is now.
                let target = if target.iter().all(|c| !c.is_finite()) {
                    est.position
                } else {
                    t
                };
                self.leg =
                    Some(Leg::new(here, target, self.now, self.cruise()).joining(self.sp.velocity));
                Outcome::Accepted
            }
            Request::ChangeSpeed(change) => {
                let v = match change {
                    SpeedChange::Keep => return Outcome::Accepted,
                    SpeedChange::Default => {
                        self.speed = None;
                        self.cruise()
                    }
                    SpeedChange::To(v) if v.is_finite() && v > 0.0 && v <= 20.0 => {
                        self.speed = Some(v);
                        v
                    }
                    SpeedChange::To(_) => {
                        return Outcome::Denied("Speed change denied: out of range".into());
                    }
                };
                // The leg in progress goes on at the new speed.
                if let Some(l) = self.leg {
                    let from = self.sp.position;
                    let d = l.to - from;
                    let v0 = if d.norm() > 1e-6 {
                        self.sp.velocity.dot(&(d / d.norm())).max(0.0)
                    } else {
                        0.0
                    };
                    self.leg = Some(
                        Leg::with_speeds(from, l.to, self.now, v, v0, l.v1)
                            .joining(self.sp.velocity),
                    );
                }
                Outcome::Accepted
            }
            Request::Mission(items) => {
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
            Request::MissionSetCurrent(seq) => {
                if self.mission.as_mut().is_some_and(|m| m.set_current(seq)) {
                    Outcome::Accepted
                } else {
                    Outcome::Denied("No such mission item".into())
                }
            }
            Request::Offboard(sp) => {
                self.lost_offboard = false;
                self.offboard = Some((self.now, sp));
                Outcome::Accepted
            }
            Request::Manual(input) => {
                self.lost_manual = false;
                self.manual = Some((self.now, input));
                Outcome::Accepted
            }
            Request::Fence(items) => {
                self.fence_items = items;
                if let Some(f) = self.frame {
                    self.rebuild_fence(f);
                }
                Outcome::Accepted
            }
            Request::Rally(items) => {
                self.rally_items = items;
                if let Some(f) = self.frame {
                    self.rebuild_fence(f);
                }
                Outcome::Accepted
            }
            Request::GroundStation { connected } => {
                self.gcs_connected = Some(connected);
                Outcome::Accepted
            }
        }
    }

    /// A fuselage posture (roll, pitch, rad) a mission item asked for since the last call: the
    /// flight loop hands it to the core.
    pub fn take_posture(&mut self) -> Option<(f64, f64)> {
        self.posture.take()
    }

    /// The position setpoint of the last tick.
    pub fn setpoint(&self) -> PositionSetpoint {
        self.sp
    }

    /// Whether a ground station is heard (`None` until one has been): the links' heartbeat
    /// monitor says so; the failsafe that acts on it comes with the safety issue.
    pub fn gcs_connected(&self) -> Option<bool> {
        self.gcs_connected
    }

    fn cruise(&self) -> f64 {
        self.speed.unwrap_or(self.params.cruise_speed)
    }

    /// Is stick input coming (within its loss time)?
    pub(crate) fn has_manual_input(&self) -> bool {
        self.manual_input().is_some()
    }

    /// Says `text` (STATUSTEXT and the log), e.g. a forced arming.
    pub fn announce(&mut self, text: &'static str) {
        self.tell(text);
    }

    fn manual_input(&self) -> Option<ManualInput> {
        self.manual
            .filter(|(t, _)| self.now - t <= self.params.manual_loss)
            .map(|m| m.1)
    }

    fn offboard_setpoint(&self) -> Option<OffboardSetpoint> {
        self.offboard
            .filter(|(t, _)| self.now - t <= self.params.offboard_loss)
            .map(|o| o.1)
    }

    fn set_mode(&mut self, mode: FlightMode, est: &Estimate) -> Outcome {
        match mode {
            FlightMode::Land if self.armed => self.start_land(est),
            FlightMode::Land => return Outcome::Denied("Land denied: disarmed".into()),
            FlightMode::Takeoff => {
                return self.handle(Request::Takeoff { altitude: f64::NAN }, est);
            }
            FlightMode::Hold => {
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

    fn start_takeoff(&mut self, altitude: f64, est: &Estimate) {
        let alt = if altitude.is_finite() && altitude > 0.0 {
            altitude.min(100.0)
        } else {
            self.params.takeoff_altitude
        };
        let (from, climb) = if self.landed {
            (est.position, alt)
        } else {
            // In the air the altitude is above home, as on the ground: climb to it, never by
            // it again; already higher, hold the height (PX4's navigator does the same).
            let from = self.sp.position;
            let base = self.home.map_or(from[2], |h| h[2]);
            (from, (from[2] - (base - alt)).max(0.0))
        };
        self.takeoff_from = Some((self.now.max(self.arm_time + SPOOL_UP), from, climb));
        self.leg = None;
        self.mode = FlightMode::Takeoff;
    }

    fn start_land(&mut self, est: &Estimate) {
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

    fn disarm(&mut self) {
        self.armed = false;
        self.lost_offboard = false;
        self.lost_manual = false;
        self.takeoff_from = None;
        self.land_from = None;
        self.leg = None;
        self.ground_contact = false;
        self.landed = true;
        self.mode = FlightMode::Hold;
    }

    /// One tick: the setpoint for the flight core. `thrust` is the collective of the last tick, N.
    pub fn update(&mut self, now: f64, est: &Estimate, thrust: f64) -> Guidance {
        let dt = (now - self.last_update).clamp(0.0, 0.1);
        self.last_update = now;
        self.now = now;
        if !self.armed {
            return Guidance {
                setpoint: None,
                thrust_limit: None,
            };
        }
        // Losses: offboard setpoints and stick input time out into Hold (PX4's default action).
        if self.mode == FlightMode::Offboard && self.offboard_setpoint().is_none() {
            self.tell("Offboard setpoints lost: holding");
            self.lost_offboard = true;
            self.mode = FlightMode::Hold;
            self.leg = Some(self.stop_at(self.sp.position, est.position, now));
        }
        if self.mode.is_manual()
            && self.manual.is_some()
            && self.manual_input().is_none()
            && !self.landed
        {
            self.tell("Manual control lost: holding");
            self.lost_manual = true;
            self.manual = None;
            self.mode = FlightMode::Hold;
            self.leg = Some(self.stop_at(est.position, est.position, now));
        }
        self.check_fence(now, est);
        let g = match self.mode {
            FlightMode::Takeoff => self.fly_takeoff(now, est),
            FlightMode::Land => self.fly_land(now, est, thrust),
            FlightMode::Hold => self.fly_hold(now, est),
            FlightMode::Return => self.fly_return(now, est, thrust),
            FlightMode::Mission => self.fly_mission(now, est, thrust),
            FlightMode::Offboard => self.fly_offboard(dt, est),
            FlightMode::Position => self.fly_position(dt, est),
            FlightMode::Altitude | FlightMode::Manual | FlightMode::Stabilized => {
                self.fly_sticks(dt, est)
            }
        };
        let mut g = g;
        if let Some(sp) = g.setpoint.as_mut() {
            // Heading changes are slewed (a step would saturate the yaw loop of both parts).
            let err = (sp.yaw - self.yaw_out + std::f64::consts::PI)
                .rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            let step = YAW_RATE * dt;
            self.yaw_out += err.clamp(-step, step);
            sp.yaw = self.yaw_out;
            self.sp = *sp;
        }
        g
    }

    /// A breach of the geofence (or of its height) does what GF_ACTION says, once per breach.
    fn check_fence(&mut self, now: f64, est: &Estimate) {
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

    /// Where Return goes: the nearest (horizontally) of home and the rally points.
    fn return_point(&self, from: &V3) -> Option<V3> {
        let home = self.home?;
        let rally = self
            .fence
            .as_ref()
            .map_or(&[][..], |(_, _, r)| r.as_slice());
        Some(
            std::iter::once(home)
                .chain(rally.iter().copied())
                .min_by(|a, b| {
                    (a.xy() - from.xy())
                        .norm()
                        .total_cmp(&(b.xy() - from.xy()).norm())
                })
                .unwrap_or(home),
        )
    }

    fn idle_on_ground(&self, p: V3) -> Guidance {
        // Armed on the ground, waiting for a take-off: idle.
        Guidance {
            setpoint: Some(hold_at(p + V3::new(0.0, 0.0, 1.0), self.yaw)),
            thrust_limit: Some(0.2 * self.weight),
        }
    }

    fn fly_takeoff(&mut self, now: f64, est: &Estimate) -> Guidance {
        let Some((t0, from, alt)) = self.takeoff_from else {
            self.mode = FlightMode::Hold;
            return self.fly_hold(now, est);
        };
        let spooling = now < self.arm_time + SPOOL_UP;
        let climbed = ((now - t0) * CLIMB_RATE).clamp(0.0, alt);
        if climbed > 0.3 {
            self.landed = false;
        }
        let mut sp = hold_at(from - V3::new(0.0, 0.0, climbed), self.yaw);
        if climbed < alt {
            sp.velocity[2] = if now > t0 { -CLIMB_RATE } else { 0.0 };
        } else if (est.position[2] - sp.position[2]).abs() < 0.2 {
            self.takeoff_from = None;
            self.leg = Some(Leg::new(sp.position, sp.position, now, 1.0));
            self.mode = FlightMode::Hold;
        }
        Guidance {
            setpoint: Some(sp),
            thrust_limit: (spooling || now < t0).then_some(0.3 * self.weight),
        }
    }

    fn fly_land(&mut self, now: f64, est: &Estimate, thrust: f64) -> Guidance {
        let (t0, from) = *self.land_from.get_or_insert((now, self.sp.position));
        let sp = PositionSetpoint {
            position: from + V3::new(0.0, 0.0, LAND_SPEED * (now - t0)),
            velocity: V3::new(0.0, 0.0, LAND_SPEED),
            acceleration: V3::zeros(),
            yaw: self.yaw,
        };
        if sp.position[2] - est.position[2] > 0.3 && est.velocity[2] < 0.15 {
            self.ground_contact = true;
        }
        if self
            .detector
            .update(now, &est.velocity, thrust, self.weight)
        {
            // Landed: disarm (PX4's auto-disarm after landing).
            self.landed = true;
            self.disarm();
            return Guidance {
                setpoint: None,
                thrust_limit: None,
            };
        }
        Guidance {
            setpoint: Some(sp),
            thrust_limit: self.ground_contact.then_some(0.3 * self.weight),
        }
    }

    fn follow_leg(&mut self, now: f64) -> (PositionSetpoint, bool) {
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

    fn fly_hold(&mut self, now: f64, est: &Estimate) -> Guidance {
        if self.landed {
            return self.idle_on_ground(self.home.unwrap_or(est.position));
        }
        let (sp, _) = self.follow_leg(now);
        Guidance {
            setpoint: Some(sp),
            thrust_limit: None,
        }
    }

    /// A leg that stops the setpoint and holds (a hold, a pause, a failsafe): from `from` to `to`,
    /// or, while moving, to where braking at [`ACCEL`] from the setpoint's velocity ends beyond
    /// `to` — as PX4 holds where the vehicle comes to a stop, not where the command found it.
    fn stop_at(&self, from: V3, to: V3, now: f64) -> Leg {
        let v = self.sp.velocity;
        let to = to + stopping_offset(&v);
        let d = to - from;
        let v0 = if d.norm() > 1e-6 {
            v.dot(&(d / d.norm())).max(0.0)
        } else {
            0.0
        };
        Leg::with_speeds(from, to, now, v.norm().max(1.0), v0, 0.0).joining(v)
    }

    /// Moves along a leg to `target`, starting a new leg when the target changes.
    fn go_to(&mut self, now: f64, target: V3) -> Guidance {
        self.go_through(now, target, None)
    }

    /// As [`Self::go_to`]; with `next`, the waypoint is passed through towards it: the leg
    /// ends at a speed that falls with the turn (full for straight on, a quarter at 90°, none
    /// for a reversal), and every leg starts at the speed the setpoint has along it.
    fn go_through(&mut self, now: f64, target: V3, next: Option<V3>) -> Guidance {
        let new = self.leg.is_none_or(|l| (l.to - target).norm() > 1e-3);
        if new {
            let from = self.sp.position;
            let d = target - from;
            let cruise = self.cruise();
            let (v0, v1) = if d.norm() > 1e-6 {
                let u = d / d.norm();
                let v0 = self.sp.velocity.dot(&u).max(0.0);
                let v1 = next
                    .map(|n| n - target)
                    .filter(|e| e.norm() > 1e-6)
                    .map_or(0.0, |e| {
                        let c = u.dot(&(e / e.norm()));
                        cruise * (0.5 * (1.0 + c)).powi(2)
                    });
                (v0, v1)
            } else {
                (0.0, 0.0)
            };
            self.leg =
                Some(Leg::with_speeds(from, target, now, cruise, v0, v1).joining(self.sp.velocity));
        }
        let (sp, _) = self.follow_leg(now);
        Guidance {
            setpoint: Some(sp),
            thrust_limit: None,
        }
    }

    fn fly_return(&mut self, now: f64, est: &Estimate, thrust: f64) -> Guidance {
        let (Some(base), Some(target)) = (self.home, self.return_point(&est.position)) else {
            return self.fly_hold(now, est);
        };
        let home = target;
        // The return height is above home, wherever it lands.
        let return_z = base[2] - self.params.return_altitude;
        let p = self.sp.position;
        match self.ret {
            ReturnPhase::Climb(from) => {
                let stop = from.unwrap_or_else(|| {
                    let v = V3::new(self.sp.velocity[0], self.sp.velocity[1], 0.0);
                    p + stopping_offset(&v)
                });
                self.ret = ReturnPhase::Climb(Some(stop));
                let target = V3::new(stop[0], stop[1], stop[2].min(return_z));
                let g = self.go_to(now, target);
                if self.leg.is_some_and(|l| l.eval(now).3) {
                    self.ret = ReturnPhase::Cruise;
                    self.leg = None;
                }
                g
            }
            ReturnPhase::Cruise => {
                let target = V3::new(home[0], home[1], p[2]);
                let g = self.go_to(now, target);
                if self.leg.is_some_and(|l| l.eval(now).3)
                    && (est.position.xy() - home.xy()).norm() < 1.0
                {
                    self.ret = ReturnPhase::Land;
                    self.land_from = Some((now, self.sp.position));
                    self.ground_contact = false;
                    self.detector.reset();
                }
                g
            }
            ReturnPhase::Land => self.fly_land(now, est, thrust),
        }
    }

    fn fly_mission(&mut self, now: f64, est: &Estimate, thrust: f64) -> Guidance {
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

    fn fly_land_in_mission(&mut self, now: f64, est: &Estimate, thrust: f64) -> Guidance {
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
    fn landed_in_mission(&mut self, now: f64, est: &Estimate) {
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

    /// A velocity setpoint flown as a moving position setpoint kept near the vehicle (so an
    /// error never winds up).
    fn integrate_velocity(&mut self, dt: f64, est: &Estimate, v: V3) -> V3 {
        let mut p = self.sp.position + v * dt;
        let off = p - est.position;
        if off.norm() > 2.0 {
            p = est.position + off.normalize() * 2.0;
        }
        p
    }

    fn fly_offboard(&mut self, dt: f64, est: &Estimate) -> Guidance {
        let Some(o) = self.offboard_setpoint() else {
            return self.fly_hold(self.now, est);
        };
        if let Some(y) = o.yaw {
            self.yaw = y;
        } else if let Some(r) = o.yaw_rate {
            self.yaw += r * dt;
        }
        if self.landed {
            // A setpoint above the ground takes off from it.
            let wants_up = o.position.is_some_and(|p| p[2] < est.position[2] - 0.5)
                || o.velocity.is_some_and(|v| v[2] < -0.2)
                || o.attitude.is_some_and(|a| a.1 > 0.6);
            if !wants_up {
                return self.idle_on_ground(est.position);
            }
            if self.now - self.arm_time > SPOOL_UP {
                self.landed = false;
            }
        }
        let sp = if let Some((q, thrust)) = o.attitude {
            // The TGP thrust direction and size → the acceleration that gives it.
            self.attitude_setpoint(est, &q, thrust)
        } else {
            let velocity = o.velocity.unwrap_or_else(V3::zeros);
            let position = match o.position {
                Some(p) => p,
                None => self.integrate_velocity(dt, est, velocity),
            };
            PositionSetpoint {
                position,
                velocity,
                acceleration: o.acceleration.unwrap_or_else(V3::zeros),
                yaw: self.yaw,
            }
        };
        Guidance {
            setpoint: Some(sp),
            thrust_limit: (self.now - self.arm_time < SPOOL_UP).then_some(0.3 * self.weight),
        }
    }

    /// Holds the present position and velocity (zero errors) and asks for the acceleration that
    /// a TGP attitude `q` and a collective fraction `thrust` give.
    fn attitude_setpoint(
        &self,
        est: &Estimate,
        q: &UnitQuaternion<f64>,
        thrust: f64,
    ) -> PositionSetpoint {
        let mass = self.weight / 9.80665;
        let z_b = q * V3::z();
        let acc =
            -z_b * thrust.clamp(0.0, 1.0) * self.max_collective / mass + V3::new(0.0, 0.0, 9.80665);
        let (_, _, yaw) = q.euler_angles();
        PositionSetpoint {
            position: est.position,
            velocity: est.velocity,
            acceleration: acc,
            yaw,
        }
    }

    fn fly_position(&mut self, dt: f64, est: &Estimate) -> Guidance {
        let input = self.manual_input().unwrap_or(ManualInput {
            z: 0.5,
            ..ManualInput::default()
        });
        if self.landed {
            if input.z < 0.8 {
                return self.idle_on_ground(est.position);
            }
            self.landed = false;
        }
        let (s, c) = self.yaw.sin_cos();
        let vmax = self.params.manual_speed;
        let v = V3::new(
            (input.x * c - input.y * s) * vmax,
            (input.x * s + input.y * c) * vmax,
            -(input.z - 0.5) * 2.0 * if input.z > 0.5 { VZ_UP } else { VZ_DOWN },
        );
        self.yaw += input.r * 1.0 * dt;
        let position = self.integrate_velocity(dt, est, v);
        Guidance {
            setpoint: Some(PositionSetpoint {
                position,
                velocity: v,
                acceleration: V3::zeros(),
                yaw: self.yaw,
            }),
            thrust_limit: None,
        }
    }

    fn fly_sticks(&mut self, dt: f64, est: &Estimate) -> Guidance {
        let Some(input) = self.manual_input() else {
            return self.fly_hold(self.now, est);
        };
        if self.landed {
            if input.z < 0.6 {
                return self.idle_on_ground(est.position);
            }
            self.landed = false;
        }
        self.yaw += input.r * 1.0 * dt;
        let (s, c) = self.yaw.sin_cos();
        let tilt = self.params.manual_tilt.tan() * 9.80665;
        let a_h = V3::new(
            (input.x * c - input.y * s) * tilt,
            (input.x * s + input.y * c) * tilt,
            0.0,
        );
        let sp = if self.mode == FlightMode::Altitude {
            // Throttle is the climb rate; the height is held when centred.
            let vz = -(input.z - 0.5) * 2.0 * if input.z > 0.5 { VZ_UP } else { VZ_DOWN };
            let mut p = est.position;
            p[2] = self.integrate_velocity(dt, est, V3::new(0.0, 0.0, vz))[2];
            PositionSetpoint {
                position: p,
                velocity: V3::new(est.velocity[0], est.velocity[1], vz),
                acceleration: a_h,
                yaw: self.yaw,
            }
        } else {
            // Throttle is the collective: hover at mid stick.
            let mass = self.weight / 9.80665;
            let collective = self.weight * 2.0 * input.z;
            let az = 9.80665 - collective.min(self.max_collective) / mass;
            PositionSetpoint {
                position: est.position,
                velocity: est.velocity,
                acceleration: a_h + V3::new(0.0, 0.0, az),
                yaw: self.yaw,
            }
        };
        Guidance {
            setpoint: Some(sp),
            thrust_limit: None,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;

    /// Samples a leg every 2 ms to its end: (largest velocity step, largest acceleration, end).
    fn sample(leg: &Leg) -> (f64, f64, V3, f64) {
        let dt = 0.002;
        let (mut last_v, mut max_dv, mut max_a) = (leg.eval(leg.t0).1, 0.0f64, 0.0f64);
        let mut t = leg.t0;
        loop {
            let (p, v, a, done) = leg.eval(t);
            max_dv = max_dv.max((v - last_v).norm());
            max_a = max_a.max(a.norm());
            last_v = v;
            if done {
                return (max_dv, max_a, p, t - leg.t0);
            }
            t += dt;
            assert!(t < leg.t0 + 100.0, "never done");
        }
    }

    #[test]
    fn a_leg_joins_the_motion_it_starts_from_without_a_jump() {
        // A 90° corner taken at 1.25 m/s: the new leg starts at rest along itself.
        let v_in = V3::new(1.25, 0.0, 0.0);
        let from = V3::new(10.0, 0.0, -5.0);
        let to = from + V3::new(0.0, 20.0, 0.0);
        let leg = Leg::with_speeds(from, to, 3.0, 5.0, 0.0, 0.0).joining(v_in);
        let (p0, v0, a0, _) = leg.eval(3.0);
        assert!(
            (p0 - from).norm() < 1e-12 && (v0 - v_in).norm() < 1e-12,
            "{p0} {v0}"
        );
        // The blend's own acceleration is at most BLEND_ACCEL, on top of the profile's ACCEL.
        assert!(
            a0.norm() <= (ACCEL * ACCEL + BLEND_ACCEL * BLEND_ACCEL).sqrt() + 1e-9,
            "{a0}"
        );
        let (max_dv, max_a, end, _) = sample(&leg);
        assert!(
            max_dv <= (ACCEL + BLEND_ACCEL) * 0.002 + 1e-9,
            "velocity step {max_dv}"
        );
        assert!(max_a <= ACCEL + BLEND_ACCEL, "acceleration {max_a}");
        assert!((end - to).norm() < 1e-9, "ends at the target: {end}");
        // Without the blend the velocity jumps by the whole 1.25 m/s.
        let plain = Leg::with_speeds(from, to, 3.0, 5.0, 0.0, 0.0);
        assert!((plain.eval(3.0).1 - v_in).norm() > 1.2);
    }

    #[test]
    fn a_stop_brakes_at_accel_and_holds_where_braking_ends() {
        let v = V3::new(4.0, -3.0, 0.0); // 5 m/s
        let from = V3::new(0.0, 0.0, -10.0);
        let to = from + stopping_offset(&v);
        assert!((to - from).norm() - 25.0 / (2.0 * ACCEL) < 1e-9);
        let leg = Leg::with_speeds(from, to, 0.0, 5.0, 5.0, 0.0).joining(v);
        assert!(leg.blend.is_none(), "the velocity lies along the stop");
        let (max_dv, max_a, end, took) = sample(&leg);
        assert!(max_dv <= ACCEL * 0.002 + 1e-9 && max_a <= ACCEL + 1e-9);
        assert!((end - to).norm() < 1e-9);
        assert!((took - 5.0 / ACCEL).abs() < 0.01, "braked in {took} s");
        // A stop of no length while moving brakes and comes back, never jumping.
        let back = Leg::new(from, from, 0.0, 1.0).joining(V3::new(1.0, 0.0, 0.0));
        let (max_dv, _, end, took) = sample(&back);
        assert!(max_dv <= BLEND_ACCEL * 0.002 + 1e-9, "{max_dv}");
        assert!((end - from).norm() < 1e-9 && (took - 6.0 / BLEND_ACCEL).abs() < 0.01);
    }
}
