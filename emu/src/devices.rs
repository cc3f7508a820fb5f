//! The emulated devices: each speaks its protocol as the real one does (with the codecs of
//! `t3_hal::serial`), holds what the rig needs (commands, readings), and answers the driver.
//!
//! A little over ~600 lines: a test-support crate's one rig (or its five devices), kept whole so a
//! bench setup reads it top to bottom.

use bytes::BytesMut;
use t3_hal::serial::{dxl, maestro, sts, ubx, vesc, vn};
use tokio_util::codec::Decoder as _;

use crate::port::Protocol;

// ---- VN-100 -----------------------------------------------------------------------------------

/// A VN-100: streams group 1 packets once its binary output register is written.
#[derive(Debug, Default)]
pub struct Vn {
    decoder: vn::Decoder,
    buf: BytesMut,
    /// Configured output: (divisor, mask), after a VNWRG,75.
    pub output: Option<(u16, u16)>,
    samples: u64,
}

impl Protocol for Vn {
    fn on_bytes(&mut self, bytes: &[u8], _t: f64, send: &mut dyn FnMut(&[u8])) {
        self.buf.extend_from_slice(bytes);
        while let Ok(Some(f)) = self.decoder.decode(&mut self.buf) {
            let vn::Frame::Ascii(body) = f else { continue };
            let fields: Vec<&str> = body.split(',').collect();
            // VNWRG,75,port,divisor,groups,mask
            if fields.len() == 6 && fields[0] == "VNWRG" && fields[1] == "75" {
                let divisor = fields[3].parse::<u16>().ok().filter(|&d| d > 0);
                let mask = u16::from_str_radix(fields[5], 16).ok();
                if let (Some(d), Some(m), "01") = (divisor, mask, fields[4]) {
                    self.output = Some((d, m));
                    send(vn::command(&body).as_bytes());
                    continue;
                }
            }
            send(vn::command("VNERR,03").as_bytes()); // invalid parameter
        }
    }
}

impl Vn {
    /// The packet of one IMU sample, if the output is configured and this sample is due.
    pub fn packet(&mut self, sample: &vn::Output) -> Option<Vec<u8>> {
        let (divisor, mask) = self.output?;
        self.samples += 1;
        if !self.samples.is_multiple_of(u64::from(divisor)) {
            return None;
        }
        let known = vn::field::TIME_STARTUP
            | vn::field::YPR
            | vn::field::QUATERNION
            | vn::field::ANGULAR_RATE
            | vn::field::ACCEL
            | vn::field::MAG_PRES;
        Some(vn::encode(&vn::Output {
            mask: mask & known,
            ..*sample
        }))
    }
}

// ---- DYNAMIXEL --------------------------------------------------------------------------------

/// One X-series servo's registers.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Servo {
    /// Id.
    pub id: u8,
    /// Torque Enable.
    pub torque: bool,
    /// Operating Mode.
    pub mode: u8,
    /// Return Delay Time.
    pub return_delay: u8,
    /// Bus Watchdog (×20 ms; 0xFF once tripped).
    pub watchdog: u8,
    /// Goal Position, steps.
    pub goal_position: i32,
    /// Goal Current, units.
    pub goal_current: i16,
    /// Present Position, steps (set by the rig).
    pub present_position: i32,
    /// The goal positions written, lowest and highest.
    pub goal_range: (i32, i32),
    /// The largest |Goal Current| the servo has driven with torque on in current mode, units
    /// (what a driver's arming sequence let through).
    pub peak_torqued_current: i16,
    /// Emulator time of the last instruction to it, s.
    last_heard: f64,
}

/// The XM430-W350's Current Limit (38), units of 2.69 mA: about 3.2 A. Goal Current cannot be
/// set above it, and a change of Operating Mode resets Goal Current to it.
pub const DXL_CURRENT_LIMIT: i16 = dxl::CURRENT_LIMIT_UNITS;

