//! Starting the daemon: the flight thread on the simulator HAL (paced to the wall clock at a
//! speed factor) or on the serial backend's devices, and the MAVLink links on the tokio runtime.

use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use t3_config::DaemonSettings;
use t3_config::daemon::{Identity, LinkMode, LinkSettings};
use t3_hal::geo::GeoPoint;
use t3_hal::sim::{Pacing, SimHal, SimHalConfig};
use tokio_util::sync::CancellationToken;

use crate::link::{LinkKind, LinkSetup, SerialLinkConfig, UdpLinkConfig, serve};
use crate::params::{ParamStore, ParamValue};
use crate::runtime::{channels, initial_snapshot, run_flight};

/// What `t3d` runs.
#[derive(Debug, Clone)]
pub struct DaemonConfig {
    /// Simulated time per wall-clock second.
    pub speed: f64,
    /// Noise seed.
    pub seed: u64,
    /// UDP links.
    pub links: Vec<UdpLinkConfig>,
    /// TCP servers (each accepted connection is a peer).
    pub tcp_servers: Vec<SocketAddr>,
    /// Serial links.
    pub serial: Vec<SerialLinkConfig>,
    /// How it presents itself.
    pub identity: Identity,
    /// MAVLink system id.
    pub system_id: u8,
    /// Where the simulated vehicle starts.
    pub home: GeoPoint,
    /// The vehicle (the simulator's sensors are the scenario set: PX4-SITL IMUs, RTK GNSS).
    pub vehicle: t3_config::Vehicle,
    /// Parameters at start: index into the table and value.
    pub params: Vec<(usize, ParamValue)>,
    /// The devices of the serial backend; `None`: the simulator.
    pub serial_hal: Option<t3_config::daemon::SerialSettings>,
    /// Where the parameters persist (`None`: they do not).
    pub state_dir: Option<std::path::PathBuf>,
    /// Flight logs (`None`: none written).
    pub log: Option<crate::flight_log::LogConfig>,
    /// Write a MAVLink telemetry log (`.tlog`) of every link into the log directory.
    pub tlog: bool,
    /// MAVLink 2 signing, if configured.
    pub signing: Option<SigningConfig>,
    /// The flight thread at real-time priority (SCHED_FIFO 60) on the simulator backend too,
    /// as it always asks for on the serial backend.
    pub realtime: bool,
    /// The watchdog's limit: the flight thread publishing no tick for this long (wall clock;
    /// longer in proportion at a simulator speed below 1) is a stall, reported as a failure.
    pub watchdog_stall: std::time::Duration,
    /// Faults injected into the simulator backend at these flight times, s (drills; the serial
    /// backend ignores them).
    pub sim_faults: Vec<(f64, t3_hal::sim::SimFault)>,
}

/// The default [`DaemonConfig::watchdog_stall`]: 250 ticks at 500 Hz. A flight thread that has
/// not ticked for half a second is not flying the vehicle.
pub const WATCHDOG_STALL: std::time::Duration = std::time::Duration::from_millis(500);

impl Default for DaemonConfig {
    /// As PX4 SITL: a ground-station link sending to 14550, an API link sending to 14540, a TCP
    /// server on 5760 (the embedded default of `t3d --config`).
    fn default() -> Self {
        let settings = DaemonSettings::default();
        let mut cfg = Self {
            speed: 1.0,
            seed: 1,
            links: Vec::new(),
            tcp_servers: Vec::new(),
            serial: Vec::new(),
            identity: Identity::Px4,
            system_id: 1,
            home: GeoPoint {
                lat_deg: settings.home.lat_deg,
                lon_deg: settings.home.lon_deg,
                alt_m: settings.home.alt_m,
            },
            vehicle: t3_config::Vehicle::default(),
            params: Vec::new(),
            serial_hal: None,
            state_dir: None,
            log: None,
            tlog: false,
            signing: None,
            realtime: false,
            watchdog_stall: WATCHDOG_STALL,
            sim_faults: Vec::new(),
        };
        cfg.set_links(&settings.links);
        cfg
    }
}

fn kind(mode: LinkMode) -> LinkKind {
    match mode {
        LinkMode::Gcs => LinkKind::Gcs,
        LinkMode::Onboard => LinkKind::Onboard,
    }
}

