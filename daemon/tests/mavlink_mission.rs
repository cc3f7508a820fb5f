//! The mission protocol and the executor together over MAVLink (the `mavlink` crate as the
//! ground station): MISSION_CURRENT's `mission_state` through upload (not started), Mission
//! (active), Hold (paused), Mission again (active, at the same item), a re-upload while flying
//! (the new mission from its item 0), the end (complete); a fence that the mission leaves refuses
//! arming with the reason.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use std::time::Duration;

use common::MissionClient as _;
use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::link::LinkKind;
use t3_hal::geo::{GeoPoint, LocalFrame};
use tokio_util::sync::CancellationToken;

const SPEED: f64 = 5.0;

fn item(
    command: mav::MavCmd,
    frame: mav::MavFrame,
    north: f64,
    east: f64,
    alt: f32,
) -> mav::MISSION_ITEM_INT_DATA {
    let g = LocalFrame::new(GeoPoint {
        lat_deg: 47.397742,
        lon_deg: 8.545594,
        alt_m: 488.0,
    })
    .to_geo(&[north, east, 0.0]);
    mav::MISSION_ITEM_INT_DATA {
        param1: 0.0,
        param2: 1.0,
        param3: 0.0,
        param4: f32::NAN,
        x: (g.lat_deg * 1e7).round() as i32,
        y: (g.lon_deg * 1e7).round() as i32,
        z: alt,
        seq: 0,
        command,
        target_system: 1,
        target_component: 1,
        frame,
        current: 0,
        autocontinue: 1,
        mission_type: mav::MavMissionType::MAV_MISSION_TYPE_MISSION,
    }
}

#[allow(deprecated)] // MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: what ground stations send
fn wp(north: f64, east: f64) -> mav::MISSION_ITEM_INT_DATA {
    item(
        mav::MavCmd::MAV_CMD_NAV_WAYPOINT,
        mav::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        north,
        east,
        5.0,
    )
}

fn arm() -> [f32; 7] {
    let nan = f32::NAN;
    [1.0, nan, nan, nan, nan, nan, nan]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mission_state_through_pause_resume_reupload_and_the_end() {
    let cancel = CancellationToken::new();
    let (running, gcs) = common::daemon(SPEED, 13, LinkKind::Gcs, &cancel).await;
    let deadline = tokio::time::Instant::now() + Duration::from_secs(20);
    while !running.snapshot().estimate.healthy || running.snapshot().home.is_none() {
        assert!(tokio::time::Instant::now() < deadline, "never healthy");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert_eq!(
        gcs.current().await.map(|c| c.1),
        Some(mav::MissionState::MISSION_STATE_NO_MISSION)
    );

    // A fence (inclusion circle of 15 m) that the mission leaves: arming is refused, with why.
    let mut circle = item(
        mav::MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        mav::MavFrame::MAV_FRAME_GLOBAL,
        0.0,
        0.0,
        0.0,
    );
    circle.param1 = 15.0;
    let mission = [wp(10.0, 0.0), wp(10.0, 25.0), wp(0.0, 10.0)];
    assert_eq!(
        gcs.upload(mav::MavMissionType::MAV_MISSION_TYPE_FENCE, &[circle])
            .await,
        Some(mav::MavMissionResult::MAV_MISSION_ACCEPTED)
    );
    assert_eq!(
        gcs.upload(mav::MavMissionType::MAV_MISSION_TYPE_MISSION, &mission)
            .await,
        Some(mav::MavMissionResult::MAV_MISSION_ACCEPTED)
    );
    assert_eq!(
        gcs.current().await.map(|c| c.1),
        Some(mav::MissionState::MISSION_STATE_NOT_STARTED)
    );
    assert_eq!(
        gcs.command(mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm())
            .await,
        Some(mav::MavResult::MAV_RESULT_DENIED)
    );
    // The reason is longer than one STATUSTEXT: chunks with one id, joined in order.
    let mut why = String::new();
    gcs.wait_for(1.0, |m| match m {
        MavMessage::STATUSTEXT(t) => {
            let part = t.text.to_str().unwrap_or("").trim_end_matches('\0');
            why.push_str(part);
            (t.id == 0 || part.len() < 50).then_some(())
        }
        _ => None,
    })
    .await;
    assert!(
        why.contains("mission item 1 is outside the geofence"),
        "{why}"
    );
    // Cleared, the fence lets it arm.
    assert_eq!(
        gcs.upload(mav::MavMissionType::MAV_MISSION_TYPE_FENCE, &[])
            .await,
        Some(mav::MavMissionResult::MAV_MISSION_ACCEPTED)
    );
    assert_eq!(
        gcs.command(mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm())
            .await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    // Mission: it takes off and the mission is active.
    assert_eq!(
        gcs.mode(4.0, 4.0).await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(30.0 / SPEED + 2.0);
    loop {
        let (seq, state) = gcs.current().await.unwrap();
        assert_eq!(state, mav::MissionState::MISSION_STATE_ACTIVE);
        if seq >= 1 {
            break;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "item 0 never reached"
        );
    }
    // Hold: paused at the same item; Mission again: active at it.
    assert_eq!(
        gcs.mode(4.0, 3.0).await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    let (paused_at, state) = gcs.current().await.unwrap();
    assert_eq!(state, mav::MissionState::MISSION_STATE_PAUSED);
    common::sim_sleep(&running, 2.0).await;
    assert_eq!(
        gcs.mode(4.0, 4.0).await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    let (resumed_at, state) = gcs.current().await.unwrap();
    assert_eq!(state, mav::MissionState::MISSION_STATE_ACTIVE);
    assert_eq!(resumed_at, paused_at, "resumed at the paused item");
    // A new mission while flying: it flies the new one from its item 0.
    let new = [wp(-10.0, 0.0), wp(-10.0, -10.0)];
    assert_eq!(
        gcs.upload(mav::MavMissionType::MAV_MISSION_TYPE_MISSION, &new)
            .await,
        Some(mav::MavMissionResult::MAV_MISSION_ACCEPTED)
    );
    let (seq, _) = gcs.current().await.unwrap();
    assert_eq!(seq, 0, "the new mission starts at item 0");
    // To the end: both items reached, complete.
    let mut reached = Vec::new();
    let complete = gcs
        .wait_for(60.0 / SPEED + 5.0, |m| match m {
            MavMessage::MISSION_ITEM_REACHED(r) => {
                reached.push(r.seq);
                None
            }
            MavMessage::MISSION_CURRENT(c)
                if c.mission_state == mav::MissionState::MISSION_STATE_COMPLETE =>
            {
                Some(c.seq)
            }
            _ => None,
        })
        .await;
    assert!(complete.is_some(), "never complete; reached {reached:?}");
    assert!(reached.ends_with(&[0, 1]), "reached {reached:?}");
    let p = running.snapshot().estimate.position;
    println!("complete at {p:?}, reached {reached:?}");
    assert!(
        (p.xy() - nalgebra::Vector2::new(-10.0, -10.0)).norm() < 1.5,
        "{p}"
    );
    cancel.cancel();
    running.stop().unwrap();
}
