//! The VESC session: duty written, GET_VALUES polled for the battery.

use crate::serial::driver::prelude::*;

/// The VESC command of rotor `i` (through CAN unless it is the local one).
pub(crate) fn vesc_command(cfg: &VescSettings, i: usize, inner: &[u8]) -> Vec<u8> {
    if i == cfg.local {
        vesc::frame(inner)
    } else {
        let mut p = vec![vesc::cmd::FORWARD_CAN, cfg.can_ids[i]];
        p.extend_from_slice(inner);
        vesc::frame(&p)
    }
}

/// Commands of the four rotors: thrust fraction `u` → ERPM = max·√u (thrust goes with the speed
/// squared); stopped (current 0: the motor released) when disarmed.
pub(crate) fn vesc_targets(cfg: &VescSettings, motors: Option<[f64; 4]>) -> Vec<u8> {
    let mut out = Vec::new();
    for i in 0..4 {
        let inner: Vec<u8> = match motors {
            Some(m) if m[i] > 0.0 => {
                let erpm = (cfg.max_erpm * m[i].clamp(0.0, 1.0).sqrt()).round() as i32;
                let mut p = vec![vesc::cmd::SET_RPM];
                p.extend_from_slice(&erpm.to_be_bytes());
                p
            }
            _ => {
                let mut p = vec![vesc::cmd::SET_CURRENT];
                p.extend_from_slice(&0i32.to_be_bytes());
                p
            }
        };
        out.extend(vesc_command(cfg, i, &inner));
    }
    out
}

/// Input voltage and current of a GET_VALUES reply (bldc's layout: FET and motor temperatures,
/// motor and input currents, id, iq, duty, rpm, then the input voltage).
pub fn vesc_values(payload: &[u8]) -> Option<(f64, f64)> {
    if payload.first() != Some(&vesc::cmd::GET_VALUES) || payload.len() < 29 {
        return None;
    }
    let i32_at =
        |i: usize| i32::from_be_bytes([payload[i], payload[i + 1], payload[i + 2], payload[i + 3]]);
    let v_in = f64::from(i16::from_be_bytes([payload[27], payload[28]])) / 10.0;
    let current_in = f64::from(i32_at(9)) / 100.0;
    Some((v_in, current_in))
}

pub(crate) async fn vesc_session(
    mut port: SerialStream,
    cfg: &VescSettings,
    commands: &mut watch::Receiver<Option<[f64; 4]>>,
    battery: &Latest<BatterySample>,
    health: &Health,
    clock: Clock,
) -> Result<(), DeviceError> {
    let mut decoder = vesc::Decoder::default();
    let mut buf = BytesMut::with_capacity(512);
    let answered = probe(
        &mut port,
        &mut buf,
        &mut decoder,
        &[&vesc::frame(&[vesc::cmd::FW_VERSION])],
        Duration::from_millis(200),
        |p| p.first() == Some(&vesc::cmd::FW_VERSION),
    )
    .await?;
    if !answered {
        return Err(DeviceError::NoAnswer("FW_VERSION".into()));
    }
    health.set_ready();
    let mut poll = tokio::time::interval(Duration::from_millis(100));
    let mut misses = 0u32;
    loop {
        tokio::select! {
            changed = commands.changed() => {
                if changed.is_err() {
                    return Ok(());
                }
                let m = *commands.borrow_and_update();
                send(&mut port, &vesc_targets(cfg, m)).await?;
            }
            _ = poll.tick() => {
                send(&mut port, &vesc::frame(&[vesc::cmd::GET_VALUES])).await?;
                let deadline = tokio::time::Instant::now() + Duration::from_millis(50);
                let mut got = false;
                while !got && tokio::time::Instant::now() < deadline {
                    let left = deadline.saturating_duration_since(tokio::time::Instant::now());
                    fill(&mut port, &mut buf, left).await?;
                    while let Some(p) = decoder.decode(&mut buf).map_err(DeviceError::Decode)? {
                        if let Some((v, a)) = vesc_values(&p) {
                            got = true;
                            health.frame();
                            put(battery, BatterySample { t: clock.now(), voltage: v, current: a });
                        }
                    }
                }
                if got {
                    misses = 0;
                } else {
                    health.timeout();
                    misses += 1;
                    if misses >= 10 {
                        return Err(DeviceError::Silent {
                            what: "telemetry",
                            secs: 1.0,
                        });
                    }
                }
                health.corrupt(decoder.crc_errors);
                decoder.crc_errors = 0;
            }
        }
    }
}
