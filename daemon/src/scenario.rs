//! Scenarios: closed-loop flights of the flight core on the simulator HAL, in lockstep at full
//! speed, with sensor noise and the estimator in the loop; the metrics come from simulator
//! truth. `t3d scenario NAME` runs one.

use nalgebra::Vector3;
use t3_hal::Hal;
use t3_hal::sim::{SimHal, SimHalConfig};
use t3_sim::environment::WindParams;
use t3_sim::world::WorldParams;

use crate::core::position_control::PositionSetpoint;
use crate::core::{FlightCore, FuselageMode, ServoMode};

type V3 = Vector3<f64>;

/// Which GNSS the scenario flies with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GnssGrade {
    /// RTK: σ 0.02 m horizontal, 0.05 m vertical, 0.05 m/s, 10 Hz, 50 ms latency.
    Rtk,
    /// Plain: σ 0.5 m horizontal, 1 m vertical, 5 Hz, 100 ms latency.
    Standard,
}

/// Options shared by every scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScenarioOptions {
    /// Fuselage mode.
    pub fuselage: FuselageMode,
    /// Servo mode.
    pub servo_mode: ServoMode,
    /// Noise seed.
    pub seed: u64,
    /// GNSS grade.
    pub gnss: GnssGrade,
}

impl Default for ScenarioOptions {
    fn default() -> Self {
        Self {
            fuselage: FuselageMode::Level,
            servo_mode: ServoMode::Torque,
            seed: 1,
            gnss: GnssGrade::Rtk,
        }
    }
}

/// The scenario sensor set (issue 3): IMUs as PX4's SITL model, RTK or plain GNSS, baro with
/// drift, magnetometer.
pub fn scenario_vehicle(base: &t3_config::Vehicle, gnss: GnssGrade) -> t3_config::Vehicle {
    let mut v = base.clone();
    for imu in [&mut v.sensors.imu_tgp, &mut v.sensors.imu_fp] {
        imu.rate_hz = 1000.0;
        imu.gyro_noise_density = imu.gyro_noise_density.max(3.4e-4);
        imu.accel_noise_density = imu.accel_noise_density.max(4.0e-3);
        imu.gyro_bias_walk = imu.gyro_bias_walk.max(3e-5);
        imu.accel_bias_walk = imu.accel_bias_walk.max(3e-4);
        // A calibrated accelerometer: 0.02 m/s² (1σ) of turn-on bias remains. In a steady hover
        // with a level fuselage no filter can tell this bias from a tilt (0.02 m/s² ≈ 0.12°).
        imu.accel_bias_initial = 0.02;
    }
    let g = &mut v.sensors.gps;
    match gnss {
        GnssGrade::Rtk => {
            g.horizontal_noise = 0.02;
            g.vertical_noise = 0.05;
            g.velocity_noise = 0.05;
            g.rate_hz = 10.0;
            g.latency = 0.05;
        }
        GnssGrade::Standard => {
            g.horizontal_noise = 0.5;
            g.vertical_noise = 1.0;
            g.velocity_noise = 0.1;
            g.rate_hz = 5.0;
            g.latency = 0.1;
        }
    }
    v.sensors.baro.noise = v.sensors.baro.noise.max(0.1);
    v.sensors.mag.noise = v.sensors.mag.noise.max(0.005);
    v
}

/// One recorded instant (truth and the reference).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// FP COM, sim NED, m.
    pub fp_position: V3,
    /// Reference, sim NED, m.
    pub reference: V3,
    /// TGP roll, pitch (truth), rad.
    pub tgp_euler: V3,
    /// FP roll, pitch (truth), rad.
    pub fp_euler: V3,
    /// TGP tilt, rad.
    pub tgp_tilt: f64,
    /// FP tilt, rad.
    pub fp_tilt: f64,
    /// Rotor torque on the TGP asked of the mixer (x, y), N·m.
    pub tau_rotor: [f64; 2],
    /// Servo torque on the FP (roll, pitch axes), N·m, truth.
    pub tau_servo: [f64; 2],
    /// Tilt error of the FP attitude estimate (angle between estimated and true z axes), rad.
    pub fp_att_est_err: f64,
    /// Tilt of the estimated FP attitude (what the FP loop sees), rad.
    pub fp_tilt_est: f64,
}