impl Servo {
    fn note_current(&mut self) {
        if self.torque && self.mode == dxl::mode::CURRENT {
            self.peak_torqued_current = self.peak_torqued_current.max(self.goal_current.abs());
        }
    }
}

/// What the servos are told to do, as the rig applies it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ServoDemand {
    /// Torque off (or a tripped watchdog): no torque.
    Off,
    /// Position mode: goal shaft angles, rad.
    Angle([f64; 2]),
    /// Current mode: goal currents, units.
    Current([i16; 2]),
}

/// A DYNAMIXEL bus with two X-series servos.
#[derive(Debug)]
pub struct DxlBus {
    decoder: dxl::Decoder,
    buf: BytesMut,
    /// The two servos (roll, pitch).
    pub servos: [Servo; 2],
    /// Instructions received.
    pub instructions: u64,
}

impl DxlBus {
    /// Servos with ids `ids`, torque off, position mode, at the centre.
    pub fn new(ids: [u8; 2]) -> Self {
        Self {
            decoder: dxl::Decoder::default(),
            buf: BytesMut::new(),
            servos: ids.map(|id| Servo {
                id,
                mode: dxl::mode::POSITION,
                return_delay: 250,
                goal_position: 2048,
                present_position: 2048,
                goal_range: (2048, 2048),
                ..Servo::default()
            }),
            instructions: 0,
        }
    }

    /// The bus watchdog: a servo with torque on that heard nothing for its watchdog time trips.
    pub fn check_watchdog(&mut self, t: f64) {
        for s in &mut self.servos {
            if s.torque
                && s.watchdog > 0
                && s.watchdog != 0xFF
                && t - s.last_heard > f64::from(s.watchdog) * 0.020
            {
                s.watchdog = 0xFF;
            }
        }
    }

    /// What the servos do now.
    pub fn demand(&self) -> ServoDemand {
        let [a, b] = self.servos;
        if !(a.torque && b.torque) || a.watchdog == 0xFF || b.watchdog == 0xFF {
            return ServoDemand::Off;
        }
        if a.mode == dxl::mode::CURRENT && b.mode == dxl::mode::CURRENT {
            ServoDemand::Current([a.goal_current, b.goal_current])
        } else {
            ServoDemand::Angle([a.goal_position, b.goal_position].map(dxl::steps_to_angle))
        }
    }

    fn servo(&mut self, id: u8) -> Option<&mut Servo> {
        self.servos.iter_mut().find(|s| s.id == id)
    }

    fn read_reg(s: &Servo, addr: u16, len: u16) -> Option<Vec<u8>> {
        let v: Vec<u8> = match (addr, len) {
            (dxl::addr::MODEL_NUMBER, 2) => 1020u16.to_le_bytes().to_vec(), // XM430-W350
            (dxl::addr::RETURN_DELAY_TIME, 1) => vec![s.return_delay],
            (dxl::addr::OPERATING_MODE, 1) => vec![s.mode],
            (dxl::addr::TORQUE_ENABLE, 1) => vec![u8::from(s.torque)],
            (dxl::addr::BUS_WATCHDOG, 1) => vec![s.watchdog],
            (dxl::addr::GOAL_POSITION, 4) => s.goal_position.to_le_bytes().to_vec(),
            (dxl::addr::PRESENT_POSITION, 4) => s.present_position.to_le_bytes().to_vec(),
            _ => return None,
        };
        Some(v)
    }

