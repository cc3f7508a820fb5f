//! Faults an emulator injects into what it sends: corrupt bytes, garbage between frames, frames
//! split across writes (the rest merged with the next frame), dropped frames or replies, and a
//! stall (nothing at all for a while). Counted per frame, so a given setting is deterministic.

use std::io::Write;

use serialport::TTYPort;

/// What to inject; 0 means never.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// Flip a bit in every n-th frame.
    pub corrupt_every: u32,
    /// Put garbage before every n-th frame.
    pub garbage_every: u32,
    /// Send every n-th frame in two writes, the second with the next frame.
    pub split_every: u32,
    /// Drop every n-th frame (or reply).
    pub drop_every: u32,
    /// Send nothing from `stall.0` to `stall.1` s of emulator time.
    pub stall: Option<(f64, f64)>,
}

/// Counters of what was sent and injected.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Sent {
    /// Frames handed to the writer.
    pub frames: u64,
    /// Frames corrupted.
    pub corrupted: u64,
    /// Frames dropped (injected or not writable).
    pub dropped: u64,
}

/// A writer that applies [`Faults`].
pub struct FaultyWriter {
    port: TTYPort,
    held: Vec<u8>,
    /// Counters.
    pub sent: Sent,
}

impl FaultyWriter {
    /// Writes to `port`.
    pub fn new(port: TTYPort) -> Self {
        Self {
            port,
            held: Vec::new(),
            sent: Sent::default(),
        }
    }

    /// Sends one frame at emulator time `t` under `faults`.
    pub fn frame(&mut self, t: f64, bytes: &[u8], faults: &Faults) {
        self.sent.frames += 1;
        let n = self.sent.frames;
        let every = |k: u32| k > 0 && n.is_multiple_of(u64::from(k));
        if faults.stall.is_some_and(|(a, b)| t >= a && t < b) || every(faults.drop_every) {
            self.sent.dropped += 1;
            return;
        }
        let mut out = std::mem::take(&mut self.held);
        if every(faults.garbage_every) {
            out.extend_from_slice(&[0x00, 0xFA, 0x55, 0xFF, 0xB5, 0xC8, 0x13]);
        }
        let start = out.len();
        out.extend_from_slice(bytes);
        if every(faults.corrupt_every) && bytes.len() > 2 {
            let i = start + bytes.len() / 2;
            out[i] ^= 0x10;
            self.sent.corrupted += 1;
        }
        if every(faults.split_every) && bytes.len() > 1 {
            let cut = start + bytes.len() / 2;
            self.held = out.split_off(cut);
        }
        if self.port.write_all(&out).is_err() {
            // Nobody reads the other end (the driver is down): the bytes are lost, as on a wire.
            self.sent.dropped += 1;
            self.held.clear();
        }
    }
}
