//! The estimators against simulator truth, in closed-loop flight with sensor noise: attitude of
//! both parts, gyro-bias convergence, position and velocity, and the force estimator (eq. 18–19)
//! against the true joint reaction force.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use t3_daemon::core::position_control::PositionSetpoint;
use t3_daemon::core::{FlightCore, FuselageMode, ServoMode};
use t3_daemon::scenario::{GnssGrade, scenario_vehicle};
use t3_hal::Hal;
use t3_hal::sim::{SimHal, SimHalConfig};
use t3_sim::state::Part;

type V3 = Vector3<f64>;

fn quat(m: &t3_sim::math::Mat3) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_fn(
        |i, j| m[(i, j)],
    )))
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

#[test]
fn estimates_track_truth_in_flight() {
    let v = scenario_vehicle(&t3_config::Vehicle::default(), GnssGrade::Rtk);
    let mut hal = SimHal::new(&v, SimHalConfig::default()).unwrap();
    let mut core = FlightCore::new(&v, FuselageMode::Level, ServoMode::Torque);
    let mut start = None;
    let (mut att_fp, mut att_tgp, mut pos, mut vel, mut force) =
        (vec![], vec![], vec![], vec![], vec![]);
    for k in 0..20_000u32 {
        let tick = hal.wait_tick().unwrap();
        let t = tick.now.as_secs_f64();
        let est = core.estimate();
        if start.is_none() && est.healthy && t > 3.0 {
            start = Some(est.position);
        }
        // Climb to 4 m, then a slow figure along north and east: the vehicle accelerates.
        let sp = start.map(|s: V3| {
            let tt = (t - 3.0).max(0.0);
            let off = V3::new(
                2.0 * (0.4 * tt).sin(),
                1.5 * (0.3 * tt).sin(),
                -(tt.min(4.0)),
            );
            PositionSetpoint {
                position: s + off,
                velocity: V3::zeros(),
                acceleration: V3::zeros(),
                yaw: 0.0,
            }
        });
        let cmd = core.update(&tick, sp.as_ref());
        hal.write_actuators(&cmd).unwrap();
        if t > 15.0 && k % 5 == 0 {
            let tr = hal.world().truth();
            let e = core.estimate();
            att_fp.push(e.q_fp.angle_to(&quat(&tr.fp.rotation)).to_degrees());
            att_tgp.push(e.q_tgp.angle_to(&quat(&tr.tgp.rotation)).to_degrees());
            let origin = hal.frame().to_ned(&core.origin().unwrap());
            let p_true = V3::new(
                tr.fp.position_ned[0] - origin[0],
                tr.fp.position_ned[1] - origin[1],
                tr.fp.position_ned[2] - origin[2],
            );
            pos.push((e.position - p_true).norm());
            vel.push(
                (e.velocity
                    - V3::new(
                        tr.fp.velocity_ned[0],
                        tr.fp.velocity_ned[1],
                        tr.fp.velocity_ned[2],
                    ))
                .norm(),
            );
            let f = core.status().forces.on_fp;
            let f_true = tr.joint.reaction.force_on_fp;
            force.push((f - V3::new(f_true[0], f_true[1], f_true[2])).norm());
        }
    }
    let (a_fp, a_tgp, p, vv, f) = (
        rms(&att_fp),
        rms(&att_tgp),
        rms(&pos),
        rms(&vel),
        rms(&force),
    );
    println!(
        "rms errors: FP attitude {a_fp:.3}°, TGP attitude {a_tgp:.3}°, position {p:.3} m, velocity {vv:.3} m/s, joint force {f:.3} N"
    );
    assert!(a_fp < 1.0, "FP attitude error {a_fp}° (incl. yaw)");
    assert!(a_tgp < 1.5, "TGP attitude error {a_tgp}°");
    assert!(p < 0.03, "position error {p} m");
    assert!(vv < 0.05, "velocity error {vv} m/s");
    // F̂_f = m_f·f from a noisy accelerometer (σ ≈ 4e-3·√500 ≈ 0.09 m/s² per tick) on 1.2 kg.
    assert!(f < 0.3, "joint force error {f} N (true force ≈ 12 N)");

    // Gyro bias of the FP IMU: the EKF's estimate against the simulator's hidden bias.
    let (bg_true, _) = hal.world().sensor_suite().imu_bias(Part::Fp);
    let bg = core.ekf().gyro_bias();
    let bg_err = (bg - V3::new(bg_true[0], bg_true[1], bg_true[2])).norm();
    println!("FP gyro bias: true {bg_true:?}, estimated {bg:?}, error {bg_err:.2e} rad/s");
    assert!(
        bg_err < 1e-3,
        "gyro bias error {bg_err} rad/s (turn-on bias σ 5e-3)"
    );
}
