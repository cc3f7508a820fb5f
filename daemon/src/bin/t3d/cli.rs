//! `t3d`'s command line: the arguments and subcommands (clap derive), and the parsers of the
//! values they take.

use super::*;

#[derive(Parser)]
#[command(name = "t3d", version, about = "T³-multirotor flight-stack daemon")]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Option<Command>,
    /// Simulator speed factor (simulated seconds per wall-clock second); overrides the file's.
    #[arg(long, global = true)]
    pub(crate) speed: Option<f64>,
    /// Daemon configuration (TOML: links, HAL backend, identity, home, vehicle, parameters);
    /// every key is optional over the embedded default.
    #[arg(long, value_name = "FILE")]
    pub(crate) config: Option<std::path::PathBuf>,
    /// Log filter (tracing's syntax, e.g. `info`, `t3_daemon=debug`).
    #[arg(long, default_value = "info", global = true)]
    pub(crate) log_level: String,
    /// Where parameters persist (overrides the file's `state_dir`).
    #[arg(long, value_name = "DIR")]
    pub(crate) state_dir: Option<std::path::PathBuf>,
    /// Where flight logs go (overrides the file's `log_dir`; default: `log/` in the state dir).
    #[arg(long, value_name = "DIR")]
    pub(crate) log_dir: Option<std::path::PathBuf>,
    /// A fault injected into the simulator at a flight time, s (a drill; repeatable): the
    /// simulator kinds of `mission run --fault`, and `hal-hang` (the HAL stops returning ticks)
    /// and `hal-failure` (it fails), which the watchdog reports before t3d exits with status 1.
    #[arg(long, value_name = "KIND@SECONDS")]
    pub(crate) sim_fault: Vec<String>,
}

