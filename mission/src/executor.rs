//! The mission executor, sans-IO: steps through the items (start, verify, advance), with time
//! injected. It says where to fly ([`Nav`]) and which items were reached; the commander turns
//! that into setpoints. Positions are local NED metres about the estimator's origin.

use std::sync::Arc;

use nalgebra::Vector3;
use t3_hal::geo::{GeoPoint, LocalFrame};

use crate::item::{MissionItem, cmd, frame};

type V3 = Vector3<f64>;

/// Where the vehicle is, as the executor needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    /// Position, local NED, m.
    pub position: V3,
    /// On the ground.
    pub landed: bool,
}

/// The frame the items are flown in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Context {
    /// The local frame (the estimator's origin).
    pub frame: LocalFrame,
    /// Home, local NED, m.
    pub home: V3,
    /// UTC at `now`, seconds since the Unix epoch, when the vehicle has a clock: NAV_DELAY's
    /// time-of-day form waits for it, and without one does not wait.
    pub utc: Option<f64>,
}

/// Seconds from `utc` (Unix seconds) to the next instant at `hour`:`minute`:`second` UTC, where
/// a negative hour or minute means any (so `-1, -1, 30` is the next half minute, `-1, 15, 0` the
/// next quarter past an hour). Zero when `utc` is that instant; never more than a day.
pub fn seconds_until(utc: f64, hour: f64, minute: f64, second: f64) -> f64 {
    const DAY: f64 = 86_400.0;
    let tod = utc.rem_euclid(DAY);
    let second = second.max(0.0);
    let (period, offset) = match (hour >= 0.0, minute >= 0.0) {
        (true, true) => (DAY, hour * 3600.0 + minute * 60.0 + second),
        (true, false) => {
            // Any minute of that hour: within it, the next matching second; else its start.
            let start = hour * 3600.0;
            if tod >= start && tod < start + 3600.0 {
                let wait = (second - (tod - start).rem_euclid(60.0)).rem_euclid(60.0);
                if tod + wait < start + 3600.0 {
                    return wait;
                }
            }
            (DAY, start + second)
        }
        (false, true) => (3600.0, minute * 60.0 + second),
        (false, false) => (60.0, second),
    };
    (offset - tod).rem_euclid(period)
}

impl Context {
    /// Home's altitude above mean sea level, m.
    pub fn home_amsl(&self) -> f64 {
        self.frame.origin().alt_m - self.home[2]
    }

    /// The local position of an item, `None` when it has none. A global item at 0°/0° means
    /// "here" (`here`) for take-off and landing, as PX4 reads it.
    pub fn position_of(&self, item: &MissionItem, here: &V3) -> Option<V3> {
        if frame::is_global(item.frame) {
            if item.x == 0 && item.y == 0 {
                let z = if item.z.is_finite() {
                    self.alt_to_z(item)
                } else {
                    here[2]
                };
                return Some(V3::new(here[0], here[1], z));
            }
            let p = GeoPoint {
                lat_deg: item.lat(),
                lon_deg: item.lon(),
                alt_m: if frame::is_relative(item.frame) {
                    self.home_amsl() + f64::from(item.z)
                } else {
                    f64::from(item.z)
                },
            };
            let n = self.frame.to_ned(&p);
            return Some(V3::new(n[0], n[1], n[2]));
        }
        if item.frame == frame::LOCAL_NED {
            return Some(V3::new(
                f64::from(item.x) * 1e-4,
                f64::from(item.y) * 1e-4,
                f64::from(item.z),
            ));
        }
        None
    }

    fn alt_to_z(&self, item: &MissionItem) -> f64 {
        if frame::is_relative(item.frame) {
            self.home[2] - f64::from(item.z)
        } else {
            self.frame.origin().alt_m - f64::from(item.z)
        }
    }
}

