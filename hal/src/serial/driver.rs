//! The serial backend's drivers: one tokio task per device on `tokio-serial`, each running the
//! device's codec, and the [`SerialHal`] that the flight thread reads them through.
//!
//! Samples reach the flight thread through a bounded channel (IMUs) or a "newest wins" slot (the
//! others); commands leave it through a `watch` channel, so a slow or dead port never blocks a
//! tick. A driver whose port fails, disappears or falls silent closes it and reopens it with
//! back-off (0.1 s doubling to 2 s), configuring the device again; [`Health`] counts it all.

use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bytes::BytesMut;
use nalgebra::{Rotation3, Vector3};
use t3_config::daemon::{
    CrsfSettings, DxlMode, DxlSettings, MaestroSettings, RcProtocol, SerialSettings, ServoProtocol,
    UbxSettings, VescSettings, VnSettings,
};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::watch;
use tokio_serial::SerialStream;
use tokio_util::codec::Decoder as _;

use super::health::{Health, HealthSnapshot};
use super::{crsf, dxl, maestro, nmea, sbus, sts, ubx, vesc, vn};
use crate::device::{
    Barometer, BatteryMonitor, DeviceHal, Devices, Gnss, Imu, Magnetometer, MotorOutput,
    RcReceiver, ServoBus,
};
use crate::geo::GeoPoint;
use crate::types::{
    ActuatorCommand, BaroSample, BatterySample, FixType, GnssSample, ImuSample, MagSample, RcInput,
    ServoFeedback, ServoOutput, Tick, Timestamp,
};
use crate::{Hal, HalError};

/// The HAL's clock: microseconds since the backend opened.
#[derive(Debug, Clone, Copy)]
struct Clock(Instant);

impl Clock {
    #[allow(clippy::disallowed_methods)] // the HAL owns the clock
    fn start() -> Self {
        Self(Instant::now())
    }
    fn now(&self) -> Timestamp {
        Timestamp::from_micros(self.0.elapsed().as_micros() as u64)
    }
}

/// The newest value of something, taken by the flight thread.
type Latest<T> = Arc<Mutex<Option<T>>>;

fn put<T>(slot: &Latest<T>, v: T) {
    if let Ok(mut g) = slot.lock() {
        *g = Some(v);
    }
}

fn take<T>(slot: &Latest<T>) -> Option<T> {
    slot.lock().ok().and_then(|mut g| g.take())
}

async fn open_port(path: &str, baud: u32) -> Result<SerialStream, String> {
    open_framed(path, baud, false).await
}

/// Opens a port 8N1, or 8E2 (`even_two_stop`, SBUS's framing).
async fn open_framed(path: &str, baud: u32, even_two_stop: bool) -> Result<SerialStream, String> {
    use tokio_serial::SerialPortBuilderExt as _;
    let b = tokio_serial::new(path, baud);
    let b = if even_two_stop {
        b.parity(tokio_serial::Parity::Even)
            .stop_bits(tokio_serial::StopBits::Two)
    } else {
        b
    };
    b.open_native_async()
        .map_err(|e| format!("cannot open {path} at {baud} baud: {e}"))
}

/// Reads more bytes into `buf`, waiting at most `wait`; `Ok(false)` on timeout.
async fn fill(port: &mut SerialStream, buf: &mut BytesMut, wait: Duration) -> Result<bool, String> {
    match tokio::time::timeout(wait, port.read_buf(buf)).await {
        Err(_) => Ok(false),
        Ok(Ok(0)) => Err("port closed".into()),
        Ok(Ok(_)) => Ok(true),
        Ok(Err(e)) => Err(format!("read: {e}")),
    }
}

async fn send(port: &mut SerialStream, bytes: &[u8]) -> Result<(), String> {
    match tokio::time::timeout(Duration::from_millis(100), port.write_all(bytes)).await {
        Err(_) => Err("write stalled for 100 ms".into()),
        Ok(Err(e)) => Err(format!("write: {e}")),
        Ok(Ok(())) => Ok(()),
    }
}

/// Runs `session` on the port again and again: reopening after a failure with back-off.
async fn supervise<F, Fut>(health: Arc<Health>, path: String, baud: u32, session: F)
where
    F: FnMut(SerialStream) -> Fut,
    Fut: std::future::Future<Output = Result<(), String>>,
{
    supervise_framed(health, path, baud, false, session).await;
}

async fn supervise_framed<F, Fut>(
    health: Arc<Health>,
    path: String,
    baud: u32,
    even_two_stop: bool,
    mut session: F,
) where
    F: FnMut(SerialStream) -> Fut,
    Fut: std::future::Future<Output = Result<(), String>>,
{
    let mut backoff = Duration::from_millis(100);
    loop {
        match open_framed(&path, baud, even_two_stop).await {
            Ok(port) => {
                health.set_connected(true);
                let began = tokio::time::Instant::now();
                if let Err(e) = session(port).await {
                    health.error(e);
                }
                health.set_connected(false);
                if began.elapsed() > Duration::from_secs(5) {
                    backoff = Duration::from_millis(100);
                }
            }
            Err(e) => health.error(e),
        }
        tokio::time::sleep(backoff).await;
        backoff = (backoff * 2).min(Duration::from_secs(2));
        health.reconnect();
    }
}

