//! MAVLink over UDP, as PX4 SITL has it: each link binds a port, sends to an initial peer (the
//! ground station's or the API's well-known port) and to every address that has sent to it — a
//! table of peers, so several ground stations are served at once (rust-mavlink's `udpin` answers
//! only the last one). A TCP server makes each connection a peer. MAVLink is translated here and
//! nowhere else: `command` (the command protocol), `param`, `mission` (the transfer protocol of
//! `t3-mission` on the wire), `gimbal` (the fuselage as a gimbal), `setpoint` (offboard and manual
//! control), `telemetry` (streams and identity), `px4` (the numbers of modes and states).
//!
//! The link itself, one job per file: `transport` (UDP, TCP, serial: peers, the send side, one
//! receive loop per transport), `framing` (sans-IO: frames decoded, byte streams resynchronised),
//! `router` (routes learned, forwarding), `dispatch` (what an inbound frame does), `shared` (the
//! state every link shares), `monitors` (ground-station heartbeats, the flight thread's
//! watchdog, failed saves). This file: the link and shared types, the stream intervals, and
//! [`serve`], which starts it all.

mod calibration;
mod command;
mod dispatch;
mod framing;
pub mod ftp;
pub mod fuzzing;
mod gimbal;
mod logs;
mod metadata;
mod mission;
mod monitors;
mod param;
mod px4;
mod router;
mod setpoint;
mod shared;
mod shell;
pub mod signing;
mod telemetry;
pub mod tlog;
mod transport;
pub mod validate;

use command::*;
use dispatch::*;
use framing::*;
use monitors::*;
use param::*;
use router::*;
use shared::*;
use telemetry::*;
use transport::*;

pub use monitors::{GCS_LOSS, Watchdog};
pub use transport::{MAX_PEERS, PEER_TIMEOUT, SerialLinkConfig};

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use mavlink::MavHeader;
use mavlink::dialects::common::{self as mav, MavMessage};
use tokio::net::UdpSocket;
use tokio_util::sync::CancellationToken;

use nalgebra::Vector3;
use t3_hal::geo::{GeoPoint, LocalFrame};

use crate::commander::{FlightMode, Outcome, Request};
use crate::core::FuselageMode;
use crate::params::{ParamRefusal, ParamStore, ParamValue};
use crate::runtime::{Requests, Snapshot};

type V3 = Vector3<f64>;

/// The autopilot component (the system id is configured).
pub const COMPONENT_ID: u8 = 1;

/// One UDP link.
#[derive(Debug, Clone)]
pub struct UdpLinkConfig {
    /// Local address to bind.
    pub bind: SocketAddr,
    /// Where to send before anyone has spoken (e.g. 127.0.0.1:14550).
    pub peer: Option<SocketAddr>,
    /// Which default stream rates it gets.
    pub kind: LinkKind,
}

/// What a link is for, which sets its default stream rates (as PX4's MAVLink modes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LinkKind {
    /// A ground station (PX4 "normal"): telemetry for a map and instruments.
    #[default]
    Gcs,
    /// A companion computer or API (PX4 "onboard"): higher rates, the IMU and the outputs.
    Onboard,
}

struct Link {
    /// Index among the links (a route names it).
    index: usize,
    /// Our system id.
    system_id: u8,
    socket: Transport,
    peers: Peers,
    seq: std::sync::atomic::AtomicU8,
    /// Stream intervals of this link (SET_MESSAGE_INTERVAL changes them; `None`: off).
    intervals: Mutex<Vec<(u32, Option<Duration>)>>,
    /// Its kind (the default rates).
    kind: LinkKind,
    /// The last command per sender, for answering retries without running them twice.
    last_command: Mutex<Option<(RetryKey, tokio::time::Instant, mav::MavResult)>>,
    /// Its telemetry log, when one is written.
    tlog: Option<tlog::Tlog>,
    /// Its signing mode and whether it may provision the key, and the signer.
    security: t3_config::daemon::LinkSecurity,
    signer: Option<Arc<signing::Signer>>,
}

