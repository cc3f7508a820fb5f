//! Offboard setpoints (SET_POSITION_TARGET_LOCAL_NED and _GLOBAL_INT, SET_ATTITUDE_TARGET), stick
//! input (MANUAL_CONTROL) and Follow Me's target (FOLLOW_TARGET), handed to the commander
//! without waiting: they stream, and the next one replaces a lost one.

// The BODY_NED and _INT frame names are superseded but still sent (MAVSDK, QGroundControl).
#![allow(deprecated)]

use crate::commander::{ManualInput, OffboardSetpoint};

use super::*;

const P_IGNORE: u16 = 0b111;
const V_IGNORE: u16 = 0b111 << 3;
const A_IGNORE: u16 = 0b111 << 6;
const FORCE: u16 = 1 << 9;
const YAW_IGNORE: u16 = 1 << 10;
const YAW_RATE_IGNORE: u16 = 1 << 11;

fn v3(x: f32, y: f32, z: f32) -> Option<V3> {
    let v = V3::new(f64::from(x), f64::from(y), f64::from(z));
    v.iter().all(|c| c.is_finite()).then_some(v)
}

/// The parts of a position target its type mask asks for (each axis group all or nothing).
fn parts(mask: u16, vel: [f32; 3], acc: [f32; 3], yaw: f32, yaw_rate: f32) -> OffboardSetpoint {
    OffboardSetpoint {
        position: None,
        velocity: (mask & V_IGNORE == 0)
            .then(|| v3(vel[0], vel[1], vel[2]))
            .flatten(),
        acceleration: (mask & A_IGNORE == 0 && mask & FORCE == 0)
            .then(|| v3(acc[0], acc[1], acc[2]))
            .flatten(),
        yaw: (mask & YAW_IGNORE == 0 && yaw.is_finite()).then_some(f64::from(yaw)),
        yaw_rate: (mask & YAW_RATE_IGNORE == 0 && yaw_rate.is_finite())
            .then_some(f64::from(yaw_rate)),
        attitude: None,
    }
}

fn offer(shared: &Shared, sp: OffboardSetpoint) {
    // Used whole or not at all: one absurd part (1e30 m, 1e9 m/s) refuses the setpoint.
    if !validate::offboard_plausible(&sp) {
        return;
    }
    let useful = sp.position.is_some()
        || sp.velocity.is_some()
        || sp.acceleration.is_some()
        || sp.attitude.is_some();
    if useful {
        let now = tokio::time::Instant::now();
        let mut stream = shared
            .offboard_stream
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        let began = match *stream {
            Some((last, began)) if now - last < super::telemetry::SETPOINT_STREAM_GAP => began,
            _ => now,
        };
        *stream = Some((now, began));
        drop(stream);
        // A full queue drops this one; the next arrives within 50 ms.
        let _ = shared.requests.send(Request::Offboard(sp));
    }
}

