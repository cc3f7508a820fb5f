//! Validation of the U-K model against physics (issue: simulator §5). Every test asserts numbers.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use common::*;
use t3_sim::dynamics::{JointModel, UkSolver, Wrenches};
use t3_sim::math::Vec3;
use t3_sim::state::{Kinematics, Part, State};

const DT: f64 = 1e-3;

#[test]
fn free_fall_accelerates_both_coms_at_g_and_keeps_the_joint_angles() {
    let m = model();
    let s0 = m.state_at_rest(
        Vec3::new(0.0, 0.0, -10.0),
        Vec3::new(0.1, -0.2, 0.4),
        0.15,
        -0.25,
    );
    let k0 = Kinematics::new(&s0);
    let j0 = k0.joint_angles();
    let mut w = Wrenches::default();
    w.add_gravity(&m);
    let acc = m.accelerations(&s0, &k0, &w);
    for i in [0, 1, 2, 6, 7, 8] {
        let want = if i % 3 == 2 { m.gravity } else { 0.0 };
        assert!((acc.qdd[i] - want).abs() < 1e-9, "q̈[{i}] = {}", acc.qdd[i]);
    }
    let traj = run(&m, s0, DT, 2000, true, |_, _| ([0.0; 4], 0.0, 0.0));
    let s = traj.last().unwrap();
    let t = 2.0;
    for p in [Part::Tgp, Part::Fp] {
        let dz = s.position(p)[2] - s0.position(p)[2];
        assert!(
            (dz - 0.5 * m.gravity * t * t).abs() < 1e-9,
            "{p:?} fell {dz}"
        );
        assert!((s.velocity(p)[2] - m.gravity * t).abs() < 1e-9);
    }
    let j = Kinematics::new(s).joint_angles();
    assert!((j.roll - j0.roll).abs() < 1e-9 && (j.pitch - j0.pitch).abs() < 1e-9);
}

#[test]
fn hover_thrust_holds_position_for_ten_seconds() {
    let m = model();
    let f = (m.m_t + m.m_f) * m.gravity / 4.0;
    let s0 = m.state_at_rest(Vec3::new(0.0, 0.0, -10.0), Vec3::zeros(), 0.0, 0.0);
    let traj = run(&m, s0, DT, 10_000, true, |_, _| ([f; 4], 0.0, 0.0));
    let drift = traj.iter().map(|s| (s.q - s0.q).norm()).fold(0.0, f64::max);
    println!("hover drift over 10 s: {drift:e} m");
    assert!(drift < 1e-9, "hover drift {drift:e}");
}

#[test]
fn servo_torques_alone_conserve_zero_momentum() {
    let mut m = model();
    m.gravity = 0.0;
    let s0 = m.state_at_rest(Vec3::zeros(), Vec3::new(0.05, 0.1, 0.3), 0.1, 0.05);
    let traj = run(&m, s0, DT, 5000, false, |t, _| {
        ([0.0; 4], 0.02 * (3.0 * t).sin(), -0.015 * (2.0 * t).cos())
    });
    let (mut lin, mut ang) = (0.0f64, 0.0f64);
    for s in &traj {
        let (l, a) = momenta(&m, s);
        lin = lin.max(l.norm());
        ang = ang.max(a.norm());
    }
    println!("max |p| {lin:e}, max |L| {ang:e}");
    assert!(lin < 1e-9, "linear momentum {lin:e}");
    assert!(ang < 1e-9, "angular momentum {ang:e}");
    // and the servo torque did turn the parts: the joint moved.
    let j = Kinematics::new(traj.last().unwrap()).joint_angles();
    assert!((j.roll - 0.1).abs() > 1e-2 || (j.pitch - 0.05).abs() > 1e-2);
}

#[test]
fn a_servo_torque_on_the_fp_turns_fp_and_tgp_in_opposite_senses() {
    let mut m = model();
    m.gravity = 0.0;
    let s0 = m.state_at_rest(Vec3::zeros(), Vec3::zeros(), 0.0, 0.0);
    let k = Kinematics::new(&s0);
    for (roll, pitch, axis) in [(0.5, 0.0, 0usize), (0.0, 0.5, 1usize)] {
        let mut w = Wrenches::default();
        w.add_joint_torque(&k, roll, pitch);
        let acc = m.accelerations(&s0, &k, &w);
        let (t, f) = (acc.qdd[3 + axis], acc.qdd[9 + axis]);
        assert!(f > 0.0 && t < 0.0, "axis {axis}: FP {f}, TGP {t}");
    }
}

#[test]
fn energy_is_conserved_without_inputs_or_drag() {
    let m = model();
    let mut s0 = m.state_at_rest(
        Vec3::new(0.0, 0.0, -50.0),
        Vec3::new(0.3, -0.2, 0.5),
        0.25,
        -0.3,
    );
    // Give the system a consistent twist: spin both parts together plus relative joint rates.
    s0.qd[3] = 0.8; // TGP roll rate
    s0.qd[4] = -0.5;
    s0.qd[5] = 0.3;
    s0.qd[9] = -0.4;
    s0.qd[11] = 0.3;
    let s0 = project_velocity(&m, s0);
    let e0 = energy(&m, &s0);
    let traj = run(&m, s0, DT, 10_000, true, |_, _| ([0.0; 4], 0.0, 0.0));
    let worst = traj
        .iter()
        .map(|s| ((energy(&m, s) - e0) / e0.abs()).abs())
        .fold(0.0, f64::max);
    println!("relative energy drift over 10 s: {worst:e}");
    assert!(worst < 1e-6, "relative energy drift {worst:e}");
}

