//! A campaign's report folder: the landing dispersion (scatter, CEP circle, 95 % ellipse),
//! a histogram of each metric, pass and fail over each dispersed variable, and `index.md`, a
//! Markdown page that links them with the summary's figures and the worst runs' commands.

use std::path::{Path, PathBuf};

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::draw::Value;
use super::summary::{METRICS, RunRecord, categories, landing, values};
use crate::report::ReportError;

const PASS: RGBColor = RGBColor(0x1b, 0x9e, 0x4b);
const FAIL: RGBColor = RGBColor(0xd6, 0x27, 0x28);

fn err(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> ReportError + '_ {
    move |e| ReportError::Plot {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// A span that is never empty.
fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        (0.0, 1.0)
    } else if hi - lo < 1e-9 {
        (lo - 0.5, hi + 0.5)
    } else {
        let pad = (hi - lo) * 0.05;
        (lo - pad, hi + pad)
    }
}

/// Writes the report of `records` (their `summary`) into `dir`; the files written.
pub fn write(
    dir: &Path,
    summary: &serde_json::Value,
    records: &[RunRecord],
) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(dir).map_err(|e| err(dir)(&e))?;
    let mut files = Vec::new();
    let mut md = String::new();
    let name = summary["campaign"].as_str().unwrap_or("campaign");
    md += &format!("# Campaign `{name}`\n\n");
    let rate = summary["pass_rate"].as_f64().unwrap_or(f64::NAN) * 100.0;
    let ci = &summary["pass_rate_ci95"];
    md += &format!(
        "**{} of {} runs passed: {rate:.1} %** (95 % interval {:.1}–{:.1} %, Wilson).\n\n",
        summary["passed"],
        summary["runs"],
        ci[0].as_f64().unwrap_or(0.0) * 100.0,
        ci[1].as_f64().unwrap_or(1.0) * 100.0
    );
    let crashed: Vec<String> = summary["crashed"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|i| i.to_string())
        .collect();
    if !crashed.is_empty() {
        md += &format!(
            "**{} runs crashed** (came down too fast or ended on their side; a run with a fault \
             passes after a flight termination however it ends): runs {}.\n\n",
            crashed.len(),
            crashed.join(", ")
        );
    }
    md += "| metric | mean | p50 | p90 | p95 | p99 | max |\n|---|---|---|---|---|---|---|\n";
    for (key, what, _) in METRICS {
        let m = &summary["metrics"][key];
        let f = |k: &str| m[k].as_f64().map_or("–".into(), |x| format!("{x:.3}"));
        md += &format!(
            "| {what} | {} | {} | {} | {} | {} | {} |\n",
            f("mean"),
            f("p50"),
            f("p90"),
            f("p95"),
            f("p99"),
            f("max")
        );
    }
    md += "\n## Landing\n\n";
    let path = dir.join("landing.svg");
    if let Some(l) = landing(records) {
        plot_landing(&path, records, &l)?;
        files.push(path);
        md += &format!(
            "Half the runs came to rest within **{:.2} m** of the planned landing point (CEP); \
             the 95 % ellipse of their spread is {:.2} m × {:.2} m (semi-axes), its major axis \
             {:.0}° from north, centred {:.2} m north, {:.2} m east of the point.\n\n\
             ![landing dispersion](landing.svg)\n\n",
            l.cep_m, l.semi_axes_m[0], l.semi_axes_m[1], l.orientation_deg, l.mean[0], l.mean[1]
        );
    } else {
        md += "No run was flown.\n\n";
    }
    md += "## Metrics\n\n";
    for (key, what, f) in METRICS {
        let path = dir.join(format!("hist_{key}.svg"));
        histogram(&path, what, &values(records, f))?;
        md += &format!("![{what}](hist_{key}.svg)\n\n");
        files.push(path);
    }
    md += "## Pass and fail over each dispersed variable\n\n";
    for key in super::draw::keys() {
        if !records.iter().any(|r| r.draw.iter().any(|(k, _)| k == key)) {
            continue;
        }
        let path = dir.join(format!("by_{key}.svg"));
        by_variable(&path, key, records)?;
        md += &format!("![{key}](by_{key}.svg)\n\n");
        files.push(path);
    }
    md += "## Worst runs\n\nEach flies again alone with its command (add `--log-dir DIR` for its \
           flight log).\n\n";
    for w in summary["worst"].as_array().into_iter().flatten() {
        md += &format!(
            "- run {} ({}): {}\n  `{}`\n",
            w["index"],
            if w["passed"].as_bool() == Some(true) {
                "passed"
            } else {
                "failed"
            },
            w["why"].as_str().unwrap_or(""),
            w["command"].as_str().unwrap_or("")
        );
    }
    let failures = summary["failures"].as_array().cloned().unwrap_or_default();
    if !failures.is_empty() {
        md += &format!("\n## Failed runs ({})\n\n", summary["failed"]);
        for f in &failures {
            let reasons: Vec<&str> = f["reasons"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|r| r.as_str())
                .collect();
            md += &format!(
                "- run {}: {}\n  `{}`\n",
                f["index"],
                reasons.join("; "),
                f["command"].as_str().unwrap_or("")
            );
        }
    }
    let index = dir.join("index.md");
    std::fs::write(&index, md).map_err(|e| err(&index)(&e))?;
    files.push(index);
    Ok(files)
}

