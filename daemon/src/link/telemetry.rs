//! Telemetry: the streamed messages from a snapshot, the per-link scheduler, identity
//! (HEARTBEAT, AUTOPILOT_VERSION) and the standard-modes messages.

use super::*;
use std::sync::atomic::Ordering::Relaxed;
use t3_vehicle::commander::FlightPhase;

/// STATUSTEXT for `text`: one message when it fits in 50 bytes, else chunks of 50 with a
/// shared non-zero `id` and `chunk_seq` 0, 1, … (MAVLink 2's long status texts; the last chunk
/// is shorter than 50, or a NUL-terminated empty one follows a full last chunk).
pub(super) fn statustext(severity: mav::MavSeverity, text: &str) -> Vec<MavMessage> {
    static NEXT_ID: std::sync::atomic::AtomicU16 = std::sync::atomic::AtomicU16::new(1);
    let bytes = text.as_bytes();
    if bytes.len() <= 50 {
        return vec![MavMessage::STATUSTEXT(mav::STATUSTEXT_DATA {
            severity,
            text: text.into(),
            id: 0,
            chunk_seq: 0,
        })];
    }
    let id = NEXT_ID
        .fetch_add(1, std::sync::atomic::Ordering::Relaxed)
        .max(1);
    // Split on character boundaries, at most 50 bytes a chunk.
    let mut chunks: Vec<&str> = Vec::new();
    let mut rest = text;
    while !rest.is_empty() {
        let mut cut = rest.len().min(50);
        while !rest.is_char_boundary(cut) {
            cut -= 1;
        }
        chunks.push(&rest[..cut]);
        rest = &rest[cut..];
    }
    if chunks.last().is_some_and(|c| c.len() == 50) {
        chunks.push("");
    }
    chunks
        .into_iter()
        .enumerate()
        .map(|(i, c)| {
            MavMessage::STATUSTEXT(mav::STATUSTEXT_DATA {
                severity,
                text: c.into(),
                id,
                chunk_seq: i as u8,
            })
        })
        .collect()
}

pub(super) fn home_position(s: &Snapshot) -> Option<MavMessage> {
    let h = s.home?;
    Some(MavMessage::HOME_POSITION(mav::HOME_POSITION_DATA {
        latitude: (h.lat_deg * 1e7).round() as i32,
        longitude: (h.lon_deg * 1e7).round() as i32,
        altitude: (h.alt_m * 1000.0).round() as i32,
        q: [1.0, 0.0, 0.0, 0.0],
        ..mav::HOME_POSITION_DATA::DEFAULT
    }))
}

/// The standard mode of ours (the standard-modes protocol), where there is one.
pub(super) fn available_mode(index: usize) -> Option<MavMessage> {
    let m = *FlightMode::ALL.get(index)?;
    Some(MavMessage::AVAILABLE_MODES(mav::AVAILABLE_MODES_DATA {
        custom_mode: px4::custom_mode(m),
        properties: mav::MavModeProperty::empty(),
        number_modes: FlightMode::ALL.len() as u8,
        mode_index: index as u8 + 1,
        standard_mode: px4::standard_mode(m),
        mode_name: m.name().into(),
    }))
}

pub(super) fn current_mode(s: &Snapshot) -> MavMessage {
    MavMessage::CURRENT_MODE(mav::CURRENT_MODE_DATA {
        custom_mode: px4::custom_mode(s.mode),
        intended_custom_mode: px4::custom_mode(s.mode),
        standard_mode: px4::standard_mode(s.mode),
    })
}

