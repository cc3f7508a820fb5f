//! u-blox UBX: framing with the 8-bit Fletcher checksum, NAV-PVT, and the configuration messages
//! the driver sends at start-up (CFG-PRT for the baud rate, CFG-MSG, CFG-RATE), sans-IO.
//!
//! `B5 62 | class | id | len u16le | payload | CK_A CK_B`, the checksum over class…payload.

pub(crate) mod session;

use bytes::{Buf, BytesMut};

/// NAV-PVT (class 0x01, id 0x07).
pub const NAV_PVT: (u8, u8) = (0x01, 0x07);
/// CFG-PRT.
pub const CFG_PRT: (u8, u8) = (0x06, 0x00);
/// CFG-MSG.
pub const CFG_MSG: (u8, u8) = (0x06, 0x01);
/// CFG-RATE.
pub const CFG_RATE: (u8, u8) = (0x06, 0x08);
/// ACK-ACK.
pub const ACK_ACK: (u8, u8) = (0x05, 0x01);
/// ACK-NAK.
pub const ACK_NAK: (u8, u8) = (0x05, 0x00);
/// MON-VER.
pub const MON_VER: (u8, u8) = (0x0A, 0x04);

/// The 8-bit Fletcher checksum (CK_A, CK_B).
pub fn checksum(data: &[u8]) -> [u8; 2] {
    let (mut a, mut b) = (0u8, 0u8);
    for &x in data {
        a = a.wrapping_add(x);
        b = b.wrapping_add(a);
    }
    [a, b]
}

/// One UBX frame.
pub fn frame(class: u8, id: u8, payload: &[u8]) -> Vec<u8> {
    let mut v = Vec::with_capacity(payload.len() + 8);
    v.extend_from_slice(&[0xB5, 0x62, class, id]);
    v.extend_from_slice(&(payload.len() as u16).to_le_bytes());
    v.extend_from_slice(payload);
    let ck = checksum(&v[2..]);
    v.extend_from_slice(&ck);
    v
}

/// A poll (empty payload) of a message.
pub fn poll(msg: (u8, u8)) -> Vec<u8> {
    frame(msg.0, msg.1, &[])
}

/// CFG-MSG: output `msg` on the current port at `rate` per navigation solution (M8 form).
pub fn cfg_msg(msg: (u8, u8), rate: u8) -> Vec<u8> {
    frame(CFG_MSG.0, CFG_MSG.1, &[msg.0, msg.1, rate])
}

/// CFG-RATE: a navigation solution every `period_ms`, one measurement per solution, GPS time.
pub fn cfg_rate(period_ms: u16) -> Vec<u8> {
    let p = period_ms.to_le_bytes();
    frame(
        CFG_RATE.0,
        CFG_RATE.1,
        &[p[0], p[1], 0x01, 0x00, 0x01, 0x00],
    )
}

/// CFG-PRT for UART1: 8N1 at `baud`, UBX in, UBX out (NMEA off).
pub fn cfg_prt_uart(baud: u32) -> Vec<u8> {
    let mut p = [0u8; 20];
    p[0] = 1; // port UART1
    p[4..8].copy_from_slice(&0x0000_08C0u32.to_le_bytes()); // 8 bits, no parity, 1 stop
    p[8..12].copy_from_slice(&baud.to_le_bytes());
    p[12..14].copy_from_slice(&1u16.to_le_bytes()); // in: UBX
    p[14..16].copy_from_slice(&1u16.to_le_bytes()); // out: UBX
    frame(CFG_PRT.0, CFG_PRT.1, &p)
}

/// The fields of NAV-PVT a flight stack uses.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NavPvt {
    /// GPS time of week, ms.
    pub itow_ms: u32,
    /// UTC date and time (year, month, day, hour, minute, second) and the validity flags.
    pub utc: (u16, u8, u8, u8, u8, u8),
    /// `valid` flags (bit 0 date, bit 1 time, bit 2 fully resolved).
    pub valid: u8,
    /// Fix type (0 none, 2 2-D, 3 3-D, 4 GNSS + dead reckoning, 5 time only).
    pub fix_type: u8,
    /// `flags` (bit 0 gnssFixOK; bits 6–7 carrier solution: 1 float, 2 fixed RTK).
    pub flags: u8,
    /// Satellites used.
    pub num_sv: u8,
    /// Longitude, 1e-7 degree.
    pub lon: i32,
    /// Latitude, 1e-7 degree.
    pub lat: i32,
    /// Height above the ellipsoid, mm.
    pub height_mm: i32,
    /// Height above mean sea level, mm.
    pub hmsl_mm: i32,
    /// Horizontal accuracy, mm.
    pub h_acc_mm: u32,
    /// Vertical accuracy, mm.
    pub v_acc_mm: u32,
    /// Velocity north, east, down, mm/s.
    pub vel_ned_mm_s: [i32; 3],
    /// Speed accuracy, mm/s.
    pub s_acc_mm_s: u32,
    /// Position DOP × 100.
    pub pdop: u16,
}

impl NavPvt {
    /// Whether the receiver says the fix is good and 3-D.
    pub fn fix_ok(&self) -> bool {
        self.flags & 1 != 0 && matches!(self.fix_type, 3 | 4)
    }

