//! The daemon's configuration (`t3d --config FILE`): links, HAL backend, identity, home, the
//! vehicle and the parameters at start, over the embedded default `default_daemon.toml`.
//!
//! Longer than the ~600 lines a file should be, for a reason: it is the one schema of the
//! configuration file (every section and key, with its doc and its validation next to it), so a
//! key's type, default and check are read in one place; splitting it by section would scatter
//! the cross-section checks.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::Path;

use serde::Deserialize;

use crate::error::ConfigError;
use crate::overlay::overlay;
use crate::vehicle::{Vehicle, strip_context};

/// The embedded default, as TOML. Every key is documented in it.
pub const DEFAULT_DAEMON_TOML: &str = include_str!("default_daemon.toml");

/// How the daemon presents itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Identity {
    /// MAV_AUTOPILOT_PX4.
    Px4,
    /// MAV_AUTOPILOT_GENERIC.
    Generic,
}

/// A link's default stream rates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LinkMode {
    /// A ground station (PX4 "normal").
    Gcs,
    /// A companion or API (PX4 "onboard").
    Onboard,
}

/// A link as written: its `type` says which other keys it needs (a plain struct, so that an
/// error names the exact key).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLink {
    #[serde(rename = "type")]
    kind: LinkType,
    #[serde(default)]
    bind: Option<SocketAddr>,
    #[serde(default)]
    peer: Option<SocketAddr>,
    #[serde(default)]
    port: Option<String>,
    #[serde(default)]
    baud: Option<u32>,
    mode: LinkMode,
    #[serde(default)]
    signing: Option<SigningMode>,
    #[serde(default)]
    secure: bool,
}

/// MAVLink 2 signing on a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SigningMode {
    /// Neither signs nor checks.
    #[default]
    Off,
    /// Signs what it sends, checks signed frames, accepts unsigned ones.
    Sign,
    /// Signs what it sends, accepts only rightly signed MAVLink 2 frames (and an allow-list of
    /// HEARTBEAT and RADIO_STATUS unsigned).
    Require,
}

/// A link's security: its signing mode, and whether it may provision the key (SETUP_SIGNING).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkSecurity {
    /// Signing on this link.
    pub signing: SigningMode,
    /// A link trusted to provision the key (a USB cable, not a radio).
    pub secure: bool,
}

/// `[mavlink.signing]`.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSigning {
    #[serde(default)]
    key_file: Option<String>,
    #[serde(default)]
    require: bool,
}

/// `[mavlink]`.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMavlink {
    #[serde(default)]
    signing: Option<RawSigning>,
}

/// Signing as configured: the key file (32 bytes, or 64 hex digits; mode 0600) — `None`: the
/// state directory's `signing.key` — and whether links require it by default.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SigningSettings {
    /// Where the key is (it may not exist yet: SETUP_SIGNING over a secure link writes it).
    pub key_file: Option<std::path::PathBuf>,
    /// Every link requires signing unless it says otherwise (else: signs, accepts unsigned).
    pub require: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum LinkType {
    Udp,
    Tcp,
    Serial,
}

/// One MAVLink link.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkSettings {
    /// UDP: binds `bind`, sends to `peer` before anyone has spoken, answers everyone.
    Udp {
        /// Local address.
        bind: SocketAddr,
        /// First peer.
        peer: Option<SocketAddr>,
        /// Default rates.
        mode: LinkMode,
    },
    /// A TCP server: each connection is a peer.
    Tcp {
        /// Local address.
        bind: SocketAddr,
        /// Default rates.
        mode: LinkMode,
    },
    /// A serial port (a telemetry radio, a companion's UART).
    Serial {
        /// Device path.
        port: String,
        /// Baud rate.
        baud: u32,
        /// Default rates.
        mode: LinkMode,
    },
}

/// Where the simulated vehicle starts.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Home {
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Altitude above mean sea level, m.
    pub alt_m: f64,
}

