//! MAVLink over UDP, as PX4 SITL has it: each link binds a port, sends to an initial peer (the
//! ground station's or the API's well-known port) and to every address that has sent to it — a
//! table of peers, so several ground stations are served at once (rust-mavlink's `udpin` answers
//! only the last one). MAVLink is translated here and nowhere else.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use mavlink::MavHeader;
use mavlink::dialects::common::{self as mav, MavMessage};
use tokio::net::UdpSocket;
use tokio_util::sync::CancellationToken;

use crate::commander::{FlightMode, Outcome, Request};
use crate::runtime::{Requests, Snapshot};

/// Our system and component ids.
pub const SYSTEM_ID: u8 = 1;
/// The autopilot component.
pub const COMPONENT_ID: u8 = 1;

/// One UDP link.
#[derive(Debug, Clone)]
pub struct UdpLinkConfig {
    /// Local address to bind.
    pub bind: SocketAddr,
    /// Where to send before anyone has spoken (e.g. 127.0.0.1:14550).
    pub peer: Option<SocketAddr>,
}

/// The peers of a link. A plain mutex: held only to copy or append, never across an await, and
/// the flight thread never touches it.
#[derive(Debug, Default)]
struct Peers(Mutex<Vec<SocketAddr>>);

impl Peers {
    fn add(&self, a: SocketAddr) {
        let mut v = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if !v.contains(&a) && v.len() < 16 {
            v.push(a);
        }
    }
    fn all(&self) -> Vec<SocketAddr> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

struct Link {
    socket: UdpSocket,
    peers: Peers,
    seq: std::sync::atomic::AtomicU8,
}

impl Link {
    fn encode(&self, msg: &MavMessage) -> Vec<u8> {
        let header = MavHeader {
            system_id: u32::from(SYSTEM_ID),
            component_id: COMPONENT_ID,
            sequence: self.seq.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
        };
        let mut buf = Vec::with_capacity(280);
        // Writing into a Vec cannot fail.
        let _ = mavlink::write_v2_msg(&mut buf, header, msg);
        buf
    }

    async fn send_to(&self, msg: &MavMessage, to: SocketAddr) {
        let bytes = self.encode(msg);
        if let Err(e) = self.socket.send_to(&bytes, to).await {
            tracing::debug!("send to {to}: {e}");
        }
    }