/// What the vehicle should do now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Nav {
    /// Climb to `position` (its z is the target height) from the ground or in the air.
    Takeoff {
        /// Target, local NED.
        position: V3,
    },
    /// Fly to `position` and stay there — or, with `next`, pass through it towards `next` (a
    /// waypoint without hold time whose following navigation item is another waypoint).
    Goto {
        /// Target, local NED.
        position: V3,
        /// Heading, rad (`None`: keep).
        yaw: Option<f64>,
        /// Where the vehicle goes after `position`, when it is not to stop there.
        next: Option<V3>,
    },
    /// Land at `position` (its z is ignored).
    Land {
        /// Where, local NED.
        position: V3,
    },
    /// Return to launch (the commander's Return mode).
    ReturnToLaunch,
    /// Hold where the last item left the vehicle (delays, the end of the mission).
    Hold,
}

/// Where the mission stands (MISSION_CURRENT.mission_state).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Not started.
    NotStarted,
    /// Running (or paused: the commander knows).
    Active,
    /// Every item done.
    Complete,
}

/// The executor.
#[derive(Debug, Clone)]
pub struct Executor {
    items: Arc<[MissionItem]>,
    current: usize,
    started: bool,
    item_start: f64,
    arrived_at: Option<f64>,
    start_position: V3,
    jumps_left: Vec<i32>,
    speed: Option<f64>,
    progress: Progress,
    nav: Nav,
    reached: [u16; 16],
    reached_count: u64,
    posture: Option<(f64, f64)>,
    roi: Option<V3>,
    new_home: Option<V3>,
    /// How long the current delay item waits, s (fixed when it starts).
    delay: f64,
}

/// Acceptance radius when an item gives none, m.
pub const DEFAULT_ACCEPTANCE: f64 = 1.0;

impl Executor {
    /// An executor at item 0 of `items` (validated by the caller).
    pub fn new(items: Arc<[MissionItem]>) -> Self {
        let jumps_left = items
            .iter()
            .map(|i| {
                if i.command == cmd::DO_JUMP {
                    i.params[1] as i32
                } else {
                    0
                }
            })
            .collect();
        Self {
            items,
            current: 0,
            started: false,
            item_start: 0.0,
            arrived_at: None,
            start_position: V3::zeros(),
            jumps_left,
            speed: None,
            progress: Progress::NotStarted,
            nav: Nav::Hold,
            reached: [0; 16],
            reached_count: 0,
            posture: None,
            roi: None,
            new_home: None,
            delay: 0.0,
        }
    }

    /// The items.
    pub fn items(&self) -> &Arc<[MissionItem]> {
        &self.items
    }

    /// The current item's index.
    pub fn current(&self) -> u16 {
        self.current as u16
    }

    /// Number of items.
    pub fn total(&self) -> u16 {
        self.items.len() as u16
    }

    /// Where the mission stands.
    pub fn progress(&self) -> Progress {
        self.progress
    }

    /// The speed a DO_CHANGE_SPEED set, m/s.
    pub fn speed(&self) -> Option<f64> {
        self.speed
    }

    /// Items reached so far (a counter), and the last up to 16 of them, oldest first.
    pub fn reached(&self) -> (u64, [u16; 16]) {
        (self.reached_count, self.reached)
    }

    /// A fuselage posture a DO_GIMBAL_MANAGER_PITCHYAW or DO_MOUNT_CONTROL item asked for since
    /// the last call: (roll, pitch), rad.
    pub fn take_posture(&mut self) -> Option<(f64, f64)> {
        self.posture.take()
    }

    /// The region of interest the vehicle faces (DO_SET_ROI_LOCATION; DO_SET_ROI_NONE clears
    /// it), local NED.
    pub fn roi(&self) -> Option<V3> {
        self.roi
    }

    /// A new home a DO_SET_HOME item set since the last call, local NED.
    pub fn take_home(&mut self) -> Option<V3> {
        self.new_home.take()
    }

