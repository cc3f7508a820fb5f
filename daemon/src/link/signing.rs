//! MAVLink 2 message signing (mavlink.io, "Message signing"): a 13-byte signature after the
//! CRC — the link id, a 48-bit timestamp (10 µs units since 2015-01-01 UTC) and the first 48 bits
//! of SHA-256(key ‖ header ‖ payload ‖ CRC ‖ link id ‖ timestamp).
//!
//! One [`Signer`] serves every link: it holds the key (from a file, or provisioned by
//! SETUP_SIGNING), our timestamp (never going back: the wall clock, the last one persisted, the
//! newest seen), and per (link, system, component, signature link id) the newest timestamp
//! accepted — a replayed frame carries an old one. [`Signer::check`] decides what a link lets in:
//!
//! * `off`: everything (signatures are not looked at);
//! * `sign`: unsigned frames, and signed ones whose signature is right and new;
//! * `require`: only rightly signed, new MAVLink 2 frames — and, unsigned, HEARTBEAT and
//!   RADIO_STATUS (the spec's allow-list, so a ground station without the key still sees the
//!   vehicle). A MAVLink 1 frame cannot carry a signature and is dropped unless allow-listed: it
//!   is no way around signing (CVE-2020-10283).
//!
//! The key never leaves this module: it is not printed (`Debug` hides it), logged or forwarded.

use std::collections::HashMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use sha2::Digest as _;

pub use t3_config::daemon::SigningMode;

/// Unsigned frames a link that requires signing still lets in: HEARTBEAT, RADIO_STATUS.
pub const ALLOW_UNSIGNED: [u32; 2] = [0, 109];

/// SETUP_SIGNING's message id.
pub const SETUP_SIGNING: u32 = 256;

/// The timestamp's epoch: 2015-01-01 00:00:00 UTC, Unix seconds.
const EPOCH_2015: u64 = 1_420_070_400;

/// A new stream may start at most this far behind our timestamp (one minute, in 10 µs).
const NEW_STREAM_SLACK: u64 = 60 * 100_000;

/// Why a frame was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// Unsigned on a link that requires signing.
    Unsigned,
    /// A MAVLink 1 frame on a link that requires signing.
    Mavlink1,
    /// The signature does not match (wrong key, altered frame) or no key is loaded.
    BadSignature,
    /// The timestamp is not newer than the stream's last (a replay), or a new stream starts
    /// too far in the past.
    Replayed,
}

/// Counters of dropped frames, for telemetry.
#[derive(Debug, Default)]
pub struct Counters {
    /// Unsigned where signing is required.
    pub unsigned: AtomicU64,
    /// MAVLink 1 where signing is required.
    pub mavlink1: AtomicU64,
    /// Wrong signature.
    pub bad_signature: AtomicU64,
    /// Replayed (old timestamp).
    pub replayed: AtomicU64,
}

impl Counters {
    /// All dropped frames.
    pub fn total(&self) -> u64 {
        [
            &self.unsigned,
            &self.mavlink1,
            &self.bad_signature,
            &self.replayed,
        ]
        .iter()
        .map(|c| c.load(Ordering::Relaxed))
        .sum()
    }
}

/// The signing state shared by the links.
pub struct Signer {
    key: Mutex<Option<[u8; 32]>>,
    /// Our timestamp (10 µs since 2015): the next one we sign with is above it.
    timestamp: AtomicU64,
    streams: Mutex<HashMap<(usize, u8, u8, u8), u64>>,
    /// Dropped frames by reason.
    pub counters: Counters,
}

impl std::fmt::Debug for Signer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Signer")
            .field("has_key", &self.has_key())
            .field("timestamp", &self.timestamp())
            .finish_non_exhaustive()
    }
}

/// The wall clock as a signing timestamp.
#[allow(clippy::disallowed_methods)] // signing timestamps are wall-clock time by the spec
pub fn now_timestamp() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| {
            (d.as_micros() / 10).saturating_sub(u128::from(EPOCH_2015) * 100_000) as u64
        })
}

fn sha48(key: &[u8; 32], signed_part: &[u8], link_id: u8, ts: &[u8]) -> [u8; 6] {
    let mut h = sha2::Sha256::new();
    h.update(key);
    h.update(signed_part);
    h.update([link_id]);
    h.update(ts);
    let d = h.finalize();
    let mut out = [0u8; 6];
    out.copy_from_slice(&d[..6]);
    out
}