/// The HAL backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// The in-process simulator.
    Sim,
    /// Real devices on serial ports (`[hal.serial]`).
    Serial,
}

/// HAL settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HalSettings {
    /// Which backend.
    pub backend: Backend,
    /// The devices of the serial backend.
    #[serde(default)]
    pub serial: Option<SerialSettings>,
}

/// The devices of the serial backend: one port per device. Only the TGP IMU is required (it paces
/// the ticks); a device left out is absent.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SerialSettings {
    /// The TGP's VectorNav VN-100.
    pub imu_tgp: VnSettings,
    /// The fuselage's VN-100 (with magnetometer and pressure).
    pub imu_fp: Option<VnSettings>,
    /// The DYNAMIXEL bus of the two linkage servos.
    pub servos: Option<DxlSettings>,
    /// The Pololu Maestro driving the four ESCs (and reading the battery voltage).
    pub motors: Option<MaestroSettings>,
    /// Or four VESCs: one on the UART, the others reached through it over CAN.
    pub vesc: Option<VescSettings>,
    /// The u-blox GNSS receiver.
    pub gnss: Option<UbxSettings>,
    /// The CRSF (ExpressLRS) receiver.
    pub rc: Option<CrsfSettings>,
    /// Primary IMU samples per flight-core tick.
    #[serde(default = "two")]
    pub imu_samples_per_tick: u32,
    /// How long start-up waits for every device to answer its probe, ms.
    #[serde(default = "probe_ms")]
    pub probe_timeout_ms: u64,
}

fn two() -> u32 {
    2
}
fn probe_ms() -> u64 {
    3000
}

/// A VectorNav VN-100 on a UART.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VnSettings {
    /// Port path (`/dev/ttyUSB1`, `/dev/serial/by-id/...`).
    pub port: String,
    /// Baud rate (921600 carries 800 Hz).
    #[serde(default = "vn_baud")]
    pub baud: u32,
    /// Output rate divisor of the sensor's IMU rate (VN-100: 800 Hz / divisor).
    #[serde(default = "one")]
    pub divisor: u16,
    /// The sensor's mounting: roll, pitch, yaw of its axes in the part's body frame, degrees.
    #[serde(default)]
    pub orientation_deg: [f64; 3],
    /// Also stream the magnetometer and pressure (the fuselage unit).
    #[serde(default)]
    pub mag_pressure: bool,
}

fn vn_baud() -> u32 {
    921_600
}
fn one() -> u16 {
    1
}

/// How the linkage servos are driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DxlMode {
    /// Current (torque) control: the flight core's torque mode.
    Current,
    /// Position control.
    Position,
}

/// Which servos are on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ServoProtocol {
    /// ROBOTIS DYNAMIXEL X series, Protocol 2.0.
    #[default]
    Dynamixel,
    /// Feetech STS (STS3215), position control only.
    Feetech,
}

/// The servo bus: DYNAMIXEL X series (Protocol 2.0) by default, or Feetech STS.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DxlSettings {
    /// Port path (a U2D2: `/dev/ttyUSB0`).
    pub port: String,
    /// The servos' protocol.
    #[serde(default)]
    pub protocol: ServoProtocol,
    /// Baud rate the servos are set to.
    #[serde(default = "dxl_baud")]
    pub baud: u32,
    /// Ids of the roll and the pitch servo.
    #[serde(default = "dxl_ids")]
    pub ids: [u8; 2],
    /// Control mode while armed (disarmed, the servos hold the joint's centre by position).
    #[serde(default = "dxl_mode")]
    pub mode: DxlMode,
    /// The servos' bus watchdog, ms (multiple of 20; 0 off): they stop when commands stop.
    #[serde(default = "dxl_watchdog")]
    pub watchdog_ms: u32,
    /// Shaft torque per Goal Current unit, N·m (XM430-W350: 2.69 mA × 1.78 N·m/A).
    #[serde(default = "dxl_torque")]
    pub torque_per_unit: f64,
    /// How long a Sync Read reply may take, ms.
    #[serde(default = "dxl_reply")]
    pub reply_timeout_ms: u64,
}

