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
    assert_eq!(r.sim_time_s, 0.0, "not flown");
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