/// HEARTBEAT: the identity configured (PX4 or generic), PX4 custom-mode encoding either way.
pub(super) fn heartbeat(shared: &Shared, s: &Snapshot) -> MavMessage {
    let mut base = mav::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if s.armed {
        base |= mav::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    MavMessage::HEARTBEAT(mav::HEARTBEAT_DATA {
        custom_mode: px4::custom_mode(s.mode),
        mavtype: mav::MavType::MAV_TYPE_QUADROTOR,
        autopilot: match shared.identity {
            t3_config::daemon::Identity::Px4 => mav::MavAutopilot::MAV_AUTOPILOT_PX4,
            t3_config::daemon::Identity::Generic => mav::MavAutopilot::MAV_AUTOPILOT_GENERIC,
        },
        base_mode: base,
        // A flight thread that ended or stalled flies nothing: mayday if it was flying (as
        // PX4 reports a vehicle out of control), critical on the ground.
        system_status: match (shared.flight_failed(), s.armed) {
            (true, true) => mav::MavState::MAV_STATE_EMERGENCY,
            (true, false) => mav::MavState::MAV_STATE_CRITICAL,
            (false, true) => mav::MavState::MAV_STATE_ACTIVE,
            (false, false) => mav::MavState::MAV_STATE_STANDBY,
        },
        mavlink_version: 3,
    })
}

// PARAM_FLOAT is deprecated; we set it with PARAM_ENCODE_BYTEWISE, which says how.
#[allow(deprecated)]
pub(super) fn autopilot_version() -> MavMessage {
    use mav::MavProtocolCapability as C;
    MavMessage::AUTOPILOT_VERSION(mav::AUTOPILOT_VERSION_DATA {
        capabilities: C::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | C::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | C::MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | C::MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
            | C::MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
            | C::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | C::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | C::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | C::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
            | C::MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | C::MAV_PROTOCOL_CAPABILITY_FTP
            | C::MAV_PROTOCOL_CAPABILITY_COMPONENT_IMPLEMENTS_GIMBAL_MANAGER,
        flight_sw_version: (1 << 24) | (15 << 16),
        vendor_id: 0x7433,
        product_id: 1,
        ..mav::AUTOPILOT_VERSION_DATA::DEFAULT
    })
}

/// The streamed messages that are due (`due(id)` says so, per message id), from one snapshot.
pub(super) fn telemetry(
    shared: &Shared,
    s: &Snapshot,
    mut due: impl FnMut(u32) -> bool,
) -> Vec<MavMessage> {
    let mut out = Vec::with_capacity(4);
    more_telemetry(shared, s, &mut due, &mut out);
    let ms = (s.t * 1000.0) as u32;
    let e = &s.estimate;
    // The fuselage is the vehicle's attitude (the camera and payload ride on it).
    let (roll, pitch, yaw) = e.q_fp.euler_angles();
    if due(30) {
        out.push(MavMessage::ATTITUDE(mav::ATTITUDE_DATA {
            time_boot_ms: ms,
            roll: roll as f32,
            pitch: pitch as f32,
            yaw: yaw as f32,
            rollspeed: e.rates_fp[0] as f32,
            pitchspeed: e.rates_fp[1] as f32,
            yawspeed: e.rates_fp[2] as f32,
        }));
    }
    if due(33)
        && let Some(p) = s.position()
    {
        let home_alt = s.home.map_or(p.alt_m, |h| h.alt_m);
        out.push(MavMessage::GLOBAL_POSITION_INT(
            mav::GLOBAL_POSITION_INT_DATA {
                time_boot_ms: ms,
                lat: (p.lat_deg * 1e7).round() as i32,
                lon: (p.lon_deg * 1e7).round() as i32,
                alt: (p.alt_m * 1000.0).round() as i32,
                relative_alt: ((p.alt_m - home_alt) * 1000.0).round() as i32,
                vx: (e.velocity[0] * 100.0).round() as i16,
                vy: (e.velocity[1] * 100.0).round() as i16,
                vz: (e.velocity[2] * 100.0).round() as i16,
                hdg: ((yaw.to_degrees().rem_euclid(360.0)) * 100.0).round() as u16,
            },
        ));
    }
    {
        let (w, x, y, z) = (e.q_fp.w, e.q_fp.i, e.q_fp.j, e.q_fp.k);
        if due(31) {
            out.push(MavMessage::ATTITUDE_QUATERNION(
                mav::ATTITUDE_QUATERNION_DATA {
                    time_boot_ms: ms,
                    q1: w as f32,
                    q2: x as f32,
                    q3: y as f32,
                    q4: z as f32,
                    rollspeed: e.rates_fp[0] as f32,
                    pitchspeed: e.rates_fp[1] as f32,
                    yawspeed: e.rates_fp[2] as f32,
                    repr_offset_q: [0.0; 4],
                },
            ));
            if due(32) {
                out.push(MavMessage::LOCAL_POSITION_NED(
                    mav::LOCAL_POSITION_NED_DATA {
                        time_boot_ms: ms,
                        x: e.position[0] as f32,
                        y: e.position[1] as f32,
                        z: e.position[2] as f32,
                        vx: e.velocity[0] as f32,
                        vy: e.velocity[1] as f32,
                        vz: e.velocity[2] as f32,
                    },
                ));
                if due(74) {
                    out.push(MavMessage::VFR_HUD(mav::VFR_HUD_DATA {
                        airspeed: e.velocity.xy().norm() as f32,
                        groundspeed: e.velocity.xy().norm() as f32,
                        alt: s.position().map_or(0.0, |p| p.alt_m) as f32,
                        climb: -e.velocity[2] as f32,
                        heading: yaw.to_degrees().rem_euclid(360.0) as i16,
                        throttle: (s.throttle * 100.0).clamp(0.0, 100.0) as u16,
                    }));
                }
            }
        }
        // The TGP has no place in the standard messages: its attitude and the joint angles go
        // out as NAMED_VALUE_FLOAT (degrees), which QGroundControl's and pymavlink's tools plot.
        let (tr, tp, _) = e.q_tgp.euler_angles();
        if due(251) {
            for (name, v) in [
                ("tgp_roll", tr),
                ("tgp_pitch", tp),
                ("jnt_roll", e.joint[0]),
                ("jnt_pitch", e.joint[1]),
            ] {
                out.push(MavMessage::NAMED_VALUE_FLOAT(mav::NAMED_VALUE_FLOAT_DATA {
                    time_boot_ms: ms,
                    value: v.to_degrees() as f32,
                    name: name.into(),
                }));
            }
        }
    }
    if due(24)
        && let Some(g) = s.gnss
    {
        out.push(MavMessage::GPS_RAW_INT(mav::GPS_RAW_INT_DATA {
            time_usec: g.t.as_micros(),
            lat: (g.position.lat_deg * 1e7).round() as i32,
            lon: (g.position.lon_deg * 1e7).round() as i32,
            alt: (g.position.alt_m * 1000.0).round() as i32,
            eph: (g.h_acc * 100.0).clamp(0.0, 65534.0) as u16,
            epv: (g.v_acc * 100.0).clamp(0.0, 65534.0) as u16,
            vel: (g.velocity_ned.xy().norm() * 100.0) as u16,
            cog: (g.velocity_ned[1]
                .atan2(g.velocity_ned[0])
                .to_degrees()
                .rem_euclid(360.0)
                * 100.0) as u16,
            fix_type: mav::GpsFixType::GPS_FIX_TYPE_3D_FIX,
            satellites_visible: g.satellites,
            h_acc: (g.h_acc * 1000.0) as u32,
            v_acc: (g.v_acc * 1000.0) as u32,
            vel_acc: (g.s_acc * 1000.0) as u32,
            ..mav::GPS_RAW_INT_DATA::DEFAULT
        }));
    }
    {
        if due(0) {
            out.push(heartbeat(shared, s));
        }
        if due(436) {
            out.push(current_mode(s));
        }
        if due(242)
            && let Some(h) = home_position(s)
        {
            out.push(h);
        }
        let mut voltages = [u16::MAX; 10];
        voltages[0] = if s.battery_v.is_finite() {
            (s.battery_v * 1000.0) as u16
        } else {
            u16::MAX
        };
        if due(147) {
            out.push(MavMessage::BATTERY_STATUS(mav::BATTERY_STATUS_DATA {
                voltages,
                current_battery: if s.battery_a.is_finite() {
                    (s.battery_a * 100.0) as i16
                } else {
                    -1
                },
                current_consumed: if s.battery_drawn_mah.is_finite() {
                    s.battery_drawn_mah.round().min(f64::from(i32::MAX)) as i32
                } else {
                    -1
                },
                energy_consumed: -1,
                battery_remaining: battery_percent(s),
                temperature: i16::MAX,
                battery_function: mav::MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
                mavtype: mav::MavBatteryType::MAV_BATTERY_TYPE_LIPO,
                // The generated DEFAULT of a bitmask is its first flag (here DEEP_DISCHARGE):
                // every bitmask is set explicitly.
                fault_bitmask: mav::MavBatteryFault::empty(),
                charge_state: match s.battery_warning {
                    _ if !s.battery_remaining.is_finite() => {
                        mav::MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_UNDEFINED
                    }
                    0 => mav::MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
                    1 => mav::MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_LOW,
                    2 => mav::MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_CRITICAL,
                    _ => mav::MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_EMERGENCY,
                },
                ..mav::BATTERY_STATUS_DATA::DEFAULT
            }));
        }
        if due(245) {
            out.push(MavMessage::EXTENDED_SYS_STATE(
                mav::EXTENDED_SYS_STATE_DATA {
                    vtol_state: mav::MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                    landed_state: match s.phase {
                        FlightPhase::OnGround => mav::MavLandedState::MAV_LANDED_STATE_ON_GROUND,
                        FlightPhase::Takeoff => mav::MavLandedState::MAV_LANDED_STATE_TAKEOFF,
                        FlightPhase::InAir => mav::MavLandedState::MAV_LANDED_STATE_IN_AIR,
                        FlightPhase::Landing => mav::MavLandedState::MAV_LANDED_STATE_LANDING,
                    },
                },
            ));
            use mav::MavSysStatusSensor as S;
            let mut present = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
                | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
                | S::MAV_SYS_STATUS_SENSOR_3D_MAG
                | S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                | S::MAV_SYS_STATUS_SENSOR_GPS
                | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                | S::MAV_SYS_STATUS_AHRS
                | S::MAV_SYS_STATUS_PREARM_CHECK;
            let h = &s.sensors;
            // Motor outputs: healthy while every device of the HAL is (servos and ESCs among them).
            let mut health = if s.devices_ready {
                S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
            } else {
                S::empty()
            };
            for (ok, bits) in [
                (
                    h.imu,
                    S::MAV_SYS_STATUS_SENSOR_3D_GYRO | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL,
                ),
                (h.mag, S::MAV_SYS_STATUS_SENSOR_3D_MAG),
                (h.baro, S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE),
                (h.gnss, S::MAV_SYS_STATUS_SENSOR_GPS),
                (e.healthy, S::MAV_SYS_STATUS_AHRS),
                // Armable (the pre-arm checks pass), and always healthy when armed.
                (s.prearm_ok || s.armed, S::MAV_SYS_STATUS_PREARM_CHECK),
            ] {
                if ok {
                    health |= bits;
                }
            }
            // The flight log, when there is one: present, enabled, healthy while it is written.
            if let Some(ok) = s.logging {
                present |= S::MAV_SYS_STATUS_LOGGING;
                if ok {
                    health |= S::MAV_SYS_STATUS_LOGGING;
                }
            }
            if shared.flight_failed() {
                // The last snapshot is stale: nothing the flight thread provides is healthy.
                health = S::empty();
            }
            if due(1) {
                out.push(MavMessage::SYS_STATUS(mav::SYS_STATUS_DATA {
                    onboard_control_sensors_present: present,
                    onboard_control_sensors_enabled: present,
                    onboard_control_sensors_health: health,
                    // Bitmasks are set explicitly (the generated DEFAULT is the first flag).
                    onboard_control_sensors_present_extended:
                        mav::MavSysStatusSensorExtended::empty(),
                    onboard_control_sensors_enabled_extended:
                        mav::MavSysStatusSensorExtended::empty(),
                    onboard_control_sensors_health_extended: mav::MavSysStatusSensorExtended::empty(
                    ),
                    voltage_battery: if s.battery_v.is_finite() {
                        (s.battery_v * 1000.0) as u16
                    } else {
                        u16::MAX
                    },
                    current_battery: if s.battery_a.is_finite() {
                        (s.battery_a * 100.0) as i16
                    } else {
                        -1
                    },
                    battery_remaining: battery_percent(s),
                    // Frames the links dropped for signing: the total, and by reason
                    // (unsigned, MAVLink 1, wrong signature, replayed).
                    errors_comm: sign_count(shared, |c| c.total()),
                    errors_count1: sign_count(shared, |c| c.unsigned.load(Relaxed)),
                    errors_count2: sign_count(shared, |c| c.mavlink1.load(Relaxed)),
                    errors_count3: sign_count(shared, |c| c.bad_signature.load(Relaxed)),
                    errors_count4: sign_count(shared, |c| c.replayed.load(Relaxed)),
                    ..mav::SYS_STATUS_DATA::DEFAULT
                }));
            }
        }
    }
    out
}

/// The remaining charge in percent, as SYS_STATUS and BATTERY_STATUS carry it (−1: unknown).
fn battery_percent(s: &Snapshot) -> i8 {
    if s.battery_remaining.is_finite() {
        (s.battery_remaining * 100.0).round().clamp(0.0, 100.0) as i8
    } else {
        -1
    }
}

/// A signing counter for SYS_STATUS (saturating at u16::MAX; 0 without signing).
fn sign_count(shared: &Shared, f: impl Fn(&super::signing::Counters) -> u64) -> u16 {
    shared
        .signing
        .as_ref()
        .map_or(0, |s| f(&s.signer.counters).min(u64::from(u16::MAX)) as u16)
}

/// Offboard setpoints further apart than this are two streams (MAVSDK sends at 20 Hz).
pub(super) const SETPOINT_STREAM_GAP: Duration = Duration::from_millis(500);

/// How long a HEARTBEAT waits after an offboard setpoint stream begins outside Offboard. A
/// client that begins one (MAVSDK's `Offboard.set_*()`) switches to Offboard next
/// (`Offboard.start()`); MAVSDK drops its setpoints when a heartbeat without Offboard arrives in
/// between, so the heartbeat due in that moment waits for the switch (or this long: it comes
/// late by at most this, once per stream).
const HEARTBEAT_HOLD_OFF: Duration = Duration::from_millis(150);

/// Whether the heartbeat due now waits (see [`HEARTBEAT_HOLD_OFF`]).
fn heartbeat_waits(shared: &Shared, s: &Snapshot, now: tokio::time::Instant) -> bool {
    s.mode != t3_vehicle::commander::FlightMode::Offboard
        && shared
            .offboard_stream
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .is_some_and(|(_, began)| now - began < HEARTBEAT_HOLD_OFF)
}

pub(super) async fn stream(link: Arc<Link>, shared: Arc<Shared>, cancel: CancellationToken) {
    // A 100 Hz base tick; each message goes out when its interval has passed (wall clock:
    // telemetry is for people, whatever the simulator's speed).
    let mut every = tokio::time::interval(Duration::from_millis(10));
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut next: Vec<(u32, tokio::time::Instant)> = default_intervals(link.kind)
        .iter()
        .map(|&(id, _)| (id, tokio::time::Instant::now()))
        .collect();
    let first = shared.snap();
    // Events and reached items are told once each, from the state when the link started.
    let mut told_event = first.events.count();
    let mut told_note = first.hal_note.seq;
    let mut told_reached = first.mission.reached_count;
    let (_, mut told_params) = shared.param_changes_since(u64::MAX);
    loop {
        tokio::select! {
            _ = cancel.cancelled() => return,
            _ = every.tick() => {}
        }
        let now = tokio::time::Instant::now();
        let intervals = link
            .intervals
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        let s = shared.snap();
        let hold_heartbeat = heartbeat_waits(&shared, &s, now);
        let due = |id: u32| {
            if id == 0 && hold_heartbeat {
                // Stays due: it goes out on the first tick after the hold-off.
                return false;
            }
            let Some(Some(d)) = intervals.iter().find(|e| e.0 == id).map(|e| e.1) else {
                return false;
            };
            match next.iter_mut().find(|e| e.0 == id) {
                Some(slot) if now >= slot.1 => {
                    // Keep the phase; after a long pause start again from now.
                    slot.1 = if now - slot.1 > d {
                        now + d
                    } else {
                        slot.1 + d
                    };
                    true
                }
                _ => false,
            }
        };
        let mut out = telemetry(&shared, &s, due);
        if s.hal_note.seq != told_note {
            told_note = s.hal_note.seq;
            out.extend(statustext(
                mav::MavSeverity::MAV_SEVERITY_CRITICAL,
                s.hal_note.text(),
            ));
        }
        if s.events.count() != told_event {
            for text in s.events.since(told_event) {
                out.extend(statustext(mav::MavSeverity::MAV_SEVERITY_WARNING, text));
            }
            told_event = s.events.count();
        }
        let m = &s.mission;
        if m.reached_count != told_reached {
            // Every item reached since the last look (at most the 16 the snapshot keeps); a new
            // mission counts from zero again.
            if m.reached_count < told_reached {
                told_reached = 0;
            }
            let new = (m.reached_count - told_reached).min(16) as usize;
            for &seq in &m.reached[16 - new..] {
                out.push(MavMessage::MISSION_ITEM_REACHED(
                    mav::MISSION_ITEM_REACHED_DATA { seq },
                ));
            }
            told_reached = m.reached_count;
            out.push(mission::current(&shared, &s));
        }
        let (changed, count) = shared.param_changes_since(told_params);
        if !changed.is_empty() {
            let store = shared.params.lock().unwrap_or_else(|e| e.into_inner());
            out.extend(
                changed
                    .iter()
                    .filter_map(|i| super::param::param_value(&store, *i)),
            );
        }
        told_params = count;
        for m in out {
            link.broadcast(&m).await;
        }
    }
}

/// SYSTEM_TIME: the wall clock (UNIX time) and the time since boot.
pub(super) fn system_time(shared: &Shared, s: &Snapshot) -> MavMessage {
    // The one place the daemon reads the calendar clock: SYSTEM_TIME is about it.
    #[allow(clippy::disallowed_methods)]
    let unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64);
    let _ = shared;
    MavMessage::SYSTEM_TIME(mav::SYSTEM_TIME_DATA {
        time_unix_usec: unix,
        time_boot_ms: (s.t * 1000.0) as u32,
    })
}

