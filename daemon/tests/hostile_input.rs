//! Valid frames with hostile values, from a ground station, against `t3d` flying on its
//! simulator (the `mavlink` crate as the client): every target that cannot be used is refused
//! or ignored as a whole, and the vehicle flies on where it was told to be. Each check names the
//! defect of issue 13 it guards against.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test
#![allow(deprecated)] // the _INT frame names are superseded but on the wire

mod common;

use std::time::Duration;

use common::{Gcs, MissionClient};
use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::commander::FlightMode;
use t3_daemon::daemon::Running;
use t3_daemon::link::LinkKind;
use tokio_util::sync::CancellationToken;

const SPEED: f64 = 4.0;
const NAN: f32 = f32::NAN;

/// Height above home, m.
fn height(running: &Running) -> f64 {
    let s = running.snapshot();
    let home = s.home.expect("home");
    let origin = s.origin.expect("origin");
    origin.alt_m - s.estimate.position[2] - home.alt_m
}

fn tilt_deg(running: &Running) -> f64 {
    let q = running.snapshot().estimate.q_tgp;
    let z = q * nalgebra::Vector3::z();
    z[2].clamp(-1.0, 1.0).acos().to_degrees()
}

/// SET_ATTITUDE_TARGET with this quaternion (thrust 0.5).
fn attitude_target(q: [f32; 4]) -> MavMessage {
    MavMessage::SET_ATTITUDE_TARGET(mav::SET_ATTITUDE_TARGET_DATA {
        q,
        thrust: 0.5,
        target_system: 1,
        target_component: 1,
        type_mask: mav::AttitudeTargetTypemask::from_bits_truncate(7),
        ..mav::SET_ATTITUDE_TARGET_DATA::DEFAULT
    })
}

/// SET_POSITION_TARGET_LOCAL_NED: velocity zero (position, acceleration and yaw ignored).
fn stop_target() -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(mav::SET_POSITION_TARGET_LOCAL_NED_DATA {
        coordinate_frame: mav::MavFrame::MAV_FRAME_LOCAL_NED,
        type_mask: mav::PositionTargetTypemask::from_bits_truncate(0b1101_1100_0111),
        target_system: 1,
        target_component: 1,
        ..mav::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    })
}

/// SET_POSITION_TARGET_LOCAL_NED with an absurd part: a position 1e30 m away, or a velocity of
/// 1e9 m/s, or an acceleration of 1e6 m/s².
fn absurd_local(i: usize) -> MavMessage {
    let mut d = mav::SET_POSITION_TARGET_LOCAL_NED_DATA {
        coordinate_frame: mav::MavFrame::MAV_FRAME_LOCAL_NED,
        target_system: 1,
        target_component: 1,
        ..mav::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    };
    let mask = match i % 3 {
        0 => {
            d.x = 1e30;
            0b1101_1111_1000
        }
        1 => {
            d.vy = 1e9;
            0b1101_1100_0111
        }
        _ => {
            d.afz = 1e6;
            0b1100_0011_1111
        }
    };
    d.type_mask = mav::PositionTargetTypemask::from_bits_truncate(mask);
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(d)
}

/// SET_POSITION_TARGET_GLOBAL_INT to a position (velocity, acceleration, yaw ignored).
fn global_target(lat_int: i32, lon_int: i32, alt: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_GLOBAL_INT(mav::SET_POSITION_TARGET_GLOBAL_INT_DATA {
        lat_int,
        lon_int,
        alt,
        type_mask: mav::PositionTargetTypemask::from_bits_truncate(0b1101_1111_1000),
        target_system: 1,
        target_component: 1,
        coordinate_frame: mav::MavFrame::MAV_FRAME_GLOBAL_INT,
        ..mav::SET_POSITION_TARGET_GLOBAL_INT_DATA::DEFAULT
    })
}