/// The streams and their default intervals (ms; 0: off until asked for) on a ground-station
/// link, after PX4's "normal" mode.
pub const GCS_INTERVALS: [(u32, u64); 20] = [
    (0, 1000),   // HEARTBEAT
    (1, 1000),   // SYS_STATUS
    (2, 1000),   // SYSTEM_TIME
    (24, 200),   // GPS_RAW_INT
    (30, 50),    // ATTITUDE
    (31, 200),   // ATTITUDE_QUATERNION
    (32, 200),   // LOCAL_POSITION_NED
    (33, 100),   // GLOBAL_POSITION_INT
    (36, 1000),  // SERVO_OUTPUT_RAW
    (42, 1000),  // MISSION_CURRENT
    (74, 250),   // VFR_HUD
    (105, 0),    // HIGHRES_IMU
    (147, 1000), // BATTERY_STATUS
    (242, 1000), // HOME_POSITION
    (245, 1000), // EXTENDED_SYS_STATE
    (251, 200),  // NAMED_VALUE_FLOAT (TGP attitude, joint angles)
    (281, 1000), // GIMBAL_MANAGER_STATUS
    (285, 100),  // GIMBAL_DEVICE_ATTITUDE_STATUS
    (360, 200),  // ORBIT_EXECUTION_STATUS (while orbiting)
    (436, 1000), // CURRENT_MODE
];

/// The same on a companion or API link, after PX4's "onboard" mode: fast state, the IMU and the
/// outputs.
pub const ONBOARD_INTERVALS: [(u32, u64); 20] = [
    (0, 1000),
    (1, 200),
    (2, 1000),
    (24, 200),
    (30, 20),
    (31, 20),
    (32, 33),
    (33, 20),
    (36, 100),
    (42, 1000),
    (74, 100),
    (105, 20),
    (147, 1000),
    (242, 1000),
    (245, 200),
    (251, 50),
    (281, 1000),
    (285, 100),
    (360, 200),
    (436, 1000),
];

/// The default intervals of a link kind.
pub fn default_intervals(kind: LinkKind) -> &'static [(u32, u64)] {
    match kind {
        LinkKind::Gcs => &GCS_INTERVALS,
        LinkKind::Onboard => &ONBOARD_INTERVALS,
    }
}

/// A command as a retry repeats it: sender, command id and the bits of its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct RetryKey {
    sender: (u32, u8),
    command: u32,
    params: [u32; 7],
}

/// Where an answer goes: a link (its index) and a peer on it.
type Route = (usize, SocketAddr);

