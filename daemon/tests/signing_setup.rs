//! SETUP_SIGNING: a key provisioned over a link marked secure is stored (mode 0600) and used; on
//! a link that is not secure, or while armed, it is refused; it never reaches the telemetry log.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use mavlink::dialects::common::{self as mav, MavMessage};
use t3_config::daemon::{LinkSecurity, SigningMode};
use t3_daemon::daemon::{DaemonConfig, SigningConfig};
use t3_daemon::link::LinkKind;
use tokio_util::sync::CancellationToken;

fn setup_signing(key: [u8; 32]) -> MavMessage {
    MavMessage::SETUP_SIGNING(mav::SETUP_SIGNING_DATA {
        initial_timestamp: t3_daemon::link::signing::now_timestamp(),
        target_system: 1,
        target_component: 1,
        secret_key: key,
    })
}

fn config(dir: &std::path::Path, secure: bool) -> DaemonConfig {
    DaemonConfig {
        speed: 2.0,
        state_dir: Some(dir.to_owned()),
        log: Some(t3_daemon::flight_log::LogConfig::with_defaults(
            dir.join("log"),
        )),
        tlog: true,
        signing: Some(SigningConfig {
            key_file: None,
            security: vec![LinkSecurity {
                signing: SigningMode::Sign,
                secure,
            }],
        }),
        ..DaemonConfig::default()
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_key_comes_only_over_a_secure_link_while_disarmed() {
    let dir = std::env::temp_dir().join(format!("t3-setup-signing-{}", std::process::id()));
    let key_file = dir.join(t3_daemon::daemon::SIGNING_KEY_FILE);
    let key: [u8; 32] = std::array::from_fn(|i| 200 - i as u8);

    // Not a secure link: refused, nothing stored.
    let cancel = CancellationToken::new();
    let (running, gcs) = common::daemon_with(config(&dir, false), LinkKind::Gcs, &cancel).await;
    gcs.send(&setup_signing(key)).await;
    assert!(
        gcs.status_text(2.0, "SETUP_SIGNING refused: link not secure")
            .await
            .is_some()
    );
    assert!(!key_file.exists());
    cancel.cancel();
    running.stop().unwrap();

    // A secure link: stored, 0600, and then used — the vehicle's frames come signed.
    let cancel = CancellationToken::new();
    let (running, gcs) = common::daemon_with(config(&dir, true), LinkKind::Gcs, &cancel).await;
    gcs.send(&setup_signing(key)).await;
    let mut stored = None;
    for _ in 0..40 {
        if let Ok(k) = t3_daemon::link::signing::load_key(&key_file) {
            stored = Some(k);
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
    assert_eq!(stored, Some(key), "the key file holds the key");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        let mode = std::fs::metadata(&key_file).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
    }
    // Armed (forced: the estimator may not have converged yet), a new key is refused.
    let force = [
        1.0,
        21196.0,
        f32::NAN,
        f32::NAN,
        f32::NAN,
        f32::NAN,
        f32::NAN,
    ];
    assert_eq!(
        gcs.command(mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, force)
            .await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    assert!(
        gcs.status_text(2.0, "Arming forced: pre-arm checks skipped")
            .await
            .is_some(),
        "a forced arming is announced"
    );
    gcs.send(&setup_signing([1u8; 32])).await;
    assert!(
        gcs.status_text(2.0, "SETUP_SIGNING refused: armed")
            .await
            .is_some()
    );
    assert_eq!(t3_daemon::link::signing::load_key(&key_file).unwrap(), key);
    // A second of telemetry under the key (the steps above can take only a few milliseconds:
    // the count below must not depend on how fast they went).
    tokio::time::sleep(std::time::Duration::from_secs(1)).await;
    cancel.cancel();
    running.stop().unwrap();

    // Neither telemetry log holds a SETUP_SIGNING frame (it carries the key), and the second
    // daemon's frames after the provisioning are signed.
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    let mut signed = 0;
    for e in std::fs::read_dir(dir.join("log")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "tlog") {
            let bytes = std::fs::read(&p).unwrap();
            for (_, f) in t3_daemon::link::tlog::read(&bytes) {
                assert_ne!(
                    t3_daemon::link::signing::message_id(f),
                    Some(t3_daemon::link::signing::SETUP_SIGNING),
                    "SETUP_SIGNING in {}",
                    p.display()
                );
                signed += usize::from(f[0] == 0xFD && f[2] & 1 != 0);
            }
        }
    }
    assert!(signed > 10, "{signed} signed frames sent");
    let _ = std::fs::remove_dir_all(&dir);
}