    /// Writes a register; the error number of a status (0: fine).
    fn write_reg(s: &mut Servo, addr: u16, data: &[u8]) -> u8 {
        const DATA_RANGE: u8 = 4;
        const ACCESS: u8 = 7;
        match (addr, data.len()) {
            (dxl::addr::RETURN_DELAY_TIME, 1) if !s.torque => s.return_delay = data[0],
            (dxl::addr::OPERATING_MODE, 1) if !s.torque => {
                s.mode = data[0];
                // As the XM430 does: the goal current returns to the limit.
                s.goal_current = DXL_CURRENT_LIMIT;
            }
            (dxl::addr::RETURN_DELAY_TIME | dxl::addr::OPERATING_MODE, 1) => return ACCESS,
            (dxl::addr::TORQUE_ENABLE, 1) => {
                s.torque = data[0] != 0;
                s.note_current();
            }
            (dxl::addr::BUS_WATCHDOG, 1) => {
                if data[0] > 127 {
                    return DATA_RANGE;
                }
                s.watchdog = data[0];
            }
            // A tripped watchdog refuses goals until it is written 0.
            (dxl::addr::GOAL_POSITION | dxl::addr::GOAL_CURRENT, _) if s.watchdog == 0xFF => {
                return DATA_RANGE;
            }
            (dxl::addr::GOAL_POSITION, 4) => {
                s.goal_position = i32::from_le_bytes([data[0], data[1], data[2], data[3]]);
                s.goal_range = (
                    s.goal_range.0.min(s.goal_position),
                    s.goal_range.1.max(s.goal_position),
                );
            }
            (dxl::addr::GOAL_CURRENT, 2) => {
                let g = i16::from_le_bytes([data[0], data[1]]);
                if g.unsigned_abs() > DXL_CURRENT_LIMIT.unsigned_abs() {
                    return DATA_RANGE;
                }
                s.goal_current = g;
                s.note_current();
            }
            _ => return DATA_RANGE,
        }
        0
    }
}

impl Protocol for DxlBus {
    fn on_bytes(&mut self, bytes: &[u8], t: f64, send: &mut dyn FnMut(&[u8])) {
        self.buf.extend_from_slice(bytes);
        while let Ok(Some(p)) = self.decoder.decode(&mut self.buf) {
            if p.instruction == dxl::STATUS {
                continue;
            }
            self.instructions += 1;
            let u16_at = |i: usize| {
                p.params
                    .get(i..i + 2)
                    .map(|b| u16::from_le_bytes([b[0], b[1]]))
            };
            for s in &mut self.servos {
                if p.id == s.id || p.id == dxl::BROADCAST {
                    s.last_heard = t;
                }
            }
            match p.instruction {
                dxl::inst::PING => {
                    if let Some(s) = self.servo(p.id) {
                        let id = s.id;
                        send(&dxl::status_packet(id, 0, &[0xFC, 0x03, 0x2E]));
                    }
                }
                dxl::inst::READ => {
                    let (Some(addr), Some(len)) = (u16_at(0), u16_at(2)) else {
                        continue;
                    };
                    if let Some(s) = self.servo(p.id).copied() {
                        match Self::read_reg(&s, addr, len) {
                            Some(v) => send(&dxl::status_packet(s.id, 0, &v)),
                            None => send(&dxl::status_packet(s.id, 4, &[])),
                        }
                    }
                }
                dxl::inst::WRITE => {
                    let Some(addr) = u16_at(0) else { continue };
                    let data = p.params[2..].to_vec();
                    if let Some(s) = self.servo(p.id) {
                        let e = Self::write_reg(s, addr, &data);
                        let id = s.id;
                        send(&dxl::status_packet(id, e, &[]));
                    }
                }
                dxl::inst::SYNC_WRITE => {
                    let (Some(addr), Some(len)) = (u16_at(0), u16_at(2)) else {
                        continue;
                    };
                    let len = usize::from(len);
                    for chunk in p.params[4..].chunks(len + 1) {
                        if chunk.len() == len + 1
                            && let Some(s) = self.servo(chunk[0])
                        {
                            let _ = Self::write_reg(s, addr, &chunk[1..]);
                        }
                    }
                }
                dxl::inst::SYNC_READ => {
                    let (Some(addr), Some(len)) = (u16_at(0), u16_at(2)) else {
                        continue;
                    };
                    for &id in &p.params[4..] {
                        if let Some(s) = self.servo(id).copied()
                            && let Some(v) = Self::read_reg(&s, addr, len)
                        {
                            send(&dxl::status_packet(id, 0, &v));
                        }
                    }
                }
                _ => {
                    if let Some(s) = self.servo(p.id) {
                        let id = s.id;
                        send(&dxl::status_packet(id, 2, &[])); // instruction error
                    }
                }
            }
        }
    }
}

