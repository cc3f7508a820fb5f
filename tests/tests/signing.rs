//! MAVLink 2 signing with pymavlink (PyPI, pinned): on a link that requires it, the right key
//! commands the vehicle; no key, a wrong key, a MAVLink 1 frame and a replayed signed command are
//! dropped — the vehicle does not arm — and SYS_STATUS counts them.

mod support;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_the_right_key_arms_the_vehicle() {
    use t3_config::daemon::{LinkSecurity, SigningMode};
    let dir = std::env::temp_dir().join(format!("t3-signing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let key: [u8; 32] = std::array::from_fn(|i| (i as u8).wrapping_mul(37).wrapping_add(11));
    let key_file = dir.join("signing.key");
    t3_daemon::link::signing::store_key(&key_file, &key).unwrap();
    let hex: String = key.iter().map(|b| format!("{b:02x}")).collect();
    let state = dir.clone();
    let out = support::fly_client_full(
        "signing_check.py",
        2.0,
        5,
        t3_daemon::link::LinkKind::Gcs,
        move |cfg| {
            cfg.state_dir = Some(state);
            cfg.signing = Some(t3_daemon::daemon::SigningConfig {
                key_file: Some(key_file),
                security: vec![LinkSecurity {
                    signing: SigningMode::Require,
                    secure: false,
                }],
            });
        },
        move |peer, daemon| vec![peer.to_string(), daemon.to_string(), hex],
    )
    .await
    .0;
    assert!(out.contains("right key: armed"), "{out}");
    assert!(
        out.contains("signing: right key commands, none of the others"),
        "{out}"
    );
    // The timestamp was saved at shutdown.
    let ts = std::fs::read_to_string(dir.join("signing.timestamp")).unwrap();
    assert!(ts.trim().parse::<u64>().unwrap() > 0);
    let _ = std::fs::remove_dir_all(&dir);
}