fn dxl_baud() -> u32 {
    1_000_000
}
fn dxl_ids() -> [u8; 2] {
    [1, 2]
}
fn dxl_mode() -> DxlMode {
    DxlMode::Current
}
fn dxl_watchdog() -> u32 {
    100
}
fn dxl_torque() -> f64 {
    0.00479
}
fn dxl_reply() -> u64 {
    5
}

/// A Pololu Mini Maestro driving four PWM ESCs.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaestroSettings {
    /// Port path (the Command Port, `/dev/ttyACM0`).
    pub port: String,
    /// Baud rate (ignored on USB; the TTL port's rate).
    #[serde(default = "maestro_baud")]
    pub baud: u32,
    /// Channels of rotors 1–4.
    #[serde(default = "maestro_channels")]
    pub channels: [u8; 4],
    /// ESC calibration: the pulse for no thrust and for full thrust, µs.
    #[serde(default = "esc_min")]
    pub min_us: f64,
    /// See `min_us`.
    #[serde(default = "esc_max")]
    pub max_us: f64,
    /// The pulse while disarmed, µs (the ESCs' "armed, stopped"; 0 sends no pulses).
    #[serde(default = "esc_min")]
    pub disarmed_us: f64,
    /// The analog channel with the battery divider, if any.
    pub battery_channel: Option<u8>,
    /// Volts of battery per count of that channel (0–1023 ↔ 0–5 V, times the divider).
    #[serde(default = "volts_per_count")]
    pub battery_volts_per_count: f64,
}

fn maestro_baud() -> u32 {
    115_200
}
fn maestro_channels() -> [u8; 4] {
    [0, 1, 2, 3]
}
fn esc_min() -> f64 {
    1000.0
}
fn esc_max() -> f64 {
    2000.0
}
fn volts_per_count() -> f64 {
    5.0 / 1023.0 * 11.0
}

/// Four VESC motor controllers, the ESC alternative: closed-loop RPM and telemetry.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VescSettings {
    /// Port path of the VESC on the UART.
    pub port: String,
    /// Baud rate (the VESC app's UART setting).
    #[serde(default = "vesc_baud")]
    pub baud: u32,
    /// Which rotor (0–3) the VESC on the UART drives; the others are reached over CAN.
    #[serde(default)]
    pub local: usize,
    /// CAN ids of the four rotors' VESCs (the local one's is not used).
    #[serde(default = "vesc_can")]
    pub can_ids: [u8; 4],
    /// Electrical RPM at full thrust (thrust goes with the square of the speed).
    #[serde(default = "vesc_erpm")]
    pub max_erpm: f64,
}

fn vesc_baud() -> u32 {
    115_200
}
fn vesc_can() -> [u8; 4] {
    [1, 2, 3, 4]
}
fn vesc_erpm() -> f64 {
    40_000.0
}

/// A u-blox receiver.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UbxSettings {
    /// Port path.
    pub port: String,
    /// Baud rate to run at.
    #[serde(default = "ubx_baud")]
    pub baud: u32,
    /// The receiver's baud rate at power-up, if it differs (9600 on an M8): the driver sets
    /// `baud` through CFG-PRT at start-up.
    pub initial_baud: Option<u32>,
    /// Navigation rate, Hz.
    #[serde(default = "ubx_rate")]
    pub rate_hz: f64,
}

fn ubx_baud() -> u32 {
    115_200
}
fn ubx_rate() -> f64 {
    10.0
}

/// The RC receiver's protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RcProtocol {
    /// CRSF (ExpressLRS, Crossfire): 420000 baud 8N1, CRC-8, link statistics.
    #[default]
    Crsf,
    /// SBUS: 100000 baud 8E2, inverted (a hardware inverter), no CRC.
    Sbus,
}

