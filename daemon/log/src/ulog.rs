//! ULog, PX4's flight-log format (the public spec, file format version 1), written sans-IO: every
//! call appends bytes to a buffer the caller writes where it likes. Flight Review, PlotJuggler
//! and pyulog read it.
//!
//! A file is the 16-byte header, the flag bits, the definitions (formats, info, parameters) and then
//! the data: subscriptions (`A`), samples (`D`), logged strings (`L`), more info and parameter
//! changes. Fields are little-endian, packed without padding, the first one `uint64_t timestamp`
//! (µs).

/// A field's type, as ULog names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldType {
    /// `uint64_t`.
    U64,
    /// `int32_t`.
    I32,
    /// `uint8_t`.
    U8,
    /// `float`.
    F32,
    /// `double`.
    F64,
    /// `bool`.
    Bool,
}

impl FieldType {
    fn name(self) -> &'static str {
        match self {
            FieldType::U64 => "uint64_t",
            FieldType::I32 => "int32_t",
            FieldType::U8 => "uint8_t",
            FieldType::F32 => "float",
            FieldType::F64 => "double",
            FieldType::Bool => "bool",
        }
    }
    fn size(self) -> usize {
        match self {
            FieldType::U64 | FieldType::F64 => 8,
            FieldType::I32 | FieldType::F32 => 4,
            FieldType::U8 | FieldType::Bool => 1,
        }
    }
}

/// A topic's layout: its name and fields (after the timestamp), each a type, a count (1: scalar)
/// and a name.
#[derive(Debug, Clone, PartialEq)]
pub struct Format {
    /// Topic name (`vehicle_attitude`).
    pub name: &'static str,
    /// Fields after `timestamp`.
    pub fields: Vec<(FieldType, usize, &'static str)>,
}

impl Format {
    /// The size of one sample, timestamp included, bytes.
    pub fn size(&self) -> usize {
        8 + self
            .fields
            .iter()
            .map(|(t, n, _)| t.size() * n)
            .sum::<usize>()
    }

    fn text(&self) -> String {
        let mut s = format!("{}:uint64_t timestamp;", self.name);
        for (t, n, f) in &self.fields {
            if *n == 1 {
                s += &format!("{} {f};", t.name());
            } else {
                s += &format!("{}[{n}] {f};", t.name());
            }
        }
        s
    }
}

/// Log levels of logged strings (syslog's, as ULog stores them: the ASCII digit).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Something failed.
    Error,
    /// Something to look at.
    Warning,
    /// What happened.
    Info,
}

impl Level {
    fn byte(self) -> u8 {
        match self {
            Level::Error => b'3',
            Level::Warning => b'4',
            Level::Info => b'6',
        }
    }
}

/// Appends ULog messages to a buffer.
#[derive(Debug, Default)]
pub struct Writer {
    buf: Vec<u8>,
    formats: Vec<Format>,
    /// Subscribed topics in id order, with their format's index.
    subscribed: Vec<(&'static str, usize)>,
}

impl Writer {
    /// A log starting at `timestamp_us` (the header and the flag bits are written).
    pub fn new(timestamp_us: u64) -> Self {
        let mut w = Self::default();
        w.buf.extend_from_slice(b"ULog\x01\x12\x35");
        w.buf.push(1); // file format version
        w.buf.extend_from_slice(&timestamp_us.to_le_bytes());
        // Flag bits: no compatible or incompatible flags, no appended data.
        w.message(b'B', &[0u8; 40]);
        w
    }

    /// The bytes written so far, taken out of the writer.
    pub fn take(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.buf)
    }

    fn message(&mut self, kind: u8, body: &[u8]) {
        let n = u16::try_from(body.len()).unwrap_or(u16::MAX);
        self.buf.extend_from_slice(&n.to_le_bytes());
        self.buf.push(kind);
        self.buf.extend_from_slice(&body[..usize::from(n)]);
    }

    /// Declares a topic (a definition: before the first data).
    pub fn format(&mut self, f: Format) {
        self.message(b'F', f.text().as_bytes());
        self.formats.push(f);
    }

    fn key_value(&mut self, kind: u8, key: &str, value: &[u8]) {
        let mut body = Vec::with_capacity(1 + key.len() + value.len());
        body.push(key.len().min(255) as u8);
        body.extend_from_slice(&key.as_bytes()[..key.len().min(255)]);
        body.extend_from_slice(value);
        self.message(kind, &body);
    }

    /// An information string (`sys_name`, `ver_sw`, …).
    pub fn info(&mut self, name: &str, value: &str) {
        let key = format!("char[{}] {name}", value.len());
        self.key_value(b'I', &key, value.as_bytes());
    }

    /// A REAL32 parameter (at start, or a change later).
    pub fn param_f32(&mut self, name: &str, value: f32) {
        self.key_value(b'P', &format!("float {name}"), &value.to_le_bytes());
    }

