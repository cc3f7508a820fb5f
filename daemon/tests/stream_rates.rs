//! Every stream's rate, measured on a paused tokio clock (so the figures are the scheduler's, not
//! the machine's): the default rates of a ground-station link (PX4 "normal") and of an onboard
//! link (PX4 "onboard"), and rates asked for with SET_MESSAGE_INTERVAL. Prints one line per
//! stream; and what two of the streams say of a real daemon's vehicle at rest.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use std::collections::BTreeMap;
use std::time::Duration;

use mavlink::Message;
use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::daemon::{DaemonConfig, start};
use t3_daemon::link::{
    GCS_INTERVALS, LinkKind, LinkSetup, ONBOARD_INTERVALS, UdpLinkConfig, serve,
};
use tokio::net::UdpSocket;
use tokio_util::sync::CancellationToken;

async fn count(socket: &UdpSocket, secs: f64) -> BTreeMap<u32, usize> {
    let mut counts = BTreeMap::new();
    let mut buf = vec![0u8; 4096];
    // What queued up before the window is not in it.
    while socket.try_recv(&mut buf).is_ok() {}
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    while tokio::time::Instant::now() < deadline {
        let Ok(Ok(n)) =
            tokio::time::timeout(Duration::from_millis(50), socket.recv(&mut buf)).await
        else {
            continue;
        };
        let mut r = mavlink::MavlinkReader::new(&buf[..n]);
        while let Ok((h, m)) = r.read_any_message::<MavMessage>() {
            if h.system_id == 1 {
                *counts.entry(m.message_id()).or_insert(0) += 1;
            }
        }
    }
    counts
}

fn set_interval(id: u32, us: f32) -> Vec<u8> {
    let nan = f32::NAN;
    common::frame(&common::command_long(
        mav::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        [id as f32, us, nan, nan, nan, nan, nan],
    ))
}

/// Prints each stream's rate; the worst difference from its expected count over the window, in
/// messages.
fn check(what: &str, expected: &[(u32, f64)], counts: &BTreeMap<u32, usize>, secs: f64) -> f64 {
    let mut worst: f64 = 0.0;
    for &(id, hz) in expected {
        let n = *counts.get(&id).unwrap_or(&0) as f64;
        let got = n / secs;
        let err = (got - hz) / hz * 100.0;
        let name = MavMessage::default_message_from_id(id).map_or("?", |m| m.message_name());
        println!("{what}: {name:<30} {hz:6.1} Hz asked, {got:6.1} Hz measured ({err:+5.1} %)");
        worst = worst.max((n - hz * secs).abs());
    }
    worst
}

/// A ground-station link to `gcs` and an onboard link to `onboard`, each on a free port.
fn two_links(gcs: &UdpSocket, onboard: &UdpSocket) -> Vec<UdpLinkConfig> {
    [(gcs, LinkKind::Gcs), (onboard, LinkKind::Onboard)]
        .into_iter()
        .map(|(s, kind)| UdpLinkConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            peer: Some(s.local_addr().unwrap()),
            kind,
        })
        .collect()
}

/// A snapshot of the simulated vehicle on the ground with a good estimate and home (flown in
/// lockstep until it has them), so every stream has something to say.
fn ready_snapshot() -> t3_daemon::runtime::Snapshot {
    use t3_daemon::flight_loop::FlightLoop;
    use t3_hal::Hal as _;
    use t3_hal::sim::{SimHal, SimHalConfig};
    let v = t3_config::Vehicle::default().simulated(t3_config::GnssGrade::Rtk);
    let mut hal = SimHal::new(&v, SimHalConfig::default()).unwrap();
    let mut fl = FlightLoop::new(&v);
    for _ in 0..30 * 500 {
        let tick = hal.wait_tick().unwrap();
        let cmd = fl.step_with(&tick, &mut hal, |_, _| {}).unwrap();
        let s = fl.snapshot(cmd, 0);
        if s.home.is_some() && s.gnss.is_some() && s.estimate.healthy {
            return s;
        }
    }
    panic!("never ready in 30 s of simulated time");
}

/// The links' setup of these tests: PX4's identity, the default parameters, nothing stored.
fn link_setup() -> LinkSetup {
    LinkSetup {
        watchdog: None,
        joint_travel: [0.5, 0.5],
        identity: t3_config::daemon::Identity::Px4,
        system_id: 1,
        params: t3_daemon::params::defaults(),
        state_dir: None,
        lists: Vec::new(),
        log_dir: None,
        tlog: None,
        signing: None,
    }
}

