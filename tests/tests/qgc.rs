//! QGroundControl's connection sequence and fly-view actions, emulated with pymavlink (PyPI,
//! pinned) against `t3d`: see `python/qgc_connect.py`.

mod support;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn qgroundcontrol_connects_and_flies_t3d() {
    let out = support::fly_client("qgc_connect.py", 4.0, 6).await;
    for step in [
        "1 AUTOPILOT_VERSION",
        "2 AVAILABLE_MODES: 12 modes",
        "3 COMPONENT_METADATA: mftp://[;comp=1]/component/general.json",
        "4 parameters:",
        "4 parameter metadata: all",
        "5-7 mission, fence and rally downloaded",
        "8 gimbal:",
        "plan: mission (2), fence (4 vertices), rally (1)",
        "take-off before arming",
        "goto: arrived",
        "SET_MODE Mission in the heartbeat",
        "mission: items 0 and 1 reached",
        "return: landed",
    ] {
        assert!(out.contains(step), "missing {step:?} in\n{out}");
    }
}
