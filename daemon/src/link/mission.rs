//! The mission protocol on the wire: MISSION_* messages to and from `t3-mission`'s sans-IO
//! server (one for all links: a mission uploaded on one link is downloaded on another), the
//! retry task, MISSION_CURRENT.

// MISSION_ITEM, MISSION_REQUEST and MISSION_SET_CURRENT are deprecated but still sent by
// ground stations and pymavlink; the frame names with _INT are superseded but on the wire.
#![allow(deprecated)]

use num_traits::FromPrimitive;
use t3_mission::{MissionItem, MissionType, Outgoing, Partner, TransferResult};

use super::*;
use crate::commander::MissionState;

fn list_of(t: mav::MavMissionType) -> Option<MissionType> {
    MissionType::from_number(t as u8)
}

fn mav_type(t: MissionType) -> mav::MavMissionType {
    mav::MavMissionType::from_u8(t.number())
        .unwrap_or(mav::MavMissionType::MAV_MISSION_TYPE_MISSION)
}

fn mav_result(r: TransferResult) -> mav::MavMissionResult {
    use mav::MavMissionResult as R;
    match r {
        TransferResult::Accepted => R::MAV_MISSION_ACCEPTED,
        TransferResult::Error => R::MAV_MISSION_ERROR,
        TransferResult::UnsupportedFrame => R::MAV_MISSION_UNSUPPORTED_FRAME,
        TransferResult::Unsupported => R::MAV_MISSION_UNSUPPORTED,
        TransferResult::NoSpace => R::MAV_MISSION_NO_SPACE,
        TransferResult::InvalidParam(1) => R::MAV_MISSION_INVALID_PARAM1,
        TransferResult::InvalidParam(2) => R::MAV_MISSION_INVALID_PARAM2,
        TransferResult::InvalidParam(3) => R::MAV_MISSION_INVALID_PARAM3,
        TransferResult::InvalidParam(4) => R::MAV_MISSION_INVALID_PARAM4,
        TransferResult::InvalidParam(5) => R::MAV_MISSION_INVALID_PARAM5_X,
        TransferResult::InvalidParam(6) => R::MAV_MISSION_INVALID_PARAM6_Y,
        TransferResult::InvalidParam(_) => R::MAV_MISSION_INVALID_PARAM7,
        TransferResult::InvalidSequence => R::MAV_MISSION_INVALID_SEQUENCE,
        TransferResult::Denied => R::MAV_MISSION_DENIED,
        TransferResult::OperationCancelled => R::MAV_MISSION_OPERATION_CANCELLED,
    }
}

fn from_int(d: &mav::MISSION_ITEM_INT_DATA) -> MissionItem {
    MissionItem {
        frame: d.frame as u8,
        command: d.command as u16,
        current: d.current != 0,
        autocontinue: d.autocontinue != 0,
        params: [d.param1, d.param2, d.param3, d.param4],
        x: d.x,
        y: d.y,
        z: d.z,
    }
}

/// MISSION_ITEM (float x, y) to the integer form.
#[allow(deprecated)]
fn from_float(d: &mav::MISSION_ITEM_DATA) -> MissionItem {
    MissionItem {
        current: d.current != 0,
        autocontinue: d.autocontinue != 0,
        ..MissionItem::from_float_xy(
            d.command as u16,
            d.frame as u8,
            [d.param1, d.param2, d.param3, d.param4],
            f64::from(d.x),
            f64::from(d.y),
            d.z,
        )
    }
}

