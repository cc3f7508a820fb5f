//! What a run found ([`RunResult`]: waypoints, tilts, track, energy, failsafes, the landing) and
//! why a plan could not be run ([`RunError`]).

use super::*;

/// One waypoint's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct WaypointResult {
    /// Mission index.
    pub seq: u16,
    /// When the executor counted it reached, s.
    pub reached_at: Option<f64>,
    /// Closest approach of the flown track, m.
    pub error_m: f64,
    /// Its acceptance radius, m.
    pub acceptance_m: f64,
}

/// The signals of a run at 10 Hz (truth for the vehicle, the commands as sent).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSample {
    /// Time, s.
    pub t: f64,
    /// FP position, NED about the planned home, m.
    pub position: V3,
    /// FP roll and pitch, rad.
    pub fp: [f64; 2],
    /// FP heading, rad.
    pub yaw: f64,
    /// TGP roll and pitch, rad.
    pub tgp: [f64; 2],
    /// Motor commands, 0–1.
    pub motors: [f64; 4],
    /// Servo commands (shaft torque, N·m, or angle, rad; zero when off).
    pub servos: [f64; 2],
}

/// What a run found.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// Every criterion held.
    pub passed: bool,
    /// Why not, one line per failed criterion.
    pub reasons: Vec<String>,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Per waypoint.
    pub waypoints: Vec<WaypointResult>,
    /// Largest fuselage tilt while flying, degrees.
    pub max_fuselage_tilt_deg: f64,
    /// Largest fuselage tilt while it was to be level, degrees.
    pub max_level_tilt_deg: f64,
    /// Largest TGP tilt, degrees.
    pub max_tgp_tilt_deg: f64,
    /// Largest distance from the planned track, m.
    pub max_track_error_m: f64,
    /// Battery energy used, Wh.
    pub energy_wh: f64,
    /// The flown track (truth, NED about the planned home), 10 Hz.
    pub track: Vec<(f64, V3)>,
    /// The planned track (NED about the planned home).
    pub planned: Vec<V3>,
    /// The signals at 10 Hz.
    pub samples: Vec<RunSample>,
    /// The failsafes that fired: time, fault, action.
    pub failsafes: Vec<(
        f64,
        t3_vehicle::failsafe::Fault,
        t3_vehicle::failsafe::Action,
    )>,
    /// Every fault the monitor saw active during the flight.
    pub faults_seen: t3_vehicle::failsafe::FaultSet,
    /// The commander's messages (STATUSTEXT): time and text.
    pub events: Vec<(f64, &'static str)>,
    /// Where the vehicle ended, NED about the planned home, m (truth).
    pub final_position: V3,
    /// With faults injected: the largest speed from the disarm until at rest, m/s (a controlled
    /// landing disarms at rest; a termination in the air falls).
    pub impact_speed: f64,
    /// With faults injected: it came down too fast or ended on its side.
    pub crashed: bool,
}

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The simulator failed to start.
    #[error(transparent)]
    Hal(#[from] t3_hal::HalError),
    /// The plan has no mission.
    #[error("the plan has no mission items")]
    Empty,
    /// The flight log could not be started.
    #[error("flight log: {0}")]
    Log(#[from] std::io::Error),
    /// A dispersion (`--tgp-mass`, `--fp-cg`, `--gust`, `--battery`, …) out of its range.
    #[error("{0}")]
    Dispersion(String),
    /// A parameter that does not exist or is out of its range.
    #[error("parameter {0}: {1}")]
    Param(String, String),
}
