//! Feetech SCS/STS servos (STS3215), the servo alternative: DYNAMIXEL Protocol 1.0 framing
//! `FF FF | ID | LEN (#params + 2) | INST or ERR | PARAM… | CHK = !(ID + LEN + INST + params)`,
//! little-endian words with the sign in bit 15 (sign-magnitude, not two's complement). Sans-IO.

pub(crate) mod session;

use bytes::{Buf, BytesMut};

/// Broadcast id.
pub const BROADCAST: u8 = 0xFE;

/// Instructions.
pub mod inst {
    /// Ping.
    pub const PING: u8 = 0x01;
    /// Read (address, count).
    pub const READ: u8 = 0x02;
    /// Write (address, data…).
    pub const WRITE: u8 = 0x03;
    /// Reg Write.
    pub const REG_WRITE: u8 = 0x04;
    /// Action.
    pub const ACTION: u8 = 0x05;
    /// Sync Read.
    pub const SYNC_READ: u8 = 0x82;
    /// Sync Write (address, count, [id, data…]…).
    pub const SYNC_WRITE: u8 = 0x83;
}

/// STS memory map.
pub mod addr {
    /// Torque Enable.
    pub const TORQUE_ENABLE: u8 = 40;
    /// Acceleration (the first byte of the SyncWritePosEx block).
    pub const ACC: u8 = 41;
    /// Goal Position (2 bytes, sign-magnitude).
    pub const GOAL_POSITION: u8 = 42;
    /// Present Position (2 bytes, sign-magnitude).
    pub const PRESENT_POSITION: u8 = 56;
}

/// A shaft angle, rad (0 at the centre), as a position: the STS3215's encoder counts 4096 a turn
/// from 0 to 4095 with the centre at 2048, as an X-series DYNAMIXEL does within one turn.
pub fn angle_to_steps(angle: f64) -> i32 {
    super::dxl::angle_to_steps(angle).clamp(0, 4095)
}

/// A position as a shaft angle, rad.
pub use super::dxl::steps_to_angle;

/// The checksum: the inverted low byte of the sum of id, length, instruction and parameters.
pub fn checksum(bytes: &[u8]) -> u8 {
    !bytes.iter().fold(0u8, |a, &b| a.wrapping_add(b))
}

/// An instruction packet.
pub fn packet(id: u8, instruction: u8, params: &[u8]) -> Vec<u8> {
    let mut v = vec![0xFF, 0xFF, id, (params.len() + 2) as u8, instruction];
    v.extend_from_slice(params);
    let c = checksum(&v[2..]);
    v.push(c);
    v
}

/// A word in sign-magnitude with the sign in bit 15, little-endian.
pub fn word(v: i32) -> [u8; 2] {
    let m = v.unsigned_abs().min(0x7FFF) as u16;
    let w = if v < 0 { m | 0x8000 } else { m };
    w.to_le_bytes()
}

/// A sign-magnitude word as a number.
pub fn from_word(b: [u8; 2]) -> i32 {
    let w = u16::from_le_bytes(b);
    let m = i32::from(w & 0x7FFF);
    if w & 0x8000 != 0 { -m } else { m }
}

/// Ping.
pub fn ping(id: u8) -> Vec<u8> {
    packet(id, inst::PING, &[])
}

/// Read `n` bytes at `address`.
pub fn read(id: u8, address: u8, n: u8) -> Vec<u8> {
    packet(id, inst::READ, &[address, n])
}

/// Write `data` at `address` (no length byte).
pub fn write(id: u8, address: u8, data: &[u8]) -> Vec<u8> {
    let mut p = vec![address];
    p.extend_from_slice(data);
    packet(id, inst::WRITE, &p)
}

/// Sync Write of equally long `data` at `address`.
pub fn sync_write(address: u8, data: &[(u8, &[u8])]) -> Vec<u8> {
    let n = data.first().map_or(0, |d| d.1.len()) as u8;
    let mut p = vec![address, n];
    for (id, bytes) in data {
        p.push(*id);
        p.extend_from_slice(bytes);
    }
    packet(BROADCAST, inst::SYNC_WRITE, &p)
}

/// A decoded packet (instruction or status: the byte after LEN is the instruction or the error).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// Id.
    pub id: u8,
    /// Instruction (to a servo) or error (from one).
    pub code: u8,
    /// Parameters.
    pub params: Vec<u8>,
}

/// A streaming decoder; resynchronises on `FF FF` and counts bad checksums.
#[derive(Debug, Default)]
pub struct Decoder {
    /// Packets whose checksum did not match.
    pub checksum_errors: u64,
}

