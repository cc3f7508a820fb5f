//! A run's record (`runs.jsonl`, one line each) and the campaign's summary (`summary.json`) and
//! JUnit file: pure functions of the records sorted by index, so that the merged shards of a
//! campaign give what the unsharded campaign gives, to the byte.

use super::draw::{Draw, Value};
use crate::batch::{junit_failure, xml_escape};
use crate::mission_run::RunResult;

/// What a run measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    /// Largest distance from the planned track, m.
    pub max_track_error_m: f64,
    /// Largest fuselage tilt while flying, degrees.
    pub max_fuselage_tilt_deg: f64,
    /// Largest fuselage tilt while it was to be level, degrees.
    pub max_level_tilt_deg: f64,
    /// Largest thrust-part tilt, degrees.
    pub max_tgp_tilt_deg: f64,
    /// Where it came to rest from the planned landing point, north and east, m.
    pub landing_offset_m: [f64; 2],
    /// Its horizontal distance from the planned landing point, m.
    pub landing_distance_m: f64,
    /// Battery energy used, Wh.
    pub energy_wh: f64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// The failsafes that fired (fault names).
    pub failsafes: Vec<String>,
    /// It came down too fast or ended on its side.
    pub crashed: bool,
}

/// One run: its draw, its verdict and what it measured.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// The run's index.
    pub index: u64,
    /// The plan flown.
    pub plan: String,
    /// The run's seed.
    pub seed: u64,
    /// The dispersed keys' values.
    pub draw: Vec<(String, Value)>,
    /// Every criterion held.
    pub passed: bool,
    /// Why not.
    pub reasons: Vec<String>,
    /// `None` when it could not be flown.
    pub metrics: Option<Metrics>,
    /// The command that flies it again.
    pub command: String,
}

/// A float for JSON: not finite is `null` (and reads back as NaN).
fn num(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else {
        serde_json::Value::Null
    }
}

fn get_f64(v: &serde_json::Value, key: &str) -> f64 {
    v.get(key).and_then(|x| x.as_f64()).unwrap_or(f64::NAN)
}

impl RunRecord {
    /// The record of a run flown (or not: `Err`).
    pub fn new(
        draw: &Draw,
        plan: &str,
        command: String,
        result: Result<&RunResult, String>,
    ) -> Self {
        let (passed, reasons, metrics) = match result {
            Ok(r) => {
                let target = r.planned.last().map_or([0.0; 2], |p| [p[0], p[1]]);
                let off = [
                    r.final_position[0] - target[0],
                    r.final_position[1] - target[1],
                ];
                (
                    r.passed,
                    r.reasons.clone(),
                    Some(Metrics {
                        max_track_error_m: r.max_track_error_m,
                        max_fuselage_tilt_deg: r.max_fuselage_tilt_deg,
                        max_level_tilt_deg: r.max_level_tilt_deg,
                        max_tgp_tilt_deg: r.max_tgp_tilt_deg,
                        landing_offset_m: off,
                        landing_distance_m: off[0].hypot(off[1]),
                        energy_wh: r.energy_wh,
                        sim_time_s: r.sim_time_s,
                        failsafes: r
                            .failsafes
                            .iter()
                            .map(|(_, f, _)| f.name().to_string())
                            .collect(),
                        crashed: r.crashed,
                    }),
                )
            }
            Err(e) => (false, vec![format!("not flown: {e}")], None),
        };
        RunRecord {
            index: draw.index,
            plan: plan.to_string(),
            seed: draw.seed,
            draw: draw
                .values
                .iter()
                .map(|(k, v)| ((*k).to_string(), v.clone()))
                .collect(),
            passed,
            reasons,
            metrics,
            command,
        }
    }

