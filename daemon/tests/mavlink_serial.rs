//! `t3d` from a configuration file (the path `t3d --config` takes): generic identity, system id 7,
//! a home of its own, a parameter at start, a UDP ground station and a serial companion link on a
//! pseudo-terminal. Routing between the links: the companion's heartbeat reaches the ground
//! station, a command for the companion reaches the serial line, nothing is looped back, a
//! message for a system nobody has heard is not forwarded.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use std::time::Duration;

use mavlink::MavHeader;
use mavlink::dialects::common::{self as mav, MavMessage};
use t3_daemon::daemon::{DaemonConfig, start};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::UdpSocket;
use tokio_serial::SerialPort;
use tokio_util::sync::CancellationToken;

fn frame(sys: u8, comp: u8, msg: &MavMessage) -> Vec<u8> {
    let mut buf = Vec::new();
    mavlink::write_v2_msg(
        &mut buf,
        MavHeader {
            system_id: u32::from(sys),
            component_id: comp,
            sequence: 0,
        },
        msg,
    )
    .unwrap();
    buf
}

/// Frames off the front of a byte stream.
fn frames(buf: &mut Vec<u8>) -> Vec<(MavHeader, MavMessage)> {
    let mut out = Vec::new();
    loop {
        let Some(start) = buf.iter().position(|&b| b == 0xFD) else {
            buf.clear();
            return out;
        };
        buf.drain(..start);
        if buf.len() < 12 {
            return out;
        }
        let total = 12 + usize::from(buf[1]) + if buf[2] & 1 != 0 { 13 } else { 0 };
        if buf.len() < total {
            return out;
        }
        match mavlink::MavlinkReader::new(&buf[..total]).read_any_message::<MavMessage>() {
            Ok(m) => {
                buf.drain(..total);
                out.push(m);
            }
            Err(_) => {
                buf.drain(..1);
            }
        }
    }
}

struct Serial {
    port: tokio_serial::SerialStream,
    buf: Vec<u8>,
    pending: std::collections::VecDeque<(MavHeader, MavMessage)>,
}

impl Serial {
    async fn send(&mut self, sys: u8, comp: u8, msg: &MavMessage) {
        self.port.write_all(&frame(sys, comp, msg)).await.unwrap();
    }

    /// Waits up to `secs` for a frame `f` accepts.
    async fn wait_for<T>(
        &mut self,
        secs: f64,
        mut f: impl FnMut(&MavHeader, &MavMessage) -> Option<T>,
    ) -> Option<T> {
        let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
        let mut chunk = vec![0u8; 4096];
        while tokio::time::Instant::now() < deadline {
            while let Some((h, m)) = self.pending.pop_front() {
                if let Some(t) = f(&h, &m) {
                    return Some(t);
                }
            }
            if let Ok(Ok(n)) =
                tokio::time::timeout(Duration::from_millis(100), self.port.read(&mut chunk)).await
            {
                self.buf.extend_from_slice(&chunk[..n]);
            }
            self.pending.extend(frames(&mut self.buf));
        }
        None
    }
}

struct Udp {
    socket: UdpSocket,
}

impl Udp {
    async fn wait_for<T>(
        &self,
        secs: f64,
        mut f: impl FnMut(&MavHeader, &MavMessage) -> Option<T>,
    ) -> Option<T> {
        let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
        let mut buf = vec![0u8; 4096];
        while tokio::time::Instant::now() < deadline {
            let Ok(Ok(n)) =
                tokio::time::timeout(Duration::from_millis(100), self.socket.recv(&mut buf)).await
            else {
                continue;
            };
            let mut r = mavlink::MavlinkReader::new(&buf[..n]);
            while let Ok((h, m)) = r.read_any_message::<MavMessage>() {
                if let Some(t) = f(&h, &m) {
                    return Some(t);
                }
            }
        }
        None
    }
}

fn command(target: (u8, u8), command: mav::MavCmd, p1: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(mav::COMMAND_LONG_DATA {
        param1: p1,
        param2: f32::NAN,
        param3: f32::NAN,
        param4: f32::NAN,
        param5: f32::NAN,
        param6: f32::NAN,
        param7: f32::NAN,
        command,
        target_system: target.0,
        target_component: target.1,
        confirmation: 0,
    })
}