fn plot_landing(
    path: &Path,
    records: &[RunRecord],
    l: &super::summary::Landing,
) -> Result<(), ReportError> {
    let e = err(path);
    let pts: Vec<([f64; 2], bool)> = records
        .iter()
        .filter_map(|r| r.metrics.as_ref().map(|m| (m.landing_offset_m, r.passed)))
        .filter(|(p, _)| p.iter().all(|x| x.is_finite()))
        .collect();
    // East on x, north on y (a map), a circle and the ellipse as polylines.
    let circle: Vec<(f64, f64)> = (0..=96)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 96.0;
            (l.cep_m * a.sin(), l.cep_m * a.cos())
        })
        .collect();
    let th = l.orientation_deg.to_radians();
    let ellipse: Vec<(f64, f64)> = (0..=96)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 96.0;
            let (u, v) = (l.semi_axes_m[0] * a.cos(), l.semi_axes_m[1] * a.sin());
            // (north, east) of the point on the ellipse: the major axis at θ from north.
            let n = l.mean[0] + u * th.cos() - v * th.sin();
            let east = l.mean[1] + u * th.sin() + v * th.cos();
            (east, n)
        })
        .collect();
    let all = pts
        .iter()
        .map(|(p, _)| (p[1], p[0]))
        .chain(circle.iter().copied())
        .chain(ellipse.iter().copied())
        .chain([(0.0, 0.0)]);
    let (xs, ys): (Vec<f64>, Vec<f64>) = all.unzip();
    let (x0, x1) = span(xs.into_iter());
    let (y0, y1) = span(ys.into_iter());
    let half = 0.5 * (x1 - x0).max(y1 - y0);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let root = SVGBackend::new(path, (640, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Landing points from the planned one", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((cx - half)..(cx + half), (cy - half)..(cy + half))
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("east, m")
        .y_desc("north, m")
        .draw()
        .map_err(|x| e(&x))?;
    let east_north: Vec<((f64, f64), bool)> =
        pts.iter().map(|(p, pass)| ((p[1], p[0]), *pass)).collect();
    pass_fail(&mut chart, &east_north, path)?;
    chart
        .draw_series(LineSeries::new(circle, BLUE.stroke_width(2)))
        .map_err(|x| e(&x))?
        .label(format!("CEP {:.2} m", l.cep_m))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(ellipse, BLACK.stroke_width(2)))
        .map_err(|x| e(&x))?
        .label("95 % ellipse")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    chart
        .draw_series([Cross::new((0.0, 0.0), 8, BLACK.stroke_width(2))])
        .map_err(|x| e(&x))?
        .label("planned point")
        .legend(|(x, y)| Cross::new((x + 10, y), 5, BLACK.stroke_width(2)));
    legend(&mut chart, path)?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The points, passed in green and failed in red, each set with its legend entry.
fn pass_fail(
    chart: &mut Chart<'_, '_>,
    pts: &[((f64, f64), bool)],
    path: &Path,
) -> Result<(), ReportError> {
    for (pass, color, label) in [(true, PASS, "passed"), (false, FAIL, "failed")] {
        let these: Vec<(f64, f64)> = pts
            .iter()
            .filter(|(_, p)| *p == pass)
            .map(|(xy, _)| *xy)
            .collect();
        if these.is_empty() {
            continue;
        }
        chart
            .draw_series(these.into_iter().map(|p| Circle::new(p, 3, color.filled())))
            .map_err(|x| err(path)(&x))?
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
    }
    Ok(())
}

/// The legend's box.
fn legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, path: &Path) -> Result<(), ReportError> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|x| err(path)(&x))
}

