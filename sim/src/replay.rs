//! Open-loop replay: rotor thrusts and servo torques from a CSV file drive the bare U-K model
//! (no motor lag, servo model, contact, drag or wind) from a fixed start, and the trajectory is
//! written as CSV. This is the `t3-sim replay` command.
//!
//! Input header: `t,f1,f2,f3,f4,tau_roll,tau_pitch` (any order, no other columns) — rotor
//! thrusts in N (PX4 numbering) and servo torques on the FP about the joint axes in N·m. A row's
//! values hold from its `t` until the next row's `t` (zero-order hold); before the first row the
//! inputs are zero. Start: at rest, both parts level, yaw 0, FP COM at NED (0, 0, −10), the
//! joint centre and the TGP COM straight above it.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::dynamics::{JointModel, Model, Wrenches};
use crate::integrator::{evaluate, rk4_step_from};
use crate::math::Vec3;
use crate::state::{Kinematics, Part, State};

/// The columns an input file must have.
pub const INPUT_COLUMNS: [&str; 7] = ["t", "f1", "f2", "f3", "f4", "tau_roll", "tau_pitch"];

/// The trajectory file's columns: poses (NED m, ZYX rad), COM velocities (m/s), joint angles
/// (rad), constraint residuals (m; Cardan: cosine of the axis angle, paper-yaw: rad) and the joint
/// reaction force on the FP in the FP frame (`F_f` of eq. 15, N).
pub const OUTPUT_COLUMNS: [&str; COLUMNS] = [
    "t",
    "tgp_x",
    "tgp_y",
    "tgp_z",
    "tgp_roll",
    "tgp_pitch",
    "tgp_yaw",
    "fp_x",
    "fp_y",
    "fp_z",
    "fp_roll",
    "fp_pitch",
    "fp_yaw",
    "tgp_vx",
    "tgp_vy",
    "tgp_vz",
    "fp_vx",
    "fp_vy",
    "fp_vz",
    "joint_roll",
    "joint_pitch",
    "residual_point",
    "residual_rotation",
    "ff_x",
    "ff_y",
    "ff_z",
];

/// Number of trajectory columns.
pub const COLUMNS: usize = 26;

/// One trajectory row.
pub type Row = [f64; COLUMNS];

/// Why a replay failed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The input file could not be read, or the output written.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The input file is malformed.
    #[error("{file}:{line}: column {column}: {reason}")]
    Input {
        /// The file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// The column: its name, and its 1-based position.
        column: String,
        /// What is wrong.
        reason: String,
    },
    /// An option is out of its domain.
    #[error("{0}")]
    Option(String),
    /// The model left its domain.
    #[error("simulation diverged at t = {t:.3} s (non-finite state or a part at ±90° pitch)")]
    Diverged {
        /// Time, s.
        t: f64,
    },
}

/// One row of inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputRow {
    /// Start time of the row, s.
    pub t: f64,
    /// Rotor thrusts, N.
    pub thrust: [f64; 4],
    /// Servo torque on the FP about the roll axis, N·m.
    pub tau_roll: f64,
    /// Servo torque on the FP about the pitch axis, N·m.
    pub tau_pitch: f64,
}

