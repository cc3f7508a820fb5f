//! The command protocol: COMMAND_LONG and COMMAND_INT to requests, ACKs to the sender,
//! retries answered once, message requests and intervals.

// DO_MOUNT_CONTROL and the _INT frame names are superseded but still sent by ground stations.
#![allow(deprecated)]

use super::*;
use crate::commander::SpeedChange;

/// A command's arguments as either transport carries them: COMMAND_INT's x and y are exact
/// degrees·1e7 (`lat`, `lon` here, NaN when not given), COMMAND_LONG's params 5 and 6 are
/// float degrees.
#[derive(Debug, Clone, Copy)]
pub(super) struct Args {
    /// Parameters 1–7 (5 and 6 as floats, whatever they mean).
    pub p: [f32; 7],
    /// Latitude, degrees.
    pub lat: f64,
    /// Longitude, degrees.
    pub lon: f64,
    /// The frame of a position (COMMAND_LONG: global, altitude AMSL).
    pub frame: mav::MavFrame,
}

/// The fastest go-to or speed change accepted, m/s (the commander's own limit).
const MAX_SPEED_M_S: f64 = 20.0;

fn finite(v: f32) -> Option<f64> {
    v.is_finite().then_some(f64::from(v))
}

/// A geodetic target to local NED: NaN components stay NaN ("keep"); `None` without a local
/// origin, or when the target is not a place (see [`validate::lat_lon`] and
/// [`validate::altitude`]: out of range, infinite, one coordinate only, absurdly high or low).
pub(super) fn local_target(
    s: &Snapshot,
    lat: f64,
    lon: f64,
    alt: f64,
    frame: mav::MavFrame,
) -> Option<V3> {
    let origin = s.origin?;
    let f = LocalFrame::new(origin);
    let relative = matches!(
        frame,
        mav::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
            | mav::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    );
    let amsl = if relative {
        s.home.map(|h| h.alt_m + alt)?
    } else {
        alt
    };
    if !validate::altitude(amsl, origin.alt_m) {
        return None;
    }
    let (n, e) = match validate::lat_lon(lat, lon)? {
        validate::LatLon::At(lat, lon) => {
            let ned = f.to_ned(&GeoPoint {
                lat_deg: lat,
                lon_deg: lon,
                alt_m: origin.alt_m,
            });
            (ned[0], ned[1])
        }
        validate::LatLon::Keep => (f64::NAN, f64::NAN),
    };
    Some(V3::new(n, e, origin.alt_m - amsl))
}

/// The frame a DO_ORBIT or DO_SET_ROI_LOCATION altitude is read in. PX4 reads COMMAND_INT's z as
/// AMSL whatever its frame (its receiver copies z to param 7, which the orbit and the ROI take
/// as AMSL), and MAVSDK 4.1 relies on it: its do_orbit sends the AMSL altitude in the
/// RELATIVE_ALT frame. With the generic identity the frame is honoured.
fn amsl_frame(shared: &Shared, a: &Args) -> mav::MavFrame {
    match shared.identity {
        t3_config::daemon::Identity::Px4 => mav::MavFrame::MAV_FRAME_GLOBAL,
        t3_config::daemon::Identity::Generic => a.frame,
    }
}

