//! `dash`: a rest-to-rest 10 m move at 3 m/s², the TGP tilting up to 30° with a level fuselage.

use super::*;

/// A rest-to-rest move of `distance` m north with acceleration `a` and top speed `v_max`:
/// position, velocity and acceleration at `t` s after its start.
pub(super) fn trapezoid(t: f64, distance: f64, a: f64, v_max: f64) -> (f64, f64, f64) {
    let t_acc = v_max / a;
    let d_acc = 0.5 * a * t_acc * t_acc;
    let t_cruise = ((distance - 2.0 * d_acc) / v_max).max(0.0);
    let total = 2.0 * t_acc + t_cruise;
    if t <= 0.0 {
        (0.0, 0.0, 0.0)
    } else if t < t_acc {
        (0.5 * a * t * t, a * t, a)
    } else if t < t_acc + t_cruise {
        (d_acc + v_max * (t - t_acc), v_max, 0.0)
    } else if t < total {
        let r = total - t;
        (distance - 0.5 * a * r * r, a * r, -a)
    } else {
        (distance, 0.0, 0.0)
    }
}

/// `dash`: 10 m north from a hover at 5 m, accelerating at 3 m/s² to 4 m/s and stopping.
pub fn dash(opts: &ScenarioOptions) -> Result<ScenarioResult, ScenarioError> {
    let t_arm = T_ARM;
    let t_dash = t_arm + 5.0 + 4.0;
    let duration = t_dash + 10.0;
    let (samples, sim_time, landed) = fly(
        opts,
        WorldParams::default(),
        duration,
        FuselageMode::Level,
        TO_5_M,
        |t, start, _| {
            (t >= t_arm).then(|| {
                let mut sp = takeoff(t, t_arm, start, 5.0);
                let (p, v, a) = trapezoid(t - t_dash, 10.0, 3.0, 4.0);
                sp.position[0] += p;
                sp.velocity[0] = v;
                sp.acceleration[0] = a;
                sp
            })
        },
    )?;
    let window = || {
        samples
            .iter()
            .filter(|s| s.t >= t_dash - 0.5 && s.t < duration)
    };
    let tgp_max = window()
        .map(|s| s.tgp_tilt.to_degrees())
        .fold(0.0, f64::max);
    let fp_max = window().map(|s| s.fp_tilt.to_degrees()).fold(0.0, f64::max);
    let end_err = samples
        .iter()
        .rev()
        .find(|s| s.t < duration)
        .map(|s| (s.fp_position - s.reference).norm())
        .unwrap_or(f64::NAN);
    let checks = if opts.fuselage == FuselageMode::Follow {
        vec![(
            format!("tgp_tilt_max_deg {tgp_max:.2} ≥ 15"),
            tgp_max >= 15.0,
        )]
    } else {
        vec![
            (
                format!("tgp_tilt_max_deg {tgp_max:.2} ≥ 15"),
                tgp_max >= 15.0,
            ),
            (format!("fp_tilt_max_deg {fp_max:.3} < 2.5"), fp_max < 2.5),
        ]
    };
    Ok(result(
        "dash",
        opts,
        sim_time,
        vec![
            ("tgp_tilt_max_deg", tgp_max),
            ("fp_tilt_max_deg", fp_max),
            ("final_pos_err_m", end_err),
        ],
        checks.into(),
        samples,
        landed,
        duration,
    ))
}
