//! An emulated device's port: a pty behind a stable link, a thread that feeds what the driver
//! writes to the device's protocol, and the shared state the rig reads and writes. The port can be
//! unplugged (link gone, pair closed) and plugged back.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use crate::faults::{Faults, FaultyWriter, Sent};
use crate::pty::Pty;

/// A device protocol as the device sees it.
pub trait Protocol: Send + 'static {
    /// Bytes from the driver; `send` transmits a reply.
    fn on_bytes(&mut self, bytes: &[u8], t: f64, send: &mut dyn FnMut(&[u8]));
}

/// What the rig and the port thread share.
pub struct Shared<P> {
    /// The device.
    pub device: P,
    /// Faults injected into everything the device sends.
    pub faults: Faults,
    /// Emulator time, s (set by the rig).
    pub t: f64,
    writer: Option<FaultyWriter>,
    sent_before: Sent,
}

impl<P> Shared<P> {
    /// Sends a frame, through the faults, if the port is plugged in.
    pub fn send(&mut self, bytes: &[u8]) {
        let (t, faults) = (self.t, &self.faults);
        if let Some(w) = self.writer.as_mut() {
            w.frame(t, bytes, faults);
        }
    }

    /// What was sent so far (over every plug-in).
    pub fn sent(&self) -> Sent {
        let now = self.writer.as_ref().map(|w| w.sent).unwrap_or_default();
        Sent {
            frames: self.sent_before.frames + now.frames,
            corrupted: self.sent_before.corrupted + now.corrupted,
            dropped: self.sent_before.dropped + now.dropped,
        }
    }
}

/// The port of one emulated device.
pub struct Port<P> {
    link: PathBuf,
    shared: Arc<Mutex<Shared<P>>>,
    plugged: Mutex<Option<Plugged>>,
}

struct Plugged {
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<()>,
}

/// Locks, recovering from a poisoned lock (a panicked emulator thread must not take the rig
/// down with it).
pub fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl<P: Protocol> Port<P> {
    /// Plugs `device` in behind `link`.
    pub fn new(link: &Path, device: P) -> std::io::Result<Self> {
        let shared = Arc::new(Mutex::new(Shared {
            device,
            faults: Faults::default(),
            t: 0.0,
            writer: None,
            sent_before: Sent::default(),
        }));
        let port = Self {
            link: link.to_path_buf(),
            shared,
            plugged: Mutex::new(None),
        };
        port.plug()?;
        Ok(port)
    }

    /// The path the driver opens.
    pub fn path(&self) -> &Path {
        &self.link
    }

    /// The shared state.
    pub fn shared(&self) -> &Arc<Mutex<Shared<P>>> {
        &self.shared
    }

    /// Plugs the device (back) in: a new pty pair behind the same link.
    pub fn plug(&self) -> std::io::Result<()> {
        let mut plugged = lock(&self.plugged);
        if plugged.is_some() {
            return Ok(());
        }
        let mut pty = Pty::new()?;
        pty.link(&self.link)?;
        let writer = pty.writer(Duration::from_millis(2))?;
        lock(&self.shared).writer = Some(FaultyWriter::new(writer));
        let stop = Arc::new(AtomicBool::new(false));
        let shared = self.shared.clone();
        let thread = {
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("emu-port".into())
                .spawn(move || {
                    // The emulated device is hardware: a loaded test machine must not make it
                    // late (best effort: without the privilege it runs at normal priority).
                    let _ = t3_hal::realtime::fifo(crate::DEVICE_PRIORITY);
                    let mut buf = [0u8; 1024];
                    while !stop.load(Ordering::Relaxed) {
                        match pty.read(&mut buf) {
                            Ok(0) => {}
                            Ok(n) => {
                                let mut s = lock(&shared);
                                let t = s.t;
                                let mut replies: Vec<Vec<u8>> = Vec::new();
                                s.device
                                    .on_bytes(&buf[..n], t, &mut |b| replies.push(b.to_vec()));
                                for r in replies {
                                    s.send(&r);
                                }
                            }
                            // EIO while no driver has the slave open: wait for one.
                            Err(_) => std::thread::sleep(Duration::from_millis(5)),
                        }
                    }
                })?
        };
        *plugged = Some(Plugged { stop, thread });
        Ok(())
    }

    /// Unplugs the device: the link disappears and the pair closes, as a USB cable pulled out.
    pub fn unplug(&self) {
        if let Some(p) = lock(&self.plugged).take() {
            p.stop.store(true, Ordering::Relaxed);
            let _ = p.thread.join();
        }
        let _ = std::fs::remove_file(&self.link);
        let mut s = lock(&self.shared);
        if let Some(w) = s.writer.take() {
            let before = s.sent_before;
            s.sent_before = Sent {
                frames: before.frames + w.sent.frames,
                corrupted: before.corrupted + w.sent.corrupted,
                dropped: before.dropped + w.sent.dropped,
            };
        }
    }
}

impl<P> Drop for Port<P> {
    fn drop(&mut self) {
        if let Some(p) = lock(&self.plugged).take() {
            p.stop.store(true, Ordering::Relaxed);
            let _ = p.thread.join();
        }
        let _ = std::fs::remove_file(&self.link);
    }
}
