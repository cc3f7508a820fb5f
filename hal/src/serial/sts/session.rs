//! The Feetech STS session: the servos pinged, then positions written and read back.

use crate::serial::driver::prelude::*;

pub(crate) async fn sts_exchange(
    port: &mut SerialStream,
    buf: &mut BytesMut,
    decoder: &mut sts::Decoder,
    packet: &[u8],
    id: u8,
    wait: Duration,
) -> Result<Option<sts::Packet>, DeviceError> {
    send(port, packet).await?;
    let deadline = tokio::time::Instant::now() + wait;
    loop {
        while let Some(p) = decoder.decode(buf).map_err(DeviceError::Decode)? {
            // A status from that servo, not the echo of our own instruction on the bus.
            let echo = packet.get(4) == Some(&p.code) && packet.len() == 6 + p.params.len();
            if p.id == id && !echo {
                return Ok(Some(p));
            }
        }
        let left = deadline.saturating_duration_since(tokio::time::Instant::now());
        if left.is_zero() || !fill(port, buf, left).await? {
            return Ok(None);
        }
    }
}

pub(crate) async fn sts_session(
    mut port: SerialStream,
    cfg: &DxlSettings,
    commands: &mut watch::Receiver<ServoOutput>,
    feedback: &Latest<ServoFeedback>,
    health: &Health,
    clock: Clock,
) -> Result<(), DeviceError> {
    let mut buf = BytesMut::with_capacity(512);
    let mut decoder = sts::Decoder::default();
    let wait = Duration::from_millis(cfg.reply_timeout_ms.max(1));
    let ids = cfg.ids;
    for id in ids {
        let mut answered = false;
        for _ in 0..3 {
            if sts_exchange(
                &mut port,
                &mut buf,
                &mut decoder,
                &sts::ping(id),
                id,
                wait * 4,
            )
            .await?
            .is_some()
            {
                answered = true;
                break;
            }
        }
        if !answered {
            return Err(DeviceError::NoAnswer(format!("ping (servo id {id})")));
        }
        sts_exchange(
            &mut port,
            &mut buf,
            &mut decoder,
            &sts::write(id, sts::addr::TORQUE_ENABLE, &[1]),
            id,
            wait * 4,
        )
        .await?;
    }
    health.set_ready();
    let mut torque = true;
    let mut misses = 0u32;
    loop {
        if commands.changed().await.is_err() {
            return Ok(());
        }
        let cmd = *commands.borrow_and_update();
        match cmd {
            ServoOutput::Off => {
                if torque {
                    for id in ids {
                        sts_exchange(
                            &mut port,
                            &mut buf,
                            &mut decoder,
                            &sts::write(id, sts::addr::TORQUE_ENABLE, &[0]),
                            id,
                            wait,
                        )
                        .await?;
                    }
                    torque = false;
                }
            }
            // Positions only: torque commands do not reach an STS (the daemon runs the flight
            // core in position mode for these servos).
            ServoOutput::Torque(_) => {}
            ServoOutput::Angle(a) => {
                if !torque {
                    for id in ids {
                        sts_exchange(
                            &mut port,
                            &mut buf,
                            &mut decoder,
                            &sts::write(id, sts::addr::TORQUE_ENABLE, &[1]),
                            id,
                            wait,
                        )
                        .await?;
                    }
                    torque = true;
                }
                // SyncWritePosEx: acceleration, position, time, speed (0: the fastest).
                let block = |x: f64| {
                    let w = sts::word(sts::angle_to_steps(x));
                    [0, w[0], w[1], 0, 0, 0, 0]
                };
                let (b0, b1) = (block(a[0]), block(a[1]));
                send(
                    &mut port,
                    &sts::sync_write(sts::addr::ACC, &[(ids[0], &b0), (ids[1], &b1)]),
                )
                .await?;
            }
        }
        let mut angles = [f64::NAN; 2];
        for (k, id) in ids.into_iter().enumerate() {
            let r = sts_exchange(
                &mut port,
                &mut buf,
                &mut decoder,
                &sts::read(id, sts::addr::PRESENT_POSITION, 2),
                id,
                wait,
            )
            .await?;
            match r {
                Some(p) if p.code == 0 && p.params.len() == 2 => {
                    health.frame();
                    let steps = sts::from_word([p.params[0], p.params[1]]);
                    angles[k] = sts::steps_to_angle(steps);
                }
                _ => health.timeout(),
            }
        }
        if angles.iter().all(|a| a.is_finite()) {
            misses = 0;
            put(
                feedback,
                ServoFeedback {
                    t: clock.now(),
                    shaft_angle: angles,
                },
            );
        } else {
            misses += 1;
            if misses >= 100 {
                return Err("no present position for 100 commands".into());
            }
        }
        health.corrupt(decoder.checksum_errors);
        decoder.checksum_errors = 0;
    }
}
