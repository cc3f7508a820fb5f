//! Pseudo-terminal pairs: the emulator owns the master, the driver opens the slave by path — the
//! same code path as a real `/dev/ttyUSB0`. Each port is also reachable through a stable symlink
//! (as `/dev/serial/by-id/…` is), so a port can be unplugged (the pair closed) and plugged back
//! (a new pair behind the same link).

use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use serialport::{SerialPort, TTYPort};

/// One end of an emulated device's cable.
pub struct Pty {
    master: TTYPort,
    // Held open so the slave side stays up while the driver closes and reopens it.
    _slave: TTYPort,
    pts: PathBuf,
}

impl Pty {
    /// A new pair.
    pub fn new() -> io::Result<Self> {
        let (mut master, slave) =
            TTYPort::pair().map_err(|e| io::Error::other(format!("pty pair: {e}")))?;
        let pts = slave
            .name()
            .map(PathBuf::from)
            .ok_or_else(|| io::Error::other("pty without a name"))?;
        master
            .set_timeout(Duration::from_millis(5))
            .map_err(|e| io::Error::other(e.to_string()))?;
        Ok(Self {
            master,
            _slave: slave,
            pts,
        })
    }

    /// The slave's path (`/dev/pts/N`).
    pub fn pts(&self) -> &Path {
        &self.pts
    }

    /// Points `link` at this pair's slave (replacing what it pointed at).
    pub fn link(&self, link: &Path) -> io::Result<()> {
        let tmp = link.with_extension("new");
        let _ = std::fs::remove_file(&tmp);
        std::os::unix::fs::symlink(&self.pts, &tmp)?;
        std::fs::rename(&tmp, link)
    }

    /// A second handle on the master, for writing from another thread; its writes give up
    /// after `timeout` when nobody reads the slave (so an emulator never blocks on a dead driver).
    pub fn writer(&self, timeout: Duration) -> io::Result<TTYPort> {
        let mut w = self
            .master
            .try_clone_native()
            .map_err(|e| io::Error::other(e.to_string()))?;
        w.set_timeout(timeout)
            .map_err(|e| io::Error::other(e.to_string()))?;
        Ok(w)
    }

    /// Reads what the driver wrote; `Ok(0)` when nothing came within 5 ms.
    pub fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self.master.read(buf) {
            Ok(n) => Ok(n),
            Err(e)
                if e.kind() == io::ErrorKind::TimedOut || e.kind() == io::ErrorKind::WouldBlock =>
            {
                Ok(0)
            }
            Err(e) => Err(e),
        }
    }

    /// Writes to the driver.
    pub fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.master.write_all(bytes)
    }
}
