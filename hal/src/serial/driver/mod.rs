//! The serial backend's drivers: one tokio task per device on `tokio-serial`, each running the
//! device's codec, and the [`SerialHal`] that the flight thread reads them through.
//!
//! Samples reach the flight thread through a bounded channel (IMUs) or a "newest wins" slot (the
//! others); commands leave it through a `watch` channel, so a slow or dead port never blocks a
//! tick. A driver whose port fails, disappears or falls silent closes it and reopens it with
//! back-off (0.1 s doubling to 2 s), configuring the device again; [`Health`] counts it all.
//!
//! One skeleton for every driver (`io`): opening, reading with a wait, writing with a deadline,
//! the supervisor, a typed error (`DeviceError`) for why a session ended, the probe every
//! configured device answers, and the receive loop of the streaming ones (silence limits, the
//! codec's frames, its corrupt count). Each device's session lives next to its codec
//! (`serial::vn::session`, `ubx`, `nmea`, `dxl`, `sts`, `maestro`, `vesc`, `sbus`, `crsf`), on
//! the `prelude` of this module. This file: the device trait objects and [`SerialHal`].

use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use t3_config::daemon::{CrsfSettings, RcProtocol, SerialSettings, ServoProtocol, VnSettings};
use tokio::sync::watch;

use super::health::{Health, HealthSnapshot};
use crate::device::{
    Barometer, BatteryMonitor, DeviceHal, Devices, Gnss, Imu, Magnetometer, MotorOutput,
    RcReceiver, ServoBus,
};
use crate::types::{
    ActuatorCommand, BaroSample, BatterySample, GnssSample, ImuSample, MagSample, RcInput,
    ServoFeedback, ServoOutput, Tick, Timestamp,
};
use crate::{Hal, HalError};

mod io;

use io::*;

use super::crsf::session::*;
use super::dxl::session::*;
use super::maestro::session::*;
use super::sbus::session::*;
use super::sts::session::*;
use super::ubx::session::*;
use super::vesc::session::*;
use super::vn::session::*;

pub use super::vesc::session::vesc_values;
pub use super::vn::session::pressure_altitude;

/// What the device sessions (next to their codecs, `serial::<device>::session`) share with the
/// drivers: the port handling, the skeleton, the clock and the slots.
pub(crate) mod prelude {
    pub(crate) use super::io::*;
    pub(crate) use super::{Clock, Latest, put};
    pub(crate) use crate::geo::GeoPoint;
    pub(crate) use crate::serial::health::Health;
    pub(crate) use crate::serial::{crsf, dxl, maestro, nmea, sbus, sts, ubx, vesc, vn};
    pub(crate) use crate::types::{
        BaroSample, BatterySample, FixType, GnssSample, ImuSample, MagSample, RcInput,
        ServoFeedback, ServoOutput, Timestamp,
    };
    pub(crate) use bytes::BytesMut;
    pub(crate) use nalgebra::{Rotation3, Vector3};
    pub(crate) use std::sync::Arc;
    pub(crate) use std::sync::mpsc::{SyncSender, TrySendError};
    pub(crate) use std::time::Duration;
    pub(crate) use t3_config::daemon::{
        DxlMode, DxlSettings, MaestroSettings, UbxSettings, VescSettings, VnSettings,
    };
    pub(crate) use tokio::io::{AsyncReadExt, AsyncWriteExt};
    pub(crate) use tokio::sync::watch;
    pub(crate) use tokio_serial::SerialStream;
    pub(crate) use tokio_util::codec::Decoder as _;
}

/// The HAL's clock: microseconds since the backend opened.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Clock(Instant);

impl Clock {
    #[allow(clippy::disallowed_methods)] // the HAL owns the clock
    fn start() -> Self {
        Self(Instant::now())
    }
    pub(crate) fn now(&self) -> Timestamp {
        Timestamp::from_micros(self.0.elapsed().as_micros() as u64)
    }
}

/// The newest value of something, taken by the flight thread.
pub(crate) type Latest<T> = Arc<Mutex<Option<T>>>;

pub(crate) fn put<T>(slot: &Latest<T>, v: T) {
    if let Ok(mut g) = slot.lock() {
        *g = Some(v);
    }
}

fn take<T>(slot: &Latest<T>) -> Option<T> {
    slot.lock().ok().and_then(|mut g| g.take())
}

struct ChannelImu {
    rx: Receiver<ImuSample>,
    name: &'static str,
}

