//! `t3d check-config` and `t3d test-outputs` against emulated devices: the probe names a missing
//! device, a motor spins only with the props-off confirmation, a servo moves to the asked angle
//! and back.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use std::process::Command;

use t3_emu::port::lock;
use t3_emu::rig::{Rig, RigConfig};

fn t3d(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_t3d"))
        .args(args)
        .output()
        .expect("t3d runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn check_config_probes_and_test_outputs_drives_one_output_at_a_time() {
    let dir = std::env::temp_dir().join(format!("t3-bench-{}", std::process::id()));
    let rig = Rig::start(RigConfig::new(
        t3_config::Vehicle::default(),
        t3_daemon::daemon::DaemonConfig::default().home,
        2,
        dir.join("dev"),
    ))
    .unwrap();
    let config = dir.join("t3d.toml");
    std::fs::write(&config, rig.toml()).unwrap();
    let cfg = config.to_str().unwrap();

    // Every device answers.
    let (code, out, err) = t3d(&["check-config", cfg]);
    println!("{out}{err}");
    assert_eq!(code, 0, "{err}");
    for name in ["imu_tgp", "imu_fp", "servos", "motors", "gnss", "rc"] {
        assert!(
            out.lines()
                .any(|l| l.trim_start().starts_with(name) && l.contains("ready")),
            "{name} in\n{out}"
        );
    }

    // A motor needs the props-off confirmation; nothing is sent without it.
    let before = lock(rig.devices.motors.shared()).device.commands;
    let (code, _, err) = t3d(&[
        "test-outputs",
        "--config",
        cfg,
        "--motor",
        "2",
        "--throttle",
        "0.2",
        "--seconds",
        "0.4",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--props-off"), "{err}");
    assert_eq!(lock(rig.devices.motors.shared()).device.commands, before);
    let (code, out, err) = t3d(&[
        "test-outputs",
        "--config",
        cfg,
        "--motor",
        "2",
        "--throttle",
        "0.2",
        "--seconds",
        "0.4",
        "--props-off",
    ]);
    assert_eq!(code, 0, "{err}");
    println!("{out}");
    {
        let m = lock(rig.devices.motors.shared());
        // Channel 1 (motor 2) reached 1200 µs, the others stayed at 1000; all back at 1000.
        assert_eq!(m.device.max_targets[1], 4800, "{:?}", m.device.max_targets);
        assert!(m.device.max_targets[0] <= 4000 && m.device.max_targets[2] <= 4000);
        assert_eq!(m.device.targets[..4], [4000; 4], "stopped at the end");
    }
    // Too much throttle is refused.
    let (code, _, err) = t3d(&[
        "test-outputs",
        "--config",
        cfg,
        "--motor",
        "1",
        "--throttle",
        "0.6",
        "--props-off",
    ]);
    assert_eq!(code, 2, "{err}");

    // The roll servo to 12° and back to the centre.
    let (code, out, err) = t3d(&[
        "test-outputs",
        "--config",
        cfg,
        "--servo",
        "roll",
        "--angle",
        "12",
        "--seconds",
        "0.6",
    ]);
    assert_eq!(code, 0, "{err}");
    println!("{out}");
    {
        let b = lock(rig.devices.servos.shared());
        let roll = b.device.servos[0];
        assert_eq!(
            roll.goal_range.1,
            2048 + (12.0f64 / 360.0 * 4096.0).round() as i32
        );
        assert_eq!(roll.goal_position, 2048, "centred at the end");
        assert_eq!(
            b.device.servos[1].goal_range,
            (2048, 2048),
            "pitch untouched"
        );
    }

    // The servo bus unplugged: the probe names it, exit 1.
    rig.devices.servos.unplug();
    let (code, _, err) = t3d(&["check-config", cfg]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("servos ("), "{err}");
    // A config that does not parse: exit 2 with the key.
    std::fs::write(&config, "[hal]\nbackend = \"serial\"\n").unwrap();
    let (code, _, err) = t3d(&["check-config", cfg]);
    assert_eq!(code, 2);
    assert!(err.contains("hal.serial"), "{err}");
    drop(rig);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_packaged_configuration_is_valid_and_names_every_device() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../packaging/t3d.toml");
    let s = t3_config::DaemonSettings::from_file(path).unwrap();
    assert_eq!(s.hal.backend, t3_config::daemon::Backend::Serial);
    let serial = s.hal.serial.as_ref().unwrap();
    assert!(serial.imu_fp.is_some() && serial.servos.is_some() && serial.motors.is_some());
    assert!(serial.gnss.is_some() && serial.rc.is_some());
    t3_daemon::daemon::DaemonConfig::from_settings(&s, std::path::Path::new(path)).unwrap();
    // Its devices do not exist here: check-config says which, and exits 1.
    let (code, _, err) = t3d(&["check-config", path]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("imu_tgp (") && err.contains("servos ("),
        "{err}"
    );
}
