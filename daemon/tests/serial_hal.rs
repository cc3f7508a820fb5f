//! `t3d` on the serial backend: the drivers open the pseudo-terminals of device emulators
//! (VN-100 ×2, DYNAMIXEL bus, Maestro, u-blox, CRSF) that the simulator drives in real time, and
//! a ground station flies it — take-off, hover, land — through the real driver code, while the
//! emulators inject faults (corrupt bytes, garbage, split frames, dropped servo replies, a GNSS
//! cable pulled out and plugged back). The rig measures the serial path's latency.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use std::time::Duration;

use mavlink::dialects::common as mav;
use t3_daemon::daemon::DaemonConfig;
use t3_daemon::link::LinkKind;
use t3_emu::faults::Faults;
use t3_emu::port::lock;
use t3_emu::rig::{Rig, RigConfig};
use tokio_util::sync::CancellationToken;

fn arm() -> [f32; 7] {
    let nan = f32::NAN;
    [1.0, nan, nan, nan, nan, nan, nan]
}

fn height(rig: &Rig, z0: f64) -> f64 {
    rig.truth().map_or(0.0, |t| z0 - t.fp.position_ned[2])
}

async fn until(secs: f64, what: &str, mut f: impl FnMut() -> bool) {
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    while !f() {
        assert!(
            tokio::time::Instant::now() < deadline,
            "{what} within {secs} s"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn takes_off_hovers_and_lands_through_the_serial_drivers_despite_faults() {
    let dir = std::env::temp_dir().join(format!("t3-serial-{}", std::process::id()));
    let vehicle = t3_daemon::scenario::scenario_vehicle(
        &t3_config::Vehicle::default(),
        t3_daemon::scenario::GnssGrade::Rtk,
    );
    let cfg = DaemonConfig::default();
    // 500 Hz from the emulated 1 kHz IMU, one sample per tick: the tick rate of the simulator
    // backend, and a motor command per IMU packet, so the rig can time the path.
    let rig = Rig::start(RigConfig::new(vehicle.clone(), cfg.home, 5, dir.clone())).unwrap();
    let cancel = CancellationToken::new();
    let (running, gcs) = common::daemon_with(
        DaemonConfig {
            serial_hal: Some({
                let mut s = rig.settings().clone();
                s.imu_tgp.divisor = 2;
                if let Some(fp) = s.imu_fp.as_mut() {
                    fp.divisor = 2;
                }
                s.imu_samples_per_tick = 1;
                s
            }),
            vehicle,
            // The GNSS cable comes out for over a second below: dead-reckon through it (the
            // failsafe would land after COM_POS_FS_DELAY, 1 s by default).
            params: vec![
                (
                    t3_daemon::params::index_of("COM_POS_FS_DELAY").unwrap(),
                    t3_daemon::params::ParamValue::Real(5.0),
                ),
                // The emulated IMUs on ptys, on a loaded 2-core machine, go silent for tens of
                // milliseconds now and then (the rig's thread starved): not a failed IMU here.
                (
                    t3_daemon::params::index_of("T3_FD_IMU_T").unwrap(),
                    t3_daemon::params::ParamValue::Real(0.3),
                ),
            ],
            ..cfg
        },
        LinkKind::Gcs,
        &cancel,
    )
    .await;
    until(30.0, "estimator healthy with a home", || {
        let s = running.snapshot();
        s.estimate.healthy && s.home.is_some()
    })
    .await;
    let z0 = rig.truth().unwrap().fp.position_ned[2];

    // Faults from now on: every stream garbled now and then, servo replies dropped.
    let garbled = Faults {
        corrupt_every: 97,
        garbage_every: 61,
        split_every: 13,
        ..Faults::default()
    };
    lock(rig.devices.imu_tgp.shared()).faults = garbled.clone();
    lock(rig.devices.imu_fp.shared()).faults = garbled.clone();
    lock(rig.devices.gnss.shared()).faults = garbled.clone();
    lock(rig.devices.servos.shared()).faults = Faults {
        drop_every: 50,
        corrupt_every: 71,
        ..Faults::default()
    };

    assert_eq!(
        gcs.command(mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm())
            .await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    assert_eq!(
        gcs.mode(4.0, 2.0).await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED),
        "take-off"
    );
    until(20.0, "up at 2 m", || height(&rig, z0) > 2.0).await;
    // Hover: the GNSS cable is pulled out for about 1.5 s and plugged back in. The driver sees
    // the port go, tells the ground station, reconnects and configures the receiver again.
    tokio::time::sleep(Duration::from_secs(2)).await;
    let configured = lock(rig.devices.gnss.shared()).device.configured;
    let heights = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let sampling = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let rig = std::sync::Arc::new(rig);
    let sampler = {
        let (rig, heights, sampling) = (rig.clone(), heights.clone(), sampling.clone());
        tokio::spawn(async move {
            while sampling.load(std::sync::atomic::Ordering::Relaxed) {
                heights.lock().unwrap().push(height(&rig, z0));
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        })
    };
    // A 50 ms stall of the servo bus (no replies), shorter than the servos' watchdog.
    let t_now = rig.truth().unwrap().t;
    lock(rig.devices.servos.shared()).faults.stall = Some((t_now + 0.3, t_now + 0.35));
    rig.devices.gnss.unplug();
    let lost = gcs.status_text(3.0, "gnss lost").await;
    assert!(lost.is_some(), "the loss of the GNSS is told");
    tokio::time::sleep(Duration::from_millis(1000)).await;
    rig.devices.gnss.plug().unwrap();
    let back = gcs.status_text(6.0, "gnss back").await;
    assert!(back.is_some(), "its return is told");
    println!("{} / {}", lost.unwrap(), back.unwrap());
    until(
        5.0,
        "the GNSS configured again after the reconnection",
        || lock(rig.devices.gnss.shared()).device.configured > configured,
    )
    .await;
    // While it flies, the bench command cannot touch the outputs: the daemon holds the ports.
    let toml = dir.join("bench.toml");
    std::fs::write(&toml, rig.toml()).unwrap();
    let bench = std::process::Command::new(env!("CARGO_BIN_EXE_t3d"))
        .args(["test-outputs", "--config", toml.to_str().unwrap()])
        .args([
            "--motor",
            "1",
            "--throttle",
            "0.3",
            "--seconds",
            "1",
            "--props-off",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&bench.stderr);
    assert_eq!(
        bench.status.code(),
        Some(1),
        "refused while t3d flies: {err}"
    );
    assert!(err.contains("busy") || err.contains("lock"), "{err}");
    tokio::time::sleep(Duration::from_secs(2)).await;
    sampling.store(false, std::sync::atomic::Ordering::Relaxed);
    sampler.await.unwrap();
    let lows = heights.lock().unwrap().clone();
    let (lo, hi) = lows
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &h| (a.min(h), b.max(h)));
    println!("hover height {lo:.2}..{hi:.2} m");
    assert!(lo > 1.2 && hi < 4.0, "hover {lo:.2}..{hi:.2} m");

    assert_eq!(
        gcs.mode(4.0, 6.0).await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED),
        "land"
    );
    until(30.0, "landed and disarmed", || !running.snapshot().armed).await;
    assert!(
        height(&rig, z0) < 0.3,
        "on the ground: {:.2} m",
        height(&rig, z0)
    );

    let stats = rig.stats();
    let (p50, p99) = (
        stats.latency_percentile(50.0).unwrap(),
        stats.latency_percentile(99.0).unwrap(),
    );
    println!(
        "serial path: IMU packet written -> motor command received: p50 {:.2} ms, p99 {:.2} ms over {} commands; {} of {} rig steps late; max height {:.2} m",
        p50 * 1e3,
        p99 * 1e3,
        stats.latencies.len(),
        stats.late_steps,
        stats.steps,
        stats.max_height
    );
    assert!(
        stats.latencies.len() > 5000,
        "motor commands at the tick rate"
    );
    // The median well within one sample period (2 ms; a longer path would be timed against a
    // later packet). The 99th percentile is reported, not asserted: a loaded machine moves it.
    assert!(p50 < 0.001, "p50 {:.2} ms", p50 * 1e3);
    let imu = lock(rig.devices.imu_tgp.shared()).sent();
    println!("TGP IMU: {imu:?}");
    assert!(imu.corrupted > 10, "faults were injected");
    // The hardware failsafes when the daemon stops: the Maestro's serial timeout sends the ESCs
    // home (1000 µs) and the servos' bus watchdog drops their torque.
    cancel.cancel();
    running.stop().unwrap();
    let tripped = || {
        let m = lock(rig.devices.motors.shared());
        let b = lock(rig.devices.servos.shared());
        let maestro = m.device.errors & t3_hal::serial::maestro::error::SERIAL_TIMEOUT != 0
            && m.device.targets[..4] == [4000; 4];
        // No servo exerts torque: its watchdog tripped, or its torque was already off. The
        // latter happens when the daemon stops while the driver is between a servo's Torque
        // Enable 0 and 1 (the mode change to position at the disarm, or a session restarted
        // after an injected dropped reply): seen once in ten runs under two CPU hogs.
        let servos = b
            .device
            .servos
            .iter()
            .all(|s| s.watchdog == 0xFF || !s.torque);
        let state = format!(
            "Maestro errors {:#06x}, targets {:?}; servos (torque, watchdog) {:?}",
            m.device.errors,
            &m.device.targets[..4],
            b.device
                .servos
                .iter()
                .map(|s| (s.torque, s.watchdog))
                .collect::<Vec<_>>()
        );
        (maestro && servos, state)
    };
    let deadline = tokio::time::Instant::now() + Duration::from_secs(2);
    loop {
        let (done, state) = tripped();
        if done {
            break;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "the Maestro's serial timeout and the servos torque-free (watchdog) within 2 s: {state}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let _ = std::fs::remove_dir_all(&dir);
}