// ---- Feetech STS ------------------------------------------------------------------------------

/// Two Feetech STS3215 servos on one bus (position mode).
#[derive(Debug)]
pub struct StsBus {
    decoder: sts::Decoder,
    buf: BytesMut,
    /// Ids (roll, pitch).
    pub ids: [u8; 2],
    /// Torque Enable of each.
    pub torque: [bool; 2],
    /// Goal Position of each, steps (centre 2048).
    pub goal: [i32; 2],
    /// Present Position of each, steps (set by the rig).
    pub present: [i32; 2],
}

impl StsBus {
    /// Servos `ids`, torque off, centred.
    pub fn new(ids: [u8; 2]) -> Self {
        Self {
            decoder: sts::Decoder::default(),
            buf: BytesMut::new(),
            ids,
            torque: [false; 2],
            goal: [2048; 2],
            present: [2048; 2],
        }
    }

    /// What the servos do now (angles, rad, or off).
    pub fn demand(&self) -> ServoDemand {
        if self.torque.iter().all(|&t| t) {
            ServoDemand::Angle(self.goal.map(sts::steps_to_angle))
        } else {
            ServoDemand::Off
        }
    }

    fn index(&self, id: u8) -> Option<usize> {
        self.ids.iter().position(|&i| i == id)
    }

    fn write(&mut self, k: usize, addr: u8, data: &[u8]) {
        match (addr, data.len()) {
            (sts::addr::TORQUE_ENABLE, 1) => self.torque[k] = data[0] != 0,
            (sts::addr::GOAL_POSITION, 2) => self.goal[k] = sts::from_word([data[0], data[1]]),
            // SyncWritePosEx block: acceleration, position, time, speed.
            (sts::addr::ACC, 7) => self.goal[k] = sts::from_word([data[1], data[2]]),
            _ => {}
        }
    }
}

impl Protocol for StsBus {
    fn on_bytes(&mut self, bytes: &[u8], _t: f64, send: &mut dyn FnMut(&[u8])) {
        self.buf.extend_from_slice(bytes);
        while let Ok(Some(p)) = self.decoder.decode(&mut self.buf) {
            match p.code {
                sts::inst::PING if self.index(p.id).is_some() => {
                    send(&sts::packet(p.id, 0, &[]));
                }
                sts::inst::READ => {
                    if let (Some(k), &[addr, 2]) = (self.index(p.id), &p.params[..]) {
                        let v = match addr {
                            sts::addr::PRESENT_POSITION => self.present[k],
                            sts::addr::GOAL_POSITION => self.goal[k],
                            _ => 0,
                        };
                        send(&sts::packet(p.id, 0, &sts::word(v)));
                    }
                }
                sts::inst::WRITE => {
                    if let (Some(k), Some((&addr, data))) =
                        (self.index(p.id), p.params.split_first())
                    {
                        let data = data.to_vec();
                        self.write(k, addr, &data);
                        send(&sts::packet(p.id, 0, &[]));
                    }
                }
                sts::inst::SYNC_WRITE => {
                    if let [addr, n, ref rest @ ..] = p.params[..] {
                        let n = usize::from(n);
                        for chunk in rest.chunks(n + 1) {
                            if chunk.len() == n + 1
                                && let Some(k) = self.index(chunk[0])
                            {
                                let data = chunk[1..].to_vec();
                                self.write(k, addr, &data);
                            }
                        }
                    }
                }
                _ => {}
            }
        }
    }
}

// ---- Maestro ----------------------------------------------------------------------------------

