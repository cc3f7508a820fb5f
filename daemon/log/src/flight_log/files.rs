//! The flight log's files: named by the vehicle's UTC date and time, opened with the formats and
//! the parameter table, flushed and synced, the oldest removed above the directory's size limit;
//! and the writer's failures, told the flight thread and rate-limited in the daemon's log.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;

use t3_core::FuselageMode;

use super::topics::{formats, param};
use super::{LogConfig, LogSample};
use crate::ulog::{Level, Writer};

/// A UTC time as `YYYY-MM-DD_HH-MM-SS` (the proleptic Gregorian calendar, no time zone).
pub fn file_stamp(utc: f64) -> String {
    let secs = if utc.is_finite() && utc > 0.0 {
        utc as i64
    } else {
        0
    };
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Days since 1970-01-01 to a civil date (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}-{m:02}-{d:02}_{:02}-{:02}-{:02}",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}

pub(super) struct Open {
    pub(super) file: std::io::BufWriter<std::fs::File>,
    pub(super) writer: Writer,
    pub(super) path: PathBuf,
    pub(super) last_state: Option<(
        bool,
        t3_vehicle::commander::FlightMode,
        FuselageMode,
        t3_vehicle::failsafe::FaultSet,
        t3_vehicle::failsafe::Action,
    )>,
    pub(super) last_event: u32,
    pub(super) last_note: u32,
    /// When each topic was last written (their intervals).
    pub(super) pacer: super::topics::Pacer,
}

pub(super) fn open(
    cfg: &LogConfig,
    s: &LogSample,
    params: &[(usize, f64)],
    vehicle: &str,
) -> std::io::Result<Open> {
    std::fs::create_dir_all(&cfg.dir)?;
    let stamp = file_stamp(s.utc.unwrap_or(0.0));
    let mut path = cfg.dir.join(format!("{stamp}.ulg"));
    let mut k = 1;
    while path.exists() {
        path = cfg.dir.join(format!("{stamp}_{k}.ulg"));
        k += 1;
    }
    let file = std::io::BufWriter::new(std::fs::File::create(&path)?);
    let mut writer = Writer::new(s.tick.now.as_micros());
    writer.info("sys_name", "t3d");
    writer.info("ver_sw", env!("CARGO_PKG_VERSION"));
    writer.info("ver_hw", "T3-multirotor");
    if !vehicle.is_empty() {
        writer.info("t3_vehicle", vehicle);
    }
    for f in formats() {
        writer.format(f);
    }
    // Every parameter of the table: its value at start where one was set, else its default.
    for (i, def) in t3_vehicle::params::PARAMS.iter().enumerate() {
        let v = params
            .iter()
            .rev()
            .find(|(k, _)| *k == i)
            .map_or(def.default.as_f64(), |(_, v)| *v);
        param(&mut writer, i, v);
    }
    Ok(Open {
        file,
        writer,
        path,
        last_state: None,
        last_event: s.snapshot.events.count(),
        last_note: s.snapshot.hal_note.seq,
        pacer: super::topics::Pacer::default(),
    })
}

pub(super) fn flush(o: &mut Open) -> std::io::Result<()> {
    use std::io::Write as _;
    let bytes = o.writer.take();
    o.file.write_all(&bytes)
}

pub(super) fn close(mut o: Open, dropped: u64) {
    use std::io::Write as _;
    if dropped > 0 {
        let t = 0;
        o.writer.log(
            Level::Warning,
            t,
            &format!("{dropped} log samples dropped (the logger fell behind)"),
        );
    }
    let r = flush(&mut o)
        .and_then(|()| o.file.flush())
        .and_then(|()| o.file.get_ref().sync_all());
    match r {
        Ok(()) => tracing::info!("flight log {}", o.path.display()),
        Err(e) => tracing::error!("flight log {}: {e}", o.path.display()),
    }
}

/// Removes the oldest logs until the directory holds at most `max` bytes of them.
pub(super) fn rotate(dir: &Path, max: u64) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut logs: Vec<(PathBuf, u64)> = entries
        .filter_map(Result::ok)
        .filter(|e| e.path().extension().is_some_and(|x| x == "ulg"))
        .filter_map(|e| Some((e.path(), e.metadata().ok()?.len())))
        .collect();
    logs.sort(); // names are date and time: oldest first
    let mut total: u64 = logs.iter().map(|l| l.1).sum();
    for (p, n) in logs {
        if total <= max {
            break;
        }
        if std::fs::remove_file(&p).is_ok() {
            tracing::info!(
                "flight log {} removed (log directory above its size limit)",
                p.display()
            );
            total -= n;
        }
    }
}

