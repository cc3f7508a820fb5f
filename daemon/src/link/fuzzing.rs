//! The MAVLink inbound path for the fuzz targets (`fuzz/`) and their regression tests: bytes into
//! one link — frame parsing, every message handler and protocol state machine (commands,
//! parameters, missions, logs, gimbal, offboard, signing), routing — with a flight thread that
//! answers the requests with the real flight loop (commander, pre-arm checks), as `t3d` does.

use std::net::SocketAddr;
use std::sync::Arc;

use mavlink::Message as _;
use tokio_util::sync::CancellationToken;

use super::{Link, LinkKind, LinkSetup, Shared, Transport, decode, handle, shared_state};
use crate::runtime::{FlightLoop, channels, initial_snapshot};
use mavlink::dialects::common::MavMessage;

/// Where the frames come from (answers go there: the discard port).
const FROM: SocketAddr = SocketAddr::new(std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST), 9);

/// One link and a flight thread, ready for bytes.
pub struct Harness {
    rt: tokio::runtime::Runtime,
    link: Arc<Link>,
    shared: Option<Arc<Shared>>,
    cancel: CancellationToken,
    flight: Option<std::thread::JoinHandle<()>>,
    ids: &'static [u32],
}

impl Harness {
    /// A harness (a current-thread runtime, a UDP link on loopback, the flight thread).
    ///
    /// # Panics
    /// When the runtime or the loopback socket cannot be made (the fuzz machine is broken).
    #[allow(clippy::expect_used)] // no input from outside: the machine itself is at fault
    pub fn new() -> Self {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("a tokio runtime");
        let (requests, snapshot, flight) = channels(initial_snapshot());
        let vehicle = t3_config::Vehicle::default();
        let setup = LinkSetup {
            watchdog: None,
            joint_travel: [
                vehicle.joint.roll_travel_deg.to_radians(),
                vehicle.joint.pitch_travel_deg.to_radians(),
            ],
            identity: t3_config::daemon::Identity::Px4,
            system_id: 1,
            params: crate::params::defaults(),
            state_dir: None,
            lists: Vec::new(),
            log_dir: None,
            tlog: None,
            signing: None,
        };
        let cancel = CancellationToken::new();
        let (shared, link) = rt.block_on(async {
            let shared = shared_state(&setup, requests, snapshot, &cancel);
            let socket = tokio::net::UdpSocket::bind("127.0.0.1:0")
                .await
                .expect("a loopback UDP socket");
            let link = Arc::new(Link::new(0, 1, Transport::Udp(socket), LinkKind::Gcs));
            link.peers.add(FROM);
            let _ = shared.links.set(vec![link.clone()]);
            (shared, link)
        });
        let fl_vehicle = vehicle.clone();
        let flight = std::thread::spawn(move || {
            let mut fl = FlightLoop::new(&fl_vehicle);
            while let Ok(env) = flight.requests.recv() {
                let outcome = fl.request(env.request);
                let _ = env.reply.send(outcome);
            }
        });
        let ids = message_ids();
        Self {
            rt,
            link,
            shared: Some(shared),
            cancel,
            flight: Some(flight),
            ids,
        }
    }

    /// Feeds raw bytes: every CRC-valid frame in them is handled.
    pub fn feed_raw(&self, bytes: &[u8]) {
        let Some(shared) = &self.shared else { return };
        self.rt.block_on(async {
            let mut reader = mavlink::MavlinkReader::new(bytes);
            while let Ok(raw) = reader.read_any_raw_message::<MavMessage>() {
                if let Some(inbound) = decode(raw) {
                    handle(&self.link, shared, inbound, FROM).await;
                }
            }
        });
    }

