//! SBUS, the RC alternative: 25-byte frames `0F | 16 × 11-bit channels (CRSF's packing) | flags |
//! 00` at 100000 baud 8E2, inverted (a hardware inverter on a Raspberry Pi). No CRC: only the start
//! and end bytes frame it. Sans-IO.

pub(crate) mod session;

use bytes::{Buf, BytesMut};

use super::crsf::{pack_channels, unpack_channels};

/// Start byte.
pub const START: u8 = 0x0F;
/// End byte (SBUS1).
pub const END: u8 = 0x00;

/// One frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    /// Channels 1–16, 11 bits (172–1811 as CRSF; 992 centre).
    pub channels: [u16; 16],
    /// The receiver lost frames.
    pub frame_lost: bool,
    /// The receiver is in failsafe.
    pub failsafe: bool,
}

/// Encodes a frame.
pub fn encode(f: &Frame) -> [u8; 25] {
    let mut out = [0u8; 25];
    out[0] = START;
    out[1..23].copy_from_slice(&pack_channels(&f.channels));
    out[23] = (u8::from(f.frame_lost) << 2) | (u8::from(f.failsafe) << 3);
    out[24] = END;
    out
}

/// A streaming decoder: a frame is a start byte, 22 bytes, flags with no stray bits, an end byte.
#[derive(Debug, Default)]
pub struct Decoder {
    /// Bytes skipped looking for a frame.
    pub skipped: u64,
}

impl tokio_util::codec::Decoder for Decoder {
    type Item = Frame;
    type Error = std::io::Error;

    fn decode(&mut self, buf: &mut BytesMut) -> Result<Option<Frame>, std::io::Error> {
        loop {
            let Some(start) = buf.iter().position(|&b| b == START) else {
                self.skipped += buf.len() as u64;
                buf.clear();
                return Ok(None);
            };
            if start > 0 {
                self.skipped += start as u64;
                buf.advance(start);
            }
            if buf.len() < 25 {
                return Ok(None);
            }
            if buf[24] != END || buf[23] & 0xF0 != 0 {
                self.skipped += 1;
                buf.advance(1);
                continue;
            }
            let mut ch = [0u8; 22];
            ch.copy_from_slice(&buf[1..23]);
            let flags = buf[23];
            buf.advance(25);
            return Ok(Some(Frame {
                channels: unpack_channels(&ch),
                frame_lost: flags & 0x04 != 0,
                failsafe: flags & 0x08 != 0,
            }));
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;
    use tokio_util::codec::Decoder as _;

    #[test]
    fn the_all_centre_frame_and_the_flags() {
        let centre = Frame {
            channels: [992; 16],
            frame_lost: false,
            failsafe: false,
        };
        let want: Vec<u8> =
            "0F E0 03 1F F8 C0 07 3E F0 81 0F 7C E0 03 1F F8 C0 07 3E F0 81 0F 7C 00 00"
                .split_whitespace()
                .map(|b| u8::from_str_radix(b, 16).unwrap())
                .collect();
        assert_eq!(encode(&centre).to_vec(), want);
        let fs = Frame {
            failsafe: true,
            ..centre
        };
        let mut buf = BytesMut::new();
        buf.extend_from_slice(&[0x55, 0x0F, 0x01]); // noise, a false start
        buf.extend_from_slice(&encode(&fs));
        let mut d = Decoder::default();
        assert_eq!(d.decode(&mut buf).unwrap(), Some(fs));
        assert!(d.skipped >= 2);
    }
}