// ---- VectorNav --------------------------------------------------------------------------------

struct VnOut {
    imu: SyncSender<ImuSample>,
    baro: Latest<BaroSample>,
    mag: Latest<MagSample>,
}

fn mounting(deg: &[f64; 3]) -> Rotation3<f64> {
    Rotation3::from_euler_angles(
        deg[0].to_radians(),
        deg[1].to_radians(),
        deg[2].to_radians(),
    )
}

/// Pressure altitude (ISA troposphere), m.
pub fn pressure_altitude(pa: f64) -> f64 {
    44_330.77 * (1.0 - (pa / 101_325.0).powf(0.190_263))
}

async fn vn_session(
    mut port: SerialStream,
    cfg: &VnSettings,
    out: &VnOut,
    health: &Health,
    clock: Clock,
) -> Result<(), String> {
    let mut mask = vn::field::TIME_STARTUP
        | vn::field::QUATERNION
        | vn::field::ANGULAR_RATE
        | vn::field::ACCEL;
    if cfg.mag_pressure {
        mask |= vn::field::MAG_PRES;
    }
    let command = vn::binary_output_command(1, cfg.divisor, mask);
    let mut decoder = vn::Decoder::default();
    let mut buf = BytesMut::with_capacity(4096);
    // Configure: the sensor echoes the register write.
    let mut configured = false;
    'probe: for _ in 0..5 {
        send(&mut port, command.as_bytes()).await?;
        let deadline = tokio::time::Instant::now() + Duration::from_millis(300);
        while tokio::time::Instant::now() < deadline {
            fill(&mut port, &mut buf, Duration::from_millis(50)).await?;
            while let Some(f) = decoder.decode(&mut buf).map_err(|e| e.to_string())? {
                if let vn::Frame::Ascii(a) = f
                    && a.starts_with("VNWRG,75")
                {
                    configured = true;
                    break 'probe;
                }
            }
        }
    }
    if !configured {
        return Err(format!(
            "no reply to the binary-output command ({})",
            command.trim_end()
        ));
    }
    health.set_ready();
    let rot = mounting(&cfg.orientation_deg);
    let mut anchor: Option<(u64, Timestamp)> = None;
    let mut last_dev = 0u64;
    let mut silent = Duration::ZERO;
    let mut corrupt_seen = 0;
    loop {
        if fill(&mut port, &mut buf, Duration::from_millis(50)).await? {
            silent = Duration::ZERO;
        } else {
            silent += Duration::from_millis(50);
            health.timeout();
            if silent >= Duration::from_secs(1) {
                return Err("no data for 1 s".into());
            }
            continue;
        }
        while let Some(f) = decoder.decode(&mut buf).map_err(|e| e.to_string())? {
            let vn::Frame::Binary(o) = f else { continue };
            health.frame();
            // Device time for intervals, host time for the offset (re-anchored on a reset).
            let dev = o.time_startup_ns.unwrap_or(0);
            if anchor.is_none() || dev < last_dev {
                anchor = Some((dev, clock.now()));
            }
            last_dev = dev;
            let t = anchor.map_or(clock.now(), |(d0, h0)| {
                Timestamp::from_micros(h0.as_micros() + (dev - d0) / 1000)
            });
            let v =
                |a: [f32; 3]| rot * Vector3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2]));
            if let (Some(g), Some(a)) = (o.angular_rate, o.accel) {
                let s = ImuSample {
                    t,
                    gyro_frd: v(g),
                    accel_frd: v(a),
                    count: 1,
                };
                match out.imu.try_send(s) {
                    Ok(()) => {}
                    Err(TrySendError::Full(_)) => health.drop_sample(),
                    Err(TrySendError::Disconnected(_)) => return Ok(()),
                }
            }
            if let (Some(m), Some(p), Some(temp)) = (o.mag_gauss, o.pressure_kpa, o.temperature_c) {
                put(&out.mag, MagSample { t, field_frd: v(m) });
                let pa = f64::from(p) * 1000.0;
                put(
                    &out.baro,
                    BaroSample {
                        t,
                        pressure_pa: pa,
                        altitude_m: pressure_altitude(pa),
                        temperature_c: f64::from(temp),
                    },
                );
            }
        }
        let c = decoder.stats.crc_errors + decoder.stats.unsupported;
        health.corrupt(c - corrupt_seen);
        corrupt_seen = c;
    }
}

// ---- DYNAMIXEL --------------------------------------------------------------------------------

struct DxlBus<'a> {
    port: SerialStream,
    buf: BytesMut,
    decoder: dxl::Decoder,
    health: &'a Health,
    reply: Duration,
}