    /// The record as its `runs.jsonl` line's object.
    pub fn to_json(&self) -> serde_json::Value {
        let mut draw = serde_json::Map::new();
        draw.insert("seed".into(), serde_json::json!(self.seed));
        for (k, v) in &self.draw {
            draw.insert(k.clone(), v.to_json());
        }
        let metrics = self.metrics.as_ref().map(|m| {
            serde_json::json!({
                "max_track_error_m": num(m.max_track_error_m),
                "max_fuselage_tilt_deg": num(m.max_fuselage_tilt_deg),
                "max_level_tilt_deg": num(m.max_level_tilt_deg),
                "max_tgp_tilt_deg": num(m.max_tgp_tilt_deg),
                "landing_north_m": num(m.landing_offset_m[0]),
                "landing_east_m": num(m.landing_offset_m[1]),
                "landing_distance_m": num(m.landing_distance_m),
                "energy_wh": num(m.energy_wh),
                "sim_time_s": num(m.sim_time_s),
                "failsafes": m.failsafes,
                "crashed": m.crashed,
            })
        });
        serde_json::json!({
            "index": self.index,
            "plan": self.plan,
            "draw": serde_json::Value::Object(draw),
            "passed": self.passed,
            "reasons": self.reasons,
            "metrics": metrics,
            "command": self.command,
        })
    }

    /// A record read back from its line.
    pub fn from_json(v: &serde_json::Value) -> Result<Self, String> {
        let index = v
            .get("index")
            .and_then(|x| x.as_u64())
            .ok_or("no `index`")?;
        let text = |key: &str| {
            v.get(key)
                .and_then(|x| x.as_str())
                .map(str::to_string)
                .ok_or(format!("run {index}: no `{key}`"))
        };
        let draw_obj = v
            .get("draw")
            .and_then(|d| d.as_object())
            .ok_or(format!("run {index}: no `draw`"))?;
        let seed = draw_obj
            .get("seed")
            .and_then(|s| s.as_u64())
            .ok_or(format!("run {index}: no `draw.seed`"))?;
        // The keys in the draw's order (the record's, not the map's).
        let draw = super::draw::keys()
            .filter_map(|k| {
                draw_obj
                    .get(k)
                    .and_then(Value::from_json)
                    .map(|x| (k.to_string(), x))
            })
            .collect();
        let metrics = match v.get("metrics") {
            Some(m) if m.is_object() => Some(Metrics {
                max_track_error_m: get_f64(m, "max_track_error_m"),
                max_fuselage_tilt_deg: get_f64(m, "max_fuselage_tilt_deg"),
                max_level_tilt_deg: get_f64(m, "max_level_tilt_deg"),
                max_tgp_tilt_deg: get_f64(m, "max_tgp_tilt_deg"),
                landing_offset_m: [get_f64(m, "landing_north_m"), get_f64(m, "landing_east_m")],
                landing_distance_m: get_f64(m, "landing_distance_m"),
                energy_wh: get_f64(m, "energy_wh"),
                sim_time_s: get_f64(m, "sim_time_s"),
                failsafes: m
                    .get("failsafes")
                    .and_then(|f| f.as_array())
                    .map(|a| {
                        a.iter()
                            .filter_map(|x| x.as_str().map(str::to_string))
                            .collect()
                    })
                    .unwrap_or_default(),
                crashed: m.get("crashed").and_then(|c| c.as_bool()).unwrap_or(false),
            }),
            _ => None,
        };
        Ok(RunRecord {
            index,
            plan: text("plan")?,
            seed,
            draw,
            passed: v
                .get("passed")
                .and_then(|p| p.as_bool())
                .ok_or(format!("run {index}: no `passed`"))?,
            reasons: v
                .get("reasons")
                .and_then(|r| r.as_array())
                .map(|a| {
                    a.iter()
                        .filter_map(|x| x.as_str().map(str::to_string))
                        .collect()
                })
                .unwrap_or_default(),
            metrics,
            command: text("command")?,
        })
    }
}

