//! `t3d` over UDP with a MAVLink client (the `mavlink` crate): heartbeat identity, arming with
//! pre-arm refusal and ACKs, take-off, land with auto-disarm, unsupported commands, garbage.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use std::net::SocketAddr;
use std::time::Duration;

use mavlink::MavHeader;
use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::daemon::{DaemonConfig, start};
use t3_daemon::link::{LinkKind, UdpLinkConfig};
use tokio::net::UdpSocket;
use tokio_util::sync::CancellationToken;

struct Gcs {
    socket: UdpSocket,
    to: SocketAddr,
    seq: u8,
}

impl Gcs {
    async fn send(&mut self, msg: &MavMessage) {
        let mut buf = Vec::new();
        mavlink::write_v2_msg(
            &mut buf,
            MavHeader {
                system_id: 255,
                component_id: 190,
                sequence: self.seq,
            },
            msg,
        )
        .unwrap();
        self.seq = self.seq.wrapping_add(1);
        self.socket.send_to(&buf, self.to).await.unwrap();
    }

    async fn recv(&self) -> Vec<MavMessage> {
        let mut buf = vec![0u8; 4096];
        let n = match tokio::time::timeout(Duration::from_millis(200), self.socket.recv(&mut buf))
            .await
        {
            Ok(Ok(n)) => n,
            _ => return vec![],
        };
        let mut r = mavlink::MavlinkReader::new(&buf[..n]);
        let mut out = vec![];
        while let Ok((_, m)) = r.read_any_message::<MavMessage>() {
            out.push(m);
        }
        out
    }

    /// Waits up to `secs` for a message `f` accepts.
    async fn wait_for<T>(
        &self,
        secs: f64,
        mut f: impl FnMut(&MavMessage) -> Option<T>,
    ) -> Option<T> {
        let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
        while tokio::time::Instant::now() < deadline {
            for m in self.recv().await {
                if let Some(x) = f(&m) {
                    return Some(x);
                }
            }
        }
        None
    }

    async fn command(&mut self, command: mav::MavCmd, p1: f32, p7: f32) -> Option<mav::MavResult> {
        let msg = MavMessage::COMMAND_LONG(mav::COMMAND_LONG_DATA {
            param1: p1,
            param2: f32::NAN,
            param3: f32::NAN,
            param4: f32::NAN,
            param5: f32::NAN,
            param6: f32::NAN,
            param7: p7,
            command,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        });
        self.send(&msg).await;
        self.wait_for(1.0, |m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == command => Some(a.result),
            _ => None,
        })
        .await
    }
}