impl DxlBus<'_> {
    /// Sends a packet and, unless it was broadcast, waits for `replies` status packets.
    async fn exchange(
        &mut self,
        packet: &[u8],
        replies: usize,
    ) -> Result<Vec<dxl::Packet>, String> {
        send(&mut self.port, packet).await?;
        let mut got = Vec::with_capacity(replies);
        let deadline = tokio::time::Instant::now() + self.reply;
        while got.len() < replies {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            if left.is_zero() {
                self.health.timeout();
                break;
            }
            fill(&mut self.port, &mut self.buf, left).await?;
            while let Some(p) = self
                .decoder
                .decode(&mut self.buf)
                .map_err(|e| e.to_string())?
            {
                // Our own instruction echoes on a half-duplex bus: only statuses count.
                if p.instruction == dxl::STATUS {
                    self.health.frame();
                    got.push(p);
                }
            }
        }
        Ok(got)
    }

    async fn write_reg(&mut self, id: u8, addr: u16, data: &[u8]) -> Result<(), String> {
        let r = self.exchange(&dxl::write(id, addr, data), 1).await?;
        match r.first() {
            None => Err(format!(
                "servo {id}: no status to a write of register {addr}"
            )),
            Some(p) if p.error().unwrap_or(0) & 0x7F != 0 => Err(format!(
                "servo {id}: error {} writing register {addr}",
                p.error().unwrap_or(0)
            )),
            Some(_) => Ok(()),
        }
    }

    async fn read_reg(&mut self, id: u8, addr: u16, len: u16) -> Result<Vec<u8>, String> {
        let r = self.exchange(&dxl::read(id, addr, len), 1).await?;
        r.into_iter()
            .find(|p| p.id == id)
            .map(|p| p.data().to_vec())
            .ok_or_else(|| format!("servo {id}: no reply reading register {addr}"))
    }
}

/// Changes the servos' Operating Mode (torque off, mode, torque on). An X-series servo resets
/// Goal Current to its Current Limit when the mode changes, so in current mode Goal Current is
/// written 0 before the torque comes back on: else each servo would run at full current (about
/// 3.2 A on an XM430) until the next command.
async fn dxl_set_mode(bus: &mut DxlBus<'_>, ids: [u8; 2], mode: u8) -> Result<(), String> {
    for id in ids {
        bus.write_reg(id, dxl::addr::TORQUE_ENABLE, &[0]).await?;
        bus.write_reg(id, dxl::addr::OPERATING_MODE, &[mode])
            .await?;
        if mode == dxl::mode::CURRENT {
            bus.write_reg(id, dxl::addr::GOAL_CURRENT, &0i16.to_le_bytes())
                .await?;
        }
        bus.write_reg(id, dxl::addr::TORQUE_ENABLE, &[1]).await?;
    }
    Ok(())
}