/// Signing as the daemon runs it.
#[derive(Debug, Clone, PartialEq)]
pub struct SigningConfig {
    /// The key file (read at start if it exists; SETUP_SIGNING writes it). `None`: the state
    /// directory's `signing.key`.
    pub key_file: Option<std::path::PathBuf>,
    /// Each link's security, in the order the links are made: `links`, then `tcp_servers`,
    /// then `serial` (missing: signing off, not secure).
    pub security: Vec<t3_config::daemon::LinkSecurity>,
}

/// The signing key file's name in the state directory.
pub const SIGNING_KEY_FILE: &str = "signing.key";
/// The signing timestamp's file in the state directory.
pub const SIGNING_TIMESTAMP_FILE: &str = "signing.timestamp";

impl DaemonConfig {
    /// The links' security in the order they are made, from the settings' order.
    fn order_security(
        links: &[LinkSettings],
        security: &[t3_config::daemon::LinkSecurity],
    ) -> Vec<t3_config::daemon::LinkSecurity> {
        let of = |want: fn(&LinkSettings) -> bool| {
            links
                .iter()
                .zip(
                    security
                        .iter()
                        .copied()
                        .chain(std::iter::repeat(Default::default())),
                )
                .filter(|(l, _)| want(l))
                .map(|(_, s)| s)
                .collect::<Vec<_>>()
        };
        let mut out = of(|l| matches!(l, LinkSettings::Udp { .. }));
        out.extend(of(|l| matches!(l, LinkSettings::Tcp { .. })));
        out.extend(of(|l| matches!(l, LinkSettings::Serial { .. })));
        out
    }

    fn set_links(&mut self, links: &[LinkSettings]) {
        self.links.clear();
        self.tcp_servers.clear();
        self.serial.clear();
        for l in links {
            match l {
                LinkSettings::Udp { bind, peer, mode } => self.links.push(UdpLinkConfig {
                    bind: *bind,
                    peer: *peer,
                    kind: kind(*mode),
                }),
                LinkSettings::Tcp { bind, .. } => self.tcp_servers.push(*bind),
                LinkSettings::Serial { port, baud, mode } => self.serial.push(SerialLinkConfig {
                    port: port.clone(),
                    baud: *baud,
                    kind: kind(*mode),
                }),
            }
        }
    }

    /// The configuration of a settings file (`origin` names it in errors): parameters are checked
    /// against the table here.
    pub fn from_settings(s: &DaemonSettings, origin: &Path) -> anyhow::Result<Self> {
        let store = ParamStore::default();
        let mut params = Vec::new();
        for (name, value) in &s.params {
            let Some(i) = store.index_of(name) else {
                anyhow::bail!(
                    "{}: key `params.{name}`: no such parameter",
                    origin.display()
                );
            };
            let mut probe = store.clone();
            let is_int = store.get(i).is_some_and(|(_, v)| v.is_int());
            let raw = if is_int {
                if value.fract() != 0.0 {
                    anyhow::bail!(
                        "{}: key `params.{name}`: an integer parameter",
                        origin.display()
                    );
                }
                f32::from_bits(*value as i32 as u32)
            } else {
                *value as f32
            };
            match probe.set(name, raw, is_int) {
                Ok((_, v)) => params.push((i, v)),
                Err(_) => {
                    let def = &crate::params::PARAMS[i];
                    anyhow::bail!(
                        "{}: key `params.{name}`: {value} is outside [{}, {}]",
                        origin.display(),
                        def.min,
                        def.max
                    );
                }
            }
        }
        let mut cfg = Self {
            speed: s.speed,
            seed: s.seed,
            identity: s.identity,
            system_id: s.system_id,
            home: GeoPoint {
                lat_deg: s.home.lat_deg,
                lon_deg: s.home.lon_deg,
                alt_m: s.home.alt_m,
            },
            vehicle: s.vehicle.clone(),
            params,
            state_dir: s.state_dir.clone(),
            log: s
                .log_settings()
                .map(|(dir, mode, max_bytes)| crate::flight_log::LogConfig {
                    dir,
                    mode: match mode {
                        t3_config::daemon::LogMode::OnArm => crate::flight_log::LogMode::OnArm,
                        t3_config::daemon::LogMode::Always => crate::flight_log::LogMode::Always,
                        t3_config::daemon::LogMode::Off => crate::flight_log::LogMode::Off,
                    },
                    max_bytes,
                }),
            tlog: s.tlog,
            realtime: s.realtime,
            signing: s.signing.as_ref().map(|g| SigningConfig {
                key_file: g.key_file.clone(),
                security: Self::order_security(&s.links, &s.link_security),
            }),
            serial_hal: match s.hal.backend {
                t3_config::daemon::Backend::Sim => None,
                t3_config::daemon::Backend::Serial => s.hal.serial.clone(),
            },
            ..Self::default()
        };
        cfg.set_links(&s.links);
        Ok(cfg)
    }
}