    /// Makes `seq` the current item (MISSION_SET_CURRENT); `false` when there is no such item.
    pub fn set_current(&mut self, seq: u16) -> bool {
        if usize::from(seq) >= self.items.len() {
            return false;
        }
        self.current = usize::from(seq);
        self.started = false;
        if self.progress == Progress::Complete {
            self.progress = Progress::Active;
        }
        true
    }

    /// Starts again from item 0 (jump counters reset).
    pub fn restart(&mut self) {
        *self = Self::new(self.items.clone());
    }

    /// The position of the next navigation item after the current one when it is a waypoint or
    /// a loiter, passing over DO_ and CONDITION_ items; `None` at a jump, a landing, the end.
    fn next_waypoint(&self, ctx: &Context, here: &V3) -> Option<V3> {
        for it in self.items.iter().skip(self.current + 1) {
            match it.command {
                cmd::NAV_WAYPOINT | cmd::NAV_LOITER_TIME | cmd::NAV_LOITER_UNLIM => {
                    return ctx.position_of(it, here);
                }
                cmd::DO_JUMP => return None,
                c if cmd::is_nav(c) => return None,
                _ => {}
            }
        }
        None
    }

    fn mark_reached(&mut self, seq: usize) {
        self.reached.copy_within(1.., 0);
        self.reached[15] = seq as u16;
        self.reached_count += 1;
    }

    fn advance(&mut self) {
        let i = self.current;
        self.mark_reached(i);
        self.current += 1;
        self.started = false;
    }