/// The request a command asks for: `Err` with the immediate answer when it is not one.
fn command_request(
    shared: &Shared,
    command: mav::MavCmd,
    a: &Args,
    s: &Snapshot,
) -> Result<Request, mav::MavResult> {
    use mav::MavCmd as C;
    let p = &a.p;
    let denied = mav::MavResult::MAV_RESULT_DENIED;
    Ok(match command {
        C::MAV_CMD_COMPONENT_ARM_DISARM => {
            // Param 1 is 1 (arm) or 0 (disarm); anything else (NaN, 7, −1) is neither, and a
            // disarm must never be read into it.
            if !((p[0] - 1.0).abs() < 0.5 || p[0].abs() < 0.5) {
                return Err(denied);
            }
            if p[0] > 0.5 {
                Request::Arm {
                    // 21196: the spec's forced arming; 2989: ArduPilot's older value.
                    force: (p[1] - 21196.0).abs() < 0.5 || (p[1] - 2989.0).abs() < 0.5,
                }
            } else {
                Request::Disarm {
                    force: (p[1] - 21196.0).abs() < 0.5,
                }
            }
        }
        // Param 7 is AMSL, as in PX4; NaN asks for MIS_TAKEOFF_ALT above home. With the generic
        // identity it is above home, as the clients' generic paths send it (MAVSDK).
        C::MAV_CMD_NAV_TAKEOFF => {
            let alt = f64::from(p[6]);
            if alt.is_infinite() || (alt.is_finite() && alt.abs() > validate::ALTITUDE_LIMIT_M) {
                return Err(denied);
            }
            // Below home plus MIS_TAKEOFF_ALT (MAVProxy's `takeoff 5` is 5 m AMSL) the
            // commander raises it to MIS_TAKEOFF_ALT and says so, as PX4's navigator does;
            // without a home it is MIS_TAKEOFF_ALT.
            let altitude = match (alt.is_finite(), shared.identity, s.home.map(|h| h.alt_m)) {
                (false, _, _) => f64::NAN,
                (true, t3_config::daemon::Identity::Generic, _) => alt,
                (true, t3_config::daemon::Identity::Px4, Some(h)) => alt - h,
                (true, t3_config::daemon::Identity::Px4, None) => f64::NAN,
            };
            Request::Takeoff { altitude }
        }
        C::MAV_CMD_NAV_LAND => Request::Land,
        C::MAV_CMD_NAV_RETURN_TO_LAUNCH => Request::SetMode(FlightMode::Return),
        C::MAV_CMD_MISSION_START => Request::SetMode(FlightMode::Mission),
        C::MAV_CMD_DO_SET_STANDARD_MODE => {
            let want = p[0];
            FlightMode::ALL
                .into_iter()
                .find(|m| {
                    want.is_finite()
                        && px4::standard_mode(*m) as u32 as f32 == want
                        && px4::standard_mode(*m)
                            != mav::MavStandardMode::MAV_STANDARD_MODE_NON_STANDARD
                })
                .map(Request::SetMode)
                .ok_or(denied)?
        }
        C::MAV_CMD_DO_SET_MODE => {
            let (main, sub) = (p[1], p[2]);
            if !(main.is_finite() && sub.is_finite()) {
                return Err(denied);
            }
            px4::mode_of(main as u8, sub as u8)
                .map(Request::SetMode)
                .ok_or(denied)?
        }
        C::MAV_CMD_DO_REPOSITION => {
            let target = local_target(s, a.lat, a.lon, f64::from(p[6]), a.frame).ok_or(denied)?;
            // Param 1: the ground speed (-1 or any non-positive: the cruise speed); a speed the
            // vehicle cannot fly is refused, not taken as the cruise speed for the rest of the
            // flight.
            let speed = finite(p[0]).filter(|v| *v > 0.0);
            if speed.is_some_and(|v| v > MAX_SPEED_M_S) || p[0].is_infinite() {
                return Err(denied);
            }
            Request::Reposition {
                target,
                speed,
                // Radians, as PX4 reads it and MAVSDK sends it; NaN keeps the heading.
                yaw: match finite(p[3]) {
                    Some(y) => Some(validate::heading(y).ok_or(denied)?),
                    None if p[3].is_infinite() => return Err(denied),
                    None => None,
                },
            }
        }
        // Param 1 the radius (positive clockwise), 2 the speed, 3 the heading behaviour
        // (ORBIT_YAW_BEHAVIOUR; 5 or NaN: unchanged), 4 the turns (0 or NaN: until told
        // otherwise), 5–7 the centre (NaN or INT32_MAX: where it is, or the orbit's centre):
        // NaN keeps what the orbit in progress has, or takes the default. ±∞ is refused.
        C::MAV_CMD_DO_ORBIT => {
            use crate::commander::{OrbitRequest, OrbitYaw};
            let given = |v: f32| -> Result<Option<f64>, mav::MavResult> {
                match v {
                    v if v.is_nan() => Ok(None),
                    v if v.is_finite() => Ok(Some(f64::from(v))),
                    _ => Err(denied),
                }
            };
            let behaviour = given(p[2])?
                .map(|y| (y.fract() == 0.0 && (0.0..=5.0).contains(&y)).then_some(y as u8));
            let yaw = match behaviour {
                None | Some(Some(5)) => None,
                Some(Some(0)) => Some(OrbitYaw::FaceCentre),
                Some(Some(1)) => Some(OrbitYaw::InitialHeading),
                // RC-controlled: no sticks steer an orbit here, so left alone.
                Some(Some(2 | 4)) => Some(OrbitYaw::Uncontrolled),
                Some(Some(3)) => Some(OrbitYaw::Tangent),
                Some(_) => return Err(denied),
            };
            let turns = match given(p[3])? {
                Some(t) if t < 0.0 => return Err(denied),
                t => t,
            };
            let at = local_target(s, a.lat, a.lon, f64::from(p[6]), amsl_frame(shared, a))
                .ok_or(denied)?;
            Request::Orbit(OrbitRequest {
                radius: given(p[0])?,
                speed: given(p[1])?,
                yaw,
                centre: (at[0].is_finite() && at[1].is_finite()).then_some([at[0], at[1]]),
                z: at[2].is_finite().then_some(at[2]),
                turns,
            })
        }
        // Param 1 the gimbal device (0: all, 1: the fuselage; any other is not ours), 5–7 the
        // point (see `amsl_frame`). The vehicle
        // faces it and the fuselage looks at it (commander::roi).
        C::MAV_CMD_DO_SET_ROI_LOCATION => {
            if !(p[0].is_nan() || p[0] == 0.0 || p[0] == 1.0) {
                return Err(denied);
            }
            let at = local_target(s, a.lat, a.lon, f64::from(p[6]), amsl_frame(shared, a))
                .ok_or(denied)?;
            if !at.iter().all(|c| c.is_finite()) {
                return Err(denied);
            }
            Request::Roi(Some(at))
        }
        C::MAV_CMD_DO_SET_ROI_NONE => Request::Roi(None),
        C::MAV_CMD_DO_CHANGE_SPEED => {
            // Param 2: -1 no change, -2 back to the default (the spec's values, as PX4 reads
            // them); otherwise a speed, which the commander checks. Anything else is refused.
            match finite(p[1]) {
                Some(v) if (v + 1.0).abs() < 1e-3 => Request::ChangeSpeed(SpeedChange::Keep),
                Some(v) if (v + 2.0).abs() < 1e-3 => Request::ChangeSpeed(SpeedChange::Default),
                Some(v) if v > 0.0 => Request::ChangeSpeed(SpeedChange::To(v)),
                _ => return Err(denied),
            }
        }
        C::MAV_CMD_DO_SET_MISSION_CURRENT => {
            let seq = finite(p[0])
                .filter(|v| *v >= 0.0 && *v < 65535.0)
                .ok_or(denied)?;
            Request::MissionSetCurrent(seq as u16)
        }
        C::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW => {
            let (roll, pitch) = match s.fuselage {
                FuselageMode::Hold { roll, pitch } => (roll, pitch),
                _ => (0.0, 0.0),
            };
            let pitch = finite(p[0]).map(f64::to_radians).unwrap_or(pitch);
            Request::Fuselage(gimbal::clamp(shared, roll, pitch))
        }
        // The mount: pitch (param 1), roll (param 2), degrees, MAVLink targeting.
        C::MAV_CMD_DO_MOUNT_CONTROL => {
            let pitch = finite(p[0]).map_or(0.0, f64::to_radians);
            let roll = finite(p[1]).map_or(0.0, f64::to_radians);
            Request::Fuselage(gimbal::clamp(shared, roll, pitch))
        }
        _ => return Err(mav::MavResult::MAV_RESULT_UNSUPPORTED),
    })
}