async fn dxl_session(
    port: SerialStream,
    cfg: &DxlSettings,
    commands: &mut watch::Receiver<ServoOutput>,
    feedback: &Latest<ServoFeedback>,
    health: &Health,
    clock: Clock,
) -> Result<(), String> {
    let mut bus = DxlBus {
        port,
        buf: BytesMut::with_capacity(1024),
        decoder: dxl::Decoder::default(),
        health,
        reply: Duration::from_millis(cfg.reply_timeout_ms.max(1)),
    };
    let ids = cfg.ids;
    for id in ids {
        let mut answered = false;
        for _ in 0..3 {
            let r = bus.exchange(&dxl::ping(id), 1).await?;
            if r.iter().any(|p| p.id == id) {
                answered = true;
                break;
            }
        }
        if !answered {
            return Err(format!("servo id {id} did not answer ping"));
        }
    }
    let watchdog = (cfg.watchdog_ms / 20) as u8;
    for id in ids {
        bus.write_reg(id, dxl::addr::TORQUE_ENABLE, &[0]).await?;
        bus.write_reg(id, dxl::addr::RETURN_DELAY_TIME, &[0])
            .await?;
        bus.write_reg(id, dxl::addr::BUS_WATCHDOG, &[0]).await?;
        bus.write_reg(id, dxl::addr::OPERATING_MODE, &[dxl::mode::POSITION])
            .await?;
        bus.write_reg(id, dxl::addr::TORQUE_ENABLE, &[1]).await?;
        bus.write_reg(id, dxl::addr::BUS_WATCHDOG, &[watchdog])
            .await?;
    }
    health.set_ready();
    let mut mode = Some(dxl::mode::POSITION);
    let mut check = tokio::time::interval(Duration::from_millis(200));
    let mut misses = 0u32;
    let mut corrupt_seen = 0;
    let mut tripped = false;
    loop {
        tokio::select! {
            changed = commands.changed() => {
                if changed.is_err() {
                    return Ok(()); // the HAL is gone
                }
                let cmd = *commands.borrow_and_update();
                // The master is commanding again: a watchdog that tripped (the flight core had
                // stopped, or the bus was cut) is cleared now, not while nothing commands it —
                // the trip is the servos' failsafe for a master that went quiet.
                if tripped && !matches!(cmd, ServoOutput::Off) {
                    for id in ids {
                        bus.write_reg(id, dxl::addr::BUS_WATCHDOG, &[0]).await?;
                        bus.write_reg(id, dxl::addr::BUS_WATCHDOG, &[watchdog]).await?;
                    }
                    health.error("servos: bus watchdog had tripped; cleared".to_string());
                    tripped = false;
                }
                match cmd {
                    ServoOutput::Off => {
                        if mode.is_some() {
                            for id in ids {
                                bus.write_reg(id, dxl::addr::TORQUE_ENABLE, &[0]).await?;
                            }
                            mode = None;
                        }
                    }
                    ServoOutput::Angle(a) => {
                        if mode != Some(dxl::mode::POSITION) {
                            dxl_set_mode(&mut bus, ids, dxl::mode::POSITION).await?;
                            mode = Some(dxl::mode::POSITION);
                        }
                        let g = a.map(|x| dxl::angle_to_steps(x).to_le_bytes());
                        bus.exchange(
                            &dxl::sync_write(dxl::addr::GOAL_POSITION, &[(ids[0], &g[0]), (ids[1], &g[1])]),
                            0,
                        )
                        .await?;
                    }
                    ServoOutput::Torque(t) => {
                        let want = match cfg.mode {
                            DxlMode::Current => dxl::mode::CURRENT,
                            DxlMode::Position => dxl::mode::POSITION,
                        };
                        if want == dxl::mode::CURRENT {
                            if mode != Some(want) {
                                dxl_set_mode(&mut bus, ids, want).await?;
                                mode = Some(want);
                            }
                            let units = t.map(|x| {
                                let u = x / cfg.torque_per_unit;
                                // Within the Current Limit: a goal beyond it is refused whole.
                                let lim = f64::from(dxl::CURRENT_LIMIT_UNITS);
                                if u.is_finite() { u.round().clamp(-lim, lim) as i16 } else { 0 }
                            });
                            let g = units.map(i16::to_le_bytes);
                            bus.exchange(
                                &dxl::sync_write(dxl::addr::GOAL_CURRENT, &[(ids[0], &g[0]), (ids[1], &g[1])]),
                                0,
                            )
                            .await?;
                        }
                    }
                }
                // Present position of both, every command.
                let r = bus
                    .exchange(&dxl::sync_read(dxl::addr::PRESENT_POSITION, 4, &ids), 2)
                    .await?;
                let angle = |id: u8| {
                    r.iter()
                        .find(|p| p.id == id && p.error().unwrap_or(0) & 0x7F == 0)
                        .and_then(dxl::Packet::data_i32)
                        .map(dxl::steps_to_angle)
                };
                if let (Some(a), Some(b)) = (angle(ids[0]), angle(ids[1])) {
                    misses = 0;
                    put(feedback, ServoFeedback { t: clock.now(), shaft_angle: [a, b] });
                } else {
                    misses += 1;
                    if misses >= 100 {
                        return Err("no present position for 100 commands".into());
                    }
                }
            }
            _ = check.tick() => {
                // A servo whose bus watchdog tripped reads −1 there and refuses goals until it
                // is written 0; the next command clears it.
                for id in ids {
                    if let Ok(v) = bus.read_reg(id, dxl::addr::BUS_WATCHDOG, 1).await
                        && v.first() == Some(&0xFF)
                    {
                        tripped = true;
                    }
                }
            }
        }
        let c = bus.decoder.stats.crc_errors;
        health.corrupt(c - corrupt_seen);
        corrupt_seen = c;
    }
}

// ---- Feetech STS ------------------------------------------------------------------------------

async fn sts_exchange(
    port: &mut SerialStream,
    buf: &mut BytesMut,
    decoder: &mut sts::Decoder,
    packet: &[u8],
    id: u8,
    wait: Duration,
) -> Result<Option<sts::Packet>, String> {
    send(port, packet).await?;
    let deadline = tokio::time::Instant::now() + wait;
    loop {
        while let Some(p) = decoder.decode(buf).map_err(|e| e.to_string())? {
            // A status from that servo, not the echo of our own instruction on the bus.
            let echo = packet.get(4) == Some(&p.code) && packet.len() == 6 + p.params.len();
            if p.id == id && !echo {
                return Ok(Some(p));
            }
        }
        let left = deadline.saturating_duration_since(tokio::time::Instant::now());
        if left.is_zero() || !fill(port, buf, left).await? {
            return Ok(None);
        }
    }
}

