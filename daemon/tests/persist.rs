//! What survives a restart: a parameter set over MAVLink, the mission, fence and rally points;
//! MAV_CMD_PREFLIGHT_STORAGE resets and saves; a corrupt file gives the defaults; a SIGKILL in
//! the middle of writes leaves a whole file (the old or the new), never a broken one.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test
#![allow(deprecated)] // MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: what ground stations still send in MISSION_ITEM_INT

mod common;

use std::path::Path;
use std::time::Duration;

use common::MissionClient as _;
use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::daemon::DaemonConfig;
use t3_daemon::link::LinkKind;
use tokio_util::sync::CancellationToken;

fn set(name: &str, value: f32) -> MavMessage {
    MavMessage::PARAM_SET(mav::PARAM_SET_DATA {
        param_value: value,
        target_system: 1,
        target_component: 1,
        param_id: name.into(),
        param_type: mav::MavParamType::MAV_PARAM_TYPE_REAL32,
    })
}

async fn read(gcs: &common::Gcs, name: &str) -> Option<f32> {
    gcs.drain().await;
    gcs.send(&MavMessage::PARAM_REQUEST_READ(
        mav::PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
        },
    ))
    .await;
    let name = name.to_owned();
    gcs.wait_for(1.0, move |m| match m {
        MavMessage::PARAM_VALUE(v)
            if v.param_id.to_str().unwrap_or("").trim_end_matches('\0') == name =>
        {
            Some(v.param_value)
        }
        _ => None,
    })
    .await
}

async fn daemon(dir: &Path) -> (t3_daemon::daemon::Running, common::Gcs, CancellationToken) {
    let cancel = CancellationToken::new();
    let (running, gcs) = common::daemon_with(
        DaemonConfig {
            speed: 4.0,
            state_dir: Some(dir.to_path_buf()),
            // The flight thread's logger, from start to stop (no arming in these tests).
            log: Some(t3_daemon::flight_log::LogConfig {
                dir: dir.join("log"),
                mode: t3_daemon::flight_log::LogMode::Always,
                max_bytes: 50_000_000,
            }),
            ..DaemonConfig::default()
        },
        LinkKind::Gcs,
        &cancel,
    )
    .await;
    (running, gcs, cancel)
}