/// Parses an input CSV; errors name the file, line and column.
pub fn parse_inputs(text: &str, file: &Path) -> Result<Vec<InputRow>, ReplayError> {
    let err = |line: usize, column: String, reason: String| ReplayError::Input {
        file: file.to_owned(),
        line,
        column,
        reason,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (hl, header) = lines.next().ok_or_else(|| {
        err(
            1,
            "-".into(),
            "empty file: expected the header t,f1,f2,f3,f4,tau_roll,tau_pitch".into(),
        )
    })?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut index = [usize::MAX; 7];
    for (pos, name) in names.iter().enumerate() {
        match INPUT_COLUMNS.iter().position(|c| c == name) {
            Some(k) if index[k] == usize::MAX => index[k] = pos,
            Some(_) => {
                return Err(err(
                    hl + 1,
                    format!("{name} ({})", pos + 1),
                    "appears twice in the header".into(),
                ));
            }
            None => {
                return Err(err(
                    hl + 1,
                    format!("{name} ({})", pos + 1),
                    format!("unknown column; expected {}", INPUT_COLUMNS.join(",")),
                ));
            }
        }
    }
    if let Some(k) = index.iter().position(|&i| i == usize::MAX) {
        return Err(err(
            hl + 1,
            INPUT_COLUMNS[k].into(),
            "missing from the header".into(),
        ));
    }
    let mut rows = Vec::new();
    let mut last_t = f64::NEG_INFINITY;
    for (ln, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != names.len() {
            return Err(err(
                ln + 1,
                format!("{}", cells.len().min(names.len()) + 1),
                format!("{} cells, the header has {}", cells.len(), names.len()),
            ));
        }
        let mut v = [0.0; 7];
        for (k, &pos) in index.iter().enumerate() {
            let cell = cells[pos];
            let col = format!("{} ({})", INPUT_COLUMNS[k], pos + 1);
            let x: f64 = cell
                .parse()
                .map_err(|_| err(ln + 1, col.clone(), format!("`{cell}` is not a number")))?;
            if !x.is_finite() {
                return Err(err(ln + 1, col, format!("`{cell}` is not finite")));
            }
            v[k] = x;
        }
        if v[0] <= last_t {
            return Err(err(
                ln + 1,
                format!("t ({})", index[0] + 1),
                format!("t = {} does not increase (previous row: {last_t})", v[0]),
            ));
        }
        last_t = v[0];
        rows.push(InputRow {
            t: v[0],
            thrust: [v[1], v[2], v[3], v[4]],
            tau_roll: v[5],
            tau_pitch: v[6],
        });
    }
    if rows.is_empty() {
        return Err(err(
            hl + 1,
            "-".into(),
            "no data rows after the header".into(),
        ));
    }
    Ok(rows)
}

/// Replay settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    /// Step, s.
    pub dt: f64,
    /// Run length, s (default: the last row's `t`).
    pub duration: Option<f64>,
    /// Rotational joint constraint.
    pub joint_model: JointModel,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            duration: None,
            joint_model: JointModel::Cardan,
        }
    }
}

/// The start state of a replay.
pub fn start_state(model: &Model) -> State {
    model.state_at_rest(Vec3::new(0.0, 0.0, -10.0), Vec3::zeros(), 0.0, 0.0)
}

/// Runs the replay, calling `sink` with each step's time, state and row of extra outputs.
pub fn run<F>(
    vehicle: &t3_config::Vehicle,
    rows: &[InputRow],
    opts: &ReplayOptions,
    mut sink: F,
) -> Result<usize, ReplayError>
where
    F: FnMut(f64, &State, &Row) -> Result<(), ReplayError>,
{
    if !(opts.dt > 0.0 && opts.dt <= 0.01) {
        return Err(ReplayError::Option(format!(
            "--dt must lie in (0, 0.01] s, got {}",
            opts.dt
        )));
    }
    let last_t = rows.last().map(|r| r.t).unwrap_or(0.0);
    let duration = opts.duration.unwrap_or(last_t);
    if !(duration.is_finite() && duration >= 0.0) {
        return Err(ReplayError::Option(format!(
            "--duration must be a non-negative number of seconds, got {duration}"
        )));
    }
    let mut model = Model::from_vehicle(vehicle);
    model.joint_model = opts.joint_model;
    let (arm, k_m) = (vehicle.rotors.arm, vehicle.rotors.yaw_moment_coeff);
    let steps = (duration / opts.dt).round() as usize;
    let mut state = start_state(&model);
    let mut row = 0usize;
    let zero = InputRow {
        t: 0.0,
        thrust: [0.0; 4],
        tau_roll: 0.0,
        tau_pitch: 0.0,
    };
    let forces = |input: &InputRow| {
        let m = &model;
        let input = *input;
        move |_: f64, _: &State, kin: &Kinematics| {
            let mut w = Wrenches::default();
            w.add_gravity(m);
            w.add_rotors(kin, arm, k_m, &input.thrust);
            w.add_joint_torque(kin, input.tau_roll, input.tau_pitch);
            w
        }
    };
    let mut out = [0.0; COLUMNS];
    for k in 0..=steps {
        let t = k as f64 * opts.dt;
        // Zero-order hold: the last row whose t has come (a tolerance of dt/1000 for rounding).
        while row < rows.len() && rows[row].t <= t + opts.dt * 1e-3 {
            row += 1;
        }
        let input = if row == 0 { &zero } else { &rows[row - 1] };
        let (kin, acc) = evaluate(&model, &state, 0.0, &mut forces(input));
        fill_row(&model, t, &state, &kin, &acc.lambda, &mut out);
        sink(t, &state, &out)?;
        if k == steps {
            break;
        }
        // The evaluation above is the step's first RK4 stage.
        state = rk4_step_from(&model, &state, &kin, &acc, opts.dt, forces(input));
        // Any attitude is simulated (the integrator changes charts near the Euler singularity;
        // the paper's yaw model keeps the global angles and stops short of it).
        let singular = model.joint_model == JointModel::PaperYaw
            && (state.q[4].abs() > 1.55 || state.q[10].abs() > 1.55);
        if !state.q.iter().chain(state.qd.iter()).all(|x| x.is_finite()) || singular {
            return Err(ReplayError::Diverged { t: t + opts.dt });
        }
    }
    Ok(steps + 1)
}

