//! The fuselage as a gimbal (gimbal protocol v2): we are the gimbal manager (component 1) of a
//! non-MAVLink gimbal device, id 1 — the universal joint and its two servos. Pitch and roll move
//! the fuselage within the joint travel (earth frame: the fuselage's attitude, as ATTITUDE
//! reports it); yaw is the vehicle's own (the joint has no yaw axis).

use super::*;

/// Who controls the gimbal (GIMBAL_MANAGER_STATUS).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct GimbalControl {
    primary: (u8, u8),
    secondary: (u8, u8),
}

/// Our gimbal device id: a device inside the manager.
const DEVICE_ID: u8 = 1;
fn limits(shared: &Shared) -> [f64; 2] {
    FuselageMode::posture_limits(shared.joint_travel)
}

/// The posture for a roll and pitch, clamped to the joint travel.
pub(super) fn clamp(shared: &Shared, roll: f64, pitch: f64) -> FuselageMode {
    FuselageMode::posture(roll, pitch, shared.joint_travel)
}

/// DO_GIMBAL_MANAGER_CONFIGURE: params 1–4 the primary and secondary sysid/compid (−1: leave,
/// −2: the sender itself, −3: release if the sender holds it), param 7 the device id.
pub(super) fn configure(shared: &Shared, header: &MavHeader, p: &[f32; 7]) -> mav::MavResult {
    if p[6].is_finite() && p[6] != 0.0 && p[6] != f32::from(DEVICE_ID) {
        return mav::MavResult::MAV_RESULT_DENIED;
    }
    let sender = (header.system_id as u8, header.component_id);
    let pick = |sys: f32, comp: f32, current: (u8, u8)| -> (u8, u8) {
        match sys as i32 {
            -1 => current,
            -2 => sender,
            -3 if current == sender => (0, 0),
            -3 => current,
            s if (0..=255).contains(&s) && comp.is_finite() => {
                (s as u8, comp.clamp(0.0, 255.0) as u8)
            }
            _ => current,
        }
    };
    let mut g = shared.gimbal.lock().unwrap_or_else(|e| e.into_inner());
    g.primary = pick(p[0], p[1], g.primary);
    g.secondary = pick(p[2], p[3], g.secondary);
    mav::MavResult::MAV_RESULT_ACCEPTED
}

fn ms(s: &Snapshot) -> u32 {
    (s.t * 1000.0) as u32
}

/// GIMBAL_MANAGER_INFORMATION.
pub(super) fn manager_information(shared: &Shared, s: &Snapshot) -> MavMessage {
    use mav::GimbalManagerCapFlags as F;
    let [r, p] = limits(shared);
    MavMessage::GIMBAL_MANAGER_INFORMATION(mav::GIMBAL_MANAGER_INFORMATION_DATA {
        time_boot_ms: ms(s),
        cap_flags: F::GIMBAL_MANAGER_CAP_FLAGS_HAS_NEUTRAL
            | F::GIMBAL_MANAGER_CAP_FLAGS_HAS_ROLL_AXIS
            | F::GIMBAL_MANAGER_CAP_FLAGS_HAS_ROLL_LOCK
            | F::GIMBAL_MANAGER_CAP_FLAGS_HAS_PITCH_AXIS
            | F::GIMBAL_MANAGER_CAP_FLAGS_HAS_PITCH_LOCK,
        roll_min: -r as f32,
        roll_max: r as f32,
        pitch_min: -p as f32,
        pitch_max: p as f32,
        yaw_min: 0.0,
        yaw_max: 0.0,
        gimbal_device_id: DEVICE_ID,
    })
}

/// GIMBAL_DEVICE_INFORMATION (the device lives inside the manager).
pub(super) fn device_information(shared: &Shared, s: &Snapshot) -> MavMessage {
    use mav::GimbalDeviceCapFlagsU16 as F;
    let [r, p] = limits(shared);
    MavMessage::GIMBAL_DEVICE_INFORMATION(mav::GIMBAL_DEVICE_INFORMATION_DATA {
        time_boot_ms: ms(s),
        roll_min: -r as f32,
        roll_max: r as f32,
        pitch_min: -p as f32,
        pitch_max: p as f32,
        yaw_min: 0.0,
        yaw_max: 0.0,
        cap_flags: F::GIMBAL_DEVICE_CAP_FLAGS_HAS_NEUTRAL
            | F::GIMBAL_DEVICE_CAP_FLAGS_HAS_ROLL_AXIS
            | F::GIMBAL_DEVICE_CAP_FLAGS_HAS_ROLL_LOCK
            | F::GIMBAL_DEVICE_CAP_FLAGS_HAS_PITCH_AXIS
            | F::GIMBAL_DEVICE_CAP_FLAGS_HAS_PITCH_LOCK,
        // The 32-bit capability flags (MAVLink 2 extension) say the same; the generated DEFAULT
        // would be the first flag (HAS_RETRACT).
        cap_flags2: {
            use mav::GimbalDeviceCapFlags as F2;
            F2::GIMBAL_DEVICE_CAP_FLAGS_HAS_NEUTRAL
                | F2::GIMBAL_DEVICE_CAP_FLAGS_HAS_ROLL_AXIS
                | F2::GIMBAL_DEVICE_CAP_FLAGS_HAS_ROLL_LOCK
                | F2::GIMBAL_DEVICE_CAP_FLAGS_HAS_PITCH_AXIS
                | F2::GIMBAL_DEVICE_CAP_FLAGS_HAS_PITCH_LOCK
        },
        vendor_name: "T3".into(),
        model_name: "fuselage joint".into(),
        gimbal_device_id: DEVICE_ID,
        ..mav::GIMBAL_DEVICE_INFORMATION_DATA::DEFAULT
    })
}

