//! Any attitude is simulated: a tumble through ±90° of pitch (the ZYX singularity of the
//! paper's coordinates) conserves energy and momentum and keeps the joint together as any other
//! motion does, and a vehicle flipped in the air lands upside down and comes to rest on the
//! ground (issue 13: the simulator diverged at 89° and took the daemon's flight thread with it).

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use common::*;
use t3_sim::math::Vec3;
use t3_sim::state::{Kinematics, Part};
use t3_sim::world::{Input, Start, World, WorldParams};

#[test]
fn a_tumble_through_the_euler_singularity_conserves_energy_and_momentum() {
    let mut m = model();
    m.gravity = 0.0;
    let mut s0 = m.state_at_rest(
        Vec3::new(0.0, 0.0, -50.0),
        Vec3::new(0.1, 0.2, -0.3),
        0.2,
        -0.1,
    );
    // Both parts pitch over at about a turn a second, with some roll and relative motion.
    s0.qd[3] = 0.7;
    s0.qd[4] = 6.0;
    s0.qd[5] = 0.4;
    s0.qd[9] = 0.5;
    s0.qd[10] = 6.3;
    s0.qd[11] = 0.2;
    let k = Kinematics::new(&s0);
    let (a, _) = m.constraint_rows(&k);
    let mm = m.mass_matrix(&k);
    let minv = mm.try_inverse().unwrap();
    let lam = (a * minv * a.transpose()).try_inverse().unwrap() * (a * s0.qd);
    let s0 = s0.with(s0.q, s0.qd - minv * a.transpose() * lam);

    let e0 = energy(&m, &s0);
    let (p0, l0) = momenta(&m, &s0);
    let traj = run(&m, s0, 1e-3, 10_000, false, |_, _| ([0.0; 4], 0.0, 0.0));
    let (mut de, mut dl, mut dp, mut residual, mut upside_down) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0);
    let mut moves = 0;
    for w in traj.windows(2) {
        if w[1].chart != w[0].chart {
            moves += 1;
        }
    }
    for s in &traj {
        de = de.max(((energy(&m, s) - e0) / e0).abs());
        let (p, l) = momenta(&m, s);
        dl = dl.max((l - l0).norm() / l0.norm());
        dp = dp.max((p - p0).norm());
        let k = Kinematics::new(s);
        residual = residual.max(m.constraint(&k).norm());
        if k.tgp.r[(2, 2)] < -0.5 {
            upside_down += 1;
        }
        for part in [Part::Tgp, Part::Fp] {
            assert!(
                s.coordinates(part)[1].abs() < 1.1,
                "{:?}",
                s.coordinates(part)
            );
            assert!(s.euler(part).iter().all(|x| x.is_finite()));
        }
    }
    println!(
        "10 s of tumbling: {moves} chart changes, {upside_down} steps upside down; relative \
         energy drift {de:e}, angular momentum {dl:e}, |Δp| {dp:e}, worst constraint residual {residual:e}"
    );
    assert!(moves >= 10, "{moves} chart changes");
    assert!(upside_down > 500, "{upside_down} steps upside down");
    assert!(de < 1e-6, "relative energy drift {de:e}");
    assert!(dl < 1e-6, "angular momentum {dl:e}");
    assert!(dp < 1e-9, "linear momentum {dp:e}");
    assert!(residual < 1e-6, "constraint residual {residual:e}");
}

/// Steps `w` for `n` steps of `input(i)`; how many steps the TGP was upside down (its z axis up)
/// and the largest |TGP pitch|.
fn fly(w: &mut World, n: usize, input: impl Fn(usize) -> Input) -> (usize, f64) {
    let (mut upside_down, mut worst_pitch) = (0usize, 0.0f64);
    for i in 0..n {
        w.step(&input(i))
            .expect("the world steps through any attitude");
        let t = w.truth();
        if t.tgp.rotation[(2, 2)] < 0.0 {
            upside_down += 1;
        }
        worst_pitch = worst_pitch.max(t.tgp.euler[1].abs());
    }
    (upside_down, worst_pitch)
}

fn at_rest_on_the_ground(w: &World, what: &str) {
    let v = t3_config::Vehicle::default();
    let t = w.truth();
    println!(
        "{what}: at the end TGP z·down {:.2}, FP at {:.2} m, speed {:.4} m/s, ground load {:.2} N on {} points",
        t.tgp.rotation[(2, 2)],
        t.fp.position_ned[2],
        t.fp.velocity_ned.norm(),
        t.ground_load.0,
        t.ground_load.1
    );
    assert!(t.fp.velocity_ned.norm() < 0.05, "{what}: not at rest");
    let weight = v.total_mass() * v.gravity;
    assert!(
        (t.ground_load.0 - weight).abs() < 0.05 * weight,
        "{what}: the ground carries {:.1} N of {weight:.1}",
        t.ground_load.0
    );
    assert!(
        t.tgp
            .euler
            .iter()
            .chain(t.fp.euler.iter())
            .all(|x| x.is_finite())
    );
}

#[test]
fn a_vehicle_flipped_in_the_air_falls_and_comes_to_rest() {
    let v = t3_config::Vehicle::default();
    let params = WorldParams {
        start: Start::Pose {
            fp_position: Vec3::new(0.0, 0.0, -12.0),
            fp_euler: Vec3::zeros(),
            joint: t3_sim::linkage::Pair::new(0.0, 0.0),
        },
        ..WorldParams::default()
    };
    let mut w = World::new(&v, params).unwrap();
    let max = v.rotors.max_thrust;
    // Rotors 1 and 3 (of the quad-X order) full, 0 and 2 a fifth: a pitch torque that turns the
    // vehicle over, then everything off.
    let flip = Input {
        thrust: [0.2 * max, max, 0.2 * max, max],
        ..Input::default()
    };
    let (upside_down, worst_pitch) = fly(&mut w, 12_000, |i| {
        if i < 800 { flip } else { Input::default() }
    });
    println!(
        "flipped: {upside_down} of 12000 steps upside down, |TGP pitch| up to {:.1}°",
        worst_pitch.to_degrees()
    );
    assert!(upside_down > 500, "never turned over: {upside_down}");
    at_rest_on_the_ground(&w, "flipped");
}

#[test]
fn a_vehicle_dropped_upside_down_lies_upside_down() {
    let v = t3_config::Vehicle::default();
    let params = WorldParams {
        start: Start::Pose {
            fp_position: Vec3::new(0.0, 0.0, -1.5),
            fp_euler: Vec3::new(std::f64::consts::PI, 0.0, 0.3),
            joint: t3_sim::linkage::Pair::new(0.0, 0.0),
        },
        ..WorldParams::default()
    };
    let mut w = World::new(&v, params).unwrap();
    let (upside_down, _) = fly(&mut w, 8_000, |_| Input::default());
    assert!(upside_down > 7_000, "{upside_down}");
    assert!(w.truth().tgp.rotation[(2, 2)] < -0.5, "turned back over");
    at_rest_on_the_ground(&w, "dropped upside down");
}
