//! Replay: a flown mission's log, fed back through the flight core with the recorded vehicle and
//! parameters, gives the recorded outputs to the bit; with a changed gain, different ones.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use t3_daemon::mission_run::{RunOptions, run};
use t3_daemon::replay::{recorded_vehicle, replay};

/// Flies the square mission with `opts` and a log into a fresh folder named after `tag`: the
/// run, the log read back, and its file.
fn fly_logged(
    tag: &str,
    opts: RunOptions,
) -> (
    t3_daemon::mission_run::RunResult,
    t3_daemon::ulog::Log,
    std::path::PathBuf,
) {
    let dir = std::env::temp_dir().join(format!("t3-replay-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let plan = t3_mission::Plan::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/missions/square.plan"
    ))
    .unwrap();
    let r = run(
        &plan,
        &RunOptions {
            log_dir: Some(dir.clone()),
            ..opts
        },
    )
    .unwrap();
    let path = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "ulg"))
        .expect("a log");
    let log = t3_daemon::ulog::read(&std::fs::read(&path).unwrap()).unwrap();
    (r, log, path)
}

#[test]
fn a_replay_with_the_recorded_configuration_is_bit_exact_and_a_changed_gain_shows() {
    let (r, log, path) = fly_logged("plain", RunOptions::default());
    assert!(r.passed, "{:?}", r.reasons);
    let dir = path.parent().unwrap().to_owned();
    let vehicle = recorded_vehicle(&log)
        .unwrap()
        .expect("the vehicle is recorded");

    let same = replay(&log, &vehicle, &[]).unwrap();
    println!(
        "replayed {} ticks: {} differ (motor {:e}, servo {:e})",
        same.ticks, same.differing, same.max_motor_diff, same.max_servo_diff
    );
    assert!(same.ticks > 20_000, "{} ticks", same.ticks);
    assert_eq!(same.differing, 0, "bit for bit");

    let changed = replay(&log, &vehicle, &[("MPC_XY_P".into(), 3.0)]).unwrap();
    println!(
        "with MPC_XY_P 3.0: {} of {} ticks differ, motors by up to {:.4}",
        changed.differing, changed.ticks, changed.max_motor_diff
    );
    assert!(
        changed.differing > changed.ticks / 2,
        "{}",
        changed.differing
    );
    assert!(changed.max_motor_diff > 1e-3);

    // The command: the same, and the replayed outputs written as a log of their own.
    let t3d = |args: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_t3d"))
            .args(args)
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr),
        )
    };
    let log_path = path.to_str().unwrap();
    let out = dir.join("replayed.ulg");
    let (code, text) = t3d(&["replay", log_path, "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains(" 0 with outputs that differ"), "{text}");
    let replayed = t3_daemon::ulog::read(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(
        replayed
            .events
            .iter()
            .filter(|e| matches!(e, t3_daemon::ulog::Event::Data(..)))
            .count() as u64,
        same.ticks
    );
    let (code, text) = t3d(&["replay", log_path, "--param", "MPC_XY_P=3.0"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(!text.contains(" 0 with outputs that differ"), "{text}");
    let (code, text) = t3d(&["replay", log_path, "--param", "NOPE=1"]);
    assert_eq!(code, Some(2), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A flight whose failsafe monitor degraded the core (a frozen fuselage IMU stood in for by the
/// other through the joint, then jammed servos) replays bit for bit too: the degradations are in
/// the logged inputs.
#[test]
fn a_flight_through_failsafes_replays_bit_exact() {
    for fault in ["imu-fp-stuck@15", "servo-stuck@25"] {
        let (r, log, path) = fly_logged(
            &fault.replace(['@', ':'], "-"),
            RunOptions {
                faults: vec![fault.parse().unwrap()],
                ..RunOptions::default()
            },
        );
        assert!(
            r.passed && !r.failsafes.is_empty(),
            "{fault}: {:?}",
            r.reasons
        );
        let vehicle = recorded_vehicle(&log).unwrap().unwrap();
        let same = replay(&log, &vehicle, &[]).unwrap();
        assert!(same.ticks > 10_000, "{fault}: {} ticks", same.ticks);
        assert_eq!(same.differing, 0, "{fault}: bit for bit");
        let _ = std::fs::remove_dir_all(path.parent().unwrap());
    }
}