fn manager_flags() -> mav::GimbalManagerFlags {
    mav::GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_ROLL_LOCK
        | mav::GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_PITCH_LOCK
        | mav::GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME
}

/// GIMBAL_MANAGER_STATUS.
pub(super) fn manager_status(shared: &Shared, s: &Snapshot) -> MavMessage {
    let g = *shared.gimbal.lock().unwrap_or_else(|e| e.into_inner());
    MavMessage::GIMBAL_MANAGER_STATUS(mav::GIMBAL_MANAGER_STATUS_DATA {
        time_boot_ms: ms(s),
        flags: manager_flags(),
        gimbal_device_id: DEVICE_ID,
        primary_control_sysid: g.primary.0,
        primary_control_compid: g.primary.1,
        secondary_control_sysid: g.secondary.0,
        secondary_control_compid: g.secondary.1,
    })
}

/// GIMBAL_DEVICE_ATTITUDE_STATUS: the fuselage's roll and pitch (earth frame), yaw relative to
/// the vehicle (zero: the fuselage is the vehicle's heading).
pub(super) fn device_attitude_status(s: &Snapshot) -> MavMessage {
    let (roll, pitch, _) = s.estimate.q_fp.euler_angles();
    let q = nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, 0.0);
    let w = s.estimate.rates_fp;
    let at_limit = matches!(s.fuselage, FuselageMode::Follow);
    let _ = at_limit;
    MavMessage::GIMBAL_DEVICE_ATTITUDE_STATUS(mav::GIMBAL_DEVICE_ATTITUDE_STATUS_DATA {
        time_boot_ms: ms(s),
        q: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
        angular_velocity_x: w[0] as f32,
        angular_velocity_y: w[1] as f32,
        angular_velocity_z: w[2] as f32,
        failure_flags: mav::GimbalDeviceErrorFlags::empty(),
        flags: mav::GimbalDeviceFlags::GIMBAL_DEVICE_FLAGS_ROLL_LOCK
            | mav::GimbalDeviceFlags::GIMBAL_DEVICE_FLAGS_PITCH_LOCK
            | mav::GimbalDeviceFlags::GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME,
        target_system: 0,
        target_component: 0,
        delta_yaw: f32::NAN,
        delta_yaw_velocity: f32::NAN,
        gimbal_device_id: DEVICE_ID,
    })
}

/// GIMBAL_MANAGER_SET_ATTITUDE: a quaternion (roll and pitch used; NaN: a rate command, which
/// moves the fuselage by the rate over the next 0.1 s).
pub(super) async fn set_attitude(
    shared: &Shared,
    _header: &MavHeader,
    m: &mav::GIMBAL_MANAGER_SET_ATTITUDE_DATA,
) {
    if m.gimbal_device_id != 0 && m.gimbal_device_id != DEVICE_ID {
        return;
    }
    let (roll0, pitch0) = match shared.snap().fuselage {
        FuselageMode::Hold { roll, pitch } => (roll, pitch),
        _ => (0.0, 0.0),
    };
    let (roll, pitch) = if m.q.iter().all(|c| c.is_finite()) {
        // Finite but not a rotation (zero, scaled): the whole message is ignored.
        let Some(q) = validate::unit_quaternion(m.q) else {
            return;
        };
        let (r, p, _) = q.euler_angles();
        (r, p)
    } else {
        let rate = |v: f32| {
            if v.is_finite() {
                f64::from(v) * 0.1
            } else {
                0.0
            }
        };
        (
            roll0 + rate(m.angular_velocity_x),
            pitch0 + rate(m.angular_velocity_y),
        )
    };
    if roll.is_finite() && pitch.is_finite() {
        let _ = shared
            .requests
            .send(Request::Fuselage(clamp(shared, roll, pitch)));
    }
}
