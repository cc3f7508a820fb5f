//! Framing, sans-IO: a received frame decoded into an [`Inbound`] (a message of the dialect, or a
//! command or mission item the dialect lacks, kept for an UNSUPPORTED answer and for routing),
//! and the resynchronising framer of byte streams (TCP, serial) that skips garbage at a bounded
//! cost per byte.

use super::*;

/// A frame as received (CRC-valid): a message of the dialect, or a command whose id the dialect
/// lacks (answered UNSUPPORTED, as the command protocol asks); with the frame as it came, for
/// routing.
// Lives briefly on the stack of the receive loop: boxing would allocate per frame.
#[allow(clippy::large_enum_variant)]
pub(in crate::link) enum Inbound {
    Message(MavHeader, MavMessage, mavlink::MAVLinkMessageRaw),
    UnknownCommand {
        header: MavHeader,
        command: u16,
        target: (u8, u8),
        raw: mavlink::MAVLinkMessageRaw,
    },
    /// A mission item whose command or frame the dialect lacks (answered UNSUPPORTED by the
    /// mission protocol).
    UnknownItem {
        header: MavHeader,
        item: mission::RawItem,
        raw: mavlink::MAVLinkMessageRaw,
    },
}
/// The bytes of a received frame.
pub(in crate::link) fn frame_bytes(raw: &mavlink::MAVLinkMessageRaw) -> &[u8] {
    match raw {
        mavlink::MAVLinkMessageRaw::V1(r) => r.raw_bytes(),
        mavlink::MAVLinkMessageRaw::V2(r) => r.raw_bytes(),
    }
}
pub(in crate::link) fn decode(raw: mavlink::MAVLinkMessageRaw) -> Option<Inbound> {
    use mavlink::Message as _;
    let header = MavHeader {
        system_id: raw.system_id(),
        component_id: raw.component_id(),
        sequence: raw.sequence(),
    };
    let id = raw.message_id();
    match MavMessage::parse(raw.version(), id, raw.payload()) {
        Ok(m) => Some(Inbound::Message(header, m, raw)),
        // COMMAND_INT (75) and COMMAND_LONG (76): the command id is at payload bytes 28–29 and
        // the target at 30–31 in both (trailing zeros are truncated on the wire).
        Err(_) if id == 75 || id == 76 => {
            let mut p = [0u8; 32];
            let n = raw.payload().len().min(32);
            p[..n].copy_from_slice(&raw.payload()[..n]);
            Some(Inbound::UnknownCommand {
                header,
                command: u16::from_le_bytes([p[28], p[29]]),
                target: (p[30], p[31]),
                raw,
            })
        }
        Err(_) => mission::RawItem::parse(id, raw.payload()).map(|item| Inbound::UnknownItem {
            header,
            item,
            raw,
        }),
    }
}
/// Takes the next CRC-valid frame off the front of a TCP (or serial) byte stream, skipping
/// garbage; `None` when no complete frame is there yet. The skipped bytes go in one drain at the
/// end, so each byte costs at most one candidate parse (a frame's length), however long the
/// garbage — not a move of the whole buffer per byte.
pub(in crate::link) fn next_frame(buf: &mut Vec<u8>) -> Option<Inbound> {
    let mut at = 0;
    let found = loop {
        let Some(off) = buf[at..].iter().position(|&b| b == 0xFD || b == 0xFE) else {
            at = buf.len();
            break None;
        };
        at += off;
        let rest = &buf[at..];
        if rest.len() < 3 {
            break None;
        }
        let len = usize::from(rest[1]);
        let total = if rest[0] == 0xFD {
            12 + len + if rest[2] & 1 != 0 { 13 } else { 0 }
        } else {
            8 + len
        };
        if rest.len() < total {
            break None;
        }
        let parsed = mavlink::MavlinkReader::new(&rest[..total])
            .read_any_raw_message::<MavMessage>()
            .ok()
            .and_then(decode);
        match parsed {
            Some(m) => {
                at += total;
                break Some(m);
            }
            // Not a frame after all (or a bad CRC, or an unknown id): resynchronise one byte on.
            None => at += 1,
        }
    };
    buf.drain(..at);
    found
}
