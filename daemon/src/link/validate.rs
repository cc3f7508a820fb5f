//! What an inbound number must be before it may move the vehicle: each check takes a whole
//! field group and says yes or no, so a message is used whole or not at all (PX4's
//! `mavlink_receiver` likewise ignores a setpoint it cannot use).

/// How far the norm of a received quaternion may be from 1 before it is refused rather than
/// normalised: a float quaternion from any client is within 1e-6; a zero or a scaled one is
/// garbage, not an attitude.
pub const QUATERNION_NORM_TOLERANCE: f64 = 0.01;

/// The largest altitude (above or below the local origin, m) a target may ask for: a target
/// 10 km up is a typo or an attack, never a flight of this vehicle.
pub use t3_mission::item::ALTITUDE_LIMIT_M;

/// A quaternion `[w, x, y, z]` as a rotation, if it is one: finite, with a norm within
/// [`QUATERNION_NORM_TOLERANCE`] of 1 (then normalised).
pub fn unit_quaternion(q: [f32; 4]) -> Option<nalgebra::UnitQuaternion<f64>> {
    let q = nalgebra::Quaternion::new(
        f64::from(q[0]),
        f64::from(q[1]),
        f64::from(q[2]),
        f64::from(q[3]),
    );
    let n = q.norm();
    (n.is_finite() && (n - 1.0).abs() <= QUATERNION_NORM_TOLERANCE)
        .then(|| nalgebra::UnitQuaternion::from_quaternion(q))
}

/// What a latitude/longitude pair of a command means.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LatLon {
    /// Neither given (NaN, as the command protocol says): keep the present position.
    Keep,
    /// A position on the Earth, degrees.
    At(f64, f64),
}

/// A latitude/longitude pair as a command carries it: both NaN is "keep"; both finite and in
/// range (±90°, ±180°) is a position; anything else (one of them only, ±∞, out of range) is
/// refused.
pub fn lat_lon(lat: f64, lon: f64) -> Option<LatLon> {
    if lat.is_nan() && lon.is_nan() {
        return Some(LatLon::Keep);
    }
    t3_mission::item::on_earth(lat, lon).then_some(LatLon::At(lat, lon))
}

/// An altitude as a command carries it: NaN is "keep"; otherwise finite and within
/// [`ALTITUDE_LIMIT_M`] of `reference` (the local origin's altitude, in the same datum).
pub fn altitude(alt: f64, reference: f64) -> bool {
    alt.is_nan() || (alt.is_finite() && (alt - reference).abs() <= ALTITUDE_LIMIT_M)
}

/// The largest speed a setpoint may ask for, m/s (far above what the vehicle flies; a larger one
/// is a wrong unit or an attack).
pub const SPEED_LIMIT_M_S: f64 = 50.0;

/// The largest acceleration a setpoint may ask for, m/s² (5 g).
pub const ACCEL_LIMIT_M_S2: f64 = 50.0;

/// The largest heading rate a setpoint may ask for, rad/s (about two turns a second).
pub const YAW_RATE_LIMIT: f64 = 12.0;

/// Whether the parts of an offboard setpoint are usable as a whole: every given one finite and
/// plausible — a position within [`ALTITUDE_LIMIT_M`] of the origin on every axis, a velocity
/// below [`SPEED_LIMIT_M_S`], an acceleration below [`ACCEL_LIMIT_M_S2`], a heading rate below
/// [`YAW_RATE_LIMIT`]. One part out of range refuses the whole setpoint.
pub fn offboard_plausible(sp: &crate::commander::OffboardSetpoint) -> bool {
    let within = |v: &nalgebra::Vector3<f64>, limit: f64| {
        v.iter().all(|c| c.is_finite()) && v.norm() <= limit
    };
    sp.position.is_none_or(|p| {
        p.iter()
            .all(|c| c.is_finite() && c.abs() <= ALTITUDE_LIMIT_M)
    }) && sp.velocity.is_none_or(|v| within(&v, SPEED_LIMIT_M_S))
        && sp.acceleration.is_none_or(|a| within(&a, ACCEL_LIMIT_M_S2))
        && sp.yaw.is_none_or(f64::is_finite)
        && sp
            .yaw_rate
            .is_none_or(|r| r.is_finite() && r.abs() <= YAW_RATE_LIMIT)
}

