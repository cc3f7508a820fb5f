//! `t3d` under a ground-station flood: 2,000 messages/s for 3 s on one link while another client
//! sends mode commands. Asserted: every command is acknowledged, telemetry keeps flowing, the
//! vehicle keeps its state. Reported (figures, not timed assertions): command → ACK latency
//! (median, p99), ticks that missed their deadline, the process's resident memory.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use std::time::{Duration, Instant};

use mavlink::MavHeader;
use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::daemon::{DaemonConfig, start};
use t3_daemon::link::{LinkKind, UdpLinkConfig};
use tokio::net::UdpSocket;
use tokio_util::sync::CancellationToken;

fn frame(msg: &MavMessage, seq: u8) -> Vec<u8> {
    let mut buf = Vec::new();
    mavlink::write_v2_msg(
        &mut buf,
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: seq,
        },
        msg,
    )
    .unwrap();
    buf
}

fn rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[allow(clippy::disallowed_methods)] // measuring latency on the wall clock is the point
async fn a_flood_of_messages_does_not_stop_commands_or_telemetry() {
    let client = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let flooder = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let cancel = CancellationToken::new();
    let cfg = DaemonConfig {
        speed: 1.0,
        seed: 5,
        links: vec![UdpLinkConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            peer: Some(client.local_addr().unwrap()),
            kind: LinkKind::Gcs,
        }],
        tcp_servers: vec![],
        ..DaemonConfig::default()
    };
    let running = start(cfg, cancel.clone()).await.unwrap();
    let started = Instant::now();
    let to = running.links[0];

    // The flood: over 2,000 messages/s (heartbeats and parameter reads, which need an answer) for 3 s.
    let flood = tokio::spawn(async move {
        let hb = common::gcs_heartbeat();
        let read = MavMessage::PARAM_REQUEST_READ(mav::PARAM_REQUEST_READ_DATA {
            param_index: 0,
            target_system: 1,
            target_component: 1,
            param_id: "".into(),
        });
        // Paced by the count due so far (2,400/s), not by the sleeps: on a loaded machine a
        // 10 ms sleep lasts longer, and the flood would thin out (a test of the test's own speed).
        let start = Instant::now();
        let mut sent = 0u64;
        while start.elapsed() < Duration::from_secs(3) {
            let due = (start.elapsed().as_secs_f64() * 2400.0) as u64;
            while sent < due {
                let k = (sent % 24) as u8;
                let m = if k.is_multiple_of(2) { &hb } else { &read };
                let _ = flooder.send_to(&frame(m, k), to).await;
                sent += 1;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        sent
    });

    // Meanwhile: mode commands through the flight thread, each timed to its ACK.
    let mut latencies = Vec::new();
    let mut telemetry = 0usize;
    let mut buf = vec![0u8; 4096];
    for i in 0..40u8 {
        let cmd = MavMessage::COMMAND_LONG(mav::COMMAND_LONG_DATA {
            param1: 1.0,
            param2: if i % 2 == 0 { 4.0 } else { 3.0 },
            param3: if i % 2 == 0 { 3.0 } else { 0.0 },
            param4: f32::NAN,
            param5: f32::NAN,
            param6: f32::NAN,
            param7: f32::NAN,
            command: mav::MavCmd::MAV_CMD_DO_SET_MODE,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        });
        let t0 = Instant::now();
        client.send_to(&frame(&cmd, i), to).await.unwrap();
        let mut acked = false;
        while t0.elapsed() < Duration::from_secs(1) && !acked {
            let Ok(Ok(n)) =
                tokio::time::timeout(Duration::from_millis(100), client.recv(&mut buf)).await
            else {
                continue;
            };
            let mut r = mavlink::MavlinkReader::new(&buf[..n]);
            while let Ok((_, m)) = r.read_any_message::<MavMessage>() {
                match m {
                    MavMessage::COMMAND_ACK(a) if a.command == mav::MavCmd::MAV_CMD_DO_SET_MODE => {
                        assert_eq!(a.result, mav::MavResult::MAV_RESULT_ACCEPTED);
                        latencies.push(t0.elapsed().as_secs_f64() * 1e3);
                        acked = true;
                    }
                    MavMessage::ATTITUDE(_) => telemetry += 1,
                    _ => {}
                }
            }
        }
        assert!(acked, "command {i} acknowledged during the flood");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let sent = flood.await.unwrap();
    latencies.sort_by(f64::total_cmp);
    let p = |q: f64| latencies[((latencies.len() as f64 - 1.0) * q).round() as usize];
    let snap = running.snapshot();
    println!(
        "flood {sent} messages in 3 s ({:.0}/s); command→ACK median {:.2} ms, p99 {:.2} ms; ATTITUDE received {telemetry}; late ticks {}; RSS {:?} KiB",
        sent as f64 / 3.0,
        p(0.5),
        p(0.99),
        snap.late_ticks,
        rss_kib()
    );
    assert!(sent >= 5000, "the flood ran: {sent}");
    assert!(
        telemetry > 20,
        "telemetry kept flowing: {telemetry} ATTITUDE"
    );
    assert_eq!(latencies.len(), 40);
    // Paced at real time, simulated time kept up with the wall clock through the flood.
    let wall = started.elapsed().as_secs_f64();
    assert!(
        snap.t > 0.9 * wall - 0.1,
        "the flight thread kept ticking: {:.2} s simulated in {wall:.2} s",
        snap.t
    );
    cancel.cancel();
    running.stop().unwrap();
}
