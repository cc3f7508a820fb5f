//! MAVLink over UDP, as PX4 SITL has it: each link binds a port, sends to an initial peer (the
//! ground station's or the API's well-known port) and to every address that has sent to it — a
//! table of peers, so several ground stations are served at once (rust-mavlink's `udpin` answers
//! only the last one). A TCP server makes each connection a peer. MAVLink is translated here and
//! nowhere else: `command` (the command protocol), `param`, `mission` (the transfer protocol of
//! `t3-mission` on the wire), `gimbal` (the fuselage as a gimbal), `setpoint` (offboard and manual
//! control), `telemetry` (streams and identity), `px4` (the numbers of modes and states).

mod command;
pub mod fuzzing;
mod gimbal;
mod logs;
mod mission;
mod param;
mod px4;
mod setpoint;
pub mod signing;
mod telemetry;
pub mod tlog;
pub mod validate;

use command::*;
use param::*;
use telemetry::*;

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

/// How long a peer that spoke to a link is served after its last valid frame (a ground
/// station sends a heartbeat a second; PX4 declares it lost after 10 s, as [`GCS_LOSS`]).
pub const PEER_TIMEOUT: Duration = Duration::from_secs(10);

/// The most peers a link serves at once (a UDP link's senders, a TCP server's connections).
pub const MAX_PEERS: usize = 16;

/// One peer: its address, when it last sent a valid frame (`None`: a peer for good — the
/// configured one, a serial port, a TCP connection until it closes), and whether it sent a
/// HEARTBEAT (a ground station or an API, as opposed to a one-off sender).
#[derive(Debug, Clone, Copy)]
struct Peer {
    addr: SocketAddr,
    heard: Option<tokio::time::Instant>,
    heartbeat: bool,
}

/// The peers of a link. A plain mutex: held only to copy or update, never across an await, and
/// the flight thread never touches it. A sender becomes a peer by a valid frame (CRC-checked,
/// signed where the link requires it), never by a datagram of garbage; it is forgotten after
/// [`PEER_TIMEOUT`] of silence; when the table is full a newcomer takes the place of the peer
/// heard longest ago, one that never sent a HEARTBEAT first — so junk and one-off senders can
/// never starve a ground station of telemetry.
#[derive(Debug, Default)]
struct Peers(Mutex<Vec<Peer>>);

impl Peers {
    /// A peer for good (until [`Peers::remove`]).
    fn add(&self, a: SocketAddr) {
        let mut v = self.0.lock().unwrap_or_else(|e| e.into_inner());
        match v.iter_mut().find(|p| p.addr == a) {
            Some(p) => p.heard = None,
            None => {
                if v.len() >= MAX_PEERS {
                    evict(&mut v);
                }
                v.push(Peer {
                    addr: a,
                    heard: None,
                    heartbeat: true,
                });
            }
        }
    }

    /// `a` sent a valid frame (a HEARTBEAT if `heartbeat`).
    fn heard(&self, a: SocketAddr, heartbeat: bool) {
        let now = tokio::time::Instant::now();
        let mut v = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) = v.iter_mut().find(|p| p.addr == a) {
            if p.heard.is_some() {
                p.heard = Some(now);
            }
            p.heartbeat |= heartbeat;
            return;
        }
        v.retain(|p| p.heard.is_none_or(|t| now - t < PEER_TIMEOUT));
        if v.len() >= MAX_PEERS && !evict(&mut v) {
            return;
        }
        v.push(Peer {
            addr: a,
            heard: Some(now),
            heartbeat,
        });
    }

    fn remove(&self, a: SocketAddr) {
        self.0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|p| p.addr != a);
    }

    /// The peers served now.
    fn all(&self) -> Vec<SocketAddr> {
        let now = tokio::time::Instant::now();
        let mut v = self.0.lock().unwrap_or_else(|e| e.into_inner());
        v.retain(|p| p.heard.is_none_or(|t| now - t < PEER_TIMEOUT));
        v.iter().map(|p| p.addr).collect()
    }
}

/// Makes room in a full table: drops the peer heard longest ago of those that never sent a
/// HEARTBEAT, else of those that did; peers for good stay. Whether a place was freed.
fn evict(v: &mut Vec<Peer>) -> bool {
    let victim = v
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.heard.map(|t| (i, p.heartbeat, t)))
        .min_by_key(|&(_, hb, t)| (hb, t))
        .map(|(i, ..)| i);
    match victim {
        Some(i) => {
            v.remove(i);
            true
        }
        None => false,
    }
}

/// How a link reaches its peers.
enum Transport {
    /// One UDP socket; a peer is an address.
    Udp(UdpSocket),
    /// A TCP server; a peer is a connection, written by its own task through a bounded queue (a
    /// slow client loses messages, it never stalls the others).
    Tcp(Mutex<Vec<TcpClient>>),
    /// A serial port, written by its task through a bounded queue; its one peer is
    /// [`SERIAL_PEER`].
    Serial(tokio::sync::mpsc::Sender<Vec<u8>>),
}

/// A TCP connection: where its writer task takes frames, when it last sent a valid frame
/// (`None`: never), and how to close it.
#[derive(Debug)]
struct TcpClient {
    addr: SocketAddr,
    tx: tokio::sync::mpsc::Sender<Vec<u8>>,
    heard: Option<tokio::time::Instant>,
    close: CancellationToken,
}

/// The peer address of a serial link (it has one peer: whatever is on the wire).
const SERIAL_PEER: SocketAddr =
    SocketAddr::new(std::net::IpAddr::V4(std::net::Ipv4Addr::UNSPECIFIED), 0);

