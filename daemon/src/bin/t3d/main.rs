//! `t3d`: the T³ flight-stack daemon. With no subcommand it runs the vehicle on the in-process
//! simulator and speaks MAVLink over UDP as PX4 SITL does (to 127.0.0.1:14550 and :14540);
//! `t3d scenario NAME` flies a closed-loop scenario in lockstep and reports its metrics.
//!
//! `main` parses the command line (`cli`) and dispatches; each subcommand's body lives in its
//! crate (the daemon, `t3_lockstep::{scenario, batch}`, `t3_log::replay`, the bench commands).

use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use t3_daemon::core::{FuselageMode, ServoMode};
use t3_daemon::scenario::{self, CircleParams, GnssGrade, ScenarioOptions};

mod campaign;
mod cli;

use cli::*;

/// `t3d` with no subcommand: the daemon on the in-process simulator until SIGINT/SIGTERM.
fn run_daemon(
    speed: Option<f64>,
    config: Option<&std::path::Path>,
    state_dir: Option<std::path::PathBuf>,
    log_dir: Option<std::path::PathBuf>,
    sim_faults: &[String],
) -> ExitCode {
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
    for spec in sim_faults {
        match sim_fault(spec) {
            Ok(f) => cfg.sim_faults.push(f),
            Err(e) => {
                eprintln!("t3d: --sim-fault {e}");
                return ExitCode::from(2);
            }
        }
    }
    use t3_daemon::flight_log::LogConfig;
    if let Some(dir) = &state_dir {
        cfg.state_dir = Some(dir.clone());
        cfg.log
            .get_or_insert_with(|| LogConfig::with_defaults(dir.join("log")));
    }
    if let Some(dir) = log_dir {
        match cfg.log.as_mut() {
            Some(l) => l.dir = dir,
            None => cfg.log = Some(LogConfig::with_defaults(dir)),
        }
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
        // Before the links are up: a SIGTERM from the moment a ground station can see us stops
        // the daemon cleanly, never by the default action.
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();
        let running = match t3_daemon::daemon::start(cfg, cancel.clone()).await {
            Ok(r) => r,
            Err(e) => {
                eprintln!("t3d: {e:#}");
                return ExitCode::from(2);
            }
        };
        tracing::info!("t3d: simulator at {speed}× real time; MAVLink on {:?}", running.links);
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = async { match term.as_mut() { Some(t) => { t.recv().await; } None => std::future::pending::<()>().await } } => {}
            why = running.failed() => {
                // The ground stations have been told; a second of telemetry lets the word
                // (and the EMERGENCY/CRITICAL heartbeat) reach them, then exit for a restart. A
                // stalled thread may never join: do not wait for it.
                tracing::error!("t3d: {why}; exiting for a restart");
                eprintln!("t3d: {why}");
                tokio::time::sleep(std::time::Duration::from_secs(1)).await;
                cancel.cancel();
                return ExitCode::from(1);
            }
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
    // A campaign's hundreds of runs would each log their failsafes over the progress bar: their
    // records have them; at the default level it logs errors only.
    let level = match &cli.command {
        Some(Command::Mission {
            command: MissionCommand::Campaign { .. } | MissionCommand::Merge { .. },
        }) if cli.log_level == "info" => "error",
        _ => cli.log_level.as_str(),
    };
    let filter = tracing_subscriber::EnvFilter::try_new(level)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    let Some(command) = cli.command else {
        return run_daemon(
            cli.speed,
            cli.config.as_deref(),
            cli.state_dir,
            cli.log_dir,
            &cli.sim_fault,
        );
    };
    let command = match command {
        Command::Mission { command } => return run_mission(command, cli.speed),
        Command::Replay {
            log,
            config,
            params,
            out,
        } => return run_replay(&log, config.as_deref(), &params, out.as_deref()),
        Command::CheckConfig { file } => {
            return bench(t3_daemon::hardware::check_config(&file).map(|r| r.lines));
        }
        Command::TestOutputs {
            config,
            motor,
            throttle,
            servo,
            angle,
            seconds,
            props_off,
        } => {
            use t3_daemon::hardware::{OutputTest, test_outputs};
            let test = match (motor, servo) {
                (Some(index), None) => OutputTest::Motor {
                    index,
                    throttle,
                    seconds,
                },
                (None, Some(axis)) => OutputTest::Servo {
                    axis: match axis {
                        Axis::Roll => 0,
                        Axis::Pitch => 1,
                    },
                    angle: angle.to_radians(),
                    seconds,
                },
                _ => {
                    eprintln!("t3d: test-outputs needs --motor N or --servo roll|pitch");
                    return ExitCode::from(2);
                }
            };
            return bench(test_outputs(&config, test, props_off));
        }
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
        fuselage: fuselage.mode(),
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
    let circle = CircleParams {
        radius,
        speed,
        duration,
    };
    let result = scenario::by_name(&name, &opts, &circle, slope_deg);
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
                println!("{}", scenario::result_json(&r, wall));
            } else {
                print!("{}", scenario::result_text(&r, wall));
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

/// A `--param NAME=VALUE` of an existing parameter.
fn parse_param(p: &str) -> Result<(String, f64), String> {
    let Some((k, v)) = p.split_once('=') else {
        return Err(format!("--param {p}: expected NAME=VALUE"));
    };
    let Ok(v) = v.trim().parse::<f64>() else {
        return Err(format!("--param {p}: not a number"));
    };
    if t3_daemon::params::index_of(k.trim()).is_none() {
        return Err(format!("--param {p}: no such parameter"));
    }
    Ok((k.trim().to_string(), v))
}

/// `t3d replay LOG.ulg`.
fn run_replay(
    log: &std::path::Path,
    config: Option<&std::path::Path>,
    params: &[String],
    out: Option<&std::path::Path>,
) -> ExitCode {
    let params = match params
        .iter()
        .map(|p| parse_param(p))
        .collect::<Result<Vec<_>, _>>()
    {
        Ok(p) => p,
        Err(e) => {
            eprintln!("t3d: {e}");
            return ExitCode::from(2);
        }
    };
    match t3_daemon::replay::replay_file(log, config, &params, out) {
        Ok(lines) => {
            for l in lines {
                println!("{l}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("t3d: {e}");
            ExitCode::from(match e {
                t3_daemon::replay::FileError::Input(_) => 2,
                t3_daemon::replay::FileError::Output { .. } => 1,
            })
        }
    }
}

/// Prints a bench command's lines, or its error with the exit code it calls for.
fn bench(r: Result<Vec<String>, t3_daemon::hardware::BenchError>) -> ExitCode {
    use t3_daemon::hardware::BenchError;
    match r {
        Ok(lines) => {
            for l in lines {
                println!("{l}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("t3d: {e}");
            ExitCode::from(match e {
                BenchError::Config(_) | BenchError::Refused(_) => 2,
                BenchError::Device(_) => 1,
            })
        }
    }
}

/// `t3d mission run FILE...`.
#[allow(clippy::disallowed_methods)] // the binary measures its own wall time
fn run_mission(command: MissionCommand, speed: Option<f64>) -> ExitCode {
    let command = match command {
        MissionCommand::Campaign {
            spec,
            runs,
            shard,
            out,
            json,
            junit,
        } => return campaign::run(&spec, runs, shard.as_deref(), out, json, junit),
        MissionCommand::Merge {
            dirs,
            out,
            json,
            junit,
        } => return campaign::merge(&dirs, &out, json, junit),
        run @ MissionCommand::Run { .. } => run,
    };
    let MissionCommand::Run {
        files,
        junit: junit_path,
        report,
        seed,
        wind,
        fuselage,
        corridor,
        physics_hz,
        utc_start,
        log_dir,
        faults,
        params,
        json,
        gnss,
        gust,
        battery,
        tgp_mass,
        fp_mass,
        mass,
        fp_cg,
        imu_accel_bias,
        imu_gyro_bias,
    } = command
    else {
        unreachable!("the other mission commands returned above");
    };
    let parsed = || -> Result<_, String> {
        let faults = faults
            .iter()
            .map(|f| f.parse::<t3_daemon::mission_run::FaultSpec>())
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| format!("--fault {e}"))?;
        let params = params
            .iter()
            .map(|p| parse_param(p))
            .collect::<Result<Vec<_>, _>>()?;
        let fp_cg_offset_m = match &fp_cg {
            None => [0.0; 3],
            Some(text) => {
                let v: Vec<f64> = text
                    .split(',')
                    .map(|x| x.trim().parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| format!("--fp-cg {text}: expected X,Y,Z in metres"))?;
                <[f64; 3]>::try_from(v)
                    .map_err(|_| format!("--fp-cg {text}: expected three numbers X,Y,Z"))?
            }
        };
        let dispersion = t3_daemon::mission_run::VehicleDispersion {
            tgp_mass_kg: tgp_mass,
            fp_mass_kg: fp_mass,
            vehicle_mass_kg: mass,
            fp_cg_offset_m,
            accel_bias_m_s2: imu_accel_bias,
            gyro_bias_rad_s: imu_gyro_bias,
        };
        Ok((faults, params, dispersion))
    };
    let (fault_specs, param_values, dispersion) = match parsed() {
        Ok(x) => x,
        Err(e) => {
            eprintln!("t3d: {e}");
            return ExitCode::from(2);
        }
    };
    if !utc_start.is_finite() {
        eprintln!("t3d: --utc-start must be a number of seconds, got {utc_start}");
        return ExitCode::from(2);
    }
    if !(physics_hz == 500.0 || physics_hz == 1000.0 || physics_hz == 2000.0) {
        eprintln!("t3d: --physics-hz must be 500, 1000 or 2000, got {physics_hz}");
        return ExitCode::from(2);
    }
    let mut paths = Vec::new();
    for f in &files {
        match t3_daemon::batch::expand(f) {
            Ok(v) => paths.extend(v),
            Err(e) => {
                eprintln!("t3d: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let wind = match wind
        .as_deref()
        .map(t3_daemon::batch::parse_wind)
        .transpose()
    {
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
    if let Some(c) = corridor
        && !(c.is_finite() && c > 0.0)
    {
        eprintln!("t3d: --corridor must be a positive distance, got {c}");
        return ExitCode::from(2);
    }
    let opts = t3_daemon::mission_run::RunOptions {
        seed,
        speed,
        wind,
        fuselage: fuselage.mode(),
        physics_hz,
        utc_start,
        faults: fault_specs,
        params: param_values,
        gnss: match gnss {
            GnssArg::Rtk => GnssGrade::Rtk,
            GnssArg::Standard => GnssGrade::Standard,
        },
        gust_m_s: gust,
        battery_remaining: battery,
        dispersion,
        ..Default::default()
    };
    if let Err(e) = opts.check_dispersion() {
        eprintln!("t3d: {e}");
        return ExitCode::from(2);
    }

    let batch = t3_daemon::batch::Batch {
        opts,
        log_dir,
        corridor,
    };
    let started = std::time::Instant::now();
    let outcomes = batch.run(&paths, true);
    let wall = started.elapsed().as_secs_f64();
    let (mut failed, mut bad) = (0, 0);
    for o in &outcomes {
        match &o.result {
            Ok((r, w)) => {
                if json {
                    println!("{}", t3_daemon::batch::result_json(&o.file, seed, r, *w));
                } else {
                    print!("{}", t3_daemon::batch::result_text(&o.file, seed, r, *w));
                }
                if !r.passed {
                    failed += 1;
                }
                if let Some(dir) = &report {
                    let name = o
                        .file
                        .file_stem()
                        .and_then(|s| s.to_str())
                        .unwrap_or("mission");
                    match t3_daemon::report::write_mission(dir, name, r) {
                        Ok(files) => {
                            for f in files {
                                eprintln!("t3d: wrote {}", f.display());
                            }
                        }
                        Err(e) => {
                            eprintln!("t3d: {e}");
                            bad += 1;
                        }
                    }
                }
            }
            Err(e) => {
                eprintln!("t3d: {e}");
                bad += 1;
            }
        }
    }
    if outcomes.len() > 1 && !json {
        println!(
            "{} missions in {wall:.2} s wall: {} passed, {failed} failed, {bad} not run",
            outcomes.len(),
            outcomes.len() - failed - bad
        );
    }
    if let Some(path) = &junit_path
        && let Err(e) = std::fs::write(path, t3_daemon::batch::junit(&outcomes, wall))
    {
        eprintln!("t3d: {}: {e}", path.display());
        return ExitCode::from(2);
    }
    if bad > 0 {
        ExitCode::from(2)
    } else if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}
