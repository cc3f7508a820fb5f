//! The MAVLink FTP server (FILE_TRANSFER_PROTOCOL), as PX4's and as QGroundControl's and
//! MAVSDK's clients use it: sessions, directory listing, reads and burst reads, writes, removal,
//! renames, directories, CRC32; each reply repeats the request's sequence number plus one, and a
//! repeated request (a client's retry after a lost reply) gets the same reply again, never a
//! second run of it.
//!
//! It serves a namespace of its own, never the machine's: `/component` (the component-information
//! files, made in memory at start by the `metadata` module), `/log` (the flight-log directory:
//! read; a log removed only while disarmed) and `/files` (`files/` in the state directory, for a
//! companion computer's uploads: written only while disarmed, each file at most
//! [`MAX_WRITE_FILE`]). A path is taken apart before anything is touched: `..`, a backslash,
//! a control character or a name outside a mount is refused, and no symbolic link is followed or
//! listed, so no request reaches outside the mount it names. The file system work is synchronous
//! and short (one packet's worth); the link sends the replies.

use std::fs;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

/// The payload's data field, bytes.
pub const DATA_LEN: usize = 239;
/// The payload: the 12-byte header and the data.
pub const PAYLOAD_LEN: usize = 12 + DATA_LEN;
/// Sessions open at once.
pub const MAX_SESSIONS: usize = 4;
/// A session unused this long may be taken by a new one (its client is gone).
pub const SESSION_IDLE: Duration = Duration::from_secs(30);
/// The largest file written into `/files`, bytes.
pub const MAX_WRITE_FILE: u64 = 16 << 20;
/// A burst read sends about this much before it asks the client to ask again (PX4's 35 kB).
pub const BURST_BYTES: usize = 35_000;

/// Opcodes (requests and the two responses).
#[allow(missing_docs)]
pub mod op {
    pub const NONE: u8 = 0;
    pub const TERMINATE_SESSION: u8 = 1;
    pub const RESET_SESSIONS: u8 = 2;
    pub const LIST_DIRECTORY: u8 = 3;
    pub const OPEN_FILE_RO: u8 = 4;
    pub const READ_FILE: u8 = 5;
    pub const CREATE_FILE: u8 = 6;
    pub const WRITE_FILE: u8 = 7;
    pub const REMOVE_FILE: u8 = 8;
    pub const CREATE_DIRECTORY: u8 = 9;
    pub const REMOVE_DIRECTORY: u8 = 10;
    pub const OPEN_FILE_WO: u8 = 11;
    pub const TRUNCATE_FILE: u8 = 12;
    pub const RENAME: u8 = 13;
    pub const CALC_FILE_CRC32: u8 = 14;
    pub const BURST_READ_FILE: u8 = 15;
    pub const ACK: u8 = 128;
    pub const NAK: u8 = 129;
}

/// The NAK error codes (the first data byte of a NAK).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum FtpError {
    /// Failed, no better reason.
    Fail = 1,
    /// Failed with this errno (the second data byte).
    FailErrno = 2,
    /// The size field is larger than the data field.
    InvalidDataSize = 3,
    /// No such session, or not the sender's.
    InvalidSession = 4,
    /// Every session is in use.
    NoSessionsAvailable = 5,
    /// Past the end (of a file, of a listing).
    Eof = 6,
    /// Not an opcode we know.
    UnknownCommand = 7,
    /// Exists already.
    FileExists = 8,
    /// Not to be written, or not while armed, or not a path we serve.
    FileProtected = 9,
    /// No such file or directory.
    FileNotFound = 10,
}

/// A request's or a reply's header and data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Payload {
    /// Sequence number.
    pub seq: u16,
    /// Session.
    pub session: u8,
    /// Opcode.
    pub opcode: u8,
    /// Bytes of `data` used.
    pub size: u8,
    /// In a reply: the request's opcode.
    pub req_opcode: u8,
    /// In a burst reply: the last of this burst.
    pub burst_complete: u8,
    /// Offset (file bytes, listing entries).
    pub offset: u32,
    /// Data.
    pub data: [u8; DATA_LEN],
}

impl Payload {
    /// Decodes the 251-byte payload of FILE_TRANSFER_PROTOCOL.
    pub fn decode(b: &[u8; PAYLOAD_LEN]) -> Self {
        let mut data = [0u8; DATA_LEN];
        data.copy_from_slice(&b[12..]);
        Self {
            seq: u16::from_le_bytes([b[0], b[1]]),
            session: b[2],
            opcode: b[3],
            size: b[4],
            req_opcode: b[5],
            burst_complete: b[6],
            offset: u32::from_le_bytes([b[8], b[9], b[10], b[11]]),
            data,
        }
    }

    /// Encodes it.
    pub fn encode(&self) -> [u8; PAYLOAD_LEN] {
        let mut b = [0u8; PAYLOAD_LEN];
        b[0..2].copy_from_slice(&self.seq.to_le_bytes());
        b[2] = self.session;
        b[3] = self.opcode;
        b[4] = self.size;
        b[5] = self.req_opcode;
        b[6] = self.burst_complete;
        b[8..12].copy_from_slice(&self.offset.to_le_bytes());
        b[12..].copy_from_slice(&self.data);
        b
    }

    /// A request: `opcode` in `session` at `offset` with `data` (at most [`DATA_LEN`] bytes; the
    /// rest is cut), sequence number `seq`.
    pub fn request(seq: u16, opcode: u8, session: u8, offset: u32, data: &[u8]) -> Self {
        let n = data.len().min(DATA_LEN);
        let mut d = [0u8; DATA_LEN];
        d[..n].copy_from_slice(&data[..n]);
        Self {
            seq,
            session,
            opcode,
            size: n as u8,
            req_opcode: 0,
            burst_complete: 0,
            offset,
            data: d,
        }
    }

