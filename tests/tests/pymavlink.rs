//! pymavlink (PyPI, pinned) against `t3d`: identity, AUTOPILOT_VERSION, parameters, SYS_STATUS
//! health, two ground stations, arming, take-off, SET_MODE reflected in the heartbeat within
//! 1.3 s, retries, land and auto-disarm.

mod support;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymavlink_ground_stations_fly_t3d() {
    let out = support::fly_client("pymavlink_gcs.py", 4.0, 3).await;
    assert!(
        out.contains("second ground station receives telemetry")
            && out.contains("landed and disarmed"),
        "{out}"
    );
}
