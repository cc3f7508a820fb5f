//! The MAVLink log-transfer service (LOG_REQUEST_LIST → LOG_ENTRY, LOG_REQUEST_DATA → LOG_DATA,
//! LOG_ERASE, LOG_REQUEST_END) over the flight-log directory, as QGroundControl's log download
//! page uses it.

use super::*;

/// The logs, oldest first (their names are dates), with their sizes and times.
async fn list(dir: &std::path::Path) -> Vec<(std::path::PathBuf, u32, u32)> {
    let Ok(mut rd) = tokio::fs::read_dir(dir).await else {
        return Vec::new();
    };
    let mut out = Vec::new();
    while let Ok(Some(e)) = rd.next_entry().await {
        let p = e.path();
        if p.extension().is_none_or(|x| x != "ulg") {
            continue;
        }
        let Ok(m) = e.metadata().await else { continue };
        let time = m
            .modified()
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map_or(0, |d| d.as_secs() as u32);
        out.push((p, m.len().min(u64::from(u32::MAX)) as u32, time));
    }
    out.sort();
    out
}

/// LOG_* messages.
pub(super) async fn handle(link: &Link, shared: &Shared, msg: MavMessage, from: SocketAddr) {
    let Some(dir) = shared.log_dir.clone() else {
        return;
    };
    match msg {
        MavMessage::LOG_REQUEST_LIST(r)
            if shared.targets_us(r.target_system, r.target_component) =>
        {
            let logs = list(&dir).await;
            let n = logs.len() as u16;
            if logs.is_empty() {
                let m = MavMessage::LOG_ENTRY(mav::LOG_ENTRY_DATA::DEFAULT);
                link.send_to(&m, from).await;
                return;
            }
            let last = r.end.min(n);
            for (k, (_, size, time)) in logs.iter().enumerate() {
                let id = k as u16 + 1;
                if id < r.start.max(1) || id > last {
                    continue;
                }
                let m = MavMessage::LOG_ENTRY(mav::LOG_ENTRY_DATA {
                    time_utc: *time,
                    size: *size,
                    id,
                    num_logs: n,
                    last_log_num: n,
                });
                link.send_to(&m, from).await;
            }
        }
        MavMessage::LOG_REQUEST_DATA(r)
            if shared.targets_us(r.target_system, r.target_component) =>
        {
            let logs = list(&dir).await;
            let Some((path, _, _)) = usize::from(r.id)
                .checked_sub(1)
                .and_then(|i| logs.get(i))
                .cloned()
            else {
                return;
            };
            // The transfer runs on its own task, on this link's shared handle.
            let Some(link2) = shared.links.get().and_then(|l| l.get(link.index)).cloned() else {
                return;
            };
            let id = r.id;
            let task = tokio::spawn(async move {
                let Ok(bytes) = tokio::fs::read(&path).await else {
                    return;
                };
                let start = (r.ofs as usize).min(bytes.len());
                let end = start.saturating_add(r.count as usize).min(bytes.len());
                let mut ofs = start;
                let mut sent = 0u32;
                loop {
                    let n = (end - ofs).min(90);
                    let mut data = [0u8; 90];
                    data[..n].copy_from_slice(&bytes[ofs..ofs + n]);
                    let m = MavMessage::LOG_DATA(mav::LOG_DATA_DATA {
                        ofs: ofs as u32,
                        id,
                        count: n as u8,
                        data,
                    });
                    link2.send_to(&m, from).await;
                    ofs += n;
                    sent += 1;
                    // A short last packet (or an empty one past the end) ends the transfer.
                    if n < 90 || ofs >= end {
                        break;
                    }
                    // About 1 MB/s: a ground station on a radio link asks for less at a time.
                    if sent.is_multiple_of(16) {
                        tokio::time::sleep(Duration::from_millis(1)).await;
                    }
                }
            });
            let old = shared
                .log_stream
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .replace(task.abort_handle());
            if let Some(old) = old {
                old.abort();
            }
        }
        MavMessage::LOG_REQUEST_END(r)
            if shared.targets_us(r.target_system, r.target_component) =>
        {
            if let Some(t) = shared
                .log_stream
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .take()
            {
                t.abort();
            }
        }
        MavMessage::LOG_ERASE(r) if shared.targets_us(r.target_system, r.target_component) => {
            if shared.snap().armed {
                tracing::warn!("LOG_ERASE refused while armed");
                return;
            }
            for (p, _, _) in list(&dir).await {
                if let Err(e) = tokio::fs::remove_file(&p).await {
                    tracing::warn!("{}: {e}", p.display());
                }
            }
        }
        _ => {}
    }
}