/// What a scenario measured.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioResult {
    /// Scenario name.
    pub name: String,
    /// All checks held.
    pub passed: bool,
    /// Seed.
    pub seed: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Named metrics.
    pub metrics: Vec<(String, f64)>,
    /// Named pass/fail checks with their text.
    pub checks: Vec<(String, bool)>,
    /// The key signals at 50 Hz.
    pub samples: Vec<Sample>,
}

/// Why a scenario could not run.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The HAL failed.
    #[error(transparent)]
    Hal(#[from] t3_hal::HalError),
    /// An unknown scenario name.
    #[error("unknown scenario `{0}` (known: hover, circle)")]
    Unknown(String),
}

fn tilt(r: &t3_sim::math::Mat3) -> f64 {
    let z = r.column(2);
    z[2].clamp(-1.0, 1.0).acos()
}

/// Flies a reference: `reference(t, start)` gives the setpoint (local NED of the estimator) or
/// `None` to stay disarmed; `start` is the estimated position at arming.
fn fly<F>(
    name: &str,
    opts: &ScenarioOptions,
    world: WorldParams,
    duration: f64,
    mut reference: F,
) -> Result<(Vec<Sample>, f64), ScenarioError>
where
    F: FnMut(f64, V3) -> Option<PositionSetpoint>,
{
    let vehicle = scenario_vehicle(&t3_config::Vehicle::default(), opts.gnss);
    let mut hal = SimHal::new(
        &vehicle,
        SimHalConfig {
            world: WorldParams {
                seed: opts.seed,
                ..world
            },
            ..SimHalConfig::default()
        },
    )?;
    let mut core = FlightCore::new(&vehicle, opts.fuselage, opts.servo_mode);
    let mut samples = Vec::with_capacity((duration * 50.0) as usize + 2);
    let mut start: Option<V3> = None;
    let ticks = (duration * 500.0).round() as u64;
    let _ = name;
    let trace = std::env::var_os("T3_TRACE").is_some();
    for k in 0..ticks {
        let tick = hal.wait_tick()?;
        let t = tick.now.as_secs_f64();
        let est = core.estimate();
        let sp = if est.healthy || start.is_some() {
            let s = *start.get_or_insert(est.position);
            reference(t, s)
        } else {
            None
        };
        let cmd = core.update(&tick, sp.as_ref());
        hal.write_actuators(&cmd)?;
        if k % 10 == 0 {
            let tr = hal.world().truth();
            let origin = core
                .origin()
                .map(|o| hal.frame().to_ned(&o))
                .unwrap_or([0.0; 3]);
            let r = sp
                .map(|s| s.position + V3::new(origin[0], origin[1], origin[2]))
                .unwrap_or(V3::new(f64::NAN, f64::NAN, f64::NAN));
            let p = tr.fp.position_ned;
            let q_true = nalgebra::UnitQuaternion::from_rotation_matrix(
                &nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_fn(|i, j| {
                    tr.fp.rotation[(i, j)]
                })),
            );
            let st = core.status();
            if trace && k % 250 == 0 {
                let e = core.estimate();
                let (er, ep, _) = e.q_tgp.euler_angles();
                let (fr, fpp, _) = e.q_fp.euler_angles();
                eprintln!(
                    "t {t:6.2} p [{:6.2} {:6.2} {:6.2}] ref [{:6.2} {:6.2} {:6.2}] est [{:6.2} {:6.2} {:6.2}] tgp {:6.1} {:6.1} (est {:6.1} {:6.1}) fp {:6.2} {:6.2} (est {:6.2} {:6.2}) joint {:6.1} {:6.1} T {:5.1} tau [{:6.3} {:6.3} {:6.3}] servo [{:6.3} {:6.3}] sat {:?}",
                    p[0],
                    p[1],
                    p[2],
                    r[0],
                    r[1],
                    r[2],
                    e.position[0],
                    e.position[1],
                    e.position[2],
                    tr.tgp.euler[0].to_degrees(),
                    tr.tgp.euler[1].to_degrees(),
                    er.to_degrees(),
                    ep.to_degrees(),
                    tr.fp.euler[0].to_degrees(),
                    tr.fp.euler[1].to_degrees(),
                    fr.to_degrees(),
                    fpp.to_degrees(),
                    tr.joint.angles.roll.to_degrees(),
                    tr.joint.angles.pitch.to_degrees(),
                    st.thrust,
                    st.allocation.tau_rotors[0],
                    st.allocation.tau_rotors[1],
                    st.allocation.tau_rotors[2],
                    st.allocation.tau_roll,
                    st.allocation.tau_pitch,
                    st.mixer.saturated
                );
            }
            samples.push(Sample {
                t,
                fp_position: V3::new(p[0], p[1], p[2]),
                reference: r,
                tgp_euler: V3::new(tr.tgp.euler[0], tr.tgp.euler[1], tr.tgp.euler[2]),
                fp_euler: V3::new(tr.fp.euler[0], tr.fp.euler[1], tr.fp.euler[2]),
                tgp_tilt: tilt(&tr.tgp.rotation),
                fp_tilt: tilt(&tr.fp.rotation),
                tau_rotor: [st.allocation.tau_rotors[0], st.allocation.tau_rotors[1]],
                tau_servo: [
                    tr.joint.servo_torque_on_fp[0],
                    tr.joint.servo_torque_on_fp[1],
                ],
                fp_att_est_err: (core.estimate().q_fp * V3::z()).angle(&(q_true * V3::z())),
                fp_tilt_est: (core.estimate().q_fp * V3::z()).angle(&V3::z()),
            });
        }
    }
    Ok((samples, hal.world().time()))
}