    async fn broadcast(&self, msg: &MavMessage) {
        for p in self.peers.all() {
            self.send_to(msg, p).await;
        }
    }
}

/// Serves the links until `cancel` fires.
pub async fn serve(
    links: Vec<UdpLinkConfig>,
    requests: Requests,
    snapshot: tokio::sync::watch::Receiver<Snapshot>,
    cancel: CancellationToken,
) -> std::io::Result<Vec<SocketAddr>> {
    let mut bound = Vec::new();
    let mut tasks = tokio::task::JoinSet::new();
    for cfg in links {
        let socket = UdpSocket::bind(cfg.bind).await?;
        bound.push(socket.local_addr()?);
        let link = Arc::new(Link {
            socket,
            peers: Peers::default(),
            seq: Default::default(),
        });
        if let Some(p) = cfg.peer {
            link.peers.add(p);
        }
        tasks.spawn(receive(
            link.clone(),
            requests.clone(),
            snapshot.clone(),
            cancel.clone(),
        ));
        tasks.spawn(stream(link, snapshot.clone(), cancel.clone()));
    }
    let addrs = bound.clone();
    tokio::spawn(async move { while tasks.join_next().await.is_some() {} });
    Ok(addrs)
}

async fn receive(
    link: Arc<Link>,
    requests: Requests,
    snapshot: tokio::sync::watch::Receiver<Snapshot>,
    cancel: CancellationToken,
) {
    let mut buf = vec![0u8; 2048];
    loop {
        let (n, from) = tokio::select! {
            _ = cancel.cancelled() => return,
            r = link.socket.recv_from(&mut buf) => match r {
                Ok(x) => x,
                Err(e) => { tracing::debug!("recv: {e}"); continue; }
            },
        };
        link.peers.add(from);
        let mut reader = mavlink::MavlinkReader::new(&buf[..n]);
        // Every CRC-valid frame of the datagram; garbage and unknown ids are skipped by the reader.
        while let Ok((header, msg)) = reader.read_any_message::<MavMessage>() {
            handle(&link, &requests, &snapshot, header, msg, from).await;
        }
    }
}

fn targets_us(system: u8, component: u8) -> bool {
    (system == 0 || system == SYSTEM_ID) && (component == 0 || component == COMPONENT_ID)
}

async fn handle(
    link: &Link,
    requests: &Requests,
    snapshot: &tokio::sync::watch::Receiver<Snapshot>,
    header: MavHeader,
    msg: MavMessage,
    from: SocketAddr,
) {
    match msg {
        MavMessage::COMMAND_LONG(c) if targets_us(c.target_system, c.target_component) => {
            let request = match c.command {
                mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => Some(if c.param1 > 0.5 {
                    Request::Arm {
                        force: (c.param2 - 2989.0).abs() < 0.5,
                    }
                } else {
                    Request::Disarm {
                        force: (c.param2 - 21196.0).abs() < 0.5,
                    }
                }),
                mav::MavCmd::MAV_CMD_NAV_TAKEOFF => Some(Request::Takeoff {
                    altitude: f64::from(c.param7),
                }),
                mav::MavCmd::MAV_CMD_NAV_LAND => Some(Request::Land),
                mav::MavCmd::MAV_CMD_DO_SET_MODE => {
                    FlightMode::from_px4(c.param2 as u8, c.param3 as u8).map(Request::SetMode)
                }
                mav::MavCmd::MAV_CMD_REQUEST_MESSAGE if (c.param1 - 148.0).abs() < 0.5 => {
                    ack(
                        link,
                        &header,
                        c.command,
                        mav::MavResult::MAV_RESULT_ACCEPTED,
                        from,
                    )
                    .await;
                    link.send_to(&autopilot_version(), from).await;
                    return;
                }
                _ => None,
            };
            let result = match request {
                None => mav::MavResult::MAV_RESULT_UNSUPPORTED,
                Some(r) => run_request(requests, r).await,
            };
            ack(link, &header, c.command, result, from).await;
            if result == mav::MavResult::MAV_RESULT_ACCEPTED {
                announce(link, snapshot).await;
            }
        }
        // SET_MODE is deprecated in favour of DO_SET_MODE, but QGroundControl and pymavlink send it.
        #[allow(deprecated)]
        MavMessage::SET_MODE(m) if m.target_system == SYSTEM_ID => {
            let main = ((m.custom_mode >> 16) & 0xff) as u8;
            let sub = ((m.custom_mode >> 24) & 0xff) as u8;
            if let Some(mode) = FlightMode::from_px4(main, sub)
                && run_request(requests, Request::SetMode(mode)).await
                    == mav::MavResult::MAV_RESULT_ACCEPTED
            {
                announce(link, snapshot).await;
            }
        }
        _ => {}
    }
}

/// A heartbeat on every arm and mode change: sent once the flight thread has published the state
/// that includes the change (its next snapshot, within a tick or two).
async fn announce(link: &Link, snapshot: &tokio::sync::watch::Receiver<Snapshot>) {
    let mut rx = snapshot.clone();
    rx.mark_unchanged();
    let _ = tokio::time::timeout(Duration::from_millis(100), rx.changed()).await;
    let hb = heartbeat(&rx.borrow());
    link.broadcast(&hb).await;
}

async fn run_request(requests: &Requests, r: Request) -> mav::MavResult {
    let Some(rx) = requests.send(r) else {
        return mav::MavResult::MAV_RESULT_TEMPORARILY_REJECTED;
    };
    match tokio::time::timeout(Duration::from_millis(400), rx).await {
        Ok(Ok(Outcome::Accepted)) => mav::MavResult::MAV_RESULT_ACCEPTED,
        Ok(Ok(Outcome::Denied(why))) => {
            tracing::info!("{why}");
            mav::MavResult::MAV_RESULT_DENIED
        }
        _ => mav::MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
    }
}

async fn ack(
    link: &Link,
    to: &MavHeader,
    command: mav::MavCmd,
    result: mav::MavResult,
    from: SocketAddr,
) {
    let msg = MavMessage::COMMAND_ACK(mav::COMMAND_ACK_DATA {
        command,
        result,
        progress: 0,
        result_param2: 0,
        target_system: to.system_id as u8,
        target_component: to.component_id,
    });
    link.send_to(&msg, from).await;
}

fn heartbeat(s: &Snapshot) -> MavMessage {
    let mut base = mav::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if s.armed {
        base |= mav::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    MavMessage::HEARTBEAT(mav::HEARTBEAT_DATA {
        custom_mode: s.mode.custom_mode(),
        mavtype: mav::MavType::MAV_TYPE_QUADROTOR,
        autopilot: mav::MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: base,
        system_status: if s.armed {
            mav::MavState::MAV_STATE_ACTIVE
        } else {
            mav::MavState::MAV_STATE_STANDBY
        },
        mavlink_version: 3,
    })
}

fn autopilot_version() -> MavMessage {
    use mav::MavProtocolCapability as C;
    MavMessage::AUTOPILOT_VERSION(mav::AUTOPILOT_VERSION_DATA {
        capabilities: C::MAV_PROTOCOL_CAPABILITY_MAVLINK2 | C::MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
        flight_sw_version: (1 << 24) | (15 << 16),
        vendor_id: 0x7433,
        product_id: 1,
        ..mav::AUTOPILOT_VERSION_DATA::DEFAULT
    })
}

fn telemetry(s: &Snapshot, k: u64) -> Vec<MavMessage> {
    let mut out = Vec::with_capacity(4);
    let ms = (s.t * 1000.0) as u32;
    let e = &s.estimate;
    // The fuselage is the vehicle's attitude (the camera and payload ride on it).
    let (roll, pitch, yaw) = e.q_fp.euler_angles();
    out.push(MavMessage::ATTITUDE(mav::ATTITUDE_DATA {
        time_boot_ms: ms,
        roll: roll as f32,
        pitch: pitch as f32,
        yaw: yaw as f32,
        rollspeed: e.rates_fp[0] as f32,
        pitchspeed: e.rates_fp[1] as f32,
        yawspeed: e.rates_fp[2] as f32,
    }));
    if k.is_multiple_of(2)
        && let Some(p) = s.position()
    {
        let home_alt = s.home.map_or(p.alt_m, |h| h.alt_m);
        out.push(MavMessage::GLOBAL_POSITION_INT(
            mav::GLOBAL_POSITION_INT_DATA {
                time_boot_ms: ms,
                lat: (p.lat_deg * 1e7).round() as i32,
                lon: (p.lon_deg * 1e7).round() as i32,
                alt: (p.alt_m * 1000.0).round() as i32,
                relative_alt: ((p.alt_m - home_alt) * 1000.0).round() as i32,
                vx: (e.velocity[0] * 100.0).round() as i16,
                vy: (e.velocity[1] * 100.0).round() as i16,
                vz: (e.velocity[2] * 100.0).round() as i16,
                hdg: ((yaw.to_degrees().rem_euclid(360.0)) * 100.0).round() as u16,
            },
        ));
    }
    if k.is_multiple_of(20) {
        out.push(heartbeat(s));
        out.push(MavMessage::EXTENDED_SYS_STATE(
            mav::EXTENDED_SYS_STATE_DATA {
                vtol_state: mav::MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                landed_state: if !s.armed || s.landed {
                    mav::MavLandedState::MAV_LANDED_STATE_ON_GROUND
                } else {
                    mav::MavLandedState::MAV_LANDED_STATE_IN_AIR
                },
            },
        ));
        out.push(MavMessage::SYS_STATUS(mav::SYS_STATUS_DATA {
            voltage_battery: if s.battery_v.is_finite() {
                (s.battery_v * 1000.0) as u16
            } else {
                u16::MAX
            },
            current_battery: -1,
            battery_remaining: -1,
            ..mav::SYS_STATUS_DATA::DEFAULT
        }));
    }
    out
}

async fn stream(
    link: Arc<Link>,
    snapshot: tokio::sync::watch::Receiver<Snapshot>,
    cancel: CancellationToken,
) {
    // 20 Hz base: ATTITUDE 20 Hz, GLOBAL_POSITION_INT 10 Hz, HEARTBEAT / SYS_STATUS /
    // EXTENDED_SYS_STATE 1 Hz (wall clock: telemetry is for people).
    let mut every = tokio::time::interval(Duration::from_millis(50));
    let mut k = 0u64;
    loop {
        tokio::select! {
            _ = cancel.cancelled() => return,
            _ = every.tick() => {}
        }
        let s = *snapshot.borrow();
        for m in telemetry(&s, k) {
            link.broadcast(&m).await;
        }
        k += 1;
    }
}