async fn sts_session(
    mut port: SerialStream,
    cfg: &DxlSettings,
    commands: &mut watch::Receiver<ServoOutput>,
    feedback: &Latest<ServoFeedback>,
    health: &Health,
    clock: Clock,
) -> Result<(), String> {
    let mut buf = BytesMut::with_capacity(512);
    let mut decoder = sts::Decoder::default();
    let wait = Duration::from_millis(cfg.reply_timeout_ms.max(1));
    let ids = cfg.ids;
    for id in ids {
        let mut answered = false;
        for _ in 0..3 {
            if sts_exchange(
                &mut port,
                &mut buf,
                &mut decoder,
                &sts::ping(id),
                id,
                wait * 4,
            )
            .await?
            .is_some()
            {
                answered = true;
                break;
            }
        }
        if !answered {
            return Err(format!("servo id {id} did not answer ping"));
        }
        sts_exchange(
            &mut port,
            &mut buf,
            &mut decoder,
            &sts::write(id, sts::addr::TORQUE_ENABLE, &[1]),
            id,
            wait * 4,
        )
        .await?;
    }
    health.set_ready();
    let mut torque = true;
    let mut misses = 0u32;
    loop {
        if commands.changed().await.is_err() {
            return Ok(());
        }
        let cmd = *commands.borrow_and_update();
        match cmd {
            ServoOutput::Off => {
                if torque {
                    for id in ids {
                        sts_exchange(
                            &mut port,
                            &mut buf,
                            &mut decoder,
                            &sts::write(id, sts::addr::TORQUE_ENABLE, &[0]),
                            id,
                            wait,
                        )
                        .await?;
                    }
                    torque = false;
                }
            }
            // Positions only: torque commands do not reach an STS (the daemon runs the flight
            // core in position mode for these servos).
            ServoOutput::Torque(_) => {}
            ServoOutput::Angle(a) => {
                if !torque {
                    for id in ids {
                        sts_exchange(
                            &mut port,
                            &mut buf,
                            &mut decoder,
                            &sts::write(id, sts::addr::TORQUE_ENABLE, &[1]),
                            id,
                            wait,
                        )
                        .await?;
                    }
                    torque = true;
                }
                // SyncWritePosEx: acceleration, position, time, speed (0: the fastest).
                let block = |x: f64| {
                    let w = sts::word(sts::angle_to_steps(x));
                    [0, w[0], w[1], 0, 0, 0, 0]
                };
                let (b0, b1) = (block(a[0]), block(a[1]));
                send(
                    &mut port,
                    &sts::sync_write(sts::addr::ACC, &[(ids[0], &b0), (ids[1], &b1)]),
                )
                .await?;
            }
        }
        let mut angles = [f64::NAN; 2];
        for (k, id) in ids.into_iter().enumerate() {
            let r = sts_exchange(
                &mut port,
                &mut buf,
                &mut decoder,
                &sts::read(id, sts::addr::PRESENT_POSITION, 2),
                id,
                wait,
            )
            .await?;
            match r {
                Some(p) if p.code == 0 && p.params.len() == 2 => {
                    health.frame();
                    let steps = sts::from_word([p.params[0], p.params[1]]);
                    angles[k] = sts::steps_to_angle(steps);
                }
                _ => health.timeout(),
            }
        }
        if angles.iter().all(|a| a.is_finite()) {
            misses = 0;
            put(
                feedback,
                ServoFeedback {
                    t: clock.now(),
                    shaft_angle: angles,
                },
            );
        } else {
            misses += 1;
            if misses >= 100 {
                return Err("no present position for 100 commands".into());
            }
        }
        health.corrupt(decoder.checksum_errors);
        decoder.checksum_errors = 0;
    }
}

// ---- Maestro ----------------------------------------------------------------------------------

fn maestro_targets(cfg: &MaestroSettings, motors: Option<[f64; 4]>) -> Vec<u8> {
    let us: [f64; 4] = match motors {
        None => [cfg.disarmed_us; 4],
        Some(m) => m.map(|u| cfg.min_us + u.clamp(0.0, 1.0) * (cfg.max_us - cfg.min_us)),
    };
    let c = cfg.channels;
    if c.windows(2).all(|w| w[1] == w[0] + 1) {
        maestro::set_multiple_targets(c[0], &us)
    } else {
        c.iter()
            .zip(us)
            .flat_map(|(&ch, u)| maestro::set_target(ch, u))
            .collect()
    }
}

async fn maestro_query(port: &mut SerialStream, q: &[u8]) -> Result<Option<u16>, String> {
    send(port, q).await?;
    let mut b = [0u8; 2];
    match tokio::time::timeout(Duration::from_millis(100), port.read_exact(&mut b)).await {
        Err(_) => Ok(None),
        Ok(Err(e)) => Err(format!("read: {e}")),
        Ok(Ok(_)) => Ok(Some(maestro::reply_u16(b))),
    }
}

