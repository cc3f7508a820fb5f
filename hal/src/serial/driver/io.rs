//! The port handling every driver shares: opening (8N1, or SBUS's 8E2), reading with a wait,
//! writing with a deadline, and the supervisor that reopens a failed port with back-off.

use super::prelude::*;

/// Why a driver's session with its device ended: the supervisor reopens the port, and the text
/// is the device's last error in its health report.
#[derive(Debug, thiserror::Error)]
pub(crate) enum DeviceError {
    /// The port did not open.
    #[error("cannot open {path} at {baud} baud: {source}")]
    Open {
        /// The port.
        path: String,
        /// Its speed.
        baud: u32,
        /// Why.
        source: tokio_serial::Error,
    },
    /// The port closed (unplugged).
    #[error("port closed")]
    Closed,
    /// Reading failed.
    #[error("read: {0}")]
    Read(std::io::Error),
    /// A write did not finish in time.
    #[error("write stalled for 100 ms")]
    WriteStalled,
    /// Writing failed.
    #[error("write: {0}")]
    Write(std::io::Error),
    /// The codec gave up on the stream.
    #[error("decode: {0}")]
    Decode(std::io::Error),
    /// A configured device fell silent.
    #[error("no {what} for {secs} s")]
    Silent {
        /// What did not come.
        what: &'static str,
        /// For how long.
        secs: f64,
    },
    /// The device did not answer its probe or a request.
    #[error("no answer to {0}")]
    NoAnswer(String),
    /// The device answered, but not as it should.
    #[error("{0}")]
    Protocol(String),
}

impl From<&str> for DeviceError {
    fn from(s: &str) -> Self {
        Self::Protocol(s.to_owned())
    }
}

pub(crate) async fn open_port(path: &str, baud: u32) -> Result<SerialStream, DeviceError> {
    open_framed(path, baud, false).await
}

/// Opens a port 8N1, or 8E2 (`even_two_stop`, SBUS's framing).
pub(crate) async fn open_framed(
    path: &str,
    baud: u32,
    even_two_stop: bool,
) -> Result<SerialStream, DeviceError> {
    use tokio_serial::SerialPortBuilderExt as _;
    let b = tokio_serial::new(path, baud);
    let b = if even_two_stop {
        b.parity(tokio_serial::Parity::Even)
            .stop_bits(tokio_serial::StopBits::Two)
    } else {
        b
    };
    b.open_native_async().map_err(|source| DeviceError::Open {
        path: path.to_owned(),
        baud,
        source,
    })
}

/// Reads more bytes into `buf`, waiting at most `wait`; `Ok(false)` on timeout.
pub(crate) async fn fill(
    port: &mut SerialStream,
    buf: &mut BytesMut,
    wait: Duration,
) -> Result<bool, DeviceError> {
    match tokio::time::timeout(wait, port.read_buf(buf)).await {
        Err(_) => Ok(false),
        Ok(Ok(0)) => Err(DeviceError::Closed),
        Ok(Ok(_)) => Ok(true),
        Ok(Err(e)) => Err(DeviceError::Read(e)),
    }
}

pub(crate) async fn send(port: &mut SerialStream, bytes: &[u8]) -> Result<(), DeviceError> {
    match tokio::time::timeout(Duration::from_millis(100), port.write_all(bytes)).await {
        Err(_) => Err(DeviceError::WriteStalled),
        Ok(Err(e)) => Err(DeviceError::Write(e)),
        Ok(Ok(())) => Ok(()),
    }
}

/// A streaming codec's count of the frames it threw away (bad checksums, unsupported ones).
pub(crate) trait Corrupt {
    fn corrupt(&self) -> u64;
}

impl Corrupt for vn::Decoder {
    fn corrupt(&self) -> u64 {
        self.stats.crc_errors + self.stats.unsupported
    }
}
impl Corrupt for ubx::Decoder {
    fn corrupt(&self) -> u64 {
        self.stats.checksum_errors
    }
}
impl Corrupt for nmea::Decoder {
    fn corrupt(&self) -> u64 {
        self.bad
    }
}
impl Corrupt for crsf::Decoder {
    fn corrupt(&self) -> u64 {
        self.stats.crc_errors
    }
}
impl Corrupt for sbus::Decoder {
    fn corrupt(&self) -> u64 {
        0
    }
}

/// What a receive loop does when no byte comes.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Silence {
    /// How long one read waits.
    pub(crate) wait: Duration,
    /// After this long without a byte the session ends (`None`: silence is normal, e.g. a
    /// receiver whose transmitter is off: the RC-loss timer acts on the missing frames).
    pub(crate) limit: Option<Duration>,
    /// What is missing, for the error.
    pub(crate) what: &'static str,
    /// Each silent wait counts as a timeout in the health report (else only the last).
    pub(crate) count_each: bool,
}