/// The wire message of an outgoing step; `float` answers a MISSION_REQUEST with MISSION_ITEM.
#[allow(deprecated)]
fn to_message(out: Outgoing<Route>, float: bool) -> Option<(Route, MavMessage)> {
    Some(match out {
        Outgoing::Request {
            to,
            partner,
            list,
            seq,
        } => (
            to,
            MavMessage::MISSION_REQUEST_INT(mav::MISSION_REQUEST_INT_DATA {
                seq,
                target_system: partner.system,
                target_component: partner.component,
                mission_type: mav_type(list),
            }),
        ),
        Outgoing::Item {
            to,
            partner,
            list,
            seq,
            item,
        } => {
            let command = mav::MavCmd::from_u16(item.command)?;
            let fr = mav::MavFrame::from_u8(item.frame)?;
            let msg = if float {
                let (x, y) = item.float_xy();
                MavMessage::MISSION_ITEM(mav::MISSION_ITEM_DATA {
                    param1: item.params[0],
                    param2: item.params[1],
                    param3: item.params[2],
                    param4: item.params[3],
                    x: x as f32,
                    y: y as f32,
                    z: item.z,
                    seq,
                    command,
                    target_system: partner.system,
                    target_component: partner.component,
                    frame: fr,
                    current: u8::from(item.current),
                    autocontinue: u8::from(item.autocontinue),
                    mission_type: mav_type(list),
                })
            } else {
                MavMessage::MISSION_ITEM_INT(mav::MISSION_ITEM_INT_DATA {
                    param1: item.params[0],
                    param2: item.params[1],
                    param3: item.params[2],
                    param4: item.params[3],
                    x: item.x,
                    y: item.y,
                    z: item.z,
                    seq,
                    command,
                    target_system: partner.system,
                    target_component: partner.component,
                    frame: fr,
                    current: u8::from(item.current),
                    autocontinue: u8::from(item.autocontinue),
                    mission_type: mav_type(list),
                })
            };
            (to, msg)
        }
        Outgoing::Count {
            to,
            partner,
            list,
            count,
            id,
        } => (
            to,
            MavMessage::MISSION_COUNT(mav::MISSION_COUNT_DATA {
                count,
                target_system: partner.system,
                target_component: partner.component,
                mission_type: mav_type(list),
                opaque_id: id,
            }),
        ),
        Outgoing::Ack {
            to,
            partner,
            list,
            result,
            id,
        } => (
            to,
            MavMessage::MISSION_ACK(mav::MISSION_ACK_DATA {
                target_system: partner.system,
                target_component: partner.component,
                mavtype: mav_result(result),
                mission_type: mav_type(list),
                opaque_id: id,
            }),
        ),
    })
}

/// MISSION_CURRENT from the flight thread's executor and the stored lists' ids.
pub(super) fn current(shared: &Shared, s: &Snapshot) -> MavMessage {
    let (mission_id, fence_id, rally_id) = {
        let m = shared.missions.lock().unwrap_or_else(|e| e.into_inner());
        (
            m.id(MissionType::Mission),
            m.id(MissionType::Fence),
            m.id(MissionType::Rally),
        )
    };
    let st = &s.mission;
    MavMessage::MISSION_CURRENT(mav::MISSION_CURRENT_DATA {
        seq: st.current,
        total: if st.state == MissionState::NoMission {
            u16::MAX
        } else {
            st.total
        },
        mission_state: px4::mission_state(st.state),
        mission_mode: u8::from(s.mode == FlightMode::Mission),
        mission_id,
        fence_id,
        rally_points_id: rally_id,
    })
}

async fn send_all(links: &[&Link], outs: Vec<Outgoing<Route>>, float: bool) {
    for o in outs {
        if let Some(((index, addr), msg)) = to_message(o, float)
            && let Some(link) = links.iter().find(|l| l.index == index)
        {
            link.send_to(&msg, addr).await;
        }
    }
}

