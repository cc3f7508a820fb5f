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
use crate::params::{ParamRefusal, ParamStore, ParamValue};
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
    fn remove(&self, a: SocketAddr) {
        self.0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|p| *p != a);
    }
    fn all(&self) -> Vec<SocketAddr> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

/// How a link reaches its peers.
enum Transport {
    /// One UDP socket; a peer is an address.
    Udp(UdpSocket),
    /// A TCP server; a peer is a connection, written by its own task through a bounded queue (a
    /// slow client loses messages, it never stalls the others).
    Tcp(Mutex<Vec<(SocketAddr, tokio::sync::mpsc::Sender<Vec<u8>>)>>),
}

struct Link {
    socket: Transport,
    peers: Peers,
    seq: std::sync::atomic::AtomicU8,
    /// Stream intervals of this link (SET_MESSAGE_INTERVAL changes them; `None`: off).
    intervals: Mutex<Vec<(u32, Option<Duration>)>>,
    /// The last command per sender, for answering retries without running them twice.
    last_command: Mutex<Option<(RetryKey, tokio::time::Instant, mav::MavResult)>>,
}

/// The streams and their default intervals (ms), as PX4's defaults for a ground-station link:
/// HEARTBEAT, SYS_STATUS, GPS_RAW_INT, ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED,
/// GLOBAL_POSITION_INT, VFR_HUD, BATTERY_STATUS, HOME_POSITION, EXTENDED_SYS_STATE, NAMED_VALUE_FLOAT,
/// CURRENT_MODE.
pub const DEFAULT_INTERVALS: [(u32, u64); 13] = [
    (0, 1000),
    (1, 1000),
    (24, 200),
    (30, 50),
    (31, 200),
    (32, 200),
    (33, 100),
    (74, 200),
    (147, 1000),
    (242, 1000),
    (245, 1000),
    (251, 200),
    (436, 1000),
];

/// A command as a retry repeats it: sender, command id and the bits of its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct RetryKey {
    sender: (u32, u8),
    command: u32,
    params: [u32; 7],
}

/// State shared by every link: the parameter table (a plain mutex, held only to read or write a
/// value; the flight thread has its own copy of what it needs).
struct Shared {
    params: Mutex<ParamStore>,
}

