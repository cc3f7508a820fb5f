//! The telemetry log (`tlog = true`): a pymavlink ground station flies `t3d` (take-off, land),
//! then pymavlink reads the `.tlog` the link wrote — the way MAVProxy and QGroundControl replay
//! one — and finds both directions of the conversation, in time order.

mod support;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_tlog_holds_both_directions_and_pymavlink_reads_it() {
    let dir = std::env::temp_dir().join(format!("t3-tlog-{}", std::process::id()));
    let logs = dir.clone();
    support::fly_client_full(
        "pymavlink_gcs.py",
        4.0,
        3,
        t3_daemon::link::LinkKind::Gcs,
        move |cfg| {
            cfg.log = Some(t3_daemon::flight_log::LogConfig::with_defaults(logs));
            cfg.tlog = true;
        },
        |peer, daemon| vec![peer.to_string(), daemon.to_string(), "4".into()],
    )
    .await;
    let tlog = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "tlog"))
        .expect("a .tlog in the log directory");
    assert!(
        tlog.file_name()
            .unwrap()
            .to_string_lossy()
            .ends_with("_udp0.tlog"),
        "{}",
        tlog.display()
    );
    // The writer thread flushes as its queue empties; give it a moment after the stop.
    std::thread::sleep(std::time::Duration::from_millis(300));
    let python = support::venv_python();
    let out = std::process::Command::new(python)
        .arg(support::root().join("python/tlog_check.py"))
        .arg(&tlog)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stdout}");
    // The Rust reader agrees on the count.
    let bytes = std::fs::read(&tlog).unwrap();
    let n = t3_daemon::link::tlog::read(&bytes).len();
    assert!(
        stdout.contains(&format!("records {n}")),
        "rust reader: {n}\n{stdout}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
