//! The `t3-sim` binary: replay files, exit codes, bench JSON.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_t3-sim"))
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("t3-sim-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn hover_inputs(seconds: f64) -> String {
    let h = t3_config::Vehicle::default().hover_thrust_per_rotor();
    let mut s = String::from("t,f1,f2,f3,f4,tau_roll,tau_pitch\n");
    let rows = (seconds * 100.0) as usize;
    for i in 0..=rows {
        let t = i as f64 / 100.0;
        s += &format!(
            "{t},{h},{h},{h},{h},{},{}\n",
            0.01 * (2.0 * t).sin(),
            -0.01 * (3.0 * t).sin()
        );
    }
    s
}

#[test]
fn replay_writes_one_row_per_step_with_the_documented_header() {
    let input = tmp("hover.csv");
    let out = tmp("traj.csv");
    std::fs::write(&input, hover_inputs(60.0)).unwrap();
    let st = bin()
        .args(["replay", "--inputs"])
        .arg(&input)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with(
        "t,tgp_x,tgp_y,tgp_z,tgp_roll,tgp_pitch,tgp_yaw,fp_x,fp_y,fp_z,fp_roll,fp_pitch,fp_yaw"
    ));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 60_001, "t = 0 … 60 s at 1 ms");
    let first = &rows[0];
    assert_eq!(first[0], 0.0);
    assert!(
        (first[3] + 10.15).abs() < 1e-12,
        "TGP COM straight above the joint: {}",
        first[3]
    );
    assert!((first[9] + 10.0).abs() < 1e-12, "FP COM at z = −10");
    let last = rows.last().unwrap();
    assert!((last[0] - 60.0).abs() < 1e-9);
    let col = |name: &str| header.split(',').position(|c| c == name).unwrap();
    let worst_residual = rows
        .iter()
        .map(|r| r[col("residual_point")])
        .fold(0.0, f64::max);
    assert!(worst_residual < 1e-9, "{worst_residual:e}");
    // Hover thrust: the FP hangs on the joint with its weight (F_f points up, −z, in FP frame).
    let ffz = first[col("ff_z")];
    assert!((ffz + 1.2 * 9.81).abs() < 1e-6, "ff_z {ffz}");
    // 30 MB of trajectory: not left behind.
    let _ = std::fs::remove_file(&out);
    let _ = std::fs::remove_file(&input);
}

#[test]
fn bad_inputs_exit_2_naming_file_line_and_column() {
    let input = tmp("bad.csv");
    std::fs::write(
        &input,
        "t,f1,f2,f3,f4,tau_roll,tau_pitch\n0,1,1,1,1,0,0\n0.5,1,oops,1,1,0,0\n",
    )
    .unwrap();
    let o = bin()
        .args(["replay", "--inputs"])
        .arg(&input)
        .arg("--out")
        .arg(tmp("x.csv"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.csv:3: column f2 (3): `oops` is not a number"),
        "{err}"
    );

    let missing = tmp("missing_col.csv");
    std::fs::write(&missing, "t,f1,f2,f3,f4,tau_roll\n0,1,1,1,1,0\n").unwrap();
    let o = bin()
        .args(["replay", "--inputs"])
        .arg(&missing)
        .arg("--out")
        .arg(tmp("x.csv"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("column tau_pitch: missing"));

    let o = bin()
        .args(["replay", "--inputs", "/nonexistent.csv", "--out"])
        .arg(tmp("x.csv"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));

    let vehicle = tmp("bad_vehicle.toml");
    std::fs::write(&vehicle, "[fp]\nmass = -1\n").unwrap();
    let good = tmp("good.csv");
    std::fs::write(&good, hover_inputs(0.1)).unwrap();
    let o = bin()
        .args(["replay", "--vehicle"])
        .arg(&vehicle)
        .arg("--inputs")
        .arg(&good)
        .arg("--out")
        .arg(tmp("x.csv"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("key `fp.mass`"));

    let o = bin()
        .args(["replay", "--joint-model", "euler"])
        .arg("--inputs")
        .arg(&good)
        .arg("--out")
        .arg(tmp("x.csv"))
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "unknown joint model is a usage error"
    );
}

#[test]
fn replay_options_duration_dt_and_joint_model() {
    let good = tmp("opts.csv");
    std::fs::write(&good, hover_inputs(1.0)).unwrap();
    let out = tmp("opts_traj.csv");
    let st = bin()
        .args([
            "replay",
            "--dt",
            "0.002",
            "--duration",
            "0.5",
            "--joint-model",
            "paper-yaw",
            "--inputs",
        ])
        .arg(&good)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let n = std::fs::read_to_string(&out).unwrap().lines().count();
    assert_eq!(n, 1 + 251, "header plus 0 … 0.5 s at 2 ms");
}

#[test]
fn bench_json_reports_ns_per_step_and_steps() {
    let o = bin()
        .args(["bench", "--steps", "20007", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["steps"], 20007);
    let ns = v["ns_per_step"].as_f64().unwrap();
    assert!(ns > 0.0 && ns.is_finite());
}

#[test]
fn demo_runs_to_the_end() {
    let o = bin().args(["demo"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.lines().count() > 20);
}
