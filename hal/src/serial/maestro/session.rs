//! The Maestro session: the ESC pulses written, the board polled for errors.

use crate::serial::driver::prelude::*;

pub(crate) fn maestro_targets(cfg: &MaestroSettings, motors: Option<[f64; 4]>) -> Vec<u8> {
    let us: [f64; 4] = match motors {
        None => [cfg.disarmed_us; 4],
        Some(m) => m.map(|u| cfg.min_us + u.clamp(0.0, 1.0) * (cfg.max_us - cfg.min_us)),
    };
    let c = cfg.channels;
    if c.windows(2).all(|w| w[1] == w[0] + 1) {
        maestro::set_multiple_targets(c[0], &us)
    } else {
        c.iter()
            .zip(us)
            .flat_map(|(&ch, u)| maestro::set_target(ch, u))
            .collect()
    }
}

pub(crate) async fn maestro_query(
    port: &mut SerialStream,
    q: &[u8],
) -> Result<Option<u16>, DeviceError> {
    send(port, q).await?;
    let mut b = [0u8; 2];
    match tokio::time::timeout(Duration::from_millis(100), port.read_exact(&mut b)).await {
        Err(_) => Ok(None),
        Ok(Err(e)) => Err(DeviceError::Read(e)),
        Ok(Ok(_)) => Ok(Some(maestro::reply_u16(b))),
    }
}

pub(crate) async fn maestro_session(
    mut port: SerialStream,
    cfg: &MaestroSettings,
    commands: &mut watch::Receiver<Option<[f64; 4]>>,
    battery: &Latest<BatterySample>,
    health: &Health,
    clock: Clock,
) -> Result<(), DeviceError> {
    if maestro_query(&mut port, &maestro::get_errors())
        .await?
        .is_none()
    {
        return Err(DeviceError::NoAnswer("Get Errors".into()));
    }
    health.set_ready();
    let mut poll = tokio::time::interval(Duration::from_millis(50));
    let mut misses = 0u32;
    let mut commanded = false;
    loop {
        tokio::select! {
            changed = commands.changed() => {
                if changed.is_err() {
                    return Ok(());
                }
                let m = *commands.borrow_and_update();
                send(&mut port, &maestro_targets(cfg, m)).await?;
                commanded = true;
            }
            _ = poll.tick() => {
                // Any valid command restarts the Maestro's serial timeout, a query too: poll
                // only while the flight core commands, so that the timeout — the ESCs'
                // hardware failsafe — fires when it stops, even with this task alive.
                if !std::mem::take(&mut commanded) {
                    continue;
                }
                match maestro_query(&mut port, &maestro::get_errors()).await? {
                    None => {
                        health.timeout();
                        misses += 1;
                        if misses >= 20 {
                            return Err(DeviceError::Silent {
                                what: "answer to Get Errors",
                                secs: 1.0,
                            });
                        }
                        continue;
                    }
                    Some(e) => {
                        misses = 0;
                        health.frame();
                        if e != 0 {
                            health.error(format!("Maestro errors 0x{e:04X}"));
                        }
                    }
                }
                if let Some(ch) = cfg.battery_channel
                    && let Some(v) = maestro_query(&mut port, &maestro::get_position(ch)).await?
                {
                    put(battery, BatterySample {
                        t: clock.now(),
                        voltage: f64::from(v) * cfg.battery_volts_per_count,
                        current: f64::NAN,
                    });
                }
            }
        }
    }
}