fn fill_row(
    model: &Model,
    t: f64,
    s: &State,
    kin: &Kinematics,
    lambda: &nalgebra::Vector4<f64>,
    out: &mut Row,
) {
    out[0] = t;
    let mut i = 1;
    for part in [Part::Tgp, Part::Fp] {
        for v in s.position(part).iter().chain(s.euler(part).iter()) {
            out[i] = *v;
            i += 1;
        }
    }
    for part in [Part::Tgp, Part::Fp] {
        for v in s.velocity(part).iter() {
            out[i] = *v;
            i += 1;
        }
    }
    let j = kin.joint_angles();
    let c = model.constraint(kin);
    let r = model.joint_reaction(kin, lambda);
    debug_assert_eq!(i, 19);
    out[19] = j.roll;
    out[20] = j.pitch;
    out[21] = c.fixed_rows::<3>(0).norm();
    out[22] = c[3];
    out[23] = r.force_on_fp[0];
    out[24] = r.force_on_fp[1];
    out[25] = r.force_on_fp[2];
}

/// Runs a replay from files: reads `inputs`, writes the trajectory CSV to `out`. The rows are
/// formatted and written on a second thread while the model steps (a bounded channel of row
/// blocks), so the run costs about the larger of the two, not their sum.
pub fn replay_files(
    vehicle: &t3_config::Vehicle,
    inputs: &Path,
    out: &Path,
    opts: &ReplayOptions,
) -> Result<usize, ReplayError> {
    let text = std::fs::read_to_string(inputs).map_err(|source| ReplayError::Io {
        file: inputs.to_owned(),
        source,
    })?;
    let rows = parse_inputs(&text, inputs)?;
    let file = std::fs::File::create(out).map_err(|source| ReplayError::Io {
        file: out.to_owned(),
        source,
    })?;
    let decimals = (-opts.dt.log10()).ceil().max(0.0) as usize + 1;
    const BLOCK: usize = 2048;
    // Bounded: the simulation can run at most a few blocks ahead of the writer.
    let (tx, rx) = std::sync::mpsc::sync_channel::<Vec<Row>>(4);
    let writer = std::thread::spawn(move || -> std::io::Result<()> {
        let mut w = std::io::BufWriter::with_capacity(1 << 17, file);
        writeln!(w, "{}", OUTPUT_COLUMNS.join(","))?;
        let mut buf = ryu::Buffer::new();
        for block in rx {
            for row in &block {
                write!(w, "{:.*}", decimals, row[0])?;
                for v in &row[1..] {
                    w.write_all(b",")?;
                    w.write_all(buf.format(*v).as_bytes())?;
                }
                w.write_all(b"\n")?;
            }
        }
        w.flush()
    });
    let mut block = Vec::with_capacity(BLOCK);
    let result = run(vehicle, &rows, opts, |_, _, row| {
        block.push(*row);
        if block.len() == BLOCK {
            let full = std::mem::replace(&mut block, Vec::with_capacity(BLOCK));
            // A closed channel means the writer failed; its error is reported below.
            let _ = tx.send(full);
        }
        Ok(())
    });
    if !block.is_empty() {
        let _ = tx.send(block);
    }
    drop(tx);
    let written = writer
        .join()
        .unwrap_or_else(|_| Err(std::io::Error::other("writer thread panicked")));
    let n = result?;
    written.map_err(|source| ReplayError::Io {
        file: out.to_owned(),
        source,
    })?;
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Vec<InputRow>, ReplayError> {
        parse_inputs(text, Path::new("in.csv"))
    }

    #[test]
    fn parses_any_column_order() {
        let rows = parse("f1,f2,f3,f4,tau_roll,tau_pitch,t\n1,2,3,4,0.1,0.2,0\n1,2,3,4,0,0,0.5\n")
            .unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].thrust, [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(rows[0].tau_pitch, 0.2);
        assert_eq!(rows[1].t, 0.5);
    }

    #[test]
    fn errors_name_line_and_column() {
        let cases = [
            (
                "t,f1,f2,f3,f4,tau_roll\n0,1,1,1,1,0\n",
                "in.csv:1: column tau_pitch: missing",
            ),
            (
                "t,f1,f2,f3,f4,tau_roll,tau_pitch\n0,1,1,x,1,0,0\n",
                "in.csv:2: column f3 (4): `x` is not a number",
            ),
            (
                "t,f1,f2,f3,f4,tau_roll,tau_pitch\n0,1,1,1,1,0,0\n0.1,1,NaN,1,1,0,0\n",
                "in.csv:3: column f2 (3): `NaN` is not finite",
            ),
            (
                "t,f1,f2,f3,f4,tau_roll,tau_pitch\n0,1,1,1,1,0,0\n0,1,1,1,1,0,0\n",
                "in.csv:3: column t (1): t = 0 does not increase",
            ),
            (
                "t,f1,f2,f3,f4,tau_roll,tau_pitch\n0,1,1,1,1,0\n",
                "in.csv:2: column 7: 6 cells",
            ),
            (
                "t,f1,f2,f3,f4,tau_roll,tau_pitch,x\n",
                "in.csv:1: column x (8): unknown column",
            ),
            ("", "in.csv:1: column -: empty file"),
            ("t,f1,f2,f3,f4,tau_roll,tau_pitch\n", "no data rows"),
        ];
        for (text, want) in cases {
            let e = parse(text).expect_err(text).to_string();
            assert!(e.contains(want), "{text:?}: got `{e}`, want `{want}`");
        }
    }

    #[test]
    fn zero_order_hold_switches_at_row_times() {
        let v = t3_config::Vehicle::default();
        let hover = v.hover_thrust_per_rotor();
        let rows = [
            InputRow {
                t: 0.0,
                thrust: [hover; 4],
                tau_roll: 0.0,
                tau_pitch: 0.0,
            },
            InputRow {
                t: 0.5,
                thrust: [2.0 * hover; 4],
                tau_roll: 0.0,
                tau_pitch: 0.0,
            },
            InputRow {
                t: 1.0,
                thrust: [hover; 4],
                tau_roll: 0.0,
                tau_pitch: 0.0,
            },
        ];
        let mut zs = Vec::new();
        let n = run(&v, &rows, &ReplayOptions::default(), |_, s, _| {
            zs.push(s.position(Part::Fp)[2]);
            Ok(())
        })
        .unwrap();
        assert_eq!(
            n, 1001,
            "one row per step including t = 0, to the last row's t"
        );
        // Still until 0.5 s, then accelerating up at g (2× hover thrust), then coasting.
        assert!((zs[500] + 10.0).abs() < 1e-9);
        let dz = zs[1000] - zs[500];
        assert!((dz + 0.5 * v.gravity * 0.25).abs() < 1e-6, "rose {dz}");
    }
}
