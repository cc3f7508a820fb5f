//! The commander: arming, the flight modes and the navigation of each, from the requests of
//! ground stations, scripts and sticks to the setpoint the flight core flies — take-off
//! (spool-up, climb), hold and the guided go-to, land (ground contact, landed detection,
//! auto-disarm), return (climb, cruise home, land), mission (the [`t3_mission::Executor`]),
//! offboard setpoints with their loss timeout, and the stick modes (position, altitude,
//! stabilized, manual). Pure and synchronous: [`Commander::handle`] takes a request,
//! [`Commander::update`] runs once per tick and gives the flight core its setpoint and
//! collective limit. The numbers ground stations know modes and states by (PX4's main/sub
//! modes, MISSION_STATE) are the link's.
//!
//! Every mode ends in a position setpoint with feed-forward: a stick or attitude mode holds the
//! present position and velocity (so their errors are zero) and puts what the pilot asks for
//! into the acceleration feed-forward, which the outer loop turns into the TGP's tilt and the
//! collective. So the flight core has one interface, whatever the mode.
//!
//! Where things are, as PX4's navigator has them: `input` (requests, offboard setpoints, sticks
//! and RC, and how long each stays fresh), `arming`, `fence` (geofence, height limit, rally
//! points), `leg` (the straight move with a trapezoidal profile that the automatic modes fly),
//! and `modes` — the switch between modes and one file per mode (`takeoff`, `land`, `hold`,
//! `goto`, `rtl`, `mission`, `offboard`, `orbit`, `follow`, `stick`). This file holds the commander's state, the
//! request dispatch, the tick and the failsafe reactions.

use std::sync::Arc;

use nalgebra::Vector3;
use t3_hal::geo::LocalFrame;
use t3_mission::{Context, Executor, Fence, MissionItem};

use t3_core::Estimate;
use t3_core::land_detector::{LandDetector, LandDetectorParams};
use t3_core::position_control::PositionSetpoint;

mod arming;
mod fence;
mod input;
mod leg;
mod modes;
mod roi;
#[cfg(test)]
mod test_support;

pub use input::{ManualInput, OffboardSetpoint, Outcome, RcSticks, Request, SpeedChange};
pub use modes::{
    COURSE_SPEED, FlightMode, FollowParams, ORBIT_ACC_MAX, ORBIT_DEFAULT_RADIUS,
    ORBIT_DEFAULT_SPEED, ORBIT_RADIUS, ORBIT_SPEED_MAX, OrbitRequest, OrbitStatus, OrbitYaw,
    TARGET_LOST, TargetFix,
};

use leg::Leg;
use modes::ReturnPhase;

type V3 = Vector3<f64>;

/// What the commander gives the flight core this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Guidance {
    /// The setpoint, `None` while disarmed.
    pub setpoint: Option<PositionSetpoint>,
    /// Cap on the collective (spool-up, ground contact), N.
    pub thrust_limit: Option<f64>,
}

/// Where a mission stands (MAVLink's MISSION_STATE; the link gives the numbers).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MissionState {
    /// No mission, or an empty one.
    #[default]
    NoMission,
    /// Uploaded, not flown yet.
    NotStarted,
    /// Being flown.
    Active,
    /// Started, and left for another mode (or disarmed).
    Paused,
    /// Flown to its end.
    Complete,
}

/// Where the mission stands, for MISSION_CURRENT and MISSION_ITEM_REACHED.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MissionStatus {
    /// Current item.
    pub current: u16,
    /// Items.
    pub total: u16,
    /// Where it stands.
    pub state: MissionState,
    /// Items reached so far (a counter).
    pub reached_count: u64,
    /// The last up to 16 reached, oldest first.
    pub reached: [u16; 16],
}

