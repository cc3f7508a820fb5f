//! DYNAMIXEL Protocol 2.0 (ROBOTIS X series): instruction packets, status packets, byte stuffing
//! and the CRC-16 (poly 0x8005, CRC-16/UMTS), sans-IO.
//!
//! `FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM… | CRC_L CRC_H`; LEN counts the instruction,
//! the (stuffed) parameters and the CRC. Every `FF FF FD` inside the instruction and parameters
//! gets an extra `FD`; length and CRC are of the stuffed bytes.

pub(crate) mod session;

use bytes::{Buf, BytesMut};

/// The broadcast id: every servo acts, none answers (except to Sync Read, in id order).
pub const BROADCAST: u8 = 0xFE;
/// The status packet's instruction byte.
pub const STATUS: u8 = 0x55;

/// Instructions.
pub mod inst {
    /// Ping.
    pub const PING: u8 = 0x01;
    /// Read (address u16, length u16).
    pub const READ: u8 = 0x02;
    /// Write (address u16, data…).
    pub const WRITE: u8 = 0x03;
    /// Reboot.
    pub const REBOOT: u8 = 0x08;
    /// Sync Read (address, length, ids…).
    pub const SYNC_READ: u8 = 0x82;
    /// Sync Write (address, length, [id, data…]…).
    pub const SYNC_WRITE: u8 = 0x83;
}

/// X-series control table addresses (XM430-W350 and kin).
pub mod addr {
    /// Model number (2 bytes).
    pub const MODEL_NUMBER: u16 = 0;
    /// Return Delay Time (×2 µs; 0 for the fastest bus).
    pub const RETURN_DELAY_TIME: u16 = 9;
    /// Operating Mode (0 current, 3 position, 4 extended position).
    pub const OPERATING_MODE: u16 = 11;
    /// Torque Enable.
    pub const TORQUE_ENABLE: u16 = 64;
    /// Hardware Error Status.
    pub const HARDWARE_ERROR_STATUS: u16 = 70;
    /// Bus Watchdog (×20 ms, 0 off; reads −1 once it has tripped).
    pub const BUS_WATCHDOG: u16 = 98;
    /// Goal Current (2 bytes, signed, ×2.69 mA on the XM430).
    pub const GOAL_CURRENT: u16 = 102;
    /// Goal Position (4 bytes, signed, 4096 per turn).
    pub const GOAL_POSITION: u16 = 116;
    /// Present Current (2 bytes).
    pub const PRESENT_CURRENT: u16 = 126;
    /// Present Position (4 bytes).
    pub const PRESENT_POSITION: u16 = 132;
}

/// The XM430-W350's Current Limit (register 38, factory value), units of 2.69 mA: a Goal Current
/// beyond it is refused by the servo, so goals are clamped to it.
pub const CURRENT_LIMIT_UNITS: i16 = 1193;

/// Operating modes.
pub mod mode {
    /// Current (torque) control.
    pub const CURRENT: u8 = 0;
    /// Position control.
    pub const POSITION: u8 = 3;
}

/// Encoder steps per turn of an X-series servo.
pub const STEPS_PER_TURN: f64 = 4096.0;

/// A servo angle, rad (0 at the centre, step 2048), as a goal-position register value.
pub fn angle_to_steps(angle: f64) -> i32 {
    let s = 2048.0 + angle / std::f64::consts::TAU * STEPS_PER_TURN;
    if s.is_finite() {
        s.round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
    } else {
        2048
    }
}

/// A present-position register value as a servo angle, rad.
pub fn steps_to_angle(steps: i32) -> f64 {
    (f64::from(steps) - 2048.0) / STEPS_PER_TURN * std::f64::consts::TAU
}

/// CRC-16/UMTS (poly 0x8005, init 0, no reflection), as the e-manual's CRC page.
pub fn crc16(data: &[u8]) -> u16 {
    const CRC: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_UMTS);
    CRC.checksum(data)
}

