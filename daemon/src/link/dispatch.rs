//! What an inbound frame does: [`handle`] dispatches each message to its protocol (commands,
//! parameters, missions, the gimbal, setpoints, signing, logs) after the route; commands the
//! dialect lacks are answered UNSUPPORTED from their payload; SETUP_SIGNING provisions the key.

use super::*;

// The deprecated MISSION_ITEM, MISSION_REQUEST, MISSION_SET_CURRENT are still on the wire.
#[allow(deprecated)]
pub(in crate::link) async fn handle(
    link: &Link,
    shared: &Shared,
    inbound: Inbound,
    from: SocketAddr,
) {
    let raw = match &inbound {
        Inbound::Message(_, _, raw)
        | Inbound::UnknownCommand { raw, .. }
        | Inbound::UnknownItem { raw, .. } => raw,
    };
    let bytes = frame_bytes(raw);
    // Signing first: a dropped frame is neither handled, nor routed, nor logged.
    if let Some(signer) = &link.signer
        && let Err(why) = signer.check(link.index, link.security.signing, bytes)
    {
        tracing::debug!("link {}: frame from {from} dropped: {why:?}", link.index);
        return;
    }
    // A valid frame: its sender is a peer (UDP; a TCP connection or a serial port is one
    // already, for good).
    if matches!(link.socket, Transport::Udp(_)) {
        link.peers
            .heard(from, signing::message_id(bytes) == Some(0));
    }
    let setup_signing = signing::message_id(bytes) == Some(signing::SETUP_SIGNING);
    if let Some(t) = &link.tlog
        && !setup_signing
    {
        // (SETUP_SIGNING carries the key: never written anywhere but the key file.)
        t.record(bytes);
    }
    if setup_signing {
        if let Inbound::Message(_, MavMessage::SETUP_SIGNING(d), _) = &inbound {
            setup_signing_message(link, shared, d).await;
        }
        return;
    }
    use mavlink::Message as _;
    let (header, msg) = match inbound {
        Inbound::UnknownCommand {
            header,
            command,
            target,
            raw,
        } => {
            let to = (Some(target.0), Some(target.1));
            route(link, shared, &header, to, frame_bytes(&raw), from).await;
            if shared.targets_us(target.0, target.1) {
                ack_unknown(link, &header, command, from).await;
            }
            return;
        }
        Inbound::UnknownItem { header, item, raw } => {
            let to = (Some(item.target().0), Some(item.target().1));
            route(link, shared, &header, to, frame_bytes(&raw), from).await;
            mission::handle_raw_item(link, shared, &header, item, from).await;
            return;
        }
        Inbound::Message(header, msg, raw) => {
            let target = (msg.target_system_id(), msg.target_component_id());
            route(link, shared, &header, target, frame_bytes(&raw), from).await;
            (header, msg)
        }
    };
    if let MavMessage::HEARTBEAT(h) = &msg
        && h.mavtype == mav::MavType::MAV_TYPE_GCS
    {
        *shared.gcs_heard.lock().unwrap_or_else(|e| e.into_inner()) =
            Some(tokio::time::Instant::now());
    }
    match msg {
        MavMessage::COMMAND_LONG(c) if shared.targets_us(c.target_system, c.target_component) => {
            let args = Args {
                p: [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ],
                lat: f64::from(c.param5),
                lon: f64::from(c.param6),
                frame: mav::MavFrame::MAV_FRAME_GLOBAL,
            };
            handle_command(link, shared, &header, c.command, args, from).await;
        }
        MavMessage::COMMAND_INT(c) if shared.targets_us(c.target_system, c.target_component) => {
            // x and y are degrees·1e7 for global frames; 0 or INT32_MAX: not given.
            let deg = |v: i32| {
                if v == 0 || v == i32::MAX {
                    f64::NAN
                } else {
                    f64::from(v) * 1e-7
                }
            };
            let args = Args {
                p: [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ],
                lat: deg(c.x),
                lon: deg(c.y),
                frame: c.frame,
            };
            handle_command(link, shared, &header, c.command, args, from).await;
        }
        // SET_MODE is deprecated in favour of DO_SET_MODE, but QGroundControl and pymavlink send it.
        #[allow(deprecated)]
        MavMessage::SET_MODE(m) if m.target_system == shared.system_id => {
            let main = ((m.custom_mode >> 16) & 0xff) as u8;
            let sub = ((m.custom_mode >> 24) & 0xff) as u8;
            let result = match px4::mode_of(main, sub) {
                Some(mode) => run_request(&shared.requests, Request::SetMode(mode)).await,
                None => (
                    mav::MavResult::MAV_RESULT_DENIED,
                    Some(format!("Mode 0x{:08x} is not one of ours", m.custom_mode)),
                ),
            };
            match result {
                (mav::MavResult::MAV_RESULT_ACCEPTED, _) => announce(link, shared).await,
                (_, Some(why)) => {
                    for m in statustext(mav::MavSeverity::MAV_SEVERITY_WARNING, &why) {
                        link.send_to(&m, from).await;
                    }
                }
                _ => {}
            }
        }
        m @ (MavMessage::PARAM_REQUEST_LIST(_)
        | MavMessage::PARAM_REQUEST_READ(_)
        | MavMessage::PARAM_SET(_)) => handle_param(link, shared, &header, m, from).await,
        m @ (MavMessage::LOG_REQUEST_LIST(_)
        | MavMessage::LOG_REQUEST_DATA(_)
        | MavMessage::LOG_REQUEST_END(_)
        | MavMessage::LOG_ERASE(_)) => logs::handle(link, shared, m, from).await,
        m @ (MavMessage::MISSION_COUNT(_)
        | MavMessage::MISSION_ITEM_INT(_)
        | MavMessage::MISSION_ITEM(_)
        | MavMessage::MISSION_REQUEST_INT(_)
        | MavMessage::MISSION_REQUEST(_)
        | MavMessage::MISSION_REQUEST_LIST(_)
        | MavMessage::MISSION_CLEAR_ALL(_)
        | MavMessage::MISSION_SET_CURRENT(_)
        | MavMessage::MISSION_ACK(_)) => mission::handle(link, shared, &header, m, from).await,
        m @ (MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)
        | MavMessage::SET_POSITION_TARGET_GLOBAL_INT(_)
        | MavMessage::SET_ATTITUDE_TARGET(_)
        | MavMessage::MANUAL_CONTROL(_)
        | MavMessage::FOLLOW_TARGET(_)) => setpoint::handle(shared, m).await,
        MavMessage::SERIAL_CONTROL(m) if shared.targets_us(m.target_system, m.target_component) => {
            shell::handle(link, shared, &m, from).await
        }
        MavMessage::FILE_TRANSFER_PROTOCOL(m)
            if shared.targets_us(m.target_system, m.target_component) =>
        {
            ftp::handle_message(link, shared, &header, &m, from).await
        }
        MavMessage::GIMBAL_MANAGER_SET_ATTITUDE(m)
            if shared.targets_us(m.target_system, m.target_component) =>
        {
            gimbal::set_attitude(shared, &header, &m).await
        }
        // PING is deprecated for TIMESYNC, but ground stations still send it.
        #[allow(deprecated)]
        MavMessage::PING(p) if p.target_system == 0 && p.target_component == 0 => {
            let reply = MavMessage::PING(mav::PING_DATA {
                time_usec: p.time_usec,
                seq: p.seq,
                target_system: header.system_id as u8,
                target_component: header.component_id,
            });
            link.send_to(&reply, from).await;
        }
        MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
            // Our clock is the daemon's uptime (monotonic), in ns.
            let now = shared.started.elapsed().as_secs_f64();
            let reply = MavMessage::TIMESYNC(mav::TIMESYNC_DATA {
                tc1: (now * 1e9) as i64,
                ts1: t.ts1,
                target_system: header.system_id as u8,
                target_component: header.component_id,
            });
            link.send_to(&reply, from).await;
        }
        _ => {}
    }
}
/// COMMAND_ACK UNSUPPORTED for a command id the dialect lacks: encoded with a stand-in command,
/// then the id and the checksum patched.
pub(in crate::link) async fn ack_unknown(
    link: &Link,
    to: &MavHeader,
    command: u16,
    from: SocketAddr,
) {
    let msg = MavMessage::COMMAND_ACK(mav::COMMAND_ACK_DATA {
        command: mav::MavCmd::MAV_CMD_NAV_WAYPOINT,
        result: mav::MavResult::MAV_RESULT_UNSUPPORTED,
        progress: 0,
        result_param2: 0,
        target_system: to.system_id as u8,
        target_component: to.component_id,
    });
    let mut bytes = link.encode_unsigned(&msg);
    // MAVLink 2: STX, len, flags, seq, sys, comp, id (3 bytes), payload, CRC. The result (3) is
    // the third payload byte, so the two command bytes are never truncated.
    let len = usize::from(bytes[1]);
    if bytes.len() < 10 + len + 2 || len < 2 {
        return;
    }
    bytes[10..12].copy_from_slice(&command.to_le_bytes());
    let crc = mavlink::calculate_crc(&bytes[1..10 + len], 143);
    bytes[10 + len..12 + len].copy_from_slice(&crc.to_le_bytes());
    link.sign(&mut bytes, 143);
    link.send_bytes(bytes, from).await;
}
/// SETUP_SIGNING: a new key (all zeros: none) from a link marked secure, while disarmed; the
/// key file is written (0600) and every link signs with it from now on. Never forwarded.
pub(in crate::link) async fn setup_signing_message(
    link: &Link,
    shared: &Shared,
    d: &mav::SETUP_SIGNING_DATA,
) {
    if d.target_system != shared.system_id {
        return;
    }
    let say = |text: &str| {
        MavMessage::STATUSTEXT(mav::STATUSTEXT_DATA {
            severity: mav::MavSeverity::MAV_SEVERITY_WARNING,
            text: text.into(),
            ..Default::default()
        })
    };
    let Some(signing) = &shared.signing else {
        link.broadcast(&say("SETUP_SIGNING refused: signing is not configured"))
            .await;
        return;
    };
    if !link.security.secure {
        tracing::warn!(
            "link {}: SETUP_SIGNING refused (not a secure link)",
            link.index
        );
        link.broadcast(&say("SETUP_SIGNING refused: link not secure"))
            .await;
        return;
    }
    if shared.snapshot.borrow().armed {
        link.broadcast(&say("SETUP_SIGNING refused: armed")).await;
        return;
    }
    let key = (d.secret_key != [0u8; 32]).then_some(d.secret_key);
    let stored = match key {
        Some(k) => signing::store_key(&signing.key_file, &k),
        None => match std::fs::remove_file(&signing.key_file) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
            _ => Ok(()),
        },
    };
    if let Err(e) = stored {
        tracing::error!("signing key {}: {e}", signing.key_file.display());
        link.broadcast(&say(&format!("SETUP_SIGNING failed: key not stored ({e})")))
            .await;
        return;
    }
    signing.signer.set_key(key, d.initial_timestamp);
    tracing::info!(
        "link {}: signing key {}",
        link.index,
        if key.is_some() {
            "provisioned"
        } else {
            "removed"
        }
    );
}
