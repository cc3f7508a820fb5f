//! Pololu Maestro, compact protocol: Set Target, Set Multiple Targets (Mini Maestro), Get
//! Position, Get Errors; and the command parser an emulator needs. Sans-IO.
//!
//! Command bytes have their top bit set; data bytes are 7-bit. Targets are in quarter
//! microseconds, sent as (low 7 bits, high 7 bits).

pub(crate) mod session;

/// Commands.
pub mod cmd {
    /// Set Target (ch, lo7, hi7).
    pub const SET_TARGET: u8 = 0x84;
    /// Get Position (ch) → 2 bytes, low first.
    pub const GET_POSITION: u8 = 0x90;
    /// Set Multiple Targets (count, first ch, (lo7, hi7)…).
    pub const SET_MULTIPLE_TARGETS: u8 = 0x9F;
    /// Get Errors → 2 bytes, low first; clears them.
    pub const GET_ERRORS: u8 = 0xA1;
    /// Go Home.
    pub const GO_HOME: u8 = 0xA2;
}

/// Error bits of Get Errors (Pololu's numbering).
pub mod error {
    /// Serial signal error (framing).
    pub const SERIAL_SIGNAL: u16 = 1 << 0;
    /// Serial overrun.
    pub const SERIAL_OVERRUN: u16 = 1 << 1;
    /// Serial RX buffer full.
    pub const SERIAL_BUFFER_FULL: u16 = 1 << 2;
    /// Serial CRC error.
    pub const SERIAL_CRC: u16 = 1 << 3;
    /// Serial protocol error.
    pub const SERIAL_PROTOCOL: u16 = 1 << 4;
    /// Serial timeout: no command within the configured time, outputs went home.
    pub const SERIAL_TIMEOUT: u16 = 1 << 5;
}

fn quarter_us(us: f64) -> u16 {
    if us.is_finite() {
        (us * 4.0).round().clamp(0.0, 16383.0) as u16
    } else {
        0
    }
}

fn seven_bit(v: u16) -> [u8; 2] {
    [(v & 0x7F) as u8, ((v >> 7) & 0x7F) as u8]
}

/// Set Target of channel `ch` to a pulse of `us` µs (0: no pulses).
pub fn set_target(ch: u8, us: f64) -> [u8; 4] {
    let [lo, hi] = seven_bit(quarter_us(us));
    [cmd::SET_TARGET, ch & 0x7F, lo, hi]
}

/// Set Multiple Targets: pulses of `us` µs on channels `first`, `first + 1`, ….
pub fn set_multiple_targets(first: u8, us: &[f64]) -> Vec<u8> {
    let mut out = Vec::with_capacity(3 + 2 * us.len());
    out.extend_from_slice(&[
        cmd::SET_MULTIPLE_TARGETS,
        us.len() as u8 & 0x7F,
        first & 0x7F,
    ]);
    for &u in us {
        out.extend_from_slice(&seven_bit(quarter_us(u)));
    }
    out
}

/// Get Position of channel `ch`.
pub fn get_position(ch: u8) -> [u8; 2] {
    [cmd::GET_POSITION, ch & 0x7F]
}

/// Get Errors.
pub fn get_errors() -> [u8; 1] {
    [cmd::GET_ERRORS]
}

/// The two-byte answer (low byte first) of Get Position or Get Errors.
pub fn reply_u16(bytes: [u8; 2]) -> u16 {
    u16::from_le_bytes(bytes)
}

/// A parsed command, as a Maestro (or its emulator) sees it.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Targets from a first channel, quarter µs.
    Targets {
        /// First channel.
        first: u8,
        /// Targets, quarter µs.
        quarter_us: Vec<u16>,
    },
    /// Get Position of a channel.
    GetPosition(u8),
    /// Get Errors.
    GetErrors,
    /// Go Home.
    GoHome,
}

/// A streaming parser of compact-protocol commands: a data byte where a command is due, or a
/// command byte inside one, is a protocol error (counted), as the Maestro counts it.
#[derive(Debug, Default)]
pub struct Parser {
    buf: Vec<u8>,
    /// Protocol errors seen.
    pub protocol_errors: u64,
}

impl Parser {
    /// Feeds bytes; returns the commands they complete.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Command> {
        let mut out = Vec::new();
        for &b in bytes {
            if b & 0x80 != 0 {
                if !self.buf.is_empty() {
                    self.protocol_errors += 1;
                }
                self.buf.clear();
                self.buf.push(b);
            } else if self.buf.is_empty() {
                self.protocol_errors += 1;
                continue;
            } else {
                self.buf.push(b);
            }
            if let Some(c) = self.complete() {
                out.push(c);
                self.buf.clear();
            }
        }
        // A lone command byte that needs no data completes at once.
        out
    }

    fn complete(&self) -> Option<Command> {
        let b = &self.buf;
        let v = |lo: u8, hi: u8| u16::from(lo) | (u16::from(hi) << 7);
        match b[0] {
            cmd::SET_TARGET if b.len() == 4 => Some(Command::Targets {
                first: b[1],
                quarter_us: vec![v(b[2], b[3])],
            }),
            cmd::SET_MULTIPLE_TARGETS if b.len() >= 3 && b.len() == 3 + 2 * usize::from(b[1]) => {
                Some(Command::Targets {
                    first: b[2],
                    quarter_us: b[3..].chunks(2).map(|c| v(c[0], c[1])).collect(),
                })
            }
            cmd::GET_POSITION if b.len() == 2 => Some(Command::GetPosition(b[1])),
            cmd::GET_ERRORS => Some(Command::GetErrors),
            cmd::GO_HOME => Some(Command::GoHome),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_users_guide_vectors() {
        assert_eq!(set_target(2, 1500.0), [0x84, 0x02, 0x70, 0x2E]);
        assert_eq!(
            set_multiple_targets(3, &[0.0, 1500.0]),
            vec![0x9F, 0x02, 0x03, 0x00, 0x00, 0x70, 0x2E]
        );
        assert_eq!(
            set_multiple_targets(0, &[1000.0; 4]),
            vec![
                0x9F, 0x04, 0x00, 0x20, 0x1F, 0x20, 0x1F, 0x20, 0x1F, 0x20, 0x1F
            ]
        );
        assert_eq!(get_position(5), [0x90, 0x05]);
        assert_eq!(reply_u16([0x70, 0x17]), 0x1770);
    }

    #[test]
    fn the_parser_reads_what_the_encoder_writes_and_counts_garbage() {
        let mut p = Parser::default();
        let mut bytes = vec![0x13, 0x20]; // data bytes where a command is due
        bytes.extend_from_slice(&set_multiple_targets(0, &[1000.0, 1250.0, 1500.0, 2000.0]));
        bytes.extend_from_slice(&[0x84, 0x01]); // cut short by the next command
        bytes.extend_from_slice(&get_errors());
        bytes.extend_from_slice(&get_position(7));
        let got = p.push(&bytes);
        assert_eq!(
            got,
            vec![
                Command::Targets {
                    first: 0,
                    quarter_us: vec![4000, 5000, 6000, 8000]
                },
                Command::GetErrors,
                Command::GetPosition(7),
            ]
        );
        assert_eq!(p.protocol_errors, 3);
        // Split anywhere: the same.
        let whole = set_multiple_targets(0, &[1100.0, 1200.0]);
        let mut p = Parser::default();
        assert!(p.push(&whole[..4]).is_empty());
        assert_eq!(p.push(&whole[4..]).len(), 1);
    }
}