/// One instruction packet, stuffed and with its CRC.
pub fn packet(id: u8, instruction: u8, params: &[u8]) -> Vec<u8> {
    let mut body = Vec::with_capacity(params.len() + 4);
    body.push(instruction);
    body.extend_from_slice(params);
    let stuffed = stuff(&body);
    let len = (stuffed.len() + 2) as u16;
    let mut out = Vec::with_capacity(stuffed.len() + 9);
    out.extend_from_slice(&[0xFF, 0xFF, 0xFD, 0x00, id]);
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(&stuffed);
    let crc = crc16(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// A status packet (what a servo sends), for emulators and tests.
pub fn status_packet(id: u8, error: u8, params: &[u8]) -> Vec<u8> {
    let mut p = Vec::with_capacity(params.len() + 1);
    p.push(error);
    p.extend_from_slice(params);
    packet(id, STATUS, &p)
}

/// Ping.
pub fn ping(id: u8) -> Vec<u8> {
    packet(id, inst::PING, &[])
}

/// Read `len` bytes from `address`.
pub fn read(id: u8, address: u16, len: u16) -> Vec<u8> {
    let a = address.to_le_bytes();
    let l = len.to_le_bytes();
    packet(id, inst::READ, &[a[0], a[1], l[0], l[1]])
}

/// Write `data` at `address`.
pub fn write(id: u8, address: u16, data: &[u8]) -> Vec<u8> {
    let mut p = address.to_le_bytes().to_vec();
    p.extend_from_slice(data);
    packet(id, inst::WRITE, &p)
}

/// Sync Read of `len` bytes at `address` from each of `ids` (they answer in that order).
pub fn sync_read(address: u16, len: u16, ids: &[u8]) -> Vec<u8> {
    let mut p = address.to_le_bytes().to_vec();
    p.extend_from_slice(&len.to_le_bytes());
    p.extend_from_slice(ids);
    packet(BROADCAST, inst::SYNC_READ, &p)
}

/// Sync Write of equally long `data` at `address`, one `(id, bytes)` per servo.
pub fn sync_write(address: u16, data: &[(u8, &[u8])]) -> Vec<u8> {
    let len = data.first().map_or(0, |d| d.1.len()) as u16;
    let mut p = address.to_le_bytes().to_vec();
    p.extend_from_slice(&len.to_le_bytes());
    for (id, bytes) in data {
        p.push(*id);
        p.extend_from_slice(bytes);
    }
    packet(BROADCAST, inst::SYNC_WRITE, &p)
}

fn stuff(body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len() + 4);
    for &b in body {
        out.push(b);
        let n = out.len();
        if n >= 3 && out[n - 3..] == [0xFF, 0xFF, 0xFD] {
            out.push(0xFD);
        }
    }
    out
}

fn unstuff(body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len());
    let mut i = 0;
    while i < body.len() {
        out.push(body[i]);
        let n = out.len();
        if n >= 3 && out[n - 3..] == [0xFF, 0xFF, 0xFD] && body.get(i + 1) == Some(&0xFD) {
            i += 1; // the stuffed FD
        }
        i += 1;
    }
    out
}

/// A decoded packet: an instruction (to a servo) or a status (from one).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// Servo id.
    pub id: u8,
    /// Instruction byte (0x55 for a status).
    pub instruction: u8,
    /// Parameters, unstuffed (for a status: the error byte first).
    pub params: Vec<u8>,
}

impl Packet {
    /// For a status: the error byte (bit 7 hardware alert, bits 0–6 the error number).
    pub fn error(&self) -> Option<u8> {
        (self.instruction == STATUS).then(|| self.params.first().copied().unwrap_or(0))
    }
    /// For a status: the data after the error byte.
    pub fn data(&self) -> &[u8] {
        if self.instruction == STATUS {
            self.params.get(1..).unwrap_or(&[])
        } else {
            &self.params
        }
    }
    /// The data as a little-endian i32 (Present Position), if it has four bytes.
    pub fn data_i32(&self) -> Option<i32> {
        let d = self.data();
        (d.len() == 4).then(|| i32::from_le_bytes([d[0], d[1], d[2], d[3]]))
    }
}

/// What the decoder counts while it resynchronises.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeStats {
    /// Packets whose CRC did not match.
    pub crc_errors: u64,
    /// Bytes skipped looking for a header.
    pub skipped: u64,
}

/// Largest length field accepted; longer is taken for garbage.
const MAX_LEN: usize = 1024;

/// A streaming decoder of Protocol 2.0 packets (either direction): it finds the header, checks the
/// length and CRC, and skips garbage and corrupt packets byte by byte.
#[derive(Debug, Default)]
pub struct Decoder {
    /// Counters.
    pub stats: DecodeStats,
}

impl tokio_util::codec::Decoder for Decoder {
    type Item = Packet;
    type Error = std::io::Error;

