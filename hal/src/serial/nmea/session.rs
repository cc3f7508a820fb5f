//! The NMEA 0183 session: GGA for the fix, RMC for the velocity over ground.

use crate::serial::driver::prelude::*;

/// NMEA 0183: GGA for the fix, RMC for the velocity over ground (no vertical velocity).
pub(crate) async fn nmea_session(
    mut port: SerialStream,
    out: &Latest<GnssSample>,
    health: &Health,
    clock: Clock,
) -> Result<(), DeviceError> {
    let mut decoder = nmea::Decoder::default();
    let mut buf = BytesMut::with_capacity(1024);
    let mut velocity = Vector3::zeros();
    let silence = Silence {
        wait: Duration::from_millis(100),
        limit: Some(Duration::from_secs(3)),
        what: "NMEA sentence",
        count_each: false,
    };
    receive(&mut port, &mut buf, &mut decoder, health, silence, |s| {
        match s {
            nmea::Sentence::Rmc(r) if r.valid => {
                let c = r.course.unwrap_or(0.0).to_radians();
                velocity = Vector3::new(r.speed * c.cos(), r.speed * c.sin(), 0.0);
            }
            nmea::Sentence::Gga(g) => {
                if !health.is_ready() {
                    health.set_ready();
                    health.error("the receiver talks NMEA only: GGA/RMC fallback");
                }
                health.frame();
                let h_acc = if g.hdop.is_finite() {
                    2.0 * g.hdop
                } else {
                    5.0
                };
                put(
                    out,
                    GnssSample {
                        t: clock.now(),
                        position: GeoPoint {
                            lat_deg: g.lat,
                            lon_deg: g.lon,
                            alt_m: g.alt_msl,
                        },
                        velocity_ned: velocity,
                        h_acc,
                        v_acc: 2.0 * h_acc,
                        s_acc: 0.5,
                        fix: match g.quality {
                            0 => FixType::None,
                            4 => FixType::RtkFixed,
                            5 => FixType::RtkFloat,
                            _ => FixType::Fix3d,
                        },
                        satellites: g.satellites,
                    },
                );
            }
            _ => {}
        }
        Flow::Go
    })
    .await
}