/// MAV_CMD_INJECT_FAILURE as a request, as PX4 answers it: DENIED unless SYS_FAILURE_EN is 1,
/// UNSUPPORTED for a unit or a type MAVLink does not define (the flight thread's HAL answers
/// the rest: the simulator breaks what it can, real devices refuse). Params 1–3: the unit
/// (FAILURE_UNIT), the type (FAILURE_TYPE), the instance (0: all).
fn failure_request(
    shared: &Shared,
    p: &[f32; 7],
) -> Result<Request, (mav::MavResult, Option<String>)> {
    use t3_hal::failure::{Failure, FailureKind as K, FailureUnit as U};
    let enabled = {
        let store = shared.params.lock().unwrap_or_else(|e| e.into_inner());
        store
            .index_of("SYS_FAILURE_EN")
            .and_then(|i| store.get(i))
            .is_some_and(|(_, v)| v.as_f64() == 1.0)
    };
    if !enabled {
        return Err((
            mav::MavResult::MAV_RESULT_DENIED,
            Some("Failure injection disabled (SYS_FAILURE_EN is 0)".into()),
        ));
    }
    let whole =
        |v: f32| (v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v <= 255.0).then_some(v as u8);
    let (Some(unit), Some(kind), Some(instance)) = (whole(p[0]), whole(p[1]), whole(p[2])) else {
        return Err((mav::MavResult::MAV_RESULT_DENIED, None));
    };
    let unit = match unit {
        0 => U::Gyro,
        1 => U::Accel,
        2 => U::Mag,
        3 => U::Baro,
        4 => U::Gnss,
        5..=8 | 103 | 105 => U::Other(unit),
        100 => U::Battery,
        101 => U::Motor,
        102 => U::Servo,
        104 => U::Rc,
        _ => return Err((mav::MavResult::MAV_RESULT_UNSUPPORTED, None)),
    };
    let kind = match kind {
        0 => K::Ok,
        1 => K::Off,
        2 => K::Stuck,
        3 => K::Garbage,
        4 => K::Wrong,
        5 => K::Slow,
        6 => K::Delayed,
        7 => K::Intermittent,
        _ => return Err((mav::MavResult::MAV_RESULT_UNSUPPORTED, None)),
    };
    Ok(Request::InjectFailure(Failure {
        unit,
        kind,
        instance,
    }))
}

