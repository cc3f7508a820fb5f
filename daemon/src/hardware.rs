//! The bench commands of a real vehicle: `t3d check-config FILE` (validate a configuration and
//! probe its ports) and `t3d test-outputs` (spin one motor or move one servo, props off).
//!
//! Both open the serial backend themselves. Its ports are opened exclusively, so neither can run
//! beside a running `t3d` (which could be armed): the probe fails with the port busy.

use std::path::Path;
use std::time::Duration;

use t3_config::DaemonSettings;
use t3_config::daemon::{Backend, SerialSettings};
use t3_hal::serial::SerialHal;
use t3_hal::types::ServoOutput;

/// Why a bench command did not do its job.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The configuration is invalid (exit 2).
    #[error("{0}")]
    Config(String),
    /// The command is refused as asked (exit 2).
    #[error("refused: {0}")]
    Refused(String),
    /// A device is missing or failed (exit 1).
    #[error("{0}")]
    Device(String),
}

/// What `check-config` found.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigReport {
    /// One line per fact: backend, links, devices and their state.
    pub lines: Vec<String>,
}

fn runtime() -> Result<tokio::runtime::Runtime, BenchError> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .map_err(|e| BenchError::Device(format!("cannot start the runtime: {e}")))
}

fn serial_settings(s: &DaemonSettings) -> Result<&SerialSettings, BenchError> {
    match (&s.hal.backend, &s.hal.serial) {
        (Backend::Serial, Some(serial)) => Ok(serial),
        _ => Err(BenchError::Config(
            "the configuration's HAL backend is not `serial`: no devices to drive".into(),
        )),
    }
}

fn open(serial: &SerialSettings, rt: &tokio::runtime::Runtime) -> Result<SerialHal, BenchError> {
    SerialHal::open(serial, rt.handle()).map_err(|e| {
        BenchError::Device(format!(
            "{e} (a port held by a running t3d is busy: stop it first)"
        ))
    })
}

/// Validates `path` as `t3d --config` would and, for the serial backend, probes every configured
/// device.
pub fn check_config(path: &Path) -> Result<ConfigReport, BenchError> {
    let settings =
        DaemonSettings::from_file(path).map_err(|e| BenchError::Config(e.to_string()))?;
    crate::daemon::DaemonConfig::from_settings(&settings, path)
        .map_err(|e| BenchError::Config(format!("{e:#}")))?;
    let mut lines = vec![format!("{}: valid", path.display())];
    lines.push(format!("links: {}", settings.links.len()));
    match settings.hal.backend {
        Backend::Sim => lines.push("HAL: the in-process simulator (nothing to probe)".into()),
        Backend::Serial => {
            let serial = serial_settings(&settings)?;
            let rt = runtime()?;
            let hal = open(serial, &rt)?;
            // Let the streams run a moment, then report what each device delivered.
            std::thread::sleep(Duration::from_millis(500));
            lines.push("HAL: serial".into());
            for d in hal.device_info() {
                let h = d.health.snapshot();
                lines.push(format!(
                    "  {:<8} {:<40} ready, {} frames, {} corrupt, {} timeouts",
                    d.name, d.port, h.frames, h.corrupt, h.timeouts
                ));
            }
        }
    }
    Ok(ConfigReport { lines })
}

/// What `test-outputs` drives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OutputTest {
    /// Motor 1–4 at a throttle (0–0.3) for some seconds (≤ 10).
    Motor {
        /// 1–4.
        index: usize,
        /// Fraction of full thrust.
        throttle: f64,
        /// How long.
        seconds: f64,
    },
    /// The roll (0) or pitch (1) servo to an angle (within its travel), then back to centre.
    Servo {
        /// 0 roll, 1 pitch.
        axis: usize,
        /// Shaft angle, rad.
        angle: f64,
        /// How long it holds the angle.
        seconds: f64,
    },
}

/// Runs one output test on the configuration at `path`. Motors spin only with `props_off`
/// confirmed (the propellers must be off).
pub fn test_outputs(
    path: &Path,
    test: OutputTest,
    props_off: bool,
) -> Result<Vec<String>, BenchError> {
    match test {
        OutputTest::Motor {
            index,
            throttle,
            seconds,
        } => {
            if !props_off {
                return Err(BenchError::Refused(
                    "spinning a motor needs --props-off: take the propellers off first".into(),
                ));
            }
            if !(1..=4).contains(&index) {
                return Err(BenchError::Config(format!(
                    "motor {index}: motors are 1 to 4"
                )));
            }
            if !(throttle.is_finite() && (0.0..=0.3).contains(&throttle)) {
                return Err(BenchError::Config(format!(
                    "throttle {throttle}: a bench test runs at most 0.3"
                )));
            }
            if !(seconds.is_finite() && seconds > 0.0 && seconds <= 10.0) {
                return Err(BenchError::Config(format!("{seconds} s: at most 10")));
            }
        }
        OutputTest::Servo {
            axis,
            angle,
            seconds,
        } => {
            if axis > 1 {
                return Err(BenchError::Config("servo: roll or pitch".into()));
            }
            if !(angle.is_finite() && angle.abs() <= 1.0) {
                return Err(BenchError::Config(format!(
                    "servo angle {:.1}°: at most 57°",
                    angle.to_degrees()
                )));
            }
            if !(seconds.is_finite() && seconds > 0.0 && seconds <= 10.0) {
                return Err(BenchError::Config(format!("{seconds} s: at most 10")));
            }
        }
    }
    let settings =
        DaemonSettings::from_file(path).map_err(|e| BenchError::Config(e.to_string()))?;
    let serial = serial_settings(&settings)?;
    let rt = runtime()?;
    let mut hal = open(serial, &rt)?;
    let mut log = Vec::new();
    let centre = ServoOutput::Angle([0.0, 0.0]);
    let period = Duration::from_millis(20);
    match test {
        OutputTest::Motor {
            index,
            throttle,
            seconds,
        } => {
            let mut m = [0.0; 4];
            m[index - 1] = throttle;
            log.push(format!("motor {index} at {throttle:.2} for {seconds:.1} s"));
            let n = (seconds / period.as_secs_f64()).ceil() as u32;
            for _ in 0..n {
                hal.write_outputs(Some(&m), &centre)
                    .map_err(|e| BenchError::Device(e.to_string()))?;
                std::thread::sleep(period);
            }
        }
        OutputTest::Servo {
            axis,
            angle,
            seconds,
        } => {
            let mut a = [0.0; 2];
            a[axis] = angle;
            let name = ["roll", "pitch"][axis];
            log.push(format!(
                "{name} servo to {:.1}° for {seconds:.1} s",
                angle.to_degrees()
            ));
            let n = (seconds / period.as_secs_f64()).ceil() as u32;
            for _ in 0..n {
                hal.write_outputs(None, &ServoOutput::Angle(a))
                    .map_err(|e| BenchError::Device(e.to_string()))?;
                std::thread::sleep(period);
            }
            if let Some(f) = hal.poll_servo_feedback() {
                log.push(format!(
                    "{name} servo reads {:.1}°",
                    f.shaft_angle[axis].to_degrees()
                ));
            }
        }
    }
    // Stop and centre, and let the drivers send it.
    for _ in 0..10 {
        hal.write_outputs(None, &centre)
            .map_err(|e| BenchError::Device(e.to_string()))?;
        std::thread::sleep(period);
    }
    log.push("stopped; servos centred".into());
    Ok(log)
}
