//! MAVLink telemetry logs (`.tlog`), one per link: every frame received and sent, each preceded
//! by its time — microseconds since the Unix epoch, a big-endian `u64` — the format MAVProxy and
//! QGroundControl write and pymavlink's `mavutil.mavlink_connection("FILE.tlog")` reads.
//!
//! The links hand frames to a writer thread through a bounded queue: a link task never waits on
//! the disk. A full queue drops the frame (counted; the count is logged when the file closes).
//! The writer flushes whenever the queue runs empty, so a crash loses at most what was queued.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};

/// Frames the queue holds before it drops (a few seconds of a busy link).
const QUEUE: usize = 4096;

/// One link's telemetry log.
#[derive(Debug)]
pub struct Tlog {
    tx: SyncSender<(u64, Vec<u8>)>,
    dropped: Arc<AtomicU64>,
    path: PathBuf,
}

impl Tlog {
    /// Starts `DIR/STAMP_NAME.tlog` (STAMP: the UTC date and time now; `_2`, `_3`… after the
    /// name when that file exists) and its writer, which stops writing once the file reaches
    /// `max_bytes`.
    pub fn start(dir: &Path, name: &str, max_bytes: u64) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let stamp = crate::flight_log::file_stamp(now_us() as f64 * 1e-6);
        // A second start within the same second: STAMP_NAME_2.tlog, and so on.
        let mut n = 1;
        let (path, file) = loop {
            let path = if n == 1 {
                dir.join(format!("{stamp}_{name}.tlog"))
            } else {
                dir.join(format!("{stamp}_{name}_{n}.tlog"))
            };
            match std::fs::OpenOptions::new()
                .create_new(true)
                .write(true)
                .open(&path)
            {
                Ok(f) => break (path, f),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && n < 100 => n += 1,
                Err(e) => return Err(e),
            }
        };
        let (tx, rx) = std::sync::mpsc::sync_channel::<(u64, Vec<u8>)>(QUEUE);
        let dropped = Arc::new(AtomicU64::new(0));
        let dropped_w = dropped.clone();
        let shown = path.clone();
        std::thread::Builder::new()
            .name(format!("tlog-{name}"))
            .spawn(move || {
                let mut out = std::io::BufWriter::new(file);
                let mut written = 0u64;
                let mut full = false;
                while let Ok(first) = rx.recv() {
                    let mut next = Some(first);
                    while let Some((t, frame)) = next {
                        let n = 8 + frame.len() as u64;
                        if written + n > max_bytes {
                            if !full {
                                tracing::warn!(
                                    "{}: size limit reached, not written further",
                                    shown.display()
                                );
                                full = true;
                            }
                        } else if out
                            .write_all(&t.to_be_bytes())
                            .and_then(|()| out.write_all(&frame))
                            .is_err()
                        {
                            tracing::error!(
                                "{}: write failed; telemetry log stopped",
                                shown.display()
                            );
                            return;
                        } else {
                            written += n;
                        }
                        next = rx.try_recv().ok();
                    }
                    let _ = out.flush();
                }
                let _ = out.flush();
                let lost = dropped_w.load(Ordering::Relaxed);
                if lost > 0 {
                    tracing::warn!("{}: {lost} frames dropped (queue full)", shown.display());
                }
            })?;
        Ok(Self { tx, dropped, path })
    }

    /// Records a frame (received or sent) now.
    pub fn record(&self, frame: &[u8]) {
        match self.tx.try_send((now_us(), frame.to_vec())) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
            Err(TrySendError::Disconnected(_)) => {}
        }
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Frames dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// The wall clock, µs since the Unix epoch (a tlog's time base).
#[allow(clippy::disallowed_methods)] // a telemetry log is stamped with the wall clock
fn now_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// Reads a tlog back: (time µs, frame bytes) per record; stops at a truncated record. The
/// frames are split by their MAVLink lengths (v1 `0xFE`, v2 `0xFD` with the signature flag).
pub fn read(bytes: &[u8]) -> Vec<(u64, &[u8])> {
    let mut out = Vec::new();
    let mut i = 0;
    while i + 8 + 3 <= bytes.len() {
        let mut t = [0u8; 8];
        t.copy_from_slice(&bytes[i..i + 8]);
        let f = &bytes[i + 8..];
        let len = usize::from(f[1]);
        let total = match f[0] {
            0xFD => 12 + len + if f[2] & 1 != 0 { 13 } else { 0 },
            0xFE => 8 + len,
            _ => break,
        };
        if f.len() < total {
            break;
        }
        out.push((u64::from_be_bytes(t), &f[..total]));
        i += 8 + total;
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn frames_are_stamped_and_read_back_in_order() {
        let dir = std::env::temp_dir().join(format!("t3-tlog-unit-{}", std::process::id()));
        let log = Tlog::start(&dir, "udp0", u64::MAX).unwrap();
        let path = log.path().to_owned();
        // v2: STX, len 2, flags ×2, seq, sys, comp, id ×3, payload ×2, CRC ×2.
        let v2 = [0xFD, 2, 0, 0, 7, 1, 1, 0, 0, 0, 9, 9, 0xAA, 0xBB];
        let v1 = [0xFE, 1, 3, 255, 190, 0, 5, 0x11, 0x22];
        log.record(&v2);
        log.record(&v1);
        drop(log);
        // The writer flushes when its queue runs empty and when the sender goes.
        let mut bytes = Vec::new();
        for _ in 0..100 {
            bytes = std::fs::read(&path).unwrap();
            if bytes.len() == 2 * 8 + v2.len() + v1.len() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        let recs = read(&bytes);
        assert_eq!(recs.len(), 2);
        assert_eq!(recs[0].1, &v2[..]);
        assert_eq!(recs[1].1, &v1[..]);
        assert!(recs[0].0 <= recs[1].0);
        // This century, in microseconds.
        assert!(recs[0].0 > 1_600_000_000_000_000, "{}", recs[0].0);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