async fn maestro_session(
    mut port: SerialStream,
    cfg: &MaestroSettings,
    commands: &mut watch::Receiver<Option<[f64; 4]>>,
    battery: &Latest<BatterySample>,
    health: &Health,
    clock: Clock,
) -> Result<(), String> {
    if maestro_query(&mut port, &maestro::get_errors())
        .await?
        .is_none()
    {
        return Err("no answer to Get Errors".into());
    }
    health.set_ready();
    let mut poll = tokio::time::interval(Duration::from_millis(50));
    let mut misses = 0u32;
    let mut commanded = false;
    loop {
        tokio::select! {
            changed = commands.changed() => {
                if changed.is_err() {
                    return Ok(());
                }
                let m = *commands.borrow_and_update();
                send(&mut port, &maestro_targets(cfg, m)).await?;
                commanded = true;
            }
            _ = poll.tick() => {
                // Any valid command restarts the Maestro's serial timeout, a query too: poll
                // only while the flight core commands, so that the timeout — the ESCs'
                // hardware failsafe — fires when it stops, even with this task alive.
                if !std::mem::take(&mut commanded) {
                    continue;
                }
                match maestro_query(&mut port, &maestro::get_errors()).await? {
                    None => {
                        health.timeout();
                        misses += 1;
                        if misses >= 20 {
                            return Err("no answer to Get Errors for 1 s".into());
                        }
                        continue;
                    }
                    Some(e) => {
                        misses = 0;
                        health.frame();
                        if e != 0 {
                            health.error(format!("Maestro errors 0x{e:04X}"));
                        }
                    }
                }
                if let Some(ch) = cfg.battery_channel
                    && let Some(v) = maestro_query(&mut port, &maestro::get_position(ch)).await?
                {
                    put(battery, BatterySample {
                        t: clock.now(),
                        voltage: f64::from(v) * cfg.battery_volts_per_count,
                        current: f64::NAN,
                    });
                }
            }
        }
    }
}

// ---- VESC -------------------------------------------------------------------------------------

/// The VESC command of rotor `i` (through CAN unless it is the local one).
fn vesc_command(cfg: &VescSettings, i: usize, inner: &[u8]) -> Vec<u8> {
    if i == cfg.local {
        vesc::frame(inner)
    } else {
        let mut p = vec![vesc::cmd::FORWARD_CAN, cfg.can_ids[i]];
        p.extend_from_slice(inner);
        vesc::frame(&p)
    }
}

/// Commands of the four rotors: thrust fraction `u` → ERPM = max·√u (thrust goes with the speed
/// squared); stopped (current 0: the motor released) when disarmed.
fn vesc_targets(cfg: &VescSettings, motors: Option<[f64; 4]>) -> Vec<u8> {
    let mut out = Vec::new();
    for i in 0..4 {
        let inner: Vec<u8> = match motors {
            Some(m) if m[i] > 0.0 => {
                let erpm = (cfg.max_erpm * m[i].clamp(0.0, 1.0).sqrt()).round() as i32;
                let mut p = vec![vesc::cmd::SET_RPM];
                p.extend_from_slice(&erpm.to_be_bytes());
                p
            }
            _ => {
                let mut p = vec![vesc::cmd::SET_CURRENT];
                p.extend_from_slice(&0i32.to_be_bytes());
                p
            }
        };
        out.extend(vesc_command(cfg, i, &inner));
    }
    out
}

/// Input voltage and current of a GET_VALUES reply (bldc's layout: FET and motor temperatures,
/// motor and input currents, id, iq, duty, rpm, then the input voltage).
pub fn vesc_values(payload: &[u8]) -> Option<(f64, f64)> {
    if payload.first() != Some(&vesc::cmd::GET_VALUES) || payload.len() < 29 {
        return None;
    }
    let i32_at =
        |i: usize| i32::from_be_bytes([payload[i], payload[i + 1], payload[i + 2], payload[i + 3]]);
    let v_in = f64::from(i16::from_be_bytes([payload[27], payload[28]])) / 10.0;
    let current_in = f64::from(i32_at(9)) / 100.0;
    Some((v_in, current_in))
}

