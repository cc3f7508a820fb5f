//! Shared by the client tests: the pinned Python venv and free ports.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_owned()
}

/// Builds (once) the venv of `python/requirements.txt` under the workspace's target directory.
pub fn venv_python() -> PathBuf {
    let venv = root().join("../target/py-venv");
    let python = venv.join("bin/python");
    let stamp = venv.join(".requirements");
    let req = std::fs::read_to_string(root().join("python/requirements.txt")).unwrap();
    if std::fs::read_to_string(&stamp).ok().as_deref() == Some(req.as_str()) && python.exists() {
        return python;
    }
    let st = Command::new("python3")
        .args(["-m", "venv"])
        .arg(&venv)
        .status()
        .expect("python3 on PATH");
    assert!(st.success(), "python3 -m venv failed");
    let st = Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "-q",
            "--disable-pip-version-check",
            "-r",
        ])
        .arg(root().join("python/requirements.txt"))
        .status()
        .unwrap();
    assert!(
        st.success(),
        "pip install -r python/requirements.txt failed"
    );
    std::fs::write(&stamp, req).unwrap();
    python
}

pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Starts `t3d` in-process (simulator at `speed`, one UDP link whose peer is a free port), runs
/// `python/SCRIPT PEER_PORT T3D_PORT SPEED` in the venv, stops the daemon and returns the script's
/// output; panics (fails the test) when the script fails.
pub async fn fly_client(script: &str, speed: f64, seed: u64) -> String {
    fly_client_on(script, speed, seed, t3_daemon::link::LinkKind::Gcs).await
}

/// [`fly_client`] on a link of `kind` (its default stream rates).
pub async fn fly_client_on(
    script: &str,
    speed: f64,
    seed: u64,
    kind: t3_daemon::link::LinkKind,
) -> String {
    fly_client_args(script, speed, seed, kind, |peer, daemon| {
        vec![peer.to_string(), daemon.to_string(), speed.to_string()]
    })
    .await
}

/// [`fly_client_on`] with the script's arguments made from the peer port (where the client
/// listens) and the daemon's port.
pub async fn fly_client_args(
    script: &str,
    speed: f64,
    seed: u64,
    kind: t3_daemon::link::LinkKind,
    args: impl FnOnce(u16, u16) -> Vec<String>,
) -> String {
    fly_client_full(script, speed, seed, kind, |_| {}, args)
        .await
        .0
}

/// [`fly_client_args`] with the daemon's configuration changed by `tweak` first, returning also
/// the daemon's last snapshot (taken before it stops).
pub async fn fly_client_full(
    script: &str,
    speed: f64,
    seed: u64,
    kind: t3_daemon::link::LinkKind,
    tweak: impl FnOnce(&mut t3_daemon::daemon::DaemonConfig),
    args: impl FnOnce(u16, u16) -> Vec<String>,
) -> (String, t3_daemon::runtime::Snapshot) {
    use t3_daemon::daemon::{DaemonConfig, start};
    use t3_daemon::link::UdpLinkConfig;
    let python = tokio::task::spawn_blocking(venv_python).await.unwrap();
    let peer_port = free_udp_port();
    let cancel = tokio_util::sync::CancellationToken::new();
    let mut cfg = DaemonConfig {
        speed,
        seed,
        tcp_servers: vec![],
        links: vec![UdpLinkConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            peer: Some(format!("127.0.0.1:{peer_port}").parse().unwrap()),
            kind,
        }],
        ..DaemonConfig::default()
    };
    tweak(&mut cfg);
    let running = start(cfg, cancel.clone()).await.unwrap();
    let daemon_port = running.links[0].port();
    let script = root().join("python").join(script);
    let args = args(peer_port, daemon_port);
    let out = tokio::task::spawn_blocking(move || {
        Command::new(python)
            .arg(script)
            .args(args)
            .output()
            .unwrap()
    })
    .await
    .unwrap();
    let last = running.snapshot();
    cancel.cancel();
    running.stop().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    println!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "the client script failed:\n{stdout}");
    (stdout, last)
}