fn rms(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

/// Climb from the arming position to `height` m at 1 m/s, then hold.
fn takeoff(t: f64, t_arm: f64, start: V3, height: f64) -> PositionSetpoint {
    let climbed = (t - t_arm).max(0.0).min(height);
    let climbing = climbed < height;
    PositionSetpoint {
        position: start - V3::new(0.0, 0.0, climbed),
        velocity: V3::new(0.0, 0.0, if climbing { -1.0 } else { 0.0 }),
        acceleration: V3::zeros(),
        yaw: 0.0,
    }
}

/// `hover`: take off to 5 m, hold 20 s in a 2 m/s wind with gusts.
pub fn hover(opts: &ScenarioOptions) -> Result<ScenarioResult, ScenarioError> {
    let world = WorldParams {
        wind: WindParams::from_direction(2.0, 1.0, 0.5),
        ..WorldParams::default()
    };
    let t_arm = 3.5;
    let (eval_start, duration) = (t_arm + 5.0 + 6.0, t_arm + 5.0 + 6.0 + 20.0);
    let (samples, sim_time) = fly("hover", opts, world, duration, |t, start| {
        (t >= t_arm).then(|| takeoff(t, t_arm, start, 5.0))
    })?;
    let window = || samples.iter().filter(|s| s.t >= eval_start);
    let pos_err = rms(window().map(|s| (s.fp_position - s.reference).norm()));
    let fp_tilt = rms(window().map(|s| s.fp_tilt.to_degrees()));
    let est_err = rms(window().map(|s| s.fp_att_est_err.to_degrees()));
    let est_tilt = rms(window().map(|s| s.fp_tilt_est.to_degrees()));
    let judged = opts.gnss == GnssGrade::Rtk;
    let checks = vec![
        (
            format!("pos_err_rms_m {pos_err:.3} < 0.10"),
            !judged || pos_err < 0.10,
        ),
        (format!("fp_tilt_rms_deg {fp_tilt:.3} < 0.5"), fp_tilt < 0.5),
    ];
    Ok(ScenarioResult {
        name: "hover".into(),
        passed: checks.iter().all(|c| c.1),
        seed: opts.seed,
        sim_time_s: sim_time,
        metrics: vec![
            ("pos_err_rms_m".into(), pos_err),
            ("fp_tilt_rms_deg".into(), fp_tilt),
            ("fp_tilt_est_err_rms_deg".into(), est_err),
            ("fp_tilt_of_estimate_rms_deg".into(), est_tilt),
        ],
        checks,
        samples,
    })
}

/// Parameters of the circle scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleParams {
    /// Radius, m.
    pub radius: f64,
    /// Speed, m/s.
    pub speed: f64,
    /// Duration of the circle flight, s.
    pub duration: f64,
}