/// The message id of a frame (v1 or v2), if it is one.
pub fn message_id(frame: &[u8]) -> Option<u32> {
    match frame.first()? {
        0xFE => frame.get(5).map(|&b| u32::from(b)),
        0xFD => {
            let b = frame.get(7..10)?;
            Some(u32::from_le_bytes([b[0], b[1], b[2], 0]))
        }
        _ => None,
    }
}

impl Signer {
    /// A signer with `key` (or none yet) whose timestamp starts at least at `persisted`.
    pub fn new(key: Option<[u8; 32]>, persisted: u64) -> Self {
        Self {
            key: Mutex::new(key),
            timestamp: AtomicU64::new(persisted.max(now_timestamp())),
            streams: Mutex::new(HashMap::new()),
            counters: Counters::default(),
        }
    }

    /// Is a key loaded?
    pub fn has_key(&self) -> bool {
        self.key.lock().unwrap_or_else(|e| e.into_inner()).is_some()
    }

    /// Our timestamp now (to persist).
    pub fn timestamp(&self) -> u64 {
        self.timestamp.load(Ordering::Relaxed)
    }

    /// Replaces the key (SETUP_SIGNING), or removes it (`None`); our timestamp moves up to
    /// `initial` if that is newer. The streams seen so far are forgotten.
    pub fn set_key(&self, key: Option<[u8; 32]>, initial: u64) {
        *self.key.lock().unwrap_or_else(|e| e.into_inner()) = key;
        self.timestamp.fetch_max(initial, Ordering::Relaxed);
        self.streams
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clear();
    }

    /// Signs an unsigned MAVLink 2 frame as link `link_id` (a v1 frame, or without a key: left
    /// as it is). `crc_extra` is the message's CRC_EXTRA: the CRC covers the signed flag.
    pub fn sign(&self, frame: &mut Vec<u8>, link_id: u8, crc_extra: u8) {
        let Some(key) = *self.key.lock().unwrap_or_else(|e| e.into_inner()) else {
            return;
        };
        if frame.first() != Some(&0xFD) || frame.len() < 12 || frame[2] & 1 != 0 {
            return;
        }
        let len = usize::from(frame[1]);
        if frame.len() != 12 + len {
            return;
        }
        frame[2] |= 1;
        let crc = mavlink::calculate_crc(&frame[1..10 + len], crc_extra);
        frame[10 + len..12 + len].copy_from_slice(&crc.to_le_bytes());
        let ts = self.next_timestamp();
        let ts_bytes = &ts.to_le_bytes()[..6];
        let sig = sha48(&key, &frame[..12 + len], link_id, ts_bytes);
        frame.push(link_id);
        frame.extend_from_slice(ts_bytes);
        frame.extend_from_slice(&sig);
    }

    fn next_timestamp(&self) -> u64 {
        let now = now_timestamp();
        // Strictly increasing, never behind the clock.
        let mut cur = self.timestamp.load(Ordering::Relaxed);
        loop {
            let next = cur.saturating_add(1).max(now);
            match self.timestamp.compare_exchange_weak(
                cur,
                next,
                Ordering::Relaxed,
                Ordering::Relaxed,
            ) {
                Ok(_) => return next,
                Err(seen) => cur = seen,
            }
        }
    }

    /// Whether link `link` (in `mode`) lets `frame` (CRC already checked) in; a dropped frame
    /// is counted.
    pub fn check(&self, link: usize, mode: SigningMode, frame: &[u8]) -> Result<(), Rejection> {
        let r = self.verdict(link, mode, frame);
        if let Err(why) = r {
            let c = match why {
                Rejection::Unsigned => &self.counters.unsigned,
                Rejection::Mavlink1 => &self.counters.mavlink1,
                Rejection::BadSignature => &self.counters.bad_signature,
                Rejection::Replayed => &self.counters.replayed,
            };
            c.fetch_add(1, Ordering::Relaxed);
        }
        r
    }