/// A message sent once on request (REQUEST_MESSAGE): `None` when we have no such message.
fn requested_message(
    shared: &Shared,
    link: &Link,
    id: u32,
    s: &Snapshot,
) -> Option<Vec<MavMessage>> {
    let one = |m: Option<MavMessage>| m.map(|m| vec![m]);
    match id {
        148 => one(Some(autopilot_version())),
        436 => one(Some(current_mode(s))),
        242 => one(home_position(s)),
        42 => one(Some(mission::current(shared, s))),
        280 => one(Some(gimbal::manager_information(shared, s))),
        283 => one(Some(gimbal::device_information(shared, s))),
        281 => one(Some(gimbal::manager_status(shared, s))),
        2 => one(Some(system_time(shared, s))),
        // The component-information protocol: where the general metadata file is (MAVLink FTP).
        397 => one(Some(MavMessage::COMPONENT_METADATA(
            mav::COMPONENT_METADATA_DATA {
                time_boot_ms: shared.started.elapsed().as_millis() as u32,
                file_crc: shared.metadata.general_crc,
                uri: shared.metadata.general_uri.as_str().into(),
            },
        ))),
        395 => one(Some(MavMessage::COMPONENT_INFORMATION(
            mav::COMPONENT_INFORMATION_DATA {
                time_boot_ms: shared.started.elapsed().as_millis() as u32,
                general_metadata_file_crc: shared.metadata.general_crc,
                general_metadata_uri: shared.metadata.general_uri.as_str().into(),
                ..mav::COMPONENT_INFORMATION_DATA::DEFAULT
            },
        ))),
        _ => {
            // Anything we stream: one now.
            let streamed = link
                .intervals
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .iter()
                .any(|e| e.0 == id);
            if !streamed {
                return None;
            }
            let v = telemetry(shared, s, |i| i == id);
            (!v.is_empty()).then_some(v)
        }
    }
}

