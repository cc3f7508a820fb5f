//! NMEA 0183, the GNSS fallback: GGA (fix, position, altitude) and RMC (speed and course),
//! sentences checked by their XOR checksum, sans-IO.

pub(crate) mod session;

use bytes::{Buf, BytesMut};

/// The XOR of the bytes between `$` and `*`.
pub fn checksum(body: &str) -> u8 {
    body.bytes().fold(0, |a, b| a ^ b)
}

/// A sentence's body (between `$` and `*`) when its checksum is right.
pub fn parse_sentence(line: &str) -> Option<&str> {
    let line = line.trim_end();
    let rest = line.strip_prefix('$')?;
    let (body, sum) = rest.rsplit_once('*')?;
    let want = u8::from_str_radix(sum, 16).ok()?;
    (checksum(body) == want).then_some(body)
}

/// `ddmm.mmmm` (or `dddmm.mmmm`) and a hemisphere as signed degrees.
fn coordinate(v: &str, hemisphere: &str) -> Option<f64> {
    let dot = v.find('.').unwrap_or(v.len());
    if dot < 3 {
        return None;
    }
    let deg: f64 = v[..dot - 2].parse().ok()?;
    let min: f64 = v[dot - 2..].parse().ok()?;
    if !(0.0..60.0).contains(&min) {
        return None;
    }
    let d = deg + min / 60.0;
    match hemisphere {
        "N" | "E" => Some(d),
        "S" | "W" => Some(-d),
        _ => None,
    }
}

/// GGA: the fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gga {
    /// Latitude, degrees.
    pub lat: f64,
    /// Longitude, degrees.
    pub lon: f64,
    /// Fix quality (0 none, 1 GPS, 2 DGPS, 4 RTK fixed, 5 RTK float).
    pub quality: u8,
    /// Satellites used.
    pub satellites: u8,
    /// Horizontal dilution of precision.
    pub hdop: f64,
    /// Altitude above mean sea level, m.
    pub alt_msl: f64,
}

/// RMC: speed and course over ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rmc {
    /// The fix is valid (`A`).
    pub valid: bool,
    /// Speed over ground, m/s.
    pub speed: f64,
    /// Course over ground, degrees from true north (`None` when not given).
    pub course: Option<f64>,
}

/// A parsed sentence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sentence {
    /// GGA.
    Gga(Gga),
    /// RMC.
    Rmc(Rmc),
    /// Another sentence (VTG, GSA, …), passed over.
    Other,
}

/// Parses a checked sentence body (`GPGGA,…`).
pub fn parse(body: &str) -> Option<Sentence> {
    let f: Vec<&str> = body.split(',').collect();
    let kind = f.first()?.get(2..)?;
    match kind {
        "GGA" if f.len() >= 10 => {
            let quality: u8 = f[6].parse().ok()?;
            Some(Sentence::Gga(Gga {
                lat: coordinate(f[2], f[3])?,
                lon: coordinate(f[4], f[5])?,
                quality,
                satellites: f[7].parse().unwrap_or(0),
                hdop: f[8].parse().unwrap_or(f64::NAN),
                alt_msl: f[9].parse().ok()?,
            }))
        }
        "RMC" if f.len() >= 9 => Some(Sentence::Rmc(Rmc {
            valid: f[2] == "A",
            speed: f[7].parse::<f64>().unwrap_or(0.0) * 0.514_444,
            course: f[8].parse().ok(),
        })),
        _ => Some(Sentence::Other),
    }
}

/// A streaming decoder of sentences; lines with a bad checksum are counted and skipped.
#[derive(Debug, Default)]
pub struct Decoder {
    /// Lines with a bad checksum or unreadable fields.
    pub bad: u64,
}

impl tokio_util::codec::Decoder for Decoder {
    type Item = Sentence;
    type Error = std::io::Error;

    fn decode(&mut self, buf: &mut BytesMut) -> Result<Option<Sentence>, std::io::Error> {
        loop {
            let Some(start) = buf.iter().position(|&b| b == b'$') else {
                buf.clear();
                return Ok(None);
            };
            buf.advance(start);
            let Some(end) = buf.iter().position(|&b| b == b'\n') else {
                if buf.len() > 128 {
                    buf.advance(1);
                    self.bad += 1;
                    continue;
                }
                return Ok(None);
            };
            let line = buf.split_to(end + 1);
            let parsed = std::str::from_utf8(&line)
                .ok()
                .and_then(parse_sentence)
                .and_then(parse);
            match parsed {
                Some(s) => return Ok(Some(s)),
                None => self.bad += 1,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;
    use tokio_util::codec::Decoder as _;

    #[test]
    fn the_receiver_description_sentences() {
        let gga = "$GPGGA,092725.00,4717.11399,N,00833.91590,E,1,08,1.01,499.6,M,48.0,M,,*5B";
        let Some(Sentence::Gga(g)) = parse_sentence(gga).and_then(parse) else {
            panic!("GGA");
        };
        assert!((g.lat - 47.285_233).abs() < 1e-6 && (g.lon - 8.565_265).abs() < 1e-6);
        assert_eq!((g.quality, g.satellites), (1, 8));
        assert_eq!(g.alt_msl, 499.6);
        let rmc = "$GPRMC,083559.00,A,4717.11437,N,00833.91522,E,0.004,77.52,091202,,,A*57";
        let Some(Sentence::Rmc(r)) = parse_sentence(rmc).and_then(parse) else {
            panic!("RMC");
        };
        assert!(r.valid && (r.speed - 0.004 * 0.514_444).abs() < 1e-9);
        assert_eq!(r.course, Some(77.52));
        assert!(parse_sentence("$GPVTG,77.52,T,,M,0.004,N,0.008,K,A*06").is_some());
        let real = "$GPGGA,000512.00,4910.9588,N,12254.6560,W,1,8,01.1,-00015,M,,M,,0000*5C";
        let Some(Sentence::Gga(g)) = parse_sentence(real).and_then(parse) else {
            panic!("real-log GGA");
        };
        assert!(g.lon < -122.9 && g.alt_msl == -15.0);
        // A changed character fails the checksum.
        assert!(parse_sentence(&gga.replace("499.6", "499.7")).is_none());
    }

    #[test]
    fn the_decoder_skips_bad_lines_and_binary() {
        let mut bytes = vec![0xB5, 0x62, 0x01, 0x07];
        bytes.extend_from_slice(b"$GPGGA,garbage*00\r\n");
        bytes.extend_from_slice(
            b"$GPGGA,092725.00,4717.11399,N,00833.91590,E,1,08,1.01,499.6,M,48.0,M,,*5B\r\n",
        );
        let mut d = Decoder::default();
        let mut buf = BytesMut::from(&bytes[..]);
        assert!(matches!(
            d.decode(&mut buf).unwrap(),
            Some(Sentence::Gga(_))
        ));
        assert_eq!(d.bad, 1);
    }
}