    /// The fuzz target's input: a script of frames built with the right CRC_EXTRA (so they get
    /// past the checksum to the handlers) and of raw byte runs. Each step: a tag byte; tag < 0xF0
    /// builds a MAVLink 2 frame — message id chosen by the next two bytes among the dialect's,
    /// system and component ids, a payload length and that many payload bytes; a tag ≥ 0xF0 feeds
    /// the next `tag & 0x0F` × 16 bytes as they are.
    pub fn feed_script(&self, data: &[u8]) {
        let mut i = 0;
        let mut seq = 0u8;
        let mut frames = Vec::new();
        while i < data.len() {
            let tag = data[i];
            i += 1;
            if tag >= 0xF0 {
                let n = (usize::from(tag & 0x0F) * 16).min(data.len() - i);
                frames.extend_from_slice(&data[i..i + n]);
                i += n;
                continue;
            }
            let take = |i: &mut usize, n: usize| -> &[u8] {
                let end = (*i + n).min(data.len());
                let s = &data[*i..end];
                *i = end;
                s
            };
            let sel = take(&mut i, 2);
            let sel = usize::from(sel.first().copied().unwrap_or(0))
                | usize::from(sel.get(1).copied().unwrap_or(0)) << 8;
            let Some(&id) = self.ids.get(sel % self.ids.len().max(1)) else {
                return;
            };
            let ids = take(&mut i, 2);
            let (sys, comp) = (
                ids.first().copied().unwrap_or(255),
                ids.get(1).copied().unwrap_or(190),
            );
            let len = usize::from(take(&mut i, 1).first().copied().unwrap_or(0));
            let payload = take(&mut i, len);
            frames.extend_from_slice(&frame(id, sys, comp, seq, payload));
            seq = seq.wrapping_add(1);
        }
        self.feed_raw(&frames);
    }
}

impl Default for Harness {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for Harness {
    fn drop(&mut self) {
        self.cancel.cancel();
        // The requests' sender goes with the shared state: the flight thread's loop ends.
        self.shared = None;
        if let Some(f) = self.flight.take() {
            let _ = f.join();
        }
    }
}

/// The dialect's message ids (found once per process).
fn message_ids() -> &'static [u32] {
    static IDS: std::sync::OnceLock<Vec<u32>> = std::sync::OnceLock::new();
    IDS.get_or_init(|| {
        (0..=u32::from(u16::MAX))
            .filter(|id| MavMessage::default_message_from_id(*id).is_some())
            .collect()
    })
}

/// A MAVLink 2 frame of message `id` with `payload` (truncated to 255 bytes) and the right CRC.
pub fn frame(id: u32, sys: u8, comp: u8, seq: u8, payload: &[u8]) -> Vec<u8> {
    let payload = &payload[..payload.len().min(255)];
    let mut f = Vec::with_capacity(12 + payload.len());
    f.extend_from_slice(&[0xFD, payload.len() as u8, 0, 0, seq, sys, comp]);
    f.extend_from_slice(&id.to_le_bytes()[..3]);
    f.extend_from_slice(payload);
    let crc = mavlink::calculate_crc(&f[1..], MavMessage::extra_crc(id));
    f.extend_from_slice(&crc.to_le_bytes());
    f
}

/// A message as a script step of [`Harness::feed_script`] (for seeds of the corpus).
pub fn script_step(harness: &Harness, msg: &MavMessage, sys: u8, comp: u8) -> Vec<u8> {
    let id = msg.message_id();
    let sel = harness.ids.iter().position(|x| *x == id).unwrap_or(0) as u16;
    let mut payload = Vec::new();
    let mut buf = Vec::new();
    if mavlink::write_v2_msg(&mut buf, mavlink::MavHeader::default(), msg).is_ok()
        && buf.len() >= 12
    {
        payload.extend_from_slice(&buf[10..buf.len() - 2]);
    }
    let mut step = vec![0u8];
    step.extend_from_slice(&sel.to_le_bytes());
    step.extend_from_slice(&[sys, comp, payload.len() as u8]);
    step.extend_from_slice(&payload);
    step
}