async fn vesc_session(
    mut port: SerialStream,
    cfg: &VescSettings,
    commands: &mut watch::Receiver<Option<[f64; 4]>>,
    battery: &Latest<BatterySample>,
    health: &Health,
    clock: Clock,
) -> Result<(), String> {
    let mut decoder = vesc::Decoder::default();
    let mut buf = BytesMut::with_capacity(512);
    let mut answered = false;
    'probe: for _ in 0..5 {
        send(&mut port, &vesc::frame(&[vesc::cmd::FW_VERSION])).await?;
        let deadline = tokio::time::Instant::now() + Duration::from_millis(200);
        while tokio::time::Instant::now() < deadline {
            fill(&mut port, &mut buf, Duration::from_millis(50)).await?;
            while let Some(p) = decoder.decode(&mut buf).map_err(|e| e.to_string())? {
                if p.first() == Some(&vesc::cmd::FW_VERSION) {
                    answered = true;
                    break 'probe;
                }
            }
        }
    }
    if !answered {
        return Err("no answer to FW_VERSION".into());
    }
    health.set_ready();
    let mut poll = tokio::time::interval(Duration::from_millis(100));
    let mut misses = 0u32;
    loop {
        tokio::select! {
            changed = commands.changed() => {
                if changed.is_err() {
                    return Ok(());
                }
                let m = *commands.borrow_and_update();
                send(&mut port, &vesc_targets(cfg, m)).await?;
            }
            _ = poll.tick() => {
                send(&mut port, &vesc::frame(&[vesc::cmd::GET_VALUES])).await?;
                let deadline = tokio::time::Instant::now() + Duration::from_millis(50);
                let mut got = false;
                while !got && tokio::time::Instant::now() < deadline {
                    let left = deadline.saturating_duration_since(tokio::time::Instant::now());
                    fill(&mut port, &mut buf, left).await?;
                    while let Some(p) = decoder.decode(&mut buf).map_err(|e| e.to_string())? {
                        if let Some((v, a)) = vesc_values(&p) {
                            got = true;
                            health.frame();
                            put(battery, BatterySample { t: clock.now(), voltage: v, current: a });
                        }
                    }
                }
                if got {
                    misses = 0;
                } else {
                    health.timeout();
                    misses += 1;
                    if misses >= 10 {
                        return Err("no telemetry for 1 s".into());
                    }
                }
                health.corrupt(decoder.crc_errors);
                decoder.crc_errors = 0;
            }
        }
    }
}

// ---- u-blox -----------------------------------------------------------------------------------

fn gnss_sample(p: &ubx::NavPvt, t: Timestamp) -> GnssSample {
    let fix = match (p.fix_ok(), p.fix_type, p.flags >> 6) {
        (false, _, _) => FixType::None,
        (true, _, 2) => FixType::RtkFixed,
        (true, _, 1) => FixType::RtkFloat,
        (true, 2, _) => FixType::Fix2d,
        (true, _, _) => FixType::Fix3d,
    };
    let mm = |x: i32| f64::from(x) * 1e-3;
    GnssSample {
        t,
        position: GeoPoint {
            lat_deg: f64::from(p.lat) * 1e-7,
            lon_deg: f64::from(p.lon) * 1e-7,
            alt_m: mm(p.hmsl_mm),
        },
        velocity_ned: Vector3::new(
            mm(p.vel_ned_mm_s[0]),
            mm(p.vel_ned_mm_s[1]),
            mm(p.vel_ned_mm_s[2]),
        ),
        h_acc: f64::from(p.h_acc_mm) * 1e-3,
        v_acc: f64::from(p.v_acc_mm) * 1e-3,
        s_acc: f64::from(p.s_acc_mm_s) * 1e-3,
        fix,
        satellites: p.num_sv,
    }
}

async fn ubx_session(
    mut port: SerialStream,
    cfg: &UbxSettings,
    out: &Latest<GnssSample>,
    health: &Health,
    clock: Clock,
) -> Result<(), String> {
    let period = (1000.0 / cfg.rate_hz).round().clamp(40.0, 10_000.0) as u16;
    let mut decoder = ubx::Decoder::default();
    let mut buf = BytesMut::with_capacity(2048);
    let mut acked = false;
    'probe: for _ in 0..5 {
        send(&mut port, &ubx::cfg_msg(ubx::NAV_PVT, 1)).await?;
        send(&mut port, &ubx::cfg_rate(period)).await?;
        let deadline = tokio::time::Instant::now() + Duration::from_millis(300);
        while tokio::time::Instant::now() < deadline {
            fill(&mut port, &mut buf, Duration::from_millis(50)).await?;
            while let Some(f) = decoder.decode(&mut buf).map_err(|e| e.to_string())? {
                if (f.class, f.id) == ubx::ACK_ACK && f.payload.first() == Some(&ubx::CFG_MSG.0) {
                    acked = true;
                    break 'probe;
                }
            }
        }
    }
    if !acked {
        // A receiver that does not answer UBX may still talk NMEA: the fallback.
        return nmea_session(port, out, health, clock)
            .await
            .map_err(|e| format!("no ACK to CFG-MSG NAV-PVT, and no NMEA either ({e})"));
    }
    health.set_ready();
    let mut silent = Duration::ZERO;
    let mut corrupt_seen = 0;
    loop {
        if fill(&mut port, &mut buf, Duration::from_millis(100)).await? {
            silent = Duration::ZERO;
        } else {
            silent += Duration::from_millis(100);
            if silent >= Duration::from_secs(3) {
                health.timeout();
                return Err("no data for 3 s".into());
            }
            continue;
        }
        while let Some(f) = decoder.decode(&mut buf).map_err(|e| e.to_string())? {
            if (f.class, f.id) == ubx::NAV_PVT
                && let Some(p) = ubx::NavPvt::parse(&f.payload)
            {
                health.frame();
                put(out, gnss_sample(&p, clock.now()));
            }
        }
        let c = decoder.stats.checksum_errors;
        health.corrupt(c - corrupt_seen);
        corrupt_seen = c;
    }
}

