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

use crate::edges::Lockstep;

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

/// Seconds of spool-up after arming: the collective is held low while the TGP levels.
const SPOOL_UP: f64 = 1.0;
/// The longest a landing may take, s.
const LAND_MAX: f64 = 20.0;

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

/// The take-off every scenario starts with: armed at `at` s, up `height` m by the commander's
/// take-off (spool-up, then 1 m/s), as a ground station asks for it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Climb {
    at: f64,
    height: f64,
}

/// Flies a script through the flight software, as a ground station and a companion computer
/// would: armed and taken off by the commander at `climb`, then the script's setpoints
/// (`script(t, start, estimate)`, `start` the estimated position at arming) as offboard
/// setpoints from the end of the take-off, then the commander's landing at `duration`, down to
/// the auto-disarm and 1 s on the ground. Each tick is [`FlightLoop::step`]: the failsafe
/// monitor and the pre-arm checks fly too; a failsafe is a failed scenario.
fn fly<F, C>(
    opts: &ScenarioOptions,
    world: WorldParams,
    duration: f64,
    land_fuselage: FuselageMode,
    climb: Climb,
    mut script: F,
) -> Result<(Vec<Sample>, f64, Ending), ScenarioError>
where
    F: FnMut(f64, V3, &Estimate) -> C,
    C: Into<Command>,
{
    let vehicle = scenario_vehicle(&t3_config::Vehicle::default(), opts.gnss);
    let mut hal = SimHal::new(
        &vehicle,
        SimHalConfig {
            world: WorldParams {
                seed: opts.seed,
                ..world
            },
            ..SimHalConfig::default()
        },
    )?;
    let mut fl = FlightLoop::new(&vehicle);
    fl.request(Request::Fuselage(opts.fuselage));
    if let Some(index) = t3_vehicle::params::index_of("T3_SERVO_MODE") {
        let value = match opts.servo_mode {
            ServoMode::Torque => 0.0,
            ServoMode::Position => 1.0,
        };
        fl.request(Request::Param { index, value });
    }
    let mut samples = Vec::with_capacity((duration * 50.0) as usize + 2);
    let mut start: Option<V3> = None;
    let mut armed_at: Option<f64> = None;
    let mut offboard = false;
    let mut landing = false;
    let mut landed_at: Option<f64> = None;
    let mut failsafes = Vec::new();
    let mut refused: Option<String> = None;
    let mut diverged: Option<String> = None;
    let trace = std::env::var_os("T3_TRACE").is_some();
    let ground = world.ground;
    // The scenario, then at most LAND_MAX s of landing.
    let ticks = ((duration + LAND_MAX) * 500.0).round() as u64;
    for k in 0..ticks {
        let tick = match hal.wait_tick() {
            Ok(t) => t,
            // The vehicle left the model's domain (it flipped over): a failed flight, not an error.
            Err(t3_hal::HalError::Sim(e)) => {
                diverged = Some(e.to_string());
                break;
            }
            Err(e) => return Err(e.into()),
        };
        let t = tick.now.as_secs_f64();
        if landed_at.is_some_and(|tl| t > tl + 1.0) {
            break;
        }
        let tick_script = |fl: &mut FlightLoop, hal: &mut SimHal| {
            let est = fl.core().estimate();
            if t >= duration && armed_at.is_some() {
                if !landing {
                    fl.request(Request::Land);
                    landing = true;
                }
                if opts.fuselage != FuselageMode::Follow
                    && fl.core().fuselage_mode() != land_fuselage
                {
                    fl.request(Request::Fuselage(land_fuselage));
                }
                if landed_at.is_none() && !fl.commander().armed() {
                    landed_at = Some(t);
                }
                return;
            }
            if !est.healthy && start.is_none() {
                return;
            }
            let here = *start.get_or_insert(est.position);
            let cmd: Command = script(t, here, &est).into();
            if let Some(mode) = cmd.fuselage {
                fl.request(Request::Fuselage(mode));
            }
            if let Some(w) = cmd.wind {
                hal.world_mut().wind_mut().set_params(w);
            }
            let Some(sp) = cmd.setpoint else { return };
            if armed_at.is_none() {
                if t < climb.at {
                    return;
                }
                // The script's take-off starts here: from where the vehicle stands now.
                start = Some(est.position);
                let armed = fl.request(Request::Arm { force: false });
                let took_off = fl.request(Request::Takeoff {
                    altitude: climb.height,
                });
                match (armed, took_off) {
                    (Outcome::Accepted, Outcome::Accepted) => armed_at = Some(t),
                    (Outcome::Denied(why), _) | (_, Outcome::Denied(why)) => {
                        refused = Some(why);
                    }
                }
                return;
            }
            // Once the commander's take-off is done, the script flies.
            if !offboard && fl.commander().mode() != FlightMode::Hold {
                return;
            }
            fl.request(Request::Offboard(OffboardSetpoint {
                position: Some(sp.position),
                velocity: Some(sp.velocity),
                acceleration: Some(sp.acceleration),
                yaw: Some(sp.yaw),
                ..OffboardSetpoint::default()
            }));
            if !offboard {
                fl.request(Request::SetMode(FlightMode::Offboard));
                offboard = true;
            }
        };
        fl.step(
            &tick,
            &mut Lockstep {
                hal: &mut hal,
                script: tick_script,
                log: None,
            },
        )?;
        if let Some(why) = refused.take() {
            // Retried each tick for a while: the pre-arm checks may want a moment more.
            if t > climb.at + 10.0 {
                return Err(ScenarioError::Refused(why));
            }
        }
        if let Some((fault, action)) = fl.failsafe().new {
            failsafes.push(format!("{} ({}) at {t:.1} s", fault.name(), action.name()));
        }
        if k % 10 == 0 {
            let core = fl.core();
            let tr = hal.world().truth();
            let origin = core
                .origin()
                .map(|o| hal.frame().to_ned(&o))
                .unwrap_or([0.0; 3]);
            let r = fl
                .core_setpoint()
                .map(|s| s.position + V3::new(origin[0], origin[1], origin[2]))
                .unwrap_or(V3::new(f64::NAN, f64::NAN, f64::NAN));
            let p = tr.fp.position_ned;
            let q_true = nalgebra::UnitQuaternion::from_rotation_matrix(
                &nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_fn(|i, j| {
                    tr.fp.rotation[(i, j)]
                })),
            );
            let st = core.status();
            if trace && k % 250 == 0 {
                let e = core.estimate();
                let (er, ep, _) = e.q_tgp.euler_angles();
                let (fr, fpp, _) = e.q_fp.euler_angles();
                eprintln!(
                    "t {t:6.2} p [{:6.2} {:6.2} {:6.2}] ref [{:6.2} {:6.2} {:6.2}] est [{:6.2} {:6.2} {:6.2}] tgp {:6.1} {:6.1} (est {:6.1} {:6.1}) fp {:6.2} {:6.2} (est {:6.2} {:6.2}) joint {:6.1} {:6.1} T {:5.1} tau [{:6.3} {:6.3} {:6.3}] servo [{:6.3} {:6.3}] sat {:?}",
                    p[0],
                    p[1],
                    p[2],
                    r[0],
                    r[1],
                    r[2],
                    e.position[0],
                    e.position[1],
                    e.position[2],
                    tr.tgp.euler[0].to_degrees(),
                    tr.tgp.euler[1].to_degrees(),
                    er.to_degrees(),
                    ep.to_degrees(),
                    tr.fp.euler[0].to_degrees(),
                    tr.fp.euler[1].to_degrees(),
                    fr.to_degrees(),
                    fpp.to_degrees(),
                    tr.joint.angles.roll.to_degrees(),
                    tr.joint.angles.pitch.to_degrees(),
                    st.thrust,
                    st.allocation.tau_rotors[0],
                    st.allocation.tau_rotors[1],
                    st.allocation.tau_rotors[2],
                    st.allocation.tau_roll,
                    st.allocation.tau_pitch,
                    st.mixer.saturated
                );
            }
            samples.push(Sample {
                t,
                fp_position: V3::new(p[0], p[1], p[2]),
                reference: r,
                tgp_euler: V3::new(tr.tgp.euler[0], tr.tgp.euler[1], tr.tgp.euler[2]),
                fp_euler: V3::new(tr.fp.euler[0], tr.fp.euler[1], tr.fp.euler[2]),
                tgp_tilt: tilt(&tr.tgp.rotation),
                fp_tilt: tilt(&tr.fp.rotation),
                tau_rotor: [st.allocation.tau_rotors[0], st.allocation.tau_rotors[1]],
                tau_servo: [
                    tr.joint.servo_torque_on_fp[0],
                    tr.joint.servo_torque_on_fp[1],
                ],
                fp_att_est_err: (core.estimate().q_fp * V3::z()).angle(&(q_true * V3::z())),
                fp_tilt_est: (core.estimate().q_fp * V3::z()).angle(&V3::z()),
                height_agl: ground
                    .map(|g| g.z_at(p[0], p[1]) - p[2])
                    .unwrap_or(f64::INFINITY),
                fp_z_axis: V3::new(
                    tr.fp.rotation[(0, 2)],
                    tr.fp.rotation[(1, 2)],
                    tr.fp.rotation[(2, 2)],
                ),
                fuselage: core.fuselage_mode(),
            });
        }
    }
    Ok((
        samples,
        hal.world().time(),
        Ending {
            landed_at,
            diverged,
            failsafes,
        },
    ))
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

