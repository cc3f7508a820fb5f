//! MAVSDK-Python 4.1 (PyPI, pinned) flies `t3d`: connect, health_all_ok, parameters, arm, take
//! off, land, auto-disarm.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod support;

use std::process::Command;

use support::{free_udp_port, root, venv_python};
use t3_daemon::daemon::{DaemonConfig, start};
use t3_daemon::link::UdpLinkConfig;
use tokio_util::sync::CancellationToken;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mavsdk_flies_t3d() {
    let python = tokio::task::spawn_blocking(venv_python).await.unwrap();
    let port = free_udp_port();
    let cancel = CancellationToken::new();
    let cfg = DaemonConfig {
        speed: 3.0,
        seed: 4,
        tcp_servers: vec![],
        links: vec![UdpLinkConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            peer: Some(format!("127.0.0.1:{port}").parse().unwrap()),
        }],
    };
    let running = start(cfg, cancel.clone()).await.unwrap();
    let script = root().join("python/mavsdk_flight.py");
    let out = tokio::task::spawn_blocking(move || {
        Command::new(python)
            .arg(script)
            .arg(port.to_string())
            .output()
            .unwrap()
    })
    .await
    .unwrap();
    cancel.cancel();
    running.stop().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "MAVSDK script failed:\n{stdout}");
    assert!(stdout.contains("landed and disarmed"));
}
