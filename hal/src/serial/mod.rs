//! The serial backend: one sans-IO codec per device protocol (encode; a streaming decoder that
//! resynchronises after garbage and counts what it skipped), tested against the manufacturers'
//! vectors.
//!
//! | role | device | module |
//! |---|---|---|
//! | linkage servos | DYNAMIXEL X series, Protocol 2.0 | [`dxl`] |
//! | ESCs, battery voltage | Pololu Maestro, compact protocol | [`maestro`] |
//! | IMUs (both parts), baro, mag | VectorNav VN-100 binary output | [`vn`] |
//! | GNSS | u-blox UBX NAV-PVT | [`ubx`] |
//! | RC | CRSF (ExpressLRS) | [`crsf`] |
//!
//! Alternatives, codecs tested against their vectors: Feetech STS servos ([`sts`]), VESC ESCs
//! ([`vesc`]), NMEA 0183 GNSS ([`nmea`], the driver's fallback when a receiver does not answer
//! UBX), SBUS receivers ([`sbus`], `[hal.serial.rc] protocol = "sbus"`).
//!
//! [`driver`] runs each codec in a tokio task on its port and gives the flight thread a
//! [`SerialHal`]; [`health`] counts what every driver sees.

pub mod crsf;
pub mod driver;
pub mod dxl;
pub mod health;
pub mod maestro;
pub mod nmea;
pub mod sbus;
pub mod sts;
pub mod ubx;
pub mod vesc;
pub mod vn;

pub mod fuzzing;

pub use driver::SerialHal;

/// Helpers of the codec tests.
#[cfg(test)]
pub(crate) mod test_util {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

    /// Bytes from hex text (`"FF FF FD 00"`).
    pub fn hex(s: &str) -> Vec<u8> {
        s.split_whitespace()
            .map(|b| u8::from_str_radix(b, 16).unwrap())
            .collect()
    }

    /// Every item `d` decodes from `stream` fed `chunk` bytes at a time.
    pub fn decode_all<D>(d: &mut D, stream: &[u8], chunk: usize) -> Vec<D::Item>
    where
        D: tokio_util::codec::Decoder,
        D::Error: std::fmt::Debug,
    {
        let mut buf = bytes::BytesMut::new();
        let mut got = Vec::new();
        for c in stream.chunks(chunk.max(1)) {
            buf.extend_from_slice(c);
            while let Some(f) = d.decode(&mut buf).unwrap() {
                got.push(f);
            }
        }
        got
    }
}
