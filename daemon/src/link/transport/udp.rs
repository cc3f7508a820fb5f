//! The UDP receive loop: every CRC-valid frame of each datagram, handled in order (a datagram
//! may carry several).

use super::*;

pub(in crate::link) async fn receive(
    link: Arc<Link>,
    shared: Arc<Shared>,
    cancel: CancellationToken,
) {
    let Transport::Udp(socket) = &link.socket else {
        return;
    };
    let mut buf = vec![0u8; 2048];
    loop {
        let (n, from) = tokio::select! {
            _ = cancel.cancelled() => return,
            r = socket.recv_from(&mut buf) => match r {
                Ok(x) => x,
                Err(e) => { tracing::debug!("recv: {e}"); continue; }
            },
        };
        let mut reader = mavlink::MavlinkReader::new(&buf[..n]);
        // Every CRC-valid frame of the datagram; garbage and unknown ids are skipped by the reader.
        while let Ok(raw) = reader.read_any_raw_message::<MavMessage>() {
            if let Some(inbound) = decode(raw) {
                handle(&link, &shared, inbound, from).await;
            }
        }
    }
}
