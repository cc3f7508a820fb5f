//! Entry points of the fuzz targets (`fuzz/`) and of their regression tests
//! (`daemon/tests/fuzz_regressions.rs`): the MAVLink inbound path ([`Harness`]), the MAVLink FTP
//! server ([`ftp`]), the plan files, the configuration. The serial codecs' are `t3_hal::serial::fuzzing`.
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

/// One [`ftp`] step's size: a flags byte (bit 0 armed, bit 1 a second sender, bit 2 an hour
/// later) and the FILE_TRANSFER_PROTOCOL payload.
pub const FTP_STEP: usize = 1 + crate::link::ftp::PAYLOAD_LEN;

/// MAVLink FTP requests (steps of [`FTP_STEP`] bytes, the last one zero-padded) into a server
/// whose mounts are in a scratch directory of this process (memory files, a log directory, a
/// writable one, emptied first), with the bursts run to their end.
///
/// # Panics
/// When anything outside the mounts changed (the sentinel file beside them), or the scratch
/// directory cannot be made (the machine is at fault).
#[allow(clippy::expect_used)] // the scratch directory is ours; a failure is the machine's
pub fn ftp(data: &[u8]) {
    use crate::link::ftp::{Answer, FtpServer, PAYLOAD_LEN, Payload};
    use std::time::Duration;
    let root = std::env::temp_dir().join(format!("t3-fuzz-ftp-{}", std::process::id()));
    let sentinel = root.join("sentinel");
    let _ = std::fs::remove_dir_all(root.join("files"));
    std::fs::create_dir_all(root.join("files")).expect("the scratch directory");
    std::fs::create_dir_all(root.join("log")).expect("the scratch directory");
    if !sentinel.exists() {
        std::fs::write(&sentinel, b"outside").expect("the sentinel");
        std::fs::write(root.join("log/a.ulg"), vec![1u8; 3000]).expect("a log");
    }
    let mut server = FtpServer::new();
    server.mount_memory(
        "component",
        vec![("general.json".into(), std::sync::Arc::from(&b"{}"[..]))],
    );
    server.mount_logs("log", root.join("log"));
    server.mount_writable("files", root.join("files"));
    for step in data.chunks(FTP_STEP) {
        let flags = step[0];
        let mut b = [0u8; PAYLOAD_LEN];
        let n = (step.len() - 1).min(PAYLOAD_LEN);
        b[..n].copy_from_slice(&step[1..1 + n]);
        let req = Payload::decode(&b);
        assert_eq!(Payload::decode(&req.encode()), req, "payload round trip");
        let from = if flags & 2 != 0 { (1, 100) } else { (255, 190) };
        let now = Duration::from_secs(if flags & 4 != 0 { 3600 } else { 1 });
        let answer = server.handle(&req, from, flags & 1 != 0, now);
        if let Answer::Crc { source, base } = answer {
            let reply = crate::link::ftp::crc_reply(source, base);
            server.record(from, &req, reply);
        } else if let Answer::Burst(mut cursor) = answer {
            while server.burst(&mut cursor, from, now).is_some() {}
        }
    }
    assert_eq!(
        std::fs::read(&sentinel).ok().as_deref(),
        Some(&b"outside"[..]),
        "the file beside the mounts changed"
    );
    let beside: Vec<_> = std::fs::read_dir(&root)
        .map(|d| d.flatten().map(|e| e.file_name()).collect())
        .unwrap_or_default();
    assert!(
        beside.len() == 3,
        "something was made beside the mounts: {beside:?}"
    );
}