    /// The reply to `req`: its sequence number plus one, its opcode as `req_opcode`.
    fn reply_to(req: &Payload) -> Self {
        Self {
            seq: req.seq.wrapping_add(1),
            session: req.session,
            opcode: op::ACK,
            size: 0,
            req_opcode: req.opcode,
            burst_complete: 0,
            offset: req.offset,
            data: [0; DATA_LEN],
        }
    }

    fn nak(mut self, e: FtpError, errno: Option<u8>) -> Self {
        self.opcode = op::NAK;
        self.data = [0; DATA_LEN];
        self.data[0] = e as u8;
        self.size = 1;
        if let (FtpError::FailErrno, Some(n)) = (e, errno) {
            self.data[1] = n;
            self.size = 2;
        }
        self
    }

    fn with_data(mut self, d: &[u8]) -> Self {
        let n = d.len().min(DATA_LEN);
        self.data = [0; DATA_LEN];
        self.data[..n].copy_from_slice(&d[..n]);
        self.size = n as u8;
        self
    }

    /// The path (or the first of two, for a rename) in the data: up to `size` bytes or the
    /// first NUL.
    fn strings(&self) -> Vec<&[u8]> {
        let n = usize::from(self.size).min(DATA_LEN);
        self.data[..n]
            .split(|b| *b == 0)
            .filter(|s| !s.is_empty())
            .collect()
    }
}

/// What the server answers a request with.
// A reply is a packet's worth, sent at once: boxed, each would be an allocation.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum Answer {
    /// One reply.
    Reply(Payload),
    /// A burst read: the link asks [`FtpServer::burst`] for its packets with this cursor.
    Burst(BurstCursor),
    /// Nothing (a request of opcode NONE).
    Nothing,
    /// A CRC32 to compute over `source` (a whole file: long for a large log, so the link
    /// computes it off its task, [`crc_reply`], and records the reply with
    /// [`FtpServer::record`]); `base` is the reply to fill.
    Crc {
        /// What to checksum.
        source: CrcSource,
        /// The reply, to be filled with the CRC (or made a NAK).
        base: Payload,
    },
}

/// Where a burst read is: the session, the next packet's offset and sequence number, the bytes
/// this burst has sent; [`FtpServer::burst`] advances it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BurstCursor {
    /// The session.
    pub session: u8,
    /// The next packet's offset, bytes.
    pub offset: u64,
    /// The next packet's sequence number.
    pub seq: u16,
    /// Bytes sent in this burst.
    pub sent: usize,
    /// The last packet (the burst's end, the file's EOF NAK, an error) has been given.
    pub done: bool,
}

/// What a CRC32 request checksums.
#[derive(Debug)]
pub enum CrcSource {
    /// A file made in memory.
    Memory(Arc<[u8]>),
    /// A file on the disk, open.
    File(fs::File),
}

/// The reply to a CRC32 request: the CRC of `source` in `base`, or a NAK when reading fails.
pub fn crc_reply(source: CrcSource, base: Payload) -> Payload {
    let crc = match source {
        CrcSource::Memory(d) => crc32(0, &d),
        CrcSource::File(mut f) => {
            let mut crc = 0;
            let mut buf = [0u8; 4096];
            loop {
                match f.read(&mut buf) {
                    Ok(0) => break,
                    Ok(n) => crc = crc32(crc, &buf[..n]),
                    Err(e) => {
                        let (code, errno) = io_refusal(&e);
                        return base.nak(code, errno);
                    }
                }
            }
            crc
        }
    };
    base.with_data(&crc.to_le_bytes())
}

/// Who sent a request: a session is its opener's.
pub type Sender = (u8, u8);

#[derive(Debug)]
enum Handle {
    Memory(Arc<[u8]>),
    File(fs::File),
}

#[derive(Debug)]
struct Session {
    owner: Sender,
    handle: Handle,
    size: u64,
    writable: bool,
    last_used: Duration,
}

/// What a mount allows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Access {
    /// Read; a file removed while disarmed (the logs).
    RemoveDisarmed,
    /// Everything while disarmed.
    WriteDisarmed,
    /// A mount's own folder: listed and written into, never itself removed, renamed,
    /// truncated or made (the fuzzer removed `/files`, and everything after it failed).
    MountPoint,
}

#[derive(Debug)]
enum Mount {
    Memory(Vec<(String, Arc<[u8]>)>),
    Dir(PathBuf, Access),
}

