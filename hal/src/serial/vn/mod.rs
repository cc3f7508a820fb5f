//! VectorNav VN-100 binary output (group 1) and its ASCII configuration commands, sans-IO.
//!
//! `FA | groups | u16le field mask per group | fields in bit order, little-endian | CRC-16 BE`,
//! the CRC (CRC-16/XMODEM) over everything after the sync byte. Only group 1 is decoded (time,
//! attitude, rates, acceleration, magnetometer and pressure: all a flight stack needs); a packet
//! with other groups is skipped as unsupported.

pub(crate) mod session;

use bytes::{Buf, BytesMut};

/// The sync byte.
pub const SYNC: u8 = 0xFA;

/// Group 1 fields (bit numbers of the mask) and their sizes.
pub mod field {
    /// TimeStartup, u64 ns since power-on.
    pub const TIME_STARTUP: u16 = 1 << 0;
    /// YawPitchRoll, 3 × f32 degrees.
    pub const YPR: u16 = 1 << 3;
    /// Quaternion, 4 × f32 (x, y, z, w).
    pub const QUATERNION: u16 = 1 << 4;
    /// AngularRate, 3 × f32 rad/s (bias-compensated).
    pub const ANGULAR_RATE: u16 = 1 << 5;
    /// Accel, 3 × f32 m/s² (specific force: −g on z at rest).
    pub const ACCEL: u16 = 1 << 8;
    /// MagPres: magnetic field 3 × f32 gauss, temperature f32 °C, pressure f32 kPa.
    pub const MAG_PRES: u16 = 1 << 10;
}

/// Sizes of the group 1 fields by bit (manual table); `None`: not decodable here.
const GROUP1_SIZES: [usize; 15] = [8, 8, 8, 12, 16, 12, 24, 12, 12, 24, 20, 28, 2, 4, 8];

/// CRC-16/XMODEM, the VN manual's routine.
pub fn crc16(data: &[u8]) -> u16 {
    const CRC: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_XMODEM);
    CRC.checksum(data)
}

/// One decoded group 1 packet; fields absent from the mask are `None`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Output {
    /// Field mask.
    pub mask: u16,
    /// Time since start-up, ns.
    pub time_startup_ns: Option<u64>,
    /// Yaw, pitch, roll, degrees.
    pub ypr_deg: Option<[f32; 3]>,
    /// Attitude quaternion (x, y, z, w).
    pub quaternion: Option<[f32; 4]>,
    /// Angular rate, rad/s.
    pub angular_rate: Option<[f32; 3]>,
    /// Specific force, m/s².
    pub accel: Option<[f32; 3]>,
    /// Magnetic field, gauss.
    pub mag_gauss: Option<[f32; 3]>,
    /// Temperature, °C.
    pub temperature_c: Option<f32>,
    /// Pressure, kPa.
    pub pressure_kpa: Option<f32>,
}

fn payload_len(mask: u16) -> Option<usize> {
    let mut n = 0;
    for (bit, size) in GROUP1_SIZES.iter().enumerate() {
        if mask & (1 << bit) != 0 {
            n += size;
        }
    }
    (mask >> GROUP1_SIZES.len() == 0).then_some(n)
}

fn f32s<const N: usize>(b: &[u8]) -> [f32; N] {
    std::array::from_fn(|i| {
        f32::from_le_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]])
    })
}

fn decode_fields(mask: u16, payload: &[u8]) -> Output {
    let mut out = Output {
        mask,
        ..Output::default()
    };
    let mut at = 0;
    for (bit, size) in GROUP1_SIZES.iter().enumerate() {
        let f = 1u16 << bit;
        if mask & f == 0 {
            continue;
        }
        let b = &payload[at..at + size];
        match f {
            field::TIME_STARTUP => {
                out.time_startup_ns = Some(u64::from_le_bytes([
                    b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7],
                ]));
            }
            field::YPR => out.ypr_deg = Some(f32s::<3>(b)),
            field::QUATERNION => out.quaternion = Some(f32s::<4>(b)),
            field::ANGULAR_RATE => out.angular_rate = Some(f32s::<3>(b)),
            field::ACCEL => out.accel = Some(f32s::<3>(b)),
            field::MAG_PRES => {
                let v = f32s::<5>(b);
                out.mag_gauss = Some([v[0], v[1], v[2]]);
                out.temperature_c = Some(v[3]);
                out.pressure_kpa = Some(v[4]);
            }
            _ => {}
        }
        at += size;
    }
    out
}