/// The nearest-rank percentile `p` (0–100] of sorted values.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// The Wilson score interval of `k` successes in `n` at 95 %.
pub fn wilson95(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let z = 1.959_963_984_540_054;
    let n = n as f64;
    let p = k as f64 / n;
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
    // At k = 0 or k = n an end is exactly 0 or 1 (the formula's rounding may miss it).
    let lo = if k == 0 { 0.0 } else { (c - h).max(0.0) };
    let hi = if k as f64 == n { 1.0 } else { (c + h).min(1.0) };
    [lo, hi]
}

/// The landing points' dispersion: the empirical CEP (half the runs land within it of the
/// planned point) and the 95 % ellipse of a normal fitted to them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landing {
    /// Circular error probable, m.
    pub cep_m: f64,
    /// The points' mean, north and east, m.
    pub mean: [f64; 2],
    /// The ellipse's semi-axes, major and minor, m.
    pub semi_axes_m: [f64; 2],
    /// The major axis's direction, degrees from north toward east.
    pub orientation_deg: f64,
}

/// χ²(2) at 95 %.
const CHI2_2_95: f64 = 5.991_464_547_107_979;

/// The landing dispersion of the records that were flown.
pub fn landing(records: &[RunRecord]) -> Option<Landing> {
    let pts: Vec<[f64; 2]> = records
        .iter()
        .filter_map(|r| r.metrics.as_ref())
        .map(|m| m.landing_offset_m)
        .filter(|p| p.iter().all(|x| x.is_finite()))
        .collect();
    if pts.is_empty() {
        return None;
    }
    let n = pts.len() as f64;
    let mean = [
        pts.iter().map(|p| p[0]).sum::<f64>() / n,
        pts.iter().map(|p| p[1]).sum::<f64>() / n,
    ];
    let dof = (n - 1.0).max(1.0);
    let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
    for p in &pts {
        let (x, y) = (p[0] - mean[0], p[1] - mean[1]);
        a += x * x;
        b += x * y;
        c += y * y;
    }
    let (a, b, c) = (a / dof, b / dof, c / dof);
    let mid = 0.5 * (a + c);
    let r = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (l1, l2) = ((mid + r).max(0.0), (mid - r).max(0.0));
    let mut dist: Vec<f64> = pts.iter().map(|p| p[0].hypot(p[1])).collect();
    dist.sort_by(f64::total_cmp);
    Some(Landing {
        cep_m: percentile(&dist, 50.0),
        mean,
        semi_axes_m: [(CHI2_2_95 * l1).sqrt(), (CHI2_2_95 * l2).sqrt()],
        // Angle from the north axis toward east of the major axis.
        orientation_deg: (0.5 * (2.0 * b).atan2(a - c)).to_degrees(),
    })
}

/// The metrics the summary gives percentiles of: key, what, and how to read it off a record.
pub type MetricOf = (&'static str, &'static str, fn(&Metrics) -> f64);

/// The summary's metrics.
pub const METRICS: [MetricOf; 5] = [
    ("max_track_error_m", "largest track error, m", |m| {
        m.max_track_error_m
    }),
    ("max_fuselage_tilt_deg", "largest fuselage tilt, °", |m| {
        m.max_fuselage_tilt_deg
    }),
    (
        "landing_distance_m",
        "landing distance from the planned point, m",
        |m| m.landing_distance_m,
    ),
    ("energy_wh", "energy used, Wh", |m| m.energy_wh),
    ("max_tgp_tilt_deg", "largest thrust-part tilt, °", |m| {
        m.max_tgp_tilt_deg
    }),
];

/// The sorted finite values of a metric.
pub fn values(records: &[RunRecord], f: fn(&Metrics) -> f64) -> Vec<f64> {
    let mut v: Vec<f64> = records
        .iter()
        .filter_map(|r| r.metrics.as_ref())
        .map(f)
        .filter(|x| x.is_finite())
        .collect();
    v.sort_by(f64::total_cmp);
    v
}

