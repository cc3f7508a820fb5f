//! Scenarios: the paper's manoeuvres flown by the whole flight software (the commander's take-off
//! and landing, the script as offboard setpoints, the failsafe monitor and the pre-arm checks:
//! [`FlightLoop::step`]) on the simulator HAL, in lockstep at full speed, with sensor noise and
//! the estimator in the loop; the metrics come from simulator truth. `t3d scenario NAME` runs one.

use nalgebra::Vector3;
use t3_hal::Hal;
use t3_hal::sim::{SimHal, SimHalConfig};
use t3_sim::environment::WindParams;
use t3_sim::world::WorldParams;

use t3_core::position_control::PositionSetpoint;
use t3_core::{Estimate, FuselageMode, ServoMode};
use t3_vehicle::commander::{FlightMode, OffboardSetpoint, Outcome, Request};
use t3_vehicle::flight_loop::FlightLoop;

mod circle;
mod dash;
mod fly;
mod hover;
mod slope;

pub use circle::{CircleParams, circle, posture};
pub use dash::dash;
use fly::{Climb, SPOOL_UP, T_ARM, TO_5_M, fly};
pub use hover::{gust, hover};
pub use slope::slope;

type V3 = Vector3<f64>;

/// Which GNSS the scenario flies with (the simulator preset's, in `t3-config`).
pub use t3_config::GnssGrade;

/// Options shared by every scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScenarioOptions {
    /// Fuselage mode.
    pub fuselage: FuselageMode,
    /// Servo mode.
    pub servo_mode: ServoMode,
    /// Noise seed.
    pub seed: u64,
    /// GNSS grade.
    pub gnss: GnssGrade,
}

impl Default for ScenarioOptions {
    fn default() -> Self {
        Self {
            fuselage: FuselageMode::Level,
            servo_mode: ServoMode::Torque,
            seed: 1,
            gnss: GnssGrade::Rtk,
        }
    }
}

/// The scenario sensor set: `base` with the simulator's sensors ([`t3_config::Sensors::simulated`],
/// where the preset lives, next to the sensors it configures).
pub fn scenario_vehicle(base: &t3_config::Vehicle, gnss: GnssGrade) -> t3_config::Vehicle {
    base.simulated(gnss)
}

/// One recorded instant (truth and the reference).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// FP COM, sim NED, m.
    pub fp_position: V3,
    /// Reference, sim NED, m.
    pub reference: V3,
    /// TGP roll, pitch (truth), rad.
    pub tgp_euler: V3,
    /// FP roll, pitch (truth), rad.
    pub fp_euler: V3,
    /// TGP tilt, rad.
    pub tgp_tilt: f64,
    /// FP tilt, rad.
    pub fp_tilt: f64,
    /// Rotor torque on the TGP asked of the mixer (x, y), N·m.
    pub tau_rotor: [f64; 2],
    /// Servo torque on the FP (roll, pitch axes), N·m, truth.
    pub tau_servo: [f64; 2],
    /// Tilt error of the FP attitude estimate (angle between estimated and true z axes), rad.
    pub fp_att_est_err: f64,
    /// Tilt of the estimated FP attitude (what the FP loop sees), rad.
    pub fp_tilt_est: f64,
    /// Height of the FP COM above the ground plane, m (∞ without ground).
    pub height_agl: f64,
    /// FP body z axis, NED (truth).
    pub fp_z_axis: V3,
    /// The fuselage mode in force.
    pub fuselage: FuselageMode,
}

/// What a scenario measured.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioResult {
    /// Scenario name.
    pub name: String,
    /// All checks held.
    pub passed: bool,
    /// Seed.
    pub seed: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Named metrics.
    pub metrics: Vec<(String, f64)>,
    /// Named pass/fail checks with their text.
    pub checks: Vec<(String, bool)>,
    /// Checks that could not be judged with these options (standard GNSS, follow mode), each
    /// with why: neither passed nor failed, and not counted in `passed`.
    pub not_judged: Vec<String>,
    /// The key signals at 50 Hz.
    pub samples: Vec<Sample>,
}

/// Why a scenario could not run.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The HAL failed.
    #[error(transparent)]
    Hal(#[from] t3_hal::HalError),
    /// The vehicle would not arm or take off (a pre-arm check, for 10 s).
    #[error("not flown: {0}")]
    Refused(String),
    /// An unknown scenario name.
    #[error("unknown scenario `{0}` (known: hover, circle, dash, posture, gust, slope)")]
    Unknown(String),
}

fn tilt(r: &t3_sim::math::Mat3) -> f64 {
    let z = r.column(2);
    z[2].clamp(-1.0, 1.0).acos()
}

/// What a scenario script says at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Command {
    /// The setpoint (local NED of the estimator), or `None` to stay disarmed.
    setpoint: Option<PositionSetpoint>,
    /// A new fuselage mode, if it changes.
    fuselage: Option<FuselageMode>,
    /// A new wind, if it changes.
    wind: Option<WindParams>,
}

/// How a flight ended.
#[derive(Debug, Clone, PartialEq, Default)]
struct Ending {
    /// When the landed detector concluded, s.
    landed_at: Option<f64>,
    /// The simulation left the model's domain (the vehicle flipped over), with the reason.
    diverged: Option<String>,
    /// The failsafes the monitor raised (fault, action, when).
    failsafes: Vec<String>,
}