/// `hover`: take off to 5 m, hold 20 s in a 2 m/s wind with gusts.
pub fn hover(opts: &ScenarioOptions) -> Result<ScenarioResult, ScenarioError> {
    let world = WorldParams {
        wind: WindParams::from_direction(2.0, 1.0, 0.5),
        ..WorldParams::default()
    };
    let t_arm = 3.5;
    let (eval_start, duration) = (t_arm + 5.0 + 6.0, t_arm + 5.0 + 6.0 + 20.0);
    let (samples, sim_time, landed) = fly(
        opts,
        world,
        duration,
        FuselageMode::Level,
        Climb {
            at: t_arm,
            height: 5.0,
        },
        |t, start, _| (t >= t_arm).then(|| takeoff(t, t_arm, start, 5.0)),
    )?;
    let window = || {
        samples
            .iter()
            .filter(|s| s.t >= eval_start && s.t < duration)
    };
    let pos_err = rms(window().map(|s| (s.fp_position - s.reference).norm()));
    let fp_tilt = rms(window().map(|s| s.fp_tilt.to_degrees()));
    let est_err = rms(window().map(|s| s.fp_att_est_err.to_degrees()));
    let est_tilt = rms(window().map(|s| s.fp_tilt_est.to_degrees()));
    let mut judged = Judged::default();
    judged.check(
        rtk_only(opts),
        format!("pos_err_rms_m {pos_err:.3} < 0.10"),
        pos_err < 0.10,
    );
    judged.check(
        level_only(opts),
        format!("fp_tilt_rms_deg {fp_tilt:.3} < 0.5"),
        fp_tilt < 0.5,
    );
    Ok(result(
        "hover",
        opts,
        sim_time,
        vec![
            ("pos_err_rms_m", pos_err),
            ("fp_tilt_rms_deg", fp_tilt),
            ("fp_tilt_est_err_rms_deg", est_err),
            ("fp_tilt_of_estimate_rms_deg", est_tilt),
        ],
        judged,
        samples,
        landed,
        duration,
    ))
}

