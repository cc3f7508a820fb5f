//! Hostile and malformed input against a hovering `t3d`, sent with pymavlink (PyPI, pinned): see
//! `python/bad_input.py`. Every case gets the right NACK or silence, and the vehicle flies on.

mod support;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_refused_and_the_vehicle_flies_on() {
    let out = support::fly_client("bad_input.py", 4.0, 8).await;
    for step in [
        "garbage:",
        "other targets: silence",
        "parameters: out of range",
        "command arguments: 14 refused",
        "abandoned upload:",
        "still hovering",
        "landed and disarmed",
    ] {
        assert!(out.contains(step), "missing {step:?} in\n{out}");
    }
}