    /// An INT32 parameter.
    pub fn param_i32(&mut self, name: &str, value: i32) {
        self.key_value(b'P', &format!("int32_t {name}"), &value.to_le_bytes());
    }

    /// The id of topic `name`'s data and the index of its format, subscribing it on first use
    /// (`None`: no such format).
    fn msg_id(&mut self, name: &'static str) -> Option<(u16, usize)> {
        if let Some(i) = self.subscribed.iter().position(|s| s.0 == name) {
            return Some((i as u16, self.subscribed[i].1));
        }
        let format = self.formats.iter().position(|f| f.name == name)?;
        let id = self.subscribed.len() as u16;
        let mut body = vec![0u8]; // multi_id
        body.extend_from_slice(&id.to_le_bytes());
        body.extend_from_slice(name.as_bytes());
        self.message(b'A', &body);
        self.subscribed.push((name, format));
        Some((id, format))
    }

    /// A sample of topic `name` at `timestamp_us`: `values` fill its fields in order (each
    /// converted to the field's type; missing values are 0). `false` when there is no such topic.
    pub fn data(&mut self, name: &'static str, timestamp_us: u64, values: &[f64]) -> bool {
        let Some((id, format)) = self.msg_id(name) else {
            return false;
        };
        let f = &self.formats[format];
        let mut body = Vec::with_capacity(2 + f.size());
        body.extend_from_slice(&id.to_le_bytes());
        body.extend_from_slice(&timestamp_us.to_le_bytes());
        let mut v = values.iter().copied();
        for (t, n, _) in &f.fields {
            for _ in 0..*n {
                let x = v.next().unwrap_or(0.0);
                match t {
                    FieldType::U64 => body.extend_from_slice(&(x.max(0.0) as u64).to_le_bytes()),
                    FieldType::I32 => body.extend_from_slice(&(x as i32).to_le_bytes()),
                    FieldType::U8 => body.push(x.clamp(0.0, 255.0) as u8),
                    FieldType::F32 => body.extend_from_slice(&(x as f32).to_le_bytes()),
                    FieldType::F64 => body.extend_from_slice(&x.to_le_bytes()),
                    FieldType::Bool => body.push(u8::from(x != 0.0)),
                }
            }
        }
        self.message(b'D', &body);
        true
    }

    /// A logged string (what STATUSTEXT told, a failsafe, a mode change).
    pub fn log(&mut self, level: Level, timestamp_us: u64, text: &str) {
        let mut body = vec![level.byte()];
        body.extend_from_slice(&timestamp_us.to_le_bytes());
        body.extend_from_slice(text.as_bytes());
        self.message(b'L', &body);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_and_the_message_framing() {
        let mut w = Writer::new(1_000);
        let head = w.take();
        assert_eq!(&head[..7], b"ULog\x01\x12\x35");
        assert_eq!(head[7], 1);
        assert_eq!(
            u64::from_le_bytes(head[8..16].try_into().unwrap_or([0; 8])),
            1_000
        );
        // Flag bits: size 40, type 'B'.
        assert_eq!(&head[16..19], &[40, 0, b'B']);
        assert_eq!(head.len(), 16 + 3 + 40);
        w.format(Format {
            name: "vehicle_attitude",
            fields: vec![(FieldType::F32, 4, "q")],
        });
        let f = w.take();
        let text = b"vehicle_attitude:uint64_t timestamp;float[4] q;";
        assert_eq!(usize::from(u16::from_le_bytes([f[0], f[1]])), text.len());
        assert_eq!((f[2], &f[3..]), (b'F', &text[..]));
        assert!(w.data("vehicle_attitude", 2_000, &[1.0, 0.0, 0.0, 0.0]));
        let d = w.take();
        // A subscription first (multi_id 0, msg_id 0, the name), then the sample.
        assert_eq!(d[2], b'A');
        let a_len = usize::from(u16::from_le_bytes([d[0], d[1]]));
        let data = &d[3 + a_len..];
        assert_eq!(data[2], b'D');
        assert_eq!(
            usize::from(u16::from_le_bytes([data[0], data[1]])),
            2 + 8 + 16
        );
        assert!(!w.data("no_such_topic", 0, &[]));
    }
}

/// What [`read`] found in a file, in file order where order matters.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Log {
    /// Info strings.
    pub info: Vec<(String, String)>,
    /// The parameters and their changes, with the data around them, in file order.
    pub events: Vec<Event>,
}

/// A message of the data section, decoded.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A parameter (at start or a change).
    Param(String, f64),
    /// A sample: topic, timestamp, its fields as doubles (arrays flattened).
    Data(String, u64, Vec<f64>),
}