impl Default for CircleParams {
    fn default() -> Self {
        Self {
            radius: 3.0,
            speed: 2.0,
            duration: 30.0,
        }
    }
}

/// `circle`: the paper's Fig. 7–8 — a circle at 5 m, the TGP tilts, the FP stays level.
pub fn circle(opts: &ScenarioOptions, c: &CircleParams) -> Result<ScenarioResult, ScenarioError> {
    let t_arm = 3.5;
    let t_circle = t_arm + 5.0 + 3.0;
    let duration = t_circle + c.duration;
    let w = c.speed / c.radius;
    let (samples, sim_time) = fly(
        "circle",
        opts,
        WorldParams::default(),
        duration,
        |t, start| {
            (t >= t_arm).then(|| {
                let hold = takeoff(t, t_arm, start, 5.0);
                if t < t_circle {
                    // Move to the circle's start (radius east of the centre) during the climb.
                    return hold;
                }
                let a = w * (t - t_circle);
                let centre = hold.position - V3::new(c.radius, 0.0, 0.0);
                let (s, co) = a.sin_cos();
                PositionSetpoint {
                    position: centre + V3::new(c.radius * co, c.radius * s, 0.0),
                    velocity: V3::new(-c.speed * s, c.speed * co, 0.0),
                    acceleration: V3::new(-c.speed * w * co, -c.speed * w * s, 0.0),
                    yaw: 0.0,
                }
            })
        },
    )?;
    let eval_start = t_circle + 5.0;
    let window = || samples.iter().filter(|s| s.t >= eval_start);
    let fp_max = window().map(|s| s.fp_tilt.to_degrees()).fold(0.0, f64::max);
    let fp_rms = rms(window().map(|s| s.fp_tilt.to_degrees()));
    let (sum, n) = window().fold((0.0, 0), |(a, n), s| (a + s.tgp_tilt.to_degrees(), n + 1));
    let tgp_mean = sum / n.max(1) as f64;
    let track = rms(window().map(|s| (s.fp_position - s.reference).norm()));
    // Torques equalise: the rotor roll/pitch torque on the TGP against the servo torque on the FP.
    let eq = rms(window().map(|s| {
        ((s.tau_rotor[0] - s.tau_servo[0]).powi(2) + (s.tau_rotor[1] - s.tau_servo[1]).powi(2))
            .sqrt()
    }));
    let expected = (c.speed * c.speed / (c.radius * 9.81)).atan().to_degrees();
    let est_err = rms(window().map(|s| s.fp_att_est_err.to_degrees()));
    let est_tilt = rms(window().map(|s| s.fp_tilt_est.to_degrees()));
    let follow = opts.fuselage == FuselageMode::Follow;
    let judged = opts.gnss == GnssGrade::Rtk;
    let checks = if follow {
        vec![(
            format!("fp_tilt_rms_deg {fp_rms:.2} > 5 (follow)"),
            fp_rms > 5.0,
        )]
    } else {
        vec![
            (format!("fp_tilt_max_deg {fp_max:.3} < 1.5"), fp_max < 1.5),
            (format!("fp_tilt_rms_deg {fp_rms:.3} < 0.5"), fp_rms < 0.5),
            (
                format!("track_err_rms_m {track:.3} < 0.25"),
                !judged || track < 0.25,
            ),
        ]
    };
    Ok(ScenarioResult {
        name: "circle".into(),
        passed: checks.iter().all(|c| c.1),
        seed: opts.seed,
        sim_time_s: sim_time,
        metrics: vec![
            ("fp_tilt_max_deg".into(), fp_max),
            ("fp_tilt_rms_deg".into(), fp_rms),
            ("tgp_tilt_mean_deg".into(), tgp_mean),
            ("tgp_tilt_expected_deg".into(), expected),
            ("track_err_rms_m".into(), track),
            ("torque_equalisation_rms_nm".into(), eq),
            ("fp_tilt_est_err_rms_deg".into(), est_err),
            ("fp_tilt_of_estimate_rms_deg".into(), est_tilt),
        ],
        checks,
        samples,
    })
}
