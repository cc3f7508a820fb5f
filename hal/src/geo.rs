//! Geodetic positions and the local tangent plane (azimuthal equidistant projection about a
//! reference point, as PX4's `map_projection`), accurate to centimetres within kilometres.

/// Mean Earth radius used by the projection, m.
pub const EARTH_RADIUS: f64 = 6_371_000.0;

/// A WGS-84 position: latitude and longitude in degrees, altitude above mean sea level in m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoPoint {
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Altitude above mean sea level, m.
    pub alt_m: f64,
}

/// A local tangent plane about a reference point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame {
    origin: GeoPoint,
    sin_lat: f64,
    cos_lat: f64,
}

impl LocalFrame {
    /// The plane tangent at `origin`.
    pub fn new(origin: GeoPoint) -> Self {
        let (sin_lat, cos_lat) = origin.lat_deg.to_radians().sin_cos();
        Self {
            origin,
            sin_lat,
            cos_lat,
        }
    }

    /// The reference point.
    pub fn origin(&self) -> GeoPoint {
        self.origin
    }

    /// NED metres of a geodetic point.
    pub fn to_ned(&self, p: &GeoPoint) -> [f64; 3] {
        let lat = p.lat_deg.to_radians();
        let dlon = (p.lon_deg - self.origin.lon_deg).to_radians();
        let (sl, cl) = lat.sin_cos();
        let cd = dlon.cos();
        let arg = (self.sin_lat * sl + self.cos_lat * cl * cd).clamp(-1.0, 1.0);
        let c = arg.acos();
        let k = if c.abs() < 1e-12 { 1.0 } else { c / c.sin() };
        let n = k * (self.cos_lat * sl - self.sin_lat * cl * cd) * EARTH_RADIUS;
        let e = k * cl * dlon.sin() * EARTH_RADIUS;
        [n, e, self.origin.alt_m - p.alt_m]
    }

    /// The geodetic point of NED metres.
    pub fn to_geo(&self, ned: &[f64; 3]) -> GeoPoint {
        let x = ned[0] / EARTH_RADIUS;
        let y = ned[1] / EARTH_RADIUS;
        let c = (x * x + y * y).sqrt();
        let (lat, lon) = if c < 1e-15 {
            (
                self.origin.lat_deg.to_radians(),
                self.origin.lon_deg.to_radians(),
            )
        } else {
            let (sc, cc) = c.sin_cos();
            let lat = (cc * self.sin_lat + x * sc * self.cos_lat / c).asin();
            let lon = self.origin.lon_deg.to_radians()
                + (y * sc).atan2(c * self.cos_lat * cc - x * self.sin_lat * sc);
            (lat, lon)
        };
        GeoPoint {
            lat_deg: lat.to_degrees(),
            lon_deg: lon.to_degrees(),
            alt_m: self.origin.alt_m - ned[2],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_scale() {
        let f = LocalFrame::new(GeoPoint {
            lat_deg: 47.397742,
            lon_deg: 8.545594,
            alt_m: 488.0,
        });
        for ned in [
            [0.0, 0.0, 0.0],
            [100.0, -250.0, -30.0],
            [-3000.0, 4000.0, 12.0],
        ] {
            let back = f.to_ned(&f.to_geo(&ned));
            for i in 0..3 {
                assert!((back[i] - ned[i]).abs() < 1e-6, "{ned:?} → {back:?}");
            }
        }
        // One arc-minute of latitude is one nautical mile on a sphere of this radius.
        let p = GeoPoint {
            lat_deg: 47.397742 + 1.0 / 60.0,
            lon_deg: 8.545594,
            alt_m: 488.0,
        };
        let n = f.to_ned(&p)[0];
        assert!((n - EARTH_RADIUS * (1.0f64 / 60.0).to_radians()).abs() < 1e-6);
    }
}