/// A MISSION_ITEM_INT frame whose command (or frame) number the dialect lacks: encoded with a
/// stand-in, then the bytes and the checksum patched, as a ground station of a newer dialect
/// would send it.
fn item_frame(seq: u16, command: u16, frame: u8) -> Vec<u8> {
    let it = mav::MISSION_ITEM_INT_DATA {
        seq,
        command: mav::MavCmd::MAV_CMD_NAV_WAYPOINT,
        frame: mav::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        x: 473_977_420,
        y: 85_455_940,
        z: 5.0,
        target_system: 1,
        target_component: 1,
        autocontinue: 1,
        ..mav::MISSION_ITEM_INT_DATA::DEFAULT
    };
    let mut bytes = common::frame(&MavMessage::MISSION_ITEM_INT(it));
    let len = usize::from(bytes[1]);
    bytes[10 + 30..10 + 32].copy_from_slice(&command.to_le_bytes());
    bytes[10 + 34] = frame;
    let crc = mavlink::calculate_crc(&bytes[1..10 + len], 38);
    bytes[10 + len..12 + len].copy_from_slice(&crc.to_le_bytes());
    bytes
}

/// Uploads a one-item mission whose item is `bad` (raw bytes); the MISSION_ACK's result.
async fn upload_raw(gcs: &Gcs, bad: Vec<u8>) -> Option<mav::MavMissionResult> {
    gcs.drain().await;
    gcs.send(&MavMessage::MISSION_COUNT(mav::MISSION_COUNT_DATA {
        count: 1,
        target_system: 1,
        target_component: 1,
        mission_type: mav::MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    }))
    .await;
    gcs.wait_for(2.0, |m| {
        matches!(m, MavMessage::MISSION_REQUEST_INT(_)).then_some(())
    })
    .await?;
    gcs.socket.send_to(&bad, gcs.to).await.unwrap();
    gcs.wait_for(2.0, |m| match m {
        MavMessage::MISSION_ACK(a) => Some(a.mavtype),
        _ => None,
    })
    .await
}

