//! What survives a restart, in the state directory: the parameters, written atomically (a
//! temporary file, fsync, rename, fsync of the directory), so a crash in the middle of a write
//! leaves the old file or the new one, never half of one; and checked by a CRC when read back, so a
//! corrupt or truncated file is found and the defaults are used instead of half a table.
//!
//! The file is text, one `NAME VALUE` line per parameter that differs from its default, between a
//! header and a trailer that carries the CRC-32 of everything before it:
//!
//! ```text
//! T3PARAMS 1
//! MPC_XY_P 2.5
//! T3_FUSE_MODE 1
//! END 3a1f09c2
//! ```

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::params::{PARAMS, ParamStore, ParamValue};

/// The parameter file's name in the state directory.
pub const PARAMS_FILE: &str = "params.txt";
/// The mission, fence and rally points, as a QGroundControl `.plan` inside the same envelope.
pub const MISSION_FILE: &str = "mission.txt";

const HEADER: &str = "T3PARAMS 1\n";
const PLAN_HEADER: &str = "T3PLAN 1\n";

/// Why a stored file was not used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PersistError {
    /// Reading or writing failed.
    #[error("{path}: {reason}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        reason: String,
    },
    /// The file is not a whole parameter file (truncated, corrupt, or another format).
    #[error("{path}: {reason}; the defaults are used")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

fn crc32(text: &str) -> u32 {
    const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
    CRC.checksum(text.as_bytes())
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, flushed to the disk, renamed
/// over `path`, the directory flushed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_mode(path, bytes, 0o644)
}

/// [`write_atomic`] of a file only its owner may read (mode 0600 on Unix): a secret.
pub fn write_atomic_private(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_mode(path, bytes, 0o600)
}

fn write_atomic_mode(path: &Path, bytes: &[u8], mode: u32) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    // NAME.EXT.tmp: files that share a stem (signing.key, signing.timestamp) never share a
    // temporary.
    let mut tmp_name = path.file_name().unwrap_or_default().to_owned();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    {
        let mut opts = std::fs::OpenOptions::new();
        opts.write(true).create(true).truncate(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt as _;
            opts.mode(mode);
        }
        #[cfg(not(unix))]
        let _ = mode;
        let mut f = opts.open(&tmp)?;
        #[cfg(unix)]
        {
            // An existing temporary file keeps its mode: set it.
            use std::os::unix::fs::PermissionsExt as _;
            f.set_permissions(std::fs::Permissions::from_mode(mode))?;
        }
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)?;
    // The rename itself must reach the disk.
    std::fs::File::open(dir)?.sync_all()
}

/// The file's text for `store` (the parameters that differ from their defaults).
pub fn encode_params(store: &ParamStore) -> String {
    let mut body = String::new();
    for (i, def) in PARAMS.iter().enumerate() {
        if let Some((name, v)) = store.get(i)
            && v != def.default
        {
            match v {
                ParamValue::Int(x) => body += &format!("{name} {x}\n"),
                // Shortest text that reads back to the same f32.
                ParamValue::Real(x) => body += &format!("{name} {x:?}\n"),
            }
        }
    }
    seal(HEADER, &body)
}

/// The stored mission, fence and rally points as a file's text.
pub fn encode_plan(plan: &t3_mission::Plan) -> String {
    seal(PLAN_HEADER, &plan.to_plan_json())
}

/// Reads the mission file of `dir`: `Ok(None)` when there is none yet.
pub fn load_plan(dir: &Path) -> Result<Option<t3_mission::Plan>, PersistError> {
    let path = dir.join(MISSION_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => {
            return Err(PersistError::Io {
                reason: e.to_string(),
                path,
            });
        }
    };
    let body = unseal(PLAN_HEADER, &text, &path)?;
    t3_mission::Plan::from_plan_json(body, &path)
        .map(Some)
        .map_err(|e| PersistError::Corrupt {
            path: path.clone(),
            reason: e.to_string(),
        })
}