/// Parameters of the circle scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleParams {
    /// Radius, m.
    pub radius: f64,
    /// Speed, m/s.
    pub speed: f64,
    /// Duration of the circle flight, s.
    pub duration: f64,
}

impl Default for CircleParams {
    fn default() -> Self {
        Self {
            radius: 3.0,
            speed: 2.0,
            duration: 30.0,
        }
    }
}

/// The setpoint `t` s along a circle, clockwise seen from above, that starts at `start`,
/// its centre `radius` m south of it, flown at constant speed with its centripetal feed-forward.
fn on_circle(start: &PositionSetpoint, t: f64, c: &CircleParams) -> PositionSetpoint {
    let w = c.speed / c.radius;
    let centre = start.position - V3::new(c.radius, 0.0, 0.0);
    let (s, co) = (w * t).sin_cos();
    PositionSetpoint {
        position: centre + V3::new(c.radius * co, c.radius * s, 0.0),
        velocity: V3::new(-c.speed * s, c.speed * co, 0.0),
        acceleration: V3::new(-c.speed * w * co, -c.speed * w * s, 0.0),
        yaw: start.yaw,
    }
}

/// `circle`: the paper's Fig. 7–8 — a circle at 5 m, the TGP tilts, the FP stays level.
pub fn circle(opts: &ScenarioOptions, c: &CircleParams) -> Result<ScenarioResult, ScenarioError> {
    let t_arm = 3.5;
    let t_circle = t_arm + 5.0 + 3.0;
    let duration = t_circle + c.duration;
    let (samples, sim_time, landed) = fly(
        opts,
        WorldParams::default(),
        duration,
        FuselageMode::Level,
        Climb {
            at: t_arm,
            height: 5.0,
        },
        |t, start, _| {
            (t >= t_arm).then(|| {
                let hold = takeoff(t, t_arm, start, 5.0);
                if t < t_circle {
                    // Move to the circle's start (radius east of the centre) during the climb.
                    return hold;
                }
                on_circle(&hold, t - t_circle, c)
            })
        },
    )?;
    let eval_start = t_circle + 5.0;
    let window = || {
        samples
            .iter()
            .filter(|s| s.t >= eval_start && s.t < duration)
    };
    let fp_max = window().map(|s| s.fp_tilt.to_degrees()).fold(0.0, f64::max);
    let fp_rms = rms(window().map(|s| s.fp_tilt.to_degrees()));
    let (sum, n) = window().fold((0.0, 0), |(a, n), s| (a + s.tgp_tilt.to_degrees(), n + 1));
    let tgp_mean = sum / n.max(1) as f64;
    let track = rms(window().map(|s| (s.fp_position - s.reference).norm()));
    // Torques equalise: the rotor roll/pitch torque on the TGP against the servo torque on the FP.
    let eq = rms(window().map(|s| {
        ((s.tau_rotor[0] - s.tau_servo[0]).powi(2) + (s.tau_rotor[1] - s.tau_servo[1]).powi(2))
            .sqrt()
    }));
    let expected = (c.speed * c.speed / (c.radius * 9.81)).atan().to_degrees();
    let est_err = rms(window().map(|s| s.fp_att_est_err.to_degrees()));
    let est_tilt = rms(window().map(|s| s.fp_tilt_est.to_degrees()));
    let follow = opts.fuselage == FuselageMode::Follow;
    let mut judged = Judged::from(if follow {
        vec![(
            format!("fp_tilt_rms_deg {fp_rms:.2} > 5 (follow)"),
            fp_rms > 5.0,
        )]
    } else {
        vec![
            (format!("fp_tilt_max_deg {fp_max:.3} < 1.5"), fp_max < 1.5),
            (format!("fp_tilt_rms_deg {fp_rms:.3} < 0.5"), fp_rms < 0.5),
        ]
    });
    if !follow {
        judged.check(
            rtk_only(opts),
            format!("track_err_rms_m {track:.3} < 0.25"),
            track < 0.25,
        );
    }
    Ok(result(
        "circle",
        opts,
        sim_time,
        vec![
            ("fp_tilt_max_deg", fp_max),
            ("fp_tilt_rms_deg", fp_rms),
            ("tgp_tilt_mean_deg", tgp_mean),
            ("tgp_tilt_expected_deg", expected),
            ("track_err_rms_m", track),
            ("torque_equalisation_rms_nm", eq),
            ("fp_tilt_est_err_rms_deg", est_err),
            ("fp_tilt_of_estimate_rms_deg", est_tilt),
        ],
        judged,
        samples,
        landed,
        duration,
    ))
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

/// A rest-to-rest move of `distance` m north with acceleration `a` and top speed `v_max`:
/// position, velocity and acceleration at `t` s after its start.
fn trapezoid(t: f64, distance: f64, a: f64, v_max: f64) -> (f64, f64, f64) {
    let t_acc = v_max / a;
    let d_acc = 0.5 * a * t_acc * t_acc;
    let t_cruise = ((distance - 2.0 * d_acc) / v_max).max(0.0);
    let total = 2.0 * t_acc + t_cruise;
    if t <= 0.0 {
        (0.0, 0.0, 0.0)
    } else if t < t_acc {
        (0.5 * a * t * t, a * t, a)
    } else if t < t_acc + t_cruise {
        (d_acc + v_max * (t - t_acc), v_max, 0.0)
    } else if t < total {
        let r = total - t;
        (distance - 0.5 * a * r * r, a * r, -a)
    } else {
        (distance, 0.0, 0.0)
    }
}

/// `dash`: 10 m north from a hover at 5 m, accelerating at 3 m/s² to 4 m/s and stopping.
pub fn dash(opts: &ScenarioOptions) -> Result<ScenarioResult, ScenarioError> {
    let t_arm = 3.5;
    let t_dash = t_arm + 5.0 + 4.0;
    let duration = t_dash + 10.0;
    let (samples, sim_time, landed) = fly(
        opts,
        WorldParams::default(),
        duration,
        FuselageMode::Level,
        Climb {
            at: t_arm,
            height: 5.0,
        },
        |t, start, _| {
            (t >= t_arm).then(|| {
                let mut sp = takeoff(t, t_arm, start, 5.0);
                let (p, v, a) = trapezoid(t - t_dash, 10.0, 3.0, 4.0);
                sp.position[0] += p;
                sp.velocity[0] = v;
                sp.acceleration[0] = a;
                sp
            })
        },
    )?;
    let window = || {
        samples
            .iter()
            .filter(|s| s.t >= t_dash - 0.5 && s.t < duration)
    };
    let tgp_max = window()
        .map(|s| s.tgp_tilt.to_degrees())
        .fold(0.0, f64::max);
    let fp_max = window().map(|s| s.fp_tilt.to_degrees()).fold(0.0, f64::max);
    let end_err = samples
        .iter()
        .rev()
        .find(|s| s.t < duration)
        .map(|s| (s.fp_position - s.reference).norm())
        .unwrap_or(f64::NAN);
    let checks = if opts.fuselage == FuselageMode::Follow {
        vec![(
            format!("tgp_tilt_max_deg {tgp_max:.2} ≥ 15"),
            tgp_max >= 15.0,
        )]
    } else {
        vec![
            (
                format!("tgp_tilt_max_deg {tgp_max:.2} ≥ 15"),
                tgp_max >= 15.0,
            ),
            (format!("fp_tilt_max_deg {fp_max:.3} < 2.5"), fp_max < 2.5),
        ]
    };
    Ok(result(
        "dash",
        opts,
        sim_time,
        vec![
            ("tgp_tilt_max_deg", tgp_max),
            ("fp_tilt_max_deg", fp_max),
            ("final_pos_err_m", end_err),
        ],
        checks.into(),
        samples,
        landed,
        duration,
    ))
}

/// Angle between the FP's true z axis and the one its posture setpoint asks for, rad.
fn posture_error(s: &Sample) -> Option<f64> {
    let (roll, pitch) = match s.fuselage {
        FuselageMode::Hold { roll, pitch } => (roll, pitch),
        FuselageMode::Level => (0.0, 0.0),
        FuselageMode::Follow => return None,
    };
    let yaw = s.fp_euler[2];
    let want = nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, yaw) * V3::z();
    Some(want.angle(&s.fp_z_axis))
}

