//! `hover` (a 20 s hold in wind with gusts) and `gust` (a 5 m/s side gust and the recovery).

use super::*;

/// `hover`: take off to 5 m, hold 20 s in a 2 m/s wind with gusts.
pub fn hover(opts: &ScenarioOptions) -> Result<ScenarioResult, ScenarioError> {
    let world = WorldParams {
        wind: WindParams::from_direction(2.0, 1.0, 0.5),
        ..WorldParams::default()
    };
    let t_arm = T_ARM;
    let (eval_start, duration) = (t_arm + 5.0 + 6.0, t_arm + 5.0 + 6.0 + 20.0);
    let (samples, sim_time, landed) = fly(
        opts,
        world,
        duration,
        FuselageMode::Level,
        TO_5_M,
        |t, start, _| (t >= t_arm).then(|| takeoff(t, t_arm, start, 5.0)),
    )?;
    let window = || {
        samples
            .iter()
            .filter(|s| s.t >= eval_start && s.t < duration)
    };
    let pos_err = rms(window().map(|s| (s.fp_position - s.reference).norm()));
    let fp_tilt = rms(window().map(|s| s.fp_tilt.to_degrees()));
    let est_err = rms(window().map(|s| s.fp_att_est_err.to_degrees()));
    let est_tilt = rms(window().map(|s| s.fp_tilt_est.to_degrees()));
    let mut judged = Judged::default();
    judged.check(
        rtk_only(opts),
        format!("pos_err_rms_m {pos_err:.3} < 0.10"),
        pos_err < 0.10,
    );
    judged.check(
        level_only(opts),
        format!("fp_tilt_rms_deg {fp_tilt:.3} < 0.5"),
        fp_tilt < 0.5,
    );
    Ok(result(
        "hover",
        opts,
        sim_time,
        vec![
            ("pos_err_rms_m", pos_err),
            ("fp_tilt_rms_deg", fp_tilt),
            ("fp_tilt_est_err_rms_deg", est_err),
            ("fp_tilt_of_estimate_rms_deg", est_tilt),
        ],
        judged,
        samples,
        landed,
        duration,
    ))
}

/// `gust`: a 5 m/s gust from the side (east) for 4 s in hover.
pub fn gust(opts: &ScenarioOptions) -> Result<ScenarioResult, ScenarioError> {
    let t_arm = T_ARM;
    let t_gust = t_arm + 5.0 + 5.0;
    let gust_len = 4.0;
    let duration = t_gust + gust_len + 6.0;
    let gust = WindParams::from_direction(5.0, 90f64.to_radians(), 0.0);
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
            let wind = if (t_gust..t_gust + gust_len).contains(&t) {
                gust
            } else {
                WindParams::default()
            };
            Command {
                setpoint: Some(takeoff(t, t_arm, start, 5.0)),
                fuselage: None,
                wind: Some(wind),
            }
        },
    )?;
    let err = |s: &Sample| (s.fp_position - s.reference).norm();
    let window: Vec<&Sample> = samples
        .iter()
        .filter(|s| s.t >= t_gust && s.t < duration)
        .collect();
    let peak = window.iter().map(|s| err(s)).fold(0.0, f64::max);
    // Recovery: from the gust's onset until the error stays within 0.2 m (through the gust's end
    // and the 6 s after it).
    let last_out = window.iter().rev().find(|s| err(s) > 0.2).map(|s| s.t);
    let recovery = last_out.map(|t| t - t_gust).unwrap_or(0.0);
    // The gust ending is a second disturbance; judge the onset's recovery within the gust.
    let onset_out = window
        .iter()
        .filter(|s| s.t < t_gust + gust_len)
        .rev()
        .find(|s| err(s) > 0.2)
        .map(|s| s.t - t_gust)
        .unwrap_or(0.0);
    let fp_max = window
        .iter()
        .map(|s| s.fp_tilt.to_degrees())
        .fold(0.0, f64::max);
    let mut judged = Judged::default();
    judged.check(
        rtk_only(opts),
        format!("recovery_time_s {onset_out:.2} < 3 (to within 0.2 m)"),
        onset_out < 3.0,
    );
    judged.check(
        rtk_only(opts),
        format!(
            "recovery after the gust ends: {recovery:.2} s since onset < {:.0}",
            gust_len + 3.0
        ),
        recovery < gust_len + 3.0,
    );
    judged.check(
        level_only(opts),
        format!("fp_tilt_max_deg {fp_max:.3} < 2"),
        fp_max < 2.0,
    );
    Ok(result(
        "gust",
        opts,
        sim_time,
        vec![
            ("peak_err_m", peak),
            ("recovery_time_s", onset_out),
            ("recovery_after_gust_end_s", recovery),
            ("fp_tilt_max_deg", fp_max),
        ],
        judged,
        samples,
        landed,
        duration,
    ))
}