/// Where the vehicle is in its flight (EXTENDED_SYS_STATE's landed state): on the ground
/// (disarmed, or armed and not yet off it), climbing out of a take-off, flying, or descending in
/// a landing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FlightPhase {
    /// On the ground.
    #[default]
    OnGround,
    /// Off the ground, climbing in a take-off.
    Takeoff,
    /// Flying.
    InAir,
    /// Descending in a landing (Land, the end of a return or of a mission).
    Landing,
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
    /// Armed on the ground without taking off this long: disarm, s; 0 or less for never
    /// (COM_DISARM_PRFLT).
    pub disarm_preflight: f64,
    /// The normalised thrust that hovers (MPC_THR_HOVER).
    pub hover_thrust: f64,
    /// Largest heading rate of the automatic modes' setpoints, rad/s (MPC_YAWRAUTO_MAX).
    pub yaw_rate_auto: f64,
    /// Largest heading rate of offboard setpoints and the sticks, rad/s (MC_YAWRATE_MAX).
    pub yaw_rate_max: f64,
    /// Follow Me (FLW_TGT_*).
    pub follow: FollowParams,
}

impl Default for CommanderParams {
    /// The parameter table's defaults (the table is their one source); the stick limits, which
    /// are not parameters, are the commander's.
    fn default() -> Self {
        let mut p = Self {
            takeoff_altitude: 0.0,
            return_altitude: 0.0,
            cruise_speed: 0.0,
            offboard_loss: 0.0,
            manual_loss: 1.0,
            manual_tilt: 30f64.to_radians(),
            manual_speed: 5.0,
            fence_action: 0,
            fence_max_height: 0.0,
            disarm_preflight: 0.0,
            hover_thrust: 0.5,
            yaw_rate_auto: 0.8,
            yaw_rate_max: 0.8,
            follow: FollowParams {
                height: 8.0,
                distance: 8.0,
                angle: std::f64::consts::PI,
                altitude_mode: 0,
                max_tangential_speed: 5.0,
                responsiveness: 0.1,
            },
        };
        for d in crate::params::PARAMS {
            if let crate::params::Apply::Commander(f) = d.apply {
                f(&mut p, d.default.nominal());
            }
        }
        p
    }
}

/// The commander's recent events (losses, breaches, failsafe reactions, announcements) for the
/// ground stations' STATUSTEXT and the flight log: a counter and the last [`Events::KEPT`]
/// texts, so a reader that looks less often than events come (a link task on a loaded machine
/// sees one snapshot in twenty ticks) still tells each — a single slot lost the first of two.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Events {
    count: u32,
    texts: [&'static str; Events::KEPT],
}

impl Events {
    /// How many of the latest are kept.
    pub const KEPT: usize = 8;

    /// Events so far (wrapping).
    pub fn count(&self) -> u32 {
        self.count
    }

    /// The latest text ("" before the first).
    pub fn last(&self) -> &'static str {
        if self.count == 0 {
            ""
        } else {
            self.texts[(self.count.wrapping_sub(1) as usize) % Self::KEPT]
        }
    }

    fn push(&mut self, text: &'static str) {
        self.texts[self.count as usize % Self::KEPT] = text;
        self.count = self.count.wrapping_add(1);
    }

    /// The events after the first `told`, oldest first; at most [`Self::KEPT`] (older ones
    /// are gone).
    pub fn since(&self, told: u32) -> impl Iterator<Item = &'static str> + '_ {
        let n = self.count.wrapping_sub(told).min(Self::KEPT as u32);
        (0..n)
            .rev()
            .map(move |k| self.texts[(self.count.wrapping_sub(1 + k) as usize) % Self::KEPT])
    }
}