/// Projects q̇ onto the constraint tangent space (A·q̇ = 0), minimising the M-norm of the change.
fn project_velocity(m: &t3_sim::dynamics::Model, s: State) -> State {
    let k = Kinematics::new(&s);
    let (a, _) = m.constraint_rows(&k);
    let mm = m.mass_matrix(&k);
    let minv = mm.try_inverse().unwrap();
    let g = a * minv * a.transpose();
    let lam = g.try_inverse().unwrap() * (a * s.qd);
    s.with(s.q, s.qd - minv * a.transpose() * lam)
}

#[test]
fn constraint_residuals_stay_below_1e9_through_60s_of_random_inputs() {
    let m = model();
    let hover = (m.m_t + m.m_f) * m.gravity / 4.0;
    let s0 = m.state_at_rest(Vec3::new(0.0, 0.0, -10.0), Vec3::zeros(), 0.0, 0.0);
    let mut inputs = RandomStabilised::new(7, hover);
    let traj = run(&m, s0, DT, 60_000, true, |t, s| inputs.input(t, s));
    let s_end = traj.last().unwrap();
    let j = Kinematics::new(s_end).joint_angles();
    println!(
        "after 60 s: FP at {:?}, joint {j:?}",
        s_end.position(Part::Fp)
    );
    let (mut point, mut ang) = (0.0f64, 0.0f64);
    for s in traj.iter().step_by(10) {
        let c = m.constraint(&Kinematics::new(s));
        point = point.max(c.fixed_rows::<3>(0).norm());
        ang = ang.max(c[3].abs());
    }
    println!("max residuals over 60 s: point {point:e} m, cardan {ang:e}");
    assert!(point < 1e-9, "point residual {point:e}");
    assert!(ang < 1e-9, "cardan residual {ang:e}");
}

#[test]
fn full_rank_and_pseudoinverse_solutions_agree() {
    let mut m = model();
    let mut rng = Lcg(3);
    for _ in 0..50 {
        let e = Vec3::new(
            0.4 * rng.uniform(),
            0.4 * rng.uniform(),
            3.0 * rng.uniform(),
        );
        let mut s = m.state_at_rest(
            Vec3::new(rng.uniform(), rng.uniform(), -5.0),
            e,
            0.4 * rng.uniform(),
            0.4 * rng.uniform(),
        );
        for i in 0..12 {
            s.qd[i] = rng.uniform();
        }
        let s = project_velocity(&m, s);
        let k = Kinematics::new(&s);
        let mut w = Wrenches::default();
        w.add_gravity(&m);
        w.add_rotors(
            &k,
            0.225,
            0.0165,
            &[6.0 + rng.uniform(), 5.0, 4.0, 5.5 + rng.uniform()],
        );
        w.add_joint_torque(&k, 0.3 * rng.uniform(), 0.3 * rng.uniform());
        for jm in [JointModel::Cardan, JointModel::PaperYaw] {
            m.joint_model = jm;
            m.solver = UkSolver::FullRank;
            let a = m.accelerations(&s, &k, &w);
            m.solver = UkSolver::Pseudoinverse;
            let b = m.accelerations(&s, &k, &w);
            let scale = a.qdd.norm().max(1.0);
            println!(
                "{jm:?} qdd diff {:e} scale {scale:e}",
                (a.qdd - b.qdd).norm()
            );
            assert!(
                (a.qdd - b.qdd).norm() / scale < 1e-10,
                "{jm:?}: {:e}",
                (a.qdd - b.qdd).norm()
            );
            assert!(
                (a.lambda - b.lambda).norm() < 1e-8 * a.lambda.norm().max(1.0),
                "{jm:?} λ {} vs {}",
                a.lambda,
                b.lambda
            );
        }
    }
}

#[test]
fn joint_reaction_in_hover_carries_the_fuselage_weight() {
    let m = model();
    let f = (m.m_t + m.m_f) * m.gravity / 4.0;
    let s = m.state_at_rest(Vec3::new(0.0, 0.0, -10.0), Vec3::zeros(), 0.0, 0.0);
    let k = Kinematics::new(&s);
    let mut w = Wrenches::default();
    w.add_gravity(&m);
    w.add_rotors(&k, 0.225, 0.0165, &[f; 4]);
    let acc = m.accelerations(&s, &k, &w);
    let r = m.joint_reaction(&k, &acc.lambda);
    // The joint holds the FP up: force on the FP is −m_f·g along z (upwards), and F_t opposite.
    assert!(
        (r.force_on_fp - Vec3::new(0.0, 0.0, -m.m_f * m.gravity)).norm() < 1e-9,
        "{:?}",
        r.force_on_fp
    );
    assert!((r.force_on_tgp + r.force_on_fp).norm() < 1e-9);
}