/// State shared by every link. The mutexes are plain ones, held only to read or change a value,
/// never across an await; the flight thread has its own copy of what it needs.
struct Shared {
    /// Itself, for the tasks that outlive a message's handling.
    me: std::sync::Weak<Shared>,
    params: Mutex<ParamStore>,
    /// The parameters' text to save (the saver task writes the newest), with a state dir.
    param_saver: Option<crate::persist::Saver>,
    /// The same for the mission, fence and rally points.
    mission_saver: Option<crate::persist::Saver>,
    /// The flight logs' directory, and the transfer in progress.
    log_dir: Option<std::path::PathBuf>,
    log_stream: Mutex<Option<tokio::task::AbortHandle>>,
    state_dir: Option<std::path::PathBuf>,
    missions: Mutex<t3_mission::MissionServer<Route>>,
    gimbal: Mutex<gimbal::GimbalControl>,
    requests: Requests,
    snapshot: tokio::sync::watch::Receiver<Snapshot>,
    /// Joint travel (roll, pitch), rad: the fuselage's range as a gimbal.
    joint_travel: [f64; 2],
    /// When the daemon started (TIMESYNC, SYSTEM_TIME).
    started: tokio::time::Instant,
    /// How it presents itself.
    identity: t3_config::daemon::Identity,
    /// Our system id.
    system_id: u8,
    /// Every link (set once they are all up): routing forwards between them.
    links: std::sync::OnceLock<Vec<Arc<Link>>>,
    /// Where each (system, component) was last heard: link index and peer.
    routes: Mutex<Vec<((u8, u8), Route)>>,
    /// When a ground station's heartbeat was last heard.
    gcs_heard: Mutex<Option<tokio::time::Instant>>,
    /// MAVLink 2 signing, when configured.
    signing: Option<SigningSetup>,
    /// The watchdog's finding once the flight thread ended or stalled: the vehicle is no longer
    /// flown, and HEARTBEAT and SYS_STATUS say so.
    flight_failure: Mutex<Option<String>>,
    /// Offboard setpoints: when the last arrived, and when the stream it belongs to began (a
    /// setpoint after a silence of [`telemetry::SETPOINT_STREAM_GAP`] begins one).
    offboard_stream: Mutex<Option<(tokio::time::Instant, tokio::time::Instant)>>,
    /// Parameters set lately (a counter and the last [`PARAM_CHANGES_KEPT`] indices): every
    /// link sends each as PARAM_VALUE once more, as PX4 announces a changed parameter on every
    /// link besides answering the PARAM_SET (MAVSDK's parameter subscriptions, and so its
    /// failure plugin's view of SYS_FAILURE_EN, listen for that second one).
    param_changes: Mutex<(u64, std::collections::VecDeque<usize>)>,
    /// The console's input not yet ended by a newline, per sender (SERIAL_CONTROL).
    shell: Mutex<shell::ShellInput>,
    /// The MAVLink FTP server and the component-information files it serves.
    ftp: Mutex<ftp::FtpServer>,
    metadata: &'static metadata::Metadata,
    /// A sensor calibration is running (one at a time).
    calibrating: std::sync::atomic::AtomicBool,
}

/// How many recent parameter changes are kept for the links to announce.
const PARAM_CHANGES_KEPT: usize = 64;

/// Signing, as the links use it: the shared signer, where a provisioned key is written, and
/// where the timestamp persists.
#[derive(Debug, Clone)]
pub struct SigningSetup {
    /// The key and the timestamps.
    pub signer: Arc<signing::Signer>,
    /// Where SETUP_SIGNING writes the key.
    pub key_file: std::path::PathBuf,
    /// Where the timestamp is saved (once a minute and at shutdown), if anywhere.
    pub timestamp_file: Option<std::path::PathBuf>,
    /// Each link's security, in the order the links are made: UDP links, TCP servers, serial
    /// links (a link past the end: signing off, not secure).
    pub security: Vec<t3_config::daemon::LinkSecurity>,
}

/// What the links need to know of the vehicle and of themselves.
#[derive(Debug, Clone)]
pub struct LinkSetup {
    /// Joint travel (roll, pitch), rad.
    pub joint_travel: [f64; 2],
    /// How it presents itself.
    pub identity: t3_config::daemon::Identity,
    /// Our system id.
    pub system_id: u8,
    /// Parameters at start (already validated).
    pub params: Vec<(usize, ParamValue)>,
    /// Where the parameters, the mission, fence and rally points are saved when they change
    /// (`None`: not saved).
    pub state_dir: Option<std::path::PathBuf>,
    /// The lists at start (restored from the state directory).
    pub lists: Vec<(t3_mission::MissionType, Vec<t3_mission::MissionItem>)>,
    /// The flight logs' directory, for the log-transfer service.
    pub log_dir: Option<std::path::PathBuf>,
    /// Write a telemetry log of every link into this directory, each at most this many bytes.
    pub tlog: Option<(std::path::PathBuf, u64)>,
    /// MAVLink 2 signing, when configured.
    pub signing: Option<SigningSetup>,
    /// The flight thread's watchdog, when there is a flight thread to watch.
    pub watchdog: Option<Watchdog>,
}

