//! How a scenario flies: through [`FlightLoop::step`] as a ground station and a companion
//! computer would (the commander's take-off, the script as offboard setpoints, the commander's
//! landing), recording the key signals at 50 Hz from the simulator's truth.

use super::*;
use crate::edges::Lockstep;

/// Seconds of spool-up after arming: the collective is held low while the TGP levels.
pub(super) const SPOOL_UP: f64 = 1.0;
/// The longest a landing may take, s.
pub(super) const LAND_MAX: f64 = 20.0;

/// The take-off every scenario starts with: armed at `at` s, up `height` m by the commander's
/// take-off (spool-up, then 1 m/s), as a ground station asks for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Climb {
    pub(super) at: f64,
    pub(super) height: f64,
}

/// Every scenario arms 3.5 s in (the estimate has converged by then).
pub(super) const T_ARM: f64 = 3.5;

/// The take-off of most scenarios: armed at [`T_ARM`], up 5 m.
pub(super) const TO_5_M: Climb = Climb {
    at: T_ARM,
    height: 5.0,
};

/// Flies a script through the flight software, as a ground station and a companion computer
/// would: armed and taken off by the commander at `climb`, then the script's setpoints
/// (`script(t, start, estimate)`, `start` the estimated position at arming) as offboard
/// setpoints from the end of the take-off, then the commander's landing at `duration`, down to
/// the auto-disarm and 1 s on the ground. Each tick is [`FlightLoop::step`]: the failsafe
/// monitor and the pre-arm checks fly too; a failsafe is a failed scenario.
pub(super) fn fly<F, C>(
    opts: &ScenarioOptions,
    world: WorldParams,
    duration: f64,
    land_fuselage: FuselageMode,
    climb: Climb,
    mut script: F,
) -> Result<(Vec<Sample>, f64, Ending), ScenarioError>
where
    F: FnMut(f64, V3, &Estimate) -> C,
    C: Into<Command>,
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
    let mut fl = FlightLoop::new(&vehicle);
    fl.request(Request::Fuselage(opts.fuselage));
    if let Some(index) = t3_vehicle::params::index_of("T3_SERVO_MODE") {
        let value = match opts.servo_mode {
            ServoMode::Torque => 0.0,
            ServoMode::Position => 1.0,
        };
        fl.request(Request::Param { index, value });
    }
    let mut samples = Vec::with_capacity((duration * 50.0) as usize + 2);
    let mut start: Option<V3> = None;
    let mut armed_at: Option<f64> = None;
    let mut offboard = false;
    let mut landing = false;
    let mut landed_at: Option<f64> = None;
    let mut failsafes = Vec::new();
    let mut refused: Option<String> = None;
    let mut diverged: Option<String> = None;
    let trace = std::env::var_os("T3_TRACE").is_some();
    let ground = world.ground;
    // The scenario, then at most LAND_MAX s of landing.
    let ticks = ((duration + LAND_MAX) * 500.0).round() as u64;
    for k in 0..ticks {
        let tick = match hal.wait_tick() {
            Ok(t) => t,
            // The vehicle left the model's domain (it flipped over): a failed flight, not an error.
            Err(t3_hal::HalError::Sim(e)) => {
                diverged = Some(e.to_string());
                break;
            }
            Err(e) => return Err(e.into()),
        };
        let t = tick.now.as_secs_f64();
        if landed_at.is_some_and(|tl| t > tl + 1.0) {
            break;
        }
        let tick_script = |fl: &mut FlightLoop, hal: &mut SimHal| {
            let est = fl.core().estimate();
            if t >= duration && armed_at.is_some() {
                if !landing {
                    fl.request(Request::Land);
                    landing = true;
                }
                if opts.fuselage != FuselageMode::Follow
                    && fl.core().fuselage_mode() != land_fuselage
                {
                    fl.request(Request::Fuselage(land_fuselage));
                }
                if landed_at.is_none() && !fl.commander().armed() {
                    landed_at = Some(t);
                }
                return;
            }
            if !est.healthy && start.is_none() {
                return;
            }
            let here = *start.get_or_insert(est.position);
            let cmd: Command = script(t, here, &est).into();
            if let Some(mode) = cmd.fuselage {
                fl.request(Request::Fuselage(mode));
            }
            if let Some(w) = cmd.wind {
                hal.world_mut().wind_mut().set_params(w);
            }
            let Some(sp) = cmd.setpoint else { return };
            if armed_at.is_none() {
                if t < climb.at {
                    return;
                }
                // The script's take-off starts here: from where the vehicle stands now.
                start = Some(est.position);
                let armed = fl.request(Request::Arm { force: false });
                let took_off = fl.request(Request::Takeoff {
                    altitude: climb.height,
                });
                match (armed, took_off) {
                    (Outcome::Accepted, Outcome::Accepted) => armed_at = Some(t),
                    (Outcome::Denied(why) | Outcome::Unsupported(why), _)
                    | (_, Outcome::Denied(why) | Outcome::Unsupported(why)) => {
                        refused = Some(why);
                    }
                }
                return;
            }
            // Once the commander's take-off is done, the script flies.
            if !offboard && fl.commander().mode() != FlightMode::Hold {
                return;
            }
            fl.request(Request::Offboard(OffboardSetpoint {
                position: Some(sp.position),
                velocity: Some(sp.velocity),
                acceleration: Some(sp.acceleration),
                yaw: Some(sp.yaw),
                ..OffboardSetpoint::default()
            }));
            if !offboard {
                fl.request(Request::SetMode(FlightMode::Offboard));
                offboard = true;
            }
        };
        fl.step(
            &tick,
            &mut Lockstep {
                hal: &mut hal,
                script: tick_script,
                log: None,
            },
        )?;
        if let Some(why) = refused.take() {
            // Retried each tick for a while: the pre-arm checks may want a moment more.
            if t > climb.at + 10.0 {
                return Err(ScenarioError::Refused(why));
            }
        }
        if let Some((fault, action)) = fl.failsafe().new {
            failsafes.push(format!("{} ({}) at {t:.1} s", fault.name(), action.name()));
        }
        if k % 10 == 0 {
            let core = fl.core();
            let tr = hal.world().truth();
            let origin = core
                .origin()
                .map(|o| hal.frame().to_ned(&o))
                .unwrap_or([0.0; 3]);
            let r = fl
                .core_setpoint()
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
                height_agl: ground
                    .map(|g| g.z_at(p[0], p[1]) - p[2])
                    .unwrap_or(f64::INFINITY),
                fp_z_axis: V3::new(
                    tr.fp.rotation[(0, 2)],
                    tr.fp.rotation[(1, 2)],
                    tr.fp.rotation[(2, 2)],
                ),
                fuselage: core.fuselage_mode(),
            });
        }
    }
    Ok((
        samples,
        hal.world().time(),
        Ending {
            landed_at,
            diverged,
            failsafes,
        },
    ))
}
