//! Flight logs: the flight thread hands each tick's state to a logger thread through a bounded
//! queue (never waiting: a full queue drops the sample and counts it), and the logger writes ULog
//! files (`crate::ulog`) into the log directory — from arm to disarm by default, or always — named
//! by the vehicle's UTC date and time, the oldest removed when the directory exceeds its size limit.
//!
//! Topics carry PX4's names where one exists (`vehicle_attitude`, `vehicle_local_position`,
//! `actuator_motors`, `sensor_combined`, `vehicle_gps_position`, `vehicle_air_data`,
//! `vehicle_magnetometer`, `vehicle_status`) and a `t3_` prefix for ours (the thrust part's
//! attitude, the joint, the setpoints, the allocation, the force estimate, the servos, the
//! fuselage mode).
//!
//! This file holds the sample types, the flight thread's sender and the logger thread; `topics`
//! the formats and what a tick writes, `files` the files and their rotation, `row` the replay
//! rows (`t3_core_input`, `t3_core_output`: one encode/decode per sample type).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

use crate::ulog::Level;
use t3_core::{CoreStatus, FuselageMode};
use t3_vehicle::flight_loop::FlightLoop;
use t3_vehicle::status::Snapshot;

mod files;
mod row;
mod topics;

pub use files::file_stamp;
use files::{Failures, Open, close, flush, open, rotate};
pub use row::{
    CORE_INPUT_LEN, CORE_OUTPUT_LEN, core_input_from_row, core_input_row, core_output_row,
};
pub use topics::INTERVALS_MS;
use topics::{param, write_sample, write_state};

/// When a log is written (the configuration's type: arm to disarm by default, always, off).
pub use t3_config::daemon::LogMode;

/// Where and how logs are written.
#[derive(Debug, Clone, PartialEq)]
pub struct LogConfig {
    /// The directory.
    pub dir: PathBuf,
    /// When.
    pub mode: LogMode,
    /// Largest total size of the directory's logs, bytes; the oldest go first.
    pub max_bytes: u64,
}

impl LogConfig {
    /// Logs in `dir`, arm to disarm, within the configuration's default size limit.
    pub fn with_defaults(dir: PathBuf) -> Self {
        Self {
            dir,
            mode: LogMode::OnArm,
            max_bytes: (t3_config::daemon::DEFAULT_LOG_MAX_MB * 1e6) as u64,
        }
    }
}

/// One tick's state, as the flight thread hands it over.
#[derive(Debug, Clone, Copy)]
pub struct LogSample {
    /// The hardware's samples of the tick.
    pub tick: t3_hal::types::Tick,
    /// The vehicle's state after it.
    pub snapshot: Snapshot,
    /// What the flight core computed.
    pub core: CoreStatus,
    /// UTC now, Unix seconds (file names), when the vehicle has a clock.
    pub utc: Option<f64>,
    /// The commander's position setpoint.
    pub setpoint: t3_core::position_control::PositionSetpoint,
    /// In simulation, the truth.
    pub truth: Option<Truth>,
    /// What the flight core was given besides the tick (replay feeds it back).
    pub core_input: CoreInput,
    /// The failsafe monitor's decision, and its estimate of the battery's charge (fraction).
    pub failsafe: (t3_vehicle::failsafe::Decision, f64),
}

/// The flight core's inputs of a tick besides the hardware's samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreInput {
    /// The position setpoint (`None`: none, disarmed).
    pub setpoint: Option<t3_core::position_control::PositionSetpoint>,
    /// The collective thrust limit, N.
    pub thrust_limit: Option<f64>,
    /// The fuselage mode.
    pub fuselage: FuselageMode,
    /// The servo mode.
    pub servo_mode: t3_core::ServoMode,
    /// The IMU the failsafe monitor declared failed.
    pub failed_imu: Option<t3_hal::types::Part>,
    /// The servos were declared failed.
    pub servo_failed: bool,
}

/// The simulator's truth of a tick (logged as `t3_truth`).
pub use t3_hal::TruthSample as Truth;

/// What goes to the logger (moved through a preallocated queue: nothing is allocated per tick).
#[derive(Debug, Clone, Copy)]
#[allow(clippy::large_enum_variant)] // a sample is the common case; boxing it would allocate
pub enum LogRecord {
    /// A tick.
    Sample(LogSample),
    /// A parameter changed (index into the table, value).
    Param(usize, f64),
}

/// The flight thread's end: sends without waiting.
#[derive(Debug, Clone)]
pub struct LogSender {
    tx: SyncSender<LogRecord>,
    dropped: Arc<AtomicU64>,
    failing: Arc<std::sync::atomic::AtomicBool>,
}