/// The check every scenario ends with.
fn landing_check(end: &Ending, duration: f64) -> (String, bool) {
    match (&end.diverged, end.landed_at) {
        (Some(why), _) => (format!("flipped over: {why}"), false),
        (None, Some(t)) => (
            format!(
                "landed and disarmed {:.1} s after the scenario",
                t - duration
            ),
            true,
        ),
        (None, None) => ("landed and disarmed".to_string(), false),
    }
}

impl From<Option<PositionSetpoint>> for Command {
    fn from(setpoint: Option<PositionSetpoint>) -> Self {
        Self {
            setpoint,
            ..Self::default()
        }
    }
}

fn rms(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

/// After the spool-up, climb from the arming position to `height` m at 1 m/s, then hold.
fn takeoff(t: f64, t_arm: f64, start: V3, height: f64) -> PositionSetpoint {
    let climbed = (t - t_arm - SPOOL_UP).max(0.0).min(height);
    let climbing = climbed < height;
    PositionSetpoint {
        position: start - V3::new(0.0, 0.0, climbed),
        velocity: V3::new(0.0, 0.0, if climbing { -1.0 } else { 0.0 }),
        acceleration: V3::zeros(),
        yaw: 0.0,
    }
}

/// A scenario's checks as judged: each held or not, or not judged with its options (and why).
#[derive(Debug, Default)]
struct Judged {
    checks: Vec<(String, bool)>,
    not_judged: Vec<String>,
}

impl Judged {
    /// `text`, held if `ok` — unless `why_not` says why these options cannot judge it.
    fn check(&mut self, why_not: Option<&str>, text: String, ok: bool) {
        match why_not {
            None => self.checks.push((text, ok)),
            Some(why) => self.not_judged.push(format!("{text}: {why}")),
        }
    }
}

impl From<Vec<(String, bool)>> for Judged {
    fn from(checks: Vec<(String, bool)>) -> Self {
        Self {
            checks,
            not_judged: Vec::new(),
        }
    }
}

/// Why a position or track check cannot be judged with these options: a standard receiver.
fn rtk_only(opts: &ScenarioOptions) -> Option<&'static str> {
    (opts.gnss != GnssGrade::Rtk).then_some("judged with RTK only")
}

/// Why a fuselage-tilt check cannot be judged with these options: the fuselage follows.
fn level_only(opts: &ScenarioOptions) -> Option<&'static str> {
    (opts.fuselage == FuselageMode::Follow).then_some("the fuselage follows the thrust part")
}

/// A scenario's result; the landing check is added to the judged checks.
#[allow(clippy::too_many_arguments)]
fn result(
    name: &str,
    opts: &ScenarioOptions,
    sim_time: f64,
    metrics: Vec<(&str, f64)>,
    judged: Judged,
    samples: Vec<Sample>,
    landed: Ending,
    duration: f64,
) -> ScenarioResult {
    let Judged {
        mut checks,
        not_judged,
    } = judged;
    checks.push(landing_check(&landed, duration));
    checks.push(if landed.failsafes.is_empty() {
        ("no failsafe".to_string(), true)
    } else {
        (format!("failsafe: {}", landed.failsafes.join(", ")), false)
    });
    ScenarioResult {
        name: name.into(),
        passed: checks.iter().all(|c| c.1),
        seed: opts.seed,
        sim_time_s: sim_time,
        metrics: metrics
            .into_iter()
            .map(|(k, v)| (k.to_owned(), v))
            .collect(),
        checks,
        not_judged,
        samples,
    }
}

/// The scenario called `name` (`hover`, `circle`, `dash`, `posture`, `gust`, `slope`), flown.
pub fn by_name(
    name: &str,
    opts: &ScenarioOptions,
    circle_params: &CircleParams,
    slope_deg: f64,
) -> Result<ScenarioResult, ScenarioError> {
    match name {
        "hover" => hover(opts),
        "circle" => circle(opts, circle_params),
        "dash" => dash(opts),
        "posture" => posture(opts),
        "gust" => gust(opts),
        "slope" => slope(opts, slope_deg),
        other => Err(ScenarioError::Unknown(other.to_owned())),
    }
}

/// A result as the JSON object `t3d scenario --json` prints (`wall`: the seconds it took).
pub fn result_json(r: &ScenarioResult, wall: f64) -> serde_json::Value {
    let metrics: serde_json::Map<String, serde_json::Value> = r
        .metrics
        .iter()
        .map(|(k, v)| (k.clone(), serde_json::json!(v)))
        .collect();
    serde_json::json!({"scenario": r.name, "passed": r.passed, "seed": r.seed, "sim_time_s": r.sim_time_s, "wall_time_s": wall, "metrics": metrics})
}

/// A result as the text `t3d scenario` prints.
pub fn result_text(r: &ScenarioResult, wall: f64) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    // Writing into a String cannot fail.
    let _ = writeln!(
        s,
        "scenario {} (seed {}): {}",
        r.name,
        r.seed,
        if r.passed { "PASSED" } else { "FAILED" }
    );
    for (k, v) in &r.metrics {
        let _ = writeln!(s, "  {k} = {v:.4}");
    }
    for (c, ok) in &r.checks {
        let _ = writeln!(s, "  [{}] {c}", if *ok { "ok" } else { "FAIL" });
    }
    for c in &r.not_judged {
        let _ = writeln!(s, "  [--] {c} (not judged)");
    }
    let _ = writeln!(
        s,
        "  {:.1} s simulated in {:.3} s wall ({:.0}× real time)",
        r.sim_time_s,
        wall,
        r.sim_time_s / wall
    );
    s
}