// GET_MESSAGE_INTERVAL is superseded by REQUEST_MESSAGE(MESSAGE_INTERVAL) but still sent, and so
// is REQUEST_AUTOPILOT_CAPABILITIES.
#[allow(deprecated)]
pub(super) async fn handle_command(
    link: &Link,
    shared: &Shared,
    header: &MavHeader,
    command: mav::MavCmd,
    args: Args,
    from: SocketAddr,
) {
    let p = args.p;
    // A retry (same sender, command and parameters within a second) is answered, not run again.
    let key = RetryKey {
        sender: (header.system_id, header.component_id),
        command: command as u32,
        params: p.map(f32::to_bits),
    };
    let now = tokio::time::Instant::now();
    let previous = *link.last_command.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((k, at, result)) = previous
        && k == key
        && now - at < Duration::from_secs(1)
    {
        ack(link, header, command, result, from).await;
        return;
    }
    if command == mav::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
        || command == mav::MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL
    {
        let id = if p[0].is_finite() && p[0] >= 0.0 {
            p[0] as u32
        } else {
            u32::MAX
        };
        let default = default_intervals(link.kind)
            .iter()
            .find(|d| d.0 == id)
            .and_then(|d| (d.1 > 0).then(|| Duration::from_millis(d.1)));
        let (result, reply) = {
            let mut table = link.intervals.lock().unwrap_or_else(|e| e.into_inner());
            match table.iter_mut().find(|(i, _)| *i == id) {
                None => (mav::MavResult::MAV_RESULT_UNSUPPORTED, None),
                Some(entry) if command == mav::MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => {
                    (mav::MavResult::MAV_RESULT_ACCEPTED, Some(entry.1))
                }
                Some(entry) => {
                    let us = p[1];
                    if !us.is_finite() || (us < 0.0 && (us + 1.0).abs() > 0.5) {
                        (mav::MavResult::MAV_RESULT_DENIED, None)
                    } else {
                        // -1: off; 0: the default; otherwise the interval, at most 100 Hz.
                        entry.1 = if us < 0.0 {
                            None
                        } else if us == 0.0 {
                            default
                        } else {
                            Some(Duration::from_micros(us as u64).max(Duration::from_millis(10)))
                        };
                        (mav::MavResult::MAV_RESULT_ACCEPTED, Some(entry.1))
                    }
                }
            }
        };
        ack(link, header, command, result, from).await;
        if let Some(interval) = reply {
            let m = MavMessage::MESSAGE_INTERVAL(mav::MESSAGE_INTERVAL_DATA {
                interval_us: interval.map_or(-1, |d| d.as_micros().min(i32::MAX as u128) as i32),
                message_id: id as u16,
            });
            link.send_to(&m, from).await;
        }
        return;
    }
    if command == mav::MavCmd::MAV_CMD_PREFLIGHT_STORAGE {
        let result = preflight_storage(link, shared, p[0], (header, from)).await;
        ack(link, header, command, result, from).await;
        return;
    }
    if command == mav::MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES {
        ack(
            link,
            header,
            command,
            mav::MavResult::MAV_RESULT_ACCEPTED,
            from,
        )
        .await;
        link.send_to(&autopilot_version(), from).await;
        return;
    }
    if command == mav::MavCmd::MAV_CMD_REQUEST_MESSAGE {
        let id = p[0];
        if (id - 435.0).abs() < 0.5 {
            // AVAILABLE_MODES: param 2 is the 1-based index, 0 for all.
            let which = p[1];
            let msgs: Vec<MavMessage> = if !which.is_finite() || which < 0.5 {
                (0..FlightMode::ALL.len())
                    .filter_map(available_mode)
                    .collect()
            } else {
                available_mode(which as usize - 1).into_iter().collect()
            };
            let result = if msgs.is_empty() {
                mav::MavResult::MAV_RESULT_DENIED
            } else {
                mav::MavResult::MAV_RESULT_ACCEPTED
            };
            ack(link, header, command, result, from).await;
            for m in msgs {
                link.send_to(&m, from).await;
            }
            return;
        }
        let reply = if id.is_finite() && id >= 0.0 {
            requested_message(shared, link, id as u32, &shared.snap())
        } else {
            None
        };
        let result = if reply.is_some() {
            mav::MavResult::MAV_RESULT_ACCEPTED
        } else {
            mav::MavResult::MAV_RESULT_UNSUPPORTED
        };
        ack(link, header, command, result, from).await;
        for m in reply.into_iter().flatten() {
            link.send_to(&m, from).await;
        }
        return;
    }
    if command == mav::MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE {
        let result = gimbal::configure(shared, header, &p);
        ack(link, header, command, result, from).await;
        return;
    }
    if command == mav::MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION {
        let result = calibration::start(shared, &p).await;
        ack(link, header, command, result, from).await;
        return;
    }
    if command == mav::MavCmd::MAV_CMD_INJECT_FAILURE {
        let (result, reason) = match failure_request(shared, &p) {
            Ok(r) => run_request(&shared.requests, r).await,
            Err(e) => e,
        };
        ack(link, header, command, result, from).await;
        if let Some(why) = reason {
            for m in statustext(mav::MavSeverity::MAV_SEVERITY_WARNING, &why) {
                link.broadcast(&m).await;
            }
        }
        return;
    }
    let snap = shared.snap();
    let (result, reason) = match command_request(shared, command, &args, &snap) {
        Err(r) => (r, None),
        Ok(r) => run_request(&shared.requests, r).await,
    };
    // Only a command that took effect is answered from memory when repeated: one refused had no
    // effect, so its repetition is asked again (the reason may be gone).
    *link.last_command.lock().unwrap_or_else(|e| e.into_inner()) =
        (result == mav::MavResult::MAV_RESULT_ACCEPTED).then_some((key, now, result));
    ack(link, header, command, result, from).await;
    if let Some(why) = reason {
        for m in statustext(mav::MavSeverity::MAV_SEVERITY_WARNING, &why) {
            link.broadcast(&m).await;
        }
    }
    if result == mav::MavResult::MAV_RESULT_ACCEPTED {
        announce(link, shared).await;
    }
}