/// A Mini Maestro 12.
#[derive(Debug, Default)]
pub struct Maestro {
    parser: maestro::Parser,
    /// Targets of the 12 channels, quarter µs (0: no pulses).
    pub targets: [u16; 12],
    /// Reading of each analog input, 0–1023 (set by the rig).
    pub inputs: [u16; 12],
    /// Error bits (cleared by Get Errors).
    pub errors: u16,
    /// Target commands received.
    pub commands: u64,
    /// Emulator time of the last valid command (a target or a query), s.
    pub last_command: f64,
    /// When the last target command arrived (wall clock, for the latency measurement).
    pub last_command_at: Option<std::time::Instant>,
    /// The highest target each channel was given, quarter µs.
    pub max_targets: [u16; 12],
    /// The serial timeout set in the Maestro's settings, s (0: off): with no command for that
    /// long it sends every channel to its home position and raises the timeout error.
    pub serial_timeout: f64,
    /// The home position of every channel, quarter µs (what the ESCs get on an error).
    pub home: u16,
}

impl Maestro {
    /// A Maestro with a serial timeout of `timeout` s (0: off) and `home` (quarter µs) as every
    /// channel's position on an error.
    pub fn new(timeout: f64, home: u16) -> Self {
        Self {
            serial_timeout: timeout,
            home,
            ..Self::default()
        }
    }

    /// The serial timeout: applies the failsafe at emulator time `t` if it is due.
    pub fn check_timeout(&mut self, t: f64) {
        if self.serial_timeout > 0.0
            && self.commands > 0
            && t - self.last_command > self.serial_timeout
            && self.errors & maestro::error::SERIAL_TIMEOUT == 0
        {
            self.targets = [self.home; 12];
            self.errors |= maestro::error::SERIAL_TIMEOUT;
        }
    }
}

impl Protocol for Maestro {
    fn on_bytes(&mut self, bytes: &[u8], t: f64, send: &mut dyn FnMut(&[u8])) {
        let before = self.parser.protocol_errors;
        for c in self.parser.push(bytes) {
            // Any valid command restarts the serial timeout (Pololu's guide: the error
            // occurs when no valid serial command arrives for the period), a query too.
            self.last_command = t;
            match c {
                maestro::Command::Targets { first, quarter_us } => {
                    for (i, q) in quarter_us.iter().enumerate() {
                        let ch = usize::from(first) + i;
                        if let Some(slot) = self.targets.get_mut(ch) {
                            *slot = *q;
                            self.max_targets[ch] = self.max_targets[ch].max(*q);
                        }
                    }
                    self.commands += 1;
                    #[allow(clippy::disallowed_methods)] // the latency is wall-clock time
                    let now = std::time::Instant::now();
                    self.last_command_at = Some(now);
                }
                maestro::Command::GetPosition(ch) => {
                    let v = self.inputs.get(usize::from(ch)).copied().unwrap_or(0);
                    send(&v.to_le_bytes());
                }
                maestro::Command::GetErrors => {
                    send(&self.errors.to_le_bytes());
                    self.errors = 0;
                }
                maestro::Command::GoHome => self.targets = [0; 12],
            }
        }
        if self.parser.protocol_errors > before {
            self.errors |= maestro::error::SERIAL_PROTOCOL;
        }
    }
}

// ---- VESC -------------------------------------------------------------------------------------

/// Four VESCs: one on the UART (rotor `local`), three behind it on CAN.
#[derive(Debug)]
pub struct VescBus {
    decoder: vesc::Decoder,
    buf: BytesMut,
    /// The rotor on the UART.
    pub local: usize,
    /// CAN ids of the rotors.
    pub can_ids: [u8; 4],
    /// Each rotor's ERPM target (0: released).
    pub erpm: [i32; 4],
    /// Input voltage and current the telemetry reports (set by the rig).
    pub v_in: f64,
    /// See `v_in`.
    pub current_in: f64,
    /// Commands received.
    pub commands: u64,
}

impl VescBus {
    /// Four VESCs.
    pub fn new(local: usize, can_ids: [u8; 4]) -> Self {
        Self {
            decoder: vesc::Decoder::default(),
            buf: BytesMut::new(),
            local,
            can_ids,
            erpm: [0; 4],
            v_in: 0.0,
            current_in: 0.0,
            commands: 0,
        }
    }