/// NMEA 0183: GGA for the fix, RMC for the velocity over ground (no vertical velocity).
async fn nmea_session(
    mut port: SerialStream,
    out: &Latest<GnssSample>,
    health: &Health,
    clock: Clock,
) -> Result<(), String> {
    let mut decoder = nmea::Decoder::default();
    let mut buf = BytesMut::with_capacity(1024);
    let mut velocity = Vector3::zeros();
    let mut silent = Duration::ZERO;
    let mut bad_seen = 0;
    loop {
        if fill(&mut port, &mut buf, Duration::from_millis(100)).await? {
            silent = Duration::ZERO;
        } else {
            silent += Duration::from_millis(100);
            if silent >= Duration::from_secs(3) {
                health.timeout();
                return Err("no NMEA sentence for 3 s".into());
            }
            continue;
        }
        while let Some(s) = decoder.decode(&mut buf).map_err(|e| e.to_string())? {
            match s {
                nmea::Sentence::Rmc(r) if r.valid => {
                    let c = r.course.unwrap_or(0.0).to_radians();
                    velocity = Vector3::new(r.speed * c.cos(), r.speed * c.sin(), 0.0);
                }
                nmea::Sentence::Gga(g) => {
                    if !health.is_ready() {
                        health.set_ready();
                        health.error("the receiver talks NMEA only: GGA/RMC fallback");
                    }
                    health.frame();
                    let h_acc = if g.hdop.is_finite() {
                        2.0 * g.hdop
                    } else {
                        5.0
                    };
                    put(
                        out,
                        GnssSample {
                            t: clock.now(),
                            position: GeoPoint {
                                lat_deg: g.lat,
                                lon_deg: g.lon,
                                alt_m: g.alt_msl,
                            },
                            velocity_ned: velocity,
                            h_acc,
                            v_acc: 2.0 * h_acc,
                            s_acc: 0.5,
                            fix: match g.quality {
                                0 => FixType::None,
                                4 => FixType::RtkFixed,
                                5 => FixType::RtkFloat,
                                _ => FixType::Fix3d,
                            },
                            satellites: g.satellites,
                        },
                    );
                }
                _ => {}
            }
        }
        health.corrupt(decoder.bad - bad_seen);
        bad_seen = decoder.bad;
    }
}

/// Sets a u-blox receiver found at `initial` baud to `baud` (CFG-PRT), then lets it switch.
async fn ubx_set_baud(path: &str, initial: u32, baud: u32) -> Result<(), String> {
    let mut port = open_port(path, initial).await?;
    send(&mut port, &ubx::cfg_prt_uart(baud)).await?;
    tokio::time::sleep(Duration::from_millis(100)).await;
    Ok(())
}

// ---- CRSF -------------------------------------------------------------------------------------

async fn sbus_session(
    mut port: SerialStream,
    out: &Latest<RcInput>,
    health: &Health,
    clock: Clock,
) -> Result<(), String> {
    health.set_ready();
    let mut decoder = sbus::Decoder::default();
    let mut buf = BytesMut::with_capacity(256);
    loop {
        if !fill(&mut port, &mut buf, Duration::from_millis(500)).await? {
            continue;
        }
        while let Some(f) = decoder.decode(&mut buf).map_err(|e| e.to_string())? {
            health.frame();
            put(
                out,
                RcInput {
                    t: clock.now(),
                    channels: f.channels,
                    count: 16,
                    link_quality: if f.frame_lost { 0 } else { 100 },
                    failsafe: f.failsafe,
                },
            );
        }
    }
}

async fn crsf_session(
    mut port: SerialStream,
    out: &Latest<RcInput>,
    health: &Health,
    clock: Clock,
) -> Result<(), String> {
    health.set_ready(); // a receiver only talks while the transmitter is on
    let mut decoder = crsf::Decoder::default();
    let mut buf = BytesMut::with_capacity(512);
    let mut lq = 0u8;
    let mut lq_seen = false;
    let mut corrupt_seen = 0;
    loop {
        if !fill(&mut port, &mut buf, Duration::from_millis(500)).await? {
            continue; // silence: the flight core's RC-loss timer acts on the missing frames
        }
        while let Some(f) = decoder.decode(&mut buf).map_err(|e| e.to_string())? {
            match f {
                crsf::Frame::Link(l) => {
                    lq = l.uplink_link_quality;
                    lq_seen = true;
                }
                crsf::Frame::Channels(ch) => {
                    health.frame();
                    put(
                        out,
                        RcInput {
                            t: clock.now(),
                            channels: ch,
                            count: 16,
                            link_quality: lq,
                            // ExpressLRS reports a link quality of 0 while the link is lost.
                            failsafe: lq_seen && lq == 0,
                        },
                    );
                }
                crsf::Frame::Other(_) => {}
            }
        }
        let c = decoder.stats.crc_errors;
        health.corrupt(c - corrupt_seen);
        corrupt_seen = c;
    }
}

// ---- the device trait objects -----------------------------------------------------------------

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