/// `posture`: in hover and then along a circle the fuselage holds pitch +10°, then roll −8°.
pub fn posture(opts: &ScenarioOptions) -> Result<ScenarioResult, ScenarioError> {
    let t_arm = 3.5;
    let t0 = t_arm + 5.0 + 3.0;
    let phase = 6.0;
    let c = CircleParams::default();
    let t_circle = t0 + 2.0 * phase;
    let duration = t_circle + 2.0 * phase + 4.0; // 4 s to join the circle before the postures
    let pitch10 = FuselageMode::Hold {
        roll: 0.0,
        pitch: 10f64.to_radians(),
    };
    let roll8 = FuselageMode::Hold {
        roll: -8f64.to_radians(),
        pitch: 0.0,
    };
    let (samples, sim_time, landed) = fly(
        opts,
        WorldParams::default(),
        duration,
        FuselageMode::Level,
        Climb {
            at: t_arm,
            height: 5.0,
        },
        |t, start, _| {
            if t < t_arm {
                return Command::default();
            }
            let mut sp = takeoff(t, t_arm, start, 5.0);
            if t >= t_circle {
                sp = on_circle(&sp, t - t_circle, &c);
            }
            let circle_posture = t_circle + 4.0;
            let fuselage = if t < t0 {
                FuselageMode::Level
            } else if t < t0 + phase {
                pitch10
            } else if t < t0 + 2.0 * phase {
                roll8
            } else if t < circle_posture {
                FuselageMode::Level
            } else if t < circle_posture + phase {
                pitch10
            } else {
                roll8
            };
            Command {
                setpoint: Some(sp),
                fuselage: Some(fuselage),
                wind: None,
            }
        },
    )?;
    // After each 2 s transition: the last 4 s of every 6 s phase.
    let starts = [t0, t0 + phase, t_circle + 4.0, t_circle + 4.0 + phase];
    let mut errs = Vec::new();
    let mut worst_phase = 0.0f64;
    for st in starts {
        let e = rms(samples
            .iter()
            .filter(|s| s.t >= st + 2.0 && s.t < st + phase)
            .filter_map(posture_error)
            .map(f64::to_degrees));
        worst_phase = worst_phase.max(e);
        errs.push(e);
    }
    let all = rms(samples
        .iter()
        .filter(|s| starts.iter().any(|&st| s.t >= st + 2.0 && s.t < st + phase))
        .filter_map(posture_error)
        .map(f64::to_degrees));
    let checks = vec![(
        format!("posture_err_rms_deg {all:.3} < 0.5 (worst phase {worst_phase:.3})"),
        all < 0.5 && worst_phase < 0.5,
    )];
    Ok(result(
        "posture",
        opts,
        sim_time,
        vec![
            ("posture_err_rms_deg", all),
            ("posture_err_hover_pitch_deg", errs[0]),
            ("posture_err_hover_roll_deg", errs[1]),
            ("posture_err_circle_pitch_deg", errs[2]),
            ("posture_err_circle_roll_deg", errs[3]),
        ],
        checks.into(),
        samples,
        landed,
        duration,
    ))
}

