//! The serial codecs for the fuzz targets (`fuzz/`) and their regression tests: bytes in chunks
//! of any size into a decoder, which must never panic, never fail, and never hold more than a
//! frame's worth of bytes; what it decodes is then used as the driver uses it.

use bytes::BytesMut;

/// Which codec.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Codec {
    /// DYNAMIXEL Protocol 2.0 status packets.
    Dxl,
    /// Maestro compact-protocol commands (the emulator's side).
    Maestro,
    /// VN-100 binary and ASCII output.
    Vn,
    /// u-blox UBX.
    Ubx,
    /// CRSF.
    Crsf,
    /// NMEA 0183.
    Nmea,
    /// SBUS.
    Sbus,
    /// Feetech STS.
    Sts,
    /// VESC UART.
    Vesc,
}

/// Every codec.
pub const CODECS: [Codec; 9] = [
    Codec::Dxl,
    Codec::Maestro,
    Codec::Vn,
    Codec::Ubx,
    Codec::Crsf,
    Codec::Nmea,
    Codec::Sbus,
    Codec::Sts,
    Codec::Vesc,
];

/// The most a decoder may hold undecoded: the longest frame of any of the protocols (UBX: a
/// 16-bit length, plus header and checksum).
const MAX_HELD: usize = 65_535 + 8;

fn run<D: tokio_util::codec::Decoder>(mut d: D, data: &[u8], mut seen: impl FnMut(D::Item))
where
    D::Error: std::fmt::Debug,
{
    let Some((&chunk, stream)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(chunk % 64) + 1;
    let mut buf = BytesMut::new();
    for c in stream.chunks(chunk) {
        buf.extend_from_slice(c);
        loop {
            match d.decode(&mut buf) {
                Ok(Some(item)) => seen(item),
                Ok(None) => break,
                Err(e) => panic!("a decoder failed instead of resynchronising: {e:?}"),
            }
        }
        assert!(buf.len() <= MAX_HELD, "{} bytes held", buf.len());
    }
}

/// Feeds `data` (first byte: the chunk size) to `codec`'s decoder.
///
/// # Panics
/// When the decoder breaks its contract (the fuzzer's finding).
pub fn decode(codec: Codec, data: &[u8]) {
    use super::*;
    match codec {
        Codec::Dxl => run(dxl::Decoder::default(), data, |p| {
            let _ = (p.error(), p.data_i32());
        }),
        Codec::Maestro => {
            let mut p = maestro::Parser::default();
            for c in data.chunks(7) {
                let _ = p.push(c);
            }
        }
        Codec::Vn => run(vn::Decoder::default(), data, |f| {
            let _ = format!("{f:?}");
        }),
        Codec::Ubx => run(ubx::Decoder::default(), data, |f| {
            // As the driver reads a NAV-PVT.
            let _ = ubx::NavPvt::parse(&f.payload);
        }),
        Codec::Crsf => run(crsf::Decoder::default(), data, |f| {
            let _ = format!("{f:?}");
        }),
        Codec::Nmea => run(nmea::Decoder::default(), data, |s| {
            let _ = format!("{s:?}");
        }),
        Codec::Sbus => run(sbus::Decoder::default(), data, |f| {
            let _ = format!("{f:?}");
        }),
        Codec::Sts => run(sts::Decoder::default(), data, |p| {
            let _ = format!("{p:?}");
        }),
        Codec::Vesc => run(vesc::Decoder::default(), data, |p| {
            let _ = p.len();
        }),
    }
}