/// PWM-like µs of a normalised output (0…1 → 1000…2000).
fn pwm(x: f64) -> u16 {
    (1000.0 + 1000.0 * x.clamp(0.0, 1.0)).round() as u16
}

/// The streams added for the daemon issue: HIGHRES_IMU, SERVO_OUTPUT_RAW, SYSTEM_TIME,
/// MISSION_CURRENT and the gimbal manager's status.
fn more_telemetry(
    shared: &Shared,
    s: &Snapshot,
    due: &mut impl FnMut(u32) -> bool,
    out: &mut Vec<MavMessage>,
) {
    if due(105)
        && let Some(imu) = s.imu_fp
    {
        use mav::HighresImuUpdatedFlags as F;
        let mut fields = F::HIGHRES_IMU_UPDATED_XACC
            | F::HIGHRES_IMU_UPDATED_YACC
            | F::HIGHRES_IMU_UPDATED_ZACC
            | F::HIGHRES_IMU_UPDATED_XGYRO
            | F::HIGHRES_IMU_UPDATED_YGYRO
            | F::HIGHRES_IMU_UPDATED_ZGYRO;
        let mag = s.mag.map(|m| m.field_frd);
        if mag.is_some() {
            fields |= F::HIGHRES_IMU_UPDATED_XMAG
                | F::HIGHRES_IMU_UPDATED_YMAG
                | F::HIGHRES_IMU_UPDATED_ZMAG;
        }
        if s.baro.is_some() {
            fields |= F::HIGHRES_IMU_UPDATED_ABS_PRESSURE
                | F::HIGHRES_IMU_UPDATED_PRESSURE_ALT
                | F::HIGHRES_IMU_UPDATED_TEMPERATURE;
        }
        let m = mag.unwrap_or_else(V3::zeros);
        out.push(MavMessage::HIGHRES_IMU(mav::HIGHRES_IMU_DATA {
            time_usec: imu.t.as_micros(),
            xacc: imu.accel_frd[0] as f32,
            yacc: imu.accel_frd[1] as f32,
            zacc: imu.accel_frd[2] as f32,
            xgyro: imu.gyro_frd[0] as f32,
            ygyro: imu.gyro_frd[1] as f32,
            zgyro: imu.gyro_frd[2] as f32,
            xmag: m[0] as f32,
            ymag: m[1] as f32,
            zmag: m[2] as f32,
            abs_pressure: s.baro.map_or(0.0, |b| b.pressure_pa / 100.0) as f32,
            diff_pressure: 0.0,
            pressure_alt: s.baro.map_or(0.0, |b| b.altitude_m) as f32,
            temperature: s.baro.map_or(0.0, |b| b.temperature_c) as f32,
            fields_updated: fields,
            id: 0,
        }));
    }
    if due(36) {
        // Motors 1–4 as PWM µs; outputs 5 and 6 are the servos (shaft angle ±90° or torque
        // ±stall over 1000…2000 µs, 1500 centred).
        let motors = s.actuators.motors();
        let (servo, armed) = match s.actuators {
            t3_hal::types::ActuatorCommand::Armed { servos, .. } => (servos, true),
            t3_hal::types::ActuatorCommand::Disarmed => (t3_hal::types::ServoOutput::Off, false),
        };
        let servo_us = |i: usize| -> u16 {
            match servo {
                t3_hal::types::ServoOutput::Angle(a) => pwm(0.5 + a[i] / std::f64::consts::PI),
                t3_hal::types::ServoOutput::Torque(t) => pwm(0.5 + 0.5 * t[i].clamp(-1.0, 1.0)),
                t3_hal::types::ServoOutput::Off => 1500,
            }
        };
        out.push(MavMessage::SERVO_OUTPUT_RAW(mav::SERVO_OUTPUT_RAW_DATA {
            time_usec: (s.t * 1e6) as u32,
            servo1_raw: if armed { pwm(motors[0]) } else { 1000 },
            servo2_raw: if armed { pwm(motors[1]) } else { 1000 },
            servo3_raw: if armed { pwm(motors[2]) } else { 1000 },
            servo4_raw: if armed { pwm(motors[3]) } else { 1000 },
            servo5_raw: servo_us(0),
            servo6_raw: servo_us(1),
            ..mav::SERVO_OUTPUT_RAW_DATA::DEFAULT
        }));
    }
    if due(2) {
        out.push(system_time(shared, s));
    }
    if due(42) {
        out.push(mission::current(shared, s));
    }
    if due(281) {
        out.push(gimbal::manager_status(shared, s));
    }
    if due(285) {
        out.push(gimbal::device_attitude_status(s));
    }
    if let Some(o) = s.orbit
        && let Some(origin) = s.origin
        && due(360)
    {
        // PX4's: the centre in the global frame (degrees·1e7, altitude AMSL).
        let c = LocalFrame::new(origin).to_geo(&[o.centre[0], o.centre[1], o.centre[2]]);
        out.push(MavMessage::ORBIT_EXECUTION_STATUS(
            mav::ORBIT_EXECUTION_STATUS_DATA {
                time_usec: (s.t * 1e6) as u64,
                radius: o.radius as f32,
                x: (c.lat_deg * 1e7).round() as i32,
                y: (c.lon_deg * 1e7).round() as i32,
                z: c.alt_m as f32,
                frame: mav::MavFrame::MAV_FRAME_GLOBAL,
            },
        ));
    }
}