/// The setpoint and stick messages.
pub(super) async fn handle(shared: &Shared, msg: MavMessage) {
    let s = shared.snap();
    let e = &s.estimate;
    let (_, _, heading) = e.q_fp.euler_angles();
    let body = nalgebra::Rotation3::from_euler_angles(0.0, 0.0, heading);
    match msg {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)
            if shared.targets_us(m.target_system, m.target_component) =>
        {
            use mav::MavFrame as F;
            let mask = m.type_mask.bits();
            let mut sp = parts(
                mask,
                [m.vx, m.vy, m.vz],
                [m.afx, m.afy, m.afz],
                m.yaw,
                m.yaw_rate,
            );
            let pos = (mask & P_IGNORE == 0).then(|| v3(m.x, m.y, m.z)).flatten();
            match m.coordinate_frame {
                F::MAV_FRAME_LOCAL_NED => sp.position = pos,
                F::MAV_FRAME_LOCAL_OFFSET_NED => sp.position = pos.map(|p| e.position + p),
                F::MAV_FRAME_BODY_NED | F::MAV_FRAME_BODY_FRD => {
                    sp.velocity = sp.velocity.map(|v| body * v);
                    sp.acceleration = sp.acceleration.map(|a| body * a);
                    sp.position = pos;
                }
                F::MAV_FRAME_BODY_OFFSET_NED => {
                    sp.velocity = sp.velocity.map(|v| body * v);
                    sp.acceleration = sp.acceleration.map(|a| body * a);
                    sp.position = pos.map(|p| e.position + body * p);
                }
                _ => return,
            }
            offer(shared, sp);
        }
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(m)
            if shared.targets_us(m.target_system, m.target_component) =>
        {
            use mav::MavFrame as F;
            let mask = m.type_mask.bits();
            let mut sp = parts(
                mask,
                [m.vx, m.vy, m.vz],
                [m.afx, m.afy, m.afz],
                m.yaw,
                m.yaw_rate,
            );
            if mask & P_IGNORE == 0 {
                let frame = match m.coordinate_frame {
                    F::MAV_FRAME_GLOBAL_INT | F::MAV_FRAME_GLOBAL => F::MAV_FRAME_GLOBAL,
                    F::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
                    | F::MAV_FRAME_GLOBAL_RELATIVE_ALT
                    | F::MAV_FRAME_GLOBAL_TERRAIN_ALT_INT
                    | F::MAV_FRAME_GLOBAL_TERRAIN_ALT => F::MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    _ => return,
                };
                // The whole position or nothing: in range, finite, a plausible altitude.
                let p = command::local_target(
                    &s,
                    f64::from(m.lat_int) * 1e-7,
                    f64::from(m.lon_int) * 1e-7,
                    f64::from(m.alt),
                    frame,
                );
                sp.position = p.filter(|p| p.iter().all(|c| c.is_finite()));
                if sp.position.is_none() {
                    return;
                }
            }
            offer(shared, sp);
        }
        MavMessage::SET_ATTITUDE_TARGET(m)
            if shared.targets_us(m.target_system, m.target_component) =>
        {
            let mask = m.type_mask.bits();
            // ATTITUDE_IGNORE: body rates only, which this vehicle does not take offboard. A
            // quaternion that is not a rotation (zero, scaled, NaN) makes the whole target unusable.
            let Some(q) = validate::unit_quaternion(m.q).filter(|_| mask & 128 == 0) else {
                return;
            };
            let thrust = if mask & 32 != 0 {
                -m.thrust_body[2]
            } else if mask & 64 == 0 {
                m.thrust
            } else {
                return;
            };
            if !thrust.is_finite() {
                return;
            }
            offer(
                shared,
                OffboardSetpoint {
                    attitude: Some((q, f64::from(thrust).clamp(0.0, 1.0))),
                    ..OffboardSetpoint::default()
                },
            );
        }
        // Follow Me's target (MAVSDK's FollowMe: its phone's position about once a second). The
        // position must be a place (est_capabilities bit 0, in range); the altitude (AMSL) and
        // the velocity (bit 1, finite) only when given. Kept by the commander whatever the
        // mode.
        MavMessage::FOLLOW_TARGET(m) if m.est_capabilities & 1 != 0 => {
            // A non-finite altitude is no altitude (NaN stays NaN in `local_target`).
            let alt = Some(f64::from(m.alt))
                .filter(|a| a.is_finite())
                .unwrap_or(f64::NAN);
            let Some(p) = command::local_target(
                &s,
                f64::from(m.lat) * 1e-7,
                f64::from(m.lon) * 1e-7,
                alt,
                mav::MavFrame::MAV_FRAME_GLOBAL,
            )
            .filter(|p| p[0].is_finite() && p[1].is_finite()) else {
                return;
            };
            let velocity = (m.est_capabilities & 2 != 0)
                .then(|| v3(m.vel[0], m.vel[1], m.vel[2]))
                .flatten()
                .filter(|v| v.norm() <= validate::SPEED_LIMIT_M_S);
            let fix = crate::commander::TargetFix {
                position: p,
                velocity,
            };
            let _ = shared.requests.send(Request::FollowTarget(fix));
        }
        MavMessage::MANUAL_CONTROL(m) if m.target == shared.system_id => {
            // INT16_MAX marks an axis as not given.
            let axis = |v: i16, centre: f64| {
                if v == i16::MAX {
                    centre
                } else {
                    (f64::from(v) / 1000.0).clamp(-1.0, 1.0)
                }
            };
            let input = ManualInput {
                x: axis(m.x, 0.0),
                y: axis(m.y, 0.0),
                z: axis(m.z, 0.5).clamp(0.0, 1.0),
                r: axis(m.r, 0.0),
            };
            let _ = shared.requests.send(Request::Manual(input));
        }
        _ => {}
    }
}
