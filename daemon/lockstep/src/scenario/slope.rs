//! `slope`: the paper's Fig. 11 — take-off from a slope, the fuselage standing on it, then
//! levelled in the air.

use super::*;

/// `slope`: the FP stands on a slope; the vehicle takes off to 2 m (paper Fig. 11).
pub fn slope(opts: &ScenarioOptions, slope_deg: f64) -> Result<ScenarioResult, ScenarioError> {
    let ground = t3_sim::environment::GroundPlane {
        z: 0.0,
        slope: slope_deg.to_radians(),
        downhill: 0.0,
    };
    let world = WorldParams {
        ground: Some(ground),
        start: t3_sim::world::Start::OnGround {
            north: 0.0,
            east: 0.0,
            yaw: 0.0,
            tgp_level: false,
        },
        ..WorldParams::default()
    };
    let t_arm = T_ARM;
    let duration = t_arm + 10.0;
    let follow = opts.fuselage == FuselageMode::Follow;
    let mut ground_posture: Option<FuselageMode> = None;
    let mut released: Option<f64> = None;
    let (samples, sim_time, landed) = fly(
        opts,
        world,
        duration,
        FuselageMode::Hold {
            roll: 0.0,
            pitch: -slope_deg.to_radians(),
        },
        Climb {
            at: t_arm,
            height: 2.0,
        },
        |t, start, est| {
            if t < t_arm {
                return Command::default();
            }
            let sp = takeoff(t, t_arm, start, 2.0);
            if follow {
                return Command {
                    setpoint: Some(sp),
                    fuselage: None,
                    wind: None,
                };
            }
            // On the ground the fuselage keeps the attitude the slope gives it; once 0.3 m up it
            // levels over 2 s.
            let (r, p, _) = est.q_fp.euler_angles();
            let hold = *ground_posture.get_or_insert(FuselageMode::Hold { roll: r, pitch: p });
            let climbed = start[2] - est.position[2];
            if released.is_none() && climbed > 0.3 {
                released = Some(t);
            }
            let mode = match (hold, released) {
                (FuselageMode::Hold { roll, pitch }, Some(t0)) => {
                    let k = (1.0 - (t - t0) / 2.0).clamp(0.0, 1.0);
                    if k > 0.0 {
                        FuselageMode::Hold {
                            roll: roll * k,
                            pitch: pitch * k,
                        }
                    } else {
                        FuselageMode::Level
                    }
                }
                (m, _) => m,
            };
            Command {
                setpoint: Some(sp),
                fuselage: Some(mode),
                wind: None,
            }
        },
    )?;
    let rest = samples.iter().find(|s| s.t >= t_arm).copied();
    let h0 = rest.map(|s| s.height_agl).unwrap_or(0.0);
    let lift = samples
        .iter()
        .find(|s| s.t >= t_arm && s.height_agl - h0 >= 0.5)
        .copied();
    let drift = match (rest, lift) {
        (Some(a), Some(b)) => (b.fp_position.xy() - a.fp_position.xy()).norm(),
        _ => f64::INFINITY,
    };
    let slope = slope_deg.to_radians();
    let tipped = samples
        .iter()
        .any(|s| s.tgp_tilt > 60f64.to_radians() || s.fp_tilt > slope + 30f64.to_radians())
        || landed.diverged.is_some();
    let final_height = samples
        .iter()
        .rev()
        .find(|s| s.t < duration)
        .map(|s| s.height_agl)
        .unwrap_or(0.0);
    // Not sliding: with RTK the position hold keeps the feet within 0.15 m until 0.5 m up; a
    // standard receiver (σ 0.5 m) lets the estimate, and so the hold, wander more — up to 0.35 m
    // over 30 seeds — so its limit is 1.5 σ.
    let drift_limit = match opts.gnss {
        GnssGrade::Rtk => 0.15,
        GnssGrade::Standard => 0.75,
    };
    let checks = if follow {
        vec![]
    } else {
        vec![
            (
                format!("liftoff_drift_m {drift:.3} < {drift_limit}"),
                drift < drift_limit,
            ),
            ("tipped_over false".to_string(), !tipped),
            (
                format!("reached 2 m: FP {final_height:.2} m above the ground"),
                (final_height - h0 - 2.0).abs() < 0.3,
            ),
        ]
    };
    Ok(result(
        "slope",
        opts,
        sim_time,
        vec![
            ("liftoff_drift_m", drift),
            ("tipped_over", f64::from(u8::from(tipped))),
            ("height_agl_final_m", final_height),
        ],
        checks.into(),
        samples,
        landed,
        duration,
    ))
}