/// `gust`: a 5 m/s gust from the side (east) for 4 s in hover.
pub fn gust(opts: &ScenarioOptions) -> Result<ScenarioResult, ScenarioError> {
    let t_arm = 3.5;
    let t_gust = t_arm + 5.0 + 5.0;
    let gust_len = 4.0;
    let duration = t_gust + gust_len + 6.0;
    let gust = WindParams::from_direction(5.0, 90f64.to_radians(), 0.0);
    let (samples, sim_time, landed) = fly(
        opts,
        WorldParams::default(),
        duration,
        FuselageMode::Level,
        Climb {
            at: t_arm,
            height: 5.0,
        },
        |t, start, _| {
            if t < t_arm {
                return Command::default();
            }
            let wind = if (t_gust..t_gust + gust_len).contains(&t) {
                gust
            } else {
                WindParams::default()
            };
            Command {
                setpoint: Some(takeoff(t, t_arm, start, 5.0)),
                fuselage: None,
                wind: Some(wind),
            }
        },
    )?;
    let err = |s: &Sample| (s.fp_position - s.reference).norm();
    let window: Vec<&Sample> = samples
        .iter()
        .filter(|s| s.t >= t_gust && s.t < duration)
        .collect();
    let peak = window.iter().map(|s| err(s)).fold(0.0, f64::max);
    // Recovery: from the gust's onset until the error stays within 0.2 m (through the gust's end
    // and the 6 s after it).
    let last_out = window.iter().rev().find(|s| err(s) > 0.2).map(|s| s.t);
    let recovery = last_out.map(|t| t - t_gust).unwrap_or(0.0);
    // The gust ending is a second disturbance; judge the onset's recovery within the gust.
    let onset_out = window
        .iter()
        .filter(|s| s.t < t_gust + gust_len)
        .rev()
        .find(|s| err(s) > 0.2)
        .map(|s| s.t - t_gust)
        .unwrap_or(0.0);
    let fp_max = window
        .iter()
        .map(|s| s.fp_tilt.to_degrees())
        .fold(0.0, f64::max);
    let mut judged = Judged::default();
    judged.check(
        rtk_only(opts),
        format!("recovery_time_s {onset_out:.2} < 3 (to within 0.2 m)"),
        onset_out < 3.0,
    );
    judged.check(
        rtk_only(opts),
        format!(
            "recovery after the gust ends: {recovery:.2} s since onset < {:.0}",
            gust_len + 3.0
        ),
        recovery < gust_len + 3.0,
    );
    judged.check(
        level_only(opts),
        format!("fp_tilt_max_deg {fp_max:.3} < 2"),
        fp_max < 2.0,
    );
    Ok(result(
        "gust",
        opts,
        sim_time,
        vec![
            ("peak_err_m", peak),
            ("recovery_time_s", onset_out),
            ("recovery_after_gust_end_s", recovery),
            ("fp_tilt_max_deg", fp_max),
        ],
        judged,
        samples,
        landed,
        duration,
    ))
}

