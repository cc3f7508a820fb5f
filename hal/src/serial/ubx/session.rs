//! The u-blox session: NAV-PVT configured and streamed (the NMEA fallback when UBX is not
//! answered), and the baud-rate switch.

use crate::serial::driver::prelude::*;
use crate::serial::nmea::session::nmea_session;

pub(crate) fn gnss_sample(p: &ubx::NavPvt, t: Timestamp) -> GnssSample {
    let fix = match (p.fix_ok(), p.fix_type, p.flags >> 6) {
        (false, _, _) => FixType::None,
        (true, _, 2) => FixType::RtkFixed,
        (true, _, 1) => FixType::RtkFloat,
        (true, 2, _) => FixType::Fix2d,
        (true, _, _) => FixType::Fix3d,
    };
    let mm = |x: i32| f64::from(x) * 1e-3;
    GnssSample {
        t,
        position: GeoPoint {
            lat_deg: f64::from(p.lat) * 1e-7,
            lon_deg: f64::from(p.lon) * 1e-7,
            alt_m: mm(p.hmsl_mm),
        },
        velocity_ned: Vector3::new(
            mm(p.vel_ned_mm_s[0]),
            mm(p.vel_ned_mm_s[1]),
            mm(p.vel_ned_mm_s[2]),
        ),
        h_acc: f64::from(p.h_acc_mm) * 1e-3,
        v_acc: f64::from(p.v_acc_mm) * 1e-3,
        s_acc: f64::from(p.s_acc_mm_s) * 1e-3,
        fix,
        satellites: p.num_sv,
    }
}

pub(crate) async fn ubx_session(
    mut port: SerialStream,
    cfg: &UbxSettings,
    out: &Latest<GnssSample>,
    health: &Health,
    clock: Clock,
) -> Result<(), DeviceError> {
    let period = (1000.0 / cfg.rate_hz).round().clamp(40.0, 10_000.0) as u16;
    let mut decoder = ubx::Decoder::default();
    let mut buf = BytesMut::with_capacity(2048);
    let acked = probe(
        &mut port,
        &mut buf,
        &mut decoder,
        &[&ubx::cfg_msg(ubx::NAV_PVT, 1), &ubx::cfg_rate(period)],
        Duration::from_millis(300),
        |f| (f.class, f.id) == ubx::ACK_ACK && f.payload.first() == Some(&ubx::CFG_MSG.0),
    )
    .await?;
    if !acked {
        // A receiver that does not answer UBX may still talk NMEA: the fallback.
        return nmea_session(port, out, health, clock).await.map_err(|e| {
            DeviceError::NoAnswer(format!("CFG-MSG NAV-PVT, and no NMEA either ({e})"))
        });
    }
    health.set_ready();
    let silence = Silence {
        wait: Duration::from_millis(100),
        limit: Some(Duration::from_secs(3)),
        what: "data",
        count_each: false,
    };
    receive(&mut port, &mut buf, &mut decoder, health, silence, |f| {
        if (f.class, f.id) == ubx::NAV_PVT
            && let Some(p) = ubx::NavPvt::parse(&f.payload)
        {
            health.frame();
            put(out, gnss_sample(&p, clock.now()));
        }
        Flow::Go
    })
    .await
}

/// Sets a u-blox receiver found at `initial` baud to `baud` (CFG-PRT), then lets it switch.
pub(crate) async fn ubx_set_baud(path: &str, initial: u32, baud: u32) -> Result<(), DeviceError> {
    let mut port = open_port(path, initial).await?;
    send(&mut port, &ubx::cfg_prt_uart(baud)).await?;
    tokio::time::sleep(Duration::from_millis(100)).await;
    Ok(())
}