    fn verdict(&self, link: usize, mode: SigningMode, frame: &[u8]) -> Result<(), Rejection> {
        if mode == SigningMode::Off {
            return Ok(());
        }
        let allowed = message_id(frame).is_some_and(|id| ALLOW_UNSIGNED.contains(&id));
        match frame.first() {
            Some(0xFD) if frame.len() >= 12 && frame[2] & 1 != 0 => {}
            Some(0xFD) => {
                return if mode == SigningMode::Sign || allowed {
                    Ok(())
                } else {
                    Err(Rejection::Unsigned)
                };
            }
            _ => {
                return if mode == SigningMode::Sign || allowed {
                    Ok(())
                } else {
                    Err(Rejection::Mavlink1)
                };
            }
        }
        let len = usize::from(frame[1]);
        if frame.len() != 12 + len + 13 {
            return Err(Rejection::BadSignature);
        }
        let Some(key) = *self.key.lock().unwrap_or_else(|e| e.into_inner()) else {
            return Err(Rejection::BadSignature);
        };
        let body = &frame[..12 + len];
        let link_id = frame[12 + len];
        let ts_bytes = &frame[13 + len..19 + len];
        let sig = &frame[19 + len..25 + len];
        if sha48(&key, body, link_id, ts_bytes) != sig {
            return Err(Rejection::BadSignature);
        }
        let mut t = [0u8; 8];
        t[..6].copy_from_slice(ts_bytes);
        let ts = u64::from_le_bytes(t);
        let stream = (link, frame[5], frame[6], link_id);
        let mut streams = self.streams.lock().unwrap_or_else(|e| e.into_inner());
        match streams.get(&stream) {
            Some(&last) if ts <= last => return Err(Rejection::Replayed),
            None if ts.saturating_add(NEW_STREAM_SLACK) < self.timestamp() => {
                return Err(Rejection::Replayed);
            }
            _ => {}
        }
        streams.insert(stream, ts);
        self.timestamp.fetch_max(ts, Ordering::Relaxed);
        Ok(())
    }
}

/// Reads a key file: exactly 32 bytes, or 64 hexadecimal digits (whitespace around them
/// ignored); on Unix it must not be readable by group or others.
pub fn load_key(path: &std::path::Path) -> Result<[u8; 32], String> {
    let shown = path.display();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        let meta = std::fs::metadata(path).map_err(|e| format!("{shown}: {e}"))?;
        let mode = meta.permissions().mode() & 0o777;
        if mode & 0o077 != 0 {
            return Err(format!(
                "{shown}: mode {mode:03o} lets others read the signing key; chmod 600 it"
            ));
        }
    }
    let bytes = std::fs::read(path).map_err(|e| format!("{shown}: {e}"))?;
    if bytes.len() == 32 {
        let mut k = [0u8; 32];
        k.copy_from_slice(&bytes);
        return Ok(k);
    }
    let text = std::str::from_utf8(&bytes)
        .map(str::trim)
        .map_err(|_| format!("{shown}: neither 32 bytes nor 64 hexadecimal digits"))?;
    if text.len() != 64 {
        return Err(format!(
            "{shown}: neither 32 bytes nor 64 hexadecimal digits ({} bytes)",
            bytes.len()
        ));
    }
    let mut k = [0u8; 32];
    for (i, byte) in k.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&text[2 * i..2 * i + 2], 16)
            .map_err(|_| format!("{shown}: not hexadecimal"))?;
    }
    Ok(k)
}

