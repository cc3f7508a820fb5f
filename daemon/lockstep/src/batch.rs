//! `t3d mission run` over many plans: the files an argument names (a file, every plan of a
//! folder, a glob's matches), each flown with its criteria (the flags, else the plan's companion
//! file, else the defaults) on rayon's work-stealing pool over all cores, the results in the order
//! of the files; their text and JSON reports, and the JUnit file CI engines read.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::mission_run::{RunOptions, RunResult, run};

/// How each plan of a batch is flown.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// The options every plan starts from.
    pub opts: RunOptions,
    /// Each plan's flight log goes in a folder of this one named after the plan.
    pub log_dir: Option<PathBuf>,
    /// The track corridor, m, over what a companion file says.
    pub corridor: Option<f64>,
}

/// One plan's outcome: its result and the wall time it took (s), or why it was not flown.
#[derive(Debug)]
pub struct Outcome {
    /// The plan file.
    pub file: PathBuf,
    /// The result and wall seconds, or the error.
    pub result: Result<(RunResult, f64), String>,
}

impl Batch {
    /// Flies one plan file.
    #[allow(clippy::disallowed_methods)] // the wall time a run took is part of its report
    pub fn fly(&self, file: &Path) -> Result<(RunResult, f64), String> {
        let plan = t3_mission::Plan::load(file).map_err(|e| e.to_string())?;
        let mut opts = self.opts.clone();
        // One folder per mission: a batch's logs never collide.
        opts.log_dir = self
            .log_dir
            .as_ref()
            .map(|d| d.join(file.file_stem().unwrap_or_default()));
        if let Some(c) = t3_mission::Criteria::beside(file).map_err(|e| e.to_string())? {
            opts.corridor_m = c.corridor_m.unwrap_or(opts.corridor_m);
            opts.level_tilt_deg = c.level_tilt_deg.unwrap_or(opts.level_tilt_deg);
            opts.timeout_s = c.timeout_s.or(opts.timeout_s);
        }
        if let Some(c) = self.corridor {
            opts.corridor_m = c;
        }
        let start = std::time::Instant::now();
        let r = run(&plan, &opts).map_err(|e| format!("{}: {e}", file.display()))?;
        Ok((r, start.elapsed().as_secs_f64()))
    }

    /// Flies every plan, in parallel when there are several (a progress bar on stderr when
    /// `progress`); the outcomes in the order of `paths`.
    pub fn run(&self, paths: &[PathBuf], progress: bool) -> Vec<Outcome> {
        let bar = if progress && paths.len() > 1 {
            indicatif::ProgressBar::new(paths.len() as u64)
        } else {
            indicatif::ProgressBar::hidden()
        };
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} missions {msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        let outcomes = paths
            .par_iter()
            .map(|p| {
                let o = Outcome {
                    result: self.fly(p),
                    file: p.clone(),
                };
                bar.set_message(p.display().to_string());
                bar.inc(1);
                o
            })
            .collect();
        bar.finish_and_clear();
        outcomes
    }
}

/// The plan files an argument names: a file, every plan in a folder, or a glob's matches.
pub fn expand(arg: &str) -> Result<Vec<PathBuf>, String> {
    let is_plan = |p: &Path| {
        matches!(
            p.extension().and_then(|e| e.to_str()),
            Some("plan" | "waypoints")
        )
    };
    let path = Path::new(arg);
    if path.is_dir() {
        let mut v: Vec<_> = std::fs::read_dir(path)
            .map_err(|e| format!("{arg}: {e}"))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| is_plan(p))
            .collect();
        v.sort();
        if v.is_empty() {
            return Err(format!("{arg}: no .plan or .waypoints files"));
        }
        return Ok(v);
    }
    if arg.contains(['*', '?', '[']) {
        let mut v: Vec<_> = glob::glob(arg)
            .map_err(|e| format!("{arg}: {e}"))?
            .filter_map(Result::ok)
            .filter(|p| p.is_file())
            .collect();
        v.sort();
        if v.is_empty() {
            return Err(format!("{arg}: matches no file"));
        }
        return Ok(v);
    }
    Ok(vec![path.to_owned()])
}

/// `--wind SPEED[@FROM_DEG]`: m/s (0–30) and the direction it blows from, degrees.
pub fn parse_wind(text: &str) -> Result<(f64, f64), String> {
    let (speed, dir) = match text.split_once('@') {
        Some((s, d)) => (s, Some(d)),
        None => (text, None),
    };
    let speed: f64 = speed
        .parse()
        .map_err(|_| format!("--wind: `{speed}` is not a speed in m/s"))?;
    let dir: f64 = match dir {
        Some(d) => d
            .parse()
            .map_err(|_| format!("--wind: `{d}` is not a direction in degrees"))?,
        None => 0.0,
    };
    if !(speed.is_finite() && (0.0..=30.0).contains(&speed) && dir.is_finite()) {
        return Err(format!(
            "--wind: {speed} m/s @ {dir}° is out of range (0–30 m/s)"
        ));
    }
    Ok((speed, dir))
}

/// A JUnit `<failure>` element: the first reason its message, all of them its text.
pub(crate) fn junit_failure(reasons: &[String]) -> String {
    format!(
        "      <failure message=\"{}\">{}</failure>\n",
        xml_escape(reasons.first().map_or("failed", |s| s.as_str())),
        xml_escape(&reasons.join("\n"))
    )
}