impl Link {
    /// A link with no peers yet and the default stream intervals.
    fn new(socket: Transport) -> Self {
        Self {
            socket,
            peers: Peers::default(),
            seq: Default::default(),
            last_command: Mutex::new(None),
            intervals: Mutex::new(
                DEFAULT_INTERVALS
                    .iter()
                    .map(|&(id, ms)| (id, Some(Duration::from_millis(ms))))
                    .collect(),
            ),
        }
    }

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
        match &self.socket {
            Transport::Udp(socket) => {
                if let Err(e) = socket.send_to(&bytes, to).await {
                    tracing::debug!("send to {to}: {e}");
                }
            }
            Transport::Tcp(clients) => {
                let tx = clients
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .iter()
                    .find(|c| c.0 == to)
                    .map(|c| c.1.clone());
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

/// Serves the links until `cancel` fires.
pub async fn serve(
    links: Vec<UdpLinkConfig>,
    tcp_servers: Vec<SocketAddr>,
    requests: Requests,
    snapshot: tokio::sync::watch::Receiver<Snapshot>,
    cancel: CancellationToken,
) -> std::io::Result<Vec<SocketAddr>> {
    let mut bound = Vec::new();
    let mut tasks = tokio::task::JoinSet::new();
    let shared = Arc::new(Shared {
        params: Mutex::new(ParamStore::default()),
    });
    for cfg in links {
        let socket = UdpSocket::bind(cfg.bind).await?;
        bound.push(socket.local_addr()?);
        let link = Arc::new(Link::new(Transport::Udp(socket)));
        if let Some(p) = cfg.peer {
            link.peers.add(p);
        }
        tasks.spawn(receive(
            link.clone(),
            shared.clone(),
            requests.clone(),
            snapshot.clone(),
            cancel.clone(),
        ));
        tasks.spawn(stream(link, snapshot.clone(), cancel.clone()));
    }
    for bind in tcp_servers {
        let listener = tokio::net::TcpListener::bind(bind).await?;
        bound.push(listener.local_addr()?);
        let link = Arc::new(Link::new(Transport::Tcp(Mutex::new(Vec::new()))));
        tasks.spawn(tcp_accept(
            listener,
            link.clone(),
            shared.clone(),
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

async fn tcp_accept(
    listener: tokio::net::TcpListener,
    link: Arc<Link>,
    shared: Arc<Shared>,
    requests: Requests,
    snapshot: tokio::sync::watch::Receiver<Snapshot>,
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
        if let Transport::Tcp(clients) = &link.socket {
            clients
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push((peer, tx));
        }
        link.peers.add(peer);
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
        let (link, shared, requests, snapshot, cancel) = (
            link.clone(),
            shared.clone(),
            requests.clone(),
            snapshot.clone(),
            cancel.clone(),
        );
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
                while let Some((header, msg)) = next_frame(&mut buf) {
                    handle(&link, &shared, &requests, &snapshot, header, msg, peer).await;
                }
                if buf.len() > 64 * 1024 {
                    buf.clear(); // a peer that sends only garbage
                }
            }
            link.peers.remove(peer);
            if let Transport::Tcp(clients) = &link.socket {
                clients
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .retain(|c| c.0 != peer);
            }
        });
    }
}

/// Takes the next CRC-valid frame off the front of a TCP byte stream, skipping garbage; `None`
/// when no complete frame is there yet.
fn next_frame(buf: &mut Vec<u8>) -> Option<(MavHeader, MavMessage)> {
    loop {
        let start = buf.iter().position(|&b| b == 0xFD || b == 0xFE)?;
        buf.drain(..start);
        if buf.len() < 3 {
            return None;
        }
        let len = usize::from(buf[1]);
        let total = if buf[0] == 0xFD {
            12 + len + if buf[2] & 1 != 0 { 13 } else { 0 }
        } else {
            8 + len
        };
        if buf.len() < total {
            return None;
        }
        let parsed = mavlink::MavlinkReader::new(&buf[..total]).read_any_message::<MavMessage>();
        match parsed {
            Ok(m) => {
                buf.drain(..total);
                return Some(m);
            }
            // Not a frame after all (or a bad CRC, or an unknown id): resynchronise one byte on.
            Err(_) => {
                buf.drain(..1);
            }
        }
    }
}

async fn receive(
    link: Arc<Link>,
    shared: Arc<Shared>,
    requests: Requests,
    snapshot: tokio::sync::watch::Receiver<Snapshot>,
    cancel: CancellationToken,
) {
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
        link.peers.add(from);
        let mut reader = mavlink::MavlinkReader::new(&buf[..n]);
        // Every CRC-valid frame of the datagram; garbage and unknown ids are skipped by the reader.
        while let Ok((header, msg)) = reader.read_any_message::<MavMessage>() {
            handle(&link, &shared, &requests, &snapshot, header, msg, from).await;
        }
    }
}

fn targets_us(system: u8, component: u8) -> bool {
    (system == 0 || system == SYSTEM_ID) && (component == 0 || component == COMPONENT_ID)
}

/// The request a command asks for: `Err` with the immediate answer when it is not one.
/// `home_alt`: the home's altitude above mean sea level, m (NAV_TAKEOFF's param 7 is AMSL, as in
/// PX4; NaN asks for MIS_TAKEOFF_ALT above home).
fn command_request(
    command: mav::MavCmd,
    p: &[f32; 7],
    home_alt: Option<f64>,
) -> Result<Request, mav::MavResult> {
    Ok(match command {
        mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
            if p[0] > 0.5 {
                Request::Arm {
                    force: (p[1] - 2989.0).abs() < 0.5,
                }
            } else {
                Request::Disarm {
                    force: (p[1] - 21196.0).abs() < 0.5,
                }
            }
        }
        mav::MavCmd::MAV_CMD_NAV_TAKEOFF => {
            let amsl = f64::from(p[6]);
            let altitude = match (amsl.is_finite(), home_alt) {
                (false, _) => f64::NAN,
                (true, Some(h)) if amsl > h => amsl - h,
                (true, _) => return Err(mav::MavResult::MAV_RESULT_DENIED),
            };
            Request::Takeoff { altitude }
        }
        mav::MavCmd::MAV_CMD_NAV_LAND => Request::Land,
        mav::MavCmd::MAV_CMD_DO_SET_STANDARD_MODE => {
            let want = p[0];
            FlightMode::ALL
                .into_iter()
                .find(|m| {
                    want.is_finite()
                        && standard_mode(*m) as u32 as f32 == want
                        && standard_mode(*m) != mav::MavStandardMode::MAV_STANDARD_MODE_NON_STANDARD
                })
                .map(Request::SetMode)
                .ok_or(mav::MavResult::MAV_RESULT_DENIED)?
        }
        mav::MavCmd::MAV_CMD_DO_SET_MODE => {
            let (main, sub) = (p[1], p[2]);
            if !(main.is_finite() && sub.is_finite()) {
                return Err(mav::MavResult::MAV_RESULT_DENIED);
            }
            FlightMode::from_px4(main as u8, sub as u8)
                .map(Request::SetMode)
                .ok_or(mav::MavResult::MAV_RESULT_DENIED)?
        }
        _ => return Err(mav::MavResult::MAV_RESULT_UNSUPPORTED),
    })
}

// GET_MESSAGE_INTERVAL is superseded by REQUEST_MESSAGE(MESSAGE_INTERVAL) but still sent.
#[allow(clippy::too_many_arguments, deprecated)]
async fn handle_command(
    link: &Link,
    requests: &Requests,
    snapshot: &tokio::sync::watch::Receiver<Snapshot>,
    header: &MavHeader,
    command: mav::MavCmd,
    p: [f32; 7],
    from: SocketAddr,
) {
    // A retry (same sender, command and parameters within a second) is answered, not run again.
    let key = RetryKey {
        sender: (header.system_id, header.component_id),
        command: command as u32,
        params: p.map(f32::to_bits),
    };
    let now = tokio::time::Instant::now();
    let previous = *link.last_command.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((k, at, result)) = previous
        && k == key
        && now - at < Duration::from_secs(1)
    {
        ack(link, header, command, result, from).await;
        return;
    }
    if command == mav::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
        || command == mav::MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL
    {
        let id = if p[0].is_finite() && p[0] >= 0.0 {
            p[0] as u32
        } else {
            u32::MAX
        };
        let default = DEFAULT_INTERVALS
            .iter()
            .find(|d| d.0 == id)
            .map(|d| Duration::from_millis(d.1));
        let (result, reply) = {
            let mut table = link.intervals.lock().unwrap_or_else(|e| e.into_inner());
            match table.iter_mut().find(|(i, _)| *i == id) {
                None => (mav::MavResult::MAV_RESULT_UNSUPPORTED, None),
                Some(entry) if command == mav::MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => {
                    (mav::MavResult::MAV_RESULT_ACCEPTED, Some(entry.1))
                }
                Some(entry) => {
                    let us = p[1];
                    if !us.is_finite() || (us < 0.0 && (us + 1.0).abs() > 0.5) {
                        (mav::MavResult::MAV_RESULT_DENIED, None)
                    } else {
                        // -1: off; 0: the default; otherwise the interval, at most 100 Hz.
                        entry.1 = if us < 0.0 {
                            None
                        } else if us == 0.0 {
                            default
                        } else {
                            Some(Duration::from_micros(us as u64).max(Duration::from_millis(10)))
                        };
                        (mav::MavResult::MAV_RESULT_ACCEPTED, Some(entry.1))
                    }
                }
            }
        };
        ack(link, header, command, result, from).await;
        if let Some(interval) = reply {
            let m = MavMessage::MESSAGE_INTERVAL(mav::MESSAGE_INTERVAL_DATA {
                interval_us: interval.map_or(-1, |d| d.as_micros().min(i32::MAX as u128) as i32),
                message_id: id as u16,
            });
            link.send_to(&m, from).await;
        }
        return;
    }
    if command == mav::MavCmd::MAV_CMD_REQUEST_MESSAGE {
        let id = p[0];
        if (id - 435.0).abs() < 0.5 {
            // AVAILABLE_MODES: param 2 is the 1-based index, 0 for all.
            let which = p[1];
            let msgs: Vec<MavMessage> = if !which.is_finite() || which < 0.5 {
                (0..FlightMode::ALL.len())
                    .filter_map(available_mode)
                    .collect()
            } else {
                available_mode(which as usize - 1).into_iter().collect()
            };
            let result = if msgs.is_empty() {
                mav::MavResult::MAV_RESULT_DENIED
            } else {
                mav::MavResult::MAV_RESULT_ACCEPTED
            };
            ack(link, header, command, result, from).await;
            for m in msgs {
                link.send_to(&m, from).await;
            }
            return;
        }
        let reply = if (id - 148.0).abs() < 0.5 {
            Some(autopilot_version())
        } else if (id - 436.0).abs() < 0.5 {
            Some(current_mode(&snapshot.borrow()))
        } else if (id - 242.0).abs() < 0.5 {
            home_position(&snapshot.borrow())
        } else {
            None
        };
        let result = if reply.is_some() {
            mav::MavResult::MAV_RESULT_ACCEPTED
        } else {
            mav::MavResult::MAV_RESULT_UNSUPPORTED
        };
        ack(link, header, command, result, from).await;
        if let Some(m) = reply {
            link.send_to(&m, from).await;
        }
        return;
    }
    let home_alt = snapshot.borrow().home.map(|h| h.alt_m);
    let (result, reason) = match command_request(command, &p, home_alt) {
        Err(r) => (r, None),
        Ok(r) => run_request(requests, r).await,
    };
    *link.last_command.lock().unwrap_or_else(|e| e.into_inner()) = Some((key, now, result));
    ack(link, header, command, result, from).await;
    if let Some(why) = reason {
        link.broadcast(&statustext(mav::MavSeverity::MAV_SEVERITY_WARNING, &why))
            .await;
    }
    if result == mav::MavResult::MAV_RESULT_ACCEPTED {
        announce(link, snapshot).await;
    }
}

#[allow(clippy::too_many_arguments)]
async fn handle(
    link: &Link,
    shared: &Shared,
    requests: &Requests,
    snapshot: &tokio::sync::watch::Receiver<Snapshot>,
    header: MavHeader,
    msg: MavMessage,
    from: SocketAddr,
) {
    match msg {
        MavMessage::COMMAND_LONG(c) if targets_us(c.target_system, c.target_component) => {
            let p = [
                c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
            ];
            handle_command(link, requests, snapshot, &header, c.command, p, from).await;
        }
        MavMessage::COMMAND_INT(c) if targets_us(c.target_system, c.target_component) => {
            let p = [
                c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
            ];
            handle_command(link, requests, snapshot, &header, c.command, p, from).await;
        }
        // SET_MODE is deprecated in favour of DO_SET_MODE, but QGroundControl and pymavlink send it.
        #[allow(deprecated)]
        MavMessage::SET_MODE(m) if m.target_system == SYSTEM_ID => {
            let main = ((m.custom_mode >> 16) & 0xff) as u8;
            let sub = ((m.custom_mode >> 24) & 0xff) as u8;
            if let Some(mode) = FlightMode::from_px4(main, sub)
                && run_request(requests, Request::SetMode(mode)).await.0
                    == mav::MavResult::MAV_RESULT_ACCEPTED
            {
                announce(link, snapshot).await;
            }
        }
        MavMessage::PARAM_REQUEST_LIST(r) if targets_us(r.target_system, r.target_component) => {
            let all: Vec<MavMessage> = {
                let store = shared.params.lock().unwrap_or_else(|e| e.into_inner());
                (0..store.len())
                    .filter_map(|i| param_value(&store, i))
                    .collect()
            };
            for m in all {
                link.send_to(&m, from).await;
            }
        }
        MavMessage::PARAM_REQUEST_READ(r) if targets_us(r.target_system, r.target_component) => {
            let name = r
                .param_id
                .to_str()
                .unwrap_or("")
                .trim_end_matches('\0')
                .to_owned();
            let reply = {
                let store = shared.params.lock().unwrap_or_else(|e| e.into_inner());
                let index = if r.param_index >= 0 {
                    Some(r.param_index as usize)
                } else {
                    store.index_of(&name)
                };
                index.and_then(|i| param_value(&store, i))
            };
            match reply {
                Some(m) => link.send_to(&m, from).await,
                None => {
                    link.send_to(
                        &param_error(
                            &header,
                            &name,
                            r.param_index,
                            mav::MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST,
                        ),
                        from,
                    )
                    .await
                }
            }
        }
        MavMessage::PARAM_SET(r) if targets_us(r.target_system, r.target_component) => {
            let name = r
                .param_id
                .to_str()
                .unwrap_or("")
                .trim_end_matches('\0')
                .to_owned();
            let is_int = r.param_type == mav::MavParamType::MAV_PARAM_TYPE_INT32;
            let set = shared.params.lock().unwrap_or_else(|e| e.into_inner()).set(
                &name,
                r.param_value,
                is_int,
            );
            match set {
                Ok((index, value)) => {
                    let _ = run_request(
                        requests,
                        Request::Param {
                            index,
                            value: value.as_f64(),
                        },
                    )
                    .await;
                    let m = param_value(
                        &shared.params.lock().unwrap_or_else(|e| e.into_inner()),
                        index,
                    );
                    if let Some(m) = m {
                        link.broadcast(&m).await;
                    }
                }
                Err(why) => {
                    let error = match why {
                        ParamRefusal::DoesNotExist => {
                            mav::MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST
                        }
                        ParamRefusal::OutOfRange => {
                            mav::MavParamError::MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
                        }
                        ParamRefusal::TypeMismatch => {
                            mav::MavParamError::MAV_PARAM_ERROR_TYPE_MISMATCH
                        }
                    };
                    link.send_to(&param_error(&header, &name, -1, error), from)
                        .await;
                    // And the value that stands, as PX4 answers a refused set.
                    let m = {
                        let store = shared.params.lock().unwrap_or_else(|e| e.into_inner());
                        store.index_of(&name).and_then(|i| param_value(&store, i))
                    };
                    if let Some(m) = m {
                        link.send_to(&m, from).await;
                    }
                }
            }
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
            let now = snapshot.borrow().t;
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

fn param_value(store: &ParamStore, index: usize) -> Option<MavMessage> {
    let (name, value) = store.get(index)?;
    Some(MavMessage::PARAM_VALUE(mav::PARAM_VALUE_DATA {
        param_value: value.encode(),
        param_count: store.len() as u16,
        param_index: index as u16,
        param_id: name.into(),
        param_type: match value {
            ParamValue::Int(_) => mav::MavParamType::MAV_PARAM_TYPE_INT32,
            ParamValue::Real(_) => mav::MavParamType::MAV_PARAM_TYPE_REAL32,
        },
    }))
}

fn param_error(to: &MavHeader, name: &str, index: i16, error: mav::MavParamError) -> MavMessage {
    MavMessage::PARAM_ERROR(mav::PARAM_ERROR_DATA {
        param_index: index,
        target_system: to.system_id as u8,
        target_component: to.component_id,
        param_id: name.into(),
        error,
    })
}

fn statustext(severity: mav::MavSeverity, text: &str) -> MavMessage {
    let mut t: String = text.chars().take(50).collect();
    while t.len() > 50 {
        t.pop();
    }
    MavMessage::STATUSTEXT(mav::STATUSTEXT_DATA {
        severity,
        text: t.as_str().into(),
        id: 0,
        chunk_seq: 0,
    })
}

fn home_position(s: &Snapshot) -> Option<MavMessage> {
    let h = s.home?;
    Some(MavMessage::HOME_POSITION(mav::HOME_POSITION_DATA {
        latitude: (h.lat_deg * 1e7).round() as i32,
        longitude: (h.lon_deg * 1e7).round() as i32,
        altitude: (h.alt_m * 1000.0).round() as i32,
        q: [1.0, 0.0, 0.0, 0.0],
        ..mav::HOME_POSITION_DATA::DEFAULT
    }))
}

/// A heartbeat on every arm and mode change: sent once the flight thread has published the state
/// that includes the change (its next snapshot, within a tick or two).
async fn announce(link: &Link, snapshot: &tokio::sync::watch::Receiver<Snapshot>) {
    let mut rx = snapshot.clone();
    rx.mark_unchanged();
    let _ = tokio::time::timeout(Duration::from_millis(100), rx.changed()).await;
    let (hb, cm) = {
        let s = rx.borrow();
        (heartbeat(&s), current_mode(&s))
    };
    link.broadcast(&hb).await;
    link.broadcast(&cm).await;
}

async fn run_request(requests: &Requests, r: Request) -> (mav::MavResult, Option<String>) {
    let Some(rx) = requests.send(r) else {
        return (mav::MavResult::MAV_RESULT_TEMPORARILY_REJECTED, None);
    };
    match tokio::time::timeout(Duration::from_millis(400), rx).await {
        Ok(Ok(Outcome::Accepted)) => (mav::MavResult::MAV_RESULT_ACCEPTED, None),
        Ok(Ok(Outcome::Denied(why))) => {
            tracing::info!("{why}");
            (mav::MavResult::MAV_RESULT_DENIED, Some(why))
        }
        _ => (mav::MavResult::MAV_RESULT_TEMPORARILY_REJECTED, None),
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

/// The standard mode of ours (the standard-modes protocol), where there is one.
fn standard_mode(m: FlightMode) -> mav::MavStandardMode {
    match m {
        FlightMode::Position => mav::MavStandardMode::MAV_STANDARD_MODE_POSITION_HOLD,
        FlightMode::Hold => mav::MavStandardMode::MAV_STANDARD_MODE_NON_STANDARD,
        FlightMode::Takeoff => mav::MavStandardMode::MAV_STANDARD_MODE_TAKEOFF,
        FlightMode::Land => mav::MavStandardMode::MAV_STANDARD_MODE_LAND,
    }
}

fn available_mode(index: usize) -> Option<MavMessage> {
    let m = *FlightMode::ALL.get(index)?;
    Some(MavMessage::AVAILABLE_MODES(mav::AVAILABLE_MODES_DATA {
        custom_mode: m.custom_mode(),
        properties: mav::MavModeProperty::empty(),
        number_modes: FlightMode::ALL.len() as u8,
        mode_index: index as u8 + 1,
        standard_mode: standard_mode(m),
        mode_name: m.name().into(),
    }))
}

fn current_mode(s: &Snapshot) -> MavMessage {
    MavMessage::CURRENT_MODE(mav::CURRENT_MODE_DATA {
        custom_mode: s.mode.custom_mode(),
        intended_custom_mode: s.mode.custom_mode(),
        standard_mode: standard_mode(s.mode),
    })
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

/// The streamed messages that are due (`due(id)` says so, per message id), from one snapshot.
fn telemetry(s: &Snapshot, mut due: impl FnMut(u32) -> bool) -> Vec<MavMessage> {
    let mut out = Vec::with_capacity(4);
    let ms = (s.t * 1000.0) as u32;
    let e = &s.estimate;
    // The fuselage is the vehicle's attitude (the camera and payload ride on it).
    let (roll, pitch, yaw) = e.q_fp.euler_angles();
    if due(30) {
        out.push(MavMessage::ATTITUDE(mav::ATTITUDE_DATA {
            time_boot_ms: ms,
            roll: roll as f32,
            pitch: pitch as f32,
            yaw: yaw as f32,
            rollspeed: e.rates_fp[0] as f32,
            pitchspeed: e.rates_fp[1] as f32,
            yawspeed: e.rates_fp[2] as f32,
        }));
    }
    if due(33)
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
    {
        let (w, x, y, z) = (e.q_fp.w, e.q_fp.i, e.q_fp.j, e.q_fp.k);
        if due(31) {
            out.push(MavMessage::ATTITUDE_QUATERNION(
                mav::ATTITUDE_QUATERNION_DATA {
                    time_boot_ms: ms,
                    q1: w as f32,
                    q2: x as f32,
                    q3: y as f32,
                    q4: z as f32,
                    rollspeed: e.rates_fp[0] as f32,
                    pitchspeed: e.rates_fp[1] as f32,
                    yawspeed: e.rates_fp[2] as f32,
                    repr_offset_q: [0.0; 4],
                },
            ));
            if due(32) {
                out.push(MavMessage::LOCAL_POSITION_NED(
                    mav::LOCAL_POSITION_NED_DATA {
                        time_boot_ms: ms,
                        x: e.position[0] as f32,
                        y: e.position[1] as f32,
                        z: e.position[2] as f32,
                        vx: e.velocity[0] as f32,
                        vy: e.velocity[1] as f32,
                        vz: e.velocity[2] as f32,
                    },
                ));
                if due(74) {
                    out.push(MavMessage::VFR_HUD(mav::VFR_HUD_DATA {
                        airspeed: e.velocity.xy().norm() as f32,
                        groundspeed: e.velocity.xy().norm() as f32,
                        alt: s.position().map_or(0.0, |p| p.alt_m) as f32,
                        climb: -e.velocity[2] as f32,
                        heading: yaw.to_degrees().rem_euclid(360.0) as i16,
                        throttle: (s.throttle * 100.0).clamp(0.0, 100.0) as u16,
                    }));
                }
            }
        }
        // The TGP has no place in the standard messages: its attitude and the joint angles go
        // out as NAMED_VALUE_FLOAT (degrees), which QGroundControl's and pymavlink's tools plot.
        let (tr, tp, _) = e.q_tgp.euler_angles();
        if due(251) {
            for (name, v) in [
                ("tgp_roll", tr),
                ("tgp_pitch", tp),
                ("jnt_roll", e.joint[0]),
                ("jnt_pitch", e.joint[1]),
            ] {
                out.push(MavMessage::NAMED_VALUE_FLOAT(mav::NAMED_VALUE_FLOAT_DATA {
                    time_boot_ms: ms,
                    value: v.to_degrees() as f32,
                    name: name.into(),
                }));
            }
        }
    }
    if due(24)
        && let Some(g) = s.gnss
    {
        out.push(MavMessage::GPS_RAW_INT(mav::GPS_RAW_INT_DATA {
            time_usec: g.t.as_micros(),
            lat: (g.position.lat_deg * 1e7).round() as i32,
            lon: (g.position.lon_deg * 1e7).round() as i32,
            alt: (g.position.alt_m * 1000.0).round() as i32,
            eph: (g.h_acc * 100.0).clamp(0.0, 65534.0) as u16,
            epv: (g.v_acc * 100.0).clamp(0.0, 65534.0) as u16,
            vel: (g.velocity_ned.xy().norm() * 100.0) as u16,
            cog: (g.velocity_ned[1]
                .atan2(g.velocity_ned[0])
                .to_degrees()
                .rem_euclid(360.0)
                * 100.0) as u16,
            fix_type: mav::GpsFixType::GPS_FIX_TYPE_3D_FIX,
            satellites_visible: g.satellites,
            h_acc: (g.h_acc * 1000.0) as u32,
            v_acc: (g.v_acc * 1000.0) as u32,
            vel_acc: (g.s_acc * 1000.0) as u32,
            ..mav::GPS_RAW_INT_DATA::DEFAULT
        }));
    }
    {
        if due(0) {
            out.push(heartbeat(s));
        }
        if due(436) {
            out.push(current_mode(s));
        }
        if due(242)
            && let Some(h) = home_position(s)
        {
            out.push(h);
        }
        let mut voltages = [u16::MAX; 10];
        voltages[0] = if s.battery_v.is_finite() {
            (s.battery_v * 1000.0) as u16
        } else {
            u16::MAX
        };
        if due(147) {
            out.push(MavMessage::BATTERY_STATUS(mav::BATTERY_STATUS_DATA {
                voltages,
                current_battery: if s.battery_a.is_finite() {
                    (s.battery_a * 100.0) as i16
                } else {
                    -1
                },
                current_consumed: -1,
                energy_consumed: -1,
                battery_remaining: -1,
                temperature: i16::MAX,
                battery_function: mav::MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
                mavtype: mav::MavBatteryType::MAV_BATTERY_TYPE_LIPO,
                ..mav::BATTERY_STATUS_DATA::DEFAULT
            }));
        }
        if due(245) {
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
            use mav::MavSysStatusSensor as S;
            let present = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
                | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
                | S::MAV_SYS_STATUS_SENSOR_3D_MAG
                | S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                | S::MAV_SYS_STATUS_SENSOR_GPS
                | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                | S::MAV_SYS_STATUS_AHRS
                | S::MAV_SYS_STATUS_PREARM_CHECK;
            let h = &s.sensors;
            let mut health = S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS;
            for (ok, bits) in [
                (
                    h.imu,
                    S::MAV_SYS_STATUS_SENSOR_3D_GYRO | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL,
                ),
                (h.mag, S::MAV_SYS_STATUS_SENSOR_3D_MAG),
                (h.baro, S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE),
                (h.gnss, S::MAV_SYS_STATUS_SENSOR_GPS),
                (e.healthy, S::MAV_SYS_STATUS_AHRS),
                // Armable (the pre-arm checks pass), and always healthy when armed.
                (e.healthy || s.armed, S::MAV_SYS_STATUS_PREARM_CHECK),
            ] {
                if ok {
                    health |= bits;
                }
            }
            if due(1) {
                out.push(MavMessage::SYS_STATUS(mav::SYS_STATUS_DATA {
                    onboard_control_sensors_present: present,
                    onboard_control_sensors_enabled: present,
                    onboard_control_sensors_health: health,
                    voltage_battery: if s.battery_v.is_finite() {
                        (s.battery_v * 1000.0) as u16
                    } else {
                        u16::MAX
                    },
                    current_battery: if s.battery_a.is_finite() {
                        (s.battery_a * 100.0) as i16
                    } else {
                        -1
                    },
                    battery_remaining: -1,
                    ..mav::SYS_STATUS_DATA::DEFAULT
                }));
            }
        }
    }
    out
}

async fn stream(
    link: Arc<Link>,
    snapshot: tokio::sync::watch::Receiver<Snapshot>,
    cancel: CancellationToken,
) {
    // A 100 Hz base tick; each message goes out when its interval has passed (wall clock:
    // telemetry is for people, whatever the simulator's speed).
    let mut every = tokio::time::interval(Duration::from_millis(10));
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut next: Vec<(u32, tokio::time::Instant)> = DEFAULT_INTERVALS
        .iter()
        .map(|&(id, _)| (id, tokio::time::Instant::now()))
        .collect();
    loop {
        tokio::select! {
            _ = cancel.cancelled() => return,
            _ = every.tick() => {}
        }
        let now = tokio::time::Instant::now();
        let intervals = link
            .intervals
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        let s = *snapshot.borrow();
        let due = |id: u32| {
            let Some(Some(d)) = intervals.iter().find(|e| e.0 == id).map(|e| e.1) else {
                return false;
            };
            match next.iter_mut().find(|e| e.0 == id) {
                Some(slot) if now >= slot.1 => {
                    // Keep the phase; after a long pause start again from now.
                    slot.1 = if now - slot.1 > d {
                        now + d
                    } else {
                        slot.1 + d
                    };
                    true
                }
                _ => false,
            }
        };
        for m in telemetry(&s, due) {
            link.broadcast(&m).await;
        }
    }
}
