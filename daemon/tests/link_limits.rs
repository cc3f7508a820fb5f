//! What a link gives the next ground station when others misbehave (issue 13 §4): junk and
//! spoofed senders do not take a UDP link's peer table, silent peers expire, 200 idle TCP
//! connections do not keep a 201st from its telemetry, and 4 MB of `0xFD` on one connection
//! does not stall another's.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test
#![allow(deprecated)] // PING is superseded but still sent by ground stations

mod common;

use std::net::SocketAddr;
use std::time::Duration;

use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::daemon::{DaemonConfig, Running, start};
use t3_daemon::link::{LinkKind, PEER_TIMEOUT, UdpLinkConfig};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpStream, UdpSocket};
use tokio_util::sync::CancellationToken;

fn heartbeat() -> Vec<u8> {
    common::frame(&common::gcs_heartbeat())
}

/// `t3d` with one UDP link without a configured peer and one TCP server: their addresses.
async fn daemon(cancel: &CancellationToken) -> (Running, SocketAddr, SocketAddr) {
    let cfg = DaemonConfig {
        links: vec![UdpLinkConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            peer: None,
            kind: LinkKind::Gcs,
        }],
        tcp_servers: vec!["127.0.0.1:0".parse().unwrap()],
        serial: vec![],
        ..DaemonConfig::default()
    };
    let running = start(cfg, cancel.clone()).await.unwrap();
    let (udp, tcp) = (running.links[0], running.links[1]);
    (running, udp, tcp)
}

/// Datagrams that arrive on `s` within `secs`.
async fn datagrams(s: &UdpSocket, secs: f64) -> usize {
    let mut buf = [0u8; 2048];
    let mut n = 0;
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    while let Ok(Ok(_)) = tokio::time::timeout_at(deadline, s.recv_from(&mut buf)).await {
        n += 1;
    }
    n
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn junk_and_spoofed_senders_do_not_starve_a_udp_ground_station_and_silent_peers_expire() {
    let cancel = CancellationToken::new();
    let (running, udp, _) = daemon(&cancel).await;
    // 2,000 source ports: garbage from each, and a valid PING from every tenth (one-off
    // senders, not ground stations).
    let ping = common::frame(&MavMessage::PING(mav::PING_DATA {
        time_usec: 1,
        seq: 1,
        target_system: 0,
        target_component: 0,
    }));
    let mut spoofers = Vec::new();
    for i in 0..2000 {
        let s = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        s.send_to(&[0xFD, 9, 0, 0, 0xAA, 0x55, 0, 0, 0, 1, 2, 3], udp)
            .await
            .unwrap();
        if i % 10 == 0 {
            s.send_to(&ping, udp).await.unwrap();
        }
        spoofers.push(s);
        if spoofers.len() > 200 {
            spoofers.remove(0); // the others' ports are free again: new senders each time
        }
    }
    // A ground station that speaks (a heartbeat a second) gets telemetry.
    let gcs = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    gcs.send_to(&heartbeat(), udp).await.unwrap();
    let n = datagrams(&gcs, 1.0).await;
    println!(
        "after 2,000 junk senders and 200 one-off PINGs: the ground station got {n} datagrams in 1 s"
    );
    assert!(n > 10, "the ground station got {n} datagrams");
    // Silent for longer than PEER_TIMEOUT: forgotten.
    tokio::time::sleep(PEER_TIMEOUT + Duration::from_millis(500)).await;
    let mut buf = [0u8; 2048];
    while let Ok(Ok(_)) =
        tokio::time::timeout(Duration::from_millis(50), gcs.recv_from(&mut buf)).await
    {}
    let n = datagrams(&gcs, 1.0).await;
    println!("silent for {PEER_TIMEOUT:?}: {n} datagrams in the next second");
    assert_eq!(n, 0, "a silent peer was still served");
    cancel.cancel();
    running.stop().unwrap();
}

/// Reads `stream` for `secs`: the bytes and the longest wait between two reads, s.
async fn read_for(stream: &mut TcpStream, secs: f64) -> (usize, f64) {
    let mut buf = vec![0u8; 8192];
    let (mut total, mut worst) = (0usize, 0.0f64);
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    let mut last = tokio::time::Instant::now();
    while let Ok(Ok(n)) = tokio::time::timeout_at(deadline, stream.read(&mut buf)).await {
        if n == 0 {
            break;
        }
        total += n;
        let now = tokio::time::Instant::now();
        worst = worst.max((now - last).as_secs_f64());
        last = now;
    }
    (total, worst)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_and_flooding_tcp_connections_do_not_keep_a_ground_station_from_telemetry() {
    let cancel = CancellationToken::new();
    let (running, _, tcp) = daemon(&cancel).await;
    let mut idle = Vec::new();
    for _ in 0..200 {
        idle.push(TcpStream::connect(tcp).await.unwrap());
    }
    tokio::time::sleep(Duration::from_millis(200)).await;
    let mut gcs = TcpStream::connect(tcp).await.unwrap();
    gcs.write_all(&heartbeat()).await.unwrap();
    let (bytes, _) = read_for(&mut gcs, 1.0).await;
    println!("connection 201 behind 200 idle ones: {bytes} bytes of telemetry in 1 s");
    assert!(bytes > 1000, "{bytes} bytes");
    drop(idle);

    // 4 MB of 0xFD on another connection while this one is read.
    let mut flood = TcpStream::connect(tcp).await.unwrap();
    let flooder = tokio::spawn(async move {
        let junk = vec![0xFDu8; 64 * 1024];
        let t0 = tokio::time::Instant::now();
        for _ in 0..64 {
            if flood.write_all(&junk).await.is_err() {
                break;
            }
        }
        t0.elapsed()
    });
    let (bytes, worst) = read_for(&mut gcs, 3.0).await;
    let took = flooder.await.unwrap();
    println!(
        "4 MB of 0xFD on another connection (written in {:.2} s): {bytes} bytes here in 3 s, longest gap {worst:.3} s",
        took.as_secs_f64()
    );
    assert!(worst < 0.5, "telemetry stalled {worst:.2} s");
    assert!(bytes > 3000, "{bytes} bytes");
    cancel.cancel();
    running.stop().unwrap();
}
