//! CRSF (Crossfire / ExpressLRS) receiver frames: RC channels (0x16) and link statistics (0x14),
//! sans-IO. `sync | len (type + payload + CRC) | type | payload | CRC-8/DVB-S2 over type+payload`.

pub(crate) mod session;

use bytes::{Buf, BytesMut};

/// The sync byte towards the flight controller.
pub const SYNC: u8 = 0xC8;
/// Frame type: RC channels packed.
pub const RC_CHANNELS: u8 = 0x16;
/// Frame type: link statistics.
pub const LINK_STATISTICS: u8 = 0x14;

/// CRC-8/DVB-S2 (poly 0xD5).
pub fn crc8(data: &[u8]) -> u8 {
    const CRC: crc::Crc<u8> = crc::Crc::<u8>::new(&crc::CRC_8_DVB_S2);
    CRC.checksum(data)
}

/// A channel value (172–1811) as microseconds: 992 ↔ 1500 µs, 5/8 µs per step.
pub fn to_us(v: u16) -> f64 {
    (f64::from(v) - 992.0) * 5.0 / 8.0 + 1500.0
}

/// A channel value as a stick position −1…1 (172 ↔ −1, 992 ↔ 0, 1811 ↔ +1).
pub fn to_unit(v: u16) -> f64 {
    ((f64::from(v) - 992.0) / 819.5).clamp(-1.0, 1.0)
}

/// The link statistics the failsafe uses.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStatistics {
    /// Uplink RSSI, antenna 1, −dBm.
    pub uplink_rssi_1: u8,
    /// Uplink RSSI, antenna 2, −dBm.
    pub uplink_rssi_2: u8,
    /// Uplink link quality, %.
    pub uplink_link_quality: u8,
    /// Uplink SNR, dB.
    pub uplink_snr: i8,
    /// Active antenna.
    pub active_antenna: u8,
    /// RF mode.
    pub rf_mode: u8,
    /// Uplink TX power (enumerated).
    pub uplink_tx_power: u8,
    /// Downlink RSSI, −dBm.
    pub downlink_rssi: u8,
    /// Downlink link quality, %.
    pub downlink_link_quality: u8,
    /// Downlink SNR, dB.
    pub downlink_snr: i8,
}

/// A decoded frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Frame {
    /// Sixteen 11-bit channels.
    Channels([u16; 16]),
    /// Link statistics.
    Link(LinkStatistics),
    /// Another frame type, passed over.
    Other(u8),
}

/// Packs 16 channels of 11 bits, LSB first, into 22 bytes.
pub fn pack_channels(ch: &[u16; 16]) -> [u8; 22] {
    let mut out = [0u8; 22];
    let (mut acc, mut bits, mut at) = (0u32, 0, 0);
    for &c in ch {
        acc |= u32::from(c & 0x7FF) << bits;
        bits += 11;
        while bits >= 8 {
            out[at] = (acc & 0xFF) as u8;
            at += 1;
            acc >>= 8;
            bits -= 8;
        }
    }
    out
}

/// Unpacks 22 bytes into 16 channels of 11 bits.
pub fn unpack_channels(b: &[u8; 22]) -> [u16; 16] {
    let mut out = [0u16; 16];
    let (mut acc, mut bits, mut at) = (0u32, 0, 0);
    for o in &mut out {
        while bits < 11 {
            acc |= u32::from(b[at]) << bits;
            at += 1;
            bits += 8;
        }
        *o = (acc & 0x7FF) as u16;
        acc >>= 11;
        bits -= 11;
    }
    out
}

/// A frame of `kind` with `payload`, for emulators and tests.
pub fn frame(kind: u8, payload: &[u8]) -> Vec<u8> {
    let mut v = vec![SYNC, (payload.len() + 2) as u8, kind];
    v.extend_from_slice(payload);
    let c = crc8(&v[2..]);
    v.push(c);
    v
}

/// An RC channels frame.
pub fn channels_frame(ch: &[u16; 16]) -> Vec<u8> {
    frame(RC_CHANNELS, &pack_channels(ch))
}