fn reposition(lat: f32, lon: f32, alt: f32) -> [f32; 7] {
    [-1.0, 1.0, 0.0, NAN, lat, lon, alt]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hostile_values_are_refused_whole_and_the_vehicle_flies_on() {
    let cancel = CancellationToken::new();
    let (running, gcs) = common::daemon(SPEED, 5, LinkKind::Gcs, &cancel).await;
    assert!(
        common::sim_wait_until(&running, 60.0, |s| s.estimate.healthy && s.home.is_some()).await,
        "never healthy"
    );
    let home_alt = running.snapshot().home.unwrap().alt_m as f32;
    let ok = Some(mav::MavResult::MAV_RESULT_ACCEPTED);
    let denied = Some(mav::MavResult::MAV_RESULT_DENIED);
    use mav::MavCmd as C;

    // Mission items the dialect does not know are answered, not left to time out.
    let r = upload_raw(&gcs, item_frame(0, 29_999, 6)).await;
    assert_eq!(r, Some(mav::MavMissionResult::MAV_MISSION_UNSUPPORTED));
    let r = upload_raw(&gcs, item_frame(0, 16, 99)).await;
    assert_eq!(
        r,
        Some(mav::MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME)
    );

    // PARAM_SET of a REAL32 parameter as REAL64: PARAM_ERROR, the value stands.
    gcs.drain().await;
    gcs.send(&MavMessage::PARAM_SET(mav::PARAM_SET_DATA {
        param_value: 3.0,
        target_system: 1,
        target_component: 1,
        param_id: "MPC_XY_CRUISE".into(),
        param_type: mav::MavParamType::MAV_PARAM_TYPE_REAL64,
    }))
    .await;
    let err = gcs
        .wait_for(1.0, |m| match m {
            MavMessage::PARAM_ERROR(e) => Some(e.error),
            MavMessage::PARAM_VALUE(v) if v.param_value == 3.0 => {
                panic!("a REAL64 set was taken: {v:?}")
            }
            _ => None,
        })
        .await;
    assert_eq!(err, Some(mav::MavParamError::MAV_PARAM_ERROR_TYPE_MISMATCH));

    // An arming command that is neither 1 nor 0 (NaN, 7) is refused, not read as a disarm.
    for p1 in [NAN, 7.0, -1.0] {
        assert_eq!(
            gcs.command(
                C::MAV_CMD_COMPONENT_ARM_DISARM,
                [p1, NAN, NAN, NAN, NAN, NAN, NAN]
            )
            .await,
            denied,
            "ARM_DISARM {p1}"
        );
    }

    // Take off to 4 m.
    assert_eq!(
        gcs.command(
            C::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, NAN, NAN, NAN, NAN, NAN, NAN]
        )
        .await,
        ok
    );
    let mut takeoff = [NAN; 7];
    takeoff[6] = home_alt + 4.0;
    assert_eq!(gcs.command(C::MAV_CMD_NAV_TAKEOFF, takeoff).await, ok);
    assert!(
        common::sim_wait_until(&running, 20.0, |s| s.mode == FlightMode::Hold && !s.landed).await,
        "take-off did not end in Hold"
    );
    common::sim_sleep(&running, 2.0).await;
    println!("after take-off to 4 m: {:.2} m", height(&running));

    // NAV_TAKEOFF in the air climbs to the altitude asked; asked again, it stays there.
    takeoff[6] = home_alt + 7.0;
    for _ in 0..2 {
        assert_eq!(gcs.command(C::MAV_CMD_NAV_TAKEOFF, takeoff).await, ok);
        common::sim_sleep(&running, 1.0).await;
        assert!(
            common::sim_wait_until(&running, 20.0, |s| s.mode == FlightMode::Hold).await,
            "take-off in the air did not end"
        );
        common::sim_sleep(&running, 2.0).await;
        let h = height(&running);
        println!("take-off to 7 m in the air: {h:.2} m");
        assert!(
            (h - 7.0).abs() < 0.5,
            "take-off to 7 m in the air: {h:.2} m"
        );
    }

    // Repositions to impossible places: refused, and the vehicle does not move.
    let p0 = running.snapshot().estimate.position;
    let here = running.snapshot().position().unwrap();
    let (lat, lon) = (here.lat_deg as f32, here.lon_deg as f32);
    for (what, p) in [
        ("latitude 91", reposition(91.0, lon, home_alt + 7.0)),
        (
            "latitude -inf",
            reposition(f32::NEG_INFINITY, lon, home_alt + 7.0),
        ),
        ("longitude 200", reposition(lat, 200.0, home_alt + 7.0)),
        ("latitude only", reposition(lat, NAN, home_alt + 7.0)),
        ("altitude 1e30", reposition(lat, lon, 1e30)),
        ("altitude inf", reposition(NAN, NAN, f32::INFINITY)),
        ("speed 1e30", [1e30, 1.0, 0.0, NAN, NAN, NAN, NAN]),
        ("speed inf", [f32::INFINITY, 1.0, 0.0, NAN, NAN, NAN, NAN]),
        ("yaw inf", [-1.0, 1.0, 0.0, f32::INFINITY, NAN, NAN, NAN]),
    ] {
        assert_eq!(
            gcs.command(C::MAV_CMD_DO_REPOSITION, p).await,
            denied,
            "{what}"
        );
    }
    let mut absurd = [NAN; 7];
    absurd[6] = 1e30;
    assert_eq!(
        gcs.command(C::MAV_CMD_NAV_TAKEOFF, absurd).await,
        denied,
        "take-off to 1e30 m"
    );
    // The same through COMMAND_INT (x, y: degrees·1e7).
    gcs.drain().await;
    gcs.send(&MavMessage::COMMAND_INT(mav::COMMAND_INT_DATA {
        param1: -1.0,
        param2: 1.0,
        param3: 0.0,
        param4: NAN,
        x: 950_000_000,
        y: (lon * 1e7) as i32,
        z: home_alt + 7.0,
        command: C::MAV_CMD_DO_REPOSITION,
        target_system: 1,
        target_component: 1,
        frame: mav::MavFrame::MAV_FRAME_GLOBAL,
        current: 0,
        autocontinue: 0,
    }))
    .await;
    let r = gcs
        .wait_for(1.0, |m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == C::MAV_CMD_DO_REPOSITION => Some(a.result),
            _ => None,
        })
        .await;
    assert_eq!(r, denied, "COMMAND_INT reposition to 95°N");
    common::sim_sleep(&running, 2.0).await;
    let moved = (running.snapshot().estimate.position - p0).norm();
    println!("after the impossible targets: moved {moved:.2} m");
    assert!(
        moved < 0.5,
        "moved {moved:.2} m towards an impossible target"
    );
    assert_eq!(running.snapshot().mode, FlightMode::Hold);

    // DO_CHANGE_SPEED -1 (no change) and -2 (default) are the spec's: accepted; NaN is not.
    let speed = |v: f32| [1.0, v, -1.0, NAN, NAN, NAN, NAN];
    assert_eq!(
        gcs.command(C::MAV_CMD_DO_CHANGE_SPEED, speed(-1.0)).await,
        ok
    );
    assert_eq!(
        gcs.command(C::MAV_CMD_DO_CHANGE_SPEED, speed(-2.0)).await,
        ok
    );
    assert_eq!(
        gcs.command(C::MAV_CMD_DO_CHANGE_SPEED, speed(NAN)).await,
        denied
    );
    assert_eq!(
        gcs.command(C::MAV_CMD_DO_CHANGE_SPEED, speed(-7.0)).await,
        denied
    );

    // The fuselage as a gimbal: a quaternion of norm 2 is not an attitude.
    let fuselage = running.snapshot().fuselage;
    gcs.send(&MavMessage::GIMBAL_MANAGER_SET_ATTITUDE(
        mav::GIMBAL_MANAGER_SET_ATTITUDE_DATA {
            q: [1.9, 0.0, 0.6, 0.0],
            angular_velocity_x: NAN,
            angular_velocity_y: NAN,
            angular_velocity_z: NAN,
            target_system: 1,
            target_component: 1,
            ..mav::GIMBAL_MANAGER_SET_ATTITUDE_DATA::DEFAULT
        },
    ))
    .await;
    common::sim_sleep(&running, 1.0).await;
    assert_eq!(
        running.snapshot().fuselage,
        fuselage,
        "a gimbal quaternion of norm 2 moved the fuselage"
    );

    // Offboard on velocity setpoints; then zero and scaled quaternions and global targets at
    // 95°N or 1e30 m among them for 1.5 s: ignored, the vehicle hovers on (before: 0.5–1 s of
    // zero quaternions put it into the ground).
    let h0 = height(&running);
    let p0 = running.snapshot().estimate.position;
    let (lat_int, lon_int) = ((lat * 1e7) as i32, (lon * 1e7) as i32);
    for _ in 0..10 {
        gcs.send(&stop_target()).await;
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(gcs.mode(6.0, 0.0).await, ok, "offboard");
    let mut worst_tilt: f64 = 0.0;
    for i in 0..75 {
        gcs.send(&stop_target()).await;
        let q = if i % 2 == 0 {
            [0.0; 4]
        } else {
            [0.0, 0.0, 3.0, 0.0]
        };
        gcs.send(&attitude_target(q)).await;
        let global = if i % 2 == 0 {
            global_target(950_000_000, lon_int, home_alt + 7.0)
        } else {
            global_target(lat_int, lon_int, 1e30)
        };
        gcs.send(&global).await;
        gcs.send(&absurd_local(i)).await;
        common::sim_sleep(&running, 0.02).await;
        worst_tilt = worst_tilt.max(tilt_deg(&running));
    }
    let s = running.snapshot();
    let h1 = height(&running);
    println!(
        "1.5 s of zero and scaled attitude quaternions: height {h0:.2} → {h1:.2} m, tilt up to {worst_tilt:.1}°"
    );
    assert!(s.armed && s.mode == FlightMode::Offboard, "{:?}", s.mode);
    assert!((h1 - h0).abs() < 0.5, "height {h0:.2} → {h1:.2} m");
    assert!(worst_tilt < 10.0, "tilt {worst_tilt:.1}°");
    let moved = (s.estimate.position - p0).norm();
    assert!(
        moved < 0.5,
        "moved {moved:.2} m towards an impossible target"
    );
    assert_eq!(gcs.mode(4.0, 3.0).await, ok, "back to Hold");
    common::sim_sleep(&running, 2.0).await;

    // MISSION_CLEAR_ALL while the mission is flown: stop and hold, not the deleted leg on.
    let here = running.snapshot().position().unwrap();
    let frame = t3_hal::geo::LocalFrame::new(running.snapshot().origin.unwrap());
    let p = running.snapshot().estimate.position;
    let far = frame.to_geo(&[p[0] + 60.0, p[1], p[2]]);
    let wp = |seq: u16, lat: f64, lon: f64| mav::MISSION_ITEM_INT_DATA {
        seq,
        command: mav::MavCmd::MAV_CMD_NAV_WAYPOINT,
        frame: mav::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        x: (lat * 1e7).round() as i32,
        y: (lon * 1e7).round() as i32,
        z: 7.0,
        target_system: 1,
        target_component: 1,
        autocontinue: 1,
        ..mav::MISSION_ITEM_INT_DATA::DEFAULT
    };
    let items = [
        wp(0, here.lat_deg, here.lon_deg),
        wp(1, far.lat_deg, far.lon_deg),
    ];
    assert_eq!(
        gcs.upload(mav::MavMissionType::MAV_MISSION_TYPE_MISSION, &items)
            .await,
        Some(mav::MavMissionResult::MAV_MISSION_ACCEPTED)
    );
    assert_eq!(gcs.mode(4.0, 4.0).await, ok, "mission");
    assert!(
        common::sim_wait_until(&running, 20.0, |s| s.estimate.velocity[0] > 3.0).await,
        "the mission did not fly north"
    );
    gcs.drain().await;
    gcs.send(&MavMessage::MISSION_CLEAR_ALL(
        mav::MISSION_CLEAR_ALL_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: mav::MavMissionType::MAV_MISSION_TYPE_MISSION,
        },
    ))
    .await;
    let acked = gcs
        .wait_for(1.0, |m| match m {
            MavMessage::MISSION_ACK(a) => Some(a.mavtype),
            _ => None,
        })
        .await;
    assert_eq!(acked, Some(mav::MavMissionResult::MAV_MISSION_ACCEPTED));
    let at_clear = running.snapshot().estimate.position;
    common::sim_sleep(&running, 6.0).await;
    let s = running.snapshot();
    let on = (s.estimate.position - at_clear).norm();
    println!(
        "after MISSION_CLEAR_ALL in flight: {:?}, {on:.1} m further",
        s.mode
    );
    assert_eq!(s.mode, FlightMode::Hold);
    assert!(on < 8.0, "flew the deleted leg on for {on:.1} m");
    assert!(s.estimate.velocity.norm() < 0.5, "{}", s.estimate.velocity);

    assert_eq!(gcs.command(C::MAV_CMD_NAV_LAND, [NAN; 7]).await, ok);
    assert!(
        common::sim_wait_until(&running, 40.0, |s| !s.armed).await,
        "no disarm after landing"
    );
    cancel.cancel();
    running.stop().unwrap();
}
