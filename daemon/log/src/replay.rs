//! `t3d replay LOG.ulg`: the recorded inputs of every tick (`t3_core_input`: the hardware's
//! samples, the setpoint, the thrust limit, the fuselage and servo modes) fed through the flight
//! core — the same code — with the recorded parameters and their changes at the ticks they came;
//! the outputs compared with the recorded ones (`t3_core_output`). With the recorded vehicle and
//! parameters the outputs are the same to the bit; with a changed gain the difference shows.

use t3_hal::types::{ActuatorCommand, ServoOutput};

use crate::flight_log::{CORE_OUTPUT_LEN, core_input_from_row, core_output_row};
use crate::ulog::{Event, Log};
use t3_core::{FlightCore, FuselageMode, ServoMode};
use t3_vehicle::commander::Commander;

/// What a replay found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReplayResult {
    /// Ticks replayed.
    pub ticks: u64,
    /// Ticks whose output differs from the recorded one in any bit.
    pub differing: u64,
    /// The largest difference of a motor command (0–1) and of a servo value.
    pub max_motor_diff: f64,
    /// See `max_motor_diff`.
    pub max_servo_diff: f64,
    /// The replayed outputs: timestamp and row (armed, 4 motors, servo kind, 2 values).
    pub outputs: Vec<(u64, [f64; CORE_OUTPUT_LEN])>,
}

/// Why a log cannot be replayed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayError {
    /// The file does not read.
    #[error(transparent)]
    Read(#[from] crate::ulog::ReadError),
    /// It has no replay topics (an older log, or not ours).
    #[error("the log has no t3_core_input/t3_core_output: it cannot be replayed")]
    NoInputs,
    /// The recorded vehicle does not parse.
    #[error("the recorded vehicle: {0}")]
    Vehicle(String),
}

/// The vehicle recorded in the log (`t3_vehicle`), if any.
pub fn recorded_vehicle(log: &Log) -> Result<Option<t3_config::Vehicle>, ReplayError> {
    match log.info.iter().find(|(k, _)| k == "t3_vehicle") {
        None => Ok(None),
        Some((_, text)) => t3_config::Vehicle::from_toml_str(text, "t3_vehicle")
            .map(Some)
            .map_err(|e| ReplayError::Vehicle(e.to_string())),
    }
}

/// Replays `log` on `vehicle`; `overrides` (parameter name, value) are applied after the
/// recorded parameters at start (and win over later recorded changes of the same name).
pub fn replay(
    log: &Log,
    vehicle: &t3_config::Vehicle,
    overrides: &[(String, f64)],
) -> Result<ReplayResult, ReplayError> {
    let mut core = FlightCore::new(vehicle, FuselageMode::Level, ServoMode::Torque);
    let mut commander = Commander::new(
        vehicle.total_mass() * vehicle.gravity,
        4.0 * vehicle.rotors.max_thrust,
    );
    let param = |core: &mut FlightCore, commander: &mut Commander, name: &str, v: f64| {
        if let Some(i) = t3_vehicle::params::index_of(name) {
            t3_vehicle::flight_loop::apply_param(core, commander, i, v);
        }
    };
    let mut out = ReplayResult::default();
    let mut pending = None;
    let mut started = false;
    for e in &log.events {
        match e {
            Event::Param(name, v) => {
                if overrides.iter().any(|(n, _)| n == name) {
                    continue;
                }
                param(&mut core, &mut commander, name, *v);
            }
            Event::Data(topic, t, row) if topic == "t3_core_input" => {
                if !started {
                    for (n, v) in overrides {
                        param(&mut core, &mut commander, n, *v);
                    }
                    started = true;
                }
                pending = core_input_from_row(*t, row);
            }
            Event::Data(topic, t, row) if topic == "t3_core_output" => {
                let Some((tick, input)) = pending.take() else {
                    continue;
                };
                // As the flight loop does: set at the failure, cleared after the landing.
                if input.servo_failed && !core.servo_failed() {
                    core.set_servo_failed();
                } else if !input.servo_failed && core.servo_failed() {
                    core.clear_servo_failed();
                }
                core.set_failed_imu(input.failed_imu);
                core.set_thrust_limit(input.thrust_limit);
                core.set_fuselage_mode(input.fuselage);
                core.set_servo_mode(input.servo_mode);
                let cmd = core.update(&tick, input.setpoint.as_ref());
                let now = core_output_row(&cmd);
                out.ticks += 1;
                if now.iter().zip(row).any(|(a, b)| a.to_bits() != b.to_bits()) {
                    out.differing += 1;
                }
                if let (ActuatorCommand::Armed { motors, servos }, true) = (cmd, row.len() == 8) {
                    for (k, m) in motors.iter().enumerate() {
                        out.max_motor_diff = out.max_motor_diff.max((m - row[1 + k]).abs());
                    }
                    if let ServoOutput::Angle(v) | ServoOutput::Torque(v) = servos {
                        for (k, x) in v.iter().enumerate() {
                            out.max_servo_diff = out.max_servo_diff.max((x - row[6 + k]).abs());
                        }
                    }
                }
                out.outputs.push((*t, now));
            }
            Event::Data(..) => {}
        }
    }
    if out.ticks == 0 {
        return Err(ReplayError::NoInputs);
    }
    Ok(out)
}

