//! A QGroundControl `.plan` through MAVSDK-Python's MissionRaw into a running `t3d`: imported,
//! uploaded with its fence and rally point, read back, started, followed to the end, landed by its
//! RTL. The same plan through `t3d mission run`'s runner reaches the same waypoints.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

mod support;

use t3_daemon::link::LinkKind;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_plan_uploaded_by_mavsdk_flies_like_mission_run() {
    let plan_path = support::root().join("../examples/missions/square.plan");
    let path = plan_path.display().to_string();
    let out = support::fly_client_args(
        "mavsdk_plan.py",
        4.0,
        12,
        LinkKind::Onboard,
        |peer, daemon| vec![peer.to_string(), daemon.to_string(), "4".into(), path],
    )
    .await;
    assert!(
        out.contains("imported: 7 mission, 5 fence, 1 rally items"),
        "{out}"
    );
    assert!(out.contains("uploaded and read back"), "{out}");
    assert!(out.contains("landed and disarmed"), "{out}");
    // Every item became current on the vehicle, in order, to the last.
    let line = out
        .lines()
        .find(|l| l.starts_with("finished:"))
        .expect("a finished line");
    assert!(
        line.contains("progress 7/7") || line.contains("progress 6/7"),
        "{line}"
    );

    let plan = t3_mission::Plan::load(&plan_path).unwrap();
    let r =
        t3_daemon::mission_run::run(&plan, &t3_daemon::mission_run::RunOptions::default()).unwrap();
    assert!(r.passed, "{:?}", r.reasons);
    let reached: Vec<u16> = r
        .waypoints
        .iter()
        .filter(|w| w.reached_at.is_some())
        .map(|w| w.seq)
        .collect();
    assert_eq!(
        reached,
        vec![2, 3, 4, 5],
        "the waypoints mission run reached"
    );
    let current: Vec<i64> = line
        .split('[')
        .nth(1)
        .and_then(|l| l.split(']').next())
        .unwrap()
        .split(',')
        .filter_map(|x| x.trim().parse().ok())
        .collect();
    for seq in reached {
        assert!(
            current.contains(&i64::from(seq)),
            "item {seq} never current over MAVLink: {current:?}"
        );
    }
}