/// A running daemon.
pub struct Running {
    /// The bound addresses of the links, in configuration order: UDP links, then TCP servers
    /// (serial links have none).
    pub links: Vec<SocketAddr>,
    flight: std::thread::JoinHandle<Result<(), t3_hal::HalError>>,
    stop: Arc<AtomicBool>,
    snapshot: tokio::sync::watch::Receiver<crate::runtime::Snapshot>,
    failure: tokio::sync::watch::Receiver<Option<String>>,
}

impl Running {
    /// The vehicle's latest state.
    pub fn snapshot(&self) -> crate::runtime::Snapshot {
        *self.snapshot.borrow()
    }

    /// Waits until the watchdog finds the flight thread ended or stalled (see
    /// [`DaemonConfig::watchdog_stall`]): what it found. The ground stations have been told by
    /// then; `t3d` exits with status 1 on it, for its service manager to restart it.
    pub async fn failed(&self) -> String {
        let mut rx = self.failure.clone();
        match rx.wait_for(Option::is_some).await {
            Ok(f) => f.clone().unwrap_or_default(),
            // The watchdog is gone only when the links are (cancelled): never a failure then.
            Err(_) => std::future::pending().await,
        }
    }

    /// The watchdog's finding, if it has one.
    pub fn failure(&self) -> Option<String> {
        self.failure.borrow().clone()
    }

    /// Stops the flight thread and waits for it.
    pub fn stop(self) -> Result<(), t3_hal::HalError> {
        self.stop.store(true, Ordering::Relaxed);
        self.flight.join().unwrap_or_else(|_| {
            Err(t3_hal::HalError::Config(
                "the flight thread panicked".into(),
            ))
        })
    }
}

/// The links' signing: the key read (a key file others can read, or a broken one, stops the
/// start), the timestamp restored.
fn signing_setup(cfg: &DaemonConfig) -> anyhow::Result<Option<crate::link::SigningSetup>> {
    let Some(sc) = &cfg.signing else {
        return Ok(None);
    };
    let key_file = match (&sc.key_file, &cfg.state_dir) {
        (Some(k), _) => k.clone(),
        (None, Some(d)) => d.join(SIGNING_KEY_FILE),
        (None, None) => anyhow::bail!(
            "[mavlink.signing] needs key_file, or a state directory to keep {SIGNING_KEY_FILE} in"
        ),
    };
    let key = if key_file.exists() {
        Some(crate::link::signing::load_key(&key_file).map_err(anyhow::Error::msg)?)
    } else {
        tracing::warn!(
            "no signing key at {}: links that require signing accept only HEARTBEAT and \
             RADIO_STATUS until SETUP_SIGNING provisions one over a secure link",
            key_file.display()
        );
        None
    };
    let timestamp_file = cfg
        .state_dir
        .as_ref()
        .map(|d| d.join(SIGNING_TIMESTAMP_FILE));
    let persisted = timestamp_file
        .as_ref()
        .and_then(|p| std::fs::read_to_string(p).ok())
        .and_then(|t| t.trim().parse::<u64>().ok())
        .unwrap_or(0);
    Ok(Some(crate::link::SigningSetup {
        signer: Arc::new(crate::link::signing::Signer::new(key, persisted)),
        key_file,
        timestamp_file,
        security: sc.security.clone(),
    }))
}