/// Where a path leads.
enum Place<'a> {
    /// `/`: the mounts.
    Root,
    /// A file made in memory.
    Memory(&'a Arc<[u8]>),
    /// The directory of the in-memory mount.
    MemoryDir(&'a [(String, Arc<[u8]>)]),
    /// A path inside a directory mount (checked: inside it, no symbolic link on the way).
    Disk(PathBuf, Access),
}

/// The server's state: the mounts, the sessions, the last reply per sender.
#[derive(Debug, Default)]
pub struct FtpServer {
    mounts: Vec<(String, Mount)>,
    sessions: [Option<Session>; MAX_SESSIONS],
    /// The last request and its reply, per sender (a retry gets the reply again).
    last: Vec<(Sender, Payload, Payload)>,
}

/// A rejection: the NAK code and maybe an errno.
type Refusal = (FtpError, Option<u8>);

fn io_refusal(e: &std::io::Error) -> Refusal {
    use std::io::ErrorKind as K;
    match e.kind() {
        K::NotFound => (FtpError::FileNotFound, None),
        K::AlreadyExists => (FtpError::FileExists, None),
        K::PermissionDenied => (FtpError::FileProtected, None),
        _ => (
            FtpError::FailErrno,
            e.raw_os_error().map(|n| n.clamp(0, 255) as u8),
        ),
    }
}

impl FtpServer {
    /// A server with no mounts.
    pub fn new() -> Self {
        Self::default()
    }

    /// Serves `files` (name, content) read-only in `/name`.
    pub fn mount_memory(&mut self, name: &str, files: Vec<(String, Arc<[u8]>)>) {
        self.mounts.push((name.into(), Mount::Memory(files)));
    }

    /// Serves `dir` read-only in `/name`, a file removable while disarmed.
    pub fn mount_logs(&mut self, name: &str, dir: PathBuf) {
        self.mounts
            .push((name.into(), Mount::Dir(dir, Access::RemoveDisarmed)));
    }

    /// Serves `dir` in `/name`, writable while disarmed.
    pub fn mount_writable(&mut self, name: &str, dir: PathBuf) {
        self.mounts
            .push((name.into(), Mount::Dir(dir, Access::WriteDisarmed)));
    }

    /// Where `path` leads, or why it leads nowhere we serve.
    fn resolve(&self, path: &[u8]) -> Result<Place<'_>, Refusal> {
        let text = std::str::from_utf8(path).map_err(|_| (FtpError::FileNotFound, None))?;
        if text.chars().any(|c| c.is_control() || c == '\\') {
            return Err((FtpError::FileProtected, None));
        }
        let mut parts = Vec::new();
        for p in text.split('/') {
            match p {
                "" | "." => {}
                ".." => return Err((FtpError::FileProtected, None)),
                p => parts.push(p),
            }
        }
        let Some((first, rest)) = parts.split_first() else {
            return Ok(Place::Root);
        };
        let Some((_, mount)) = self.mounts.iter().find(|(n, _)| n == first) else {
            return Err((FtpError::FileNotFound, None));
        };
        match mount {
            Mount::Memory(files) => match rest {
                [] => Ok(Place::MemoryDir(files)),
                [name] => files
                    .iter()
                    .find(|(n, _)| n == name)
                    .map(|(_, d)| Place::Memory(d))
                    .ok_or((FtpError::FileNotFound, None)),
                _ => Err((FtpError::FileNotFound, None)),
            },
            Mount::Dir(root, _) if rest.is_empty() => {
                Ok(Place::Disk(root.clone(), Access::MountPoint))
            }
            Mount::Dir(root, access) => {
                let mut p = root.clone();
                for part in rest {
                    p.push(part);
                    // No symbolic link on the way (the last one included: none is opened,
                    // removed or listed through).
                    if let Ok(m) = fs::symlink_metadata(&p)
                        && m.file_type().is_symlink()
                    {
                        return Err((FtpError::FileProtected, None));
                    }
                }
                // Belt and braces: what exists of it is inside the mount.
                if let (Ok(r), Ok(c)) = (root.canonicalize(), existing_prefix(&p).canonicalize())
                    && !c.starts_with(&r)
                {
                    return Err((FtpError::FileProtected, None));
                }
                Ok(Place::Disk(p, *access))
            }
        }
    }

    /// Handles one request from `from` at `now` (any monotonic clock); `armed` makes every
    /// mount read-only.
    pub fn handle(&mut self, req: &Payload, from: Sender, armed: bool, now: Duration) -> Answer {
        if req.opcode == op::NONE {
            return Answer::Nothing;
        }
        if let Some((_, last_req, last_reply)) = self.last.iter().find(|(s, _, _)| *s == from)
            && last_req == req
            && req.opcode != op::BURST_READ_FILE
        {
            return Answer::Reply(*last_reply);
        }
        let base = Payload::reply_to(req);
        let answer = if usize::from(req.size) > DATA_LEN {
            Answer::Reply(base.nak(FtpError::InvalidDataSize, None))
        } else {
            match self.run(req, base, from, armed, now) {
                Ok(a) => a,
                Err((e, errno)) => Answer::Reply(base.nak(e, errno)),
            }
        };
        if let Answer::Reply(r) = answer {
            self.record(from, req, r);
        }
        answer
    }

    /// Keeps `reply` as the answer to `req` from `from` (a retry gets it again): done by
    /// [`handle`](Self::handle) for its replies, by the caller for a CRC it computed.
    pub fn record(&mut self, from: Sender, req: &Payload, reply: Payload) {
        match self.last.iter_mut().find(|(s, _, _)| *s == from) {
            Some(slot) => *slot = (from, *req, reply),
            None => {
                if self.last.len() >= 8 {
                    self.last.remove(0);
                }
                self.last.push((from, *req, reply));
            }
        }
    }

    fn session(&mut self, id: u8, from: Sender, now: Duration) -> Result<&mut Session, Refusal> {
        let s = self
            .sessions
            .get_mut(usize::from(id))
            .and_then(Option::as_mut)
            .filter(|s| s.owner == from)
            .ok_or((FtpError::InvalidSession, None))?;
        s.last_used = now;
        Ok(s)
    }

    fn open_session(&mut self, s: Session, now: Duration) -> Result<u8, Refusal> {
        let slot = self
            .sessions
            .iter()
            .position(Option::is_none)
            .or_else(|| {
                self.sessions.iter().position(|x| {
                    x.as_ref()
                        .is_some_and(|x| now.saturating_sub(x.last_used) >= SESSION_IDLE)
                })
            })
            .ok_or((FtpError::NoSessionsAvailable, None))?;
        self.sessions[slot] = Some(s);
        Ok(slot as u8)
    }

    fn writable(place: &Place<'_>, armed: bool) -> Result<PathBuf, Refusal> {
        match place {
            Place::Disk(p, Access::WriteDisarmed) if !armed => Ok(p.clone()),
            _ => Err((FtpError::FileProtected, None)),
        }
    }

    fn run(
        &mut self,
        req: &Payload,
        base: Payload,
        from: Sender,
        armed: bool,
        now: Duration,
    ) -> Result<Answer, Refusal> {
        let strings = req.strings();
        let path = strings.first().copied().unwrap_or(b"/");
        let reply = |p: Payload| Ok(Answer::Reply(p));
        match req.opcode {
            op::TERMINATE_SESSION => {
                self.session(req.session, from, now)?;
                self.sessions[usize::from(req.session)] = None;
                reply(base)
            }
            op::RESET_SESSIONS => {
                for s in &mut self.sessions {
                    if s.as_ref().is_some_and(|s| s.owner == from) {
                        *s = None;
                    }
                }
                reply(base)
            }
            op::LIST_DIRECTORY => {
                let entries = self.list(path)?;
                let skip = req.offset as usize;
                if skip >= entries.len() {
                    return Err((FtpError::Eof, None));
                }
                let mut data = Vec::new();
                for e in &entries[skip..] {
                    if data.len() + e.len() + 1 > DATA_LEN {
                        break;
                    }
                    data.extend_from_slice(e.as_bytes());
                    data.push(0);
                }
                reply(base.with_data(&data))
            }
            op::OPEN_FILE_RO => {
                let (handle, size) = match self.resolve(path)? {
                    Place::Memory(d) => (Handle::Memory(d.clone()), d.len() as u64),
                    Place::Disk(p, _) => {
                        let f = fs::File::open(&p).map_err(|e| io_refusal(&e))?;
                        let m = f.metadata().map_err(|e| io_refusal(&e))?;
                        if !m.is_file() {
                            return Err((FtpError::Fail, None));
                        }
                        (Handle::File(f), m.len())
                    }
                    _ => return Err((FtpError::Fail, None)),
                };
                let id = self.open_session(
                    Session {
                        owner: from,
                        handle,
                        size,
                        writable: false,
                        last_used: now,
                    },
                    now,
                )?;
                let mut r = base.with_data(&(size.min(u64::from(u32::MAX)) as u32).to_le_bytes());
                r.session = id;
                reply(r)
            }
            op::CREATE_FILE | op::OPEN_FILE_WO => {
                let p = Self::writable(&self.resolve(path)?, armed)?;
                let mut o = fs::OpenOptions::new();
                o.write(true);
                if req.opcode == op::CREATE_FILE {
                    o.create_new(true);
                } else {
                    o.create(true);
                }
                let f = o.open(&p).map_err(|e| io_refusal(&e))?;
                let size = f.metadata().map(|m| m.len()).unwrap_or(0);
                let id = self.open_session(
                    Session {
                        owner: from,
                        handle: Handle::File(f),
                        size,
                        writable: true,
                        last_used: now,
                    },
                    now,
                )?;
                let mut r = base.with_data(&(size.min(u64::from(u32::MAX)) as u32).to_le_bytes());
                r.session = id;
                reply(r)
            }
            op::READ_FILE => {
                let s = self.session(req.session, from, now)?;
                if u64::from(req.offset) >= s.size {
                    return Err((FtpError::Eof, None));
                }
                let want = match usize::from(req.size) {
                    0 => DATA_LEN,
                    n => n.min(DATA_LEN),
                };
                let mut buf = [0u8; DATA_LEN];
                let n = read_at(s, u64::from(req.offset), &mut buf[..want])?;
                reply(base.with_data(&buf[..n]))
            }
            op::BURST_READ_FILE => {
                let s = self.session(req.session, from, now)?;
                if u64::from(req.offset) >= s.size {
                    return Err((FtpError::Eof, None));
                }
                Ok(Answer::Burst(BurstCursor {
                    session: req.session,
                    offset: u64::from(req.offset),
                    seq: base.seq,
                    sent: 0,
                    done: false,
                }))
            }
            op::WRITE_FILE => {
                if armed {
                    return Err((FtpError::FileProtected, None));
                }
                let s = self.session(req.session, from, now)?;
                if !s.writable {
                    return Err((FtpError::FileProtected, None));
                }
                let n = usize::from(req.size);
                if u64::from(req.offset) + n as u64 > MAX_WRITE_FILE {
                    // ENOSPC: the file would outgrow what /files takes.
                    return Err((FtpError::FailErrno, Some(28)));
                }
                let Handle::File(f) = &mut s.handle else {
                    return Err((FtpError::FileProtected, None));
                };
                f.seek(SeekFrom::Start(u64::from(req.offset)))
                    .and_then(|_| f.write_all(&req.data[..n]))
                    .map_err(|e| io_refusal(&e))?;
                s.size = s.size.max(u64::from(req.offset) + n as u64);
                reply(base.with_data(&(n as u32).to_le_bytes()))
            }
            op::REMOVE_FILE => {
                let place = self.resolve(path)?;
                let p = match place {
                    Place::Disk(p, Access::RemoveDisarmed | Access::WriteDisarmed) if !armed => p,
                    _ => return Err((FtpError::FileProtected, None)),
                };
                if fs::symlink_metadata(&p).is_ok_and(|m| m.is_dir()) {
                    return Err((FtpError::Fail, None));
                }
                fs::remove_file(&p).map_err(|e| io_refusal(&e))?;
                reply(base)
            }
            op::CREATE_DIRECTORY => {
                let p = Self::writable(&self.resolve(path)?, armed)?;
                fs::create_dir(&p).map_err(|e| io_refusal(&e))?;
                reply(base)
            }
            op::REMOVE_DIRECTORY => {
                let p = Self::writable(&self.resolve(path)?, armed)?;
                fs::remove_dir(&p).map_err(|e| io_refusal(&e))?;
                reply(base)
            }
            op::TRUNCATE_FILE => {
                let p = Self::writable(&self.resolve(path)?, armed)?;
                if u64::from(req.offset) > MAX_WRITE_FILE {
                    return Err((FtpError::FailErrno, Some(28)));
                }
                let f = fs::OpenOptions::new()
                    .write(true)
                    .open(&p)
                    .map_err(|e| io_refusal(&e))?;
                f.set_len(u64::from(req.offset))
                    .map_err(|e| io_refusal(&e))?;
                reply(base)
            }
            op::RENAME => {
                let [from_path, to_path] = strings[..] else {
                    // EINVAL: not two paths.
                    return Err((FtpError::FailErrno, Some(22)));
                };
                let a = Self::writable(&self.resolve(from_path)?, armed)?;
                let b = Self::writable(&self.resolve(to_path)?, armed)?;
                fs::rename(&a, &b).map_err(|e| io_refusal(&e))?;
                reply(base)
            }
            op::CALC_FILE_CRC32 => {
                let source = match self.resolve(path)? {
                    Place::Memory(d) => CrcSource::Memory(d.clone()),
                    Place::Disk(p, _) => {
                        let f = fs::File::open(&p).map_err(|e| io_refusal(&e))?;
                        if !f.metadata().is_ok_and(|m| m.is_file()) {
                            return Err((FtpError::Fail, None));
                        }
                        CrcSource::File(f)
                    }
                    _ => return Err((FtpError::Fail, None)),
                };
                Ok(Answer::Crc { source, base })
            }
            _ => Err((FtpError::UnknownCommand, None)),
        }
    }

    /// The entries of a directory, sorted: `D<name>` and `F<name>\t<size>`; symbolic links and
    /// anything else are left out.
    fn list(&self, path: &[u8]) -> Result<Vec<String>, Refusal> {
        let mut out = match self.resolve(path)? {
            Place::Root => self.mounts.iter().map(|(n, _)| format!("D{n}")).collect(),
            Place::MemoryDir(files) => files
                .iter()
                .map(|(n, d)| format!("F{n}\t{}", d.len()))
                .collect(),
            Place::Memory(_) => return Err((FtpError::Fail, None)),
            Place::Disk(p, _) => {
                let rd = fs::read_dir(&p).map_err(|e| io_refusal(&e))?;
                let mut v = Vec::new();
                for e in rd.flatten() {
                    let Ok(t) = e.file_type() else { continue };
                    let name = e.file_name().to_string_lossy().into_owned();
                    if name.starts_with('.') || name.contains(['\t', '\0']) {
                        continue;
                    }
                    if t.is_dir() {
                        v.push(format!("D{name}"));
                    } else if t.is_file() {
                        let len = e.metadata().map_or(0, |m| m.len());
                        v.push(format!("F{name}\t{len}"));
                    }
                }
                v
            }
        };
        out.sort_by(|a, b| a[1..].cmp(&b[1..]));
        // An entry longer than a packet could never be sent: left out.
        out.retain(|e| e.len() < DATA_LEN);
        Ok(out)
    }

    /// The next packet of the burst at `cursor`, sent by `from`: data (the last of this burst
    /// marked), or at the end of the file the EOF NAK; the cursor moves past it and is `done`
    /// after the last. `None` when it is done, or the session is gone (terminated meanwhile).
    pub fn burst(
        &mut self,
        cursor: &mut BurstCursor,
        from: Sender,
        now: Duration,
    ) -> Option<Payload> {
        if cursor.done {
            return None;
        }
        let Ok(s) = self.session(cursor.session, from, now) else {
            cursor.done = true;
            return None;
        };
        let base = Payload {
            seq: cursor.seq,
            session: cursor.session,
            opcode: op::ACK,
            size: 0,
            req_opcode: op::BURST_READ_FILE,
            burst_complete: 0,
            offset: cursor.offset.min(u64::from(u32::MAX)) as u32,
            data: [0; DATA_LEN],
        };
        let p = if cursor.offset >= s.size {
            base.nak(FtpError::Eof, None)
        } else {
            let mut buf = [0u8; DATA_LEN];
            match read_at(s, cursor.offset, &mut buf) {
                Ok(0) => base.nak(FtpError::Eof, None),
                Ok(n) => {
                    let mut p = base.with_data(&buf[..n]);
                    let end = cursor.offset + n as u64 >= s.size;
                    if !end && cursor.sent + n >= BURST_BYTES {
                        p.burst_complete = 1;
                    }
                    p
                }
                Err((e, errno)) => base.nak(e, errno),
            }
        };
        if p.opcode == op::ACK {
            cursor.offset += u64::from(p.size);
            cursor.sent += usize::from(p.size);
        }
        cursor.seq = cursor.seq.wrapping_add(1);
        cursor.done = p.opcode != op::ACK || p.burst_complete != 0;
        Some(p)
    }
}