fn open_serial(cfg: &SerialLinkConfig) -> anyhow::Result<tokio_serial::SerialStream> {
    use anyhow::Context as _;
    use tokio_serial::SerialPortBuilderExt as _;
    tokio_serial::new(&cfg.port, cfg.baud)
        .open_native_async()
        .with_context(|| format!("serial link: cannot open {} at {} baud", cfg.port, cfg.baud))
}

/// A serial link: reads frames (the same resynchronising framer as TCP) and writes what the
/// link queues; a port that fails is reopened every second (a radio unplugged and back).
async fn serial_link(
    cfg: SerialLinkConfig,
    mut port: Option<tokio_serial::SerialStream>,
    mut rx: tokio::sync::mpsc::Receiver<Vec<u8>>,
    link: Arc<Link>,
    shared: Arc<Shared>,
    cancel: CancellationToken,
) {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut buf: Vec<u8> = Vec::with_capacity(4096);
    let mut chunk = vec![0u8; 2048];
    loop {
        let Some(p) = port.as_mut() else {
            tokio::select! {
                _ = cancel.cancelled() => return,
                _ = tokio::time::sleep(Duration::from_secs(1)) => {}
            }
            match open_serial(&cfg) {
                Ok(p) => {
                    tracing::info!("serial link {}: reopened", cfg.port);
                    port = Some(p);
                }
                Err(e) => tracing::debug!("{e:#}"),
            }
            // Nothing can be written meanwhile: drop what queued up.
            while rx.try_recv().is_ok() {}
            continue;
        };
        tokio::select! {
            _ = cancel.cancelled() => return,
            r = p.read(&mut chunk) => match r {
                Ok(0) | Err(_) => {
                    tracing::warn!("serial link {}: lost, reopening", cfg.port);
                    port = None;
                    buf.clear();
                }
                Ok(n) => {
                    buf.extend_from_slice(&chunk[..n]);
                    while let Some(inbound) = next_frame(&mut buf) {
                        handle(&link, &shared, inbound, SERIAL_PEER).await;
                    }
                    if buf.len() > 64 * 1024 {
                        buf.clear();
                    }
                }
            },
            b = rx.recv() => match b {
                None => return,
                Some(bytes) => {
                    if p.write_all(&bytes).await.is_err() {
                        tracing::warn!("serial link {}: write failed, reopening", cfg.port);
                        port = None;
                    }
                }
            },
        }
    }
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
pub const GCS_INTERVALS: [(u32, u64); 19] = [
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
    (436, 1000), // CURRENT_MODE
];

/// The same on a companion or API link, after PX4's "onboard" mode: fast state, the IMU and the
/// outputs.
pub const ONBOARD_INTERVALS: [(u32, u64); 19] = [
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
}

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

/// A ground station unheard for this long is lost (PX4's COM_DL_LOSS_T default).
pub const GCS_LOSS: Duration = Duration::from_secs(10);

/// The ground-station link's state as the flight loop was told it: the edges of "heard within
/// [`GCS_LOSS`]", each delivered until the flight loop has taken it.
#[derive(Debug, Default)]
struct GcsEdges {
    /// What the flight loop knows (`None`: nothing yet).
    told: Option<bool>,
}

impl GcsEdges {
    /// One look: `heard`, how long ago a ground station was last heard (`None`: never);
    /// `deliver` hands the state to the flight loop and says whether it took it (a full request
    /// queue does not: the edge is then tried again at the next look, never lost). Returns the
    /// news for the operator: `Some(connected)` when an edge other than the first heartbeat was
    /// delivered.
    fn look(
        &mut self,
        heard: Option<Duration>,
        deliver: impl FnOnce(bool) -> bool,
    ) -> Option<bool> {
        let now_connected = heard? < GCS_LOSS;
        if self.told == Some(now_connected) || !deliver(now_connected) {
            return None;
        }
        // The first heartbeat is not news.
        let news = self.told.is_some() || !now_connected;
        self.told = Some(now_connected);
        news.then_some(now_connected)
    }
}

/// Watches the ground stations' heartbeats: tells every link and the flight thread when the last
/// one falls silent for [`GCS_LOSS`], and when one is heard again.
async fn gcs_monitor(shared: Arc<Shared>, cancel: CancellationToken) {
    let mut every = tokio::time::interval(Duration::from_millis(250));
    let mut edges = GcsEdges::default();
    loop {
        tokio::select! {
            _ = cancel.cancelled() => return,
            _ = every.tick() => {}
        }
        let heard = *shared.gcs_heard.lock().unwrap_or_else(|e| e.into_inner());
        let news = edges.look(heard.map(|at| at.elapsed()), |connected| {
            shared
                .requests
                .send(Request::GroundStation { connected })
                .is_some()
        });
        if let Some(now_connected) = news {
            let (severity, text) = if now_connected {
                (
                    mav::MavSeverity::MAV_SEVERITY_INFO,
                    "Ground station link regained",
                )
            } else {
                (
                    mav::MavSeverity::MAV_SEVERITY_CRITICAL,
                    "Ground station link lost",
                )
            };
            tracing::warn!("{text}");
            shared.tell_all(severity, text).await;
        }
    }
}

/// Tells every ground station when a file of the state directory could not be written (a full
/// or read-only disk): a parameter or a mission that the vehicle will not have after a restart
/// is something the operator must know, not a line on the companion computer's console.
async fn report_failed_saves(
    saver: crate::persist::Saver,
    what: &'static str,
    shared: Arc<Shared>,
    cancel: CancellationToken,
) {
    let mut results = saver.results();
    loop {
        tokio::select! {
            _ = cancel.cancelled() => return,
            r = results.changed() => if r.is_err() { return },
        }
        let ok = results.borrow_and_update().1;
        if !ok {
            let text = format!("{what} not saved: the state directory cannot be written");
            tracing::error!("{text}");
            shared
                .tell_all(mav::MavSeverity::MAV_SEVERITY_ERROR, &text)
                .await;
        }
    }
}

impl Shared {
    /// A message for us: our system (or all) and the autopilot (or all).
    fn targets_us(&self, system: u8, component: u8) -> bool {
        (system == 0 || system == self.system_id) && (component == 0 || component == COMPONENT_ID)
    }

    /// The latest snapshot (a copy: no lock held).
    fn snap(&self) -> Snapshot {
        *self.snapshot.borrow()
    }

    /// The flight thread has ended or stalled (the watchdog's finding).
    fn flight_failed(&self) -> bool {
        self.flight_failure
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .is_some()
    }

    /// A STATUSTEXT to every peer of every link.
    async fn tell_all(&self, severity: mav::MavSeverity, text: &str) {
        if let Some(links) = self.links.get() {
            for l in links {
                for m in statustext(severity, text) {
                    l.broadcast(&m).await;
                }
            }
        }
    }
}

impl Link {
    /// A link with no peers yet and the default stream intervals of its kind.
    fn new(index: usize, system_id: u8, socket: Transport, kind: LinkKind) -> Self {
        Self {
            tlog: None,
            security: Default::default(),
            signer: None,
            index,
            system_id,
            socket,
            peers: Peers::default(),
            seq: Default::default(),
            last_command: Mutex::new(None),
            kind,
            intervals: Mutex::new(
                default_intervals(kind)
                    .iter()
                    .map(|&(id, ms)| (id, (ms > 0).then(|| Duration::from_millis(ms))))
                    .collect(),
            ),
        }
    }

    /// With a telemetry log `DIR/STAMP_TRANSPORTINDEX.tlog` when `tlog` gives a directory (a
    /// file that cannot be made is reported, and the link runs without).
    fn with_tlog(mut self, tlog: Option<&(std::path::PathBuf, u64)>, transport: &str) -> Self {
        if let Some((dir, max)) = tlog {
            match tlog::Tlog::start(dir, &format!("{transport}{}", self.index), *max) {
                Ok(t) => {
                    tracing::info!("telemetry log {}", t.path().display());
                    self.tlog = Some(t);
                }
                Err(e) => tracing::error!("telemetry log in {}: {e}", dir.display()),
            }
        }
        self
    }

    /// With the signing of its place in `signing` (the order links are made in).
    fn with_signing(mut self, signing: Option<&SigningSetup>) -> Self {
        if let Some(s) = signing {
            self.security = s.security.get(self.index).copied().unwrap_or_default();
            self.signer = Some(s.signer.clone());
        }
        self
    }

    fn encode(&self, msg: &MavMessage) -> Vec<u8> {
        use mavlink::Message as _;
        let mut buf = self.encode_unsigned(msg);
        self.sign(&mut buf, MavMessage::extra_crc(msg.message_id()));
        buf
    }

    /// The frame of `msg`, not signed (to patch before [`Link::sign`]).
    fn encode_unsigned(&self, msg: &MavMessage) -> Vec<u8> {
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: COMPONENT_ID,
            sequence: self.seq.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
        };
        let mut buf = Vec::with_capacity(280 + 13);
        // Writing into a Vec cannot fail.
        let _ = mavlink::write_v2_msg(&mut buf, header, msg);
        buf
    }

    /// Signs an outgoing frame when this link signs.
    fn sign(&self, frame: &mut Vec<u8>, crc_extra: u8) {
        if self.security.signing != signing::SigningMode::Off
            && let Some(s) = &self.signer
        {
            s.sign(frame, self.index as u8, crc_extra);
        }
    }

    async fn send_to(&self, msg: &MavMessage, to: SocketAddr) {
        let bytes = self.encode(msg);
        self.send_bytes(bytes, to).await;
    }

    async fn send_bytes(&self, bytes: Vec<u8>, to: SocketAddr) {
        if let Some(t) = &self.tlog {
            t.record(&bytes);
        }
        match &self.socket {
            Transport::Udp(socket) => {
                if let Err(e) = socket.send_to(&bytes, to).await {
                    tracing::debug!("send to {to}: {e}");
                }
            }
            Transport::Serial(tx) => {
                let _ = tx.try_send(bytes);
            }
            Transport::Tcp(clients) => {
                let tx = clients
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .iter()
                    .find(|c| c.addr == to)
                    .map(|c| c.tx.clone());
                if let Some(tx) = tx {
                    let _ = tx.try_send(bytes);
                }
            }
        }
    }

    async fn broadcast(&self, msg: &MavMessage) {
        for p in self.peers.all() {
            self.send_to(msg, p).await;
        }
    }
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

/// What the links' watchdog of the flight thread needs.
#[derive(Debug, Clone)]
pub struct Watchdog {
    /// The flight thread's pulse.
    pub pulse: Arc<crate::runtime::Pulse>,
    /// No tick for this long (wall clock) is a stall.
    pub stall: Duration,
    /// Where the finding goes (the daemon's owner exits on it).
    pub failed: tokio::sync::watch::Sender<Option<String>>,
}

/// Watches the flight thread: once it has ended (an error, a panic) or published no tick for
/// [`Watchdog::stall`], every ground station is told at once (STATUSTEXT CRITICAL, and a
/// HEARTBEAT that no longer claims a healthy vehicle: MAV_STATE_EMERGENCY if it was armed,
/// MAV_STATE_CRITICAL if not; SYS_STATUS without the health of what the thread provided), it is
/// logged, and the finding is handed on (t3d exits with status 1 for its service manager to
/// restart it; on the vehicle the servos' and ESCs' own timeouts take over).
async fn flight_watchdog(w: Watchdog, shared: Arc<Shared>, cancel: CancellationToken) {
    let mut every = tokio::time::interval(Duration::from_millis(50));
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut last = (w.pulse.ticks(), tokio::time::Instant::now());
    let mut stalled = false;
    loop {
        tokio::select! {
            biased;
            _ = cancel.cancelled() => return,
            _ = every.tick() => {}
        }
        if w.pulse.stopped() || cancel.is_cancelled() {
            return;
        }
        let n = w.pulse.ticks();
        if n != last.0 {
            last = (n, tokio::time::Instant::now());
            if stalled {
                // Ticking again (a stall, not an end): said, and the health comes back. The
                // finding stands (t3d is on its way to a restart by then).
                stalled = false;
                let text = "Flight thread ticking again";
                tracing::warn!("{text}");
                *shared
                    .flight_failure
                    .lock()
                    .unwrap_or_else(|e| e.into_inner()) = None;
                shared
                    .tell_all(mav::MavSeverity::MAV_SEVERITY_WARNING, text)
                    .await;
            }
        }
        let silent = last.1.elapsed();
        let (text, end) = match w.pulse.ended() {
            Some(why) => (format!("Flight thread ended: {why}"), true),
            None if n > 0 && silent > w.stall && !stalled => (
                format!(
                    "Flight thread stalled: no tick for {:.1} s",
                    silent.as_secs_f64()
                ),
                false,
            ),
            None => continue,
        };
        tracing::error!("{text}");
        *shared
            .flight_failure
            .lock()
            .unwrap_or_else(|e| e.into_inner()) = Some(text.clone());
        shared
            .tell_all(mav::MavSeverity::MAV_SEVERITY_CRITICAL, &text)
            .await;
        if let Some(links) = shared.links.get() {
            let hb = heartbeat(&shared, &shared.snap());
            for l in links {
                l.broadcast(&hb).await;
            }
        }
        w.failed.send_replace(Some(text));
        if end {
            return;
        }
        stalled = true;
    }
}

impl Shared {
    /// Has the present table saved (when there is a state directory): the saver and the
    /// generation to wait for.
    fn save_params(&self) -> Option<(&crate::persist::Saver, u64)> {
        let saver = self.param_saver.as_ref()?;
        let text = {
            let store = self.params.lock().unwrap_or_else(|e| e.into_inner());
            crate::persist::encode_params(&store)
        };
        Some((saver, saver.save(text)))
    }

    /// Has the mission, fence and rally points saved (when there is a state directory).
    fn save_lists(&self) {
        if let Some(tx) = &self.mission_saver {
            let plan = {
                let m = self.missions.lock().unwrap_or_else(|e| e.into_inner());
                t3_mission::Plan {
                    home: None,
                    mission: m.list(t3_mission::MissionType::Mission).to_vec(),
                    fence: m.list(t3_mission::MissionType::Fence).to_vec(),
                    rally: m.list(t3_mission::MissionType::Rally).to_vec(),
                    speeds: None,
                }
            };
            tx.save(crate::persist::encode_plan(&plan));
        }
    }
}

/// One serial link.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialLinkConfig {
    /// Device path.
    pub port: String,
    /// Baud rate.
    pub baud: u32,
    /// Which default stream rates it gets.
    pub kind: LinkKind,
}