    /// One step at time `now`: what to fly.
    pub fn update(&mut self, now: f64, ctx: &Context, v: &VehicleState) -> Nav {
        if self.progress == Progress::NotStarted {
            self.progress = Progress::Active;
        }
        // Each DO_ item is done at once; bound the loop so a DO_JUMP cycle cannot hang a tick.
        for _ in 0..=self.items.len() * 2 + 1 {
            let Some(item) = self.items.get(self.current).copied() else {
                if self.progress != Progress::Complete {
                    self.progress = Progress::Complete;
                }
                self.current = self.items.len().saturating_sub(1);
                self.nav = match self.nav {
                    Nav::Takeoff { position } => Nav::Goto {
                        position,
                        yaw: None,
                        next: None,
                    },
                    Nav::Goto { position, yaw, .. } => Nav::Goto {
                        position,
                        yaw,
                        next: None,
                    },
                    n => n,
                };
                return self.nav;
            };
            if self.progress == Progress::Complete {
                return self.nav;
            }
            let p = item.params;
            if !self.started {
                self.started = true;
                self.item_start = now;
                self.arrived_at = None;
                self.start_position = v.position;
                self.delay = match item.command {
                    // NAV_DELAY: param 1 seconds, or (negative) until hour:minute:second UTC.
                    cmd::NAV_DELAY if p[0].is_finite() && p[0] < 0.0 => ctx.utc.map_or(0.0, |u| {
                        seconds_until(u, f64::from(p[1]), f64::from(p[2]), f64::from(p[3]))
                    }),
                    cmd::NAV_DELAY | cmd::CONDITION_DELAY if p[0].is_finite() => {
                        f64::from(p[0]).max(0.0)
                    }
                    _ => 0.0,
                };
            }
            let here = self.start_position;
            match item.command {
                cmd::DO_CHANGE_SPEED => {
                    if p[1].is_finite() && p[1] > 0.0 {
                        self.speed = Some(f64::from(p[1]));
                    }
                    self.advance();
                }
                cmd::DO_JUMP => {
                    let i = self.current;
                    let target = p[0] as usize;
                    self.mark_reached(i);
                    self.started = false;
                    if self.jumps_left[i] > 0 && target < self.items.len() {
                        self.jumps_left[i] -= 1;
                        self.current = target;
                    } else {
                        self.current += 1;
                    }
                }
                cmd::CONDITION_DELAY | cmd::NAV_DELAY => {
                    if now - self.item_start >= self.delay {
                        self.advance();
                        continue;
                    }
                    return self.nav;
                }
                cmd::NAV_TAKEOFF => {
                    let target = ctx.position_of(&item, &here).unwrap_or(here);
                    self.nav = Nav::Takeoff { position: target };
                    if !v.landed && (v.position[2] - target[2]).abs() < 0.5 {
                        self.advance();
                        continue;
                    }
                    return self.nav;
                }
                cmd::NAV_WAYPOINT | cmd::NAV_LOITER_TIME | cmd::NAV_LOITER_UNLIM => {
                    let target = ctx.position_of(&item, &here).unwrap_or(here);
                    let yaw = if item.command == cmd::NAV_WAYPOINT && p[3].is_finite() {
                        Some(f64::from(p[3]).to_radians())
                    } else {
                        None
                    };
                    let holds =
                        item.command != cmd::NAV_WAYPOINT || (p[0].is_finite() && p[0] > 0.0);
                    let next = if holds {
                        None
                    } else {
                        self.next_waypoint(ctx, &here)
                    };
                    self.nav = Nav::Goto {
                        position: target,
                        yaw,
                        next,
                    };
                    let radius =
                        if item.command == cmd::NAV_WAYPOINT && p[1].is_finite() && p[1] > 0.0 {
                            f64::from(p[1])
                        } else {
                            DEFAULT_ACCEPTANCE
                        };
                    if (v.position - target).norm() <= radius {
                        let t = *self.arrived_at.get_or_insert(now);
                        let hold = match item.command {
                            cmd::NAV_LOITER_UNLIM => f64::INFINITY,
                            _ if p[0].is_finite() => f64::from(p[0]).max(0.0),
                            _ => 0.0,
                        };
                        if now - t >= hold {
                            self.advance();
                            continue;
                        }
                    }
                    return self.nav;
                }
                cmd::NAV_LAND => {
                    let at = ctx.position_of(&item, &here).unwrap_or(here);
                    self.nav = Nav::Land { position: at };
                    if v.landed && now - self.item_start > 1.0 {
                        self.advance();
                        continue;
                    }
                    return self.nav;
                }
                cmd::NAV_RETURN_TO_LAUNCH => {
                    self.nav = Nav::ReturnToLaunch;
                    if v.landed && now - self.item_start > 1.0 {
                        self.advance();
                        continue;
                    }
                    return self.nav;
                }
                cmd::DO_SET_ROI_LOCATION => {
                    self.roi = ctx.position_of(&item, &here);
                    self.advance();
                }
                cmd::DO_SET_ROI_NONE => {
                    self.roi = None;
                    self.advance();
                }
                // Param 1 = 1: here; otherwise the item's position.
                cmd::DO_SET_HOME => {
                    self.new_home = if p[0] >= 0.5 {
                        Some(v.position)
                    } else {
                        ctx.position_of(&item, &here)
                    };
                    self.advance();
                }
                // The fuselage is the gimbal: pitch (param 1, degrees; NaN keeps it).
                cmd::DO_GIMBAL_MANAGER_PITCHYAW => {
                    let roll = self.posture.map_or(0.0, |p| p.0);
                    if p[0].is_finite() {
                        self.posture = Some((roll, f64::from(p[0]).to_radians()));
                    }
                    self.advance();
                }
                // The mount: pitch (param 1), roll (param 2), degrees.
                cmd::DO_MOUNT_CONTROL => {
                    let deg = |v: f32| {
                        if v.is_finite() {
                            f64::from(v).to_radians()
                        } else {
                            0.0
                        }
                    };
                    self.posture = Some((deg(p[1]), deg(p[0])));
                    self.advance();
                }
                // Camera, ROI, home: nothing to fly; reached when started.
                _ => self.advance(),
            }
        }
        self.nav
    }
}