/// An RC receiver: CRSF (ExpressLRS) by default, or SBUS.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrsfSettings {
    /// Port path.
    pub port: String,
    /// Baud rate (default: 420000 for CRSF, 100000 for SBUS).
    pub baud: Option<u32>,
    /// The protocol.
    #[serde(default)]
    pub protocol: RcProtocol,
    /// Fly from the sticks in the stick modes (Manual, Stabilized, Altitude, Position), as from
    /// MANUAL_CONTROL; `false` only watches the receiver for its loss.
    #[serde(default = "default_true")]
    pub sticks: bool,
    /// The channels (1-based) of roll, pitch, throttle and yaw: AETR (1, 2, 3, 4) by default.
    #[serde(default = "aetr")]
    pub channel_map: [u8; 4],
    /// Reverse roll, pitch, throttle, yaw (a channel whose high end is left, back, low, left).
    #[serde(default)]
    pub reversed: [bool; 4],
}

fn default_true() -> bool {
    true
}

fn aetr() -> [u8; 4] {
    [1, 2, 3, 4]
}

impl CrsfSettings {
    /// The baud rate: as configured, else the protocol's.
    pub fn baud(&self) -> u32 {
        self.baud.unwrap_or(match self.protocol {
            RcProtocol::Crsf => 420_000,
            RcProtocol::Sbus => 100_000,
        })
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    speed: f64,
    seed: u64,
    identity: Identity,
    system_id: u8,
    home: Home,
    hal: HalSettings,
    links: Vec<RawLink>,
    #[serde(default)]
    params: BTreeMap<String, f64>,
    #[serde(default)]
    state_dir: Option<String>,
    #[serde(default)]
    log_dir: Option<String>,
    #[serde(default)]
    log_mode: LogMode,
    #[serde(default = "log_max_mb")]
    log_max_mb: f64,
    #[serde(default)]
    tlog: bool,
    #[serde(default)]
    mavlink: Option<RawMavlink>,
    #[serde(default)]
    realtime: bool,
}

/// The logs' total size limit when the configuration gives none, MB.
pub const DEFAULT_LOG_MAX_MB: f64 = 2048.0;

fn log_max_mb() -> f64 {
    DEFAULT_LOG_MAX_MB
}

/// When the daemon writes a flight log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogMode {
    /// From arming to disarming.
    #[default]
    OnArm,
    /// From start to stop.
    Always,
    /// Never.
    Off,
}

/// The daemon's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct DaemonSettings {
    /// Simulator speed factor.
    pub speed: f64,
    /// Simulator noise seed.
    pub seed: u64,
    /// How it presents itself.
    pub identity: Identity,
    /// MAVLink system id.
    pub system_id: u8,
    /// Where the simulated vehicle starts.
    pub home: Home,
    /// The HAL.
    pub hal: HalSettings,
    /// The links.
    pub links: Vec<LinkSettings>,
    /// The vehicle (the default overlaid with `[vehicle]`).
    pub vehicle: Vehicle,
    /// Parameters at start, by name (checked against the table by the daemon).
    pub params: BTreeMap<String, f64>,
    /// Where state persists (parameters), if anywhere.
    pub state_dir: Option<std::path::PathBuf>,
    /// Where flight logs go (default: `log/` in the state directory; none without either).
    pub log_dir: Option<std::path::PathBuf>,
    /// When a log is written.
    pub log_mode: LogMode,
    /// Largest total size of the logs, MB (the oldest are removed).
    pub log_max_mb: f64,
    /// Also write a MAVLink telemetry log (`.tlog`) of every link into the log directory.
    pub tlog: bool,
    /// MAVLink 2 signing (`[mavlink.signing]`), if configured.
    pub signing: Option<SigningSettings>,
    /// Each link's security, in the order of `links`.
    pub link_security: Vec<LinkSecurity>,
    /// The flight thread at real-time priority on the simulator backend too (the serial backend
    /// always asks for it).
    pub realtime: bool,
}