/// The state the links share, from the setup (the parameter and mission savers start here).
fn shared_state(
    setup: &LinkSetup,
    requests: Requests,
    snapshot: tokio::sync::watch::Receiver<Snapshot>,
    cancel: &CancellationToken,
) -> Arc<Shared> {
    let mut store = ParamStore::default();
    for (index, value) in &setup.params {
        store.set_index(*index, *value);
    }
    let param_saver = setup.state_dir.as_ref().map(|dir| {
        crate::persist::spawn_saver(dir.join(crate::persist::PARAMS_FILE), cancel.clone())
    });
    let mission_saver = setup.state_dir.as_ref().map(|dir| {
        crate::persist::spawn_saver(dir.join(crate::persist::MISSION_FILE), cancel.clone())
    });
    let mut missions = t3_mission::MissionServer::default();
    for (list, items) in &setup.lists {
        if let Err(e) = missions.set_list(*list, items.clone()) {
            tracing::error!("stored {list:?} list refused: {e}");
        }
    }
    let _ = missions.take_changed(); // the flight thread has them already
    Arc::new(Shared {
        params: Mutex::new(store),
        param_saver,
        mission_saver,
        log_dir: setup.log_dir.clone(),
        log_stream: Mutex::new(None),
        state_dir: setup.state_dir.clone(),
        missions: Mutex::new(missions),
        gimbal: Mutex::new(gimbal::GimbalControl::default()),
        requests,
        snapshot,
        joint_travel: setup.joint_travel,
        started: tokio::time::Instant::now(),
        identity: setup.identity,
        system_id: setup.system_id,
        links: std::sync::OnceLock::new(),
        routes: Mutex::new(Vec::new()),
        gcs_heard: Mutex::new(None),
        signing: setup.signing.clone(),
        flight_failure: Mutex::new(None),
    })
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

async fn tcp_accept(
    listener: tokio::net::TcpListener,
    link: Arc<Link>,
    shared: Arc<Shared>,
    cancel: CancellationToken,
) {
    loop {
        let (stream, peer) = tokio::select! {
            _ = cancel.cancelled() => return,
            r = listener.accept() => match r {
                Ok(x) => x,
                Err(e) => { tracing::debug!("accept: {e}"); continue; }
            },
        };
        let _ = stream.set_nodelay(true);
        let (mut rd, mut wr) = stream.into_split();
        let (tx, mut rx) = tokio::sync::mpsc::channel::<Vec<u8>>(256);
        // Each connection is a peer; at most MAX_PEERS of them: a newcomer closes the one heard
        // from longest ago (idle connections first), so a ground station always gets in.
        let conn = cancel.child_token();
        if let Transport::Tcp(clients) = &link.socket {
            let mut c = clients.lock().unwrap_or_else(|e| e.into_inner());
            if c.len() >= MAX_PEERS
                && let Some(i) = (0..c.len()).min_by_key(|&i| c[i].heard)
            {
                let old = c.remove(i);
                tracing::info!(
                    "TCP: {} closed for {peer} ({MAX_PEERS} connections at most)",
                    old.addr
                );
                old.close.cancel();
                link.peers.remove(old.addr);
            }
            c.push(TcpClient {
                addr: peer,
                tx,
                heard: None,
                close: conn.clone(),
            });
        }
        link.peers.add(peer);
        let cancel = conn;
        let writer_cancel = cancel.clone();
        tokio::spawn(async move {
            use tokio::io::AsyncWriteExt;
            loop {
                let bytes = tokio::select! {
                    _ = writer_cancel.cancelled() => return,
                    b = rx.recv() => match b { Some(b) => b, None => return },
                };
                if wr.write_all(&bytes).await.is_err() {
                    return;
                }
            }
        });
        let (link, shared, cancel) = (link.clone(), shared.clone(), cancel.clone());
        tokio::spawn(async move {
            use tokio::io::AsyncReadExt;
            let mut buf: Vec<u8> = Vec::with_capacity(4096);
            let mut chunk = vec![0u8; 2048];
            loop {
                let n = tokio::select! {
                    _ = cancel.cancelled() => break,
                    r = rd.read(&mut chunk) => match r { Ok(0) | Err(_) => break, Ok(n) => n },
                };
                buf.extend_from_slice(&chunk[..n]);
                while let Some(inbound) = next_frame(&mut buf) {
                    if let Transport::Tcp(clients) = &link.socket
                        && let Some(c) = clients
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .iter_mut()
                            .find(|c| c.addr == peer)
                    {
                        c.heard = Some(tokio::time::Instant::now());
                    }
                    handle(&link, &shared, inbound, peer).await;
                }
                // One read's worth of work, then the other connections' turn.
                tokio::task::yield_now().await;
                if buf.len() > 64 * 1024 {
                    buf.clear(); // a peer that sends only garbage
                }
            }
            link.peers.remove(peer);
            if let Transport::Tcp(clients) = &link.socket {
                clients
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .retain(|c| c.addr != peer);
            }
        });
    }
}

/// A frame as received (CRC-valid): a message of the dialect, or a command whose id the dialect
/// lacks (answered UNSUPPORTED, as the command protocol asks); with the frame as it came, for
/// routing.
// Lives briefly on the stack of the receive loop: boxing would allocate per frame.
#[allow(clippy::large_enum_variant)]
enum Inbound {
    Message(MavHeader, MavMessage, mavlink::MAVLinkMessageRaw),
    UnknownCommand {
        header: MavHeader,
        command: u16,
        target: (u8, u8),
        raw: mavlink::MAVLinkMessageRaw,
    },
    /// A mission item whose command or frame the dialect lacks (answered UNSUPPORTED by the
    /// mission protocol).
    UnknownItem {
        header: MavHeader,
        item: mission::RawItem,
        raw: mavlink::MAVLinkMessageRaw,
    },
}

/// The bytes of a received frame.
fn frame_bytes(raw: &mavlink::MAVLinkMessageRaw) -> &[u8] {
    match raw {
        mavlink::MAVLinkMessageRaw::V1(r) => r.raw_bytes(),
        mavlink::MAVLinkMessageRaw::V2(r) => r.raw_bytes(),
    }
}

fn decode(raw: mavlink::MAVLinkMessageRaw) -> Option<Inbound> {
    use mavlink::Message as _;
    let header = MavHeader {
        system_id: raw.system_id(),
        component_id: raw.component_id(),
        sequence: raw.sequence(),
    };
    let id = raw.message_id();
    match MavMessage::parse(raw.version(), id, raw.payload()) {
        Ok(m) => Some(Inbound::Message(header, m, raw)),
        // COMMAND_INT (75) and COMMAND_LONG (76): the command id is at payload bytes 28–29 and
        // the target at 30–31 in both (trailing zeros are truncated on the wire).
        Err(_) if id == 75 || id == 76 => {
            let mut p = [0u8; 32];
            let n = raw.payload().len().min(32);
            p[..n].copy_from_slice(&raw.payload()[..n]);
            Some(Inbound::UnknownCommand {
                header,
                command: u16::from_le_bytes([p[28], p[29]]),
                target: (p[30], p[31]),
                raw,
            })
        }
        Err(_) => mission::RawItem::parse(id, raw.payload()).map(|item| Inbound::UnknownItem {
            header,
            item,
            raw,
        }),
    }
}

/// COMMAND_ACK UNSUPPORTED for a command id the dialect lacks: encoded with a stand-in command,
/// then the id and the checksum patched.
async fn ack_unknown(link: &Link, to: &MavHeader, command: u16, from: SocketAddr) {
    let msg = MavMessage::COMMAND_ACK(mav::COMMAND_ACK_DATA {
        command: mav::MavCmd::MAV_CMD_NAV_WAYPOINT,
        result: mav::MavResult::MAV_RESULT_UNSUPPORTED,
        progress: 0,
        result_param2: 0,
        target_system: to.system_id as u8,
        target_component: to.component_id,
    });
    let mut bytes = link.encode_unsigned(&msg);
    // MAVLink 2: STX, len, flags, seq, sys, comp, id (3 bytes), payload, CRC. The result (3) is
    // the third payload byte, so the two command bytes are never truncated.
    let len = usize::from(bytes[1]);
    if bytes.len() < 10 + len + 2 || len < 2 {
        return;
    }
    bytes[10..12].copy_from_slice(&command.to_le_bytes());
    let crc = mavlink::calculate_crc(&bytes[1..10 + len], 143);
    bytes[10 + len..12 + len].copy_from_slice(&crc.to_le_bytes());
    link.sign(&mut bytes, 143);
    link.send_bytes(bytes, from).await;
}

/// Takes the next CRC-valid frame off the front of a TCP (or serial) byte stream, skipping
/// garbage; `None` when no complete frame is there yet. The skipped bytes go in one drain at the
/// end, so each byte costs at most one candidate parse (a frame's length), however long the
/// garbage — not a move of the whole buffer per byte.
fn next_frame(buf: &mut Vec<u8>) -> Option<Inbound> {
    let mut at = 0;
    let found = loop {
        let Some(off) = buf[at..].iter().position(|&b| b == 0xFD || b == 0xFE) else {
            at = buf.len();
            break None;
        };
        at += off;
        let rest = &buf[at..];
        if rest.len() < 3 {
            break None;
        }
        let len = usize::from(rest[1]);
        let total = if rest[0] == 0xFD {
            12 + len + if rest[2] & 1 != 0 { 13 } else { 0 }
        } else {
            8 + len
        };
        if rest.len() < total {
            break None;
        }
        let parsed = mavlink::MavlinkReader::new(&rest[..total])
            .read_any_raw_message::<MavMessage>()
            .ok()
            .and_then(decode);
        match parsed {
            Some(m) => {
                at += total;
                break Some(m);
            }
            // Not a frame after all (or a bad CRC, or an unknown id): resynchronise one byte on.
            None => at += 1,
        }
    };
    buf.drain(..at);
    found
}

async fn receive(link: Arc<Link>, shared: Arc<Shared>, cancel: CancellationToken) {
    let Transport::Udp(socket) = &link.socket else {
        return;
    };
    let mut buf = vec![0u8; 2048];
    loop {
        let (n, from) = tokio::select! {
            _ = cancel.cancelled() => return,
            r = socket.recv_from(&mut buf) => match r {
                Ok(x) => x,
                Err(e) => { tracing::debug!("recv: {e}"); continue; }
            },
        };
        let mut reader = mavlink::MavlinkReader::new(&buf[..n]);
        // Every CRC-valid frame of the datagram; garbage and unknown ids are skipped by the reader.
        while let Ok(raw) = reader.read_any_raw_message::<MavMessage>() {
            if let Some(inbound) = decode(raw) {
                handle(&link, &shared, inbound, from).await;
            }
        }
    }
}

/// SETUP_SIGNING: a new key (all zeros: none) from a link marked secure, while disarmed; the
/// key file is written (0600) and every link signs with it from now on. Never forwarded.
async fn setup_signing_message(link: &Link, shared: &Shared, d: &mav::SETUP_SIGNING_DATA) {
    if d.target_system != shared.system_id {
        return;
    }
    let say = |text: &str| {
        MavMessage::STATUSTEXT(mav::STATUSTEXT_DATA {
            severity: mav::MavSeverity::MAV_SEVERITY_WARNING,
            text: text.into(),
            ..Default::default()
        })
    };
    let Some(signing) = &shared.signing else {
        link.broadcast(&say("SETUP_SIGNING refused: signing is not configured"))
            .await;
        return;
    };
    if !link.security.secure {
        tracing::warn!(
            "link {}: SETUP_SIGNING refused (not a secure link)",
            link.index
        );
        link.broadcast(&say("SETUP_SIGNING refused: link not secure"))
            .await;
        return;
    }
    if shared.snapshot.borrow().armed {
        link.broadcast(&say("SETUP_SIGNING refused: armed")).await;
        return;
    }
    let key = (d.secret_key != [0u8; 32]).then_some(d.secret_key);
    let stored = match key {
        Some(k) => signing::store_key(&signing.key_file, &k),
        None => match std::fs::remove_file(&signing.key_file) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
            _ => Ok(()),
        },
    };
    if let Err(e) = stored {
        tracing::error!("signing key {}: {e}", signing.key_file.display());
        link.broadcast(&say(&format!("SETUP_SIGNING failed: key not stored ({e})")))
            .await;
        return;
    }
    signing.signer.set_key(key, d.initial_timestamp);
    tracing::info!(
        "link {}: signing key {}",
        link.index,
        if key.is_some() {
            "provisioned"
        } else {
            "removed"
        }
    );
}