/// Hands a changed mission to the flight thread.
async fn publish_changes(shared: &Shared) {
    let any = {
        let m = shared.missions.lock().unwrap_or_else(|e| e.into_inner());
        m.has_changes()
    };
    if any {
        shared.save_lists();
    }
    let changed: Vec<Request> = {
        let mut m = shared.missions.lock().unwrap_or_else(|e| e.into_inner());
        m.take_changed()
            .into_iter()
            .map(|t| match t {
                MissionType::Mission => Request::Mission(m.list(t)),
                MissionType::Fence => Request::Fence(m.list(t)),
                MissionType::Rally => Request::Rally(m.list(t)),
            })
            .collect()
    };
    for r in changed {
        let (result, _) = run_request(&shared.requests, r).await;
        if result != mav::MavResult::MAV_RESULT_ACCEPTED {
            tracing::warn!("the flight thread did not take a new list: {result:?}");
        }
    }
}

fn now_s(shared: &Shared) -> f64 {
    shared.started.elapsed().as_secs_f64()
}

/// The MISSION_* messages.
#[allow(deprecated)]
pub(super) async fn handle(
    link: &Link,
    shared: &Shared,
    header: &MavHeader,
    msg: MavMessage,
    from: SocketAddr,
) {
    let partner = Partner {
        system: header.system_id as u8,
        component: header.component_id,
    };
    let route = (link.index, from);
    let now = now_s(shared);
    let mut float = false;
    let outs = {
        let mut m = shared.missions.lock().unwrap_or_else(|e| e.into_inner());
        match msg {
            MavMessage::MISSION_COUNT(c)
                if shared.targets_us(c.target_system, c.target_component) =>
            {
                match list_of(c.mission_type) {
                    Some(l) => m.on_count(now, route, partner, l, c.count),
                    None => Vec::new(),
                }
            }
            MavMessage::MISSION_ITEM_INT(i)
                if shared.targets_us(i.target_system, i.target_component) =>
            {
                match list_of(i.mission_type) {
                    Some(l) => m.on_item(now, route, partner, l, i.seq, from_int(&i)),
                    None => Vec::new(),
                }
            }
            MavMessage::MISSION_ITEM(i)
                if shared.targets_us(i.target_system, i.target_component) =>
            {
                match list_of(i.mission_type) {
                    Some(l) => m.on_item(now, route, partner, l, i.seq, from_float(&i)),
                    None => Vec::new(),
                }
            }
            MavMessage::MISSION_REQUEST_LIST(r)
                if shared.targets_us(r.target_system, r.target_component) =>
            {
                match list_of(r.mission_type) {
                    Some(l) => m.on_request_list(route, partner, l),
                    None => Vec::new(),
                }
            }
            MavMessage::MISSION_REQUEST_INT(r)
                if shared.targets_us(r.target_system, r.target_component) =>
            {
                match list_of(r.mission_type) {
                    Some(l) => m.on_request(route, partner, l, r.seq),
                    None => Vec::new(),
                }
            }
            MavMessage::MISSION_REQUEST(r)
                if shared.targets_us(r.target_system, r.target_component) =>
            {
                float = true;
                match list_of(r.mission_type) {
                    Some(l) => m.on_request(route, partner, l, r.seq),
                    None => Vec::new(),
                }
            }
            MavMessage::MISSION_CLEAR_ALL(c)
                if shared.targets_us(c.target_system, c.target_component) =>
            {
                let all = c.mission_type == mav::MavMissionType::MAV_MISSION_TYPE_ALL;
                m.on_clear(
                    route,
                    partner,
                    if all { None } else { list_of(c.mission_type) },
                )
            }
            MavMessage::MISSION_SET_CURRENT(c)
                if shared.targets_us(c.target_system, c.target_component) =>
            {
                drop(m);
                set_current(link, shared, c.seq, from).await;
                return;
            }
            // The end of a download: nothing to do.
            _ => Vec::new(),
        }
    };
    send_all(&[link], outs, float).await;
    publish_changes(shared).await;
}

/// A MISSION_ITEM_INT (73) or MISSION_ITEM (39) whose command or frame the dialect lacks, so
/// that it did not parse: read from its payload (zero-extended; the two share a layout, x and y
/// integers or floats), to be answered MAV_MISSION_UNSUPPORTED(_FRAME) by the validation,
/// instead of being dropped and left to the ground station's timeout.
#[derive(Debug, Clone, Copy)]
pub(super) struct RawItem {
    seq: u16,
    target: (u8, u8),
    mission_type: u8,
    item: MissionItem,
}