impl tokio_util::codec::Decoder for Decoder {
    type Item = Packet;
    type Error = std::io::Error;

    fn decode(&mut self, buf: &mut BytesMut) -> Result<Option<Packet>, std::io::Error> {
        loop {
            let Some(start) = buf.windows(2).position(|w| w == [0xFF, 0xFF]) else {
                let keep = usize::from(buf.last() == Some(&0xFF));
                let drop = buf.len() - keep;
                buf.advance(drop);
                return Ok(None);
            };
            buf.advance(start);
            // FF FF FF …: the id cannot be FF; slide by one.
            if buf.len() >= 3 && buf[2] == 0xFF {
                buf.advance(1);
                continue;
            }
            if buf.len() < 4 {
                return Ok(None);
            }
            let len = usize::from(buf[3]);
            if len < 2 {
                buf.advance(1);
                continue;
            }
            let total = 4 + len;
            if buf.len() < total {
                return Ok(None);
            }
            if checksum(&buf[2..total - 1]) != buf[total - 1] {
                self.checksum_errors += 1;
                buf.advance(1);
                continue;
            }
            let p = Packet {
                id: buf[2],
                code: buf[4],
                params: buf[5..total - 1].to_vec(),
            };
            buf.advance(total);
            return Ok(Some(p));
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;
    use crate::serial::test_util::hex;
    use tokio_util::codec::Decoder as _;

    #[test]
    fn the_protocol_1_and_sts_vectors() {
        assert_eq!(
            packet(0xFE, inst::WRITE, &[0x03, 0x01]),
            hex("FF FF FE 04 03 03 01 F6")
        );
        assert_eq!(
            packet(0x01, inst::REG_WRITE, &[0x1E, 0xF4, 0x01]),
            hex("FF FF 01 05 04 1E F4 01 E2")
        );
        assert_eq!(packet(0xFE, inst::ACTION, &[]), hex("FF FF FE 02 05 FA"));
        assert_eq!(
            packet(
                0xFE,
                inst::SYNC_WRITE,
                &[
                    0x1E, 0x04, 0x00, 0x10, 0x00, 0x50, 0x01, 0x01, 0x20, 0x02, 0x60, 0x03
                ]
            ),
            hex("FF FF FE 0E 83 1E 04 00 10 00 50 01 01 20 02 60 03 67")
        );
        assert_eq!(
            packet(0xFE, 0x92, &[0x00, 0x02, 0x01, 0x1E, 0x02, 0x02, 0x24]),
            hex("FF FF FE 09 92 00 02 01 1E 02 02 24 1D")
        );
        assert_eq!(ping(1), hex("FF FF 01 02 01 FB"));
        assert_eq!(
            read(1, addr::PRESENT_POSITION, 2),
            hex("FF FF 01 04 02 38 02 BE")
        );
        assert_eq!(
            write(1, addr::GOAL_POSITION, &word(2048)),
            hex("FF FF 01 05 03 2A 00 08 C4")
        );
        assert_eq!(
            write(1, addr::TORQUE_ENABLE, &[1]),
            hex("FF FF 01 04 03 28 01 CE")
        );
        // SyncWritePosEx: acc, position, time, speed for ids 1 and 2.
        let block = |pos: i32| {
            let mut b = vec![0u8];
            b.extend_from_slice(&word(pos));
            b.extend_from_slice(&[0, 0, 0, 0]);
            b
        };
        let (b1, b2) = (block(2048), block(1024));
        assert_eq!(
            sync_write(addr::ACC, &[(1, &b1), (2, &b2)]),
            hex("FF FF FE 14 83 29 07 01 00 00 08 00 00 00 00 02 00 00 04 00 00 00 00 2B")
        );
    }

    #[test]
    fn sign_magnitude_words_and_a_resynchronising_decoder() {
        assert_eq!(word(-5), [0x05, 0x80]);
        assert_eq!(from_word(word(-1234)), -1234);
        assert_eq!(from_word(word(2048)), 2048);
        let status = packet(1, 0, &word(2100));
        let mut bad = status.clone();
        bad[5] ^= 1;
        let mut stream = vec![0xFF, 0xFF, 0xFF];
        stream.extend_from_slice(&bad);
        stream.extend_from_slice(&status);
        let mut d = Decoder::default();
        let mut buf = BytesMut::from(&stream[..]);
        let p = d.decode(&mut buf).unwrap().unwrap();
        assert_eq!(
            (p.id, p.code, from_word([p.params[0], p.params[1]])),
            (1, 0, 2100)
        );
        assert_eq!(d.checksum_errors, 1);
    }
}
