//! How a link reaches its peers: the [`Transport`] (a UDP socket, a TCP server's connections, a
//! serial port) and the send side of a [`Link`] (encoding, signing, the telemetry log, one write
//! per transport); the UDP peer table (a sender is a peer by a valid frame, forgotten after
//! [`PEER_TIMEOUT`], at most [`MAX_PEERS`], one-off senders evicted first). The receive loops are
//! one file per transport: `udp`, `tcp`, `serial`.

use super::*;

mod serial;
mod tcp;
mod udp;

pub use serial::SerialLinkConfig;
pub(in crate::link) use serial::*;
pub(in crate::link) use tcp::*;
pub(in crate::link) use udp::*;

/// How long a peer that spoke to a link is served after its last valid frame (a ground
/// station sends a heartbeat a second; PX4 declares it lost after 10 s, as [`GCS_LOSS`]).
pub const PEER_TIMEOUT: Duration = Duration::from_secs(10);
/// The most peers a link serves at once (a UDP link's senders, a TCP server's connections).
pub const MAX_PEERS: usize = 16;
/// One peer: its address, when it last sent a valid frame (`None`: a peer for good — the
/// configured one, a serial port, a TCP connection until it closes), and whether it sent a
/// HEARTBEAT (a ground station or an API, as opposed to a one-off sender).
#[derive(Debug, Clone, Copy)]
pub(in crate::link) struct Peer {
    pub(in crate::link) addr: SocketAddr,
    pub(in crate::link) heard: Option<tokio::time::Instant>,
    pub(in crate::link) heartbeat: bool,
}
/// The peers of a link. A plain mutex: held only to copy or update, never across an await, and
/// the flight thread never touches it. A sender becomes a peer by a valid frame (CRC-checked,
/// signed where the link requires it), never by a datagram of garbage; it is forgotten after
/// [`PEER_TIMEOUT`] of silence; when the table is full a newcomer takes the place of the peer
/// heard longest ago, one that never sent a HEARTBEAT first — so junk and one-off senders can
/// never starve a ground station of telemetry.
#[derive(Debug, Default)]
pub(in crate::link) struct Peers(Mutex<Vec<Peer>>);
impl Peers {
    /// A peer for good (until [`Peers::remove`]).
    pub(in crate::link) fn add(&self, a: SocketAddr) {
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
    pub(in crate::link) fn heard(&self, a: SocketAddr, heartbeat: bool) {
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

    pub(in crate::link) fn remove(&self, a: SocketAddr) {
        self.0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|p| p.addr != a);
    }

    /// The peers served now.
    pub(in crate::link) fn all(&self) -> Vec<SocketAddr> {
        let now = tokio::time::Instant::now();
        let mut v = self.0.lock().unwrap_or_else(|e| e.into_inner());
        v.retain(|p| p.heard.is_none_or(|t| now - t < PEER_TIMEOUT));
        v.iter().map(|p| p.addr).collect()
    }
}
/// Makes room in a full table: drops the peer heard longest ago of those that never sent a
/// HEARTBEAT, else of those that did; peers for good stay. Whether a place was freed.
pub(in crate::link) fn evict(v: &mut Vec<Peer>) -> bool {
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
pub(in crate::link) enum Transport {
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
pub(in crate::link) struct TcpClient {
    pub(in crate::link) addr: SocketAddr,
    pub(in crate::link) tx: tokio::sync::mpsc::Sender<Vec<u8>>,
    pub(in crate::link) heard: Option<tokio::time::Instant>,
    pub(in crate::link) close: CancellationToken,
}
/// The peer address of a serial link (it has one peer: whatever is on the wire).
pub(in crate::link) const SERIAL_PEER: SocketAddr =
    SocketAddr::new(std::net::IpAddr::V4(std::net::Ipv4Addr::UNSPECIFIED), 0);
impl Link {
    /// A link with no peers yet and the default stream intervals of its kind.
    pub(in crate::link) fn new(
        index: usize,
        system_id: u8,
        socket: Transport,
        kind: LinkKind,
    ) -> Self {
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
    pub(in crate::link) fn with_tlog(
        mut self,
        tlog: Option<&(std::path::PathBuf, u64)>,
        transport: &str,
    ) -> Self {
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
    pub(in crate::link) fn with_signing(mut self, signing: Option<&SigningSetup>) -> Self {
        if let Some(s) = signing {
            self.security = s.security.get(self.index).copied().unwrap_or_default();
            self.signer = Some(s.signer.clone());
        }
        self
    }

    pub(in crate::link) fn encode(&self, msg: &MavMessage) -> Vec<u8> {
        use mavlink::Message as _;
        let mut buf = self.encode_unsigned(msg);
        self.sign(&mut buf, MavMessage::extra_crc(msg.message_id()));
        buf
    }

    /// The frame of `msg`, not signed (to patch before [`Link::sign`]).
    pub(in crate::link) fn encode_unsigned(&self, msg: &MavMessage) -> Vec<u8> {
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
    pub(in crate::link) fn sign(&self, frame: &mut Vec<u8>, crc_extra: u8) {
        if self.security.signing != signing::SigningMode::Off
            && let Some(s) = &self.signer
        {
            s.sign(frame, self.index as u8, crc_extra);
        }
    }

    pub(in crate::link) async fn send_to(&self, msg: &MavMessage, to: SocketAddr) {
        let bytes = self.encode(msg);
        self.send_bytes(bytes, to).await;
    }

    pub(in crate::link) async fn send_bytes(&self, bytes: Vec<u8>, to: SocketAddr) {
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

    pub(in crate::link) async fn broadcast(&self, msg: &MavMessage) {
        for p in self.peers.all() {
            self.send_to(msg, p).await;
        }
    }
}