/// The link's streams on a paused tokio clock: the link served in-process over a fixed
/// snapshot, time advancing only when every task waits, so the counts are the scheduler's and
/// not the machine's (a loaded machine once made this a wall-clock flake).
#[tokio::test(start_paused = true)]
async fn every_stream_runs_at_its_rate() {
    let gcs = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let onboard = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let cancel = CancellationToken::new();
    // The watch starts at the ready snapshot (no flight thread: the channels' end is kept so
    // the requests have somewhere to go).
    let (requests, snapshot, _flight_end) = t3_daemon::runtime::channels(ready_snapshot());
    let setup = link_setup();
    let bound = serve(
        two_links(&gcs, &onboard),
        vec![],
        vec![],
        setup,
        requests,
        snapshot,
        cancel.clone(),
    )
    .await
    .unwrap();
    let secs = 5.0;
    let expected = |table: &[(u32, u64)]| -> Vec<(u32, f64)> {
        table
            .iter()
            .filter(|e| e.1 > 0)
            // ORBIT_EXECUTION_STATUS: only while orbiting.
            .filter(|e| e.0 != 360)
            .map(|&(id, ms)| (id, 1000.0 / ms as f64))
            .collect()
    };
    // The first second: the streams start.
    count(&gcs, 1.0).await;
    let (c_gcs, c_onboard) = tokio::join!(count(&gcs, secs), count(&onboard, secs));
    // NAMED_VALUE_FLOAT carries four values per period.
    let fix = |mut c: BTreeMap<u32, usize>| {
        if let Some(n) = c.get_mut(&251) {
            *n /= 4;
        }
        c
    };
    let w1 = check("gcs default", &expected(&GCS_INTERVALS), &fix(c_gcs), secs);
    let w2 = check(
        "onboard default",
        &expected(&ONBOARD_INTERVALS),
        &fix(c_onboard),
        secs,
    );

    // Rates asked for on the ground-station link: ATTITUDE 25 Hz, HIGHRES_IMU (off by default)
    // 10 Hz, GLOBAL_POSITION_INT 2 Hz.
    let daemon = bound[0];
    for (id, us) in [(30u32, 40_000.0f32), (105, 100_000.0), (33, 500_000.0)] {
        gcs.send_to(&set_interval(id, us), daemon).await.unwrap();
    }
    count(&gcs, 0.3).await;
    let c = count(&gcs, secs).await;
    let w3 = check(
        "gcs requested",
        &[(30, 25.0), (105, 10.0), (33, 2.0)],
        &c,
        secs,
    );
    println!(
        "worst count off by {w1:.1} (default gcs), {w2:.1} (default onboard), {w3:.1} (requested) messages in {secs} s"
    );
    // On the paused clock the counts are exact but for where the window's edges fall.
    assert!(
        w1.max(w2).max(w3) <= 1.0 + 1e-9,
        "a stream is off its rate by more than one message in {secs} s"
    );
    cancel.cancel();
}

