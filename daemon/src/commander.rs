//! The commander: arming, flight modes (PX4's encoding, as ground stations expect) and the
//! built-in navigation modes — take-off (spool-up, climb), hold, land (ground contact, landed
//! detection, auto-disarm). Pure and synchronous: [`Commander::handle`] takes a request,
//! [`Commander::update`] runs once per tick after the estimator and gives the flight core its
//! setpoint and collective limit.

use nalgebra::Vector3;

use crate::core::Estimate;
use crate::core::land_detector::{LandDetector, LandDetectorParams};
use crate::core::position_control::PositionSetpoint;

type V3 = Vector3<f64>;

/// A flight mode, with PX4's main/sub mode numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightMode {
    /// Position control (PX4 Posctl): hold where it is.
    Position,
    /// Hold (PX4 Auto.Loiter).
    Hold,
    /// Take-off (PX4 Auto.Takeoff).
    Takeoff,
    /// Land (PX4 Auto.Land).
    Land,
}

impl FlightMode {
    /// PX4 `(main_mode, sub_mode)`.
    pub fn px4(self) -> (u8, u8) {
        match self {
            FlightMode::Position => (3, 0),
            FlightMode::Hold => (4, 3),
            FlightMode::Takeoff => (4, 2),
            FlightMode::Land => (4, 6),
        }
    }

    /// HEARTBEAT `custom_mode`: `main << 16 | sub << 24`.
    pub fn custom_mode(self) -> u32 {
        let (main, sub) = self.px4();
        (u32::from(main) << 16) | (u32::from(sub) << 24)
    }

    /// Every mode, in the order AVAILABLE_MODES lists them.
    pub const ALL: [FlightMode; 4] = [
        FlightMode::Position,
        FlightMode::Hold,
        FlightMode::Takeoff,
        FlightMode::Land,
    ];

    /// The name a ground station shows.
    pub fn name(self) -> &'static str {
        match self {
            FlightMode::Position => "Position",
            FlightMode::Hold => "Hold",
            FlightMode::Takeoff => "Takeoff",
            FlightMode::Land => "Land",
        }
    }

    /// The mode of PX4 main/sub numbers, if it is one of ours.
    pub fn from_px4(main: u8, sub: u8) -> Option<Self> {
        [
            FlightMode::Position,
            FlightMode::Hold,
            FlightMode::Takeoff,
            FlightMode::Land,
        ]
        .into_iter()
        .find(|m| m.px4() == (main, sub))
    }
}

/// What a ground station or script asks of the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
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
}

/// The answer to a request.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Done (or started).
    Accepted,
    /// Refused, with the reason.
    Denied(String),
}

/// The commander.
#[derive(Debug, Clone)]
pub struct Commander {
    armed: bool,
    mode: FlightMode,
    arm_time: f64,
    home: Option<V3>,
    hold: Option<V3>,
    takeoff_from: Option<(f64, V3, f64)>,
    land_from: Option<(f64, V3)>,
    ground_contact: bool,
    detector: LandDetector,
    weight: f64,
    default_takeoff_altitude: f64,
    landed: bool,
    now: f64,
}

/// What the commander gives the flight core this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Guidance {
    /// The setpoint, `None` while disarmed.
    pub setpoint: Option<PositionSetpoint>,
    /// Cap on the collective (spool-up, ground contact), N.
    pub thrust_limit: Option<f64>,
}

const SPOOL_UP: f64 = 1.0;
const CLIMB_RATE: f64 = 1.0;
const LAND_SPEED: f64 = 0.7;

impl Commander {
    /// A disarmed commander for a vehicle of `weight` N.
    pub fn new(weight: f64) -> Self {
        Self {
            armed: false,
            mode: FlightMode::Hold,
            arm_time: 0.0,
            home: None,
            hold: None,
            takeoff_from: None,
            land_from: None,
            ground_contact: false,
            detector: LandDetector::new(LandDetectorParams::default()),
            weight,
            default_takeoff_altitude: 2.5,
            landed: true,
            now: 0.0,
        }
    }

