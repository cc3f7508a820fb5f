//! MAVSDK-Python 4.1 (PyPI, pinned) flies `t3d`: connect, health_all_ok, parameters, arm, take
//! off, land, auto-disarm.

mod support;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mavsdk_flies_t3d() {
    let out = support::fly_client("mavsdk_flight.py", 3.0, 4).await;
    assert!(
        out.contains("health_all_ok") && out.contains("landed and disarmed"),
        "{out}"
    );
}