/// Saves the signing timestamp once a minute (every 30 s) and at shutdown.
async fn save_signing_timestamp(
    signer: Arc<signing::Signer>,
    path: std::path::PathBuf,
    cancel: CancellationToken,
) {
    let mut every = tokio::time::interval(Duration::from_secs(30));
    loop {
        let stop = tokio::select! {
            _ = cancel.cancelled() => true,
            _ = every.tick() => false,
        };
        let text = format!("{}\n", signer.timestamp());
        let p = path.clone();
        let r =
            tokio::task::spawn_blocking(move || crate::persist::write_atomic(&p, text.as_bytes()))
                .await;
        if let Ok(Err(e)) = r {
            tracing::error!("signing timestamp {}: {e}", path.display());
        }
        if stop {
            return;
        }
    }
}

/// Routing, as mavlink-router does: learns where each system and component is heard, and
/// forwards what is not only for us — broadcasts to every other peer of every link, targeted
/// messages to where their target was heard — never back to the peer it came from.
async fn route(
    link: &Link,
    shared: &Shared,
    header: &MavHeader,
    target: (Option<u8>, Option<u8>),
    bytes: &[u8],
    from: SocketAddr,
) {
    let source = (header.system_id as u8, header.component_id);
    if source.0 == shared.system_id || source.0 == 0 {
        return; // our own messages coming back (a loop), or nobody's
    }
    let here: Route = (link.index, from);
    let destinations: Vec<Route> = {
        let mut routes = shared.routes.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(r) = routes.iter_mut().find(|r| r.0 == source) {
            r.1 = here;
        } else if routes.len() < 64 {
            routes.push((source, here));
        }
        match target {
            (None, _) | (Some(0), _) => {
                let Some(links) = shared.links.get() else {
                    return;
                };
                links
                    .iter()
                    .flat_map(|l| l.peers.all().into_iter().map(|p| (l.index, p)))
                    .filter(|r| *r != here)
                    .collect()
            }
            (Some(s), c) if s == shared.system_id => match c {
                Some(c) if c != 0 && c != COMPONENT_ID => routes
                    .iter()
                    .filter(|r| r.0 == (s, c) && r.1 != here)
                    .map(|r| r.1)
                    .collect(),
                _ => Vec::new(),
            },
            (Some(s), c) => {
                let mut d: Vec<Route> = routes
                    .iter()
                    .filter(|r| r.0.0 == s && c.is_none_or(|c| c == 0 || c == r.0.1) && r.1 != here)
                    .map(|r| r.1)
                    .collect();
                d.dedup();
                d
            }
        }
    };
    if destinations.is_empty() {
        return;
    }
    let Some(links) = shared.links.get() else {
        return;
    };
    // The frame as it came (header, sequence and any signature kept).
    for (index, addr) in destinations {
        if let Some(l) = links.iter().find(|l| l.index == index) {
            l.send_bytes(bytes.to_vec(), addr).await;
        }
    }
}

