//! `circle` (the paper's Fig. 7–8: the TGP tilts, the FP stays level) and `posture` (fuselage
//! postures held in a hover and on a circle).

use super::*;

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

/// The setpoint `t` s along a circle, clockwise seen from above, that starts at `start`,
/// its centre `radius` m south of it, flown at constant speed with its centripetal feed-forward.
pub(super) fn on_circle(start: &PositionSetpoint, t: f64, c: &CircleParams) -> PositionSetpoint {
    let w = c.speed / c.radius;
    let centre = start.position - V3::new(c.radius, 0.0, 0.0);
    let (s, co) = (w * t).sin_cos();
    PositionSetpoint {
        position: centre + V3::new(c.radius * co, c.radius * s, 0.0),
        velocity: V3::new(-c.speed * s, c.speed * co, 0.0),
        acceleration: V3::new(-c.speed * w * co, -c.speed * w * s, 0.0),
        yaw: start.yaw,
    }
}

/// `circle`: the paper's Fig. 7–8 — a circle at 5 m, the TGP tilts, the FP stays level.
pub fn circle(opts: &ScenarioOptions, c: &CircleParams) -> Result<ScenarioResult, ScenarioError> {
    let t_arm = T_ARM;
    let t_circle = t_arm + 5.0 + 3.0;
    let duration = t_circle + c.duration;
    let (samples, sim_time, landed) = fly(
        opts,
        WorldParams::default(),
        duration,
        FuselageMode::Level,
        TO_5_M,
        |t, start, _| {
            (t >= t_arm).then(|| {
                let hold = takeoff(t, t_arm, start, 5.0);
                if t < t_circle {
                    // Move to the circle's start (radius east of the centre) during the climb.
                    return hold;
                }
                on_circle(&hold, t - t_circle, c)
            })
        },
    )?;
    let eval_start = t_circle + 5.0;
    let window = || {
        samples
            .iter()
            .filter(|s| s.t >= eval_start && s.t < duration)
    };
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
    let mut judged = Judged::from(if follow {
        vec![(
            format!("fp_tilt_rms_deg {fp_rms:.2} > 5 (follow)"),
            fp_rms > 5.0,
        )]
    } else {
        vec![
            (format!("fp_tilt_max_deg {fp_max:.3} < 1.5"), fp_max < 1.5),
            (format!("fp_tilt_rms_deg {fp_rms:.3} < 0.5"), fp_rms < 0.5),
        ]
    });
    if !follow {
        judged.check(
            rtk_only(opts),
            format!("track_err_rms_m {track:.3} < 0.25"),
            track < 0.25,
        );
    }
    Ok(result(
        "circle",
        opts,
        sim_time,
        vec![
            ("fp_tilt_max_deg", fp_max),
            ("fp_tilt_rms_deg", fp_rms),
            ("tgp_tilt_mean_deg", tgp_mean),
            ("tgp_tilt_expected_deg", expected),
            ("track_err_rms_m", track),
            ("torque_equalisation_rms_nm", eq),
            ("fp_tilt_est_err_rms_deg", est_err),
            ("fp_tilt_of_estimate_rms_deg", est_tilt),
        ],
        judged,
        samples,
        landed,
        duration,
    ))
}

/// Angle between the FP's true z axis and the one its posture setpoint asks for, rad.
pub(super) fn posture_error(s: &Sample) -> Option<f64> {
    let (roll, pitch) = match s.fuselage {
        FuselageMode::Hold { roll, pitch } => (roll, pitch),
        FuselageMode::Level => (0.0, 0.0),
        FuselageMode::Follow => return None,
    };
    let yaw = s.fp_euler[2];
    let want = nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, yaw) * V3::z();
    Some(want.angle(&s.fp_z_axis))
}

/// `posture`: in hover and then along a circle the fuselage holds pitch +10°, then roll −8°.
pub fn posture(opts: &ScenarioOptions) -> Result<ScenarioResult, ScenarioError> {
    let t_arm = T_ARM;
    let t0 = t_arm + 5.0 + 3.0;
    let phase = 6.0;
    let c = CircleParams::default();
    let t_circle = t0 + 2.0 * phase;
    let duration = t_circle + 2.0 * phase + 4.0; // 4 s to join the circle before the postures
    let pitch10 = FuselageMode::Hold {
        roll: 0.0,
        pitch: 10f64.to_radians(),
    };
    let roll8 = FuselageMode::Hold {
        roll: -8f64.to_radians(),
        pitch: 0.0,
    };
    let (samples, sim_time, landed) = fly(
        opts,
        WorldParams::default(),
        duration,
        FuselageMode::Level,
        TO_5_M,
        |t, start, _| {
            if t < t_arm {
                return Command::default();
            }
            let mut sp = takeoff(t, t_arm, start, 5.0);
            if t >= t_circle {
                sp = on_circle(&sp, t - t_circle, &c);
            }
            let circle_posture = t_circle + 4.0;
            let fuselage = if t < t0 {
                FuselageMode::Level
            } else if t < t0 + phase {
                pitch10
            } else if t < t0 + 2.0 * phase {
                roll8
            } else if t < circle_posture {
                FuselageMode::Level
            } else if t < circle_posture + phase {
                pitch10
            } else {
                roll8
            };
            Command {
                setpoint: Some(sp),
                fuselage: Some(fuselage),
                wind: None,
            }
        },
    )?;
    // After each 2 s transition: the last 4 s of every 6 s phase.
    let starts = [t0, t0 + phase, t_circle + 4.0, t_circle + 4.0 + phase];
    let mut errs = Vec::new();
    let mut worst_phase = 0.0f64;
    for st in starts {
        let e = rms(samples
            .iter()
            .filter(|s| s.t >= st + 2.0 && s.t < st + phase)
            .filter_map(posture_error)
            .map(f64::to_degrees));
        worst_phase = worst_phase.max(e);
        errs.push(e);
    }
    let all = rms(samples
        .iter()
        .filter(|s| starts.iter().any(|&st| s.t >= st + 2.0 && s.t < st + phase))
        .filter_map(posture_error)
        .map(f64::to_degrees));
    let checks = vec![(
        format!("posture_err_rms_deg {all:.3} < 0.5 (worst phase {worst_phase:.3})"),
        all < 0.5 && worst_phase < 0.5,
    )];
    Ok(result(
        "posture",
        opts,
        sim_time,
        vec![
            ("posture_err_rms_deg", all),
            ("posture_err_hover_pitch_deg", errs[0]),
            ("posture_err_hover_roll_deg", errs[1]),
            ("posture_err_circle_pitch_deg", errs[2]),
            ("posture_err_circle_roll_deg", errs[3]),
        ],
        checks.into(),
        samples,
        landed,
        duration,
    ))
}
