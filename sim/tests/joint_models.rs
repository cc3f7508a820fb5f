//! The paper's Euler-yaw joint and the exact Cardan joint: equal while the FP roll is zero,
//! different otherwise.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use common::*;
use t3_sim::dynamics::JointModel;
use t3_sim::math::Vec3;
use t3_sim::state::{Kinematics, Part, State};

fn fly(joint: JointModel, roll_torque: f64) -> Vec<State> {
    let mut m = model();
    m.joint_model = joint;
    let h = (m.m_t + m.m_f) * m.gravity / 4.0;
    let s0 = m.state_at_rest(Vec3::new(0.0, 0.0, -10.0), Vec3::zeros(), 0.0, 0.0);
    // Pitch-plane inputs only (rotors 1 = 3 and 2 = 4, no yaw): the FP roll stays exactly zero
    // unless a roll torque is applied.
    run(&m, s0, 1e-3, 3000, true, move |t, _| {
        let d = 0.02 * (2.0 * t).sin();
        (
            [h + d, h - d, h + d, h - d],
            roll_torque * (3.0 * t).sin(),
            0.02 * (1.5 * t).cos(),
        )
    })
}

fn max_diff(a: &[State], b: &[State]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x.q - y.q).amax())
        .fold(0.0, f64::max)
}

#[test]
fn paper_yaw_and_cardan_agree_while_the_fuselage_roll_is_zero() {
    let cardan = fly(JointModel::Cardan, 0.0);
    let paper = fly(JointModel::PaperYaw, 0.0);
    let fp_roll = cardan
        .iter()
        .map(|s| s.euler(Part::Fp)[0].abs())
        .fold(0.0, f64::max);
    assert!(fp_roll < 1e-12, "FP roll stayed zero: {fp_roll:e}");
    let pitch = cardan
        .iter()
        .map(|s| Kinematics::new(s).joint_angles().pitch.abs())
        .fold(0.0, f64::max);
    assert!(pitch > 0.01, "the joint moved in pitch: {pitch}");
    let d = max_diff(&cardan, &paper);
    println!("FP roll zero: max |Δq| = {d:e}");
    assert!(d < 1e-9, "{d:e}");
}

#[test]
fn paper_yaw_and_cardan_differ_when_the_fuselage_rolls() {
    let cardan = fly(JointModel::Cardan, 0.02);
    let paper = fly(JointModel::PaperYaw, 0.02);
    let fp_roll = cardan
        .iter()
        .map(|s| s.euler(Part::Fp)[0].abs())
        .fold(0.0, f64::max);
    assert!(fp_roll > 0.01, "FP rolled: {fp_roll}");
    let d = max_diff(&cardan, &paper);
    println!("FP rolling: max |Δq| = {d:e}");
    assert!(d > 1e-4, "{d:e}");
    // The paper's model is not a Cardan joint there: its Cardan residual is far from zero.
    let m = model();
    let worst = paper.iter().map(|s| {
        let mut mc = m.clone();
        mc.joint_model = JointModel::Cardan;
        mc.constraint(&Kinematics::new(s))[3].abs()
    });
    assert!(worst.fold(0.0, f64::max) > 1e-4);
}