/// Why `t3d replay` failed: its input (exit code 2) or writing its output (exit code 1).
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The log, the configuration or the replay.
    #[error("{0}")]
    Input(String),
    /// The output file.
    #[error("{}: {source}", path.display())]
    Output {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
}

/// `t3d replay LOG.ulg`: reads the log, takes the vehicle from `config` (its parameters too)
/// or the one recorded (or the simulator's default), applies `params` over them, replays, and
/// writes the replayed `t3_core_output` to `out` when given. The summary line(s) to print.
pub fn replay_file(
    log: &std::path::Path,
    config: Option<&std::path::Path>,
    params: &[(String, f64)],
    out: Option<&std::path::Path>,
) -> Result<Vec<String>, FileError> {
    let input = |e: &dyn std::fmt::Display| FileError::Input(format!("{}: {e}", log.display()));
    let bytes = std::fs::read(log).map_err(|e| input(&e))?;
    let parsed = crate::ulog::read(&bytes).map_err(|e| input(&e))?;
    let mut overrides: Vec<(String, f64)> = Vec::new();
    let vehicle = match config {
        Some(path) => {
            let s = t3_config::DaemonSettings::from_file(path)
                .map_err(|e| FileError::Input(e.to_string()))?;
            overrides.extend(s.params.iter().map(|(k, v)| (k.clone(), *v)));
            s.vehicle
        }
        None => recorded_vehicle(&parsed)
            .map_err(|e| FileError::Input(e.to_string()))?
            .unwrap_or_else(|| t3_config::Vehicle::default().simulated(t3_config::GnssGrade::Rtk)),
    };
    overrides.extend_from_slice(params);
    let r = replay(&parsed, &vehicle, &overrides).map_err(|e| input(&e))?;
    let mut lines = vec![format!(
        "{}: {} ticks replayed, {} with outputs that differ from the recorded ones (motors by up to {:.6}, servos by up to {:.6})",
        log.display(),
        r.ticks,
        r.differing,
        r.max_motor_diff,
        r.max_servo_diff
    )];
    if let Some(path) = out {
        let mut w = crate::ulog::Writer::new(r.outputs.first().map_or(0, |o| o.0));
        w.info("sys_name", "t3d replay");
        w.format(crate::ulog::Format {
            name: "t3_core_output",
            fields: vec![(crate::ulog::FieldType::F64, CORE_OUTPUT_LEN, "v")],
        });
        for (t, row) in &r.outputs {
            w.data("t3_core_output", *t, row);
        }
        std::fs::write(path, w.take()).map_err(|source| FileError::Output {
            path: path.to_owned(),
            source,
        })?;
        lines.push(format!("wrote {}", path.display()));
    }
    Ok(lines)
}
