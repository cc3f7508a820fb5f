//! VESC UART, the ESC alternative: `02 | len u8 | payload | CRC-16/XMODEM (big-endian) of the
//! payload | 03` (or `03 | len u16` for long payloads), the payload's first byte the command,
//! fields big-endian. Sans-IO.

pub(crate) mod session;

use bytes::{Buf, BytesMut};

/// Commands.
pub mod cmd {
    /// Firmware version.
    pub const FW_VERSION: u8 = 0;
    /// Telemetry.
    pub const GET_VALUES: u8 = 4;
    /// Duty cycle (i32, × 100000).
    pub const SET_DUTY: u8 = 5;
    /// Motor current (i32, mA).
    pub const SET_CURRENT: u8 = 6;
    /// Electrical RPM (i32).
    pub const SET_RPM: u8 = 8;
    /// Keep-alive.
    pub const ALIVE: u8 = 30;
    /// Forward to a CAN id: `[34, can_id, inner…]`.
    pub const FORWARD_CAN: u8 = 34;
}

/// CRC-16/XMODEM.
pub fn crc16(data: &[u8]) -> u16 {
    const CRC: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_XMODEM);
    CRC.checksum(data)
}

/// A frame around `payload`.
pub fn frame(payload: &[u8]) -> Vec<u8> {
    let mut v = Vec::with_capacity(payload.len() + 6);
    if payload.len() <= 255 {
        v.extend_from_slice(&[0x02, payload.len() as u8]);
    } else {
        v.push(0x03);
        v.extend_from_slice(&(payload.len() as u16).to_be_bytes());
    }
    v.extend_from_slice(payload);
    v.extend_from_slice(&crc16(payload).to_be_bytes());
    v.push(0x03);
    v
}

/// A command with an i32 argument.
pub fn command_i32(command: u8, value: i32) -> Vec<u8> {
    let mut p = vec![command];
    p.extend_from_slice(&value.to_be_bytes());
    frame(&p)
}

/// SET_DUTY of a duty cycle −1…1.
pub fn set_duty(duty: f64) -> Vec<u8> {
    let d = if duty.is_finite() {
        duty.clamp(-1.0, 1.0)
    } else {
        0.0
    };
    command_i32(cmd::SET_DUTY, (d * 100_000.0).round() as i32)
}

/// SET_RPM.
pub fn set_rpm(erpm: i32) -> Vec<u8> {
    command_i32(cmd::SET_RPM, erpm)
}

/// A streaming decoder of frames (their payloads); counts bad CRCs and resynchronises.
#[derive(Debug, Default)]
pub struct Decoder {
    /// Frames whose CRC did not match.
    pub crc_errors: u64,
}

impl tokio_util::codec::Decoder for Decoder {
    type Item = Vec<u8>;
    type Error = std::io::Error;

    fn decode(&mut self, buf: &mut BytesMut) -> Result<Option<Vec<u8>>, std::io::Error> {
        loop {
            let Some(start) = buf.iter().position(|&b| b == 0x02 || b == 0x03) else {
                buf.clear();
                return Ok(None);
            };
            buf.advance(start);
            let (head, len) = match buf.first() {
                Some(0x02) if buf.len() >= 2 => (2, usize::from(buf[1])),
                Some(0x03) if buf.len() >= 3 => {
                    (3, usize::from(u16::from_be_bytes([buf[1], buf[2]])))
                }
                _ => return Ok(None),
            };
            if len == 0 || len > 512 {
                buf.advance(1);
                continue;
            }
            let total = head + len + 3;
            if buf.len() < total {
                return Ok(None);
            }
            let payload = &buf[head..head + len];
            let crc = u16::from_be_bytes([buf[head + len], buf[head + len + 1]]);
            if buf[total - 1] != 0x03 || crc16(payload) != crc {
                self.crc_errors += 1;
                buf.advance(1);
                continue;
            }
            let p = payload.to_vec();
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
    fn the_vesc_vectors() {
        assert_eq!(crc16(b"123456789"), 0x31C3);
        assert_eq!(frame(&[cmd::FW_VERSION]), hex("02 01 00 00 00 03"));
        assert_eq!(frame(&[cmd::GET_VALUES]), hex("02 01 04 40 84 03"));
        assert_eq!(set_duty(0.0), hex("02 05 05 00 00 00 00 23 57 03"));
        assert_eq!(set_duty(0.1), hex("02 05 05 00 00 27 10 AE 17 03"));
        assert_eq!(set_rpm(0), hex("02 05 08 00 00 00 00 02 2D 03"));
        assert_eq!(set_rpm(1723), hex("02 05 08 00 00 06 BB BE 3B 03"));
    }

    #[test]
    fn the_decoder_finds_frames_in_noise() {
        let good = set_rpm(1723);
        let mut bad = good.clone();
        bad[4] ^= 1;
        let mut stream = vec![0x55, 0x03, 0x00];
        stream.extend_from_slice(&bad);
        stream.extend_from_slice(&good);
        let mut d = Decoder::default();
        let mut buf = BytesMut::from(&stream[..]);
        assert_eq!(d.decode(&mut buf).unwrap(), Some(vec![8, 0, 0, 6, 0xBB]));
        assert!(d.crc_errors >= 1);
    }
}
