//! The TCP server: each connection a peer (at most [`MAX_PEERS`]; a newcomer closes the one heard
//! from longest ago), read through the resynchronising framer, written by its own task through a
//! bounded queue (a slow client loses messages, it never stalls the others).

use super::*;

pub(in crate::link) async fn tcp_accept(
    listener: tokio::net::TcpListener,
    link: Arc<Link>,
    shared: Arc<Shared>,
    cancel: CancellationToken,
) {
    loop {
        let (stream, peer) = tokio::select! {
            _ = cancel.cancelled() => return,
            r = listener.accept() => match r {
                Ok(x) => x,
                Err(e) => { tracing::debug!("accept: {e}"); continue; }
            },
        };
        let _ = stream.set_nodelay(true);
        let (mut rd, mut wr) = stream.into_split();
        let (tx, mut rx) = tokio::sync::mpsc::channel::<Vec<u8>>(256);
        // Each connection is a peer; at most MAX_PEERS of them: a newcomer closes the one heard
        // from longest ago (idle connections first), so a ground station always gets in.
        let conn = cancel.child_token();
        if let Transport::Tcp(clients) = &link.socket {
            let mut c = clients.lock().unwrap_or_else(|e| e.into_inner());
            if c.len() >= MAX_PEERS
                && let Some(i) = (0..c.len()).min_by_key(|&i| c[i].heard)
            {
                let old = c.remove(i);
                tracing::info!(
                    "TCP: {} closed for {peer} ({MAX_PEERS} connections at most)",
                    old.addr
                );
                old.close.cancel();
                link.peers.remove(old.addr);
            }
            c.push(TcpClient {
                addr: peer,
                tx,
                heard: None,
                close: conn.clone(),
            });
        }
        link.peers.add(peer);
        let cancel = conn;
        let writer_cancel = cancel.clone();
        tokio::spawn(async move {
            use tokio::io::AsyncWriteExt;
            loop {
                let bytes = tokio::select! {
                    _ = writer_cancel.cancelled() => return,
                    b = rx.recv() => match b { Some(b) => b, None => return },
                };
                if wr.write_all(&bytes).await.is_err() {
                    return;
                }
            }
        });
        let (link, shared, cancel) = (link.clone(), shared.clone(), cancel.clone());
        tokio::spawn(async move {
            use tokio::io::AsyncReadExt;
            let mut buf: Vec<u8> = Vec::with_capacity(4096);
            let mut chunk = vec![0u8; 2048];
            loop {
                let n = tokio::select! {
                    _ = cancel.cancelled() => break,
                    r = rd.read(&mut chunk) => match r { Ok(0) | Err(_) => break, Ok(n) => n },
                };
                buf.extend_from_slice(&chunk[..n]);
                while let Some(inbound) = next_frame(&mut buf) {
                    if let Transport::Tcp(clients) = &link.socket
                        && let Some(c) = clients
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .iter_mut()
                            .find(|c| c.addr == peer)
                    {
                        c.heard = Some(tokio::time::Instant::now());
                    }
                    handle(&link, &shared, inbound, peer).await;
                }
                // One read's worth of work, then the other connections' turn.
                tokio::task::yield_now().await;
                if buf.len() > 64 * 1024 {
                    buf.clear(); // a peer that sends only garbage
                }
            }
            link.peers.remove(peer);
            if let Transport::Tcp(clients) = &link.socket {
                clients
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .retain(|c| c.addr != peer);
            }
        });
    }
}