/// How long the rotors spool up after arming, with the collective capped, s.
const SPOOL_UP: f64 = 1.0;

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
    /// The horizontal estimate is aided by position fixes (not dead reckoning).
    horizontal_aided: bool,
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
    events: Events,
    utc_at_zero: Option<f64>,
    /// Offboard was left for lack of setpoints (until a setpoint comes again).
    lost_offboard: bool,
    /// A stick mode was left for lack of input (until input comes again).
    lost_manual: bool,
    /// Off the ground since the arming.
    flown: bool,
    /// Since when the pre-flight auto-disarm counts (the arming, or the last request that
    /// asked it to fly).
    idle_since: f64,
    /// A reposition asked for on the ground, flown once the take-off it started ends.
    then_go: Option<(V3, Option<f64>, Option<f64>)>,
    /// Offboard attitude from the ground: the height it lifted off at (NED z), and whether it
    /// has climbed clear of the ground since.
    lifted: Option<(f64, bool)>,
    /// The orbit commanded last (flown in Orbit).
    orbit: Option<modes::Orbit>,
    /// The motion the setpoint had when the landing that began at this time began: its climb
    /// rate (NED, negative up; 0 unless it climbed) and its horizontal velocity (NED, m/s),
    /// both braked before the descent.
    land_climb: Option<(f64, f64, V3)>,
    /// The region of interest commanded (DO_SET_ROI_LOCATION), local NED.
    roi: Option<V3>,
    /// The fuselage pitch last asked for to look at a region of interest, rad.
    roi_pitch: Option<f64>,
    /// The Follow Me target's track (FOLLOW_TARGET), kept whatever the mode.
    target: Option<modes::Track>,
    /// Where Follow Me is about the target.
    follow: modes::Follow,
}