impl DaemonSettings {
    /// Where logs go, when, and the size limit in bytes — `None` when there is no log directory.
    pub fn log_settings(&self) -> Option<(std::path::PathBuf, LogMode, u64)> {
        let dir = self
            .log_dir
            .clone()
            .or_else(|| self.state_dir.as_ref().map(|d| d.join("log")))?;
        Some((dir, self.log_mode, (self.log_max_mb * 1e6) as u64))
    }
}

impl Default for DaemonSettings {
    fn default() -> Self {
        // The embedded default is checked by a test; should it ever fail, fall back to built-ins.
        Self::from_toml_str("", "default_daemon.toml").unwrap_or_else(|_| Self {
            speed: 1.0,
            seed: 1,
            identity: Identity::Px4,
            system_id: 1,
            home: Home {
                lat_deg: 47.397742,
                lon_deg: 8.545594,
                alt_m: 488.0,
            },
            hal: HalSettings {
                backend: Backend::Sim,
                serial: None,
            },
            links: Vec::new(),
            vehicle: Vehicle::default(),
            params: BTreeMap::new(),
            state_dir: None,
            log_dir: None,
            log_mode: LogMode::OnArm,
            log_max_mb: DEFAULT_LOG_MAX_MB,
            tlog: false,
            signing: None,
            link_security: Vec::new(),
            realtime: false,
        })
    }
}

