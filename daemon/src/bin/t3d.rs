//! `t3d`: the T³ flight-stack daemon. With no subcommand it runs the vehicle on the in-process
//! simulator and speaks MAVLink over UDP as PX4 SITL does (to 127.0.0.1:14550 and :14540);
//! `t3d scenario NAME` flies a closed-loop scenario in lockstep and reports its metrics.

use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use t3_daemon::core::{FuselageMode, ServoMode};
use t3_daemon::scenario::{self, CircleParams, GnssGrade, ScenarioOptions};

#[derive(Parser)]
#[command(name = "t3d", version, about = "T³-multirotor flight-stack daemon")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Simulator speed factor (simulated seconds per wall-clock second); overrides the file's.
    #[arg(long, global = true)]
    speed: Option<f64>,
    /// Daemon configuration (TOML: links, HAL backend, identity, home, vehicle, parameters);
    /// every key is optional over the embedded default.
    #[arg(long, value_name = "FILE")]
    config: Option<std::path::PathBuf>,
    /// Log filter (tracing's syntax, e.g. `info`, `t3_daemon=debug`).
    #[arg(long, default_value = "info", global = true)]
    log_level: String,
}

#[derive(Clone, Copy, ValueEnum)]
enum Fuselage {
    Level,
    Hold,
    Follow,
}

#[derive(Clone, Copy, ValueEnum)]
enum ServoArg {
    Torque,
    Position,
}

#[derive(Clone, Copy, ValueEnum)]
enum GnssArg {
    Rtk,
    Standard,
}

#[derive(Subcommand)]
enum MissionCommand {
    /// Fly a plan (.plan or QGC WPL 110) headless in lockstep and judge it: exit 0 passed,
    /// 1 failed, 2 bad input.
    Run {
        /// The plan file.
        file: std::path::PathBuf,
        /// Noise seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Steady wind: SPEED (m/s) or SPEED@DIR (degrees it blows from).
        #[arg(long, value_name = "SPEED[@DIR]")]
        wind: Option<String>,
        /// Fuselage mode.
        #[arg(long, value_enum, default_value_t = Fuselage::Level)]
        fuselage: Fuselage,
        /// Largest distance from the planned track, m.
        #[arg(long, default_value_t = 5.0)]
        corridor: f64,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum Command {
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

/// `t3d` with no subcommand: the daemon on the in-process simulator until SIGINT/SIGTERM.
fn run_daemon(speed: Option<f64>, config: Option<&std::path::Path>) -> ExitCode {
    let mut cfg = match config {
        None => t3_daemon::daemon::DaemonConfig::default(),
        Some(path) => {
            let settings = match t3_config::DaemonSettings::from_file(path) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("t3d: {e}");
                    return ExitCode::from(2);
                }
            };
            match t3_daemon::daemon::DaemonConfig::from_settings(&settings, path) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("t3d: {e:#}");
                    return ExitCode::from(2);
                }
            }
        }
    };
    if let Some(s) = speed {
        cfg.speed = s;
    }
    let speed = cfg.speed;
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("t3d: cannot start the runtime: {e}");
            return ExitCode::from(1);
        }
    };
    rt.block_on(async move {
        let cancel = tokio_util::sync::CancellationToken::new();
        let running = match t3_daemon::daemon::start(cfg, cancel.clone()).await {
            Ok(r) => r,
            Err(e) => {
                eprintln!("t3d: {e:#}");
                return ExitCode::from(2);
            }
        };
        tracing::info!("t3d: simulator at {speed}× real time; MAVLink on {:?}", running.links);
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = async { match term.as_mut() { Some(t) => { t.recv().await; } None => std::future::pending::<()>().await } } => {}
        }
        tracing::info!("t3d: shutting down");
        cancel.cancel();
        match running.stop() {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("t3d: {e}");
                ExitCode::from(1)
            }
        }
    })
}

