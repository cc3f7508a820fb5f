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

/// Sends bytes `ofs..ofs + count` of the log at `path` as LOG_DATA, reading what it sends as it
/// goes (a buffer of 16 packets: the memory of a transfer is bounded whatever the file's size
/// or the count asked for). A short last packet, or an empty one at or past the end, ends it.
async fn stream_log(
    link: &Link,
    path: &std::path::Path,
    id: u16,
    (ofs, count): (u32, u32),
    from: SocketAddr,
) -> std::io::Result<()> {
    use tokio::io::{AsyncReadExt, AsyncSeekExt};
    const CHUNK: usize = 90 * 16;
    let mut file = tokio::fs::File::open(path).await?;
    let len = file.metadata().await?.len();
    let start = u64::from(ofs).min(len);
    let end = start.saturating_add(u64::from(count)).min(len);
    file.seek(std::io::SeekFrom::Start(start)).await?;
    let mut buf = vec![0u8; CHUNK];
    let mut at = start;
    loop {
        let want = (end - at).min(CHUNK as u64) as usize;
        let mut got = 0;
        while got < want {
            let n = file.read(&mut buf[got..want]).await?;
            if n == 0 {
                break; // the file shrank (rotated or erased): what there is
            }
            got += n;
        }
        let mut sent = 0;
        loop {
            let n = (got - sent).min(90);
            let mut data = [0u8; 90];
            data[..n].copy_from_slice(&buf[sent..sent + n]);
            let m = MavMessage::LOG_DATA(mav::LOG_DATA_DATA {
                ofs: (at + sent as u64) as u32,
                id,
                count: n as u8,
                data,
            });
            link.send_to(&m, from).await;
            sent += n;
            if n < 90 {
                return Ok(());
            }
            if sent >= got {
                break;
            }
        }
        at += got as u64;
        if at >= end {
            // Ended on a whole packet: the ground station asked for exactly this much.
            return Ok(());
        }
        // About 1 MB/s: a ground station on a radio link asks for less at a time.
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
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
            if shared.snap().armed {
                // As ArduPilot: no transfer in flight (it reads the disk the flight log is
                // written to). An empty packet ends the ground station's request at once.
                let m = MavMessage::LOG_DATA(mav::LOG_DATA_DATA {
                    ofs: r.ofs,
                    id,
                    count: 0,
                    data: [0; 90],
                });
                link.send_to(&m, from).await;
                for m in statustext(
                    mav::MavSeverity::MAV_SEVERITY_WARNING,
                    "Log download refused while armed",
                ) {
                    link.send_to(&m, from).await;
                }
                return;
            }
            let task = tokio::spawn(async move {
                if let Err(e) = stream_log(&link2, &path, id, (r.ofs, r.count), from).await {
                    tracing::warn!("log download of {}: {e}", path.display());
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