    /// The take-off altitude used when a command gives none, m.
    pub fn set_default_takeoff_altitude(&mut self, alt: f64) {
        self.default_takeoff_altitude = alt;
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

    /// Handles a request at the present estimate.
    pub fn handle(&mut self, request: Request, est: &Estimate) -> Outcome {
        match request {
            Request::Arm { force } => {
                if self.armed {
                    return Outcome::Accepted;
                }
                if !force && !est.healthy {
                    return Outcome::Denied(
                        "Arming denied: estimator not ready (attitude or position not converged)"
                            .into(),
                    );
                }
                self.armed = true;
                self.arm_time = self.now;
                self.home = Some(est.position);
                self.hold = Some(est.position);
                self.landed = true;
                self.detector.reset();
                self.mode = FlightMode::Hold;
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
                    return Outcome::Denied("Takeoff denied: disarmed".into());
                }
                let alt = if altitude.is_finite() && altitude > 0.0 {
                    altitude.min(100.0)
                } else {
                    self.default_takeoff_altitude
                };
                let from = if self.landed {
                    est.position
                } else {
                    self.hold.unwrap_or(est.position)
                };
                self.takeoff_from = Some((self.now.max(self.arm_time + SPOOL_UP), from, alt));
                self.mode = FlightMode::Takeoff;
                Outcome::Accepted
            }
            Request::Land => {
                if !self.armed {
                    return Outcome::Denied("Land denied: disarmed".into());
                }
                self.start_land(est);
                Outcome::Accepted
            }
            Request::SetMode(mode) => {
                match mode {
                    FlightMode::Land if self.armed => self.start_land(est),
                    FlightMode::Takeoff => {
                        return self.handle(Request::Takeoff { altitude: f64::NAN }, est);
                    }
                    FlightMode::Hold | FlightMode::Position => {
                        self.hold = Some(est.position);
                        self.mode = mode;
                    }
                    _ => self.mode = mode,
                }
                Outcome::Accepted
            }
            // Parameters are applied by the flight thread, which owns the core.
            Request::Param { .. } => Outcome::Accepted,
        }
    }

    fn start_land(&mut self, est: &Estimate) {
        self.land_from = Some((self.now, est.position));
        self.ground_contact = false;
        self.detector.reset();
        self.mode = FlightMode::Land;
    }

    fn disarm(&mut self) {
        self.armed = false;
        self.takeoff_from = None;
        self.land_from = None;
        self.ground_contact = false;
        self.landed = true;
        self.mode = FlightMode::Hold;
    }

    /// One tick: the setpoint for the flight core. `thrust` is the collective of the last tick, N.
    pub fn update(&mut self, now: f64, est: &Estimate, thrust: f64) -> Guidance {
        self.now = now;
        if !self.armed {
            return Guidance {
                setpoint: None,
                thrust_limit: None,
            };
        }
        let hold_at = |p: V3| PositionSetpoint {
            position: p,
            velocity: V3::zeros(),
            acceleration: V3::zeros(),
            yaw: 0.0,
        };
        let spooling = now < self.arm_time + SPOOL_UP;
        match self.mode {
            FlightMode::Takeoff => {
                let Some((t0, from, alt)) = self.takeoff_from else {
                    self.mode = FlightMode::Hold;
                    return self.update(now, est, thrust);
                };
                let climbed = ((now - t0) * CLIMB_RATE).clamp(0.0, alt);
                if climbed > 0.3 {
                    self.landed = false;
                }
                let mut sp = hold_at(from - V3::new(0.0, 0.0, climbed));
                if climbed < alt {
                    sp.velocity[2] = if now > t0 { -CLIMB_RATE } else { 0.0 };
                } else if (est.position[2] - sp.position[2]).abs() < 0.2 {
                    self.hold = Some(sp.position);
                    self.mode = FlightMode::Hold;
                }
                Guidance {
                    setpoint: Some(sp),
                    thrust_limit: (spooling || now < t0).then_some(0.3 * self.weight),
                }
            }
            FlightMode::Land => {
                let (t0, from) = *self.land_from.get_or_insert((now, est.position));
                let sp = PositionSetpoint {
                    position: from + V3::new(0.0, 0.0, LAND_SPEED * (now - t0)),
                    velocity: V3::new(0.0, 0.0, LAND_SPEED),
                    acceleration: V3::zeros(),
                    yaw: 0.0,
                };
                if sp.position[2] - est.position[2] > 0.3 && est.velocity[2] < 0.15 {
                    self.ground_contact = true;
                }
                if self
                    .detector
                    .update(now, &est.velocity, thrust, self.weight)
                {
                    // Landed: disarm (PX4's auto-disarm after landing).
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
            FlightMode::Hold | FlightMode::Position => {
                let p = *self.hold.get_or_insert(est.position);
                if self.landed {
                    // Armed on the ground, waiting for a take-off: idle.
                    return Guidance {
                        setpoint: Some(hold_at(p + V3::new(0.0, 0.0, 1.0))),
                        thrust_limit: Some(0.2 * self.weight),
                    };
                }
                Guidance {
                    setpoint: Some(hold_at(p)),
                    thrust_limit: None,
                }
            }
        }
    }
}