#[allow(clippy::disallowed_methods)] // the binary measures its own wall time
fn main() -> ExitCode {
    let cli = Cli::parse();
    let filter = tracing_subscriber::EnvFilter::try_new(&cli.log_level)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    let Some(command) = cli.command else {
        return run_daemon(cli.speed, cli.config.as_deref());
    };
    let command = match command {
        Command::Mission { command } => return run_mission(command, cli.speed),
        c => c,
    };
    let Command::Scenario {
        name,
        fuselage,
        servo_mode,
        seed,
        gnss,
        radius,
        speed,
        duration,
        slope_deg,
        report,
        json,
    } = command
    else {
        return ExitCode::from(2);
    };
    let opts = ScenarioOptions {
        fuselage: match fuselage {
            Fuselage::Level => FuselageMode::Level,
            Fuselage::Hold => FuselageMode::Hold {
                roll: 0.0,
                pitch: 10f64.to_radians(),
            },
            Fuselage::Follow => FuselageMode::Follow,
        },
        servo_mode: match servo_mode {
            ServoArg::Torque => ServoMode::Torque,
            ServoArg::Position => ServoMode::Position,
        },
        seed,
        gnss: match gnss {
            GnssArg::Rtk => GnssGrade::Rtk,
            GnssArg::Standard => GnssGrade::Standard,
        },
    };
    let start = std::time::Instant::now();
    let result = match name.as_str() {
        "hover" => scenario::hover(&opts),
        "circle" => scenario::circle(
            &opts,
            &CircleParams {
                radius,
                speed,
                duration,
            },
        ),
        "dash" => scenario::dash(&opts),
        "posture" => scenario::posture(&opts),
        "gust" => scenario::gust(&opts),
        "slope" => scenario::slope(&opts, slope_deg),
        other => Err(scenario::ScenarioError::Unknown(other.to_owned())),
    };
    let wall = start.elapsed().as_secs_f64();
    match result {
        Ok(r) => {
            if let Some(dir) = &report {
                match t3_daemon::report::write(dir, &r) {
                    Ok(files) => {
                        for f in files {
                            eprintln!("t3d: wrote {}", f.display());
                        }
                    }
                    Err(e) => {
                        eprintln!("t3d: {e}");
                        return ExitCode::from(1);
                    }
                }
            }
            if json {
                let metrics: serde_json::Map<String, serde_json::Value> = r
                    .metrics
                    .iter()
                    .map(|(k, v)| (k.clone(), serde_json::json!(v)))
                    .collect();
                println!(
                    "{}",
                    serde_json::json!({"scenario": r.name, "passed": r.passed, "seed": r.seed, "sim_time_s": r.sim_time_s, "wall_time_s": wall, "metrics": metrics})
                );
            } else {
                println!(
                    "scenario {} (seed {}): {}",
                    r.name,
                    r.seed,
                    if r.passed { "PASSED" } else { "FAILED" }
                );
                for (k, v) in &r.metrics {
                    println!("  {k} = {v:.4}");
                }
                for (c, ok) in &r.checks {
                    println!("  [{}] {c}", if *ok { "ok" } else { "FAIL" });
                }
                println!(
                    "  {:.1} s simulated in {:.3} s wall ({:.0}× real time)",
                    r.sim_time_s,
                    wall,
                    r.sim_time_s / wall
                );
            }
            if r.passed {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Err(e) => {
            eprintln!("t3d: {e}");
            ExitCode::from(2)
        }
    }
}

fn parse_wind(text: &str) -> Result<(f64, f64), String> {
    let (speed, dir) = match text.split_once('@') {
        Some((s, d)) => (s, Some(d)),
        None => (text, None),
    };
    let speed: f64 = speed
        .parse()
        .map_err(|_| format!("--wind: `{speed}` is not a speed in m/s"))?;
    let dir: f64 = match dir {
        Some(d) => d
            .parse()
            .map_err(|_| format!("--wind: `{d}` is not a direction in degrees"))?,
        None => 0.0,
    };
    if !(speed.is_finite() && (0.0..=30.0).contains(&speed) && dir.is_finite()) {
        return Err(format!(
            "--wind: {speed} m/s @ {dir}° is out of range (0–30 m/s)"
        ));
    }
    Ok((speed, dir))
}

/// `t3d mission run FILE`.
#[allow(clippy::disallowed_methods)] // the binary measures its own wall time
fn run_mission(command: MissionCommand, speed: Option<f64>) -> ExitCode {
    let MissionCommand::Run {
        file,
        seed,
        wind,
        fuselage,
        corridor,
        json,
    } = command;
    let plan = match t3_mission::Plan::load(&file) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("t3d: {e}");
            return ExitCode::from(2);
        }
    };
    let wind = match wind.as_deref().map(parse_wind).transpose() {
        Ok(w) => w,
        Err(e) => {
            eprintln!("t3d: {e}");
            return ExitCode::from(2);
        }
    };
    if let Some(s) = speed
        && !(s.is_finite() && s > 0.0)
    {
        eprintln!("t3d: --speed must be a positive number, got {s}");
        return ExitCode::from(2);
    }
    let opts = t3_daemon::mission_run::RunOptions {
        seed,
        speed,
        wind,
        fuselage: match fuselage {
            Fuselage::Level => FuselageMode::Level,
            Fuselage::Hold => FuselageMode::Hold {
                roll: 0.0,
                pitch: 10f64.to_radians(),
            },
            Fuselage::Follow => FuselageMode::Follow,
        },
        corridor_m: corridor,
        ..Default::default()
    };
    let start = std::time::Instant::now();
    let r = match t3_daemon::mission_run::run(&plan, &opts) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("t3d: {}: {e}", file.display());
            return ExitCode::from(2);
        }
    };
    let wall = start.elapsed().as_secs_f64();
    if json {
        let wps: Vec<serde_json::Value> = r
            .waypoints
            .iter()
            .map(|w| {
                serde_json::json!({
                    "seq": w.seq,
                    "reached_at_s": w.reached_at,
                    "error_m": w.error_m,
                    "acceptance_m": w.acceptance_m,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "mission": file.display().to_string(),
                "passed": r.passed,
                "reasons": r.reasons,
                "seed": seed,
                "sim_time_s": r.sim_time_s,
                "wall_time_s": wall,
                "waypoints": wps,
                "max_fuselage_tilt_deg": r.max_fuselage_tilt_deg,
                "max_level_tilt_deg": r.max_level_tilt_deg,
                "max_tgp_tilt_deg": r.max_tgp_tilt_deg,
                "max_track_error_m": r.max_track_error_m,
                "energy_wh": r.energy_wh,
            })
        );
    } else {
        println!(
            "mission {} (seed {seed}): {}",
            file.display(),
            if r.passed { "PASSED" } else { "FAILED" }
        );
        for w in &r.waypoints {
            println!(
                "  waypoint {:>3}: {} closest {:.2} m (acceptance {:.1} m)",
                w.seq,
                w.reached_at.map_or("not reached".to_owned(), |t| format!(
                    "reached at {t:7.2} s,"
                )),
                w.error_m,
                w.acceptance_m
            );
        }
        println!(
            "  track error max {:.2} m; fuselage tilt max {:.2}° ({:.2}° while level), TGP tilt max {:.2}°; energy {:.2} Wh",
            r.max_track_error_m,
            r.max_fuselage_tilt_deg,
            r.max_level_tilt_deg,
            r.max_tgp_tilt_deg,
            r.energy_wh
        );
        for why in &r.reasons {
            println!("  FAIL: {why}");
        }
        println!(
            "  {:.1} s simulated in {:.3} s wall ({:.0}× real time)",
            r.sim_time_s,
            wall,
            r.sim_time_s / wall.max(1e-9)
        );
    }
    if r.passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