/// An angle in [−π, π), rad.
fn wrap_pi(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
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
            horizontal_aided: true,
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
            events: Events::default(),
            utc_at_zero: None,
            lost_offboard: false,
            lost_manual: false,
            flown: false,
            idle_since: 0.0,
            then_go: None,
            lifted: None,
            orbit: None,
            land_climb: None,
            roi: None,
            roi_pitch: None,
            target: None,
            follow: modes::Follow::default(),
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
        if !matches!(action, Action::None | Action::Warn) {
            self.then_go = None;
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
        (self.events.count(), self.events.last())
    }

    /// The recent events.
    pub fn events(&self) -> Events {
        self.events
    }

    fn tell(&mut self, text: &'static str) {
        self.events.push(text);
    }

    /// Where the vehicle is in its flight.
    pub fn phase(&self) -> FlightPhase {
        if !self.armed || self.landed {
            FlightPhase::OnGround
        } else if self.takeoff_from.is_some()
            && matches!(self.mode, FlightMode::Takeoff | FlightMode::Mission)
        {
            FlightPhase::Takeoff
        } else if self.land_from.is_some()
            && matches!(
                self.mode,
                FlightMode::Land | FlightMode::Return | FlightMode::Mission
            )
        {
            FlightPhase::Landing
        } else {
            FlightPhase::InAir
        }
    }

    /// Handles a request at the present estimate.
    pub fn handle(&mut self, request: Request, est: &Estimate) -> Outcome {
        let asks_to_fly = matches!(
            request,
            Request::Takeoff { .. }
                | Request::SetMode(_)
                | Request::Reposition { .. }
                | Request::Orbit(_)
        );
        if asks_to_fly || matches!(request, Request::Land | Request::Disarm { .. }) {
            // A new command replaces a reposition waiting for its take-off to end.
            self.then_go = None;
        }
        let outcome = self.dispatch(request, est);
        if asks_to_fly && outcome == Outcome::Accepted {
            self.idle_since = self.now;
        }
        outcome
    }

    fn dispatch(&mut self, request: Request, est: &Estimate) -> Outcome {
        match request {
            Request::Arm { force: _ } => self.arm(est),
            Request::Disarm { force } => self.disarm_request(force),
            Request::Takeoff { altitude } => self.takeoff_request(altitude, est),
            Request::Land => self.land_request(est),
            Request::SetMode(mode) => self.set_mode(mode, est),
            // Parameters and the fuselage are applied by the flight thread, which owns the core.
            Request::Param { .. } | Request::Fuselage(_) => Outcome::Accepted,
            Request::Reposition { target, speed, yaw } => self.reposition(target, speed, yaw, est),
            Request::ChangeSpeed(change) => self.change_speed(change),
            Request::Orbit(r) => self.orbit(r, est),
            Request::Roi(r) => self.set_roi(r),
            Request::FollowTarget(fix) => self.target_fix(fix),
            // The flight thread gives these to its HAL; a loop without one has none to break.
            Request::InjectFailure(_) => {
                Outcome::Denied("Failure injection: no simulator to inject into".into())
            }
            Request::Mission(items) => self.set_mission(items, est),
            Request::MissionSetCurrent(seq) => self.set_mission_current(seq),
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
            Request::Fence(items) => self.set_fence(items),
            Request::Rally(items) => self.set_rally(items),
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

    /// The collective, N, of a normalised thrust `t` (0–1): PX4's thrust curve around
    /// MPC_THR_HOVER — linear from nothing to the weight up to the hover thrust, then on to the
    /// rotors' maximum at 1 (so a client's "a little over hover" climbs gently whatever the
    /// vehicle's real hover fraction).
    pub(in crate::commander) fn collective_of(&self, t: f64) -> f64 {
        let h = self.params.hover_thrust.clamp(0.05, 0.95);
        let t = if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        };
        if t <= h {
            self.weight * t / h
        } else {
            self.weight + (t - h) / (1.0 - h) * (self.max_collective - self.weight).max(0.0)
        }
    }

    fn cruise(&self) -> f64 {
        self.speed.unwrap_or(self.params.cruise_speed)
    }

    /// Says `text` (STATUSTEXT and the log), e.g. a forced arming.
    pub fn announce(&mut self, text: &'static str) {
        self.tell(text);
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
        // PX4's pre-flight auto-disarm (COM_DISARM_PRFLT): armed, never off the ground, and
        // nothing asked it to fly for that long.
        let wait = self.params.disarm_preflight;
        if !self.flown && self.landed && wait > 0.0 && now - self.idle_since >= wait {
            self.tell("Disarmed: no take-off within COM_DISARM_PRFLT");
            self.disarm();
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
            FlightMode::Orbit => self.fly_orbit(now, dt, est),
            FlightMode::FollowTarget => self.fly_follow(now, dt, est),
            FlightMode::Position => self.fly_position(dt, est),
            FlightMode::Altitude | FlightMode::Manual | FlightMode::Stabilized => {
                self.fly_sticks(dt, est)
            }
        };
        let mut g = g;
        if let Some(sp) = g.setpoint.as_mut() {
            self.look_at_roi(est, sp);
            // Heading changes are slewed (a step would saturate the yaw loop of both parts):
            // the automatic modes at MPC_YAWRAUTO_MAX, offboard setpoints and the sticks at
            // MC_YAWRATE_MAX, as PX4 limits them.
            let err = wrap_pi(sp.yaw - self.yaw_out);
            let rate = match self.mode {
                FlightMode::Offboard
                | FlightMode::Position
                | FlightMode::Altitude
                | FlightMode::Manual
                | FlightMode::Stabilized => self.params.yaw_rate_max,
                _ => self.params.yaw_rate_auto,
            };
            let step = rate.max(0.0) * dt;
            self.yaw_out += err.clamp(-step, step);
            sp.yaw = self.yaw_out;
            self.sp = *sp;
        }
        self.flown |= !self.landed;
        g
    }
}

#[cfg(test)]
mod tests {
    use super::Events;

    #[test]
    fn events_keep_the_last_eight_in_order() {
        let mut e = Events::default();
        assert_eq!((e.count(), e.last()), (0, ""));
        const T: [&str; 10] = ["a", "b", "c", "d", "e", "f", "g", "h", "i", "j"];
        for t in &T[..2] {
            e.push(t);
        }
        assert_eq!(e.since(0).collect::<Vec<_>>(), ["a", "b"]);
        assert_eq!(e.since(1).collect::<Vec<_>>(), ["b"]);
        assert_eq!(e.since(2).count(), 0);
        for t in &T[2..] {
            e.push(t);
        }
        assert_eq!((e.count(), e.last()), (10, "j"));
        // Ten since 0, but only the last eight are kept.
        assert_eq!(e.since(0).collect::<Vec<_>>(), T[2..]);
        assert_eq!(e.since(8).collect::<Vec<_>>(), ["i", "j"]);
    }
}
