//! Allocation (eq. 20–21) against the simulator's force model: with the joint force estimated
//! from the simulated FP specific force, the rotor and servo torques the allocation asks for give
//! each part the total torque its attitude loop wanted (eq. 22–23) — checked on the U-K model's
//! own accelerations, in tilted, rotating states.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use nalgebra::{Matrix3, Vector3};
use t3_daemon::core::allocation::{Mixer, allocate, estimate_forces};
use t3_sim::dynamics::{Model, Wrenches};
use t3_sim::math::Vec3;
use t3_sim::state::{Kinematics, Part};

type V3 = Vector3<f64>;

fn m3(m: &t3_sim::math::Mat3) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| m[(i, j)])
}
fn v3(v: &Vec3) -> V3 {
    V3::new(v[0], v[1], v[2])
}

#[test]
fn allocated_torques_give_both_parts_their_desired_total_torque() {
    let v = t3_config::Vehicle::default();
    let model = Model::from_vehicle(&v);
    let mixer = Mixer::from_vehicle(&v);
    let cases = [
        (
            Vec3::new(0.0, 0.0, 0.3),
            0.25,
            -0.15,
            V3::new(0.05, -0.03, 0.0),
            V3::new(-0.04, 0.02, 0.0),
        ),
        (
            Vec3::new(0.02, -0.05, 1.0),
            -0.3,
            0.2,
            V3::new(-0.08, 0.06, 0.01),
            V3::new(0.03, 0.05, 0.0),
        ),
        (
            Vec3::new(0.0, 0.1, -0.7),
            0.1,
            0.35,
            V3::new(0.0, 0.1, -0.02),
            V3::new(0.06, -0.06, 0.0),
        ),
    ];
    for (k, (fp_euler, roll, pitch, tau_t_des, tau_f_des)) in cases.into_iter().enumerate() {
        let mut s = model.state_at_rest(Vec3::new(0.0, 0.0, -10.0), fp_euler, roll, pitch);
        // A rotating state: both parts turn together with a little relative motion.
        for (i, w) in [0.3, -0.2, 0.4, 0.25, -0.1, 0.4].iter().enumerate() {
            s.qd[[3, 4, 5, 9, 10, 11][i]] = *w;
        }
        // Project the velocities onto the constraints (A·q̇ = 0).
        let kin0 = Kinematics::new(&s);
        let (a, _) = model.constraint_rows(&kin0);
        let mm = model.mass_matrix(&kin0);
        let minv = mm.try_inverse().unwrap();
        let lam = (a * minv * a.transpose()).try_inverse().unwrap() * (a * s.qd);
        s.qd -= minv * a.transpose() * lam;
        let kin = Kinematics::new(&s);
        let (r_t, r_f) = (m3(&kin.tgp.r), m3(&kin.fp.r));
        let thrust = 24.0;
        // Fixed point: the joint force depends on the inputs, the inputs on the force estimate.
        let mut accel_fp = V3::new(0.0, 0.0, -v.gravity);
        let mut result = None;
        for _ in 0..30 {
            let forces = estimate_forces(v.fp.mass, &accel_fp, &r_f, &r_t);
            let alloc = allocate(
                &tau_t_des,
                &tau_f_des,
                &forces,
                &r_f,
                &r_t,
                v.fp.joint_offset,
                v.tgp.joint_offset,
            );
            let mix = mixer.mix(thrust, &alloc.tau_rotors);
            assert_eq!(mix.saturated, [false; 3]);
            let mut w = Wrenches::default();
            w.add_gravity(&model);
            w.add_rotors(&kin, v.rotors.arm, v.rotors.yaw_moment_coeff, &mix.thrust);
            w.add_joint_torque(&kin, alloc.tau_roll, alloc.tau_pitch);
            let acc = model.accelerations(&s, &kin, &w);
            // The FP accelerometer (at the COM): f = R_fᵀ·(p̈_f − g).
            let p_dd = Vec3::new(acc.qdd[6], acc.qdd[7], acc.qdd[8]);
            accel_fp = v3(&(kin.fp.r.transpose() * (p_dd - Vec3::new(0.0, 0.0, v.gravity))));
            result = Some(acc);
        }
        let acc = result.unwrap();
        // Total torque on each part: J·ω̇ + ω×(J·ω), ω̇ = W·Θ̈ + Ẇ·Θ̇.
        let total = |part: Part| {
            let b = kin.part(part);
            let o = part.offset();
            let wd = b.w * Vec3::new(acc.qdd[o + 3], acc.qdd[o + 4], acc.qdd[o + 5]) + b.w_dot_rate;
            let (_, j) = model.body(part);
            v3(&(j.component_mul(&wd) + b.omega.cross(&j.component_mul(&b.omega))))
        };
        let (got_t, got_f) = (total(Part::Tgp), total(Part::Fp));
        // The joint carries the FP's yaw (its yaw direction n): compare the FP about its roll and
        // pitch joint axes, and the TGP fully except the joint-yaw component.
        let roll_axis = r_t.column(0).into_owned();
        let pitch_axis = r_f.column(1).into_owned();
        let n = pitch_axis.cross(&roll_axis);
        let f_err = r_f * (got_f - tau_f_des);
        let t_err = r_t * (got_t - tau_t_des);
        println!(
            "case {k}: FP error about the joint axes {:.2e} {:.2e}, TGP error {:.2e}",
            f_err.dot(&roll_axis),
            f_err.dot(&pitch_axis),
            (t_err - n * t_err.dot(&n)).norm()
        );
        assert!(
            f_err.dot(&roll_axis).abs() < 1e-9 && f_err.dot(&pitch_axis).abs() < 1e-9,
            "case {k}: FP {f_err:?}"
        );
        assert!(
            (t_err - n * t_err.dot(&n)).norm() < 1e-9,
            "case {k}: TGP {t_err:?}"
        );
    }
}