impl Imu for ChannelImu {
    fn wait_sample(&mut self, timeout_us: u64) -> Result<Option<ImuSample>, HalError> {
        match self.rx.recv_timeout(Duration::from_micros(timeout_us)) {
            Ok(s) => Ok(Some(s)),
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => Err(HalError::Device {
                device: self.name,
                reason: "driver stopped".into(),
            }),
        }
    }
    fn poll(&mut self) -> Option<ImuSample> {
        self.rx.try_recv().ok()
    }
}

struct Slot<T>(Latest<T>);

impl Gnss for Slot<GnssSample> {
    fn poll(&mut self) -> Option<GnssSample> {
        take(&self.0)
    }
}
impl Barometer for Slot<BaroSample> {
    fn poll(&mut self) -> Option<BaroSample> {
        take(&self.0)
    }
}
impl Magnetometer for Slot<MagSample> {
    fn poll(&mut self) -> Option<MagSample> {
        take(&self.0)
    }
}
impl BatteryMonitor for Slot<BatterySample> {
    fn poll(&mut self) -> Option<BatterySample> {
        take(&self.0)
    }
}
impl RcReceiver for Slot<RcInput> {
    fn poll(&mut self) -> Option<RcInput> {
        take(&self.0)
    }
}

struct WatchServos {
    tx: watch::Sender<ServoOutput>,
    feedback: Latest<ServoFeedback>,
}

impl ServoBus for WatchServos {
    fn write(&mut self, output: &ServoOutput) -> Result<(), HalError> {
        self.tx.send_replace(*output);
        Ok(())
    }
    fn poll_feedback(&mut self) -> Option<ServoFeedback> {
        take(&self.feedback)
    }
}

struct WatchMotors(watch::Sender<Option<[f64; 4]>>);

impl MotorOutput for WatchMotors {
    fn write(&mut self, motors: Option<&[f64; 4]>) -> Result<(), HalError> {
        self.0.send_replace(motors.copied());
        Ok(())
    }
}

/// A device of the serial backend, for reports.
#[derive(Debug, Clone)]
pub struct DeviceInfo {
    /// Its role (`imu_tgp`, `servos`, …).
    pub name: &'static str,
    /// Its port.
    pub port: String,
    /// Its counters.
    pub health: Arc<Health>,
}

/// The serial backend: [`DeviceHal`] over the driver tasks.
pub struct SerialHal {
    hal: DeviceHal,
    devices: Vec<DeviceInfo>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
    readers: Vec<Reader>,
}