/// FILE_TRANSFER_PROTOCOL for us: the request handled, the reply (or the burst) sent back to
/// the sender.
pub(super) async fn handle_message(
    link: &super::Link,
    shared: &super::Shared,
    header: &mavlink::MavHeader,
    m: &mavlink::dialects::common::FILE_TRANSFER_PROTOCOL_DATA,
    from: std::net::SocketAddr,
) {
    let who: Sender = (header.system_id as u8, header.component_id);
    let armed = shared.snap().armed;
    let now = shared.started.elapsed();
    let req = Payload::decode(&m.payload);
    let answer = shared
        .ftp
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .handle(&req, who, armed, now);
    let send = |p: Payload| {
        mavlink::dialects::common::MavMessage::FILE_TRANSFER_PROTOCOL(
            mavlink::dialects::common::FILE_TRANSFER_PROTOCOL_DATA {
                target_network: 0,
                target_system: who.0,
                target_component: who.1,
                payload: p.encode(),
            },
        )
    };
    match answer {
        Answer::Nothing => {}
        Answer::Reply(p) => link.send_to(&send(p), from).await,
        Answer::Crc { source, base } => {
            // A whole file's CRC (a large log takes a while): off the link's task, the server
            // not locked meanwhile.
            let Ok(p) = tokio::task::spawn_blocking(move || crc_reply(source, base)).await else {
                return;
            };
            shared
                .ftp
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .record(who, &req, p);
            link.send_to(&send(p), from).await;
        }
        Answer::Burst(mut cursor) => loop {
            let next = shared.ftp.lock().unwrap_or_else(|e| e.into_inner()).burst(
                &mut cursor,
                who,
                shared.started.elapsed(),
            );
            let Some(p) = next else { return };
            link.send_to(&send(p), from).await;
            // About 1 MB/s, as the log transfer: a radio link asks for less at a time.
            if cursor.seq % 4 == 0 {
                tokio::time::sleep(Duration::from_millis(1)).await;
            }
        },
    }
}