fn histogram(path: &Path, what: &str, sorted: &[f64]) -> Result<(), ReportError> {
    let e = err(path);
    let (lo, hi) = span(sorted.iter().copied());
    let bins = 20;
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0u32; bins];
    for x in sorted {
        counts[(((x - lo) / w) as usize).min(bins - 1)] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(0).max(1);
    let root = SVGBackend::new(path, (800, 400)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{what} ({} runs)", sorted.len()),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(lo..hi, 0u32..(top + top / 10 + 1))
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc(what)
        .y_desc("runs")
        .draw()
        .map_err(|x| e(&x))?;
    chart
        .draw_series(counts.iter().enumerate().map(|(k, c)| {
            let a = lo + w * k as f64;
            Rectangle::new([(a, 0), (a + w * 0.95, *c)], BLUE.mix(0.6).filled())
        }))
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// Numbers: the variable against the largest track error, passes and failures coloured;
/// choices: each value's pass rate.
fn by_variable(path: &Path, key: &str, records: &[RunRecord]) -> Result<(), ReportError> {
    let e = err(path);
    let vals: Vec<(&Value, bool, f64)> = records
        .iter()
        .filter_map(|r| {
            r.draw.iter().find(|(k, _)| k == key).map(|(_, v)| {
                (
                    v,
                    r.passed,
                    r.metrics.as_ref().map_or(f64::NAN, |m| m.max_track_error_m),
                )
            })
        })
        .collect();
    let root = SVGBackend::new(path, (800, 400)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    if vals.iter().all(|(v, _, _)| matches!(v, Value::Num(_))) {
        let pts: Vec<(f64, f64, bool)> = vals
            .iter()
            .filter_map(|(v, p, t)| match v {
                Value::Num(x) => Some((*x, if t.is_finite() { *t } else { 0.0 }, *p)),
                Value::Text(_) => None,
            })
            .collect();
        let (x0, x1) = span(pts.iter().map(|p| p.0));
        let (_, y1) = span(pts.iter().map(|p| p.1));
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{key}: pass and fail"), ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, 0.0..y1.max(0.1))
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc(key)
            .y_desc("largest track error, m")
            .draw()
            .map_err(|x| e(&x))?;
        let xy: Vec<((f64, f64), bool)> = pts.iter().map(|p| ((p.0, p.1), p.2)).collect();
        pass_fail(&mut chart, &xy, path)?;
        legend(&mut chart, path)?;
    } else {
        let cats = categories(key, vals.iter().map(|(v, p, _)| (*v, *p)));
        let n = cats.len().max(1);
        let labels: Vec<String> = cats
            .iter()
            .map(|(c, runs, passed)| format!("{c} ({passed}/{runs})"))
            .collect();
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{key}: pass rate"), ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..n as f64, 0.0..1.05)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&|x| {
                let k = x.floor() as usize;
                if (x - k as f64 - 0.5).abs() < 0.26 {
                    labels.get(k).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_desc("passed, fraction")
            .draw()
            .map_err(|x| e(&x))?;
        chart
            .draw_series(cats.iter().enumerate().map(|(k, (_, runs, passed))| {
                let rate = *passed as f64 / (*runs).max(1) as f64;
                let color = if rate >= 1.0 { PASS } else { FAIL };
                Rectangle::new(
                    [(k as f64 + 0.15, 0.0), (k as f64 + 0.85, rate)],
                    color.mix(0.7).filled(),
                )
            }))
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}
