//! A disk that cannot be written (full, read-only, gone) is told to the ground station, not only
//! to the companion computer's console (issue 13 §2): the flight log's failure clears SYS_STATUS's
//! logging health and sends a STATUSTEXT, a parameter set that could not be saved says so.
//! The directories here sit under a regular file, so no file can be made in them, as root too.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::daemon::DaemonConfig;
use t3_daemon::flight_log::{LogConfig, LogMode};
use t3_daemon::link::LinkKind;
use tokio_util::sync::CancellationToken;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unwritable_log_and_state_directory_are_told_to_the_ground_station() {
    let base = std::env::temp_dir().join(format!("t3-diskfail-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).unwrap();
    let blocker = base.join("not-a-directory");
    std::fs::write(&blocker, b"a file where the directories should be").unwrap();
    let cancel = CancellationToken::new();
    let (running, gcs) = common::daemon_with(
        DaemonConfig {
            log: Some(LogConfig {
                dir: blocker.join("log"),
                mode: LogMode::Always,
                max_bytes: u64::MAX,
            }),
            state_dir: Some(blocker.join("state")),
            ..DaemonConfig::default()
        },
        LinkKind::Gcs,
        &cancel,
    )
    .await;
    let told = gcs.status_text(3.0, "Flight log cannot be written").await;
    assert!(told.is_some(), "no STATUSTEXT for the flight log");
    let health = gcs
        .wait_for(2.0, |m| match m {
            MavMessage::SYS_STATUS(s) => Some((
                s.onboard_control_sensors_present,
                s.onboard_control_sensors_health,
            )),
            _ => None,
        })
        .await
        .expect("SYS_STATUS");
    println!("flight log unwritable: told {told:?}; SYS_STATUS present/health {health:?}");
    let logging = mav::MavSysStatusSensor::MAV_SYS_STATUS_LOGGING;
    assert!(health.0.contains(logging), "{health:?}");
    assert!(!health.1.contains(logging), "{health:?}");
    assert_eq!(running.snapshot().logging, Some(false));

    // A parameter set: taken (the vehicle has it), but not saved — and the ground station hears so.
    gcs.drain().await;
    gcs.send(&MavMessage::PARAM_SET(mav::PARAM_SET_DATA {
        param_value: 4.0,
        target_system: 1,
        target_component: 1,
        param_id: "MPC_XY_CRUISE".into(),
        param_type: mav::MavParamType::MAV_PARAM_TYPE_REAL32,
    }))
    .await;
    let saved = gcs.status_text(3.0, "Parameters not saved").await;
    println!("parameter set: {saved:?}");
    assert!(saved.is_some(), "no STATUSTEXT for the unsaved parameter");
    cancel.cancel();
    running.stop().unwrap();
    let _ = std::fs::remove_dir_all(&base);
}
