//! The log-transfer service as QGroundControl's log download page uses it: LOG_REQUEST_LIST
//! lists the flight logs, LOG_REQUEST_DATA streams one back byte-exact, LOG_ERASE removes them.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use std::time::Duration;

use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::daemon::DaemonConfig;
use t3_daemon::flight_log::{LogConfig, LogMode};
use t3_daemon::link::LinkKind;
use t3_daemon::ulog::{FieldType, Format, Writer};
use tokio_util::sync::CancellationToken;

fn a_log(samples: u64) -> Vec<u8> {
    let mut w = Writer::new(0);
    w.format(Format {
        name: "vehicle_attitude",
        fields: vec![(FieldType::F32, 4, "q")],
    });
    for k in 0..samples {
        w.data(
            "vehicle_attitude",
            k * 2000,
            &[1.0, 0.0, 0.0, k as f64 * 1e-3],
        );
    }
    w.take()
}

async fn entries(gcs: &common::Gcs) -> Vec<mav::LOG_ENTRY_DATA> {
    gcs.drain().await;
    gcs.send(&MavMessage::LOG_REQUEST_LIST(mav::LOG_REQUEST_LIST_DATA {
        start: 0,
        end: 0xFFFF,
        target_system: 1,
        target_component: 1,
    }))
    .await;
    let mut got = Vec::new();
    loop {
        let e = gcs
            .wait_for(1.0, |m| match m {
                MavMessage::LOG_ENTRY(e) => Some(e.clone()),
                _ => None,
            })
            .await
            .expect("LOG_ENTRY");
        let n = e.num_logs;
        got.push(e);
        if got.len() >= usize::from(n) {
            return got;
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn logs_are_listed_downloaded_byte_exact_and_erased() {
    let dir = std::env::temp_dir().join(format!("t3-logxfer-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (a, b) = (a_log(400), a_log(1500));
    std::fs::write(dir.join("2026-12-13_10-00-00.ulg"), &a).unwrap();
    std::fs::write(dir.join("2026-12-13_11-00-00.ulg"), &b).unwrap();
    let cancel = CancellationToken::new();
    let (running, gcs) = common::daemon_with(
        DaemonConfig {
            log: Some(LogConfig {
                dir: dir.clone(),
                mode: LogMode::Off,
                max_bytes: u64::MAX,
            }),
            ..DaemonConfig::default()
        },
        LinkKind::Gcs,
        &cancel,
    )
    .await;

    let list = entries(&gcs).await;
    assert_eq!(list.len(), 2);
    assert_eq!(
        list.iter().map(|e| (e.id, e.size)).collect::<Vec<_>>(),
        [(1, a.len() as u32), (2, b.len() as u32)],
        "oldest first"
    );

    // Download the second, whole, as QGroundControl asks for it.
    gcs.drain().await;
    gcs.send(&MavMessage::LOG_REQUEST_DATA(mav::LOG_REQUEST_DATA_DATA {
        ofs: 0,
        count: 0xFFFF_FFFF,
        id: 2,
        target_system: 1,
        target_component: 1,
    }))
    .await;
    let mut got = vec![0u8; b.len()];
    let mut received = 0usize;
    let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
    while received < b.len() {
        assert!(
            tokio::time::Instant::now() < deadline,
            "{received} of {} bytes",
            b.len()
        );
        let Some(d) = gcs
            .wait_for(1.0, |m| match m {
                MavMessage::LOG_DATA(d) if d.id == 2 => Some(d.clone()),
                _ => None,
            })
            .await
        else {
            continue;
        };
        let (ofs, n) = (d.ofs as usize, usize::from(d.count));
        got[ofs..ofs + n].copy_from_slice(&d.data[..n]);
        received += n;
        if n < 90 {
            break;
        }
    }
    assert_eq!(received, b.len());
    assert!(got == b, "the download is byte-exact");
    gcs.send(&MavMessage::LOG_REQUEST_END(mav::LOG_REQUEST_END_DATA {
        target_system: 1,
        target_component: 1,
    }))
    .await;

    // Erase (disarmed): none left.
    gcs.send(&MavMessage::LOG_ERASE(mav::LOG_ERASE_DATA {
        target_system: 1,
        target_component: 1,
    }))
    .await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let list = entries(&gcs).await;
    assert_eq!(list[0].num_logs, 0, "{list:?}");
    cancel.cancel();
    running.stop().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

/// The peak resident memory of this process, kB (VmHWM).
fn peak_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .unwrap()
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap()
}

async fn request(gcs: &common::Gcs, ofs: u32, count: u32) -> Option<mav::LOG_DATA_DATA> {
    gcs.drain().await;
    gcs.send(&MavMessage::LOG_REQUEST_DATA(mav::LOG_REQUEST_DATA_DATA {
        ofs,
        count,
        id: 1,
        target_system: 1,
        target_component: 1,
    }))
    .await;
    gcs.wait_for(2.0, |m| match m {
        MavMessage::LOG_DATA(d) if d.id == 1 => Some(d.clone()),
        _ => None,
    })
    .await
}

/// A request reads what it asks for, not the file (before: a 90-byte chunk of a 54 MB log cost
/// 33 MB, ten requests 268 MB); armed, a download is refused as ArduPilot refuses it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_chunk_of_a_large_log_costs_a_chunk_and_none_is_sent_armed() {
    let dir = std::env::temp_dir().join(format!("t3-logbig-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // Written a megabyte at a time, so that this test's own peak stays small.
    let size: u32 = 96 << 20;
    {
        use std::io::Write;
        let mut f = std::fs::File::create(dir.join("2026-12-13_10-00-00.ulg")).unwrap();
        let mut chunk = vec![0u8; 1 << 20];
        for k in 0..(size >> 20) {
            for (i, b) in chunk.iter_mut().enumerate() {
                *b = (((k << 20) + i as u32) % 251) as u8;
            }
            f.write_all(&chunk).unwrap();
        }
    }
    let cancel = CancellationToken::new();
    let (running, gcs) = common::daemon_with(
        DaemonConfig {
            speed: 4.0,
            log: Some(LogConfig {
                dir: dir.clone(),
                mode: LogMode::Off,
                max_bytes: u64::MAX,
            }),
            ..DaemonConfig::default()
        },
        LinkKind::Gcs,
        &cancel,
    )
    .await;
    let before = peak_kb();
    for k in 0..10u32 {
        let ofs = 50_000_000 + k * 1_000_000;
        let d = request(&gcs, ofs, 90).await.expect("LOG_DATA");
        assert_eq!((d.ofs, d.count), (ofs, 90));
        let want: Vec<u8> = (ofs..ofs + 90).map(|i| (i % 251) as u8).collect();
        assert_eq!(&d.data[..], &want[..]);
    }
    let grown = peak_kb().saturating_sub(before);
    println!("ten 90-byte requests of a 96 MB log: peak resident memory grew {grown} kB");
    assert!(grown < 16 * 1024, "grew {grown} kB");
    // Past the end: one empty packet ends the request.
    let d = request(&gcs, size + 10, 90).await.expect("LOG_DATA");
    assert_eq!(d.count, 0);

    // Armed: an empty packet and a warning, nothing of the file.
    assert!(
        common::wait_until(&running, 20.0, |s| s.estimate.healthy).await,
        "never healthy"
    );
    assert_eq!(gcs.arm().await, Some(mav::MavResult::MAV_RESULT_ACCEPTED));
    let d = request(&gcs, 0, 90).await.expect("LOG_DATA");
    assert_eq!(d.count, 0, "a download while armed");
    assert!(gcs.status_text(1.0, "refused while armed").await.is_some());
    cancel.cancel();
    running.stop().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