/// Writes a key file atomically, readable by its owner only (64 hex digits and a newline).
pub fn store_key(path: &std::path::Path, key: &[u8; 32]) -> std::io::Result<()> {
    let mut text = String::with_capacity(65);
    for b in key {
        text.push_str(&format!("{b:02x}"));
    }
    text.push('\n');
    crate::persist::write_atomic_private(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use mavlink::Message as _;
    use mavlink::dialects::common::{self as mav, MavMessage};

    fn frame(seq: u8) -> (Vec<u8>, u8) {
        let cmd = MavMessage::COMMAND_LONG(mav::COMMAND_LONG_DATA {
            command: mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            param1: 1.0,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        });
        let mut buf = Vec::new();
        let header = mavlink::MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: seq,
        };
        mavlink::write_v2_msg(&mut buf, header, &cmd).unwrap();
        (buf, MavMessage::extra_crc(cmd.message_id()))
    }

    /// A frame we sign verifies with the mavlink crate's own verifier (another implementation
    /// of the spec); pymavlink's is the end-to-end test (tests/tests/signing.rs).
    #[test]
    fn what_we_sign_verifies_with_the_mavlink_crate() {
        let key = [7u8; 32];
        let s = Signer::new(Some(key), 0);
        let (mut f, extra) = frame(1);
        s.sign(&mut f, 3, extra);
        assert_eq!(f[2] & 1, 1);
        let mut reader = mavlink::MavlinkReader::new(&f[..]);
        let raw = reader.read_any_raw_message::<MavMessage>().unwrap();
        let mavlink::MAVLinkMessageRaw::V2(raw) = raw else {
            panic!("v2")
        };
        let data =
            mavlink::SigningData::from_config(mavlink::SigningConfig::new(key, 0, false, false));
        assert!(
            data.verify_signature(&raw),
            "the crate verifies our signature"
        );
        let wrong = mavlink::SigningData::from_config(mavlink::SigningConfig::new(
            [8u8; 32], 0, false, false,
        ));
        assert!(!wrong.verify_signature(&raw));
    }

    #[test]
    fn require_lets_in_only_the_right_key_once() {
        let key = [7u8; 32];
        let ours = Signer::new(Some(key), 0);
        let theirs = Signer::new(Some(key), 0);
        let (mut f, extra) = frame(1);
        theirs.sign(&mut f, 0, extra);
        assert_eq!(ours.check(0, SigningMode::Require, &f), Ok(()));
        // The same frame again: a replay.
        assert_eq!(
            ours.check(0, SigningMode::Require, &f),
            Err(Rejection::Replayed)
        );
        // Signed with another key.
        let other = Signer::new(Some([9u8; 32]), 0);
        let (mut g, _) = frame(2);
        other.sign(&mut g, 0, extra);
        assert_eq!(
            ours.check(0, SigningMode::Require, &g),
            Err(Rejection::BadSignature)
        );
        // Altered after signing.
        let (mut h, _) = frame(3);
        theirs.sign(&mut h, 0, extra);
        h[14] ^= 1;
        assert_eq!(
            ours.check(0, SigningMode::Require, &h),
            Err(Rejection::BadSignature)
        );
        // Unsigned: refused when required, let in when only signing.
        let (u, _) = frame(4);
        assert_eq!(
            ours.check(0, SigningMode::Require, &u),
            Err(Rejection::Unsigned)
        );
        assert_eq!(ours.check(0, SigningMode::Sign, &u), Ok(()));
        assert_eq!(ours.check(0, SigningMode::Off, &u), Ok(()));
        assert_eq!(ours.counters.total(), 4);
    }

    #[test]
    fn mavlink1_is_no_way_around_it_except_the_allow_list() {
        let s = Signer::new(Some([7u8; 32]), 0);
        let cmd = MavMessage::COMMAND_LONG(mav::COMMAND_LONG_DATA::default());
        let hb = MavMessage::HEARTBEAT(mav::HEARTBEAT_DATA::default());
        let header = mavlink::MavHeader::default();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        mavlink::write_v1_msg(&mut a, header, &cmd).unwrap();
        mavlink::write_v1_msg(&mut b, header, &hb).unwrap();
        assert_eq!(
            s.check(0, SigningMode::Require, &a),
            Err(Rejection::Mavlink1)
        );
        assert_eq!(s.check(0, SigningMode::Require, &b), Ok(()));
        assert_eq!(s.counters.mavlink1.load(Ordering::Relaxed), 1);
    }

    #[test]
    fn a_new_stream_from_long_ago_is_refused_and_streams_are_per_link() {
        let key = [7u8; 32];
        let ours = Signer::new(Some(key), 0);
        // A sender whose clock is two minutes behind ours.
        let old = Signer::new(Some(key), 0);
        old.timestamp
            .store(now_timestamp() - 120 * 100_000, Ordering::Relaxed);
        // (its next_timestamp would jump to now: sign by hand at the old time)
        let (mut f, extra) = frame(1);
        let len = usize::from(f[1]);
        f[2] |= 1;
        let crc = mavlink::calculate_crc(&f[1..10 + len], extra);
        f[10 + len..12 + len].copy_from_slice(&crc.to_le_bytes());
        let ts = (now_timestamp() - 120 * 100_000).to_le_bytes();
        let sig = sha48(&key, &f[..12 + len], 0, &ts[..6]);
        f.push(0);
        f.extend_from_slice(&ts[..6]);
        f.extend_from_slice(&sig);
        assert_eq!(
            ours.check(0, SigningMode::Require, &f),
            Err(Rejection::Replayed)
        );
        // A fresh frame passes on link 0 and, once, on link 1 too (streams are per link).
        let theirs = Signer::new(Some(key), 0);
        let (mut g, _) = frame(2);
        theirs.sign(&mut g, 0, extra);
        assert_eq!(ours.check(0, SigningMode::Require, &g), Ok(()));
        assert_eq!(ours.check(1, SigningMode::Require, &g), Ok(()));
        assert_eq!(
            ours.check(1, SigningMode::Require, &g),
            Err(Rejection::Replayed)
        );
    }

    #[test]
    fn key_files_are_private_and_read_back() {
        let dir = std::env::temp_dir().join(format!("t3-key-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("signing.key");
        let key: [u8; 32] = std::array::from_fn(|i| i as u8 * 7);
        store_key(&path, &key).unwrap();
        assert_eq!(load_key(&path).unwrap(), key);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
            let e = load_key(&path).unwrap_err();
            assert!(e.contains("chmod 600"), "{e}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
