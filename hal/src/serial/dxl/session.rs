//! The DYNAMIXEL session: the servos pinged, their mode set, then goal current or position
//! written and the present position read back, every command.

use crate::serial::driver::prelude::*;

pub(crate) struct DxlBus<'a> {
    port: SerialStream,
    buf: BytesMut,
    decoder: dxl::Decoder,
    health: &'a Health,
    reply: Duration,
}

impl DxlBus<'_> {
    /// Sends a packet and, unless it was broadcast, waits for `replies` status packets.
    pub(crate) async fn exchange(
        &mut self,
        packet: &[u8],
        replies: usize,
    ) -> Result<Vec<dxl::Packet>, DeviceError> {
        send(&mut self.port, packet).await?;
        let mut got = Vec::with_capacity(replies);
        let deadline = tokio::time::Instant::now() + self.reply;
        while got.len() < replies {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            if left.is_zero() {
                self.health.timeout();
                break;
            }
            fill(&mut self.port, &mut self.buf, left).await?;
            while let Some(p) = self
                .decoder
                .decode(&mut self.buf)
                .map_err(DeviceError::Decode)?
            {
                // Our own instruction echoes on a half-duplex bus: only statuses count.
                if p.instruction == dxl::STATUS {
                    self.health.frame();
                    got.push(p);
                }
            }
        }
        Ok(got)
    }

    pub(crate) async fn write_reg(
        &mut self,
        id: u8,
        addr: u16,
        data: &[u8],
    ) -> Result<(), DeviceError> {
        let r = self.exchange(&dxl::write(id, addr, data), 1).await?;
        match r.first() {
            None => Err(DeviceError::NoAnswer(format!(
                "a write of register {addr} (servo {id})"
            ))),
            Some(p) if p.error().unwrap_or(0) & 0x7F != 0 => Err(DeviceError::Protocol(format!(
                "servo {id}: error {} writing register {addr}",
                p.error().unwrap_or(0)
            ))),
            Some(_) => Ok(()),
        }
    }

    pub(crate) async fn read_reg(
        &mut self,
        id: u8,
        addr: u16,
        len: u16,
    ) -> Result<Vec<u8>, DeviceError> {
        let r = self.exchange(&dxl::read(id, addr, len), 1).await?;
        r.into_iter()
            .find(|p| p.id == id)
            .map(|p| p.data().to_vec())
            .ok_or_else(|| DeviceError::NoAnswer(format!("servo {id}: reading register {addr}")))
    }
}

/// Changes the servos' Operating Mode (torque off, mode, torque on). An X-series servo resets
/// Goal Current to its Current Limit when the mode changes, so in current mode Goal Current is
/// written 0 before the torque comes back on: else each servo would run at full current (about
/// 3.2 A on an XM430) until the next command.
pub(crate) async fn dxl_set_mode(
    bus: &mut DxlBus<'_>,
    ids: [u8; 2],
    mode: u8,
) -> Result<(), DeviceError> {
    for id in ids {
        bus.write_reg(id, dxl::addr::TORQUE_ENABLE, &[0]).await?;
        bus.write_reg(id, dxl::addr::OPERATING_MODE, &[mode])
            .await?;
        if mode == dxl::mode::CURRENT {
            bus.write_reg(id, dxl::addr::GOAL_CURRENT, &0i16.to_le_bytes())
                .await?;
        }
        bus.write_reg(id, dxl::addr::TORQUE_ENABLE, &[1]).await?;
    }
    Ok(())
}

