//! The VectorNav session: the binary output configured, then the IMU (and the FP's
//! magnetometer and barometer) streamed.

use crate::serial::driver::prelude::*;

pub(crate) struct VnOut {
    pub(crate) imu: SyncSender<ImuSample>,
    pub(crate) baro: Latest<BaroSample>,
    pub(crate) mag: Latest<MagSample>,
}

pub(crate) fn mounting(deg: &[f64; 3]) -> Rotation3<f64> {
    Rotation3::from_euler_angles(
        deg[0].to_radians(),
        deg[1].to_radians(),
        deg[2].to_radians(),
    )
}

/// Pressure altitude (ISA troposphere), m.
pub fn pressure_altitude(pa: f64) -> f64 {
    44_330.77 * (1.0 - (pa / 101_325.0).powf(0.190_263))
}

pub(crate) async fn vn_session(
    mut port: SerialStream,
    cfg: &VnSettings,
    out: &VnOut,
    health: &Health,
    clock: Clock,
) -> Result<(), DeviceError> {
    let mut mask = vn::field::TIME_STARTUP
        | vn::field::QUATERNION
        | vn::field::ANGULAR_RATE
        | vn::field::ACCEL;
    if cfg.mag_pressure {
        mask |= vn::field::MAG_PRES;
    }
    let command = vn::binary_output_command(1, cfg.divisor, mask);
    let mut decoder = vn::Decoder::default();
    let mut buf = BytesMut::with_capacity(4096);
    // Configure: the sensor echoes the register write.
    let configured = probe(
        &mut port,
        &mut buf,
        &mut decoder,
        &[command.as_bytes()],
        Duration::from_millis(300),
        |f| matches!(f, vn::Frame::Ascii(a) if a.starts_with("VNWRG,75")),
    )
    .await?;
    if !configured {
        return Err(DeviceError::NoAnswer(format!(
            "the binary-output command ({})",
            command.trim_end()
        )));
    }
    health.set_ready();
    let rot = mounting(&cfg.orientation_deg);
    let mut anchor: Option<(u64, Timestamp)> = None;
    let mut last_dev = 0u64;
    let silence = Silence {
        wait: Duration::from_millis(50),
        limit: Some(Duration::from_secs(1)),
        what: "data",
        count_each: true,
    };
    receive(&mut port, &mut buf, &mut decoder, health, silence, |f| {
        let vn::Frame::Binary(o) = f else {
            return Flow::Go;
        };
        health.frame();
        // Device time for intervals, host time for the offset (re-anchored on a reset).
        let dev = o.time_startup_ns.unwrap_or(0);
        if anchor.is_none() || dev < last_dev {
            anchor = Some((dev, clock.now()));
        }
        last_dev = dev;
        let t = anchor.map_or(clock.now(), |(d0, h0)| {
            Timestamp::from_micros(h0.as_micros() + (dev - d0) / 1000)
        });
        let v = |a: [f32; 3]| rot * Vector3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2]));
        if let (Some(g), Some(a)) = (o.angular_rate, o.accel) {
            let s = ImuSample {
                t,
                gyro_frd: v(g),
                accel_frd: v(a),
                count: 1,
            };
            match out.imu.try_send(s) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => health.drop_sample(),
                Err(TrySendError::Disconnected(_)) => return Flow::Stop,
            }
        }
        if let (Some(m), Some(p), Some(temp)) = (o.mag_gauss, o.pressure_kpa, o.temperature_c) {
            put(&out.mag, MagSample { t, field_frd: v(m) });
            let pa = f64::from(p) * 1000.0;
            put(
                &out.baro,
                BaroSample {
                    t,
                    pressure_pa: pa,
                    altitude_m: pressure_altitude(pa),
                    temperature_c: f64::from(temp),
                },
            );
        }
        Flow::Go
    })
    .await
}