/// What two streams say of the simulated vehicle at rest (content, not rates: a real daemon,
/// waits with generous deadlines).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_streams_say_what_the_vehicle_does_at_rest() {
    let gcs = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let onboard = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let cancel = CancellationToken::new();
    let cfg = DaemonConfig {
        speed: 1.0,
        seed: 9,
        links: two_links(&gcs, &onboard),
        tcp_servers: vec![],
        ..DaemonConfig::default()
    };
    let running = start(cfg, cancel.clone()).await.unwrap();
    // Until the estimate is good (home, GNSS and the IMU streams all run).
    let mut ready = false;
    for _ in 0..240 {
        let s = running.snapshot();
        if s.home.is_some() && s.gnss.is_some() {
            ready = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
    assert!(ready, "home never set");
    // What two of the streams say, on the ground and disarmed: the fuselage IMU reads −g along z
    // and the pressure of 488 m; the motors are at their minimum and the servos centred.
    let mut buf = vec![0u8; 4096];
    let (mut imu, mut outputs) = (None, None);
    while imu.is_none() || outputs.is_none() {
        let n = tokio::time::timeout(Duration::from_secs(3), onboard.recv(&mut buf))
            .await
            .expect("onboard telemetry")
            .unwrap();
        let mut r = mavlink::MavlinkReader::new(&buf[..n]);
        while let Ok((_, m)) = r.read_any_message::<MavMessage>() {
            match m {
                // The first samples may come before the first barometer reading (a loaded
                // machine starts the streams within the first ticks): one that has it.
                MavMessage::HIGHRES_IMU(i)
                    if i.fields_updated.contains(
                        mav::HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_ABS_PRESSURE,
                    ) =>
                {
                    imu = Some(i)
                }
                MavMessage::SERVO_OUTPUT_RAW(o) => outputs = Some(o),
                _ => {}
            }
        }
    }
    let (imu, outputs) = (imu.unwrap(), outputs.unwrap());
    println!(
        "HIGHRES_IMU at rest: acc {:.2} {:.2} {:.2} m/s², gyro {:.4} rad/s, {:.1} hPa, {:.1} m; SERVO_OUTPUT_RAW {} {} {} {} | {} {}",
        imu.xacc,
        imu.yacc,
        imu.zacc,
        imu.zgyro,
        imu.abs_pressure,
        imu.pressure_alt,
        outputs.servo1_raw,
        outputs.servo2_raw,
        outputs.servo3_raw,
        outputs.servo4_raw,
        outputs.servo5_raw,
        outputs.servo6_raw
    );
    assert!(
        (imu.zacc + 9.81).abs() < 0.5 && imu.xacc.abs() < 0.5,
        "{imu:?}"
    );
    assert!((imu.abs_pressure - 954.6).abs() < 5.0, "{imu:?}");
    assert!((imu.pressure_alt - 488.0).abs() < 3.0, "{imu:?}");
    assert_eq!(
        [
            outputs.servo1_raw,
            outputs.servo2_raw,
            outputs.servo3_raw,
            outputs.servo4_raw
        ],
        [1000; 4]
    );
    assert_eq!([outputs.servo5_raw, outputs.servo6_raw], [1500; 2]);

    cancel.cancel();
    running.stop().unwrap();
}

/// Arrival times (paused clock) of our HEARTBEATs on `socket` within `secs`.
async fn heartbeats(socket: &UdpSocket, secs: f64) -> Vec<tokio::time::Instant> {
    let mut at = Vec::new();
    let mut buf = vec![0u8; 4096];
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    while tokio::time::Instant::now() < deadline {
        let Ok(Ok(n)) = tokio::time::timeout(Duration::from_millis(5), socket.recv(&mut buf)).await
        else {
            continue;
        };
        let mut r = mavlink::MavlinkReader::new(&buf[..n]);
        while let Ok((h, m)) = r.read_any_message::<MavMessage>() {
            if h.system_id == 1 && matches!(m, MavMessage::HEARTBEAT(_)) {
                at.push(tokio::time::Instant::now());
            }
        }
    }
    at
}

/// MAVSDK's offboard start: `Offboard.set_*()` begins a setpoint stream, `Offboard.start()`
/// switches to Offboard, and a HEARTBEAT without Offboard arriving in between makes MAVSDK drop
/// its setpoints (start() then fails with NO_SETPOINT_SET). A heartbeat due just after a stream
/// begins waits 150 ms for the switch; the schedule keeps its phase otherwise. On a paused clock.
#[tokio::test(start_paused = true)]
async fn a_heartbeat_due_as_an_offboard_stream_begins_waits_for_the_switch() {
    let onboard = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let cancel = CancellationToken::new();
    let (requests, snapshot, _flight_end) = t3_daemon::runtime::channels(ready_snapshot());
    let setup = link_setup();
    let links = vec![UdpLinkConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        peer: Some(onboard.local_addr().unwrap()),
        kind: LinkKind::Onboard,
    }];
    let bound = serve(
        links,
        vec![],
        vec![],
        setup,
        requests,
        snapshot,
        cancel.clone(),
    )
    .await
    .unwrap();
    let ms = |d: Duration| d.as_secs_f64() * 1000.0;
    let first = heartbeats(&onboard, 1.5).await;
    let t0 = *first.last().expect("heartbeats");
    // 50 ms before the next heartbeat is due, a velocity setpoint (MAVSDK's set_velocity_ned).
    tokio::time::sleep_until(t0 + Duration::from_millis(950)).await;
    let sp = MavMessage::SET_POSITION_TARGET_LOCAL_NED(mav::SET_POSITION_TARGET_LOCAL_NED_DATA {
        target_system: 1,
        target_component: 1,
        coordinate_frame: mav::MavFrame::MAV_FRAME_LOCAL_NED,
        type_mask: mav::PositionTargetTypemask::from_bits_truncate(0b1101_1100_0111),
        ..mav::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    });
    let sent = tokio::time::Instant::now();
    onboard
        .send_to(&common::frame(&sp), bound[0])
        .await
        .unwrap();
    let after = heartbeats(&onboard, 2.3).await;
    assert!(after.len() >= 2, "{} heartbeats", after.len());
    let (wait, next) = (ms(after[0] - sent), ms(after[1] - t0));
    println!(
        "heartbeat due 50 ms after the setpoint came {wait:.0} ms after it; the next at t0 + {next:.0} ms"
    );
    assert!(
        (140.0..=175.0).contains(&wait),
        "the heartbeat came {wait:.0} ms after the stream began (hold-off 150 ms)"
    );
    assert!(
        (1990.0..=2015.0).contains(&next),
        "the schedule lost its phase: next at t0 + {next:.0} ms"
    );
    // A stream that goes on (20 Hz) holds no later heartbeat: only its beginning does.
    let mut t = tokio::time::Instant::now();
    let end = t + Duration::from_secs(3);
    let mut beats = 0;
    while t < end {
        onboard
            .send_to(&common::frame(&sp), bound[0])
            .await
            .unwrap();
        beats += heartbeats(&onboard, 0.05).await.len();
        t = tokio::time::Instant::now();
    }
    assert!(
        (2..=4).contains(&beats),
        "{beats} heartbeats in 3 s of a 20 Hz stream"
    );
    cancel.cancel();
}
