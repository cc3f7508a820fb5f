//! `t3-sim`: the T³-multirotor simulator from the command line.
//!
//! - `t3-sim demo`: a short flight of the full simulated world, printed as a table;
//! - `t3-sim replay --vehicle FILE --inputs IN.csv --out TRAJ.csv [--dt 0.001] [--duration S]
//!   [--joint-model cardan|paper-yaw]`: open-loop replay of the bare U-K model;
//! - `t3-sim bench [--steps N] [--json]`: the cost of one RK4 step of the U-K model;
//! - `t3-sim linkage`: the servo→joint map of the linkage and its linearity.
//!
//! Exit codes: 0 success, 1 failure (the model diverged, an output could not be written),
//! 2 bad input (arguments, vehicle file, input file).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use t3_sim::dynamics::JointModel;
use t3_sim::replay::{ReplayError, ReplayOptions, replay_files};

#[derive(Parser)]
#[command(
    name = "t3-sim",
    version,
    about = "Udwadia–Kalaba simulator of the T³-multirotor"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum JointArg {
    /// Exact Cardan joint (default).
    Cardan,
    /// The paper's Euler-yaw equality (eq. 6–7).
    PaperYaw,
}

#[derive(Subcommand)]
enum Command {
    /// Fly the full simulated world for a few seconds (lift-off, servo step) and print it.
    Demo {
        /// Vehicle file (TOML over the embedded default).
        #[arg(long)]
        vehicle: Option<PathBuf>,
        /// Noise seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Replay rotor thrusts and servo torques open-loop through the U-K model.
    Replay {
        /// Vehicle file (TOML over the embedded default; omit for the default).
        #[arg(long)]
        vehicle: Option<PathBuf>,
        /// Input CSV: t,f1,f2,f3,f4,tau_roll,tau_pitch.
        #[arg(long)]
        inputs: PathBuf,
        /// Trajectory CSV to write.
        #[arg(long)]
        out: PathBuf,
        /// Step, s.
        #[arg(long, default_value_t = 0.001)]
        dt: f64,
        /// Run length, s (default: the last input row's t).
        #[arg(long)]
        duration: Option<f64>,
        /// Rotational joint constraint.
        #[arg(long, value_enum, default_value_t = JointArg::Cardan)]
        joint_model: JointArg,
    },
    /// Measure the cost of one RK4 step of the U-K model (dt 1 ms, inputs near hover).
    Bench {
        /// Steps to time.
        #[arg(long, default_value_t = 1_000_000)]
        steps: u64,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Print the linkage's servo→joint map and its linearity.
    Linkage {
        /// Vehicle file (TOML over the embedded default).
        #[arg(long)]
        vehicle: Option<PathBuf>,
    },
}

fn load_vehicle(path: &Option<PathBuf>) -> Result<t3_config::Vehicle, ExitCode> {
    match path {
        None => Ok(t3_config::Vehicle::default()),
        Some(p) => t3_config::Vehicle::from_file(p).map_err(|e| {
            eprintln!("t3-sim: {e}");
            ExitCode::from(2)
        }),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Replay {
            vehicle,
            inputs,
            out,
            dt,
            duration,
            joint_model,
        } => {
            let vehicle = match load_vehicle(&vehicle) {
                Ok(v) => v,
                Err(code) => return code,
            };
            let opts = ReplayOptions {
                dt,
                duration,
                joint_model: match joint_model {
                    JointArg::Cardan => JointModel::Cardan,
                    JointArg::PaperYaw => JointModel::PaperYaw,
                },
            };
            match replay_files(&vehicle, &inputs, &out, &opts) {
                Ok(rows) => {
                    eprintln!("t3-sim: wrote {rows} rows to {}", out.display());
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("t3-sim: {e}");
                    match e {
                        ReplayError::Input { .. } | ReplayError::Option(_) => ExitCode::from(2),
                        ReplayError::Io { ref file, .. } if file == &inputs => ExitCode::from(2),
                        _ => ExitCode::from(1),
                    }
                }
            }
        }
        Command::Bench { steps, json } => bench(steps, json),
        Command::Demo { vehicle, seed } => match load_vehicle(&vehicle) {
            Ok(v) => demo::run(&v, seed),
            Err(code) => code,
        },
        Command::Linkage { vehicle } => match load_vehicle(&vehicle) {
            Ok(v) => demo::linkage(&v),
            Err(code) => code,
        },
    }
}

#[allow(clippy::disallowed_methods)] // a benchmark reads the wall clock by definition
fn bench(steps: u64, json: bool) -> ExitCode {
    use std::hint::black_box;
    use std::time::Instant;
    let steps = steps.max(1);
    let mut b = t3_sim::bench::HoverBench::new(&t3_config::Vehicle::default());
    for _ in 0..steps.min(20_000) {
        black_box(b.step());
    }
    // Median over up to 20 chunks (robust to the other core's load); exactly `steps` steps timed.
    let chunks = steps.min(20);
    let mut times = Vec::with_capacity(chunks as usize);
    let start = Instant::now();
    for i in 0..chunks {
        let n = steps / chunks + u64::from(i < steps % chunks);
        let t0 = Instant::now();
        for _ in 0..n {
            black_box(b.step());
        }
        times.push(t0.elapsed().as_nanos() as f64 / n as f64);
    }
    let total = start.elapsed().as_secs_f64();
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let mean = total * 1e9 / steps as f64;
    if json {
        println!(
            "{}",
            serde_json::json!({
                "ns_per_step": median,
                "mean_ns_per_step": mean,
                "steps": steps,
                "total_s": total,
                "integrator": "rk4",
                "dt_s": 1e-3,
            })
        );
    } else {
        println!(
            "U-K model, RK4, dt 1 ms, near hover: {median:.0} ns/step (median of {chunks} chunks; mean {mean:.0} ns) over {steps} steps, {total:.3} s"
        );
    }
    ExitCode::SUCCESS
}

mod demo {
    use std::process::ExitCode;

    use t3_sim::linkage::Pair;
    use t3_sim::servo::ServoCommand;
    use t3_sim::world::{Input, World, WorldParams};

    /// On the ground, spin up and lift off with symmetric thrust, hover, then step the pitch
    /// servo: the TGP pitches one way, the FP the other, and the servo holds the new angle.
    pub fn run(vehicle: &t3_config::Vehicle, seed: u64) -> ExitCode {
        let mut world = match World::new(
            vehicle,
            WorldParams {
                seed,
                ..WorldParams::default()
            },
        ) {
            Ok(w) => w,
            Err(e) => {
                eprintln!("t3-sim: {e}");
                return ExitCode::from(2);
            }
        };
        let hover = vehicle.hover_thrust_per_rotor();
        let goal = world
            .linkage()
            .inverse(&Pair::new(0.0, 8f64.to_radians()))
            .unwrap_or_else(|_| Pair::zeros());
        println!(
            "T³-multirotor, default vehicle: m_t {} kg, m_f {} kg, hover {:.3} N per rotor",
            vehicle.tgp.mass, vehicle.fp.mass, hover
        );
        println!(
            "0–2 s: 1.15× hover thrust from the ground; 2 s: hover thrust; 2.5 s: pitch servo to +8° joint pitch."
        );
        println!(
            "No flight controller runs here (that is the daemon's job): after the servo step the tilted thrust"
        );
        println!("swings the open-loop vehicle over, so the run stops at 3.2 s.");
        println!(
            "{:>5} {:>8} {:>8} | {:>7} {:>7} | {:>7} {:>7} | {:>7} {:>7} | {:>8} {:>8} | {:>9} {:>6}",
            "t s",
            "alt m",
            "vz m/s",
            "TGP φ°",
            "TGP θ°",
            "FP φ°",
            "FP θ°",
            "jnt φ°",
            "jnt θ°",
            "Ff_z N",
            "servo Nm",
            "resid m",
            "batt V"
        );
        let steps = (3.2 / world.params().dt).round() as u64;
        let every = (0.25 / world.params().dt).round() as u64;
        let every_late = (0.1 / world.params().dt).round() as u64;
        for k in 0..=steps {
            let t = world.time();
            let input = Input {
                thrust: [if t < 2.0 { 1.15 * hover } else { hover }; 4],
                servo: ServoCommand::ShaftAngle(if t < 2.5 { Pair::zeros() } else { goal }),
            };
            if k % every == 0 || (t >= 2.5 && k % every_late == 0) {
                let tr = world.truth();
                println!(
                    "{:5.2} {:8.3} {:8.3} | {:7.2} {:7.2} | {:7.2} {:7.2} | {:7.2} {:7.2} | {:8.3} {:8.4} | {:9.1e} {:6.2}",
                    t,
                    -tr.fp.position_ned[2],
                    tr.fp.velocity_ned[2],
                    tr.tgp.euler[0].to_degrees(),
                    tr.tgp.euler[1].to_degrees(),
                    tr.fp.euler[0].to_degrees(),
                    tr.fp.euler[1].to_degrees(),
                    tr.joint.angles.roll.to_degrees(),
                    tr.joint.angles.pitch.to_degrees(),
                    tr.joint.reaction.force_on_fp[2],
                    tr.joint.servo_torque_on_fp[1],
                    tr.residual_point,
                    tr.battery.voltage
                );
            }
            if let Err(e) = world.step(&input) {
                eprintln!("t3-sim: {e}");
                return ExitCode::from(1);
            }
        }
        ExitCode::SUCCESS
    }

    /// The servo→joint map over the servo travel.
    pub fn linkage(vehicle: &t3_config::Vehicle) -> ExitCode {
        let lk = t3_sim::linkage::Linkage::from_vehicle(vehicle);
        println!(
            "{:>8} {:>10} {:>10} {:>12}",
            "servo °", "roll °", "pitch °", "cross °"
        );
        for i in -6..=6 {
            let b = (i as f64 * 10.0).to_radians();
            match (
                lk.forward(&Pair::new(b, 0.0)),
                lk.forward(&Pair::new(0.0, b)),
            ) {
                (Ok(r), Ok(p)) => println!(
                    "{:8.1} {:10.3} {:10.3} {:12.3}",
                    b.to_degrees(),
                    r[0].to_degrees(),
                    p[1].to_degrees(),
                    r[1].to_degrees()
                ),
                _ => println!("{:8.1} out of reach", b.to_degrees()),
            }
        }
        match lk.linearity(60f64.to_radians(), 120) {
            Ok(rep) => {
                println!(
                    "over ±60° of servo: slope {:.4}/{:.4}, linearity error {:.2}°/{:.2}°, cross-coupling {:.2}°/{:.2}° (roll/pitch)",
                    rep.slope[0],
                    rep.slope[1],
                    rep.max_deviation[0].to_degrees(),
                    rep.max_deviation[1].to_degrees(),
                    rep.max_cross_coupling[0].to_degrees(),
                    rep.max_cross_coupling[1].to_degrees()
                );
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("t3-sim: {e}");
                ExitCode::from(1)
            }
        }
    }
}