/// Why a file was not read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReadError {
    /// Not a ULog file.
    #[error("not a ULog file (no header)")]
    NotUlog,
    /// A message runs past the end of the file or does not parse.
    #[error("corrupt at byte {0}")]
    Corrupt(usize),
}

fn parse_format(text: &str) -> Option<(String, Vec<(String, usize)>)> {
    let (name, fields) = text.split_once(':')?;
    let mut out = Vec::new();
    for f in fields.split(';').filter(|f| !f.is_empty()) {
        let (ty, _) = f.split_once(' ')?;
        let (base, n) = match ty.split_once('[') {
            Some((b, rest)) => (b, rest.trim_end_matches(']').parse().ok()?),
            None => (ty, 1),
        };
        out.push((base.to_string(), n));
    }
    Some((name.to_string(), out))
}

fn field_size(ty: &str) -> Option<usize> {
    Some(match ty {
        "uint64_t" | "int64_t" | "double" => 8,
        "uint32_t" | "int32_t" | "float" => 4,
        "uint16_t" | "int16_t" => 2,
        "uint8_t" | "int8_t" | "bool" | "char" => 1,
        _ => return None,
    })
}

fn value(ty: &str, b: &[u8]) -> f64 {
    let a = |n: usize| -> [u8; 8] {
        let mut x = [0u8; 8];
        x[..n].copy_from_slice(&b[..n]);
        x
    };
    match ty {
        "uint64_t" => u64::from_le_bytes(a(8)) as f64,
        "int64_t" => i64::from_le_bytes(a(8)) as f64,
        "double" => f64::from_le_bytes(a(8)),
        "uint32_t" => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        "int32_t" => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        "float" => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        "uint16_t" => f64::from(u16::from_le_bytes([b[0], b[1]])),
        "int16_t" => f64::from(i16::from_le_bytes([b[0], b[1]])),
        "int8_t" => f64::from(b[0] as i8),
        _ => f64::from(b[0]),
    }
}

/// Reads a ULog file (ours, or any with scalar and array fields of the basic types; nested
/// types are passed over).
pub fn read(bytes: &[u8]) -> Result<Log, ReadError> {
    if bytes.len() < 16 || &bytes[..7] != b"ULog\x01\x12\x35" {
        return Err(ReadError::NotUlog);
    }
    let mut log = Log::default();
    let mut formats: Vec<(String, Vec<(String, usize)>)> = Vec::new();
    let mut subs: Vec<(u16, usize)> = Vec::new();
    let mut at = 16;
    while at + 3 <= bytes.len() {
        let n = usize::from(u16::from_le_bytes([bytes[at], bytes[at + 1]]));
        let kind = bytes[at + 2];
        let body = bytes
            .get(at + 3..at + 3 + n)
            .ok_or(ReadError::Corrupt(at))?;
        match kind {
            b'F' => {
                if let Some(f) = std::str::from_utf8(body).ok().and_then(parse_format) {
                    formats.push(f);
                }
            }
            b'I' | b'P' if !body.is_empty() => {
                let kl = usize::from(body[0]);
                let key = body.get(1..1 + kl).ok_or(ReadError::Corrupt(at))?;
                let key = String::from_utf8_lossy(key).into_owned();
                let val = &body[1 + kl..];
                let (ty, name) = key.split_once(' ').unwrap_or(("", key.as_str()));
                if kind == b'I' {
                    log.info
                        .push((name.to_string(), String::from_utf8_lossy(val).into_owned()));
                } else if val.len() >= 4 {
                    log.events
                        .push(Event::Param(name.to_string(), value(ty, val)));
                }
            }
            b'A' if body.len() >= 3 => {
                let id = u16::from_le_bytes([body[1], body[2]]);
                let name = String::from_utf8_lossy(&body[3..]);
                if let Some(i) = formats.iter().position(|f| f.0 == name) {
                    subs.push((id, i));
                }
            }
            b'D' if body.len() >= 2 => {
                let id = u16::from_le_bytes([body[0], body[1]]);
                if let Some(&(_, fi)) = subs.iter().find(|s| s.0 == id) {
                    let (name, fields) = &formats[fi];
                    let mut p = 2;
                    let mut vals = Vec::new();
                    let mut ok = true;
                    for (ty, cnt) in fields {
                        let Some(sz) = field_size(ty) else {
                            ok = false;
                            break;
                        };
                        for _ in 0..*cnt {
                            let Some(b) = body.get(p..p + sz) else {
                                return Err(ReadError::Corrupt(at));
                            };
                            vals.push(value(ty, b));
                            p += sz;
                        }
                    }
                    if ok && !vals.is_empty() {
                        let t = vals.remove(0) as u64;
                        log.events.push(Event::Data(name.clone(), t, vals));
                    }
                }
            }
            _ => {}
        }
        at += 3 + n;
    }
    Ok(log)
}