/// A dispersed variable's value as a category (a fault by its kind, without the time).
pub fn category(key: &str, v: &Value) -> Option<String> {
    match v {
        Value::Text(s) if key == "fault" => Some(s.split('@').next().unwrap_or(s).to_string()),
        Value::Text(s) => Some(s.clone()),
        Value::Num(_) => None,
    }
}

/// A choice variable's values, sorted: each with its runs and how many passed.
pub fn categories<'a>(
    key: &str,
    vals: impl Iterator<Item = (&'a Value, bool)>,
) -> Vec<(String, usize, usize)> {
    let mut cats: Vec<(String, usize, usize)> = Vec::new();
    for (v, passed) in vals {
        let c = category(key, v).unwrap_or_default();
        match cats.iter_mut().find(|x| x.0 == c) {
            Some(e) => {
                e.1 += 1;
                e.2 += usize::from(passed);
            }
            None => cats.push((c, 1, usize::from(passed))),
        }
    }
    cats.sort();
    cats
}

/// `summary.json`: `spec` is the campaign's, `records` sorted by index.
pub fn summary(spec: &serde_json::Value, records: &[RunRecord]) -> serde_json::Value {
    let n = records.len();
    let passed = records.iter().filter(|r| r.passed).count();
    let metrics: serde_json::Map<String, serde_json::Value> = METRICS
        .iter()
        .map(|(key, _, f)| {
            let v = values(records, *f);
            let mean = if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            };
            (
                (*key).to_string(),
                serde_json::json!({
                    "mean": num(mean),
                    "p50": num(percentile(&v, 50.0)),
                    "p90": num(percentile(&v, 90.0)),
                    "p95": num(percentile(&v, 95.0)),
                    "p99": num(percentile(&v, 99.0)),
                    "max": num(v.last().copied().unwrap_or(f64::NAN)),
                }),
            )
        })
        .collect();
    let landing = landing(records).map(|l| {
        serde_json::json!({
            "cep_m": num(l.cep_m),
            "mean_north_m": num(l.mean[0]),
            "mean_east_m": num(l.mean[1]),
            "ellipse95": {
                "semi_major_m": num(l.semi_axes_m[0]),
                "semi_minor_m": num(l.semi_axes_m[1]),
                "orientation_deg": num(l.orientation_deg),
            },
        })
    });
    let entry = |r: &RunRecord, why: String| {
        serde_json::json!({
            "index": r.index,
            "plan": r.plan,
            "passed": r.passed,
            "why": why,
            "reasons": r.reasons,
            "command": r.command,
        })
    };
    let mut worst = Vec::new();
    for (key, what, f) in METRICS.iter().take(3) {
        let mut flown: Vec<&RunRecord> = records
            .iter()
            .filter(|r| r.metrics.as_ref().is_some_and(|m| f(m).is_finite()))
            .collect();
        // Largest first; equal values by index, so the order never depends on the input's.
        flown.sort_by(|a, b| {
            let (x, y) = (
                a.metrics.as_ref().map_or(0.0, f),
                b.metrics.as_ref().map_or(0.0, f),
            );
            y.total_cmp(&x).then(a.index.cmp(&b.index))
        });
        for r in flown.iter().take(3) {
            let v = r.metrics.as_ref().map_or(f64::NAN, f);
            worst.push(entry(r, format!("{what}: {v:.3} ({key})")));
        }
    }
    let failures: Vec<serde_json::Value> = records
        .iter()
        .filter(|r| !r.passed)
        .take(200)
        .map(|r| entry(r, "failed".into()))
        .collect();
    serde_json::json!({
        "campaign": spec.get("name").cloned().unwrap_or_default(),
        "spec": spec,
        "runs": n,
        "passed": passed,
        "failed": n - passed,
        "pass_rate": num(if n > 0 { passed as f64 / n as f64 } else { f64::NAN }),
        "pass_rate_ci95": wilson95(passed, n),
        // Runs that came down too fast or ended on their side, passed or not: a fault's run
        // passes after a flight termination however it ends, and a crash should not hide in
        // the pass rate.
        "crashed": records
            .iter()
            .filter(|r| r.metrics.as_ref().is_some_and(|m| m.crashed))
            .map(|r| r.index)
            .collect::<Vec<_>>(),
        "metrics": metrics,
        "landing": landing,
        "by_variable": by_variable(records),
        "worst": worst,
        "failures": failures,
        "failures_listed": failures.len(),
    })
}