/// A link statistics frame.
pub fn link_frame(l: &LinkStatistics) -> Vec<u8> {
    frame(
        LINK_STATISTICS,
        &[
            l.uplink_rssi_1,
            l.uplink_rssi_2,
            l.uplink_link_quality,
            l.uplink_snr as u8,
            l.active_antenna,
            l.rf_mode,
            l.uplink_tx_power,
            l.downlink_rssi,
            l.downlink_link_quality,
            l.downlink_snr as u8,
        ],
    )
}

/// Counters of the decoder.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeStats {
    /// Frames whose CRC did not match.
    pub crc_errors: u64,
    /// Bytes skipped looking for a frame.
    pub skipped: u64,
}

/// A streaming CRSF decoder. Any byte may start a frame (sync 0xC8, 0x00 or a device address are
/// all legal), so it tries each position and keeps only frames whose length and CRC check.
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
            if buf.len() < 2 {
                return Ok(None);
            }
            let len = usize::from(buf[1]);
            let sync_ok = matches!(buf[0], SYNC | 0x00 | 0xEA | 0xEE);
            if !sync_ok || !(2..=62).contains(&len) {
                self.stats.skipped += 1;
                buf.advance(1);
                continue;
            }
            let total = 2 + len;
            if buf.len() < total {
                return Ok(None);
            }
            if crc8(&buf[2..total - 1]) != buf[total - 1] {
                self.stats.crc_errors += 1;
                buf.advance(1);
                continue;
            }
            let kind = buf[2];
            let p = &buf[3..total - 1];
            let f = match (kind, p.len()) {
                (RC_CHANNELS, 22) => {
                    let mut b = [0u8; 22];
                    b.copy_from_slice(p);
                    Frame::Channels(unpack_channels(&b))
                }
                (LINK_STATISTICS, 10) => Frame::Link(LinkStatistics {
                    uplink_rssi_1: p[0],
                    uplink_rssi_2: p[1],
                    uplink_link_quality: p[2],
                    uplink_snr: p[3] as i8,
                    active_antenna: p[4],
                    rf_mode: p[5],
                    uplink_tx_power: p[6],
                    downlink_rssi: p[7],
                    downlink_link_quality: p[8],
                    downlink_snr: p[9] as i8,
                }),
                (k, _) => Frame::Other(k),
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
    use tokio_util::codec::Decoder as _;

    #[test]
    fn the_spec_vectors() {
        let centre =
            hex("c8 18 16 e0 03 1f f8 c0 07 3e f0 81 0f 7c e0 03 1f f8 c0 07 3e f0 81 0f 7c ad");
        assert_eq!(channels_frame(&[992; 16]), centre);
        let mut d = Decoder::default();
        assert_eq!(
            d.decode(&mut BytesMut::from(&centre[..])).unwrap(),
            Some(Frame::Channels([992; 16]))
        );
        let link = hex("C8 0C 14 41 42 62 F9 01 03 05 46 63 F7 EB");
        let Some(Frame::Link(l)) = d.decode(&mut BytesMut::from(&link[..])).unwrap() else {
            panic!("no link statistics");
        };
        assert_eq!(l.uplink_link_quality, 0x62);
        assert_eq!(link_frame(&l), link);
        assert_eq!(to_us(992), 1500.0);
        assert_eq!(to_us(172), 987.5);
        assert!((to_unit(1811) - 819.0 / 819.5).abs() < 1e-12 && to_unit(2000) == 1.0);
    }

    #[test]
    fn channels_round_trip_and_the_decoder_survives_noise() {
        let ch: [u16; 16] = std::array::from_fn(|i| 172 + 100 * i as u16);
        assert_eq!(unpack_channels(&pack_channels(&ch)), ch);
        let good = channels_frame(&ch);
        let mut bad = good.clone();
        bad[10] ^= 0x01;
        let mut stream = vec![0xC8, 0x70, 0x00, 0x55];
        stream.extend_from_slice(&bad);
        stream.extend_from_slice(&good);
        let mut d = Decoder::default();
        // Fed 1 byte at a time: frames split everywhere.
        let got = decode_all(&mut d, &stream, 1);
        assert_eq!(got, vec![Frame::Channels(ch)]);
        assert!(d.stats.crc_errors >= 1);
    }
}