    /// The 92-byte payload.
    pub fn payload(&self) -> [u8; 92] {
        let mut p = [0u8; 92];
        p[0..4].copy_from_slice(&self.itow_ms.to_le_bytes());
        p[4..6].copy_from_slice(&self.utc.0.to_le_bytes());
        p[6] = self.utc.1;
        p[7] = self.utc.2;
        p[8] = self.utc.3;
        p[9] = self.utc.4;
        p[10] = self.utc.5;
        p[11] = self.valid;
        p[20] = self.fix_type;
        p[21] = self.flags;
        p[23] = self.num_sv;
        p[24..28].copy_from_slice(&self.lon.to_le_bytes());
        p[28..32].copy_from_slice(&self.lat.to_le_bytes());
        p[32..36].copy_from_slice(&self.height_mm.to_le_bytes());
        p[36..40].copy_from_slice(&self.hmsl_mm.to_le_bytes());
        p[40..44].copy_from_slice(&self.h_acc_mm.to_le_bytes());
        p[44..48].copy_from_slice(&self.v_acc_mm.to_le_bytes());
        for (i, v) in self.vel_ned_mm_s.iter().enumerate() {
            p[48 + 4 * i..52 + 4 * i].copy_from_slice(&v.to_le_bytes());
        }
        p[68..72].copy_from_slice(&self.s_acc_mm_s.to_le_bytes());
        p[76..78].copy_from_slice(&self.pdop.to_le_bytes());
        p
    }

    /// Parses a NAV-PVT payload (92 bytes).
    pub fn parse(p: &[u8]) -> Option<Self> {
        if p.len() < 92 {
            return None;
        }
        let u4 = |i: usize| u32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]]);
        let i4 = |i: usize| i32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]]);
        Some(Self {
            itow_ms: u4(0),
            utc: (
                u16::from_le_bytes([p[4], p[5]]),
                p[6],
                p[7],
                p[8],
                p[9],
                p[10],
            ),
            valid: p[11],
            fix_type: p[20],
            flags: p[21],
            num_sv: p[23],
            lon: i4(24),
            lat: i4(28),
            height_mm: i4(32),
            hmsl_mm: i4(36),
            h_acc_mm: u4(40),
            v_acc_mm: u4(44),
            vel_ned_mm_s: [i4(48), i4(52), i4(56)],
            s_acc_mm_s: u4(68),
            pdop: u16::from_le_bytes([p[76], p[77]]),
        })
    }
}

/// A decoded frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// Class.
    pub class: u8,
    /// Id.
    pub id: u8,
    /// Payload.
    pub payload: Vec<u8>,
}

/// Counters of the decoder.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeStats {
    /// Frames whose checksum did not match.
    pub checksum_errors: u64,
    /// Bytes skipped looking for a frame (NMEA among them).
    pub skipped: u64,
}

const MAX_PAYLOAD: usize = 1024;

/// A streaming UBX decoder; resynchronises on the `B5 62` preamble.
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
            let Some(start) = buf.windows(2).position(|w| w == [0xB5, 0x62]) else {
                let keep = usize::from(buf.last() == Some(&0xB5));
                let drop = buf.len() - keep;
                self.stats.skipped += drop as u64;
                buf.advance(drop);
                return Ok(None);
            };
            if start > 0 {
                self.stats.skipped += start as u64;
                buf.advance(start);
            }
            if buf.len() < 6 {
                return Ok(None);
            }
            let len = usize::from(u16::from_le_bytes([buf[4], buf[5]]));
            if len > MAX_PAYLOAD {
                self.stats.skipped += 1;
                buf.advance(1);
                continue;
            }
            let total = 6 + len + 2;
            if buf.len() < total {
                return Ok(None);
            }
            if checksum(&buf[2..total - 2]) != [buf[total - 2], buf[total - 1]] {
                self.stats.checksum_errors += 1;
                buf.advance(1);
                continue;
            }
            let f = Frame {
                class: buf[2],
                id: buf[3],
                payload: buf[6..6 + len].to_vec(),
            };
            buf.advance(total);
            return Ok(Some(f));
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;
    use crate::serial::test_util::{decode_all, hex};

    #[test]
    fn the_receiver_description_vectors() {
        assert_eq!(poll(NAV_PVT), hex("B5 62 01 07 00 00 08 19"));
        assert_eq!(poll(MON_VER), hex("B5 62 0A 04 00 00 0E 34"));
        assert_eq!(cfg_msg(NAV_PVT, 1), hex("B5 62 06 01 03 00 01 07 01 13 51"));
        assert_eq!(
            cfg_rate(100),
            hex("B5 62 06 08 06 00 64 00 01 00 01 00 7A 12")
        );
    }

    #[test]
    fn nav_pvt_round_trips_through_nmea_noise_and_a_bad_checksum() {
        let pvt = NavPvt {
            itow_ms: 345_600_000,
            utc: (2026, 12, 13, 14, 5, 9),
            valid: 0x07,
            fix_type: 3,
            flags: 0x01,
            num_sv: 14,
            lon: 85_455_940,
            lat: 473_977_420,
            height_mm: 536_000,
            hmsl_mm: 488_000,
            h_acc_mm: 20,
            v_acc_mm: 40,
            vel_ned_mm_s: [1200, -300, 50],
            s_acc_mm_s: 100,
            pdop: 120,
        };
        let good = frame(NAV_PVT.0, NAV_PVT.1, &pvt.payload());
        assert_eq!(good.len(), 100);
        let mut bad = good.clone();
        bad[30] ^= 0x10;
        let mut stream =
            b"$GPGGA,092725.00,4717.11399,N,00833.91590,E,1,08,1.01,499.6,M,48.0,M,,*5B\r\n"
                .to_vec();
        stream.extend_from_slice(&bad);
        stream.extend_from_slice(&good);
        let mut d = Decoder::default();
        // Fed 13 bytes at a time: frames split everywhere.
        let got = decode_all(&mut d, &stream, 13);
        assert_eq!(got.len(), 1);
        assert_eq!((got[0].class, got[0].id), NAV_PVT);
        let back = NavPvt::parse(&got[0].payload).unwrap();
        assert_eq!(back, pvt);
        assert!(back.fix_ok());
        assert_eq!(d.stats.checksum_errors, 1);
    }
}