/// Keeps a file holding the newest text given to [`Saver::save`]: a task writes it atomically
/// whenever it changes (a burst of changes is one write of the last text), and tells which
/// generation it has written.
#[derive(Debug, Clone)]
pub struct Saver {
    tx: tokio::sync::watch::Sender<(u64, String)>,
    written: tokio::sync::watch::Receiver<(u64, bool)>,
}

impl Saver {
    /// Has `text` written; returns its generation (for [`Saver::saved`]).
    pub fn save(&self, text: String) -> u64 {
        let mut generation = 0;
        self.tx.send_modify(|(g, t)| {
            *g += 1;
            generation = *g;
            *t = text;
        });
        generation
    }

    /// The writes as they end: (generation, succeeded).
    pub fn results(&self) -> tokio::sync::watch::Receiver<(u64, bool)> {
        self.written.clone()
    }

    /// Waits until `generation` (or a newer text) is on the disk: whether that write succeeded;
    /// `false` too when the saver has stopped.
    pub async fn saved(&self, generation: u64) -> bool {
        let mut rx = self.written.clone();
        match rx.wait_for(|(g, _)| *g >= generation).await {
            Ok(w) => w.1,
            Err(_) => false,
        }
    }
}

/// The saver of `path` (see [`Saver`]), until `cancel`.
pub fn spawn_saver(path: PathBuf, cancel: tokio_util::sync::CancellationToken) -> Saver {
    let (tx, mut rx) = tokio::sync::watch::channel((0u64, String::new()));
    let (done, written) = tokio::sync::watch::channel((0u64, true));
    tokio::spawn(async move {
        loop {
            tokio::select! {
                _ = cancel.cancelled() => return,
                changed = rx.changed() => if changed.is_err() { return },
            }
            let (generation, text) = rx.borrow_and_update().clone();
            let p = path.clone();
            let ok = match tokio::task::spawn_blocking(move || write_atomic(&p, text.as_bytes()))
                .await
            {
                Ok(Ok(())) => true,
                Ok(Err(e)) => {
                    tracing::error!("{} not saved: {e}", path.display());
                    false
                }
                Err(e) => {
                    tracing::error!("{} not saved: {e}", path.display());
                    false
                }
            };
            done.send_replace((generation, ok));
        }
    });
    Saver { tx, written }
}

/// What a parameter file holds: the values to apply, and notes about lines that were passed over
/// (a name the table no longer has, a value out of its range).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StoredParams {
    /// Index into the table and value.
    pub values: Vec<(usize, ParamValue)>,
    /// Lines passed over, and why.
    pub skipped: Vec<String>,
}

/// `header`, `body`, and the trailer with the CRC-32 of both.
fn seal(header: &str, body: &str) -> String {
    let text = format!("{header}{body}");
    let crc = crc32(&text);
    text + &format!("END {crc:08x}\n")
}

/// The body of a sealed text, when its header and CRC check.
fn unseal<'a>(header: &str, text: &'a str, path: &Path) -> Result<&'a str, PersistError> {
    let corrupt = |reason: &str| PersistError::Corrupt {
        path: path.to_owned(),
        reason: reason.to_owned(),
    };
    if !text.starts_with(header) {
        return Err(corrupt(&format!("no {} header", header.trim_end())));
    }
    let Some(end) = text.rfind("END ") else {
        return Err(corrupt("truncated (no END line)"));
    };
    let (sealed, trailer) = text.split_at(end);
    // Exactly `END xxxxxxxx\n`: anything shorter is a truncated file.
    let crc = trailer
        .strip_prefix("END ")
        .and_then(|t| t.strip_suffix('\n'))
        .filter(|h| h.len() == 8)
        .and_then(|h| u32::from_str_radix(h, 16).ok())
        .ok_or_else(|| corrupt("truncated or unreadable END line"))?;
    if crc32(sealed) != crc {
        return Err(corrupt("CRC mismatch (corrupt or truncated)"));
    }
    Ok(&sealed[header.len()..])
}

