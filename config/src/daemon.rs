//! The daemon's configuration (`t3d --config FILE`): links, HAL backend, identity, home, the
//! vehicle and the parameters at start, over the embedded default `default_daemon.toml`.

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
}

/// HAL settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HalSettings {
    /// Which backend.
    pub backend: Backend,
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
            },
            links: Vec::new(),
            vehicle: Vehicle::default(),
            params: BTreeMap::new(),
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
        if raw.links.is_empty() {
            return Err(key_error("links".into(), "at least one link".into()));
        }
        let mut links = Vec::with_capacity(raw.links.len());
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
        })
    }
}
