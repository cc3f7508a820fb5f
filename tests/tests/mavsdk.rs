//! MAVSDK-Python 4.1 (PyPI, pinned) flies `t3d`: connect, health_all_ok and armable, parameters,
//! mission upload/download, arm, take-off, goto, hold, gimbal (the fuselage), offboard velocity,
//! RTL, landing and auto-disarm.

mod support;

use t3_daemon::link::LinkKind;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mavsdk_flies_t3d() {
    let out = support::fly_client_on("mavsdk_flight.py", 3.0, 4, LinkKind::Onboard).await;
    for step in [
        "health_all_ok and armable",
        "mission: 3 items uploaded, downloaded and equal",
        "goto: arrived",
        "hold: settled",
        "gimbal: fuselage pitch",
        "offboard: velocity north",
        "rtl: landed",
    ] {
        assert!(out.contains(step), "missing {step:?} in\n{out}");
    }
}
