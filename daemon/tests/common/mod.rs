//! A small MAVLink ground station for the daemon's tests (the `mavlink` crate over UDP): it
//! reads its socket continuously into a queue (a socket left unread fills its buffer and drops
//! what comes next, an ACK among it), sends as system 255 / component 190, and starts `t3d` with
//! one link whose peer it is.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use mavlink::MavHeader;
use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::daemon::{DaemonConfig, Running, start};
use t3_daemon::link::{LinkKind, UdpLinkConfig};
use tokio::net::UdpSocket;
use tokio_util::sync::CancellationToken;

/// A frame from the ground station (255/190).
pub fn frame(msg: &MavMessage) -> Vec<u8> {
    let mut buf = Vec::new();
    mavlink::write_v2_msg(
        &mut buf,
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 0,
        },
        msg,
    )
    .unwrap();
    buf
}

/// COMMAND_LONG to the autopilot.
pub fn command_long(command: mav::MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(mav::COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

/// A ground station's HEARTBEAT.
pub fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(mav::HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: mav::MavType::MAV_TYPE_GCS,
        autopilot: mav::MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: mav::MavModeFlag::empty(),
        system_status: mav::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// Waits up to `secs` (wall clock) for the daemon's snapshot to satisfy `f`.
pub async fn wait_until(
    running: &Running,
    secs: f64,
    f: impl Fn(&t3_daemon::runtime::Snapshot) -> bool,
) -> bool {
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    while tokio::time::Instant::now() < deadline {
        if f(&running.snapshot()) {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    false
}

/// Waits until `secs` of simulated time have passed on the daemon's clock (its snapshot), however
/// fast this machine runs the simulator today; a daemon whose clock stops for a wall-clock minute
/// fails the test.
pub async fn sim_sleep(running: &Running, secs: f64) {
    let t0 = running.snapshot().t;
    sim_wait_until(running, secs, |s| s.t >= t0 + secs).await;
}

/// Waits up to `secs` of simulated time for the daemon's snapshot to satisfy `f` (see
/// [`sim_sleep`]).
pub async fn sim_wait_until(
    running: &Running,
    secs: f64,
    f: impl Fn(&t3_daemon::runtime::Snapshot) -> bool,
) -> bool {
    let t0 = running.snapshot().t;
    let (mut last_t, mut last_moved) = (t0, tokio::time::Instant::now());
    loop {
        let s = running.snapshot();
        if f(&s) {
            return true;
        }
        if s.t > t0 + secs {
            return false;
        }
        if s.t > last_t {
            (last_t, last_moved) = (s.t, tokio::time::Instant::now());
        }
        assert!(
            last_moved.elapsed() < Duration::from_secs(60),
            "simulated time stopped at {last_t:.3} s"
        );
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

/// The ground station.
pub struct Gcs {
    /// Its socket (shared with the reader task).
    pub socket: Arc<UdpSocket>,
    /// The daemon's address.
    pub to: SocketAddr,
    inbox: tokio::sync::Mutex<tokio::sync::mpsc::UnboundedReceiver<MavMessage>>,
}

/// `t3d` at `speed` with one UDP link of `kind` whose peer is the returned ground station.
pub async fn daemon(
    speed: f64,
    seed: u64,
    kind: LinkKind,
    cancel: &CancellationToken,
) -> (Running, Gcs) {
    let cfg = DaemonConfig {
        speed,
        seed,
        ..DaemonConfig::default()
    };
    daemon_with(cfg, kind, cancel).await
}

/// `t3d` as `cfg` says, but with one UDP link of `kind` whose peer is the returned ground
/// station (and no other link).
pub async fn daemon_with(
    mut cfg: DaemonConfig,
    kind: LinkKind,
    cancel: &CancellationToken,
) -> (Running, Gcs) {
    let socket = Arc::new(UdpSocket::bind("127.0.0.1:0").await.unwrap());
    cfg.links = vec![UdpLinkConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        peer: Some(socket.local_addr().unwrap()),
        kind,
    }];
    cfg.tcp_servers = vec![];
    cfg.serial = vec![];
    let running = start(cfg, cancel.clone()).await.unwrap();
    let to = running.links[0];
    (running, Gcs::new(socket, to, cancel))
}

impl Gcs {
    /// A ground station on `socket` talking to `to`; its reader stops with `cancel`.
    pub fn new(socket: Arc<UdpSocket>, to: SocketAddr, cancel: &CancellationToken) -> Self {
        let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
        let (reader, cancel) = (socket.clone(), cancel.clone());
        tokio::spawn(async move {
            let mut buf = vec![0u8; 4096];
            loop {
                let n = tokio::select! {
                    _ = cancel.cancelled() => return,
                    r = reader.recv(&mut buf) => match r { Ok(n) => n, Err(_) => continue },
                };
                let mut r = mavlink::MavlinkReader::new(&buf[..n]);
                while let Ok((_, m)) = r.read_any_message::<MavMessage>() {
                    if tx.send(m).is_err() {
                        return;
                    }
                }
            }
        });
        Self {
            socket,
            to,
            inbox: tokio::sync::Mutex::new(rx),
        }
    }

    /// Sends a message.
    pub async fn send(&self, msg: &MavMessage) {
        self.socket.send_to(&frame(msg), self.to).await.unwrap();
    }

    /// Forgets what arrived so far.
    pub async fn drain(&self) {
        let mut inbox = self.inbox.lock().await;
        while inbox.try_recv().is_ok() {}
    }

    /// Waits up to `secs` for a message `f` accepts.
    pub async fn wait_for<T>(
        &self,
        secs: f64,
        mut f: impl FnMut(&MavMessage) -> Option<T>,
    ) -> Option<T> {
        let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
        let mut inbox = self.inbox.lock().await;
        loop {
            let Ok(Some(m)) = tokio::time::timeout_at(deadline, inbox.recv()).await else {
                return None;
            };
            if let Some(t) = f(&m) {
                return Some(t);
            }
        }
    }

    /// A command and its ACK (only an answer to this command counts).
    pub async fn command(&self, command: mav::MavCmd, p: [f32; 7]) -> Option<mav::MavResult> {
        self.drain().await;
        self.send(&command_long(command, p)).await;
        self.wait_for(1.0, |m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == command => Some(a.result),
            _ => None,
        })
        .await
    }

    /// ARM_DISARM 1 and its ACK.
    pub async fn arm(&self) -> Option<mav::MavResult> {
        let nan = f32::NAN;
        self.command(
            mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, nan, nan, nan, nan, nan, nan],
        )
        .await
    }

    /// DO_SET_MODE with PX4's main and sub mode.
    pub async fn mode(&self, main: f32, sub: f32) -> Option<mav::MavResult> {
        let nan = f32::NAN;
        self.command(
            mav::MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, main, sub, nan, nan, nan, nan],
        )
        .await
    }

    /// Waits up to `secs` for a STATUSTEXT that contains `text`.
    pub async fn status_text(&self, secs: f64, text: &str) -> Option<String> {
        self.wait_for(secs, |m| match m {
            MavMessage::STATUSTEXT(t) => t
                .text
                .to_str()
                .ok()
                .filter(|s| s.contains(text))
                .map(str::to_owned),
            _ => None,
        })
        .await
    }
}

/// The mission protocol, as a ground station runs it.
pub trait MissionClient {
    #[allow(async_fn_in_trait)]
    async fn upload(
        &self,
        kind: mav::MavMissionType,
        items: &[mav::MISSION_ITEM_INT_DATA],
    ) -> Option<mav::MavMissionResult>;
    async fn current(&self) -> Option<(u16, mav::MissionState)>;
}

impl MissionClient for Gcs {
    /// Uploads `items` of `kind` as a ground station does; the final MISSION_ACK's result.
    async fn upload(
        &self,
        kind: mav::MavMissionType,
        items: &[mav::MISSION_ITEM_INT_DATA],
    ) -> Option<mav::MavMissionResult> {
        self.drain().await;
        self.send(&MavMessage::MISSION_COUNT(mav::MISSION_COUNT_DATA {
            count: items.len() as u16,
            target_system: 1,
            target_component: 1,
            mission_type: kind,
            opaque_id: 0,
        }))
        .await;
        loop {
            let m = self
                .wait_for(2.0, |m| match m {
                    MavMessage::MISSION_REQUEST_INT(r) => Some(Ok(r.seq)),
                    MavMessage::MISSION_ACK(a) => Some(Err(a.mavtype)),
                    _ => None,
                })
                .await?;
            match m {
                Ok(seq) => {
                    let mut it = items[usize::from(seq)].clone();
                    it.seq = seq;
                    it.mission_type = kind;
                    self.send(&MavMessage::MISSION_ITEM_INT(it)).await;
                }
                Err(result) => return Some(result),
            }
        }
    }

    /// The next MISSION_CURRENT: (seq, state).
    async fn current(&self) -> Option<(u16, mav::MissionState)> {
        self.drain().await;
        self.wait_for(2.0, |m| match m {
            MavMessage::MISSION_CURRENT(c) => Some((c.seq, c.mission_state)),
            _ => None,
        })
        .await
    }
}

/// A config file for a `t3d` child at 4× real time with one ground-station UDP link on a free
/// port, sending to `peer` when given (the test learns from its first datagram that it is up);
/// its folder and path.
pub fn udp_daemon_config(
    tag: &str,
    peer: Option<std::net::SocketAddr>,
) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t3d.toml");
    let peer = peer.map_or(String::new(), |p| format!("peer = \"{p}\"\n"));
    std::fs::write(
        &path,
        format!(
            "speed = 4.0\n[[links]]\ntype = \"udp\"\nbind = \"127.0.0.1:0\"\n{peer}mode = \"gcs\"\n"
        ),
    )
    .unwrap();
    (dir, path)
}

/// Waits up to `within` (wall-clock: a child process) for `child` to exit, killing it and
/// failing with `what` if it does not: its exit status and what it wrote to its (piped) stderr.
#[allow(clippy::disallowed_methods)] // waiting on a child process is wall-clock time
pub fn wait_exit(
    child: &mut std::process::Child,
    within: std::time::Duration,
    what: &str,
) -> (std::process::ExitStatus, String) {
    use std::io::Read;
    let deadline = std::time::Instant::now() + within;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            panic!("{what}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        e.read_to_string(&mut err).unwrap();
    }
    (status, err)
}