/// ATTITUDE messages received in `secs` seconds.
async fn count_attitude(gcs: &Gcs, secs: f64) -> usize {
    // What was queued before the window does not count.
    let mut buf = vec![0u8; 4096];
    while let Ok(Ok(_)) =
        tokio::time::timeout(Duration::from_millis(1), gcs.socket.recv(&mut buf)).await
    {}
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    let mut n = 0;
    while tokio::time::Instant::now() < deadline {
        n += gcs
            .recv()
            .await
            .iter()
            .filter(|m| matches!(m, MavMessage::ATTITUDE(_)))
            .count();
    }
    n
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn arm_take_off_land_and_auto_disarm_over_udp() {
    let socket = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let me = socket.local_addr().unwrap();
    let cancel = CancellationToken::new();
    let cfg = DaemonConfig {
        speed: 5.0,
        seed: 2,
        tcp_servers: vec!["127.0.0.1:0".parse().unwrap()],
        links: vec![UdpLinkConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            peer: Some(me),
            kind: LinkKind::Gcs,
        }],
        ..DaemonConfig::default()
    };
    let running = start(cfg, cancel.clone()).await.unwrap();
    let mut gcs = Gcs {
        socket,
        to: running.links[0],
        seq: 0,
    };

    // The daemon speaks first (to its configured peer): a PX4 quadrotor, compid 1.
    let hb = gcs
        .wait_for(3.0, |m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.clone()),
            _ => None,
        })
        .await
        .expect("heartbeat");
    assert_eq!(hb.autopilot, mav::MavAutopilot::MAV_AUTOPILOT_PX4);
    assert_eq!(hb.mavtype, mav::MavType::MAV_TYPE_QUADROTOR);

    // A refused arm says why; an out-of-range parameter is refused with PARAM_ERROR.
    assert_eq!(
        gcs.command(mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, f32::NAN)
            .await,
        Some(mav::MavResult::MAV_RESULT_DENIED)
    );
    let why = gcs
        .wait_for(1.0, |m| match m {
            MavMessage::STATUSTEXT(t) => Some(
                t.text
                    .to_str()
                    .unwrap_or("")
                    .trim_end_matches('\0')
                    .to_owned(),
            ),
            _ => None,
        })
        .await
        .expect("a STATUSTEXT with the reason");
    assert!(why.contains("Arming denied"), "{why}");
    let set = |name: &str, value: f32| {
        MavMessage::PARAM_SET(mav::PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
            param_type: mav::MavParamType::MAV_PARAM_TYPE_REAL32,
        })
    };
    gcs.send(&set("MPC_XY_P", 99.0)).await;
    let err = gcs
        .wait_for(1.0, |m| match m {
            MavMessage::PARAM_ERROR(e) => Some(e.error),
            _ => None,
        })
        .await;
    assert_eq!(
        err,
        Some(mav::MavParamError::MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE)
    );
    gcs.send(&set("NO_SUCH_PARAM", 1.0)).await;
    let err = gcs
        .wait_for(1.0, |m| match m {
            MavMessage::PARAM_ERROR(e) => Some(e.error),
            _ => None,
        })
        .await;
    assert_eq!(
        err,
        Some(mav::MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST)
    );

    // Garbage and an unknown command do not upset it.
    gcs.socket
        .send_to(&[0xfd, 9, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8], gcs.to)
        .await
        .unwrap();
    assert_eq!(
        gcs.command(mav::MavCmd::MAV_CMD_DO_FLIGHTTERMINATION, 0.0, 0.0)
            .await,
        Some(mav::MavResult::MAV_RESULT_UNSUPPORTED)
    );

    // Arming is refused until the estimator has converged, then accepted.
    let mut results = vec![];
    for _ in 0..60 {
        let r = gcs
            .command(mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, f32::NAN)
            .await
            .expect("an ACK for every arm request");
        results.push(r);
        if r == mav::MavResult::MAV_RESULT_ACCEPTED {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(
        results.first(),
        Some(&mav::MavResult::MAV_RESULT_DENIED),
        "refused before convergence: {results:?}"
    );
    assert_eq!(
        results.last(),
        Some(&mav::MavResult::MAV_RESULT_ACCEPTED),
        "{results:?}"
    );
    let armed = gcs
        .wait_for(2.0, |m| match m {
            MavMessage::HEARTBEAT(h)
                if h.base_mode
                    .contains(mav::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED) =>
            {
                Some(())
            }
            _ => None,
        })
        .await;
    assert!(armed.is_some(), "the heartbeat shows armed");

    // Take off: param 7 NaN → MIS_TAKEOFF_ALT (2.5 m) above home, as PX4.
    assert_eq!(
        gcs.command(mav::MavCmd::MAV_CMD_NAV_TAKEOFF, f32::NAN, f32::NAN)
            .await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    let alt = gcs
        .wait_for(8.0, |m| match m {
            MavMessage::GLOBAL_POSITION_INT(p) if p.relative_alt > 2200 => Some(p.relative_alt),
            _ => None,
        })
        .await;
    assert!(alt.is_some(), "climbed to 2.5 m");
    // Disarming in the air is refused.
    assert_eq!(
        gcs.command(mav::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 0.0, f32::NAN)
            .await,
        Some(mav::MavResult::MAV_RESULT_DENIED)
    );

    // Land: the heartbeat shows PX4's Land mode, then disarmed on the ground.
    assert_eq!(
        gcs.command(mav::MavCmd::MAV_CMD_NAV_LAND, f32::NAN, f32::NAN)
            .await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    let land_mode = gcs
        .wait_for(2.0, |m| match m {
            MavMessage::HEARTBEAT(h) if h.custom_mode == (4 << 16) | (6 << 24) => Some(()),
            _ => None,
        })
        .await;
    assert!(land_mode.is_some(), "Land mode in the heartbeat");
    let disarmed = gcs
        .wait_for(12.0, |m| match m {
            MavMessage::HEARTBEAT(h)
                if !h
                    .base_mode
                    .contains(mav::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED) =>
            {
                Some(())
            }
            _ => None,
        })
        .await;
    assert!(disarmed.is_some(), "landed and disarmed");
    let on_ground = gcs
        .wait_for(2.0, |m| match m {
            MavMessage::EXTENDED_SYS_STATE(e) => Some(e.landed_state),
            _ => None,
        })
        .await;
    assert_eq!(
        on_ground,
        Some(mav::MavLandedState::MAV_LANDED_STATE_ON_GROUND)
    );

    // SET_MESSAGE_INTERVAL: ATTITUDE at 10 Hz, measured over 2 s; then off; GET reports it.
    let set_interval = |id: f32, us: f32| {
        MavMessage::COMMAND_LONG(mav::COMMAND_LONG_DATA {
            param1: id,
            param2: us,
            param3: f32::NAN,
            param4: f32::NAN,
            param5: f32::NAN,
            param6: f32::NAN,
            param7: f32::NAN,
            command: mav::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        })
    };
    gcs.send(&set_interval(30.0, 100_000.0)).await;
    tokio::time::sleep(Duration::from_millis(200)).await;
    let n = count_attitude(&gcs, 2.0).await;
    println!("ATTITUDE at 10 Hz requested: {n} in 2 s");
    // The figure is printed above; the assertion allows ±20 % for a loaded test machine (the
    // default is 20 Hz, off is 0: both far outside).
    assert!((16..=24).contains(&n), "10 Hz requested: {n} in 2 s");
    gcs.send(&set_interval(30.0, -1.0)).await;
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(count_attitude(&gcs, 1.0).await, 0, "ATTITUDE off");
    gcs.send(&set_interval(30.0, 0.0)).await; // back to the default (20 Hz)

    // The standard-modes protocol: AVAILABLE_MODES lists ours, DO_SET_STANDARD_MODE switches,
    // CURRENT_MODE reports it.
    assert_eq!(
        gcs.command(mav::MavCmd::MAV_CMD_REQUEST_MESSAGE, 435.0, f32::NAN)
            .await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    let mut names = Vec::new();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(1);
    while names.len() < 12 && tokio::time::Instant::now() < deadline {
        for m in gcs.recv().await {
            if let MavMessage::AVAILABLE_MODES(a) = m {
                assert_eq!(a.number_modes, 12);
                names.push(
                    a.mode_name
                        .to_str()
                        .unwrap_or("")
                        .trim_end_matches('\0')
                        .to_owned(),
                );
            }
        }
    }
    assert_eq!(
        names,
        [
            "Manual",
            "Stabilized",
            "Altitude",
            "Position",
            "Hold",
            "Takeoff",
            "Land",
            "Return",
            "Mission",
            "Offboard",
            "Orbit",
            "Follow Me"
        ]
    );
    assert_eq!(
        gcs.command(mav::MavCmd::MAV_CMD_DO_SET_STANDARD_MODE, 1.0, f32::NAN)
            .await,
        Some(mav::MavResult::MAV_RESULT_ACCEPTED)
    );
    let current = gcs
        .wait_for(1.5, |m| match m {
            MavMessage::CURRENT_MODE(c) if c.custom_mode == 3 << 16 => Some(c.standard_mode),
            _ => None,
        })
        .await;
    assert_eq!(
        current,
        Some(mav::MavStandardMode::MAV_STANDARD_MODE_POSITION_HOLD)
    );
    assert_eq!(
        gcs.command(mav::MavCmd::MAV_CMD_DO_SET_STANDARD_MODE, 2.0, f32::NAN)
            .await,
        Some(mav::MavResult::MAV_RESULT_DENIED),
        "no orbit mode"
    );

    // The TCP server: a client gets the heartbeat, and its requests are answered on its stream,
    // garbage before a frame notwithstanding.
    {
        use tokio::io::{AsyncReadExt, AsyncWriteExt};
        let mut tcp = tokio::net::TcpStream::connect(running.links[1])
            .await
            .unwrap();
        let mut req = vec![0x55, 0xfd, 0x02, 0x00];
        mavlink::write_v2_msg(
            &mut req,
            MavHeader {
                system_id: 255,
                component_id: 190,
                sequence: 0,
            },
            &MavMessage::PARAM_REQUEST_LIST(mav::PARAM_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
            }),
        )
        .unwrap();
        tcp.write_all(&req).await.unwrap();
        let mut bytes = Vec::new();
        let mut chunk = vec![0u8; 4096];
        let deadline = tokio::time::Instant::now() + Duration::from_millis(1500);
        while tokio::time::Instant::now() < deadline {
            if let Ok(Ok(n)) =
                tokio::time::timeout(Duration::from_millis(100), tcp.read(&mut chunk)).await
            {
                bytes.extend_from_slice(&chunk[..n]);
            }
        }
        let mut r = mavlink::MavlinkReader::new(&bytes[..]);
        let (mut hb, mut params) = (0, 0);
        while let Ok((_, m)) = r.read_any_message::<MavMessage>() {
            match m {
                MavMessage::HEARTBEAT(_) => hb += 1,
                MavMessage::PARAM_VALUE(_) => params += 1,
                _ => {}
            }
        }
        assert!(hb >= 1, "heartbeat over TCP");
        assert_eq!(
            params,
            t3_daemon::params::PARAMS.len(),
            "the parameter list over TCP"
        );
    }

    cancel.cancel();
    running.stop().unwrap();
}