/// A heading as a command carries it, rad: finite, wrapped into (−π, π]; `None` otherwise.
pub fn heading(yaw: f64) -> Option<f64> {
    yaw.is_finite().then(|| {
        let w = yaw.rem_euclid(std::f64::consts::TAU);
        if w > std::f64::consts::PI {
            w - std::f64::consts::TAU
        } else {
            w
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternions_far_from_unit_norm_are_refused() {
        assert!(unit_quaternion([0.0; 4]).is_none());
        assert!(unit_quaternion([2.0, 0.0, 0.0, 0.0]).is_none());
        assert!(unit_quaternion([0.5, 0.0, 0.0, 0.0]).is_none());
        assert!(unit_quaternion([f32::NAN, 0.0, 0.0, 0.0]).is_none());
        assert!(unit_quaternion([f32::INFINITY, 0.0, 0.0, 0.0]).is_none());
        assert!(unit_quaternion([f32::MAX, f32::MAX, 0.0, 0.0]).is_none());
        let h = std::f32::consts::FRAC_1_SQRT_2;
        let q = unit_quaternion([h, 0.0, h, 0.0]).expect("a unit quaternion");
        assert!((q.euler_angles().1 - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        // A client's float rounding is accepted (and normalised).
        assert!(unit_quaternion([1.000_01, 0.0, 0.0, 0.0]).is_some());
    }

    #[test]
    fn positions_are_both_given_in_range_or_both_kept() {
        assert_eq!(lat_lon(f64::NAN, f64::NAN), Some(LatLon::Keep));
        assert_eq!(lat_lon(47.0, 8.0), Some(LatLon::At(47.0, 8.0)));
        assert_eq!(lat_lon(-90.0, 180.0), Some(LatLon::At(-90.0, 180.0)));
        for (lat, lon) in [
            (91.0, 8.0),
            (-90.5, 8.0),
            (47.0, 180.5),
            (47.0, -200.0),
            (f64::NAN, 8.0),
            (47.0, f64::NAN),
            (f64::INFINITY, 8.0),
            (47.0, f64::NEG_INFINITY),
            (1e30, 1e30),
        ] {
            assert_eq!(lat_lon(lat, lon), None, "{lat} {lon}");
        }
    }

    #[test]
    fn offboard_setpoints_are_plausible_as_a_whole() {
        use crate::commander::OffboardSetpoint;
        type V = nalgebra::Vector3<f64>;
        let ok = OffboardSetpoint {
            position: Some(V::new(10.0, -20.0, -5.0)),
            velocity: Some(V::new(5.0, 0.0, 0.0)),
            yaw_rate: Some(1.0),
            ..OffboardSetpoint::default()
        };
        assert!(offboard_plausible(&ok));
        for bad in [
            OffboardSetpoint {
                position: Some(V::new(1e30, 0.0, 0.0)),
                ..ok
            },
            OffboardSetpoint {
                velocity: Some(V::new(0.0, 1e9, 0.0)),
                ..ok
            },
            OffboardSetpoint {
                acceleration: Some(V::new(0.0, 0.0, 1e6)),
                ..ok
            },
            OffboardSetpoint {
                yaw_rate: Some(1e4),
                ..ok
            },
            OffboardSetpoint {
                yaw: Some(f64::INFINITY),
                ..ok
            },
        ] {
            assert!(!offboard_plausible(&bad), "{bad:?}");
        }
    }

    #[test]
    fn headings_wrap() {
        assert!((heading(1e6).unwrap()).abs() <= std::f64::consts::PI);
        assert!(
            (heading(-3.0 * std::f64::consts::PI).unwrap() - std::f64::consts::PI).abs() < 1e-9
        );
        assert_eq!(heading(f64::NAN), None);
    }

    #[test]
    fn altitudes_are_finite_and_plausible() {
        assert!(altitude(f64::NAN, 488.0));
        assert!(altitude(500.0, 488.0));
        assert!(altitude(-100.0, 0.0));
        assert!(!altitude(1e30, 488.0));
        assert!(!altitude(-1e30, 488.0));
        assert!(!altitude(f64::INFINITY, 488.0));
        assert!(!altitude(20_000.0, 488.0));
    }
}
