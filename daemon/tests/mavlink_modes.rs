//! The stick and attitude modes, closed loop over MAVLink (the `mavlink` crate): MANUAL_CONTROL
//! flies Position (sticks → velocity), Altitude (throttle → climb rate, sticks → tilt) and
//! Stabilized (throttle → collective); losing the sticks holds; SET_ATTITUDE_TARGET (the TGP's
//! attitude and the collective) accelerates the vehicle the way it tilts; losing the setpoints
//! holds; DO_CHANGE_SPEED sets the go-to speed; a silent ground station is reported lost.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use common::frame;
use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::commander::FlightMode;
use t3_daemon::link::LinkKind;
use tokio::net::UdpSocket;
use tokio_util::sync::CancellationToken;

const SPEED: f64 = 4.0;

/// What the background sender streams.
#[derive(Clone, Copy, PartialEq)]
enum Stream {
    Nothing,
    Sticks([i16; 4]),
    Attitude { pitch_deg: f64, thrust: f32 },
}

/// Streams sticks or attitude targets at 20 Hz and a heartbeat at 1 Hz, as a ground station does.
fn sender(
    socket: Arc<UdpSocket>,
    to: SocketAddr,
    stream: tokio::sync::watch::Receiver<Stream>,
    heartbeats: tokio::sync::watch::Receiver<bool>,
    cancel: CancellationToken,
) {
    tokio::spawn(async move {
        let mut every = tokio::time::interval(Duration::from_millis(50));
        let mut n = 0u32;
        loop {
            tokio::select! {
                _ = cancel.cancelled() => return,
                _ = every.tick() => {}
            }
            n += 1;
            if n.is_multiple_of(20) && *heartbeats.borrow() {
                let _ = socket.send_to(&frame(&common::gcs_heartbeat()), to).await;
            }
            let msg = match *stream.borrow() {
                Stream::Nothing => None,
                Stream::Sticks([x, y, z, r]) => {
                    Some(MavMessage::MANUAL_CONTROL(mav::MANUAL_CONTROL_DATA {
                        x,
                        y,
                        z,
                        r,
                        target: 1,
                        ..mav::MANUAL_CONTROL_DATA::DEFAULT
                    }))
                }
                Stream::Attitude { pitch_deg, thrust } => {
                    let q = nalgebra::UnitQuaternion::from_euler_angles(
                        0.0,
                        pitch_deg.to_radians(),
                        0.0,
                    );
                    Some(MavMessage::SET_ATTITUDE_TARGET(
                        mav::SET_ATTITUDE_TARGET_DATA {
                            q: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
                            thrust,
                            target_system: 1,
                            target_component: 1,
                            type_mask: mav::AttitudeTargetTypemask::from_bits_truncate(7),
                            ..mav::SET_ATTITUDE_TARGET_DATA::DEFAULT
                        },
                    ))
                }
            };
            if let Some(m) = msg {
                let _ = socket.send_to(&frame(&m), to).await;
            }
        }
    });
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stick_and_attitude_modes_fly_and_time_out() {
    let cancel = CancellationToken::new();
    let (running, gcs) = common::daemon(SPEED, 11, LinkKind::Gcs, &cancel).await;
    let (stream, stream_rx) = tokio::sync::watch::channel(Stream::Nothing);
    let (heartbeats, hb_rx) = tokio::sync::watch::channel(true);
    sender(gcs.socket.clone(), gcs.to, stream_rx, hb_rx, cancel.clone());
    assert!(
        common::sim_wait_until(&running, 60.0, |s| s.estimate.healthy && s.home.is_some()).await,
        "never healthy"
    );
    let z0 = running.snapshot().estimate.position[2];

    // Stabilized without sticks: refused; with sticks, accepted.
    assert_eq!(
        gcs.mode(7.0, 0.0).await,
        Some(mav::MavResult::MAV_RESULT_DENIED)
    );
    stream.send_replace(Stream::Sticks([0, 0, 500, 0]));
    common::sim_sleep(&running, 0.5).await;

    // Position: arm, full throttle takes off and climbs, centred holds.
    assert_eq!(
        gcs.mode(3.0, 0.0).await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    let nan = f32::NAN;
    assert_eq!(
        gcs.command(
            mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, nan, nan, nan, nan, nan, nan]
        )
        .await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    stream.send_replace(Stream::Sticks([0, 0, 1000, 0]));
    assert!(
        common::sim_wait_until(&running, 20.0, |s| s.estimate.position[2] < z0 - 4.0).await,
        "position mode: full throttle did not climb 4 m"
    );
    stream.send_replace(Stream::Sticks([0, 0, 500, 0]));
    common::sim_sleep(&running, 3.0).await;
    let a = running.snapshot().estimate;
    common::sim_sleep(&running, 3.0).await;
    let b = running.snapshot().estimate;
    let drift = (b.position - a.position).norm();
    println!("position mode, sticks centred: {drift:.3} m in 3 s");
    assert!(drift < 0.3, "position mode drifted {drift:.2} m");
    // Full forward stick: 5 m/s north (MPC's manual speed here).
    stream.send_replace(Stream::Sticks([1000, 0, 500, 0]));
    common::sim_sleep(&running, 4.0).await;
    let v = running.snapshot().estimate.velocity;
    println!(
        "position mode, full forward: velocity {:.2} {:.2} {:.2}",
        v[0], v[1], v[2]
    );
    assert!((v[0] - 5.0).abs() < 0.5 && v[1].abs() < 0.5, "{v}");
    stream.send_replace(Stream::Sticks([0, 0, 500, 0]));
    common::sim_sleep(&running, 4.0).await;
    let v = running.snapshot().estimate.velocity;
    assert!(v.norm() < 0.3, "stopped: {v}");

    // Altitude: throttle up climbs at a rate, the stick tilts (accelerates east).
    assert_eq!(
        gcs.mode(2.0, 0.0).await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    stream.send_replace(Stream::Sticks([0, 500, 750, 0]));
    common::sim_sleep(&running, 2.0).await;
    let e = running.snapshot().estimate;
    println!(
        "altitude mode, throttle 0.75 and half right stick: climb {:.2} m/s, east {:.2} m/s",
        -e.velocity[2], e.velocity[1]
    );
    assert!(-e.velocity[2] > 0.5, "climb rate {}", -e.velocity[2]);
    assert!(e.velocity[1] > 1.0, "east speed {}", e.velocity[1]);
    stream.send_replace(Stream::Sticks([0, -500, 500, 0]));
    common::sim_sleep(&running, 2.0).await;
    stream.send_replace(Stream::Sticks([0, 0, 500, 0]));

    // Stabilized: mid throttle is about the weight (the height changes slowly).
    assert_eq!(
        gcs.mode(7.0, 0.0).await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    common::sim_sleep(&running, 2.0).await;
    let vz = running.snapshot().estimate.velocity[2];
    println!("stabilized, mid throttle: vertical speed {vz:.2} m/s");
    assert!(vz.abs() < 1.0, "{vz}");

    // Losing the sticks in the air: Hold, and the ground station is told.
    stream.send_replace(Stream::Nothing);
    let told = gcs.status_text(2.0, "Manual control lost").await;
    assert!(told.is_some(), "no STATUSTEXT on stick loss");
    assert!(common::sim_wait_until(&running, 2.0, |s| s.mode == FlightMode::Hold).await);

    // Offboard attitude: pitch 8° nose down at the hover collective accelerates north.
    let v = t3_config::Vehicle::default();
    let hover = (v.total_mass() * v.gravity / (4.0 * v.rotors.max_thrust)) as f32;
    stream.send_replace(Stream::Attitude {
        pitch_deg: -8.0,
        thrust: hover / 8f32.to_radians().cos(),
    });
    common::sim_sleep(&running, 0.5).await;
    assert_eq!(
        gcs.mode(6.0, 0.0).await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    let v0 = running.snapshot().estimate.velocity;
    common::sim_sleep(&running, 2.0).await;
    let v1 = running.snapshot().estimate.velocity;
    let accel = (v1[0] - v0[0]) / 2.0;
    println!(
        "offboard attitude, pitch -8 deg: north acceleration {accel:.2} m/s² (g·tan 8° = {:.2}), vertical speed {:.2}",
        9.81 * 8f64.to_radians().tan(),
        v1[2]
    );
    assert!(accel > 0.6, "north acceleration {accel}");
    stream.send_replace(Stream::Nothing);
    let told = gcs.status_text(2.0, "Offboard setpoints lost").await;
    assert!(told.is_some(), "no STATUSTEXT on setpoint loss");
    assert!(common::sim_wait_until(&running, 2.0, |s| s.mode == FlightMode::Hold).await);
    common::sim_sleep(&running, 6.0).await;

    // DO_CHANGE_SPEED, then a go-to (DO_REPOSITION, local target from lat/lon): the cruise is
    // the speed asked.
    assert_eq!(
        gcs.command(
            mav::MavCmd::MAV_CMD_DO_CHANGE_SPEED,
            [1.0, 2.0, -1.0, nan, nan, nan, nan]
        )
        .await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    let s = running.snapshot();
    let here = s.position().unwrap();
    let frame = t3_hal::geo::LocalFrame::new(s.origin.unwrap());
    let p = s.estimate.position;
    let target = frame.to_geo(&[p[0] + 20.0, p[1], p[2]]);
    assert_eq!(
        gcs.command(
            mav::MavCmd::MAV_CMD_DO_REPOSITION,
            [
                -1.0,
                1.0,
                0.0,
                nan,
                target.lat_deg as f32,
                target.lon_deg as f32,
                here.alt_m as f32
            ]
        )
        .await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    common::sim_sleep(&running, 6.0).await;
    let vn = running.snapshot().estimate.velocity[0];
    println!("go-to after DO_CHANGE_SPEED 2 m/s: cruising at {vn:.2} m/s");
    assert!((vn - 2.0).abs() < 0.3, "{vn}");

    // Land; the ground station falls silent and is reported lost.
    assert_eq!(
        gcs.command(mav::MavCmd::MAV_CMD_NAV_LAND, [nan; 7]).await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    heartbeats.send_replace(false);
    let lost = gcs.status_text(13.0, "Ground station link lost").await;
    assert!(lost.is_some(), "ground station loss not reported");
    assert!(
        common::sim_wait_until(&running, 1.0, |s| s.gcs_connected == Some(false)).await,
        "the flight thread was not told of the loss"
    );
    assert!(
        common::sim_wait_until(&running, 40.0, |s| !s.armed).await,
        "no auto-disarm after landing"
    );
    cancel.cancel();
    running.stop().unwrap();
}