/// Pass counts over each dispersed variable: four equal bins of a number's drawn span, or each
/// value of a choice.
fn by_variable(records: &[RunRecord]) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for key in super::draw::keys() {
        let vals: Vec<(&Value, bool)> = records
            .iter()
            .filter_map(|r| {
                r.draw
                    .iter()
                    .find(|(k, _)| k == key)
                    .map(|(_, v)| (v, r.passed))
            })
            .collect();
        if vals.is_empty() {
            continue;
        }
        let nums: Vec<(f64, bool)> = vals
            .iter()
            .filter_map(|(v, p)| match v {
                Value::Num(x) => Some((*x, *p)),
                Value::Text(_) => None,
            })
            .collect();
        if !nums.is_empty() {
            let lo = nums.iter().map(|x| x.0).fold(f64::INFINITY, f64::min);
            let hi = nums.iter().map(|x| x.0).fold(f64::NEG_INFINITY, f64::max);
            let bins = 4;
            let w = (hi - lo) / bins as f64;
            let table: Vec<serde_json::Value> = (0..bins)
                .map(|b| {
                    let (a, z) = (lo + w * b as f64, lo + w * (b + 1) as f64);
                    let inside: Vec<bool> = nums
                        .iter()
                        .filter(|(x, _)| {
                            let k = if w > 0.0 {
                                (((x - lo) / w) as usize).min(bins - 1)
                            } else {
                                0
                            };
                            k == b
                        })
                        .map(|(_, p)| *p)
                        .collect();
                    serde_json::json!({
                        "from": num(a), "to": num(z),
                        "runs": inside.len(),
                        "passed": inside.iter().filter(|p| **p).count(),
                    })
                })
                .collect();
            out.insert(key.into(), serde_json::json!({ "bins": table }));
        } else {
            let table: serde_json::Map<String, serde_json::Value> =
                categories(key, vals.iter().map(|(v, p)| (*v, *p)))
                    .into_iter()
                    .map(|(c, runs, passed)| {
                        (c, serde_json::json!({ "runs": runs, "passed": passed }))
                    })
                    .collect();
            out.insert(key.into(), serde_json::json!({ "values": table }));
        }
    }
    serde_json::Value::Object(out)
}

/// The JUnit XML file: one test case per run (no wall times: the file of the merged shards is
/// the unsharded campaign's).
pub fn junit(name: &str, records: &[RunRecord]) -> String {
    let failures = records.iter().filter(|r| !r.passed).count();
    let name = xml_escape(name);
    let mut x = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites name=\"t3d campaign {name}\" tests=\"{}\" failures=\"{failures}\" errors=\"0\">\n  <testsuite name=\"{name}\" tests=\"{}\" failures=\"{failures}\" errors=\"0\">\n",
        records.len(),
        records.len()
    );
    for r in records {
        let plan = std::path::Path::new(&r.plan)
            .file_name()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        x.push_str(&format!(
            "    <testcase name=\"run {:05} {}\" classname=\"campaign.{name}\" time=\"0\">\n",
            r.index,
            xml_escape(&plan)
        ));
        if !r.passed {
            x.push_str(&junit_failure(&r.reasons));
        }
        x.push_str(&format!(
            "      <system-out>{}</system-out>\n    </testcase>\n",
            xml_escape(&r.command)
        ));
    }
    x.push_str("  </testsuite>\n</testsuites>\n");
    x
}
