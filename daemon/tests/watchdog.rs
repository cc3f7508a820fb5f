//! The flight thread's watchdog: a HAL that fails (the thread ends) or hangs (it stops
//! ticking) is told to the ground station at once — STATUSTEXT CRITICAL, a HEARTBEAT that says
//! CRITICAL (disarmed) or EMERGENCY (armed), SYS_STATUS with no health — and `t3d` exits with
//! status 1 for its service manager to restart it (before: HEARTBEAT went on as a healthy,
//! disarmed vehicle in Hold, and the process lived until SIGTERM).

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use std::time::Duration;

use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::daemon::DaemonConfig;
use t3_daemon::link::LinkKind;
use t3_hal::sim::SimFault;
use tokio_util::sync::CancellationToken;

const SPEED: f64 = 4.0;

/// `t3d` whose simulator gets `fault` at `at` s; its ground station.
async fn daemon(
    at: f64,
    fault: SimFault,
    cancel: &CancellationToken,
) -> (t3_daemon::daemon::Running, common::Gcs) {
    let cfg = DaemonConfig {
        speed: SPEED,
        seed: 3,
        sim_faults: vec![(at, fault)],
        // The drills arm on the ground and stay there until the fault: no pre-flight
        // auto-disarm (COM_DISARM_PRFLT) before it.
        params: vec![(
            t3_daemon::params::index_of("COM_DISARM_PRFLT").unwrap(),
            t3_daemon::params::ParamValue::Real(0.0),
        )],
        ..DaemonConfig::default()
    };
    common::daemon_with(cfg, LinkKind::Gcs, cancel).await
}

/// The ground station's view after the failure: the STATUSTEXT, and the next HEARTBEAT's state
/// and SYS_STATUS's health.
async fn told(gcs: &common::Gcs) -> (String, mav::MavState, mav::MavSysStatusSensor) {
    let text = gcs
        .wait_for(3.0, |m| match m {
            MavMessage::STATUSTEXT(t) if t.severity == mav::MavSeverity::MAV_SEVERITY_CRITICAL => t
                .text
                .to_str()
                .ok()
                .filter(|s| s.contains("Flight thread"))
                .map(str::to_owned),
            _ => None,
        })
        .await
        .expect("no CRITICAL STATUSTEXT about the flight thread");
    let state = gcs
        .wait_for(2.0, |m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.system_status),
            _ => None,
        })
        .await
        .expect("no heartbeat after the failure");
    let health = gcs
        .wait_for(2.0, |m| match m {
            MavMessage::SYS_STATUS(s) => Some(s.onboard_control_sensors_health),
            _ => None,
        })
        .await
        .expect("no SYS_STATUS after the failure");
    (text, state, health)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_failed_hal_ends_the_flight_thread_and_the_ground_station_is_told() {
    let cancel = CancellationToken::new();
    let (running, gcs) = daemon(2.0, SimFault::HalFailure, &cancel).await;
    let healthy = gcs
        .wait_for(2.0, |m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.system_status),
            _ => None,
        })
        .await;
    assert_eq!(healthy, Some(mav::MavState::MAV_STATE_STANDBY));
    let why = tokio::time::timeout(Duration::from_secs(3), running.failed())
        .await
        .expect("the watchdog found nothing");
    println!("watchdog: {why}");
    assert!(why.contains("injected HAL failure"), "{why}");
    let (text, state, health) = told(&gcs).await;
    println!("told: {text:?}, heartbeat {state:?}, health {health:?}");
    assert_eq!(state, mav::MavState::MAV_STATE_CRITICAL);
    assert!(health.is_empty(), "{health:?}");
    cancel.cancel();
    assert!(
        running.stop().is_err(),
        "the flight thread's error is its result"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_hung_hal_is_a_stall_and_an_armed_vehicle_is_an_emergency() {
    let cancel = CancellationToken::new();
    let (running, gcs) = daemon(20.0, SimFault::HalHang, &cancel).await;
    assert!(
        common::wait_until(&running, 6.0, |s| s.estimate.healthy).await,
        "never healthy"
    );
    assert_eq!(gcs.arm().await, Some(mav::MavResult::MAV_RESULT_ACCEPTED));
    let t_arm = running.snapshot().t;
    assert!(t_arm < 19.0, "armed too late for the drill: {t_arm:.1} s");
    // The hang at 20 s of flight time, then 0.5 s without a tick.
    let wait = (20.0 - t_arm) / SPEED + 2.0;
    let why = tokio::time::timeout(Duration::from_secs_f64(wait), running.failed())
        .await
        .expect("the watchdog found nothing");
    let frozen = running.snapshot().t;
    println!("watchdog: {why} (the last tick at {frozen:.2} s)");
    assert!(why.contains("stalled"), "{why}");
    assert!((frozen - 20.0).abs() < 0.1, "{frozen}");
    let (text, state, _) = told(&gcs).await;
    println!("told: {text:?}, heartbeat {state:?}");
    assert_eq!(state, mav::MavState::MAV_STATE_EMERGENCY);
    // The hung thread never joins: the daemon is left to the process's end.
    cancel.cancel();
}

/// The binary: a failed flight thread exits with status 1 (for `Restart=on-failure`).
#[test]
fn t3d_exits_with_status_1_when_the_flight_thread_dies() {
    use std::process::Command;
    let (_, path) = common::udp_daemon_config("t3d-watchdog", None);
    for fault in ["hal-failure@2", "hal-hang@2"] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_t3d"))
            .arg("--config")
            .arg(&path)
            .args(["--sim-fault", fault])
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let (status, err) = common::wait_exit(
            &mut child,
            Duration::from_secs(10),
            &format!("{fault}: t3d did not exit"),
        );
        println!("{fault}: {status:?}");
        assert_eq!(status.code(), Some(1), "{fault}: {err}");
        assert!(err.contains("Flight thread"), "{fault}: {err}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_t3d"))
        .args(["--sim-fault", "hal-hang"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// A stall that ends (a starved thread): told when it passes 0.5 s, and told again when the
/// ticks come back — the heartbeat then no longer says CRITICAL (a library user flies on; `t3d`
/// has exited for its restart by then).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stall_that_ends_is_told_both_ways() {
    let cancel = CancellationToken::new();
    let (running, gcs) = daemon(2.0, SimFault::HalStall(1500), &cancel).await;
    let why = tokio::time::timeout(Duration::from_secs(4), running.failed())
        .await
        .expect("the watchdog found nothing");
    assert!(why.contains("stalled"), "{why}");
    let again = gcs.status_text(3.0, "ticking again").await;
    assert!(again.is_some(), "the end of the stall was not told");
    let mut states = Vec::new();
    for _ in 0..3 {
        states.push(
            gcs.wait_for(2.0, |m| match m {
                MavMessage::HEARTBEAT(h) => Some(h.system_status),
                _ => None,
            })
            .await,
        );
    }
    let state = *states.last().unwrap();
    println!("stall of 1.5 s: {why}; then {again:?}, heartbeats {states:?}");
    assert_eq!(state, Some(mav::MavState::MAV_STATE_STANDBY));
    cancel.cancel();
    running.stop().unwrap();
}