/// The longest prefix of `p` that exists (for canonicalising a path to be created).
fn existing_prefix(p: &Path) -> PathBuf {
    let mut q = p.to_path_buf();
    while !q.exists() {
        if !q.pop() {
            break;
        }
    }
    if q.components().all(|c| matches!(c, Component::RootDir)) {
        return p.to_path_buf();
    }
    q
}

fn read_at(s: &mut Session, offset: u64, buf: &mut [u8]) -> Result<usize, Refusal> {
    match &mut s.handle {
        Handle::Memory(d) => {
            let start = (offset as usize).min(d.len());
            let n = buf.len().min(d.len() - start);
            buf[..n].copy_from_slice(&d[start..start + n]);
            Ok(n)
        }
        Handle::File(f) => {
            f.seek(SeekFrom::Start(offset))
                .map_err(|e| io_refusal(&e))?;
            let mut got = 0;
            while got < buf.len() {
                match f.read(&mut buf[got..]) {
                    Ok(0) => break,
                    Ok(n) => got += n,
                    Err(e) => return Err(io_refusal(&e)),
                }
            }
            Ok(got)
        }
    }
}

/// The CRC-32 of MAVLink FTP (PX4's `crc32part`, MAVSDK's `Crc32`): the reflected 0xEDB88320
/// polynomial from `crc` (0 to start), no final inversion.
pub fn crc32(crc: u32, data: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut t = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    };
    data.iter().fold(crc, |c, b| {
        TABLE[((c ^ u32::from(*b)) & 0xff) as usize] ^ (c >> 8)
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;

    const ME: Sender = (255, 190);
    const T: Duration = Duration::from_secs(1);

    fn req(seq: u16, opcode: u8, session: u8, offset: u32, data: &[u8]) -> Payload {
        Payload::request(seq, opcode, session, offset, data)
    }

    /// `req` from `ME`, answered with one reply.
    fn ask(s: &mut FtpServer, req: Payload, armed: bool, now: Duration) -> Payload {
        reply(s.handle(&req, ME, armed, now))
    }

    fn reply(a: Answer) -> Payload {
        match a {
            Answer::Reply(p) => p,
            Answer::Crc { source, base } => crc_reply(source, base),
            other => panic!("not a reply: {other:?}"),
        }
    }

    fn nak_code(p: &Payload) -> Option<u8> {
        (p.opcode == op::NAK).then_some(p.data[0])
    }

    fn server() -> (FtpServer, tempdir::Dir) {
        let dir = tempdir::Dir::new();
        fs::create_dir_all(dir.0.join("logs")).unwrap();
        fs::create_dir_all(dir.0.join("files")).unwrap();
        fs::write(dir.0.join("logs/a.ulg"), vec![7u8; 1000]).unwrap();
        fs::write(dir.0.join("secret"), b"outside").unwrap();
        let mut s = FtpServer::new();
        s.mount_memory(
            "component",
            vec![("general.json".into(), Arc::from(&b"{\"version\":1}"[..]))],
        );
        s.mount_logs("log", dir.0.join("logs"));
        s.mount_writable("files", dir.0.join("files"));
        (s, dir)
    }

    /// A temporary directory removed on drop (no crate for one test's worth).
    mod tempdir {
        pub struct Dir(pub std::path::PathBuf);
        impl Dir {
            pub fn new() -> Self {
                use std::sync::atomic::{AtomicU32, Ordering};
                static N: AtomicU32 = AtomicU32::new(0);
                let p = std::env::temp_dir().join(format!(
                    "t3-ftp-{}-{}",
                    std::process::id(),
                    N.fetch_add(1, Ordering::Relaxed)
                ));
                let _ = std::fs::remove_dir_all(&p);
                std::fs::create_dir_all(&p).unwrap();
                Self(p)
            }
        }
        impl Drop for Dir {
            fn drop(&mut self) {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
    }

    #[test]
    fn the_crc_is_px4s() {
        // PX4's crc32part and MAVSDK's Crc32 of "123456789" from 0 (no inversions): the
        // reflected CRC-32 without its init and final xor.
        assert_eq!(crc32(0, b"123456789"), 0x2DFD_2D88);
        assert_eq!(crc32(crc32(0, b"1234"), b"56789"), 0x2DFD_2D88);
    }

    #[test]
    fn list_open_read_burst_and_terminate() {
        let (mut s, _d) = server();
        let r = ask(&mut s, req(1, op::LIST_DIRECTORY, 0, 0, b"/"), false, T);
        assert_eq!(
            (r.seq, r.req_opcode, r.opcode),
            (2, op::LIST_DIRECTORY, op::ACK)
        );
        assert_eq!(&r.data[..r.size as usize], b"Dcomponent\0Dfiles\0Dlog\0");
        let r = ask(&mut s, req(3, op::LIST_DIRECTORY, 0, 3, b"/"), false, T);
        assert_eq!(nak_code(&r), Some(FtpError::Eof as u8));
        let r = ask(&mut s, req(5, op::LIST_DIRECTORY, 0, 0, b"/log"), false, T);
        assert_eq!(&r.data[..r.size as usize], b"Fa.ulg\t1000\0");
        // Open and read.
        let r = ask(
            &mut s,
            req(7, op::OPEN_FILE_RO, 0, 0, b"/log/a.ulg\0"),
            false,
            T,
        );
        assert_eq!(r.opcode, op::ACK);
        assert_eq!(u32::from_le_bytes(r.data[..4].try_into().unwrap()), 1000);
        let sid = r.session;
        let r = ask(&mut s, req(9, op::READ_FILE, sid, 900, &[]), false, T);
        assert_eq!(r.size, 100);
        let r = ask(&mut s, req(11, op::READ_FILE, sid, 1000, &[]), false, T);
        assert_eq!(nak_code(&r), Some(FtpError::Eof as u8));
        // Another sender cannot use the session.
        let r = reply(s.handle(&req(1, op::READ_FILE, sid, 0, &[]), (1, 2), false, T));
        assert_eq!(nak_code(&r), Some(FtpError::InvalidSession as u8));
        // Burst: 239-byte packets from the offset, then EOF.
        let Answer::Burst(mut cursor) =
            s.handle(&req(13, op::BURST_READ_FILE, sid, 0, &[]), ME, false, T)
        else {
            panic!("no burst")
        };
        assert_eq!((cursor.session, cursor.offset, cursor.seq), (sid, 0, 14));
        let (mut at, mut packets, mut last) = (0u64, 0u16, None);
        while let Some(p) = s.burst(&mut cursor, ME, T) {
            assert_eq!(p.seq, 14 + packets);
            packets += 1;
            if p.opcode == op::ACK {
                assert_eq!(u64::from(p.offset), at);
                at += u64::from(p.size);
            }
            last = Some(p);
        }
        let last = last.unwrap();
        assert_eq!((last.opcode, last.data[0]), (op::NAK, FtpError::Eof as u8));
        assert_eq!((at, packets), (1000, 6));
        let r = ask(
            &mut s,
            req(30, op::TERMINATE_SESSION, sid, 0, &[]),
            false,
            T,
        );
        assert_eq!(r.opcode, op::ACK);
        let r = ask(&mut s, req(32, op::READ_FILE, sid, 0, &[]), false, T);
        assert_eq!(nak_code(&r), Some(FtpError::InvalidSession as u8));
    }

    #[test]
    fn nothing_outside_a_mount_is_reached() {
        let (mut s, d) = server();
        std::os::unix::fs::symlink(d.0.join("secret"), d.0.join("logs/link.ulg")).unwrap();
        std::os::unix::fs::symlink(&d.0, d.0.join("files/up")).unwrap();
        let secret = d.0.join("secret").to_string_lossy().into_owned();
        for (k, path) in [
            "/log/../secret",
            "/log/../../etc/passwd",
            "/files/up/secret",
            "/log/link.ulg",
            "/etc/passwd",
            secret.as_str(),
            "/log/..",
            "/log\\..\\secret",
        ]
        .iter()
        .enumerate()
        {
            let r = ask(
                &mut s,
                req(k as u16 * 2, op::OPEN_FILE_RO, 0, 0, path.as_bytes()),
                false,
                T,
            );
            assert_eq!(r.opcode, op::NAK, "{path} was opened");
            let r = ask(
                &mut s,
                req(
                    k as u16 * 2 + 100,
                    op::CALC_FILE_CRC32,
                    0,
                    0,
                    path.as_bytes(),
                ),
                false,
                T,
            );
            assert_eq!(r.opcode, op::NAK, "{path} was read");
        }
        // The links are not listed, nor removed through.
        let r = ask(
            &mut s,
            req(200, op::LIST_DIRECTORY, 0, 0, b"/log"),
            false,
            T,
        );
        assert_eq!(&r.data[..r.size as usize], b"Fa.ulg\t1000\0");
        let r = ask(
            &mut s,
            req(202, op::REMOVE_FILE, 0, 0, b"/files/up/secret"),
            false,
            T,
        );
        assert_eq!(nak_code(&r), Some(FtpError::FileProtected as u8));
        assert!(d.0.join("secret").exists());
        // Nothing is created outside either.
        let r = ask(
            &mut s,
            req(204, op::CREATE_FILE, 0, 0, b"/files/../x"),
            false,
            T,
        );
        assert_eq!(nak_code(&r), Some(FtpError::FileProtected as u8));
        assert!(!d.0.join("x").exists());
    }

    #[test]
    fn a_mounts_own_folder_is_never_removed_renamed_or_made() {
        // The fuzzer's finding: REMOVE_DIRECTORY "/files" (empty, disarmed) removed the mount.
        let (mut s, d) = server();
        let mut seq = 0;
        for (opcode, data) in [
            (op::REMOVE_DIRECTORY, &b"/files"[..]),
            (op::REMOVE_DIRECTORY, b"/files/"),
            (op::REMOVE_DIRECTORY, b"/log"),
            (op::CREATE_DIRECTORY, b"/files"),
            (op::RENAME, b"/files\0/files/inside"),
            (op::RENAME, b"/log\0/files/logs"),
            (op::TRUNCATE_FILE, b"/files"),
            (op::CREATE_FILE, b"/files"),
            (op::REMOVE_FILE, b"/files"),
        ] {
            seq += 2;
            let r = ask(&mut s, req(seq, opcode, 0, 0, data), false, T);
            assert!(r.opcode == op::NAK, "opcode {opcode} {data:?} was done");
        }
        assert!(d.0.join("files").is_dir() && d.0.join("logs/a.ulg").is_file());
        // Inside it, as before: a folder made and removed.
        let r = ask(
            &mut s,
            req(100, op::CREATE_DIRECTORY, 0, 0, b"/files/d"),
            false,
            T,
        );
        assert_eq!(r.opcode, op::ACK);
        let r = ask(
            &mut s,
            req(102, op::REMOVE_DIRECTORY, 0, 0, b"/files/d"),
            false,
            T,
        );
        assert_eq!(r.opcode, op::ACK);
        assert!(d.0.join("files").is_dir());
    }

    #[test]
    fn writes_only_into_files_and_only_disarmed() {
        let (mut s, d) = server();
        // Armed: nothing written or removed.
        for (k, (opcode, path)) in [
            (op::CREATE_FILE, &b"/files/new.txt"[..]),
            (op::REMOVE_FILE, b"/log/a.ulg"),
            (op::CREATE_DIRECTORY, b"/files/dir"),
        ]
        .into_iter()
        .enumerate()
        {
            let r = ask(&mut s, req(k as u16 * 2, opcode, 0, 0, path), true, T);
            assert_eq!(nak_code(&r), Some(FtpError::FileProtected as u8));
        }
        assert!(d.0.join("logs/a.ulg").exists());
        // The memory and log mounts are never written.
        let r = ask(
            &mut s,
            req(10, op::CREATE_FILE, 0, 0, b"/log/b.ulg"),
            false,
            T,
        );
        assert_eq!(nak_code(&r), Some(FtpError::FileProtected as u8));
        let r = ask(
            &mut s,
            req(12, op::REMOVE_FILE, 0, 0, b"/component/general.json"),
            false,
            T,
        );
        assert_eq!(nak_code(&r), Some(FtpError::FileProtected as u8));
        // Disarmed: create, write, read back, rename, a second create refused, remove.
        let r = ask(
            &mut s,
            req(20, op::CREATE_FILE, 0, 0, b"/files/new.txt"),
            false,
            T,
        );
        assert_eq!(r.opcode, op::ACK);
        let sid = r.session;
        let r = ask(&mut s, req(22, op::WRITE_FILE, sid, 0, b"hello "), false, T);
        assert_eq!(u32::from_le_bytes(r.data[..4].try_into().unwrap()), 6);
        let r = ask(&mut s, req(24, op::WRITE_FILE, sid, 6, b"world"), false, T);
        assert_eq!(r.opcode, op::ACK);
        // A retry of the last request gets the same reply, and writes nothing twice.
        let again = ask(&mut s, req(24, op::WRITE_FILE, sid, 6, b"world"), false, T);
        assert_eq!(again, r);
        ask(
            &mut s,
            req(26, op::TERMINATE_SESSION, sid, 0, &[]),
            false,
            T,
        );
        assert_eq!(fs::read(d.0.join("files/new.txt")).unwrap(), b"hello world");
        let r = ask(
            &mut s,
            req(28, op::CREATE_FILE, 0, 0, b"/files/new.txt"),
            false,
            T,
        );
        assert_eq!(nak_code(&r), Some(FtpError::FileExists as u8));
        let r = ask(
            &mut s,
            req(30, op::CALC_FILE_CRC32, 0, 0, b"/files/new.txt"),
            false,
            T,
        );
        assert_eq!(
            u32::from_le_bytes(r.data[..4].try_into().unwrap()),
            crc32(0, b"hello world")
        );
        let r = ask(
            &mut s,
            req(32, op::RENAME, 0, 0, b"/files/new.txt\0/files/old.txt\0"),
            false,
            T,
        );
        assert_eq!(r.opcode, op::ACK);
        let r = ask(
            &mut s,
            req(34, op::REMOVE_FILE, 0, 0, b"/files/old.txt"),
            false,
            T,
        );
        assert_eq!(r.opcode, op::ACK);
        assert!(!d.0.join("files/old.txt").exists());
        // A file past the cap is refused (ENOSPC).
        let r = ask(
            &mut s,
            req(40, op::OPEN_FILE_WO, 0, 0, b"/files/big"),
            false,
            T,
        );
        let sid = r.session;
        let r = ask(
            &mut s,
            req(42, op::WRITE_FILE, sid, MAX_WRITE_FILE as u32, b"x"),
            false,
            T,
        );
        assert_eq!((r.data[0], r.data[1]), (FtpError::FailErrno as u8, 28));
        // A log is removed disarmed.
        let r = ask(
            &mut s,
            req(44, op::REMOVE_FILE, 0, 0, b"/log/a.ulg"),
            false,
            T,
        );
        assert_eq!(r.opcode, op::ACK);
    }

    #[test]
    fn sessions_run_out_and_idle_ones_are_taken_back() {
        let (mut s, _d) = server();
        for k in 0..MAX_SESSIONS as u16 {
            let r = ask(
                &mut s,
                req(k * 2, op::OPEN_FILE_RO, 0, 0, b"/component/general.json"),
                false,
                T,
            );
            assert_eq!(r.opcode, op::ACK);
        }
        let r = ask(
            &mut s,
            req(100, op::OPEN_FILE_RO, 0, 0, b"/component/general.json"),
            false,
            T,
        );
        assert_eq!(nak_code(&r), Some(FtpError::NoSessionsAvailable as u8));
        let later = T + SESSION_IDLE;
        let r = ask(
            &mut s,
            req(102, op::OPEN_FILE_RO, 0, 0, b"/component/general.json"),
            false,
            later,
        );
        assert_eq!(r.opcode, op::ACK);
        // ResetSessions closes the sender's.
        ask(
            &mut s,
            req(104, op::RESET_SESSIONS, 0, 0, &[]),
            false,
            later,
        );
        assert!(s.sessions.iter().all(Option::is_none));
        // Hostile headers: an oversized size, an unknown opcode.
        let mut bad = req(106, op::READ_FILE, 0, 0, &[]);
        bad.size = 250;
        assert_eq!(
            nak_code(&reply(s.handle(&bad, ME, false, later))),
            Some(FtpError::InvalidDataSize as u8)
        );
        assert_eq!(
            nak_code(&ask(&mut s, req(108, 99, 0, 0, &[]), false, later)),
            Some(FtpError::UnknownCommand as u8)
        );
    }
}
