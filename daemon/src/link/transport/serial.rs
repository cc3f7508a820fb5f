//! The serial link: a radio or a companion computer's UART, read through the resynchronising
//! framer and written from a bounded queue; a port that fails is reopened every second.

use super::*;

/// One serial link.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialLinkConfig {
    /// Device path.
    pub port: String,
    /// Baud rate.
    pub baud: u32,
    /// Which default stream rates it gets.
    pub kind: LinkKind,
}
pub(in crate::link) fn open_serial(
    cfg: &SerialLinkConfig,
) -> anyhow::Result<tokio_serial::SerialStream> {
    use anyhow::Context as _;
    use tokio_serial::SerialPortBuilderExt as _;
    tokio_serial::new(&cfg.port, cfg.baud)
        .open_native_async()
        .with_context(|| format!("serial link: cannot open {} at {} baud", cfg.port, cfg.baud))
}
/// A serial link: reads frames (the same resynchronising framer as TCP) and writes what the
/// link queues; a port that fails is reopened every second (a radio unplugged and back).
pub(in crate::link) async fn serial_link(
    cfg: SerialLinkConfig,
    mut port: Option<tokio_serial::SerialStream>,
    mut rx: tokio::sync::mpsc::Receiver<Vec<u8>>,
    link: Arc<Link>,
    shared: Arc<Shared>,
    cancel: CancellationToken,
) {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut buf: Vec<u8> = Vec::with_capacity(4096);
    let mut chunk = vec![0u8; 2048];
    loop {
        let Some(p) = port.as_mut() else {
            tokio::select! {
                _ = cancel.cancelled() => return,
                _ = tokio::time::sleep(Duration::from_secs(1)) => {}
            }
            match open_serial(&cfg) {
                Ok(p) => {
                    tracing::info!("serial link {}: reopened", cfg.port);
                    port = Some(p);
                }
                Err(e) => tracing::debug!("{e:#}"),
            }
            // Nothing can be written meanwhile: drop what queued up.
            while rx.try_recv().is_ok() {}
            continue;
        };
        tokio::select! {
            _ = cancel.cancelled() => return,
            r = p.read(&mut chunk) => match r {
                Ok(0) | Err(_) => {
                    tracing::warn!("serial link {}: lost, reopening", cfg.port);
                    port = None;
                    buf.clear();
                }
                Ok(n) => {
                    buf.extend_from_slice(&chunk[..n]);
                    while let Some(inbound) = next_frame(&mut buf) {
                        handle(&link, &shared, inbound, SERIAL_PEER).await;
                    }
                    if buf.len() > 64 * 1024 {
                        buf.clear();
                    }
                }
            },
            b = rx.recv() => match b {
                None => return,
                Some(bytes) => {
                    if p.write_all(&bytes).await.is_err() {
                        tracing::warn!("serial link {}: write failed, reopening", cfg.port);
                        port = None;
                    }
                }
            },
        }
    }
}