fn heartbeat(kind: mav::MavType) -> MavMessage {
    MavMessage::HEARTBEAT(mav::HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: kind,
        autopilot: mav::MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: mav::MavModeFlag::empty(),
        system_status: mav::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_config_file_a_serial_link_and_routing() {
    let (master, slave) = tokio_serial::SerialStream::pair().expect("a pseudo-terminal pair");
    let slave_path = slave.name().expect("the slave's path");
    let gcs = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let dir = std::env::temp_dir().join(format!("t3d-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t3d.toml");
    std::fs::write(
        &path,
        format!(
            r#"
identity = "generic"
system_id = 7
speed = 5.0
[home]
lat_deg = 46.5
lon_deg = 7.25
alt_m = 1000.0
[params]
MPC_XY_P = 2.0
[[links]]
type = "udp"
bind = "127.0.0.1:0"
peer = "{}"
mode = "gcs"
[[links]]
type = "serial"
port = "{slave_path}"
baud = 57600
mode = "onboard"
"#,
            gcs.local_addr().unwrap()
        ),
    )
    .unwrap();
    let settings = t3_config::DaemonSettings::from_file(&path).unwrap();
    let cfg = DaemonConfig::from_settings(&settings, &path).unwrap();
    let cancel = CancellationToken::new();
    let running = start(cfg, cancel.clone()).await.unwrap();
    drop(slave); // the daemon has it open
    let daemon = running.links[0];
    let gcs = Udp { socket: gcs };
    let mut serial = Serial {
        port: master,
        buf: Vec::new(),
        pending: Default::default(),
    };

    // Identity on the serial line: system 7, component 1, generic autopilot.
    let hb = serial
        .wait_for(3.0, |h, m| match m {
            MavMessage::HEARTBEAT(hb) if h.component_id == 1 => Some((h.system_id, hb.autopilot)),
            _ => None,
        })
        .await;
    assert_eq!(
        hb,
        Some((7, mav::MavAutopilot::MAV_AUTOPILOT_GENERIC)),
        "heartbeat over serial"
    );

    // Commands and parameters over serial.
    serial
        .send(
            2,
            191,
            &command((7, 1), mav::MavCmd::MAV_CMD_REQUEST_MESSAGE, 148.0),
        )
        .await;
    let (ack, version) = (
        serial
            .wait_for(2.0, |_, m| match m {
                MavMessage::COMMAND_ACK(a)
                    if a.command == mav::MavCmd::MAV_CMD_REQUEST_MESSAGE
                        && a.target_system == 2 =>
                {
                    Some(a.result)
                }
                _ => None,
            })
            .await,
        serial
            .wait_for(2.0, |_, m| match m {
                MavMessage::AUTOPILOT_VERSION(v) => Some(v.vendor_id),
                _ => None,
            })
            .await,
    );
    assert_eq!(ack, Some(mav::MavResult::MAV_RESULT_ACCEPTED));
    assert!(version.is_some(), "AUTOPILOT_VERSION over serial");
    serial
        .send(
            2,
            191,
            &MavMessage::PARAM_REQUEST_READ(mav::PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: 7,
                target_component: 1,
                param_id: "MPC_XY_P".into(),
            }),
        )
        .await;
    let v = serial
        .wait_for(2.0, |_, m| match m {
            MavMessage::PARAM_VALUE(p) if p.param_id.to_str().unwrap_or("") == "MPC_XY_P" => {
                Some(p.param_value)
            }
            _ => None,
        })
        .await;
    assert_eq!(v, Some(2.0), "the parameter set in the file");

    // The home of the file.
    let pos = gcs
        .wait_for(30.0, |_, m| match m {
            MavMessage::GLOBAL_POSITION_INT(p) => Some((p.lat, p.lon, p.alt)),
            _ => None,
        })
        .await
        .expect("GLOBAL_POSITION_INT");
    println!("position {pos:?}");
    assert!((f64::from(pos.0) * 1e-7 - 46.5).abs() < 1e-4, "{pos:?}");
    assert!((f64::from(pos.1) * 1e-7 - 7.25).abs() < 1e-4, "{pos:?}");
    assert!((f64::from(pos.2) * 1e-3 - 1000.0).abs() < 2.0, "{pos:?}");

    // Routing: the companion's heartbeat reaches the ground station.
    for _ in 0..3 {
        serial
            .send(
                2,
                191,
                &heartbeat(mav::MavType::MAV_TYPE_ONBOARD_CONTROLLER),
            )
            .await;
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let routed = gcs
        .wait_for(2.0, |h, m| {
            matches!(m, MavMessage::HEARTBEAT(_))
                .then_some((h.system_id, h.component_id))
                .filter(|s| *s == (2, 191))
        })
        .await;
    assert_eq!(routed, Some((2, 191)), "companion heartbeat forwarded");

    // A command for the companion from the ground station reaches the serial line; one for a
    // system nobody has heard (9) does not; the ground station's own heartbeat is not looped back.
    let send_gcs = |msg: MavMessage| {
        let bytes = frame(255, 190, &msg);
        let s = &gcs.socket;
        async move { s.send_to(&bytes, daemon).await.unwrap() }
    };
    send_gcs(heartbeat(mav::MavType::MAV_TYPE_GCS)).await;
    send_gcs(command(
        (9, 1),
        mav::MavCmd::MAV_CMD_IMAGE_START_CAPTURE,
        9.0,
    ))
    .await;
    send_gcs(command(
        (2, 191),
        mav::MavCmd::MAV_CMD_IMAGE_START_CAPTURE,
        2.0,
    ))
    .await;
    let mut for_nine = false;
    let forwarded = serial
        .wait_for(2.0, |h, m| match m {
            MavMessage::COMMAND_LONG(c) if h.system_id == 255 => {
                if c.target_system == 9 {
                    for_nine = true;
                }
                (c.target_system == 2).then_some((h.system_id, h.component_id, c.param1))
            }
            _ => None,
        })
        .await;
    assert_eq!(
        forwarded,
        Some((255, 190, 2.0)),
        "command forwarded to the companion"
    );
    assert!(!for_nine, "a command for an unknown system was forwarded");
    let looped = gcs
        .wait_for(1.5, |h, m| {
            (matches!(m, MavMessage::HEARTBEAT(_)) && h.system_id == 255).then_some(())
        })
        .await;
    assert!(
        looped.is_none(),
        "the ground station's heartbeat came back to it"
    );

    cancel.cancel();
    running.stop().unwrap();
}
