//! Per-device health counters, shared between a driver task and whoever reports them.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// What a driver counts. All relaxed atomics: counters for reports, not for synchronisation.
#[derive(Debug, Default)]
pub struct Health {
    connected: AtomicBool,
    ready: AtomicBool,
    frames: AtomicU64,
    corrupt: AtomicU64,
    timeouts: AtomicU64,
    reconnects: AtomicU64,
    dropped: AtomicU64,
    last_error: std::sync::Mutex<Option<String>>,
}

/// A copy of the counters at one moment.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct HealthSnapshot {
    /// The port is open.
    pub connected: bool,
    /// The device answered its start-up probe and is configured.
    pub ready: bool,
    /// Good frames received.
    pub frames: u64,
    /// Corrupt frames (bad CRC or checksum) and skipped garbage.
    pub corrupt: u64,
    /// Replies that did not come in time.
    pub timeouts: u64,
    /// Times the port was reopened.
    pub reconnects: u64,
    /// Samples dropped because the flight thread did not take them.
    pub dropped: u64,
    /// The last error, for reports.
    pub last_error: Option<String>,
}

impl Health {
    /// A new, shared set of counters.
    pub fn shared() -> Arc<Self> {
        Arc::new(Self::default())
    }
    pub(crate) fn set_connected(&self, v: bool) {
        self.connected.store(v, Ordering::Relaxed);
        if !v {
            self.ready.store(false, Ordering::Relaxed);
        }
    }
    pub(crate) fn set_ready(&self) {
        self.ready.store(true, Ordering::Relaxed);
    }
    pub(crate) fn frame(&self) {
        self.frames.fetch_add(1, Ordering::Relaxed);
    }
    pub(crate) fn corrupt(&self, n: u64) {
        if n > 0 {
            self.corrupt.fetch_add(n, Ordering::Relaxed);
        }
    }
    pub(crate) fn timeout(&self) {
        self.timeouts.fetch_add(1, Ordering::Relaxed);
    }
    pub(crate) fn reconnect(&self) {
        self.reconnects.fetch_add(1, Ordering::Relaxed);
    }
    pub(crate) fn drop_sample(&self) {
        self.dropped.fetch_add(1, Ordering::Relaxed);
    }
    pub(crate) fn error(&self, e: impl ToString) {
        if let Ok(mut g) = self.last_error.lock() {
            *g = Some(e.to_string());
        }
    }
    /// Whether the device answered its probe and is configured.
    pub fn is_ready(&self) -> bool {
        self.ready.load(Ordering::Relaxed)
    }
    /// The counters now.
    pub fn snapshot(&self) -> HealthSnapshot {
        HealthSnapshot {
            connected: self.connected.load(Ordering::Relaxed),
            ready: self.ready.load(Ordering::Relaxed),
            frames: self.frames.load(Ordering::Relaxed),
            corrupt: self.corrupt.load(Ordering::Relaxed),
            timeouts: self.timeouts.load(Ordering::Relaxed),
            reconnects: self.reconnects.load(Ordering::Relaxed),
            dropped: self.dropped.load(Ordering::Relaxed),
            last_error: self.last_error.lock().ok().and_then(|g| g.clone()),
        }
    }
}