/// The writer's failures: the flag the flight thread reads, and the error lines rate-limited
/// (the first, then one every [`FAILURE_REPORT_INTERVAL`] with how many were like it), so a full
/// disk is one line in ten seconds, not seven a second.
pub(super) struct Failures {
    failing: Arc<std::sync::atomic::AtomicBool>,
    /// When the last line was written, and how many failures since.
    state: std::cell::Cell<(Option<std::time::Instant>, u64)>,
    /// When opening a file was last tried while failing.
    last_try: std::cell::Cell<Option<std::time::Instant>>,
}

/// How often a persisting log failure is written to the daemon's own log.
const FAILURE_REPORT_INTERVAL: std::time::Duration = std::time::Duration::from_secs(10);

impl Failures {
    pub(super) fn new(failing: Arc<std::sync::atomic::AtomicBool>) -> Self {
        Self {
            failing,
            state: std::cell::Cell::new((None, 0)),
            last_try: std::cell::Cell::new(None),
        }
    }

    pub(super) fn failed(&self, what: &dyn std::fmt::Display) {
        self.failing.store(true, Ordering::Relaxed);
        #[allow(clippy::disallowed_methods)] // rate-limiting the logger's own error lines
        let now = std::time::Instant::now();
        let (last, suppressed) = self.state.get();
        if last.is_none_or(|l| now - l >= FAILURE_REPORT_INTERVAL) {
            if suppressed > 0 {
                tracing::error!("flight log: {what} (and {suppressed} more failures)");
            } else {
                tracing::error!("flight log: {what}");
            }
            self.state.set((Some(now), 0));
        } else {
            self.state.set((last, suppressed + 1));
        }
    }

    pub(super) fn succeeded(&self) {
        if self.failing.swap(false, Ordering::Relaxed) {
            tracing::info!("flight log: written again");
            self.state.set((None, 0));
        }
    }

    /// Whether to try opening a log again now (once a second while it fails).
    pub(super) fn may_retry(&self) -> bool {
        if !self.failing.load(Ordering::Relaxed) {
            return true;
        }
        #[allow(clippy::disallowed_methods)] // pacing the retries of a failing disk
        let now = std::time::Instant::now();
        match self.last_try.get() {
            Some(t) if now - t < std::time::Duration::from_secs(1) => false,
            _ => {
                self.last_try.set(Some(now));
                true
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_removes_the_oldest_logs_above_the_limit() {
        let dir = std::env::temp_dir().join(format!("t3-rotate-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap_or_default();
        for (name, n) in [
            ("2026-01-01_00-00-00", 400),
            ("2026-01-02_00-00-00", 300),
            ("2026-01-03_00-00-00", 200),
        ] {
            std::fs::write(dir.join(format!("{name}.ulg")), vec![0u8; n]).unwrap_or_default();
        }
        std::fs::write(dir.join("notes.txt"), vec![0u8; 1000]).unwrap_or_default();
        rotate(&dir, 600);
        let mut left: Vec<String> = std::fs::read_dir(&dir)
            .map(|rd| {
                rd.filter_map(Result::ok)
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        left.sort();
        assert_eq!(
            left,
            [
                "2026-01-02_00-00-00.ulg",
                "2026-01-03_00-00-00.ulg",
                "notes.txt"
            ],
            "the oldest log went, other files stay"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn file_names_are_utc_dates() {
        assert_eq!(file_stamp(0.0), "1970-01-01_00-00-00");
        assert_eq!(file_stamp(1_797_170_709.0), "2026-12-13_14-05-09");
        assert_eq!(file_stamp(951_782_400.0), "2000-02-29_00-00-00");
    }
}