/// Reads a parameter file's text; `path` names it in errors.
pub fn decode_params(text: &str, path: &Path) -> Result<StoredParams, PersistError> {
    let corrupt = |reason: &str| PersistError::Corrupt {
        path: path.to_owned(),
        reason: reason.to_owned(),
    };
    let body = unseal(HEADER, text, path)?;
    let mut out = StoredParams::default();
    for line in body.lines() {
        let Some((name, value)) = line.split_once(' ') else {
            return Err(corrupt("a line without a value"));
        };
        let Some(i) = crate::params::index_of(name) else {
            out.skipped.push(format!("{name}: no such parameter now"));
            continue;
        };
        let def = &PARAMS[i];
        let v = if def.default.is_int() {
            value.parse::<i32>().ok().map(ParamValue::Int)
        } else {
            value.parse::<f32>().ok().map(ParamValue::Real)
        };
        match v {
            Some(v) if (def.min..=def.max).contains(&v.as_f64()) => out.values.push((i, v)),
            _ => out.skipped.push(format!(
                "{name}: {value} is not a value in [{}, {}]",
                def.min, def.max
            )),
        }
    }
    Ok(out)
}

/// Reads the parameter file of `dir`: `Ok(None)` when there is none yet.
pub fn load_params(dir: &Path) -> Result<Option<StoredParams>, PersistError> {
    let path = dir.join(PARAMS_FILE);
    match std::fs::read_to_string(&path) {
        Ok(text) => decode_params(&text, &path).map(Some),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(PersistError::Io {
            reason: e.to_string(),
            path,
        }),
    }
}

/// Writes the parameter file of `dir` atomically.
pub fn save_params(dir: &Path, store: &ParamStore) -> Result<(), PersistError> {
    let path = dir.join(PARAMS_FILE);
    write_atomic(&path, encode_params(store).as_bytes()).map_err(|e| PersistError::Io {
        reason: e.to_string(),
        path,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;

    #[test]
    fn a_file_reads_back_and_any_damage_is_found() {
        let mut s = ParamStore::default();
        s.set("MPC_XY_P", 2.25, false).unwrap();
        s.set("T3_FUSE_MODE", f32::from_bits(1), true).unwrap();
        let text = encode_params(&s);
        let p = Path::new("params.txt");
        let back = decode_params(&text, p).unwrap();
        assert_eq!(back.values.len(), 2);
        let mut r = ParamStore::default();
        for (i, v) in back.values {
            r.set_index(i, v);
        }
        assert_eq!(r, s);
        // Every truncation and every flipped byte is refused.
        for n in 0..text.len() {
            assert!(decode_params(&text[..n], p).is_err(), "truncated at {n}");
        }
        let bytes = text.as_bytes();
        for i in 0..bytes.len() {
            let mut b = bytes.to_vec();
            b[i] ^= 0x01;
            if let Ok(t) = String::from_utf8(b) {
                assert!(decode_params(&t, p).is_err(), "byte {i} flipped");
            }
        }
        // A name the table lost, a value out of range: passed over, said, the rest applied.
        let text = seal(HEADER, "OLD_PARAM 3\nMPC_XY_P 99\nMPC_XY_P 1.75\n");
        let got = decode_params(&text, p).unwrap();
        assert_eq!(got.values, vec![(0, ParamValue::Real(1.75))]);
        assert_eq!(got.skipped.len(), 2, "{:?}", got.skipped);
    }

    #[test]
    fn the_atomic_write_replaces_the_file_whole() {
        let dir = std::env::temp_dir().join(format!("t3-persist-{}", std::process::id()));
        let mut s = ParamStore::default();
        assert_eq!(load_params(&dir).unwrap(), None, "no file yet");
        s.set("MPC_XY_P", 3.0, false).unwrap();
        save_params(&dir, &s).unwrap();
        s.set("MPC_XY_P", 4.0, false).unwrap();
        save_params(&dir, &s).unwrap();
        let got = load_params(&dir).unwrap().unwrap();
        assert_eq!(got.values, vec![(0, ParamValue::Real(4.0))]);
        assert!(!dir.join("params.txt.tmp").exists(), "no temporary left");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