// The deprecated MISSION_ITEM, MISSION_REQUEST, MISSION_SET_CURRENT are still on the wire.
#[allow(deprecated)]
async fn handle(link: &Link, shared: &Shared, inbound: Inbound, from: SocketAddr) {
    let raw = match &inbound {
        Inbound::Message(_, _, raw)
        | Inbound::UnknownCommand { raw, .. }
        | Inbound::UnknownItem { raw, .. } => raw,
    };
    let bytes = frame_bytes(raw);
    // Signing first: a dropped frame is neither handled, nor routed, nor logged.
    if let Some(signer) = &link.signer
        && let Err(why) = signer.check(link.index, link.security.signing, bytes)
    {
        tracing::debug!("link {}: frame from {from} dropped: {why:?}", link.index);
        return;
    }
    // A valid frame: its sender is a peer (UDP; a TCP connection or a serial port is one
    // already, for good).
    if matches!(link.socket, Transport::Udp(_)) {
        link.peers
            .heard(from, signing::message_id(bytes) == Some(0));
    }
    let setup_signing = signing::message_id(bytes) == Some(signing::SETUP_SIGNING);
    if let Some(t) = &link.tlog
        && !setup_signing
    {
        // (SETUP_SIGNING carries the key: never written anywhere but the key file.)
        t.record(bytes);
    }
    if setup_signing {
        if let Inbound::Message(_, MavMessage::SETUP_SIGNING(d), _) = &inbound {
            setup_signing_message(link, shared, d).await;
        }
        return;
    }
    use mavlink::Message as _;
    let (header, msg) = match inbound {
        Inbound::UnknownCommand {
            header,
            command,
            target,
            raw,
        } => {
            let to = (Some(target.0), Some(target.1));
            route(link, shared, &header, to, frame_bytes(&raw), from).await;
            if shared.targets_us(target.0, target.1) {
                ack_unknown(link, &header, command, from).await;
            }
            return;
        }
        Inbound::UnknownItem { header, item, raw } => {
            let to = (Some(item.target().0), Some(item.target().1));
            route(link, shared, &header, to, frame_bytes(&raw), from).await;
            mission::handle_raw_item(link, shared, &header, item, from).await;
            return;
        }
        Inbound::Message(header, msg, raw) => {
            let target = (msg.target_system_id(), msg.target_component_id());
            route(link, shared, &header, target, frame_bytes(&raw), from).await;
            (header, msg)
        }
    };
    if let MavMessage::HEARTBEAT(h) = &msg
        && h.mavtype == mav::MavType::MAV_TYPE_GCS
    {
        *shared.gcs_heard.lock().unwrap_or_else(|e| e.into_inner()) =
            Some(tokio::time::Instant::now());
    }
    match msg {
        MavMessage::COMMAND_LONG(c) if shared.targets_us(c.target_system, c.target_component) => {
            let args = Args {
                p: [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ],
                lat: f64::from(c.param5),
                lon: f64::from(c.param6),
                frame: mav::MavFrame::MAV_FRAME_GLOBAL,
            };
            handle_command(link, shared, &header, c.command, args, from).await;
        }
        MavMessage::COMMAND_INT(c) if shared.targets_us(c.target_system, c.target_component) => {
            // x and y are degrees·1e7 for global frames; 0 or INT32_MAX: not given.
            let deg = |v: i32| {
                if v == 0 || v == i32::MAX {
                    f64::NAN
                } else {
                    f64::from(v) * 1e-7
                }
            };
            let args = Args {
                p: [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ],
                lat: deg(c.x),
                lon: deg(c.y),
                frame: c.frame,
            };
            handle_command(link, shared, &header, c.command, args, from).await;
        }
        // SET_MODE is deprecated in favour of DO_SET_MODE, but QGroundControl and pymavlink send it.
        #[allow(deprecated)]
        MavMessage::SET_MODE(m) if m.target_system == shared.system_id => {
            let main = ((m.custom_mode >> 16) & 0xff) as u8;
            let sub = ((m.custom_mode >> 24) & 0xff) as u8;
            let result = match px4::mode_of(main, sub) {
                Some(mode) => run_request(&shared.requests, Request::SetMode(mode)).await,
                None => (
                    mav::MavResult::MAV_RESULT_DENIED,
                    Some(format!("Mode 0x{:08x} is not one of ours", m.custom_mode)),
                ),
            };
            match result {
                (mav::MavResult::MAV_RESULT_ACCEPTED, _) => announce(link, shared).await,
                (_, Some(why)) => {
                    for m in statustext(mav::MavSeverity::MAV_SEVERITY_WARNING, &why) {
                        link.send_to(&m, from).await;
                    }
                }
                _ => {}
            }
        }
        m @ (MavMessage::PARAM_REQUEST_LIST(_)
        | MavMessage::PARAM_REQUEST_READ(_)
        | MavMessage::PARAM_SET(_)) => handle_param(link, shared, &header, m, from).await,
        m @ (MavMessage::LOG_REQUEST_LIST(_)
        | MavMessage::LOG_REQUEST_DATA(_)
        | MavMessage::LOG_REQUEST_END(_)
        | MavMessage::LOG_ERASE(_)) => logs::handle(link, shared, m, from).await,
        m @ (MavMessage::MISSION_COUNT(_)
        | MavMessage::MISSION_ITEM_INT(_)
        | MavMessage::MISSION_ITEM(_)
        | MavMessage::MISSION_REQUEST_INT(_)
        | MavMessage::MISSION_REQUEST(_)
        | MavMessage::MISSION_REQUEST_LIST(_)
        | MavMessage::MISSION_CLEAR_ALL(_)
        | MavMessage::MISSION_SET_CURRENT(_)
        | MavMessage::MISSION_ACK(_)) => mission::handle(link, shared, &header, m, from).await,
        m @ (MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)
        | MavMessage::SET_POSITION_TARGET_GLOBAL_INT(_)
        | MavMessage::SET_ATTITUDE_TARGET(_)
        | MavMessage::MANUAL_CONTROL(_)) => setpoint::handle(shared, m).await,
        MavMessage::GIMBAL_MANAGER_SET_ATTITUDE(m)
            if shared.targets_us(m.target_system, m.target_component) =>
        {
            gimbal::set_attitude(shared, &header, &m).await
        }
        // PING is deprecated for TIMESYNC, but ground stations still send it.
        #[allow(deprecated)]
        MavMessage::PING(p) if p.target_system == 0 && p.target_component == 0 => {
            let reply = MavMessage::PING(mav::PING_DATA {
                time_usec: p.time_usec,
                seq: p.seq,
                target_system: header.system_id as u8,
                target_component: header.component_id,
            });
            link.send_to(&reply, from).await;
        }
        MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
            // Our clock is the daemon's uptime (monotonic), in ns.
            let now = shared.started.elapsed().as_secs_f64();
            let reply = MavMessage::TIMESYNC(mav::TIMESYNC_DATA {
                tc1: (now * 1e9) as i64,
                ts1: t.ts1,
                target_system: header.system_id as u8,
                target_component: header.component_id,
            });
            link.send_to(&reply, from).await;
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ground-station edge the flight loop could not take (its request queue full) is
    /// delivered at the next look, not lost: before, the link was marked lost before the send,
    /// and a refused send lost the edge for good.
    #[test]
    fn a_ground_station_edge_refused_by_a_full_queue_is_delivered_at_the_next_look() {
        let mut e = GcsEdges::default();
        let fresh = Some(Duration::from_millis(100));
        let silent = Some(GCS_LOSS + Duration::from_millis(1));
        assert_eq!(e.look(None, |_| panic!("nothing heard yet")), None);
        // The first heartbeat: delivered, not news.
        assert_eq!(e.look(fresh, |c| c), None);
        assert_eq!(e.told, Some(true));
        assert_eq!(e.look(fresh, |_| panic!("no edge")), None);
        // Lost while the queue is full: refused twice, then taken — and announced once.
        let mut tries = Vec::new();
        assert_eq!(
            e.look(silent, |c| {
                tries.push(c);
                false
            }),
            None
        );
        assert_eq!(
            e.look(silent, |c| {
                tries.push(c);
                false
            }),
            None
        );
        assert_eq!(
            e.look(silent, |c| {
                tries.push(c);
                true
            }),
            Some(false)
        );
        assert_eq!(tries, [false, false, false]);
        assert_eq!(e.look(silent, |_| panic!("delivered already")), None);
        // Regained.
        assert_eq!(e.look(fresh, |c| c), Some(true));
    }
}