/// CURRENT_MODE on every accepted command (an arming, a mode change): sent once the flight
/// thread has published the state that includes the change (its next snapshot, within a tick or
/// two). HEARTBEAT stays on its fixed 1 Hz schedule, as PX4's: MAVSDK stops the offboard
/// setpoints it was asked to send when a heartbeat without Offboard arrives between
/// `Offboard.set_*()` and `Offboard.start()`, and a heartbeat sent right after the ARM or mode
/// ACK would land in exactly that moment.
pub(super) async fn announce(link: &Link, shared: &Shared) {
    let mut rx = shared.snapshot.clone();
    rx.mark_unchanged();
    let _ = tokio::time::timeout(Duration::from_millis(100), rx.changed()).await;
    let cm = current_mode(&rx.borrow());
    link.broadcast(&cm).await;
}

/// Sends a request to the flight thread and waits (at most 400 ms) for its outcome.
pub(super) async fn run_request(
    requests: &Requests,
    r: Request,
) -> (mav::MavResult, Option<String>) {
    let Some(rx) = requests.send(r) else {
        return (mav::MavResult::MAV_RESULT_TEMPORARILY_REJECTED, None);
    };
    match tokio::time::timeout(Duration::from_millis(400), rx).await {
        Ok(Ok(Outcome::Accepted)) => (mav::MavResult::MAV_RESULT_ACCEPTED, None),
        Ok(Ok(Outcome::Denied(why))) => {
            tracing::info!("{why}");
            (mav::MavResult::MAV_RESULT_DENIED, Some(why))
        }
        Ok(Ok(Outcome::Unsupported(why))) => {
            tracing::info!("{why}");
            (mav::MavResult::MAV_RESULT_UNSUPPORTED, Some(why))
        }
        _ => (mav::MavResult::MAV_RESULT_TEMPORARILY_REJECTED, None),
    }
}

