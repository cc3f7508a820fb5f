//! Scenario reports: a CSV of the key signals and SVG plots of what the paper's figures show —
//! TGP and FP attitudes (Fig. 8 left, Fig. 10), rotor and servo torques (Fig. 8 right), the path
//! (Fig. 7) and, for the slope, height and drift (Fig. 11).

use std::io::Write;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::scenario::{Sample, ScenarioResult};

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A plot could not be drawn.
    #[error("{path}: plotting failed: {message}")]
    Plot {
        /// The file.
        path: PathBuf,
        /// What the plotting library said.
        message: String,
    },
}

/// Header of the key-signal CSV.
pub const CSV_HEADER: &str = "t,fp_x,fp_y,fp_z,ref_x,ref_y,ref_z,tgp_roll_deg,tgp_pitch_deg,fp_roll_deg,fp_pitch_deg,tgp_tilt_deg,fp_tilt_deg,tau_rotor_x,tau_rotor_y,tau_servo_roll,tau_servo_pitch,height_agl";

/// The key signals as CSV text (also the golden change-indication format).
pub fn csv(samples: &[Sample]) -> String {
    let mut out = String::with_capacity(samples.len() * 160);
    out.push_str(CSV_HEADER);
    out.push('\n');
    for s in samples {
        let v = [
            s.t,
            s.fp_position[0],
            s.fp_position[1],
            s.fp_position[2],
            s.reference[0],
            s.reference[1],
            s.reference[2],
            s.tgp_euler[0].to_degrees(),
            s.tgp_euler[1].to_degrees(),
            s.fp_euler[0].to_degrees(),
            s.fp_euler[1].to_degrees(),
            s.tgp_tilt.to_degrees(),
            s.fp_tilt.to_degrees(),
            s.tau_rotor[0],
            s.tau_rotor[1],
            s.tau_servo[0],
            s.tau_servo[1],
            s.height_agl,
        ];
        let line: Vec<String> = v
            .iter()
            .map(|x| {
                if x.is_finite() {
                    format!("{x:.4}")
                } else {
                    String::new()
                }
            })
            .collect();
        out.push_str(&line.join(","));
        out.push('\n');
    }
    out
}

type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

pub(crate) fn plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<(), ReportError> {
    plot_with(path, title, x_label, y_label, series, false)
}