impl DaemonSettings {
    /// Loads a file over the default.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        Self::from_toml_str(&crate::error::read_file(path)?, path)
    }

    /// Parses TOML text over the default; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let origin = origin.as_ref();
        let mut user: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Syntax {
            file: origin.to_owned(),
            message: e.to_string().trim_end().to_owned(),
        })?;
        let key_error = |key: String, reason: String| ConfigError::Key {
            file: origin.to_owned(),
            key,
            reason,
        };
        let vehicle = match user.remove("vehicle") {
            None => Vehicle::default(),
            Some(toml::Value::Table(t)) => Vehicle::from_user_table(t, origin, "vehicle.")?,
            Some(_) => return Err(key_error("vehicle".into(), "expected a table".into())),
        };
        #[allow(clippy::expect_used)]
        let mut table: toml::Table =
            toml::from_str(DEFAULT_DAEMON_TOML).expect("the embedded default is valid TOML");
        overlay(&mut table, user);
        let raw: Raw =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let key = e.path().to_string();
                key_error(
                    if key == "." { String::new() } else { key },
                    strip_context(&e.into_inner().to_string()),
                )
            })?;
        if !(raw.speed.is_finite() && raw.speed > 0.0 && raw.speed <= 1000.0) {
            return Err(key_error("speed".into(), "must be in (0, 1000]".into()));
        }
        if raw.system_id == 0 || raw.system_id == 255 {
            return Err(key_error("system_id".into(), "must be 1..=254".into()));
        }
        let h = raw.home;
        if !(h.lat_deg.abs() <= 89.0 && h.lon_deg.abs() <= 180.0 && h.alt_m.abs() < 10_000.0) {
            return Err(key_error(
                "home".into(),
                "latitude within ±89°, longitude within ±180°, altitude within ±10 km".into(),
            ));
        }
        if raw.hal.backend == Backend::Serial {
            let Some(serial) = &raw.hal.serial else {
                return Err(key_error(
                    "hal.serial".into(),
                    "the serial backend needs its devices ([hal.serial.imu_tgp] at least)".into(),
                ));
            };
            serial
                .validate()
                .map_err(|(k, r)| key_error(format!("hal.serial.{k}"), r))?;
        }
        if !(raw.log_max_mb.is_finite() && raw.log_max_mb > 0.0) {
            return Err(key_error(
                "log_max_mb".into(),
                "must be a positive size".into(),
            ));
        }
        if raw.links.is_empty() {
            return Err(key_error("links".into(), "at least one link".into()));
        }
        let mut links = Vec::with_capacity(raw.links.len());
        let mut link_security = Vec::with_capacity(raw.links.len());
        for (i, l) in raw.links.into_iter().enumerate() {
            let missing = |k: &str| {
                key_error(
                    format!("links[{i}].{k}"),
                    format!("needed by a {:?} link", l.kind).to_lowercase(),
                )
            };
            let extra = |k: &str| {
                key_error(
                    format!("links[{i}].{k}"),
                    format!("not a key of a {:?} link", l.kind).to_lowercase(),
                )
            };
            let signing_default = match raw.mavlink.as_ref().and_then(|m| m.signing.as_ref()) {
                Some(s) if s.require => SigningMode::Require,
                Some(_) => SigningMode::Sign,
                None => SigningMode::Off,
            };
            if l.signing.is_some_and(|m| m != SigningMode::Off)
                && raw
                    .mavlink
                    .as_ref()
                    .and_then(|m| m.signing.as_ref())
                    .is_none()
            {
                return Err(key_error(
                    format!("links[{i}].signing"),
                    "signing needs a [mavlink.signing] table (key_file, require)".into(),
                ));
            }
            link_security.push(LinkSecurity {
                signing: l.signing.unwrap_or(signing_default),
                secure: l.secure,
            });
            links.push(match l.kind {
                LinkType::Udp => {
                    if l.port.is_some() {
                        return Err(extra("port"));
                    }
                    if l.baud.is_some() {
                        return Err(extra("baud"));
                    }
                    LinkSettings::Udp {
                        bind: l.bind.ok_or_else(|| missing("bind"))?,
                        peer: l.peer,
                        mode: l.mode,
                    }
                }
                LinkType::Tcp => {
                    if l.peer.is_some() {
                        return Err(extra("peer"));
                    }
                    if l.port.is_some() || l.baud.is_some() {
                        return Err(extra(if l.port.is_some() { "port" } else { "baud" }));
                    }
                    LinkSettings::Tcp {
                        bind: l.bind.ok_or_else(|| missing("bind"))?,
                        mode: l.mode,
                    }
                }
                LinkType::Serial => {
                    if l.bind.is_some() || l.peer.is_some() {
                        return Err(extra(if l.bind.is_some() { "bind" } else { "peer" }));
                    }
                    let port = l.port.clone().ok_or_else(|| missing("port"))?;
                    if port.is_empty() {
                        return Err(key_error(format!("links[{i}].port"), "empty".into()));
                    }
                    let baud = l.baud.ok_or_else(|| missing("baud"))?;
                    if baud == 0 {
                        return Err(key_error(
                            format!("links[{i}].baud"),
                            "must be positive".into(),
                        ));
                    }
                    LinkSettings::Serial {
                        port,
                        baud,
                        mode: l.mode,
                    }
                }
            });
        }
        Ok(Self {
            speed: raw.speed,
            seed: raw.seed,
            identity: raw.identity,
            system_id: raw.system_id,
            home: raw.home,
            hal: raw.hal,
            links,
            vehicle,
            params: raw.params,
            state_dir: raw
                .state_dir
                .filter(|d| !d.is_empty())
                .map(std::path::PathBuf::from),
            log_dir: raw
                .log_dir
                .filter(|d| !d.is_empty())
                .map(std::path::PathBuf::from),
            log_mode: raw.log_mode,
            log_max_mb: raw.log_max_mb,
            tlog: raw.tlog,
            signing: raw
                .mavlink
                .and_then(|m| m.signing)
                .map(|s| SigningSettings {
                    key_file: s
                        .key_file
                        .filter(|k| !k.is_empty())
                        .map(std::path::PathBuf::from),
                    require: s.require,
                }),
            link_security,
            realtime: raw.realtime,
        })
    }
}

impl SerialSettings {
    /// Whether the servos take positions only (the flight core then commands angles, not
    /// torques).
    pub fn servos_position_only(&self) -> bool {
        self.servos
            .as_ref()
            .is_some_and(|s| s.mode == DxlMode::Position || s.protocol == ServoProtocol::Feetech)
    }

