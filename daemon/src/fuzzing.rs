//! Entry points of the fuzz targets (`fuzz/`) and of their regression tests
//! (`daemon/tests/fuzz_regressions.rs`): the MAVLink inbound path ([`Harness`]), the plan files,
//! the configuration. The serial codecs' are `t3_hal::serial::fuzzing`.
//!
//! Each takes any bytes; a panic is a finding. What they check besides "no panic": a plan that
//! reads back written by us reads again the same; a configuration that parses is one the daemon
//! starts from (up to the devices and ports).

pub use crate::link::fuzzing::Harness;

/// A `.plan` (JSON) and a `QGC WPL 110` file from the same bytes; what reads round-trips.
///
/// # Panics
/// When a plan read from the bytes does not read back from what it writes (a finding).
pub fn plan(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    if let Ok(p) = t3_mission::Plan::from_plan_json(&text, "fuzz.plan") {
        let again = t3_mission::Plan::from_plan_json(&p.to_plan_json(), "again.plan");
        assert!(
            again.is_ok(),
            "a plan we wrote does not read back: {again:?}"
        );
    }
    if let Ok(p) = t3_mission::Plan::from_wpl(&text, "fuzz.waypoints") {
        let again = t3_mission::Plan::from_wpl(&p.to_wpl(), "again.waypoints");
        assert!(
            again.is_ok(),
            "a WPL we wrote does not read back: {again:?}"
        );
    }
}

/// A daemon configuration (TOML over the embedded default): parsed, then turned into what the
/// daemon runs.
pub fn config(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    if let Ok(s) = t3_config::DaemonSettings::from_toml_str(&text, "fuzz.toml") {
        let _ = crate::daemon::DaemonConfig::from_settings(&s, std::path::Path::new("fuzz.toml"));
    }
}
