//! `t3d mission campaign` and `t3d mission merge`: the binary's edge (flags, the progress bar,
//! the printed summary, exit codes) around `t3_daemon::campaign`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicU64, Ordering};

use t3_daemon::campaign::{self, Progress, RunRecord, Shard, Spec};

/// The bar: runs done, passed, failed, ETA.
struct Bar {
    bar: indicatif::ProgressBar,
    passed: AtomicU64,
    failed: AtomicU64,
}

impl Progress for Bar {
    fn run_done(&self, r: &RunRecord) {
        let (p, f) = if r.passed {
            (
                self.passed.fetch_add(1, Ordering::Relaxed) + 1,
                self.failed.load(Ordering::Relaxed),
            )
        } else {
            (
                self.passed.load(Ordering::Relaxed),
                self.failed.fetch_add(1, Ordering::Relaxed) + 1,
            )
        };
        self.bar.inc(1);
        self.bar.set_message(format!("{p} passed, {f} failed"));
    }
}

/// `t3d mission campaign SPEC [--runs N] [--shard K/N|auto] [--out DIR] [--json] [--junit F]`.
pub(crate) fn run(
    spec_path: &Path,
    runs: Option<u64>,
    shard: Option<&str>,
    out: Option<PathBuf>,
    json: bool,
    junit: Option<PathBuf>,
) -> ExitCode {
    let mut spec = match Spec::load(spec_path) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("t3d: {e}");
            return ExitCode::from(2);
        }
    };
    if let Some(n) = runs {
        if n == 0 || n > 1_000_000 {
            eprintln!("t3d: --runs {n}: expected 1..=1000000");
            return ExitCode::from(2);
        }
        spec.file.runs = n;
    }
    let shard = match shard {
        None => Shard::whole(),
        Some("auto") => match Shard::from_env(|k| std::env::var(k).ok()) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("t3d: {e}");
                return ExitCode::from(2);
            }
        },
        Some(text) => match Shard::parse(text) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("t3d: {e}");
                return ExitCode::from(2);
            }
        },
    };
    if shard.count > 1 {
        eprintln!(
            "t3d: shard {}/{} from {}",
            shard.index, shard.count, shard.source
        );
    }
    let out = out.unwrap_or_else(|| PathBuf::from(format!("campaign-{}", spec.name)));
    let mine = (0..spec.file.runs).filter(|i| shard.has(*i)).count() as u64;
    let bar = if std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(mine)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs, {msg}, {elapsed} (ETA {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let progress = Bar {
        bar,
        passed: AtomicU64::new(0),
        failed: AtomicU64::new(0),
    };
    #[allow(clippy::disallowed_methods)] // the wall time is what the operator is told
    let started = std::time::Instant::now();
    let outcome = campaign::fly(&spec, &shard, &out, &progress);
    progress.bar.finish_and_clear();
    #[allow(clippy::disallowed_methods)]
    let wall = started.elapsed().as_secs_f64();
    finish(outcome, json, junit.as_deref(), &spec.name, Some(wall))
}

/// `t3d mission merge DIR… --out DIR [--json] [--junit F]`.
pub(crate) fn merge(dirs: &[PathBuf], out: &Path, json: bool, junit: Option<PathBuf>) -> ExitCode {
    let outcome = campaign::merge(dirs, out);
    let name = outcome
        .as_ref()
        .ok()
        .and_then(|o| o.summary["campaign"].as_str().map(str::to_string))
        .unwrap_or_default();
    finish(outcome, json, junit.as_deref(), &name, None)
}

fn finish(
    outcome: Result<campaign::Outcome, campaign::CampaignError>,
    json: bool,
    junit: Option<&Path>,
    name: &str,
    wall: Option<f64>,
) -> ExitCode {
    let o = match outcome {
        Ok(o) => o,
        Err(e) => {
            eprintln!("t3d: {e}");
            return ExitCode::from(2);
        }
    };
    if let Some(path) = junit
        && let Err(e) = std::fs::write(path, campaign::junit(name, &o.records))
    {
        eprintln!("t3d: {}: {e}", path.display());
        return ExitCode::from(2);
    }
    let s = &o.summary;
    if json {
        println!("{s}");
    } else {
        let pct = |x: &serde_json::Value| x.as_f64().unwrap_or(f64::NAN) * 100.0;
        println!(
            "campaign {}: {} of {} runs passed ({:.1} %, 95 % interval {:.1}–{:.1} %){}",
            s["campaign"].as_str().unwrap_or(""),
            s["passed"],
            s["runs"],
            pct(&s["pass_rate"]),
            pct(&s["pass_rate_ci95"][0]),
            pct(&s["pass_rate_ci95"][1]),
            wall.map_or(String::new(), |w| format!(" in {w:.1} s wall"))
        );
        for (key, what, _) in campaign::METRICS {
            let m = &s["metrics"][key];
            let f = |k: &str| m[k].as_f64().map_or("–".into(), |x| format!("{x:.2}"));
            println!(
                "  {what}: p50 {} p95 {} max {}",
                f("p50"),
                f("p95"),
                f("max")
            );
        }
        let crashed = s["crashed"].as_array().map_or(0, Vec::len);
        if crashed > 0 {
            println!(
                "  {crashed} runs crashed (a fault's run passes after a flight termination): {}",
                s["crashed"]
            );
        }
        if let Some(cep) = s["landing"]["cep_m"].as_f64() {
            println!("  landing CEP {cep:.2} m");
        }
        for f in s["failures"].as_array().into_iter().flatten().take(10) {
            println!(
                "  failed run {}: {}\n    {}",
                f["index"],
                f["reasons"][0].as_str().unwrap_or(""),
                f["command"].as_str().unwrap_or("")
            );
        }
        if let Some(dir) = o.files.iter().find(|f| f.ends_with("summary.json")) {
            println!("  wrote {}", dir.display());
        }
    }
    if s["failed"].as_u64().unwrap_or(0) > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}
