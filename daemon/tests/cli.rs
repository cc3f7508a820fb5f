//! `t3d --config FILE` refuses a bad file before starting anything: exit status 2 and a message
//! that names the file and the key.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use std::process::Command;

fn run_with(name: &str, text: &str) -> (Option<i32>, String) {
    let dir = std::env::temp_dir().join(format!("t3d-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_t3d"))
        .arg("--config")
        .arg(&path)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_config_files_are_refused_with_file_and_key() {
    for (name, text, key) in [
        ("identity.toml", "identity = \"px5\"\n", "`identity`"),
        (
            "param.toml",
            "[params]\nMPC_XY_P = 99\n",
            "`params.MPC_XY_P`",
        ),
        (
            "noparam.toml",
            "[params]\nNO_SUCH = 1\n",
            "`params.NO_SUCH`",
        ),
        (
            "vehicle.toml",
            "[vehicle.tgp]\nmass = 0\n",
            "`vehicle.tgp.mass`",
        ),
        (
            "link.toml",
            "[[links]]\ntype = \"udp\"\nbind = \"x\"\nmode = \"gcs\"\n",
            "`links[0].bind`",
        ),
        (
            "serial.toml",
            "[[links]]\ntype = \"serial\"\nport = \"/dev/no-such-tty\"\nbaud = 57600\nmode = \"gcs\"\n",
            "/dev/no-such-tty",
        ),
    ] {
        let (code, err) = run_with(name, text);
        assert_eq!(code, Some(2), "{name}: {err}");
        assert!(err.contains(name) || key.starts_with('/'), "{name}: {err}");
        assert!(err.contains(key), "{name}: want {key} in {err}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_t3d"))
        .args(["--config", "/nonexistent/t3d.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/t3d.toml"));
}
