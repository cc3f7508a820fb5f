//! `t3d mission run`'s runner on the example missions: the ones that must pass pass (every
//! waypoint within its acceptance radius, in the corridor, landed and disarmed), the posture items
//! move the fuselage, a mission outside its fence is refused; the same seed gives the same flight.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use std::path::PathBuf;

use t3_daemon::mission_run::{RunOptions, run};
use t3_mission::Plan;

fn example(name: &str) -> Plan {
    Plan::load(
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../examples/missions")
            .join(name),
    )
    .unwrap()
}

#[test]
fn the_example_missions_pass_or_fail_as_they_should() {
    for name in [
        "square.plan",
        "survey.plan",
        "posture.plan",
        "jump-loop.waypoints",
    ] {
        let r = run(&example(name), &RunOptions::default()).unwrap();
        println!(
            "{name}: passed {} in {:.1} s simulated; {} waypoints, worst closest approach {:.2} m; track error max {:.2} m; fuselage tilt {:.2}° ({:.2}° while level); {:.2} Wh {:?}",
            r.passed,
            r.sim_time_s,
            r.waypoints.len(),
            r.waypoints.iter().map(|w| w.error_m).fold(0.0, f64::max),
            r.max_track_error_m,
            r.max_fuselage_tilt_deg,
            r.max_level_tilt_deg,
            r.energy_wh,
            r.reasons
        );
        assert!(r.passed, "{name}: {:?}", r.reasons);
        assert!(r.waypoints.iter().all(|w| w.reached_at.is_some()));
        assert!(r.max_track_error_m < 5.0);
        // Corners are blended, not jumped: the TGP tilts less than 30° (square 21°, survey 27°;
        // 37° and 40°, at the 40° limit, when the setpoint's velocity jumped at each corner).
        assert!(
            r.max_tgp_tilt_deg < 30.0,
            "{name}: TGP tilt {:.1}°",
            r.max_tgp_tilt_deg
        );
    }
    // The posture items pitch the fuselage 15° down and back.
    let r = run(&example("posture.plan"), &RunOptions::default()).unwrap();
    assert!(
        (13.0..18.0).contains(&r.max_fuselage_tilt_deg),
        "{}",
        r.max_fuselage_tilt_deg
    );
    assert!(r.max_level_tilt_deg < 2.0, "{}", r.max_level_tilt_deg);

    let r = run(&example("fence-violation.plan"), &RunOptions::default()).unwrap();
    assert!(!r.passed);
    assert!(
        r.reasons.iter().any(|w| w.contains("outside the geofence")),
        "{:?}",
        r.reasons
    );
    assert!(
        r.waypoints.iter().all(|w| w.reached_at.is_none()),
        "not flown"
    );
    assert!(r.sim_time_s < 30.0, "refused at arming: {}", r.sim_time_s);
}

#[test]
fn a_corridor_too_narrow_fails_and_a_seed_replays() {
    let plan = example("square.plan");
    let tight = run(
        &plan,
        &RunOptions {
            corridor_m: 0.05,
            ..RunOptions::default()
        },
    )
    .unwrap();
    assert!(!tight.passed);
    assert!(
        tight.reasons.iter().any(|r| r.contains("corridor")),
        "{:?}",
        tight.reasons
    );
    let a = run(&plan, &RunOptions::default()).unwrap();
    let b = run(&plan, &RunOptions::default()).unwrap();
    assert_eq!(a.track, b.track, "same seed, same flight");
    let c = run(
        &plan,
        &RunOptions {
            seed: 2,
            ..RunOptions::default()
        },
    )
    .unwrap();
    assert_ne!(a.track, c.track);
    // The physics at 500 Hz (the fast option) flies it the same way, within a few centimetres.
    let fast = run(
        &plan,
        &RunOptions {
            physics_hz: 500.0,
            ..RunOptions::default()
        },
    )
    .unwrap();
    assert!(fast.passed, "{:?}", fast.reasons);
    for (w1, w2) in a.waypoints.iter().zip(&fast.waypoints) {
        assert!((w1.error_m - w2.error_m).abs() < 0.1, "{w1:?} {w2:?}");
    }
    // In a 4 m/s wind from the east it still passes.
    let w = run(
        &plan,
        &RunOptions {
            wind: Some((4.0, 90.0)),
            ..RunOptions::default()
        },
    )
    .unwrap();
    assert!(w.passed, "{:?}", w.reasons);
}

fn at(north: f64, east: f64) -> (f64, f64) {
    let g = t3_hal::geo::LocalFrame::new(t3_hal::geo::GeoPoint {
        lat_deg: 47.397742,
        lon_deg: 8.545594,
        alt_m: 488.0,
    })
    .to_geo(&[north, east, 0.0]);
    (g.lat_deg, g.lon_deg)
}