/// A receiver talks only while its transmitter is on: silence is not an error (the flight
/// core's RC-loss timer acts on the missing frames).
pub(crate) const SILENT_OK: Silence = Silence {
    wait: Duration::from_millis(500),
    limit: None,
    what: "RC frame",
    count_each: false,
};

/// Whether a session goes on after a frame.
pub(crate) enum Flow {
    /// Next frame.
    Go,
    /// The flight side is gone: end the session.
    Stop,
}

/// The receive loop of every streaming device (the IMUs, GNSS, RC): read with a wait, count the
/// silence and end the session after its limit, decode every complete frame and hand it to
/// `frame`, and report the frames the codec threw away.
pub(crate) async fn receive<D, F>(
    port: &mut SerialStream,
    buf: &mut BytesMut,
    decoder: &mut D,
    health: &Health,
    silence: Silence,
    mut frame: F,
) -> Result<(), DeviceError>
where
    D: tokio_util::codec::Decoder<Error = std::io::Error> + Corrupt,
    F: FnMut(D::Item) -> Flow,
{
    let mut silent = Duration::ZERO;
    let mut corrupt_seen = 0;
    loop {
        if fill(port, buf, silence.wait).await? {
            silent = Duration::ZERO;
        } else {
            silent += silence.wait;
            if silence.count_each {
                health.timeout();
            }
            if let Some(limit) = silence.limit
                && silent >= limit
            {
                if !silence.count_each {
                    health.timeout();
                }
                return Err(DeviceError::Silent {
                    what: silence.what,
                    secs: limit.as_secs_f64(),
                });
            }
            continue;
        }
        while let Some(f) = decoder.decode(buf).map_err(DeviceError::Decode)? {
            if let Flow::Stop = frame(f) {
                return Ok(());
            }
        }
        let c = decoder.corrupt();
        health.corrupt(c - corrupt_seen);
        corrupt_seen = c;
    }
}

/// A device's probe: `tries` times, send `request` and read for `window` until `answer` holds
/// for a decoded frame; whether it did.
pub(crate) async fn probe<D, A>(
    port: &mut SerialStream,
    buf: &mut BytesMut,
    decoder: &mut D,
    request: &[&[u8]],
    window: Duration,
    mut answer: A,
) -> Result<bool, DeviceError>
where
    D: tokio_util::codec::Decoder<Error = std::io::Error>,
    A: FnMut(&D::Item) -> bool,
{
    for _ in 0..5 {
        for r in request {
            send(port, r).await?;
        }
        let deadline = tokio::time::Instant::now() + window;
        while tokio::time::Instant::now() < deadline {
            fill(port, buf, Duration::from_millis(50)).await?;
            while let Some(f) = decoder.decode(buf).map_err(DeviceError::Decode)? {
                if answer(&f) {
                    return Ok(true);
                }
            }
        }
    }
    Ok(false)
}

/// Runs `session` on the port again and again: reopening after a failure with back-off.
pub(crate) async fn supervise<F, Fut>(health: Arc<Health>, path: String, baud: u32, session: F)
where
    F: FnMut(SerialStream) -> Fut,
    Fut: std::future::Future<Output = Result<(), DeviceError>>,
{
    supervise_framed(health, path, baud, false, session).await;
}

pub(crate) async fn supervise_framed<F, Fut>(
    health: Arc<Health>,
    path: String,
    baud: u32,
    even_two_stop: bool,
    mut session: F,
) where
    F: FnMut(SerialStream) -> Fut,
    Fut: std::future::Future<Output = Result<(), DeviceError>>,
{
    let mut backoff = Duration::from_millis(100);
    loop {
        match open_framed(&path, baud, even_two_stop).await {
            Ok(port) => {
                health.set_connected(true);
                let began = tokio::time::Instant::now();
                if let Err(e) = session(port).await {
                    health.error(e);
                }
                health.set_connected(false);
                if began.elapsed() > Duration::from_secs(5) {
                    backoff = Duration::from_millis(100);
                }
            }
            Err(e) => health.error(e),
        }
        tokio::time::sleep(backoff).await;
        backoff = (backoff * 2).min(Duration::from_secs(2));
        health.reconnect();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_read_as_the_health_report_shows_them() {
        let silent = DeviceError::Silent {
            what: "data",
            secs: 3.0,
        };
        assert_eq!(silent.to_string(), "no data for 3 s");
        assert_eq!(
            DeviceError::NoAnswer("FW_VERSION".into()).to_string(),
            "no answer to FW_VERSION"
        );
        assert_eq!(DeviceError::Closed.to_string(), "port closed");
        assert_eq!(
            DeviceError::WriteStalled.to_string(),
            "write stalled for 100 ms"
        );
        assert_eq!(DeviceError::from("odd").to_string(), "odd");
    }
}
