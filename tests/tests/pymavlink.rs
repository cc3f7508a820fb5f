//! pymavlink (PyPI, pinned) against `t3d`: identity, AUTOPILOT_VERSION, two ground stations,
//! arming, take-off, SET_MODE reflected in the heartbeat within 1.3 s, land and auto-disarm.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod support;

use std::process::Command;

use support::{free_udp_port, root, venv_python};

use t3_daemon::daemon::{DaemonConfig, start};
use t3_daemon::link::UdpLinkConfig;
use tokio_util::sync::CancellationToken;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymavlink_ground_stations_fly_t3d() {
    let python = tokio::task::spawn_blocking(venv_python).await.unwrap();
    let gcs_port = free_udp_port();
    let cancel = CancellationToken::new();
    let cfg = DaemonConfig {
        speed: 4.0,
        seed: 3,
        tcp_servers: vec![],
        links: vec![UdpLinkConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            peer: Some(format!("127.0.0.1:{gcs_port}").parse().unwrap()),
        }],
    };
    let running = start(cfg, cancel.clone()).await.unwrap();
    let daemon_port = running.links[0].port();
    let script = root().join("python/pymavlink_gcs.py");
    let out = tokio::task::spawn_blocking(move || {
        Command::new(python)
            .arg(script)
            .arg(gcs_port.to_string())
            .arg(daemon_port.to_string())
            .output()
            .unwrap()
    })
    .await
    .unwrap();
    cancel.cancel();
    running.stop().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "pymavlink script failed:\n{stdout}");
    assert!(stdout.contains("landed and disarmed"));
}
