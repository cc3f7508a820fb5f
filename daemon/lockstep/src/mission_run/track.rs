//! The planned track (the mission's positions in the local frame, through take-off and landing)
//! and the geometry the track error is measured with.

use super::*;

pub(super) fn tilt_deg(r: &t3_sim::math::Mat3) -> f64 {
    r.column(2)[2].clamp(-1.0, 1.0).acos().to_degrees()
}

/// Distance from `p` to the segment `a`–`b`.
pub(super) fn to_segment(p: &V3, a: &V3, b: &V3) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    if l2 < 1e-12 {
        return (p - a).norm();
    }
    let t = ((p - a).dot(&ab) / l2).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

/// The planned track: home, then every item with a position (take-off climbs above home; RTL
/// climbs, flies home and lands), in the frame about `home`.
pub(super) fn planned_track(
    items: &[MissionItem],
    home: &GeoPoint,
    return_alt: f64,
    rally: &[MissionItem],
) -> Vec<V3> {
    let f = LocalFrame::new(*home);
    let rally: Vec<V3> = rally
        .iter()
        .map(|r| {
            let n = f.to_ned(&GeoPoint {
                lat_deg: r.lat(),
                lon_deg: r.lon(),
                alt_m: home.alt_m,
            });
            V3::new(n[0], n[1], 0.0)
        })
        .collect();
    let mut pts = vec![V3::zeros()];
    for it in items {
        let last = *pts.last().unwrap_or(&V3::zeros());
        let alt = |z: f32| {
            if frame::is_relative(it.frame) {
                home.alt_m + f64::from(z)
            } else {
                f64::from(z)
            }
        };
        let at = |it: &MissionItem| {
            let n = f.to_ned(&GeoPoint {
                lat_deg: it.lat(),
                lon_deg: it.lon(),
                alt_m: alt(it.z),
            });
            V3::new(n[0], n[1], n[2])
        };
        match it.command {
            cmd::NAV_TAKEOFF => {
                let up = home.alt_m - alt(it.z);
                pts.push(V3::new(last[0], last[1], up.min(-0.5)));
            }
            cmd::NAV_WAYPOINT | cmd::NAV_LOITER_TIME | cmd::NAV_LOITER_UNLIM
                if frame::is_global(it.frame) =>
            {
                pts.push(at(it));
            }
            cmd::NAV_LAND => {
                let p = if it.x == 0 && it.y == 0 { last } else { at(it) };
                pts.push(V3::new(p[0], p[1], last[2]));
                pts.push(V3::new(p[0], p[1], 0.0));
            }
            cmd::NAV_RETURN_TO_LAUNCH => {
                // To the nearest of home and the rally points.
                let to = std::iter::once(V3::zeros())
                    .chain(rally.iter().copied())
                    .min_by(|a, b| {
                        (a.xy() - last.xy())
                            .norm()
                            .total_cmp(&(b.xy() - last.xy()).norm())
                    })
                    .unwrap_or_else(V3::zeros);
                let z = last[2].min(-return_alt);
                pts.push(V3::new(last[0], last[1], z));
                pts.push(V3::new(to[0], to[1], z));
                pts.push(to);
            }
            _ => {}
        }
    }
    pts
}