    fn decode(&mut self, buf: &mut BytesMut) -> Result<Option<Packet>, std::io::Error> {
        loop {
            // Find the header FF FF FD 00.
            let Some(start) = buf.windows(4).position(|w| w == [0xFF, 0xFF, 0xFD, 0x00]) else {
                // Keep a possible partial header at the end.
                let keep = buf.len().min(3);
                let drop = buf.len() - keep;
                self.stats.skipped += drop as u64;
                buf.advance(drop);
                return Ok(None);
            };
            if start > 0 {
                self.stats.skipped += start as u64;
                buf.advance(start);
            }
            if buf.len() < 7 {
                return Ok(None);
            }
            let len = usize::from(u16::from_le_bytes([buf[5], buf[6]]));
            if !(3..=MAX_LEN).contains(&len) {
                self.stats.skipped += 1;
                buf.advance(1);
                continue;
            }
            let total = 7 + len;
            if buf.len() < total {
                return Ok(None);
            }
            let crc = u16::from_le_bytes([buf[total - 2], buf[total - 1]]);
            if crc16(&buf[..total - 2]) != crc {
                self.stats.crc_errors += 1;
                buf.advance(1);
                continue;
            }
            let id = buf[4];
            let body = unstuff(&buf[7..total - 2]);
            buf.advance(total);
            let Some((&instruction, params)) = body.split_first() else {
                continue;
            };
            return Ok(Some(Packet {
                id,
                instruction,
                params: params.to_vec(),
            }));
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;
    use crate::serial::test_util::{decode_all, hex};
    use tokio_util::codec::Decoder as _;

    #[test]
    fn the_e_manual_vectors() {
        assert_eq!(crc16(b"123456789"), 0xFEE8);
        assert_eq!(ping(1), hex("FF FF FD 00 01 03 00 01 19 4E"));
        assert_eq!(
            status_packet(1, 0, &[0x06, 0x04, 0x26]),
            hex("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")
        );
        assert_eq!(
            read(1, addr::PRESENT_POSITION, 4),
            hex("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")
        );
        assert_eq!(
            status_packet(1, 0, &166i32.to_le_bytes()),
            hex("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0")
        );
        assert_eq!(
            write(1, addr::GOAL_POSITION, &512i32.to_le_bytes()),
            hex("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")
        );
        assert_eq!(
            status_packet(1, 0, &[]),
            hex("FF FF FD 00 01 04 00 55 00 A1 0C")
        );
        assert_eq!(
            sync_read(addr::PRESENT_POSITION, 4, &[1, 2]),
            hex("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA")
        );
        assert_eq!(
            status_packet(2, 0, &2079i32.to_le_bytes()),
            hex("FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE")
        );
        assert_eq!(
            sync_write(
                addr::GOAL_POSITION,
                &[(1, &150i32.to_le_bytes()), (2, &170i32.to_le_bytes())]
            ),
            hex("FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87")
        );
        assert_eq!(
            packet(
                BROADCAST,
                0x92,
                &[0x01, 0x90, 0x00, 0x02, 0x00, 0x02, 0x92, 0x00, 0x01, 0x00]
            ),
            hex("FF FF FD 00 FE 0D 00 92 01 90 00 02 00 02 92 00 01 00 1A 05")
        );
        // Byte stuffing: FF FF FD in the data gets an extra FD; length and CRC follow.
        let stuffed = write(0x01, 0x0200, &[0xFF, 0xFF, 0xFD, 0x01]);
        assert_eq!(
            stuffed,
            hex("FF FF FD 00 01 0A 00 03 00 02 FF FF FD FD 01 67 64")
        );
        let mut d = Decoder::default();
        let p = d
            .decode(&mut BytesMut::from(&stuffed[..]))
            .unwrap()
            .unwrap();
        assert_eq!(
            p.params,
            vec![0x00, 0x02, 0xFF, 0xFF, 0xFD, 0x01],
            "unstuffed"
        );
    }

    #[test]
    fn the_decoder_resynchronises_after_garbage_corruption_and_splits() {
        let good = status_packet(2, 0, &2079i32.to_le_bytes());
        let mut bad = status_packet(1, 0, &166i32.to_le_bytes());
        let n = bad.len();
        bad[n - 3] ^= 0x40; // corrupt a data byte
        let mut stream = vec![0x00, 0xFF, 0x13, 0xFF, 0xFF];
        stream.extend_from_slice(&bad);
        stream.extend_from_slice(&good);
        stream.extend_from_slice(&good);
        let mut d = Decoder::default();
        // Fed 1 byte at a time: frames split everywhere.
        let got = decode_all(&mut d, &stream, 1);
        assert_eq!(got.len(), 2, "{got:?}");
        assert!(got.iter().all(|p| p.id == 2 && p.data_i32() == Some(2079)));
        assert_eq!(d.stats.crc_errors, 1);
        assert!(d.stats.skipped > 0);
    }

    #[test]
    fn angles_and_steps() {
        assert_eq!(angle_to_steps(0.0), 2048);
        assert_eq!(angle_to_steps(std::f64::consts::FRAC_PI_2), 3072);
        assert_eq!(angle_to_steps(f64::NAN), 2048);
        assert!((steps_to_angle(1024) + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }
}
