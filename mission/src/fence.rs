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