    fn apply(&mut self, rotor: usize, p: &[u8]) {
        let value = || {
            p.get(1..5)
                .map(|b| i32::from_be_bytes([b[0], b[1], b[2], b[3]]))
        };
        match p.first() {
            Some(&vesc::cmd::SET_RPM) => {
                if let Some(v) = value() {
                    self.erpm[rotor] = v;
                    self.commands += 1;
                }
            }
            Some(&vesc::cmd::SET_CURRENT) => {
                self.erpm[rotor] = 0;
                self.commands += 1;
            }
            _ => {}
        }
    }
}

impl Protocol for VescBus {
    fn on_bytes(&mut self, bytes: &[u8], _t: f64, send: &mut dyn FnMut(&[u8])) {
        self.buf.extend_from_slice(bytes);
        while let Ok(Some(p)) = self.decoder.decode(&mut self.buf) {
            match p.first() {
                Some(&vesc::cmd::FW_VERSION) => send(&vesc::frame(&[vesc::cmd::FW_VERSION, 6, 2])),
                Some(&vesc::cmd::GET_VALUES) => {
                    let mut r = vec![0u8; 29];
                    r[0] = vesc::cmd::GET_VALUES;
                    let a = ((self.current_in * 100.0).round() as i32).to_be_bytes();
                    r[9..13].copy_from_slice(&a);
                    let v = ((self.v_in * 10.0).round() as i16).to_be_bytes();
                    r[27..29].copy_from_slice(&v);
                    send(&vesc::frame(&r));
                }
                Some(&vesc::cmd::FORWARD_CAN) if p.len() > 2 => {
                    if let Some(rotor) = self.can_ids.iter().position(|&id| id == p[1]) {
                        let inner = p[2..].to_vec();
                        self.apply(rotor, &inner);
                    }
                }
                Some(_) => {
                    let local = self.local;
                    self.apply(local, &p);
                }
                None => {}
            }
        }
    }
}

// ---- u-blox -----------------------------------------------------------------------------------

/// A u-blox receiver: acknowledges configuration, streams NAV-PVT.
#[derive(Debug, Default)]
pub struct Ublox {
    decoder: ubx::Decoder,
    buf: BytesMut,
    /// NAV-PVT output enabled (CFG-MSG).
    pub nav_pvt: bool,
    /// CFG-MSG messages received (a driver configures the receiver on every (re)connection).
    pub configured: u64,
    /// An NMEA-only receiver: it ignores UBX and sends GGA and RMC.
    pub nmea_only: bool,
}

impl Ublox {
    /// A receiver; `nmea_only`: one that ignores UBX and sends GGA and RMC.
    pub fn new(nmea_only: bool) -> Self {
        Self {
            nmea_only,
            ..Self::default()
        }
    }
}

impl Protocol for Ublox {
    fn on_bytes(&mut self, bytes: &[u8], _t: f64, send: &mut dyn FnMut(&[u8])) {
        if self.nmea_only {
            return;
        }
        self.buf.extend_from_slice(bytes);
        while let Ok(Some(f)) = self.decoder.decode(&mut self.buf) {
            if f.class == 0x06 {
                if (f.class, f.id) == ubx::CFG_MSG && f.payload.get(..2) == Some(&[0x01, 0x07]) {
                    self.nav_pvt = f.payload.get(2).is_some_and(|&r| r > 0);
                    self.configured += 1;
                }
                send(&ubx::frame(
                    ubx::ACK_ACK.0,
                    ubx::ACK_ACK.1,
                    &[f.class, f.id],
                ));
            }
        }
    }
}

// ---- CRSF -------------------------------------------------------------------------------------

/// An ExpressLRS receiver: it only sends (channels and link statistics).
#[derive(Debug, Default)]
pub struct Crsf;

impl Protocol for Crsf {
    fn on_bytes(&mut self, _bytes: &[u8], _t: f64, _send: &mut dyn FnMut(&[u8])) {}
}