    /// Checks the values serde cannot: `Err((key under hal.serial, reason))`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let port = |k: &str, p: &str| {
            if p.is_empty() {
                Err((format!("{k}.port"), "empty".to_string()))
            } else {
                Ok(())
            }
        };
        let baud = |k: &str, b: u32| {
            if b == 0 {
                Err((format!("{k}.baud"), "must be positive".to_string()))
            } else {
                Ok(())
            }
        };
        if self.imu_samples_per_tick == 0 {
            return Err(("imu_samples_per_tick".into(), "at least 1".into()));
        }
        for (k, v) in [
            ("imu_tgp", Some(&self.imu_tgp)),
            ("imu_fp", self.imu_fp.as_ref()),
        ] {
            if let Some(v) = v {
                port(k, &v.port)?;
                baud(k, v.baud)?;
                if v.divisor == 0 {
                    return Err((format!("{k}.divisor"), "at least 1".into()));
                }
                if !v.orientation_deg.iter().all(|a| a.is_finite()) {
                    return Err((format!("{k}.orientation_deg"), "not a number".into()));
                }
            }
        }
        if let Some(s) = &self.servos {
            port("servos", &s.port)?;
            baud("servos", s.baud)?;
            if s.ids[0] == s.ids[1] || s.ids.iter().any(|&i| i > 252) {
                return Err(("servos.ids".into(), "two different ids in 0..=252".into()));
            }
            if s.watchdog_ms % 20 != 0 || s.watchdog_ms > 127 * 20 {
                return Err((
                    "servos.watchdog_ms".into(),
                    "a multiple of 20 up to 2540 (0: off)".into(),
                ));
            }
            if !(s.torque_per_unit.is_finite() && s.torque_per_unit > 0.0) {
                return Err(("servos.torque_per_unit".into(), "must be positive".into()));
            }
            if s.protocol == ServoProtocol::Feetech && s.mode == DxlMode::Current {
                return Err((
                    "servos.mode".into(),
                    "Feetech STS servos take positions only: mode = \"position\"".into(),
                ));
            }
        }
        if let Some(m) = &self.motors {
            port("motors", &m.port)?;
            baud("motors", m.baud)?;
            let us_ok = |x: f64| x.is_finite() && (0.0..=3000.0).contains(&x);
            if !(us_ok(m.min_us) && us_ok(m.max_us) && m.min_us < m.max_us) {
                return Err((
                    "motors.min_us".into(),
                    "min_us < max_us, both within 0..=3000".into(),
                ));
            }
            if !us_ok(m.disarmed_us) {
                return Err(("motors.disarmed_us".into(), "within 0..=3000".into()));
            }
            if m.channels.iter().any(|&c| c > 23) {
                return Err(("motors.channels".into(), "channels 0..=23".into()));
            }
        }
        if let Some(v) = &self.vesc {
            port("vesc", &v.port)?;
            baud("vesc", v.baud)?;
            if self.motors.is_some() {
                return Err((
                    "vesc".into(),
                    "either [hal.serial.motors] or [hal.serial.vesc]".into(),
                ));
            }
            if v.local > 3 {
                return Err(("vesc.local".into(), "a rotor 0..=3".into()));
            }
            if !(v.max_erpm.is_finite() && v.max_erpm > 0.0 && v.max_erpm <= 200_000.0) {
                return Err(("vesc.max_erpm".into(), "within (0, 200000]".into()));
            }
        }
        if let Some(g) = &self.gnss {
            port("gnss", &g.port)?;
            baud("gnss", g.baud)?;
            if !(g.rate_hz.is_finite() && g.rate_hz > 0.0 && g.rate_hz <= 25.0) {
                return Err(("gnss.rate_hz".into(), "within (0, 25]".into()));
            }
        }
        if let Some(r) = &self.rc {
            port("rc", &r.port)?;
            baud("rc", r.baud())?;
            if r.channel_map.iter().any(|&c| !(1..=16).contains(&c)) {
                return Err(("rc.channel_map".into(), "channels 1..=16".into()));
            }
        }
        Ok(())
    }
}
