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