/// `equal`: one metre is as long on both axes (a path seen from above).
pub(crate) fn plot_with(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    equal: bool,
) -> Result<(), ReportError> {
    let err = |e: &dyn std::fmt::Display| ReportError::Plot {
        path: path.to_owned(),
        message: e.to_string(),
    };
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (_, _, pts) in series {
        for &(x, y) in pts.iter().filter(|(x, y)| x.is_finite() && y.is_finite()) {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0.partial_cmp(&x1) != Some(std::cmp::Ordering::Less) {
        (x0, x1) = (0.0, 1.0);
    }
    if y0.partial_cmp(&y1) != Some(std::cmp::Ordering::Less) {
        (y0, y1) = (y0.min(0.0) - 1.0, y1.max(0.0) + 1.0);
    }
    if equal {
        let half = 0.5 * (x1 - x0).max(y1 - y0) * 1.05;
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        (x0, x1, y0, y1) = (cx - half, cx + half, cy - half, cy + half);
    }
    let pad = if equal { 0.0 } else { (y1 - y0) * 0.05 };
    let size = if equal { (640, 640) } else { (960, 480) };
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .draw()
        .map_err(|e| err(&e))?;
    for (name, color, pts) in series {
        let color = *color;
        chart
            .draw_series(LineSeries::new(
                pts.iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite()),
                color.stroke_width(2),
            ))
            .map_err(|e| err(&e))?
            .label(*name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Writes `NAME.csv` and the SVG plots of a scenario into `dir`; returns the files written.
pub fn write(dir: &Path, r: &ScenarioResult) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Io {
        path: dir.to_owned(),
        source,
    })?;
    let mut files = Vec::new();
    let csv_path = dir.join(format!("{}.csv", r.name));
    let mut f = std::fs::File::create(&csv_path).map_err(|source| ReportError::Io {
        path: csv_path.clone(),
        source,
    })?;
    f.write_all(csv(&r.samples).as_bytes())
        .map_err(|source| ReportError::Io {
            path: csv_path.clone(),
            source,
        })?;
    files.push(csv_path);

    let s = &r.samples;
    let deg = |f: fn(&Sample) -> f64| {
        s.iter()
            .map(|x| (x.t, f(x).to_degrees()))
            .collect::<Vec<_>>()
    };
    let att = dir.join(format!("{}_attitude.svg", r.name));
    plot(
        &att,
        &format!("{}: roll and pitch of the TGP and the FP (truth)", r.name),
        "t [s]",
        "angle [deg]",
        &[
            ("TGP roll", RGBColor(31, 119, 180), deg(|x| x.tgp_euler[0])),
            ("TGP pitch", RGBColor(255, 127, 14), deg(|x| x.tgp_euler[1])),
            ("FP roll", RGBColor(44, 160, 44), deg(|x| x.fp_euler[0])),
            ("FP pitch", RGBColor(214, 39, 40), deg(|x| x.fp_euler[1])),
        ],
    )?;
    files.push(att);
    let tq = dir.join(format!("{}_torques.svg", r.name));
    let pts = |f: fn(&Sample) -> f64| s.iter().map(|x| (x.t, f(x))).collect::<Vec<_>>();
    plot(
        &tq,
        &format!(
            "{}: rotor torque on the TGP and servo torque on the FP",
            r.name
        ),
        "t [s]",
        "torque [N·m]",
        &[
            (
                "rotors, roll",
                RGBColor(31, 119, 180),
                pts(|x| x.tau_rotor[0]),
            ),
            (
                "rotors, pitch",
                RGBColor(255, 127, 14),
                pts(|x| x.tau_rotor[1]),
            ),
            (
                "servo, roll",
                RGBColor(44, 160, 44),
                pts(|x| x.tau_servo[0]),
            ),
            (
                "servo, pitch",
                RGBColor(214, 39, 40),
                pts(|x| x.tau_servo[1]),
            ),
        ],
    )?;
    files.push(tq);
    let path = dir.join(format!("{}_path.svg", r.name));
    plot_with(
        &path,
        &format!("{}: path seen from above (FP COM and reference)", r.name),
        "east [m]",
        "north [m]",
        &[
            (
                "FP COM",
                RGBColor(31, 119, 180),
                s.iter()
                    .map(|x| (x.fp_position[1], x.fp_position[0]))
                    .collect(),
            ),
            (
                "reference",
                RGBColor(128, 128, 128),
                s.iter().map(|x| (x.reference[1], x.reference[0])).collect(),
            ),
        ],
        true,
    )?;
    files.push(path);
    let tilt = dir.join(format!("{}_tilt.svg", r.name));
    let mut tilt_series: Vec<Series<'_>> = vec![
        (
            "TGP tilt [deg]",
            RGBColor(31, 119, 180),
            deg(|x| x.tgp_tilt),
        ),
        ("FP tilt [deg]", RGBColor(214, 39, 40), deg(|x| x.fp_tilt)),
    ];
    if s.iter().any(|x| x.height_agl.is_finite()) {
        tilt_series.push((
            "height above ground [m]",
            RGBColor(44, 160, 44),
            pts(|x| x.height_agl),
        ));
    }
    plot(
        &tilt,
        &format!("{}: tilt of both parts", r.name),
        "t [s]",
        "",
        &tilt_series,
    )?;
    files.push(tilt);
    Ok(files)
}

fn write_text(path: &Path, text: &str) -> Result<(), ReportError> {
    std::fs::write(path, text).map_err(|source| ReportError::Io {
        path: path.to_owned(),
        source,
    })
}

/// Writes a mission run's plots (top view of the planned and flown track, altitude, TGP and FP
/// attitude, rotor and servo commands) and a Markdown summary that links them, into `dir`, named
/// after `name`; returns the files written.
pub fn write_mission(
    dir: &Path,
    name: &str,
    r: &crate::mission_run::RunResult,
) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Io {
        path: dir.to_owned(),
        source,
    })?;
    let s = &r.samples;
    let mut files = Vec::new();
    let track = dir.join(format!("{name}_track.svg"));
    plot_with(
        &track,
        &format!("{name}: track seen from above"),
        "east [m]",
        "north [m]",
        &[
            (
                "planned",
                BLUE,
                r.planned.iter().map(|p| (p[1], p[0])).collect(),
            ),
            (
                "flown (truth)",
                RED,
                s.iter().map(|x| (x.position[1], x.position[0])).collect(),
            ),
        ],
        true,
    )?;
    files.push(track);
    let alt = dir.join(format!("{name}_altitude.svg"));
    plot(
        &alt,
        &format!("{name}: height above home"),
        "t [s]",
        "height [m]",
        &[(
            "height",
            BLUE,
            s.iter().map(|x| (x.t, -x.position[2])).collect(),
        )],
    )?;
    files.push(alt);
    let att = dir.join(format!("{name}_attitude.svg"));
    plot(
        &att,
        &format!("{name}: roll and pitch of the TGP and the FP (truth)"),
        "t [s]",
        "angle [deg]",
        &[
            (
                "TGP roll",
                RED,
                s.iter().map(|x| (x.t, x.tgp[0].to_degrees())).collect(),
            ),
            (
                "TGP pitch",
                MAGENTA,
                s.iter().map(|x| (x.t, x.tgp[1].to_degrees())).collect(),
            ),
            (
                "FP roll",
                BLUE,
                s.iter().map(|x| (x.t, x.fp[0].to_degrees())).collect(),
            ),
            (
                "FP pitch",
                CYAN,
                s.iter().map(|x| (x.t, x.fp[1].to_degrees())).collect(),
            ),
        ],
    )?;
    files.push(att);
    let cmd = dir.join(format!("{name}_commands.svg"));
    let colors = [RED, GREEN, BLUE, MAGENTA];
    let mut series: Vec<Series<'_>> = (0..4)
        .map(|i| {
            (
                ["motor 1", "motor 2", "motor 3", "motor 4"][i],
                colors[i],
                s.iter().map(|x| (x.t, x.motors[i])).collect(),
            )
        })
        .collect();
    series.push((
        "servo roll",
        BLACK,
        s.iter().map(|x| (x.t, x.servos[0])).collect(),
    ));
    series.push((
        "servo pitch",
        CYAN,
        s.iter().map(|x| (x.t, x.servos[1])).collect(),
    ));
    plot(
        &cmd,
        &format!("{name}: rotor commands (0-1) and servo commands"),
        "t [s]",
        "command",
        &series,
    )?;
    files.push(cmd);
    let mut md = format!(
        "# Mission `{name}`: {}\n\n",
        if r.passed { "PASSED" } else { "FAILED" }
    );
    for why in &r.reasons {
        md.push_str(&format!("- **FAIL**: {why}\n"));
    }
    md.push_str(&format!(
        "\n| metric | value |\n|---|---|\n| simulated time | {:.1} s |\n| track error, max | {:.2} m |\n| fuselage tilt, max | {:.2}° ({:.2}° while level) |\n| TGP tilt, max | {:.2}° |\n| energy | {:.2} Wh |\n\n",
        r.sim_time_s, r.max_track_error_m, r.max_fuselage_tilt_deg, r.max_level_tilt_deg, r.max_tgp_tilt_deg, r.energy_wh
    ));
    md.push_str("| waypoint | reached at | closest approach | acceptance |\n|---|---|---|---|\n");
    for w in &r.waypoints {
        md.push_str(&format!(
            "| {} | {} | {:.2} m | {:.1} m |\n",
            w.seq,
            w.reached_at.map_or("—".to_owned(), |t| format!("{t:.1} s")),
            w.error_m,
            w.acceptance_m
        ));
    }
    md.push('\n');
    for f in &files {
        if let Some(n) = f.file_name().and_then(|n| n.to_str()) {
            md.push_str(&format!("![{n}]({n})\n\n"));
        }
    }
    let md_path = dir.join(format!("{name}.md"));
    write_text(&md_path, &md)?;
    files.push(md_path);
    Ok(files)
}