fn plan_of(mission: Vec<t3_mission::MissionItem>) -> Plan {
    Plan {
        home: Some(t3_hal::geo::GeoPoint {
            lat_deg: 47.397742,
            lon_deg: 8.545594,
            alt_m: 488.0,
        }),
        mission,
        ..Plan::default()
    }
}

fn wp(north: f64, east: f64, alt: f32) -> t3_mission::MissionItem {
    let (lat, lon) = at(north, east);
    t3_mission::MissionItem::waypoint(lat, lon, alt)
}

fn rtl() -> t3_mission::MissionItem {
    t3_mission::MissionItem {
        frame: t3_mission::frame::MISSION,
        command: t3_mission::cmd::NAV_RETURN_TO_LAUNCH,
        params: [0.0; 4],
        x: 0,
        y: 0,
        z: 0.0,
        ..wp(0.0, 0.0, 0.0)
    }
}

#[test]
fn an_exclusion_zone_on_the_way_holds_the_vehicle_and_the_mission_fails() {
    // Waypoints outside an exclusion circle; the straight leg between them crosses it.
    let mut plan = plan_of(vec![wp(0.0, 20.0, 6.0), wp(20.0, 0.0, 6.0), rtl()]);
    let (lat, lon) = at(10.0, 10.0);
    plan.fence = vec![t3_mission::MissionItem {
        frame: t3_mission::frame::GLOBAL,
        command: t3_mission::cmd::FENCE_CIRCLE_EXCLUSION,
        params: [4.0, 0.0, 0.0, 0.0],
        z: 0.0,
        ..t3_mission::MissionItem::waypoint(lat, lon, 0.0)
    }];
    let r = run(
        &plan,
        &RunOptions {
            timeout_s: Some(90.0),
            ..RunOptions::default()
        },
    )
    .unwrap();
    println!("{:?}", r.reasons);
    assert!(!r.passed);
    assert!(
        r.reasons
            .iter()
            .any(|w| w.contains("failsafe: Geofence breached: holding")),
        "{:?}",
        r.reasons
    );
    // It held where it met the fence: just inside the circle's edge, not beyond it.
    let (_, last) = *r.track.last().unwrap();
    let d = (last.xy() - nalgebra::Vector2::new(10.0, 10.0)).norm();
    assert!(
        (2.5..4.5).contains(&d),
        "held {d:.2} m from the zone's centre"
    );
}

#[test]
fn return_goes_to_the_nearest_rally_point() {
    let mut plan = plan_of(vec![wp(0.0, 30.0, 6.0), wp(30.0, 30.0, 6.0), rtl()]);
    let (lat, lon) = at(30.0, 36.0);
    plan.rally = vec![t3_mission::MissionItem {
        frame: t3_mission::frame::GLOBAL_RELATIVE_ALT,
        command: t3_mission::cmd::RALLY_POINT,
        params: [0.0; 4],
        ..t3_mission::MissionItem::waypoint(lat, lon, 5.0)
    }];
    let r = run(&plan, &RunOptions::default()).unwrap();
    assert!(r.passed, "{:?}", r.reasons);
    let (_, last) = *r.track.last().unwrap();
    let d = (last.xy() - nalgebra::Vector2::new(30.0, 36.0)).norm();
    println!("landed {d:.2} m from the rally point");
    assert!(d < 1.0, "landed {d:.2} m from the rally point");
}

#[test]
fn a_region_of_interest_turns_the_vehicle_to_face_it() {
    let (lat, lon) = at(40.0, 0.0);
    let roi = t3_mission::MissionItem {
        frame: t3_mission::frame::GLOBAL_RELATIVE_ALT,
        command: t3_mission::cmd::DO_SET_ROI_LOCATION,
        params: [0.0; 4],
        ..t3_mission::MissionItem::waypoint(lat, lon, 0.0)
    };
    // Face a point 40 m north while flying east, then hold at the end of the leg.
    let mut loiter = wp(0.0, 20.0, 6.0);
    loiter.command = t3_mission::cmd::NAV_LOITER_TIME;
    loiter.params = [5.0, 0.0, 0.0, 0.0];
    let plan = plan_of(vec![roi, wp(0.0, 0.0, 6.0), loiter]);
    let r = run(&plan, &RunOptions::default()).unwrap();
    assert!(r.passed, "{:?}", r.reasons);
    // While loitering at (0, 20): the bearing to (40, 0) is atan2(-20, 40).
    let want = (-20.0f64).atan2(40.0);
    let loitering: Vec<f64> = r
        .samples
        .iter()
        .filter(|s| {
            (s.position.xy() - nalgebra::Vector2::new(0.0, 20.0)).norm() < 1.0
                && s.position[2] < -4.0
        })
        .map(|s| s.yaw)
        .collect();
    assert!(!loitering.is_empty());
    let last = *loitering.last().unwrap();
    println!(
        "heading at the loiter point {:.1}°, the ROI's bearing {:.1}°",
        last.to_degrees(),
        want.to_degrees()
    );
    assert!((last - want).abs() < 5f64.to_radians(), "{last} vs {want}");
}
