//! `t3d mission campaign`: Monte Carlo campaigns of missions. A spec ([`Spec`]) names plans and
//! the dispersions each run draws ([`Draw`]: from the campaign seed and the run's index alone,
//! so run `i` is the same on any machine, in any shard, in any order); the runs are flown on all
//! cores and judged as `t3d mission run` judges, one line each streamed to `runs.jsonl`
//! ([`RunRecord`]); then `summary.json` ([`summary`]), a report with plots ([`report`]) and
//! optionally a JUnit file. `--shard K/N` flies the runs `i ≡ K (mod N)` ([`Shard`]), and
//! [`merge`] joins shards' outputs into what the unsharded campaign writes.
//!
//! An output folder holds `campaign.json` (the spec, as flown, and the shard), `runs.jsonl`,
//! `summary.json` and `report/`. Memory stays flat in the number of runs: a run's trajectory is
//! dropped once its metrics are taken.

mod draw;
pub mod report;
mod shard;
mod spec;
mod summary;

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use rayon::prelude::*;

pub use draw::{Draw, Value};
pub use shard::Shard;
pub use spec::{Dispersion, FaultChoice, Range, Spec, SpecError, SpecFile};
pub use summary::{
    Landing, METRICS, Metrics, RunRecord, junit, landing, percentile, summary, wilson95,
};

use crate::batch::Batch;
use crate::mission_run::RunOptions;

/// Why a campaign or a merge could not be done (a run that fails is a result, not this).
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The spec was refused.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// Reading or writing the outputs.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Shard outputs that do not fit together.
    #[error("{0}")]
    Merge(String),
    /// A plot.
    #[error(transparent)]
    Report(#[from] crate::report::ReportError),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CampaignError + '_ {
    move |source| CampaignError::Io {
        path: path.to_owned(),
        source,
    }
}

/// What a campaign (or a merge) produced.
#[derive(Debug)]
pub struct Outcome {
    /// The records, sorted by index.
    pub records: Vec<RunRecord>,
    /// `summary.json`'s content.
    pub summary: serde_json::Value,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// Progress of a campaign, for a terminal's bar.
pub trait Progress: Sync {
    /// A run finished.
    fn run_done(&self, record: &RunRecord);
}

/// No progress shown.
pub struct Quiet;

impl Progress for Quiet {
    fn run_done(&self, _: &RunRecord) {}
}

/// Flies the runs of `spec` that are `shard`'s into `out`: `campaign.json`, `runs.jsonl` (a
/// line as each run ends), then `summary.json` and `report/`.
pub fn fly(
    spec: &Spec,
    shard: &Shard,
    out: &Path,
    progress: &dyn Progress,
) -> Result<Outcome, CampaignError> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    let spec_json = spec.to_json();
    let meta = serde_json::json!({
        "spec": spec_json,
        "shard": { "index": shard.index, "count": shard.count, "source": shard.source },
        "t3d": env!("CARGO_PKG_VERSION"),
    });
    write_json(&out.join("campaign.json"), &meta)?;
    let runs_path = out.join("runs.jsonl");
    let file = std::fs::File::create(&runs_path).map_err(io(&runs_path))?;
    let mut writer = std::io::BufWriter::new(file);
    let indices: Vec<u64> = (0..spec.file.runs).filter(|i| shard.has(*i)).collect();
    // The spec's corridor is the batch's (over each plan's criteria), as `mission run
    // --corridor` is.
    let base = RunOptions::default();
    let mut records = Vec::with_capacity(indices.len());
    let mut write_error = None;
    std::thread::scope(|s| {
        let (tx, rx) = std::sync::mpsc::channel::<RunRecord>();
        s.spawn(move || {
            indices.par_iter().for_each_with(tx, |tx, &i| {
                // The receiver outlives the senders (it drains until they are gone).
                let _ = tx.send(fly_one(spec, &base, i));
            });
        });
        for record in rx {
            if write_error.is_none() {
                let line = record.to_json().to_string();
                if let Err(e) = writeln!(writer, "{line}").and_then(|_| writer.flush()) {
                    write_error = Some(e);
                }
            }
            progress.run_done(&record);
            records.push(record);
        }
    });
    if let Some(e) = write_error {
        return Err(io(&runs_path)(e));
    }
    records.sort_by_key(|r| r.index);
    finish(out, &spec_json, records)
}

/// Flies run `i`.
fn fly_one(spec: &Spec, base: &RunOptions, i: u64) -> RunRecord {
    let draw = Draw::new(spec, i);
    let plan = &spec.plans[draw.plan];
    let command = draw.command(plan, spec.file.corridor_m);
    let result = draw.options(base).and_then(|opts| {
        Batch {
            opts,
            log_dir: None,
            corridor: spec.file.corridor_m,
        }
        .fly(plan)
        .map(|(r, _wall)| r)
    });
    RunRecord::new(
        &draw,
        &plan.display().to_string(),
        command,
        result.as_ref().map_err(Clone::clone),
    )
}

