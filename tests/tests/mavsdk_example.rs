//! The reference MAVSDK-Python 4.1 example (`python/mavsdk_example.py`, a copy of the one the
//! team was handed, unchanged) flies `t3d` to its end: connect, health, mission upload, arm,
//! take-off, the three-waypoint mission to MISSION_STATE_COMPLETE, land, auto-disarm.

mod support;

use t3_daemon::link::LinkKind;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_mavsdk_example_flies_its_mission() {
    let out =
        support::fly_client_args("mavsdk_example.py", 4.0, 5, LinkKind::Onboard, |peer, _| {
            vec!["--url".into(), format!("udpin://127.0.0.1:{peer}")]
        })
        .await;
    for step in [
        "mission.upload_mission (3 items)",
        "reached takeoff altitude",
        "mission progress 3/3",
        "mission finished",
        "on ground",
        "disarmed - done",
    ] {
        assert!(out.contains(step), "missing {step:?} in\n{out}");
    }
    assert!(!out.contains("did not auto-disarm"), "{out}");
}