/// Starts the flight thread and the links; `cancel` stops the links.
pub async fn start(cfg: DaemonConfig, cancel: CancellationToken) -> anyhow::Result<Running> {
    if !(cfg.speed.is_finite() && cfg.speed > 0.0) {
        anyhow::bail!("--speed must be a positive number, got {}", cfg.speed);
    }
    let serial_hal = match &cfg.serial_hal {
        // Probing waits on the devices: off the runtime's worker threads.
        Some(settings) => {
            let (settings, rt) = (settings.clone(), tokio::runtime::Handle::current());
            Some(
                tokio::task::spawn_blocking(move || {
                    t3_hal::serial::SerialHal::open(&settings, &rt)
                })
                .await??,
            )
        }
        None => None,
    };
    // On hardware the vehicle is as configured; the simulator's sensors are the scenario set.
    let vehicle = if serial_hal.is_some() {
        cfg.vehicle.clone()
    } else {
        cfg.vehicle.simulated(t3_config::GnssGrade::Rtk)
    };
    let (requests, snapshot, mut flight_side) = channels(initial_snapshot());
    // Parameters at start: the stored ones, then the configuration's (the deployer's explicit
    // word wins); the flight thread applies them before its first control tick.
    let mut params: Vec<(usize, ParamValue)> = Vec::new();
    if let Some(dir) = &cfg.state_dir {
        match crate::persist::load_params(dir) {
            Ok(Some(stored)) => {
                for why in &stored.skipped {
                    tracing::warn!("stored parameter passed over: {why}");
                }
                tracing::info!(
                    "{} stored parameters from {}",
                    stored.values.len(),
                    dir.display()
                );
                params = stored.values;
            }
            Ok(None) => {}
            // A corrupt or truncated file: the defaults, never half a table.
            Err(e) => tracing::error!("{e}"),
        }
    }
    // Servos that take positions only: the flight core commands angles (unless set otherwise).
    if cfg
        .serial_hal
        .as_ref()
        .is_some_and(t3_config::daemon::SerialSettings::servos_position_only)
        && let Some(i) = crate::params::index_of("T3_SERVO_MODE")
        && !cfg.params.iter().any(|(k, _)| *k == i)
        && !params.iter().any(|(k, _)| *k == i)
    {
        params.push((i, ParamValue::Int(1)));
    }
    for (i, v) in &cfg.params {
        params.retain(|(k, _)| k != i);
        params.push((*i, *v));
    }
    for (index, value) in &params {
        flight_side.at_start(crate::commander::Request::Param {
            index: *index,
            value: value.as_f64(),
        });
    }
    // The mission, fence and rally points of the last run.
    let mut lists = Vec::new();
    if let Some(dir) = &cfg.state_dir {
        match crate::persist::load_plan(dir) {
            Ok(Some(plan)) => {
                use t3_mission::MissionType as T;
                for (t, items) in [
                    (T::Mission, plan.mission),
                    (T::Fence, plan.fence),
                    (T::Rally, plan.rally),
                ] {
                    if t3_mission::validate(t, &items).is_ok() && !items.is_empty() {
                        let shared: std::sync::Arc<[t3_mission::MissionItem]> =
                            items.clone().into();
                        flight_side.at_start(match t {
                            T::Mission => crate::commander::Request::Mission(shared),
                            T::Fence => crate::commander::Request::Fence(shared),
                            T::Rally => crate::commander::Request::Rally(shared),
                        });
                        lists.push((t, items));
                    }
                }
                tracing::info!(
                    "stored mission, fence and rally points from {}",
                    dir.display()
                );
            }
            Ok(None) => {}
            Err(e) => tracing::error!("{e}"),
        }
    }
    let mut setup = LinkSetup {
        watchdog: None,
        joint_travel: [
            vehicle.joint.roll_travel_deg.to_radians(),
            vehicle.joint.pitch_travel_deg.to_radians(),
        ],
        identity: cfg.identity,
        system_id: cfg.system_id,
        params,
        state_dir: cfg.state_dir.clone(),
        lists,
        log_dir: cfg.log.as_ref().map(|l| l.dir.clone()),
        tlog: cfg
            .log
            .as_ref()
            .filter(|_| cfg.tlog)
            .map(|l| (l.dir.clone(), l.max_bytes)),
        signing: signing_setup(&cfg)?,
    };
    if cfg.tlog && cfg.log.is_none() {
        tracing::warn!("tlog = true, but there is no log directory: no telemetry log");
    }
    let stop = Arc::new(AtomicBool::new(false));
    let stop_flight = stop.clone();
    // The vehicle's clock starts at the system's; in simulation it then runs at the sim's speed.
    #[allow(clippy::disallowed_methods)] // the daemon's one reading of the calendar clock
    let utc = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .ok()
        .map(|d| d.as_secs_f64());
    let log = match &cfg.log {
        Some(l) if l.mode != crate::flight_log::LogMode::Off => {
            let at_start: Vec<(usize, f64)> =
                setup.params.iter().map(|(i, v)| (*i, v.as_f64())).collect();
            Some(crate::flight_log::start(l.clone(), at_start, &vehicle)?.0)
        }
        _ => None,
    };
    let log2 = log.clone();
    let ask_realtime = || match t3_hal::realtime::fifo(t3_hal::realtime::FLIGHT_PRIORITY) {
        Ok(()) => tracing::info!("flight thread at real-time priority (SCHED_FIFO 60)"),
        Err(e) => tracing::warn!(
            "flight thread at normal priority: {e} (give the service CAP_SYS_NICE \
             or an RLIMIT_RTPRIO, as the packaged systemd unit does)"
        ),
    };
    let realtime = cfg.realtime;
    let rc_sticks = cfg
        .serial_hal
        .as_ref()
        .and_then(|s| s.rc.as_ref())
        .and_then(crate::commander::RcSticks::from_settings);
    let pulse = flight_side.pulse();
    let (pulse_serial, pulse_sim) = (pulse.clone(), pulse.clone());
    // The thread tells its pulse how it ended: asked to stop, or why not (a panic too, through
    // the guard).
    let ended = |pulse: &crate::runtime::Pulse, r: &Result<(), t3_hal::HalError>| match r {
        Ok(()) => pulse.stop_cleanly(),
        Err(e) => {
            tracing::error!("flight thread: {e}");
            pulse.end(&e.to_string());
        }
    };
    let flight = match serial_hal {
        Some(hal) => std::thread::Builder::new()
            .name("flight".into())
            .spawn(move || {
                let _guard = crate::runtime::PulseGuard(pulse_serial.clone());
                ask_realtime();
                let r = run_flight(
                    &vehicle,
                    hal,
                    flight_side,
                    stop_flight,
                    utc,
                    rc_sticks,
                    log2,
                );
                ended(&pulse_serial, &r);
                r
            })?,
        None => {
            let mut hal = SimHal::new(
                &vehicle,
                SimHalConfig {
                    pacing: Pacing::RealTime { speed: cfg.speed },
                    home: cfg.home,
                    world: t3_sim::world::WorldParams {
                        seed: cfg.seed,
                        ..Default::default()
                    },
                    ..SimHalConfig::default()
                },
            )?;
            for (at, fault) in &cfg.sim_faults {
                hal.schedule(*at, *fault);
            }
            std::thread::Builder::new()
                .name("flight".into())
                .spawn(move || {
                    let _guard = crate::runtime::PulseGuard(pulse_sim.clone());
                    if realtime {
                        ask_realtime();
                    }
                    let r = run_flight(&vehicle, hal, flight_side, stop_flight, utc, None, log2);
                    ended(&pulse_sim, &r);
                    r
                })?
        }
    };
    let (failed_tx, failure) = tokio::sync::watch::channel(None);
    let stall = cfg.watchdog_stall.mul_f64(1.0 / cfg.speed.min(1.0));
    setup.watchdog = Some(crate::link::Watchdog {
        pulse,
        stall,
        failed: failed_tx,
    });
    let links = serve(
        cfg.links,
        cfg.tcp_servers,
        cfg.serial,
        setup,
        requests,
        snapshot.clone(),
        cancel.clone(),
    )
    .await;
    let links = match links {
        Ok(l) => l,
        Err(e) => {
            stop.store(true, Ordering::Relaxed);
            let _ = flight.join();
            return Err(e);
        }
    };
    let stop_on_cancel = stop.clone();
    tokio::spawn(async move {
        cancel.cancelled().await;
        stop_on_cancel.store(true, Ordering::Relaxed);
    });
    Ok(Running {
        links,
        flight,
        stop,
        snapshot,
        failure,
    })
}