/// Encodes a group 1 packet with the fields of `out.mask` that this module knows (the others
/// must not be in the mask).
pub fn encode(out: &Output) -> Vec<u8> {
    let mut v = vec![SYNC, 0x01];
    v.extend_from_slice(&out.mask.to_le_bytes());
    let put = |v: &mut Vec<u8>, xs: &[f32]| {
        for x in xs {
            v.extend_from_slice(&x.to_le_bytes());
        }
    };
    let m = out.mask;
    if m & field::TIME_STARTUP != 0 {
        v.extend_from_slice(&out.time_startup_ns.unwrap_or(0).to_le_bytes());
    }
    if m & field::YPR != 0 {
        put(&mut v, &out.ypr_deg.unwrap_or_default());
    }
    if m & field::QUATERNION != 0 {
        put(&mut v, &out.quaternion.unwrap_or([0.0, 0.0, 0.0, 1.0]));
    }
    if m & field::ANGULAR_RATE != 0 {
        put(&mut v, &out.angular_rate.unwrap_or_default());
    }
    if m & field::ACCEL != 0 {
        put(&mut v, &out.accel.unwrap_or_default());
    }
    if m & field::MAG_PRES != 0 {
        put(&mut v, &out.mag_gauss.unwrap_or_default());
        put(
            &mut v,
            &[
                out.temperature_c.unwrap_or(0.0),
                out.pressure_kpa.unwrap_or(0.0),
            ],
        );
    }
    let crc = crc16(&v[1..]);
    v.extend_from_slice(&crc.to_be_bytes());
    v
}

/// An ASCII command with its checksum (XOR of the bytes between `$` and `*`), CR LF ended:
/// `command("VNWRG,75,1,1,01,0131")`.
pub fn command(body: &str) -> String {
    let x = body.bytes().fold(0u8, |a, b| a ^ b);
    format!("${body}*{x:02X}\r\n")
}

/// The body of an ASCII line (`$…*hh`) when its checksum is right (`XX` is accepted, as the
/// sensor does).
pub fn parse_command(line: &str) -> Option<&str> {
    let line = line.trim_end();
    let rest = line.strip_prefix('$')?;
    let (body, sum) = rest.rsplit_once('*')?;
    if sum == "XX" {
        return Some(body);
    }
    let want = u8::from_str_radix(sum, 16).ok()?;
    (body.bytes().fold(0u8, |a, b| a ^ b) == want).then_some(body)
}

/// The binary-output register command for group 1 `mask` at `800 / divisor` Hz on `port`:
/// `VNWRG,75,port,divisor,01,mask` (register 75 = binary output 1).
pub fn binary_output_command(port: u8, divisor: u16, mask: u16) -> String {
    command(&format!("VNWRG,75,{port},{divisor},01,{mask:04X}"))
}

/// Counters of the decoder.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeStats {
    /// Packets whose CRC did not match.
    pub crc_errors: u64,
    /// Packets with groups other than group 1.
    pub unsupported: u64,
    /// Bytes skipped looking for a packet.
    pub skipped: u64,
}

/// What the port carries: binary packets and ASCII replies (`$VN…`) interleaved.
#[derive(Debug, Clone, PartialEq)]
pub enum Frame {
    /// A binary output packet.
    Binary(Output),
    /// An ASCII line, its checksum checked, without `$`, `*hh` and CR LF.
    Ascii(String),
}

/// A streaming decoder of VN binary packets and ASCII replies; resynchronises on the sync byte.
#[derive(Debug, Default)]
pub struct Decoder {
    /// Counters.
    pub stats: DecodeStats,
}

impl tokio_util::codec::Decoder for Decoder {
    type Item = Frame;
    type Error = std::io::Error;