/// A `--sim-fault` spec: a simulator fault and its time.
pub(crate) fn sim_fault(spec: &str) -> Result<(f64, t3_hal::sim::SimFault), String> {
    use t3_daemon::mission_run::{FaultSpec, InjectedFault};
    use t3_hal::sim::SimFault;
    let own = |kind: &str, fault: SimFault| {
        let at = spec.strip_prefix(kind)?.strip_prefix('@')?;
        Some(
            at.parse::<f64>()
                .ok()
                .filter(|t| t.is_finite() && *t >= 0.0)
                .map(|t| (t, fault))
                .ok_or_else(|| format!("{spec:?}: {at:?} is not a time in seconds")),
        )
    };
    if let Some(r) =
        own("hal-hang", SimFault::HalHang).or_else(|| own("hal-failure", SimFault::HalFailure))
    {
        return r;
    }
    match spec.parse::<FaultSpec>()? {
        FaultSpec {
            at,
            fault: InjectedFault::Sim(f),
        } => Ok((at, f)),
        _ => Err(format!(
            "{spec:?}: not a simulator fault (gcs-loss and battery are `mission run` faults)"
        )),
    }
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum Fuselage {
    Level,
    Hold,
    Follow,
}

impl Fuselage {
    /// The flight core's mode (`hold`: 10° nose up, level in roll).
    pub(crate) fn mode(self) -> FuselageMode {
        match self {
            Fuselage::Level => FuselageMode::Level,
            Fuselage::Hold => FuselageMode::Hold {
                roll: 0.0,
                pitch: 10f64.to_radians(),
            },
            Fuselage::Follow => FuselageMode::Follow,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum ServoArg {
    Torque,
    Position,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum GnssArg {
    Rtk,
    Standard,
}

#[derive(Subcommand)]
// Parsed once per process: boxing the flags of `run` would only make the matches noisier.
#[allow(clippy::large_enum_variant)]
pub(crate) enum MissionCommand {
    /// Fly plans (.plan or QGC WPL 110) headless in lockstep and judge them: exit 0 all passed,
    /// 1 one failed, 2 bad input. Several files, folders or globs run in parallel on all cores.
    Run {
        /// Plan files, folders of them, or globs.
        #[arg(required = true, value_name = "FILE_DIR_OR_GLOB")]
        files: Vec<String>,
        /// Write a JUnit XML report (one test case per mission).
        #[arg(long, value_name = "FILE")]
        junit: Option<std::path::PathBuf>,
        /// Write plots and a Markdown summary per mission into this folder.
        #[arg(long, value_name = "DIR")]
        report: Option<std::path::PathBuf>,
        /// Noise seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Steady wind: SPEED (m/s) or SPEED@DIR (degrees it blows from).
        #[arg(long, value_name = "SPEED[@DIR]")]
        wind: Option<String>,
        /// Fuselage mode.
        #[arg(long, value_enum, default_value_t = Fuselage::Level)]
        fuselage: Fuselage,
        /// Largest distance from the planned track, m (default 5, or the plan's companion
        /// NAME.toml `corridor_m`).
        #[arg(long)]
        corridor: Option<f64>,
        /// The simulator's physics rate, Hz: 1000 (validated) or 500 (about 1.5× faster).
        #[arg(long, default_value_t = 1000.0)]
        physics_hz: f64,
        /// UTC at the start, Unix seconds: the vehicle's clock, for NAV_DELAY's time-of-day
        /// form (default 0, midnight, so a run does not depend on when it runs).
        #[arg(long, default_value_t = 0.0)]
        utc_start: f64,
        /// Write each mission's flight log (ULog, arm to disarm) into this folder.
        #[arg(long, value_name = "DIR")]
        log_dir: Option<std::path::PathBuf>,
        /// Inject a fault at a time of the flight, KIND@SECONDS (repeatable): gcs-loss,
        /// battery:FRACTION, gnss-loss, gnss-degraded, imu-{tgp,fp}-{stale,stuck,implausible},
        /// accel-bias:M_S2, servo-stuck, servo-feedback, motor:INDEX, motor-weak:FRACTION. The
        /// run then passes when the failsafe fired and the vehicle ended on the ground, disarmed.
        #[arg(long = "fault", value_name = "KIND@SECONDS")]
        faults: Vec<String>,
        /// Set a parameter before the flight, NAME=VALUE (repeatable), e.g. NAV_DLL_ACT=2.
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// GNSS grade.
        #[arg(long, value_enum, default_value_t = GnssArg::Rtk)]
        gnss: GnssArg,
        /// Gusts on the wind, their standard deviation, m/s.
        #[arg(long, value_name = "M_S", default_value_t = 0.0)]
        gust: f64,
        /// The battery's charge at take-off, a fraction (default full).
        #[arg(long, value_name = "FRACTION")]
        battery: Option<f64>,
        /// The simulated thrust part's mass, kg (the flight software keeps the described one).
        #[arg(long, value_name = "KG")]
        tgp_mass: Option<f64>,
        /// The simulated fuselage's mass, kg (likewise).
        #[arg(long, value_name = "KG")]
        fp_mass: Option<f64>,
        /// The simulated vehicle's whole mass, kg: both parts scaled to it (after --tgp-mass
        /// and --fp-mass).
        #[arg(long, value_name = "KG")]
        mass: Option<f64>,
        /// The simulated fuselage's centre of mass off its described place, FP frame, m.
        #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
        fp_cg: Option<String>,
        /// Turn-on accelerometer bias of each IMU, its standard deviation per axis, m/s².
        #[arg(long, value_name = "M_S2")]
        imu_accel_bias: Option<f64>,
        /// Turn-on gyro bias of each IMU, its standard deviation per axis, rad/s.
        #[arg(long, value_name = "RAD_S")]
        imu_gyro_bias: Option<f64>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Fly a Monte Carlo campaign: the spec's plans, each run with its own draw of the
    /// dispersions (seed, wind, masses, CG, IMU biases, GNSS, battery, servo and fuselage
    /// modes, faults); writes runs.jsonl, summary.json, a report and optionally JUnit. Exit 0
    /// every run passed, 1 one failed, 2 bad input.
    Campaign {
        /// The campaign spec (TOML).
        spec: std::path::PathBuf,
        /// Runs, over the spec's `runs`.
        #[arg(long)]
        runs: Option<u64>,
        /// Fly only the runs i ≡ K (mod N): `K/N`, or `auto` (from the CI engine's or the
        /// cluster's array variables).
        #[arg(long, value_name = "K/N|auto")]
        shard: Option<String>,
        /// Output folder (default `campaign-NAME` beside the current folder).
        #[arg(long, value_name = "DIR")]
        out: Option<std::path::PathBuf>,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
        /// Write a JUnit XML report (one test case per run).
        #[arg(long, value_name = "FILE")]
        junit: Option<std::path::PathBuf>,
    },
    /// Merge the outputs of a campaign's shards into the summary, report and JUnit file the
    /// unsharded campaign writes.
    Merge {
        /// The shards' output folders.
        #[arg(required = true, value_name = "DIR")]
        dirs: Vec<std::path::PathBuf>,
        /// The merged output folder.
        #[arg(long, value_name = "DIR")]
        out: std::path::PathBuf,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
        /// Write a JUnit XML report (one test case per run).
        #[arg(long, value_name = "FILE")]
        junit: Option<std::path::PathBuf>,
    },
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum Axis {
    Roll,
    Pitch,
}

#[derive(Subcommand)]
#[allow(clippy::large_enum_variant)] // parsed once per process, as MissionCommand
pub(crate) enum Command {
    /// Validate a configuration and, for the serial backend, probe every device it names:
    /// exit 0 all answered, 1 a device is missing, 2 the file is invalid.
    CheckConfig {
        /// The configuration file.
        file: std::path::PathBuf,
    },
    /// Bench test of the outputs (serial backend, t3d not running): spin one motor (needs
    /// --props-off) or move one servo, then stop.
    TestOutputs {
        /// The configuration file.
        #[arg(long, value_name = "FILE")]
        config: std::path::PathBuf,
        /// Motor to spin, 1-4.
        #[arg(long, conflicts_with = "servo")]
        motor: Option<usize>,
        /// Throttle of the motor, 0-0.3.
        #[arg(long, default_value_t = 0.1)]
        throttle: f64,
        /// Servo to move.
        #[arg(long, value_enum)]
        servo: Option<Axis>,
        /// Servo shaft angle, degrees.
        #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
        angle: f64,
        /// How long, s.
        #[arg(long, default_value_t = 2.0)]
        seconds: f64,
        /// Confirms the propellers are off (required to spin a motor).
        #[arg(long)]
        props_off: bool,
    },
    /// Feed a flight log's recorded inputs through the flight core again and compare its outputs
    /// with the recorded ones (bit for bit with the recorded vehicle and parameters).
    Replay {
        /// The log (a t3d ULog written from the first tick: `log_mode = "always"` or
        /// `t3d mission run --log-dir`).
        log: std::path::PathBuf,
        /// A configuration whose vehicle and `[params]` replace the recorded ones.
        #[arg(long, value_name = "FILE")]
        config: Option<std::path::PathBuf>,
        /// A parameter to change, NAME=VALUE (repeatable).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// Write the replayed outputs as a ULog (topic t3_core_output).
        #[arg(long, value_name = "NEW.ulg")]
        out: Option<std::path::PathBuf>,
    },
    /// Missions: `t3d mission run FILE`.
    Mission {
        #[command(subcommand)]
        command: MissionCommand,
    },
    /// Fly a scenario in lockstep on the simulator and report its metrics.
    Scenario {
        /// hover | circle | dash | posture | gust | slope
        name: String,
        /// Fuselage mode.
        #[arg(long, value_enum, default_value_t = Fuselage::Level)]
        fuselage: Fuselage,
        /// Servo mode.
        #[arg(long, value_enum, default_value_t = ServoArg::Torque)]
        servo_mode: ServoArg,
        /// Noise seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// GNSS grade.
        #[arg(long, value_enum, default_value_t = GnssArg::Rtk)]
        gnss: GnssArg,
        /// Circle radius, m.
        #[arg(long, default_value_t = 3.0)]
        radius: f64,
        /// Circle speed, m/s.
        #[arg(long, default_value_t = 2.0)]
        speed: f64,
        /// Circle duration, s.
        #[arg(long, default_value_t = 30.0)]
        duration: f64,
        /// Slope of the ground, degrees (slope scenario).
        #[arg(long, default_value_t = 15.0)]
        slope_deg: f64,
        /// Write a CSV of the key signals and SVG plots into this directory.
        #[arg(long)]
        report: Option<std::path::PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}