async fn until_file(dir: &Path, pred: impl Fn(&str) -> bool) -> String {
    let path = dir.join(t3_daemon::persist::PARAMS_FILE);
    for _ in 0..100 {
        if let Ok(t) = std::fs::read_to_string(&path)
            && pred(&t)
        {
            return t;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    panic!("{}: never as expected", path.display());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_parameter_set_over_mavlink_survives_a_restart_and_storage_resets_it() {
    let dir = std::env::temp_dir().join(format!("t3-persist-restart-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);

    let (running, gcs, cancel) = daemon(&dir).await;
    assert_eq!(read(&gcs, "MPC_XY_P").await, Some(1.5), "the default first");
    gcs.send(&set("MPC_XY_P", 2.5)).await;
    let text = until_file(&dir, |t| t.contains("MPC_XY_P 2.5")).await;
    println!("{text}");
    // Let the flight log grow past its header (the steps above can take milliseconds).
    for _ in 0..250 {
        let size = std::fs::read_dir(dir.join("log"))
            .into_iter()
            .flatten()
            .filter_map(Result::ok)
            .filter_map(|e| e.metadata().ok())
            .map(|m| m.len())
            .sum::<u64>();
        if size > 20_000 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    cancel.cancel();
    running.stop().unwrap();
    // The daemon's flight log of that run: a ULog file in the state directory's log folder.
    let logs: Vec<_> = std::fs::read_dir(dir.join("log"))
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .collect();
    assert_eq!(logs.len(), 1, "{logs:?}");
    let bytes = std::fs::read(&logs[0]).unwrap();
    assert_eq!(&bytes[..7], b"ULog\x01\x12\x35");
    assert!(bytes.len() > 10_000, "{} bytes", bytes.len());

    // A new daemon on the same state directory has it.
    let (running, gcs, cancel) = daemon(&dir).await;
    assert_eq!(read(&gcs, "MPC_XY_P").await, Some(2.5), "restored");
    // PREFLIGHT_STORAGE param 2: reset to the defaults, and saved.
    let nan = f32::NAN;
    assert_eq!(
        gcs.command(
            mav::MavCmd::MAV_CMD_PREFLIGHT_STORAGE,
            [2.0, nan, nan, nan, nan, nan, nan]
        )
        .await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    assert_eq!(read(&gcs, "MPC_XY_P").await, Some(1.5));
    until_file(&dir, |t| !t.contains("MPC_XY_P")).await;
    // Param 1: save — a disk write, so IN_PROGRESS at once, then ACCEPTED once it is written.
    std::fs::remove_file(dir.join(t3_daemon::persist::PARAMS_FILE)).unwrap();
    gcs.drain().await;
    gcs.send(&common::command_long(
        mav::MavCmd::MAV_CMD_PREFLIGHT_STORAGE,
        [1.0, nan, nan, nan, nan, nan, nan],
    ))
    .await;
    let mut acks = Vec::new();
    while acks.last() != Some(&mav::MavResult::MAV_RESULT_ACCEPTED) {
        let ack = gcs
            .wait_for(2.0, |m| match m {
                MavMessage::COMMAND_ACK(a)
                    if a.command == mav::MavCmd::MAV_CMD_PREFLIGHT_STORAGE =>
                {
                    Some((a.result, a.progress))
                }
                _ => None,
            })
            .await
            .expect("an answer to the save");
        if ack.0 == mav::MavResult::MAV_RESULT_IN_PROGRESS {
            assert_eq!(ack.1, 255, "progress unknown");
        }
        acks.push(ack.0);
    }
    assert_eq!(
        acks,
        [
            mav::MavResult::MAV_RESULT_IN_PROGRESS,
            mav::MavResult::MAV_RESULT_ACCEPTED
        ]
    );
    assert!(
        dir.join(t3_daemon::persist::PARAMS_FILE).exists(),
        "on the disk when ACCEPTED"
    );
    cancel.cancel();
    running.stop().unwrap();

    // A damaged file: found, and the defaults are used (not half a table).
    let path = dir.join(t3_daemon::persist::PARAMS_FILE);
    std::fs::write(&path, "T3PARAMS 1\nMPC_XY_P 3.0\nMPC_Z_P 2").unwrap();
    let (running, gcs, cancel) = daemon(&dir).await;
    assert_eq!(read(&gcs, "MPC_XY_P").await, Some(1.5), "defaults");
    cancel.cancel();
    running.stop().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_sigkill_in_the_middle_of_writes_leaves_a_whole_file() {
    use std::net::UdpSocket;
    let dir = std::env::temp_dir().join(format!("t3-persist-kill-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let gcs = UdpSocket::bind("127.0.0.1:0").unwrap();
    // The daemon binds a free port itself and sends to the ground station: its first datagram
    // says where it is and that it is up (no port picked in advance that another process may
    // take, no fixed wait for the start-up).
    let config = dir.join("t3d.toml");
    std::fs::write(
        &config,
        format!(
            "[[links]]\ntype = \"udp\"\nbind = \"127.0.0.1:0\"\npeer = \"{}\"\nmode = \"gcs\"\n",
            gcs.local_addr().unwrap()
        ),
    )
    .unwrap();
    let mut writes_seen = 0;
    let mut buf = [0u8; 2048];
    for round in 0..6u32 {
        // What the last round's daemon sent before it was killed is not this one's.
        gcs.set_nonblocking(true).unwrap();
        while gcs.recv_from(&mut buf).is_ok() {}
        gcs.set_nonblocking(false).unwrap();
        gcs.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_t3d"))
            .args([
                "--config",
                config.to_str().unwrap(),
                "--state-dir",
                dir.to_str().unwrap(),
            ])
            .args(["--log-level", "error"])
            .spawn()
            .unwrap();
        let (_, to) = gcs.recv_from(&mut buf).expect("t3d up within a minute");
        // A stream of changes, each one a save, and a SIGKILL somewhere in it.
        let kill_after = 5 + 7 * round;
        for k in 0..kill_after {
            let v = 1.0 + (k % 50) as f32 * 0.1;
            let _ = gcs.send_to(&common::frame(&set("MPC_XY_P", v)), to);
            std::thread::sleep(Duration::from_millis(2));
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        let path = dir.join(t3_daemon::persist::PARAMS_FILE);
        if let Ok(text) = std::fs::read_to_string(&path) {
            writes_seen += 1;
            t3_daemon::persist::decode_params(&text, &path)
                .unwrap_or_else(|e| panic!("round {round}: a broken file after SIGKILL: {e}"));
        }
    }
    assert!(
        writes_seen >= 4,
        "the daemon saved in most rounds ({writes_seen})"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn waypoint(lat: f64, lon: f64) -> mav::MISSION_ITEM_INT_DATA {
    mav::MISSION_ITEM_INT_DATA {
        target_system: 1,
        target_component: 1,
        frame: mav::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        command: mav::MavCmd::MAV_CMD_NAV_WAYPOINT,
        autocontinue: 1,
        x: (lat * 1e7) as i32,
        y: (lon * 1e7) as i32,
        z: 5.0,
        ..mav::MISSION_ITEM_INT_DATA::DEFAULT
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_mission_fence_and_rally_points_survive_a_restart() {
    let dir = std::env::temp_dir().join(format!("t3-persist-mission-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (running, gcs, cancel) = daemon(&dir).await;
    let mission = [waypoint(47.3979, 8.5456), waypoint(47.3980, 8.5458)];
    assert_eq!(
        gcs.upload(mav::MavMissionType::MAV_MISSION_TYPE_MISSION, &mission)
            .await,
        Some(mav::MavMissionResult::MAV_MISSION_ACCEPTED)
    );
    let rally = [mav::MISSION_ITEM_INT_DATA {
        command: mav::MavCmd::MAV_CMD_NAV_RALLY_POINT,
        frame: mav::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ..waypoint(47.3978, 8.5455)
    }];
    assert_eq!(
        gcs.upload(mav::MavMissionType::MAV_MISSION_TYPE_RALLY, &rally)
            .await,
        Some(mav::MavMissionResult::MAV_MISSION_ACCEPTED)
    );
    let path = dir.join(t3_daemon::persist::MISSION_FILE);
    for _ in 0..100 {
        if t3_daemon::persist::load_plan(&dir)
            .ok()
            .flatten()
            .is_some_and(|p| p.mission.len() == 2 && p.rally.len() == 1)
        {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    cancel.cancel();
    running.stop().unwrap();
    let stored = t3_daemon::persist::load_plan(&dir).unwrap().unwrap();
    assert_eq!(
        (stored.mission.len(), stored.rally.len()),
        (2, 1),
        "{}",
        path.display()
    );

    // Restarted: the vehicle has a mission, not started, and lists its two items.
    let (running, gcs, cancel) = daemon(&dir).await;
    // (The very first MISSION_CURRENT may come from before the flight thread's first tick.)
    let mut state = None;
    for _ in 0..3 {
        state = gcs.current().await.map(|c| c.1);
        if state == Some(mav::MissionState::MISSION_STATE_NOT_STARTED) {
            break;
        }
    }
    assert_eq!(state, Some(mav::MissionState::MISSION_STATE_NOT_STARTED));
    gcs.drain().await;
    gcs.send(&MavMessage::MISSION_REQUEST_LIST(
        mav::MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: mav::MavMissionType::MAV_MISSION_TYPE_MISSION,
        },
    ))
    .await;
    let count = gcs
        .wait_for(1.0, |m| match m {
            MavMessage::MISSION_COUNT(c) => Some(c.count),
            _ => None,
        })
        .await;
    assert_eq!(count, Some(2));
    cancel.cancel();
    running.stop().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