    fn decode(&mut self, buf: &mut BytesMut) -> Result<Option<Frame>, std::io::Error> {
        loop {
            let Some(start) = buf.iter().position(|&b| b == SYNC || b == b'$') else {
                self.stats.skipped += buf.len() as u64;
                buf.clear();
                return Ok(None);
            };
            if start > 0 {
                self.stats.skipped += start as u64;
                buf.advance(start);
            }
            if buf[0] == b'$' {
                let Some(end) = buf.iter().position(|&b| b == b'\n') else {
                    if buf.len() > 256 {
                        self.stats.skipped += 1;
                        buf.advance(1);
                        continue;
                    }
                    return Ok(None);
                };
                let line = buf.split_to(end + 1);
                match std::str::from_utf8(&line).ok().and_then(parse_command) {
                    Some(body) => return Ok(Some(Frame::Ascii(body.to_string()))),
                    None => {
                        self.stats.skipped += line.len() as u64;
                        continue;
                    }
                }
            }
            if buf.len() < 4 {
                return Ok(None);
            }
            if buf[1] != 0x01 {
                // Groups other than group 1 alone (or garbage that starts with 0xFA).
                self.stats.unsupported += 1;
                buf.advance(1);
                continue;
            }
            let mask = u16::from_le_bytes([buf[2], buf[3]]);
            let Some(n) = payload_len(mask) else {
                self.stats.unsupported += 1;
                buf.advance(1);
                continue;
            };
            let total = 4 + n + 2;
            if buf.len() < total {
                return Ok(None);
            }
            if crc16(&buf[1..total]) != 0 {
                self.stats.crc_errors += 1;
                buf.advance(1);
                continue;
            }
            let out = decode_fields(mask, &buf[4..4 + n]);
            buf.advance(total);
            return Ok(Some(Frame::Binary(out)));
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
    fn the_manuals_examples() {
        // Example case 1: group 1, YawPitchRoll.
        let bytes = hex("FA 01 08 00 93 50 2E 42 83 3E F1 3F 48 B5 04 BB 92 88");
        let mut d = Decoder::default();
        let Some(Frame::Binary(o)) = d.decode(&mut BytesMut::from(&bytes[..])).unwrap() else {
            panic!("no packet");
        };
        let [y, p, r] = o.ypr_deg.unwrap();
        assert!((y - 43.578686).abs() < 1e-5 && (p - 1.8847202).abs() < 1e-6);
        assert!((r + 2.0249654e-3).abs() < 1e-9);
        assert_eq!(encode(&o), bytes, "the encoder writes the same bytes");
        // Example case 2 (groups 1 and 3), with the group-3 mask its CRC needs (the manual prints
        // 0x0001): the CRC over everything after the sync byte and the CRC itself is zero.
        let ex2 = hex("FA 05 08 00 20 00 A4 15 02 42 4D DF EB 3F F6 1A 36 BE BF 2D A4 41 A8 3A");
        assert_eq!(crc16(&ex2[1..]), 0);
        // Not group 1 alone: skipped as unsupported, not mistaken.
        let mut buf = BytesMut::from(&ex2[..]);
        assert!(d.decode(&mut buf).unwrap().is_none());
        assert!(d.stats.unsupported >= 1);
    }

    #[test]
    fn ascii_commands_have_their_checksum() {
        let c = binary_output_command(1, 1, 0x0131);
        assert!(c.starts_with("$VNWRG,75,1,1,01,0131*"), "{c}");
        assert_eq!(parse_command(&c), Some("VNWRG,75,1,1,01,0131"));
        assert_eq!(
            parse_command("$VNWRG,75,1,1,01,0131*XX"),
            Some("VNWRG,75,1,1,01,0131")
        );
        assert_eq!(parse_command("$VNWRG,75,1,1,01,0131*00"), None);
        // NMEA-style XOR: "$VNRRG,01*XX" has a known sum.
        assert_eq!(command("VNRRG,01"), "$VNRRG,01*72\r\n");
    }

    #[test]
    fn binary_and_ascii_interleaved_with_garbage_and_a_bad_crc() {
        let sample = Output {
            mask: field::TIME_STARTUP | field::QUATERNION | field::ANGULAR_RATE | field::ACCEL,
            time_startup_ns: Some(123_456_789),
            quaternion: Some([0.0, 0.0, 0.0, 1.0]),
            angular_rate: Some([0.1, -0.2, 0.3]),
            accel: Some([0.0, 0.0, -9.81]),
            ..Output::default()
        };
        let good = encode(&sample);
        assert_eq!(
            good.len(),
            4 + 8 + 16 + 12 + 12 + 2,
            "54 bytes, as the note says"
        );
        let mut bad = good.clone();
        bad[20] ^= 1;
        let mut stream = vec![0x01, 0x02, 0xFA];
        stream.extend_from_slice(&bad);
        stream.extend_from_slice(command("VNWRG,75,1,1,01,0131").as_bytes());
        stream.extend_from_slice(&good);
        let mut d = Decoder::default();
        // Fed 7 bytes at a time: frames split everywhere.
        let got = decode_all(&mut d, &stream, 7);
        assert_eq!(
            got,
            vec![
                Frame::Ascii("VNWRG,75,1,1,01,0131".into()),
                Frame::Binary(sample)
            ]
        );
        assert_eq!(d.stats.crc_errors, 1);
    }
}