impl RawItem {
    pub(super) fn target(&self) -> (u8, u8) {
        self.target
    }

    /// The item of a MISSION_ITEM_INT (73) or MISSION_ITEM (39) payload; `None` for another id.
    pub(super) fn parse(id: u32, payload: &[u8]) -> Option<Self> {
        if id != 73 && id != 39 {
            return None;
        }
        let mut p = [0u8; 38];
        let n = payload.len().min(p.len());
        p[..n].copy_from_slice(&payload[..n]);
        let f = |i: usize| f32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]]);
        let int = |i: usize| i32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]]);
        let params = [f(0), f(4), f(8), f(12)];
        let command = u16::from_le_bytes([p[30], p[31]]);
        let frame = p[34];
        let item = if id == 73 {
            MissionItem {
                frame,
                command,
                current: false,
                autocontinue: true,
                params,
                x: int(16),
                y: int(20),
                z: f(24),
            }
        } else {
            MissionItem::from_float_xy(
                command,
                frame,
                params,
                f64::from(f(16)),
                f64::from(f(20)),
                f(24),
            )
        };
        Some(Self {
            seq: u16::from_le_bytes([p[28], p[29]]),
            target: (p[32], p[33]),
            mission_type: p[37],
            item: MissionItem {
                current: p[35] != 0,
                autocontinue: p[36] != 0,
                ..item
            },
        })
    }
}

/// An item that did not parse (see [`RawItem`]): through the transfer protocol as any other,
/// whose validation refuses it with the result that names why.
pub(super) async fn handle_raw_item(
    link: &Link,
    shared: &Shared,
    header: &MavHeader,
    raw: RawItem,
    from: SocketAddr,
) {
    if !shared.targets_us(raw.target.0, raw.target.1) {
        return;
    }
    let Some(list) = MissionType::from_number(raw.mission_type) else {
        return;
    };
    let partner = Partner {
        system: header.system_id as u8,
        component: header.component_id,
    };
    let outs = shared
        .missions
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .on_item(
            now_s(shared),
            (link.index, from),
            partner,
            list,
            raw.seq,
            raw.item,
        );
    send_all(&[link], outs, false).await;
    publish_changes(shared).await;
}

/// MISSION_SET_CURRENT: answered with MISSION_CURRENT (MAVSDK waits for its seq), or a
/// STATUSTEXT when there is no such item.
async fn set_current(link: &Link, shared: &Shared, seq: u16, from: SocketAddr) {
    let (result, why) = run_request(&shared.requests, Request::MissionSetCurrent(seq)).await;
    if result == mav::MavResult::MAV_RESULT_ACCEPTED {
        let mut rx = shared.snapshot.clone();
        rx.mark_unchanged();
        let _ = tokio::time::timeout(Duration::from_millis(100), rx.changed()).await;
        let m = current(shared, &rx.borrow());
        link.broadcast(&m).await;
    } else if let Some(why) = why {
        for m in statustext(mav::MavSeverity::MAV_SEVERITY_WARNING, &why) {
            link.send_to(&m, from).await;
        }
    }
}

/// Re-requests items of a stalled upload (every 50 ms it looks), on the link it came from.
pub(super) async fn retry(links: Vec<Arc<Link>>, shared: Arc<Shared>, cancel: CancellationToken) {
    let mut every = tokio::time::interval(Duration::from_millis(50));
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let refs: Vec<&Link> = links.iter().map(|l| l.as_ref()).collect();
    loop {
        tokio::select! {
            _ = cancel.cancelled() => return,
            _ = every.tick() => {}
        }
        let outs = shared
            .missions
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .poll(now_s(&shared));
        if !outs.is_empty() {
            send_all(&refs, outs, false).await;
        }
    }
}