/// How long a parameter save (MAV_CMD_PREFLIGHT_STORAGE) may take before it is reported failed.
const SAVE_TIMEOUT: Duration = Duration::from_secs(3);

/// COMMAND_ACK to the sender.
pub(super) async fn ack(
    link: &Link,
    to: &MavHeader,
    command: mav::MavCmd,
    result: mav::MavResult,
    from: SocketAddr,
) {
    ack_progress(link, to, command, result, 0, from).await;
}

/// COMMAND_ACK to the sender with a progress (0–100 %, 255 unknown) for IN_PROGRESS.
async fn ack_progress(
    link: &Link,
    to: &MavHeader,
    command: mav::MavCmd,
    result: mav::MavResult,
    progress: u8,
    from: SocketAddr,
) {
    let msg = MavMessage::COMMAND_ACK(mav::COMMAND_ACK_DATA {
        command,
        result,
        progress,
        result_param2: 0,
        target_system: to.system_id as u8,
        target_component: to.component_id,
    });
    link.send_to(&msg, from).await;
}

/// MAV_CMD_PREFLIGHT_STORAGE, parameters (param 1): 0 reload from the state directory, 1 save,
/// 2 reset to the defaults (and save). Refused while armed, and without a state directory.
/// A save is a disk write: IN_PROGRESS goes to the sender at once, then ACCEPTED when the file
/// is on the disk, FAILED when the write failed or took more than [`SAVE_TIMEOUT`].
async fn preflight_storage(
    link: &Link,
    shared: &Shared,
    action: f32,
    (to, from): (&MavHeader, SocketAddr),
) -> mav::MavResult {
    use mav::MavResult as R;
    if shared.snapshot.borrow().armed {
        return R::MAV_RESULT_DENIED;
    }
    let Some(dir) = shared.state_dir.clone() else {
        return R::MAV_RESULT_DENIED;
    };
    let changed: Vec<(usize, ParamValue)> = match action as i32 {
        1 => {
            let Some((saver, generation)) = shared.save_params() else {
                return R::MAV_RESULT_DENIED;
            };
            let command = mav::MavCmd::MAV_CMD_PREFLIGHT_STORAGE;
            ack_progress(link, to, command, R::MAV_RESULT_IN_PROGRESS, 255, from).await;
            return match tokio::time::timeout(SAVE_TIMEOUT, saver.saved(generation)).await {
                Ok(true) => R::MAV_RESULT_ACCEPTED,
                _ => R::MAV_RESULT_FAILED,
            };
        }
        0 => match tokio::task::spawn_blocking(move || crate::persist::load_params(&dir)).await {
            Ok(Ok(Some(stored))) => {
                // Unlisted parameters are at their defaults.
                let mut all = crate::params::defaults();
                for (i, v) in stored.values {
                    all[i] = (i, v);
                }
                all
            }
            Ok(Ok(None)) => return R::MAV_RESULT_FAILED,
            Ok(Err(e)) => {
                tracing::error!("{e}");
                return R::MAV_RESULT_FAILED;
            }
            Err(_) => return R::MAV_RESULT_FAILED,
        },
        2 => crate::params::defaults(),
        _ => return R::MAV_RESULT_UNSUPPORTED,
    };
    {
        let mut store = shared.params.lock().unwrap_or_else(|e| e.into_inner());
        for (i, v) in &changed {
            store.set_index(*i, *v);
        }
    }
    for (index, v) in &changed {
        let _ = run_request(
            &shared.requests,
            Request::Param {
                index: *index,
                value: v.as_f64(),
            },
        )
        .await;
    }
    shared.save_params();
    // The ground station's table follows.
    let all: Vec<MavMessage> = {
        let store = shared.params.lock().unwrap_or_else(|e| e.into_inner());
        (0..store.len())
            .filter_map(|i| super::param::param_value(&store, i))
            .collect()
    };
    for m in all {
        link.broadcast(&m).await;
    }
    R::MAV_RESULT_ACCEPTED
}
