//! The geofence: inclusion and exclusion polygons and circles from the fence list, in the local
//! frame. A position is allowed when it lies inside at least one inclusion zone (if there are
//! any) and outside every exclusion zone.

use nalgebra::Vector2;
use t3_hal::geo::LocalFrame;

use crate::item::{MissionItem, cmd};

type V2 = Vector2<f64>;

#[derive(Debug, Clone, PartialEq)]
enum Zone {
    Polygon(Vec<V2>),
    Circle(V2, f64),
}

/// The fence, ready to test positions.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Fence {
    inclusion: Vec<Zone>,
    exclusion: Vec<Zone>,
}

fn inside(zone: &Zone, p: &V2) -> bool {
    match zone {
        Zone::Circle(c, r) => (p - c).norm() <= *r,
        Zone::Polygon(v) => {
            // Ray casting.
            let mut odd = false;
            let n = v.len();
            for i in 0..n {
                let (a, b) = (v[i], v[(i + n - 1) % n]);
                if (a[1] > p[1]) != (b[1] > p[1])
                    && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
                {
                    odd = !odd;
                }
            }
            odd
        }
    }
}

impl Fence {
    /// The fence of a (validated) fence list, in `frame`'s north/east metres.
    pub fn from_items(items: &[MissionItem], frame: &LocalFrame) -> Self {
        let local = |it: &MissionItem| {
            let n = frame.to_ned(&t3_hal::geo::GeoPoint {
                lat_deg: it.lat(),
                lon_deg: it.lon(),
                alt_m: frame.origin().alt_m,
            });
            V2::new(n[0], n[1])
        };
        let mut f = Fence::default();
        let mut k = 0;
        while k < items.len() {
            let it = &items[k];
            match it.command {
                cmd::FENCE_POLYGON_VERTEX_INCLUSION | cmd::FENCE_POLYGON_VERTEX_EXCLUSION => {
                    let n = (it.params[0] as usize).max(1).min(items.len() - k);
                    let zone = Zone::Polygon(items[k..k + n].iter().map(local).collect());
                    if it.command == cmd::FENCE_POLYGON_VERTEX_INCLUSION {
                        f.inclusion.push(zone);
                    } else {
                        f.exclusion.push(zone);
                    }
                    k += n;
                }
                // Without area (radius 0): neither includes nor excludes anything.
                cmd::FENCE_CIRCLE_INCLUSION | cmd::FENCE_CIRCLE_EXCLUSION
                    if it.params[0] <= 0.0 =>
                {
                    k += 1
                }
                cmd::FENCE_CIRCLE_INCLUSION | cmd::FENCE_CIRCLE_EXCLUSION => {
                    let zone = Zone::Circle(local(it), f64::from(it.params[0]));
                    if it.command == cmd::FENCE_CIRCLE_INCLUSION {
                        f.inclusion.push(zone);
                    } else {
                        f.exclusion.push(zone);
                    }
                    k += 1;
                }
                _ => k += 1,
            }
        }
        f
    }

    /// No zones at all.
    pub fn is_empty(&self) -> bool {
        self.inclusion.is_empty() && self.exclusion.is_empty()
    }

    /// `north`, `east` (m) is allowed.
    pub fn allows(&self, north: f64, east: f64) -> bool {
        let p = V2::new(north, east);
        (self.inclusion.is_empty() || self.inclusion.iter().any(|z| inside(z, &p)))
            && !self.exclusion.iter().any(|z| inside(z, &p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::item::{MissionType, validate};

    fn item(command: u16, p1: f32, north: f64, east: f64, frame: &LocalFrame) -> MissionItem {
        let g = frame.to_geo(&[north, east, 0.0]);
        MissionItem {
            frame: 0, // MAV_FRAME_GLOBAL
            command,
            current: false,
            autocontinue: true,
            params: [p1, 0.0, 0.0, 0.0],
            x: (g.lat_deg * 1e7).round() as i32,
            y: (g.lon_deg * 1e7).round() as i32,
            z: 0.0,
        }
    }

    #[test]
    fn a_circle_of_radius_zero_beside_a_polygon_is_taken_and_changes_nothing() {
        let frame = LocalFrame::new(t3_hal::geo::GeoPoint {
            lat_deg: 47.397742,
            lon_deg: 8.545594,
            alt_m: 488.0,
        });
        let v = cmd::FENCE_POLYGON_VERTEX_INCLUSION;
        let square: Vec<MissionItem> = [(-20.0, -20.0), (20.0, -20.0), (20.0, 20.0), (-20.0, 20.0)]
            .into_iter()
            .map(|(n, e)| item(v, 4.0, n, e, &frame))
            .collect();
        let mut with_circle = square.clone();
        with_circle.push(item(cmd::FENCE_CIRCLE_INCLUSION, 0.0, 0.0, 0.0, &frame));
        assert!(validate(MissionType::Fence, &with_circle).is_ok());
        let (a, b) = (
            Fence::from_items(&square, &frame),
            Fence::from_items(&with_circle, &frame),
        );
        for (n, e) in [(0.0, 0.0), (15.0, -15.0), (25.0, 0.0), (0.0, -30.0)] {
            assert_eq!(a.allows(n, e), b.allows(n, e), "at {n}, {e}");
        }
        assert!(b.allows(0.0, 0.0) && !b.allows(25.0, 0.0));
        // Negative, NaN or infinite radii are refused.
        for r in [-1.0, f32::NAN, f32::INFINITY] {
            let mut bad = square.clone();
            bad.push(item(cmd::FENCE_CIRCLE_INCLUSION, r, 0.0, 0.0, &frame));
            assert!(validate(MissionType::Fence, &bad).is_err(), "radius {r}");
        }
    }
}