/// `summary.json` and the report of `records` (sorted) into `out`.
fn finish(
    out: &Path,
    spec_json: &serde_json::Value,
    records: Vec<RunRecord>,
) -> Result<Outcome, CampaignError> {
    let summary = summary(spec_json, &records);
    let summary_path = out.join("summary.json");
    write_json(&summary_path, &summary)?;
    let mut files = vec![
        out.join("campaign.json"),
        out.join("runs.jsonl"),
        summary_path,
    ];
    files.extend(report::write(&out.join("report"), &summary, &records)?);
    Ok(Outcome {
        records,
        summary,
        files,
    })
}

fn write_json(path: &Path, v: &serde_json::Value) -> Result<(), CampaignError> {
    let text = serde_json::to_string_pretty(v).unwrap_or_default() + "\n";
    std::fs::write(path, text).map_err(io(path))
}

/// Merges shard output folders `dirs` into `out`: their runs (each index once; a run in two
/// shards must be the same run) sorted by index into `runs.jsonl`, and the summary and report
/// the unsharded campaign writes. Shards of another campaign (another spec) are refused.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Outcome, CampaignError> {
    let mut spec: Option<serde_json::Value> = None;
    let mut lines: std::collections::BTreeMap<u64, (String, RunRecord)> = Default::default();
    let mut shards = Vec::new();
    for dir in dirs {
        let meta_path = dir.join("campaign.json");
        let text = std::fs::read_to_string(&meta_path).map_err(io(&meta_path))?;
        let meta: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| CampaignError::Merge(format!("{}: not JSON: {e}", meta_path.display())))?;
        let this = meta
            .get("spec")
            .cloned()
            .ok_or_else(|| CampaignError::Merge(format!("{}: no `spec`", meta_path.display())))?;
        match &spec {
            None => spec = Some(this),
            Some(s) if *s != this => {
                return Err(CampaignError::Merge(format!(
                    "{}: another campaign's shard (its spec differs from {}'s)",
                    dir.display(),
                    dirs[0].display()
                )));
            }
            Some(_) => {}
        }
        shards.push(meta.get("shard").cloned().unwrap_or_default());
        let runs_path = dir.join("runs.jsonl");
        let file = std::fs::File::open(&runs_path).map_err(io(&runs_path))?;
        for (n, line) in std::io::BufReader::new(file).lines().enumerate() {
            let line = line.map_err(io(&runs_path))?;
            if line.trim().is_empty() {
                continue;
            }
            let bad = |why: String| {
                CampaignError::Merge(format!("{}:{}: {why}", runs_path.display(), n + 1))
            };
            let v: serde_json::Value =
                serde_json::from_str(&line).map_err(|e| bad(format!("not JSON: {e}")))?;
            let record = RunRecord::from_json(&v).map_err(bad)?;
            match lines.get(&record.index) {
                Some((other, _)) if *other != line => {
                    return Err(bad(format!(
                        "run {} is in two shards with different results",
                        record.index
                    )));
                }
                _ => {
                    lines.insert(record.index, (line, record));
                }
            }
        }
    }
    let spec = spec.ok_or_else(|| CampaignError::Merge("no shard folders".into()))?;
    let runs = spec.get("runs").and_then(|r| r.as_u64()).unwrap_or(0);
    if let Some(i) = (0..runs).find(|i| !lines.contains_key(i)) {
        let missing = (0..runs).filter(|i| !lines.contains_key(i)).count();
        return Err(CampaignError::Merge(format!(
            "{missing} of the campaign's {runs} runs are in none of the shards (the first: run \
             {i}); shards given: {}",
            shards
                .iter()
                .map(|s| format!(
                    "{}/{}",
                    s.get("index").unwrap_or(&serde_json::Value::Null),
                    s.get("count").unwrap_or(&serde_json::Value::Null)
                ))
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let meta = serde_json::json!({
        "spec": spec,
        "shard": { "index": 0, "count": 1, "source": format!("merged from {} shards", dirs.len()) },
        "t3d": env!("CARGO_PKG_VERSION"),
    });
    write_json(&out.join("campaign.json"), &meta)?;
    let runs_path = out.join("runs.jsonl");
    let mut text = String::new();
    for (line, _) in lines.values() {
        text.push_str(line);
        text.push('\n');
    }
    std::fs::write(&runs_path, text).map_err(io(&runs_path))?;
    let records = lines.into_values().map(|(_, r)| r).collect();
    finish(out, &spec, records)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(dispersion: &str) -> Result<Spec, String> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/missions");
        Spec::parse(
            &format!("plans = [\"square.plan\"]\nruns = 50\nseed = 9\n[dispersion]\n{dispersion}"),
            &dir,
            "test",
        )
    }

    #[test]
    fn a_run_draws_the_same_from_its_index_alone_and_keys_do_not_shift_each_other() {
        let a = spec("wind_speed_m_s = [0.0, 8.0]\ngnss = [\"rtk\", \"standard\"]").unwrap();
        let b = spec(
            "wind_speed_m_s = [0.0, 8.0]\ngnss = [\"rtk\", \"standard\"]\nfp_mass_kg = [1.1, 1.3]\n\
             faults = [\"gnss-loss@20..40\", \"none\"]",
        )
        .unwrap();
        // Any order of drawing gives each index the same draw.
        let forward: Vec<Draw> = (0..50).map(|i| Draw::new(&a, i)).collect();
        let backward: Vec<Draw> = (0..50).rev().map(|i| Draw::new(&a, i)).collect();
        assert!(forward.iter().eq(backward.iter().rev()));
        for i in 0..50 {
            let (x, y) = (Draw::new(&a, i), Draw::new(&b, i));
            // The keys both have are drawn the same: adding keys changed nothing else.
            assert_eq!(x.seed, y.seed);
            assert_eq!(x.get("wind_speed_m_s"), y.get("wind_speed_m_s"));
            assert_eq!(x.get("gnss"), y.get("gnss"));
            let Some(Value::Num(m)) = y.get("fp_mass_kg") else {
                panic!("no fp_mass_kg")
            };
            assert!((1.1..=1.3).contains(m));
            if let Some(f) = y.fault() {
                let t: f64 = f.trim_start_matches("gnss-loss@").parse().unwrap();
                assert!((20.0..=40.0).contains(&t), "{f}");
            }
        }
        // The draws spread: different seeds and winds over the runs, both grades.
        let winds: std::collections::BTreeSet<u64> = forward
            .iter()
            .filter_map(|d| match d.get("wind_speed_m_s") {
                Some(Value::Num(x)) => Some(x.to_bits()),
                _ => None,
            })
            .collect();
        assert!(
            winds.len() > 40,
            "{} distinct winds in 50 runs",
            winds.len()
        );
        let standard = forward
            .iter()
            .filter(|d| d.get("gnss") == Some(&Value::Text("standard".into())))
            .count();
        assert!((10..=40).contains(&standard), "{standard} of 50 standard");
        // Another campaign seed, other draws.
        let mut c = a.clone();
        c.file.seed = 10;
        assert_ne!(Draw::new(&c, 0).seed, Draw::new(&a, 0).seed);
    }

    #[test]
    fn a_spec_is_refused_with_the_key_that_is_wrong() {
        for (text, want) in [
            ("wind_sped_m_s = [0.0, 3.0]", "wind_sped_m_s"),
            ("wind_speed_m_s = [3.0, 1.0]", "wind_speed_m_s"),
            ("wind_speed_m_s = [0.0, 1.0, 2.0]", "3 numbers"),
            ("wind_speed_m_s = [0.0, 99.0]", "outside"),
            ("fp_mass_kg = [0.1, 1.0]", "FP mass"),
            ("fp_cg_x_m = [-0.5, 0.0]", "CG offset x"),
            ("gnss = [\"rtk\", \"galileo\"]", "galileo"),
            ("servo_mode = []", "empty"),
            ("faults = [\"gnss-lost@20\"]", "unknown fault"),
            ("faults = [\"gnss-loss@40..20\"]", "ends before"),
            ("faults = [\"gnss-loss\"]", "KIND@SECONDS"),
        ] {
            let e = spec(text).unwrap_err();
            assert!(e.contains(want), "{text}: {e}");
        }
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
        let e = Spec::parse("plans = [\"nope.plan\"]\nruns = 1\nseed = 1\n", dir, "t").unwrap_err();
        assert!(e.contains("nope.plan"), "{e}");
        let e = Spec::parse("plans = []\nruns = 1\nseed = 1\n", dir, "t").unwrap_err();
        assert!(e.contains("plans"), "{e}");
        let e = Spec::parse("plan = [\"x\"]\nruns = 1\nseed = 1\n", dir, "t").unwrap_err();
        assert!(e.contains("plan"), "{e}");
        let e = spec("").map(|_| ()).and_then(|_| {
            Spec::parse("plans = [\"a\"]\nruns = 0\nseed = 1\n", dir, "t").map(|_| ())
        });
        assert!(e.unwrap_err().contains("runs"));
    }

    #[test]
    fn the_statistics_are_the_textbook_ones() {
        // Wilson at 95 %: 8 of 10 is [0.490, 0.943].
        let [lo, hi] = wilson95(8, 10);
        assert!(
            (lo - 0.4902).abs() < 1e-3 && (hi - 0.9433).abs() < 1e-3,
            "{lo} {hi}"
        );
        assert_eq!(wilson95(10, 10)[1], 1.0);
        assert_eq!(wilson95(0, 10)[0], 0.0);
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), 50.0);
        assert_eq!(percentile(&v, 95.0), 95.0);
        assert_eq!(percentile(&v, 100.0), 100.0);
    }
}