/// `s` for XML text and attributes.
pub(crate) fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The JUnit XML of a batch that took `wall` s: a test case per plan, failures with their
/// reasons, plans not flown as errors.
pub fn junit(outcomes: &[Outcome], wall: f64) -> String {
    let failures = outcomes
        .iter()
        .filter(|o| matches!(&o.result, Ok((r, _)) if !r.passed))
        .count();
    let errors = outcomes.iter().filter(|o| o.result.is_err()).count();
    let mut x = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites name=\"t3d missions\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\" time=\"{wall:.3}\">\n  <testsuite name=\"missions\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\" time=\"{wall:.3}\">\n",
        outcomes.len(),
        outcomes.len()
    );
    for o in outcomes {
        let name = xml_escape(&o.file.display().to_string());
        match &o.result {
            Ok((r, w)) => {
                x.push_str(&format!(
                    "    <testcase name=\"{name}\" classname=\"missions\" time=\"{w:.3}\">\n"
                ));
                if !r.passed {
                    x.push_str(&junit_failure(&r.reasons));
                }
                x.push_str(&format!(
                    "      <system-out>{:.1} s simulated; track error max {:.2} m; energy {:.2} Wh</system-out>\n    </testcase>\n",
                    r.sim_time_s, r.max_track_error_m, r.energy_wh
                ));
            }
            Err(e) => x.push_str(&format!(
                "    <testcase name=\"{name}\" classname=\"missions\" time=\"0\">\n      <error message=\"{}\"/>\n    </testcase>\n",
                xml_escape(e)
            )),
        }
    }
    x.push_str("  </testsuite>\n</testsuites>\n");
    x
}

/// One plan's result as the JSON object `t3d mission run --json` prints.
pub fn result_json(file: &Path, seed: u64, r: &RunResult, wall: f64) -> serde_json::Value {
    let wps: Vec<serde_json::Value> = r
        .waypoints
        .iter()
        .map(|w| {
            serde_json::json!({
                "seq": w.seq,
                "reached_at_s": w.reached_at,
                "error_m": w.error_m,
                "acceptance_m": w.acceptance_m,
            })
        })
        .collect();
    serde_json::json!({
        "mission": file.display().to_string(),
        "passed": r.passed,
        "reasons": r.reasons,
        "seed": seed,
        "sim_time_s": r.sim_time_s,
        "wall_time_s": wall,
        "waypoints": wps,
        "max_fuselage_tilt_deg": r.max_fuselage_tilt_deg,
        "max_level_tilt_deg": r.max_level_tilt_deg,
        "max_tgp_tilt_deg": r.max_tgp_tilt_deg,
        "max_track_error_m": r.max_track_error_m,
        "energy_wh": r.energy_wh,
        "failsafes": r.failsafes.iter().map(|(t, f, a)| serde_json::json!({
            "t_s": t, "fault": f.name(), "action": a.name(),
        })).collect::<Vec<_>>(),
        "faults_seen": r.faults_seen.iter().map(|f| f.name()).collect::<Vec<_>>(),
        "events": r.events.iter().map(|(t, e)| serde_json::json!({
            "t_s": t, "text": e,
        })).collect::<Vec<_>>(),
        "final_position_m": [r.final_position[0], r.final_position[1], r.final_position[2]],
        "impact_speed_m_s": r.impact_speed,
        "crashed": r.crashed,
    })
}

/// One plan's result as the text `t3d mission run` prints.
pub fn result_text(file: &Path, seed: u64, r: &RunResult, wall: f64) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    // Writing into a String cannot fail.
    let _ = writeln!(
        s,
        "mission {} (seed {seed}): {}",
        file.display(),
        if r.passed { "PASSED" } else { "FAILED" }
    );
    for w in &r.waypoints {
        let _ = writeln!(
            s,
            "  waypoint {:>3}: {} closest {:.2} m (acceptance {:.1} m)",
            w.seq,
            w.reached_at.map_or("not reached".to_owned(), |t| format!(
                "reached at {t:7.2} s,"
            )),
            w.error_m,
            w.acceptance_m
        );
    }
    let _ = writeln!(
        s,
        "  track error max {:.2} m; fuselage tilt max {:.2}° ({:.2}° while level), TGP tilt max {:.2}°; energy {:.2} Wh",
        r.max_track_error_m,
        r.max_fuselage_tilt_deg,
        r.max_level_tilt_deg,
        r.max_tgp_tilt_deg,
        r.energy_wh
    );
    for (t, f, a) in &r.failsafes {
        let _ = writeln!(s, "  failsafe at {t:7.2} s: {} -> {}", f.name(), a.name());
    }
    for why in &r.reasons {
        let _ = writeln!(s, "  FAIL: {why}");
    }
    let _ = writeln!(
        s,
        "  {:.1} s simulated in {:.3} s wall ({:.0}× real time)",
        r.sim_time_s,
        wall,
        r.sim_time_s / wall.max(1e-9)
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wind_is_a_speed_and_a_direction_in_range() {
        assert_eq!(parse_wind("5@270"), Ok((5.0, 270.0)));
        assert_eq!(parse_wind("3"), Ok((3.0, 0.0)));
        for bad in ["fast", "5@west", "31", "-1", "NaN", "inf@0", "5@inf"] {
            assert!(parse_wind(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn junit_counts_failures_and_errors_and_escapes() {
        let outcomes = vec![Outcome {
            file: PathBuf::from("a<b>.plan"),
            result: Err("no \"such\" file & more".into()),
        }];
        let x = junit(&outcomes, 1.5);
        assert!(
            x.contains("tests=\"1\" failures=\"0\" errors=\"1\" time=\"1.500\""),
            "{x}"
        );
        assert!(x.contains("name=\"a&lt;b&gt;.plan\""), "{x}");
        assert!(x.contains("no &quot;such&quot; file &amp; more"), "{x}");
    }
}