impl LogSender {
    /// Hands a record over; drops (and counts) it when the queue is full.
    pub fn send(&self, r: LogRecord) {
        match self.tx.try_send(r) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
            Err(TrySendError::Disconnected(_)) => {}
        }
    }

    /// The log is being written (false while a file cannot be opened or written: a full or
    /// read-only disk; SYS_STATUS's logging health and a STATUSTEXT say so).
    pub fn healthy(&self) -> bool {
        !self.failing.load(Ordering::Relaxed)
    }

    /// Hands a record over, waiting for room: for lockstep runs (the mission runner), where time
    /// is not real and a replayable log must have every tick.
    pub fn send_blocking(&self, r: LogRecord) {
        let _ = self.tx.send(r);
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// Starts the logger thread; `params` are the values at start (index, value).
pub fn start(
    cfg: LogConfig,
    params: Vec<(usize, f64)>,
    vehicle: &t3_config::Vehicle,
) -> std::io::Result<(LogSender, std::thread::JoinHandle<()>)> {
    // The vehicle as TOML in every log (`t3_vehicle`): replay rebuilds the same flight core.
    let vehicle = toml::to_string(vehicle).unwrap_or_default();
    // One second of ticks at 500 Hz.
    let (tx, rx) = std::sync::mpsc::sync_channel(512);
    let dropped = Arc::new(AtomicU64::new(0));
    let failing = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let (d, f) = (dropped.clone(), failing.clone());
    let handle = std::thread::Builder::new()
        .name("logger".into())
        .spawn(move || run(cfg, params, vehicle, rx, d, &Failures::new(f)))?;
    Ok((
        LogSender {
            tx,
            dropped,
            failing,
        },
        handle,
    ))
}

fn run(
    cfg: LogConfig,
    mut params: Vec<(usize, f64)>,
    vehicle: String,
    rx: Receiver<LogRecord>,
    dropped: Arc<AtomicU64>,
    failures: &Failures,
) {
    let mut log: Option<Open> = None;
    let mut n = 0u64;
    while let Ok(r) = rx.recv() {
        let s = match r {
            LogRecord::Param(i, v) => {
                params.retain(|(k, _)| *k != i);
                params.push((i, v));
                if let Some(o) = log.as_mut() {
                    param(&mut o.writer, i, v);
                }
                continue;
            }
            LogRecord::Sample(s) => s,
        };
        let want = match cfg.mode {
            LogMode::Off => false,
            LogMode::Always => true,
            LogMode::OnArm => s.snapshot.armed,
        };
        if want && log.is_none() && failures.may_retry() {
            match open(&cfg, &s, &params, &vehicle) {
                Ok(o) => log = Some(o),
                Err(e) => failures.failed(&format_args!("in {}: {e}", cfg.dir.display())),
            }
        }
        if !want && let Some(mut o) = log.take() {
            let t = s.tick.now.as_micros();
            write_state(&mut o.writer, t, &s);
            close(o, dropped.swap(0, Ordering::Relaxed));
            rotate(&cfg.dir, cfg.max_bytes);
            continue;
        }
        let Some(o) = log.as_mut() else { continue };
        let t = s.tick.now.as_micros();
        let state = (
            s.snapshot.armed,
            s.snapshot.mode,
            s.snapshot.fuselage,
            s.failsafe.0.active,
            s.failsafe.0.action,
        );
        if o.last_state != Some(state) {
            write_state(&mut o.writer, t, &s);
            o.last_state = Some(state);
        }
        if s.snapshot.events.count() != o.last_event {
            for text in s.snapshot.events.since(o.last_event) {
                o.writer.log(Level::Warning, t, text);
            }
            o.last_event = s.snapshot.events.count();
        }
        if s.snapshot.hal_note.seq != o.last_note {
            o.last_note = s.snapshot.hal_note.seq;
            o.writer.log(Level::Error, t, s.snapshot.hal_note.text());
        }
        write_sample(&mut o.writer, &mut o.pacer, &s);
        n += 1;
        if n.is_multiple_of(50) {
            match flush(o) {
                Ok(()) => failures.succeeded(),
                Err(e) => failures.failed(&format_args!("{}: {e}", o.path.display())),
            }
        }
    }
    if let Some(o) = log.take() {
        close(o, dropped.swap(0, Ordering::Relaxed));
        rotate(&cfg.dir, cfg.max_bytes);
    }
}

/// One tick's state of `fl` for the flight log (`truth`: the simulator's, where there is one).
pub fn log_sample(
    fl: &FlightLoop,
    tick: &t3_hal::types::Tick,
    snapshot: Snapshot,
    truth: Option<t3_hal::TruthSample>,
) -> LogSample {
    let core = fl.core();
    LogSample {
        tick: *tick,
        snapshot,
        core: *core.status(),
        utc: fl.commander().utc(),
        setpoint: fl.commander().setpoint(),
        truth,
        core_input: CoreInput {
            setpoint: fl.core_setpoint(),
            thrust_limit: core.thrust_limit(),
            fuselage: core.fuselage_mode(),
            servo_mode: core.servo_mode(),
            failed_imu: core.failed_imu(),
            servo_failed: core.servo_failed(),
        },
        failsafe: (fl.failsafe(), fl.monitor().battery_remaining()),
    }
}