/// A driver on a thread of its own, with a runtime of its own, at the flight thread's real-time
/// priority where the process may: the IMUs pace the flight core, so their samples must reach
/// it as promptly as the tick itself runs — a reader among ordinary tasks on a loaded machine
/// delivered them late enough for "primary IMU silent" and a failed fuselage IMU, while the
/// devices wrote on time.
struct Reader {
    stop: watch::Sender<bool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Reader {
    /// Runs the future `make` builds on a thread named `name`, until the reader is stopped.
    fn start<F, Fut>(name: &str, make: F) -> Result<Self, HalError>
    where
        F: FnOnce() -> Fut + Send + 'static,
        Fut: std::future::Future<Output = ()>,
    {
        let (stop, mut stopped) = watch::channel(false);
        let thread = std::thread::Builder::new()
            .name(format!("{name}-reader"))
            .spawn(move || {
                // Best effort: without the privilege it reads at normal priority.
                let _ = crate::realtime::fifo(crate::realtime::FLIGHT_PRIORITY);
                let Ok(rt) = tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                else {
                    return;
                };
                rt.block_on(async move {
                    tokio::select! {
                        _ = stopped.wait_for(|s| *s) => {}
                        _ = make() => {}
                    }
                });
            })
            .map_err(|e| HalError::Device {
                device: "serial",
                reason: format!("cannot start the {name} reader thread: {e}"),
            })?;
        Ok(Self {
            stop,
            thread: Some(thread),
        })
    }

    fn stop(&mut self) {
        let _ = self.stop.send(true);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl SerialHal {
    /// Starts a driver per configured device on `rt`, and waits (blocking; call it outside the
    /// runtime's worker threads) until every device answered its probe — or fails naming each
    /// device that did not, and why.
    #[allow(clippy::disallowed_methods)] // start-up waits on the wall clock, before any tick
    pub fn open(cfg: &SerialSettings, rt: &tokio::runtime::Handle) -> Result<Self, HalError> {
        let clock = Clock::start();
        let mut devices = Vec::new();
        let mut tasks = Vec::new();
        let mut hal_devices = Devices::default();
        let mut info = |name: &'static str, port: &str| {
            let h = Health::shared();
            devices.push(DeviceInfo {
                name,
                port: port.to_string(),
                health: h.clone(),
            });
            h
        };
        let baro: Latest<BaroSample> = Arc::default();
        let mag: Latest<MagSample> = Arc::default();
        let mut readers = Vec::new();
        let mut imu =
            |name: &'static str, v: &VnSettings, h: Arc<Health>| -> Result<ChannelImu, HalError> {
                let (tx, rx) = std::sync::mpsc::sync_channel(64);
                let out = Arc::new(VnOut {
                    imu: tx,
                    baro: baro.clone(),
                    mag: mag.clone(),
                });
                let v = v.clone();
                readers.push(Reader::start(name, move || {
                    supervise(h.clone(), v.port.clone(), v.baud, move |port| {
                        let (v, out, h) = (v.clone(), out.clone(), h.clone());
                        async move { vn_session(port, &v, &out, &h, clock).await }
                    })
                })?);
                Ok(ChannelImu { rx, name })
            };
        let h = info("imu_tgp", &cfg.imu_tgp.port);
        hal_devices.imu_tgp = Box::new(imu("imu_tgp", &cfg.imu_tgp, h)?);
        if let Some(v) = &cfg.imu_fp {
            let h = info("imu_fp", &v.port);
            hal_devices.imu_fp = Box::new(imu("imu_fp", v, h)?);
            if v.mag_pressure {
                hal_devices.baro = Box::new(Slot(baro.clone()));
                hal_devices.mag = Box::new(Slot(mag.clone()));
            }
        }
        if cfg.imu_tgp.mag_pressure && cfg.imu_fp.as_ref().is_none_or(|v| !v.mag_pressure) {
            hal_devices.baro = Box::new(Slot(baro.clone()));
            hal_devices.mag = Box::new(Slot(mag.clone()));
        }
        // Commanded devices: each session takes its own receiver of the commands, marked
        // changed so that a new session sends the present command at once.
        if let Some(s) = &cfg.servos {
            let h = info("servos", &s.port);
            let (tx, rx) = watch::channel(ServoOutput::Angle([0.0, 0.0]));
            let feedback: Latest<ServoFeedback> = Arc::default();
            let (s2, fb) = (s.clone(), feedback.clone());
            tasks.push(
                rt.spawn(supervise(h.clone(), s.port.clone(), s.baud, move |port| {
                    let (s, fb, h, mut rx) = (s2.clone(), fb.clone(), h.clone(), rx.clone());
                    async move {
                        rx.mark_changed();
                        match s.protocol {
                            ServoProtocol::Dynamixel => {
                                dxl_session(port, &s, &mut rx, &fb, &h, clock).await
                            }
                            ServoProtocol::Feetech => {
                                sts_session(port, &s, &mut rx, &fb, &h, clock).await
                            }
                        }
                    }
                })),
            );
            hal_devices.servos = Box::new(WatchServos { tx, feedback });
        }
        let battery: Latest<BatterySample> = Arc::default();
        if let Some(m) = &cfg.motors {
            let h = info("motors", &m.port);
            let (tx, rx) = watch::channel(None);
            let (m2, bat) = (m.clone(), battery.clone());
            tasks.push(
                rt.spawn(supervise(h.clone(), m.port.clone(), m.baud, move |port| {
                    let (m, bat, h, mut rx) = (m2.clone(), bat.clone(), h.clone(), rx.clone());
                    async move {
                        rx.mark_changed();
                        maestro_session(port, &m, &mut rx, &bat, &h, clock).await
                    }
                })),
            );
            hal_devices.motors = Box::new(WatchMotors(tx));
            if m.battery_channel.is_some() {
                hal_devices.battery = Box::new(Slot(battery.clone()));
            }
        }
        if let Some(v) = &cfg.vesc {
            let h = info("motors", &v.port);
            let (tx, rx) = watch::channel(None);
            let (v2, bat) = (v.clone(), battery.clone());
            tasks.push(
                rt.spawn(supervise(h.clone(), v.port.clone(), v.baud, move |port| {
                    let (v, bat, h, mut rx) = (v2.clone(), bat.clone(), h.clone(), rx.clone());
                    async move {
                        rx.mark_changed();
                        vesc_session(port, &v, &mut rx, &bat, &h, clock).await
                    }
                })),
            );
            hal_devices.motors = Box::new(WatchMotors(tx));
            hal_devices.battery = Box::new(Slot(battery.clone()));
        }
        if let Some(g) = &cfg.gnss {
            let h = info("gnss", &g.port);
            let out: Latest<GnssSample> = Arc::default();
            let (g2, o) = (g.clone(), out.clone());
            tasks.push(rt.spawn(async move {
                if let Some(initial) = g2.initial_baud.filter(|&b| b != g2.baud)
                    && let Err(e) = ubx_set_baud(&g2.port, initial, g2.baud).await
                {
                    h.error(e);
                }
                supervise(h.clone(), g2.port.clone(), g2.baud, move |port| {
                    let (g, o, h) = (g2.clone(), o.clone(), h.clone());
                    async move { ubx_session(port, &g, &o, &h, clock).await }
                })
                .await
            }));
            hal_devices.gnss = Box::new(Slot(out));
        }
        if let Some(r) = &cfg.rc {
            let h = info("rc", &r.port);
            let out: Latest<RcInput> = Arc::default();
            let (r2, o): (CrsfSettings, _) = (r.clone(), out.clone());
            let sbus = r2.protocol == RcProtocol::Sbus;
            tasks.push(rt.spawn(supervise_framed(
                h.clone(),
                r2.port.clone(),
                r2.baud(),
                sbus,
                move |port| {
                    let (o, h) = (o.clone(), h.clone());
                    async move {
                        if sbus {
                            sbus_session(port, &o, &h, clock).await
                        } else {
                            crsf_session(port, &o, &h, clock).await
                        }
                    }
                },
            )));
            hal_devices.rc = Box::new(Slot(out));
        }
        // Probe: every device ready within the timeout.
        let deadline = Instant::now() + Duration::from_millis(cfg.probe_timeout_ms);
        while Instant::now() < deadline && !devices.iter().all(|d| d.health.is_ready()) {
            std::thread::sleep(Duration::from_millis(10));
        }
        let missing: Vec<String> = devices
            .iter()
            .filter(|d| !d.health.is_ready())
            .map(|d| {
                let why = d
                    .health
                    .snapshot()
                    .last_error
                    .unwrap_or_else(|| "no answer".into());
                format!("{} ({}): {why}", d.name, d.port)
            })
            .collect();
        if !missing.is_empty() {
            for t in &tasks {
                t.abort();
            }
            for r in &mut readers {
                r.stop();
            }
            return Err(HalError::Device {
                device: "serial",
                reason: format!(
                    "not ready after {} ms: {}",
                    cfg.probe_timeout_ms,
                    missing.join("; ")
                ),
            });
        }
        // The primary IMU paces the ticks; a tick waits at most 10 sample periods.
        let rate = 800.0 / f64::from(cfg.imu_tgp.divisor.max(1));
        let timeout_us = (10.0e6 / rate).max(20_000.0) as u64;
        let hal = DeviceHal::new(hal_devices, cfg.imu_samples_per_tick, timeout_us)?;
        Ok(Self {
            hal,
            devices,
            tasks,
            readers,
        })
    }

    /// Drives the outputs directly (bench tests; see [`DeviceHal::write_outputs`]).
    pub fn write_outputs(
        &mut self,
        motors: Option<&[f64; 4]>,
        servos: &ServoOutput,
    ) -> Result<(), HalError> {
        self.hal.write_outputs(motors, servos)
    }

    /// The newest servo feedback, if one arrived.
    pub fn poll_servo_feedback(&mut self) -> Option<ServoFeedback> {
        self.hal.poll_servo_feedback()
    }

    /// The devices and their counters.
    pub fn device_info(&self) -> &[DeviceInfo] {
        &self.devices
    }

    /// Every device's counters now.
    pub fn health(&self) -> Vec<(&'static str, HealthSnapshot)> {
        self.devices
            .iter()
            .map(|d| (d.name, d.health.snapshot()))
            .collect()
    }
}

impl Drop for SerialHal {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
        for r in &mut self.readers {
            r.stop();
        }
    }
}

impl Hal for SerialHal {
    fn wait_tick(&mut self) -> Result<Tick, HalError> {
        self.hal.wait_tick()
    }
    fn write_actuators(&mut self, command: &ActuatorCommand) -> Result<(), HalError> {
        self.hal.write_actuators(command)
    }
    fn now(&self) -> Timestamp {
        self.hal.now()
    }
    fn devices(&self) -> Vec<crate::DeviceStatus> {
        self.devices
            .iter()
            .map(|d| {
                let h = d.health.snapshot();
                crate::DeviceStatus {
                    name: d.name,
                    ready: h.ready && h.connected,
                    reconnects: h.reconnects,
                    corrupt: h.corrupt,
                    timeouts: h.timeouts,
                    last_error: h.last_error,
                }
            })
            .collect()
    }
}