pub(crate) async fn dxl_session(
    port: SerialStream,
    cfg: &DxlSettings,
    commands: &mut watch::Receiver<ServoOutput>,
    feedback: &Latest<ServoFeedback>,
    health: &Health,
    clock: Clock,
) -> Result<(), DeviceError> {
    let mut bus = DxlBus {
        port,
        buf: BytesMut::with_capacity(1024),
        decoder: dxl::Decoder::default(),
        health,
        reply: Duration::from_millis(cfg.reply_timeout_ms.max(1)),
    };
    let ids = cfg.ids;
    for id in ids {
        let mut answered = false;
        for _ in 0..3 {
            let r = bus.exchange(&dxl::ping(id), 1).await?;
            if r.iter().any(|p| p.id == id) {
                answered = true;
                break;
            }
        }
        if !answered {
            return Err(DeviceError::NoAnswer(format!("ping (servo id {id})")));
        }
    }
    let watchdog = (cfg.watchdog_ms / 20) as u8;
    for id in ids {
        bus.write_reg(id, dxl::addr::TORQUE_ENABLE, &[0]).await?;
        bus.write_reg(id, dxl::addr::RETURN_DELAY_TIME, &[0])
            .await?;
        bus.write_reg(id, dxl::addr::BUS_WATCHDOG, &[0]).await?;
        bus.write_reg(id, dxl::addr::OPERATING_MODE, &[dxl::mode::POSITION])
            .await?;
        bus.write_reg(id, dxl::addr::TORQUE_ENABLE, &[1]).await?;
        bus.write_reg(id, dxl::addr::BUS_WATCHDOG, &[watchdog])
            .await?;
    }
    health.set_ready();
    let mut mode = Some(dxl::mode::POSITION);
    let mut check = tokio::time::interval(Duration::from_millis(200));
    let mut misses = 0u32;
    let mut corrupt_seen = 0;
    let mut tripped = false;
    loop {
        tokio::select! {
            changed = commands.changed() => {
                if changed.is_err() {
                    return Ok(()); // the HAL is gone
                }
                let cmd = *commands.borrow_and_update();
                // The master is commanding again: a watchdog that tripped (the flight core had
                // stopped, or the bus was cut) is cleared now, not while nothing commands it —
                // the trip is the servos' failsafe for a master that went quiet.
                if tripped && !matches!(cmd, ServoOutput::Off) {
                    for id in ids {
                        bus.write_reg(id, dxl::addr::BUS_WATCHDOG, &[0]).await?;
                        bus.write_reg(id, dxl::addr::BUS_WATCHDOG, &[watchdog]).await?;
                    }
                    health.error("servos: bus watchdog had tripped; cleared".to_string());
                    tripped = false;
                }
                match cmd {
                    ServoOutput::Off => {
                        if mode.is_some() {
                            for id in ids {
                                bus.write_reg(id, dxl::addr::TORQUE_ENABLE, &[0]).await?;
                            }
                            mode = None;
                        }
                    }
                    ServoOutput::Angle(a) => {
                        if mode != Some(dxl::mode::POSITION) {
                            dxl_set_mode(&mut bus, ids, dxl::mode::POSITION).await?;
                            mode = Some(dxl::mode::POSITION);
                        }
                        let g = a.map(|x| dxl::angle_to_steps(x).to_le_bytes());
                        bus.exchange(
                            &dxl::sync_write(dxl::addr::GOAL_POSITION, &[(ids[0], &g[0]), (ids[1], &g[1])]),
                            0,
                        )
                        .await?;
                    }
                    ServoOutput::Torque(t) => {
                        let want = match cfg.mode {
                            DxlMode::Current => dxl::mode::CURRENT,
                            DxlMode::Position => dxl::mode::POSITION,
                        };
                        if want == dxl::mode::CURRENT {
                            if mode != Some(want) {
                                dxl_set_mode(&mut bus, ids, want).await?;
                                mode = Some(want);
                            }
                            let units = t.map(|x| {
                                let u = x / cfg.torque_per_unit;
                                // Within the Current Limit: a goal beyond it is refused whole.
                                let lim = f64::from(dxl::CURRENT_LIMIT_UNITS);
                                if u.is_finite() { u.round().clamp(-lim, lim) as i16 } else { 0 }
                            });
                            let g = units.map(i16::to_le_bytes);
                            bus.exchange(
                                &dxl::sync_write(dxl::addr::GOAL_CURRENT, &[(ids[0], &g[0]), (ids[1], &g[1])]),
                                0,
                            )
                            .await?;
                        }
                    }
                }
                // Present position of both, every command.
                let r = bus
                    .exchange(&dxl::sync_read(dxl::addr::PRESENT_POSITION, 4, &ids), 2)
                    .await?;
                let angle = |id: u8| {
                    r.iter()
                        .find(|p| p.id == id && p.error().unwrap_or(0) & 0x7F == 0)
                        .and_then(dxl::Packet::data_i32)
                        .map(dxl::steps_to_angle)
                };
                if let (Some(a), Some(b)) = (angle(ids[0]), angle(ids[1])) {
                    misses = 0;
                    put(feedback, ServoFeedback { t: clock.now(), shaft_angle: [a, b] });
                } else {
                    misses += 1;
                    if misses >= 100 {
                        return Err("no present position for 100 commands".into());
                    }
                }
            }
            _ = check.tick() => {
                // A servo whose bus watchdog tripped reads −1 there and refuses goals until it
                // is written 0; the next command clears it.
                for id in ids {
                    if let Ok(v) = bus.read_reg(id, dxl::addr::BUS_WATCHDOG, 1).await
                        && v.first() == Some(&0xFF)
                    {
                        tripped = true;
                    }
                }
            }
        }
        let c = bus.decoder.stats.crc_errors;
        health.corrupt(c - corrupt_seen);
        corrupt_seen = c;
    }
}