/// Serves the links until `cancel` fires; returns the bound addresses of the UDP links and TCP
/// servers, in that order.
pub async fn serve(
    links: Vec<UdpLinkConfig>,
    tcp_servers: Vec<SocketAddr>,
    serial: Vec<SerialLinkConfig>,
    setup: LinkSetup,
    requests: Requests,
    snapshot: tokio::sync::watch::Receiver<Snapshot>,
    cancel: CancellationToken,
) -> anyhow::Result<Vec<SocketAddr>> {
    use anyhow::Context as _;
    let mut bound = Vec::new();
    let mut tasks = tokio::task::JoinSet::new();
    let sysid = setup.system_id;
    let mut setup = setup;
    let watchdog = setup.watchdog.take();
    let shared = shared_state(&setup, requests, snapshot, &cancel);
    if let Some(s) = &setup.signing
        && let Some(path) = &s.timestamp_file
    {
        tasks.spawn(save_signing_timestamp(
            s.signer.clone(),
            path.clone(),
            cancel.clone(),
        ));
    }
    let mut all = Vec::new();
    for cfg in links {
        let socket = UdpSocket::bind(cfg.bind)
            .await
            .with_context(|| format!("UDP link: cannot bind {}", cfg.bind))?;
        bound.push(socket.local_addr()?);
        let link = Arc::new(
            Link::new(all.len(), sysid, Transport::Udp(socket), cfg.kind)
                .with_tlog(setup.tlog.as_ref(), "udp")
                .with_signing(setup.signing.as_ref()),
        );
        if let Some(p) = cfg.peer {
            link.peers.add(p);
        }
        tasks.spawn(receive(link.clone(), shared.clone(), cancel.clone()));
        tasks.spawn(stream(link.clone(), shared.clone(), cancel.clone()));
        all.push(link);
    }
    for bind in tcp_servers {
        let listener = tokio::net::TcpListener::bind(bind)
            .await
            .with_context(|| format!("TCP server: cannot bind {bind}"))?;
        bound.push(listener.local_addr()?);
        let link = Arc::new(
            Link::new(
                all.len(),
                sysid,
                Transport::Tcp(Mutex::new(Vec::new())),
                LinkKind::Gcs,
            )
            .with_tlog(setup.tlog.as_ref(), "tcp")
            .with_signing(setup.signing.as_ref()),
        );
        tasks.spawn(tcp_accept(
            listener,
            link.clone(),
            shared.clone(),
            cancel.clone(),
        ));
        tasks.spawn(stream(link.clone(), shared.clone(), cancel.clone()));
        all.push(link);
    }
    for cfg in serial {
        let (tx, rx) = tokio::sync::mpsc::channel::<Vec<u8>>(256);
        let link = Arc::new(
            Link::new(all.len(), sysid, Transport::Serial(tx), cfg.kind)
                .with_tlog(setup.tlog.as_ref(), "serial")
                .with_signing(setup.signing.as_ref()),
        );
        link.peers.add(SERIAL_PEER);
        // Opened here so that a wrong path is an error at start; reopened after a failure.
        let port = open_serial(&cfg)?;
        tasks.spawn(serial_link(
            cfg,
            Some(port),
            rx,
            link.clone(),
            shared.clone(),
            cancel.clone(),
        ));
        tasks.spawn(stream(link.clone(), shared.clone(), cancel.clone()));
        all.push(link);
    }
    let _ = shared.links.set(all.clone());
    tasks.spawn(gcs_monitor(shared.clone(), cancel.clone()));
    if let Some(w) = watchdog {
        tasks.spawn(flight_watchdog(w, shared.clone(), cancel.clone()));
    }
    for (saver, what) in [
        (&shared.param_saver, "Parameters"),
        (&shared.mission_saver, "Mission"),
    ] {
        if let Some(s) = saver {
            tasks.spawn(report_failed_saves(
                s.clone(),
                what,
                shared.clone(),
                cancel.clone(),
            ));
        }
    }
    tasks.spawn(mission::retry(all, shared, cancel));
    let addrs = bound.clone();
    tokio::spawn(async move { while tasks.join_next().await.is_some() {} });
    Ok(addrs)
}
