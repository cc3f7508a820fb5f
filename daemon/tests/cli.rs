//! `t3d --config FILE` refuses a bad file before starting anything: exit status 2 and a message
//! that names the file and the key.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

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

#[test]
fn sigterm_stops_the_daemon_cleanly() {
    // A ground station: the daemon's first datagram says it is up (its SIGTERM handler is
    // installed before its links), however long this machine takes to start it.
    let gcs = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let (_, path) = common::udp_daemon_config("t3d-cli-term", Some(gcs.local_addr().unwrap()));
    let mut child = Command::new(env!("CARGO_BIN_EXE_t3d"))
        .arg("--config")
        .arg(&path)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    gcs.set_read_timeout(Some(std::time::Duration::from_secs(60)))
        .unwrap();
    let mut buf = [0u8; 512];
    gcs.recv_from(&mut buf).expect("t3d up within a minute");
    assert!(child.try_wait().unwrap().is_none(), "t3d exited by itself");
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let (status, err) = common::wait_exit(
        &mut child,
        std::time::Duration::from_secs(5),
        "t3d did not stop on SIGTERM",
    );
    assert!(status.success(), "exit {status:?}: {err}");
    assert!(err.contains("shutting down"), "{err}");
}

#[test]
fn mission_run_exit_codes() {
    let examples =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/missions");
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_t3d"))
            .args(["mission", "run"])
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let square = examples.join("square.plan");
    let (code, out, _) = run(&[square.to_str().unwrap(), "--json"]);
    assert_eq!(code, Some(0), "{out}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["passed"], true);
    for key in [
        "reasons",
        "sim_time_s",
        "wall_time_s",
        "waypoints",
        "max_fuselage_tilt_deg",
        "max_tgp_tilt_deg",
        "energy_wh",
    ] {
        assert!(v.get(key).is_some(), "{key} missing in {out}");
    }
    assert_eq!(v["waypoints"].as_array().unwrap().len(), 4);
    let fence = examples.join("fence-violation.plan");
    let (code, out, _) = run(&[fence.to_str().unwrap()]);
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("outside the geofence"), "{out}");
    let (code, _, err) = run(&["/no/such.plan"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("/no/such.plan"), "{err}");
    let (code, _, err) = run(&[square.to_str().unwrap(), "--wind", "fast"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("--wind"), "{err}");
    // A fault: judged on the failsafe (JSON keys of the failsafe scenarios), and bad ones refused.
    let sq = square.to_str().unwrap();
    let (code, out, _) = run(&[
        sq,
        "--fault",
        "gcs-loss@20",
        "--param",
        "NAV_DLL_ACT=2",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{out}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["failsafes"][0]["fault"], "gcs_link", "{out}");
    assert_eq!(v["failsafes"][0]["action"], "return", "{out}");
    for key in [
        "faults_seen",
        "events",
        "final_position_m",
        "impact_speed_m_s",
        "crashed",
    ] {
        assert!(v.get(key).is_some(), "{key} missing in {out}");
    }
    for (args, says) in [
        (vec![sq, "--fault", "bogus@1"], "unknown fault"),
        (vec![sq, "--fault", "gnss-loss@soon"], "not a time"),
        (vec![sq, "--fault", "battery:2@1"], "battery takes a number"),
        (vec![sq, "--param", "NOPE=1"], "no such parameter"),
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, Some(2), "{args:?}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}

#[test]
fn a_batch_of_missions_gives_a_junit_report_and_plots() {
    let examples =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/missions");
    let dir = std::env::temp_dir().join(format!("t3d-batch-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let junit = dir.join("missions.xml");
    let report = dir.join("report");
    let out = Command::new(env!("CARGO_BIN_EXE_t3d"))
        .args(["mission", "run"])
        .arg(&examples)
        .arg("--junit")
        .arg(&junit)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    // fence-violation.plan must fail: the batch fails.
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("6 missions in"), "{stdout}");
    assert!(stdout.contains("5 passed, 1 failed"), "{stdout}");
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(
        xml.contains("tests=\"6\" failures=\"1\" errors=\"0\""),
        "{xml}"
    );
    assert_eq!(xml.matches("<testcase ").count(), 6);
    assert_eq!(xml.matches("<failure ").count(), 1);
    assert!(xml.contains("outside the geofence"));
    for f in [
        "square.md",
        "square_track.svg",
        "square_altitude.svg",
        "square_attitude.svg",
        "square_commands.svg",
    ] {
        let p = report.join(f);
        let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        assert!(len > 500, "{} is {len} bytes", p.display());
    }
    let md = std::fs::read_to_string(report.join("square.md")).unwrap();
    assert!(
        md.contains("PASSED") && md.contains("square_track.svg"),
        "{md}"
    );
    // A glob, and one that matches nothing (bad input).
    let glob = format!("{}/*.waypoints", examples.display());
    let out = Command::new(env!("CARGO_BIN_EXE_t3d"))
        .args(["mission", "run", &glob, "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let line = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = serde_json::from_str(line.trim()).unwrap();
    assert!(
        v["mission"]
            .as_str()
            .unwrap()
            .ends_with("jump-loop.waypoints")
    );
    let out = Command::new(env!("CARGO_BIN_EXE_t3d"))
        .args([
            "mission",
            "run",
            &format!("{}/*.nothing", examples.display()),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_plans_companion_toml_sets_its_criteria_and_a_flag_wins() {
    let examples =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/missions");
    let dir = std::env::temp_dir().join(format!("t3d-criteria-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plan = dir.join("square.plan");
    std::fs::copy(examples.join("square.plan"), &plan).unwrap();
    let run = |args: &[&str], toml: &str| {
        std::fs::write(dir.join("square.toml"), toml).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_t3d"))
            .args(["mission", "run"])
            .arg(&plan)
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned()
                + &String::from_utf8_lossy(&out.stderr),
        )
    };
    let (code, out) = run(&[], "corridor_m = 0.05\n");
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("left the 0.05 m corridor"), "{out}");
    let (code, out) = run(&["--corridor", "5"], "corridor_m = 0.05\n");
    assert_eq!(code, Some(0), "{out}");
    let (code, out) = run(&[], "corridor = 1\n");
    assert_eq!(code, Some(2), "{out}");
    assert!(
        out.contains("square.toml") && out.contains("corridor"),
        "{out}"
    );
    let (code, out) = run(&[], "timeout_s = -3\n");
    assert_eq!(code, Some(2), "{out}");
    assert!(out.contains("timeout_s"), "{out}");
}