/// `slope`: the FP stands on a slope; the vehicle takes off to 2 m (paper Fig. 11).
pub fn slope(opts: &ScenarioOptions, slope_deg: f64) -> Result<ScenarioResult, ScenarioError> {
    let ground = t3_sim::environment::GroundPlane {
        z: 0.0,
        slope: slope_deg.to_radians(),
        downhill: 0.0,
    };
    let world = WorldParams {
        ground: Some(ground),
        start: t3_sim::world::Start::OnGround {
            north: 0.0,
            east: 0.0,
            yaw: 0.0,
            tgp_level: false,
        },
        ..WorldParams::default()
    };
    let t_arm = 3.5;
    let duration = t_arm + 10.0;
    let follow = opts.fuselage == FuselageMode::Follow;
    let mut ground_posture: Option<FuselageMode> = None;
    let mut released: Option<f64> = None;
    let (samples, sim_time, landed) = fly(
        opts,
        world,
        duration,
        FuselageMode::Hold {
            roll: 0.0,
            pitch: -slope_deg.to_radians(),
        },
        Climb {
            at: t_arm,
            height: 2.0,
        },
        |t, start, est| {
            if t < t_arm {
                return Command::default();
            }
            let sp = takeoff(t, t_arm, start, 2.0);
            if follow {
                return Command {
                    setpoint: Some(sp),
                    fuselage: None,
                    wind: None,
                };
            }
            // On the ground the fuselage keeps the attitude the slope gives it; once 0.3 m up it
            // levels over 2 s.
            let (r, p, _) = est.q_fp.euler_angles();
            let hold = *ground_posture.get_or_insert(FuselageMode::Hold { roll: r, pitch: p });
            let climbed = start[2] - est.position[2];
            if released.is_none() && climbed > 0.3 {
                released = Some(t);
            }
            let mode = match (hold, released) {
                (FuselageMode::Hold { roll, pitch }, Some(t0)) => {
                    let k = (1.0 - (t - t0) / 2.0).clamp(0.0, 1.0);
                    if k > 0.0 {
                        FuselageMode::Hold {
                            roll: roll * k,
                            pitch: pitch * k,
                        }
                    } else {
                        FuselageMode::Level
                    }
                }
                (m, _) => m,
            };
            Command {
                setpoint: Some(sp),
                fuselage: Some(mode),
                wind: None,
            }
        },
    )?;
    let rest = samples.iter().find(|s| s.t >= t_arm).copied();
    let h0 = rest.map(|s| s.height_agl).unwrap_or(0.0);
    let lift = samples
        .iter()
        .find(|s| s.t >= t_arm && s.height_agl - h0 >= 0.5)
        .copied();
    let drift = match (rest, lift) {
        (Some(a), Some(b)) => (b.fp_position.xy() - a.fp_position.xy()).norm(),
        _ => f64::INFINITY,
    };
    let slope = slope_deg.to_radians();
    let tipped = samples
        .iter()
        .any(|s| s.tgp_tilt > 60f64.to_radians() || s.fp_tilt > slope + 30f64.to_radians())
        || landed.diverged.is_some();
    let final_height = samples
        .iter()
        .rev()
        .find(|s| s.t < duration)
        .map(|s| s.height_agl)
        .unwrap_or(0.0);
    // Not sliding: with RTK the position hold keeps the feet within 0.15 m until 0.5 m up; a
    // standard receiver (σ 0.5 m) lets the estimate, and so the hold, wander more — up to 0.35 m
    // over 30 seeds — so its limit is 1.5 σ.
    let drift_limit = match opts.gnss {
        GnssGrade::Rtk => 0.15,
        GnssGrade::Standard => 0.75,
    };
    let checks = if follow {
        vec![]
    } else {
        vec![
            (
                format!("liftoff_drift_m {drift:.3} < {drift_limit}"),
                drift < drift_limit,
            ),
            ("tipped_over false".to_string(), !tipped),
            (
                format!("reached 2 m: FP {final_height:.2} m above the ground"),
                (final_height - h0 - 2.0).abs() < 0.3,
            ),
        ]
    };
    Ok(result(
        "slope",
        opts,
        sim_time,
        vec![
            ("liftoff_drift_m", drift),
            ("tipped_over", f64::from(u8::from(tipped))),
            ("height_agl_final_m", final_height),
        ],
        checks.into(),
        samples,
        landed,
        duration,
    ))
}
