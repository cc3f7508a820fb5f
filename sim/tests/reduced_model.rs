//! An independent reduced-coordinate model — the free fuselage plus the two joint angles, 8 DOF,
//! by Kane's method (Newton–Euler projected on partial velocities) — written here without any of
//! the simulator's dynamics code, and compared with the U-K trajectory.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use nalgebra::{SMatrix, SVector, Vector3};
use t3_sim::dynamics::{JointModel, Model, Wrenches};
use t3_sim::integrator::rk4_step;
use t3_sim::state::{Kinematics, State};

type V3 = Vector3<f64>;
type M3 = nalgebra::Matrix3<f64>;
type Y = SVector<f64, 8>;

struct Params {
    mt: f64,
    mf: f64,
    jt: V3,
    jf: V3,
    lut: f64,
    luf: f64,
    g: f64,
    arm: f64,
    km: f64,
}

fn rx(a: f64) -> M3 {
    let (s, c) = a.sin_cos();
    M3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}
fn ry(a: f64) -> M3 {
    let (s, c) = a.sin_cos();
    M3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}
fn rz(a: f64) -> M3 {
    let (s, c) = a.sin_cos();
    M3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Body poses and twists from (y, ẏ): p_t, R_t, v_t, ω_t (body), p_f, R_f, v_f, ω_f (body).
struct Twist {
    pt: V3,
    rt: M3,
    vt: V3,
    wt: V3,
    pf: V3,
    rf: M3,
    vf: V3,
    wf: V3,
}

fn twist(p: &Params, y: &Y, yd: &Y) -> Twist {
    let (phi, th, psi) = (y[3], y[4], y[5]);
    let rf = rz(psi) * ry(th) * rx(phi);
    // ZYX Euler rates → FP body rates.
    let wf = V3::new(
        yd[3] - th.sin() * yd[5],
        phi.cos() * yd[4] + phi.sin() * th.cos() * yd[5],
        -phi.sin() * yd[4] + phi.cos() * th.cos() * yd[5],
    );
    let (jr, jp) = (y[6], y[7]);
    let rrel = ry(jp) * rx(jr);
    let rt = rf * rrel;
    // Relative rate: pitch about the FP y axis, then roll about the TGP x axis (in TGP frame).
    let wrel = rx(jr).transpose() * V3::new(0.0, yd[7], 0.0) + V3::new(yd[6], 0.0, 0.0);
    let wt = rrel.transpose() * wf + wrel;
    let r_f = V3::new(0.0, 0.0, -p.luf);
    let r_t = V3::new(0.0, 0.0, p.lut);
    let pf = V3::new(y[0], y[1], y[2]);
    let vf = V3::new(yd[0], yd[1], yd[2]);
    let pt = pf + rf * r_f - rt * r_t;
    let vt = vf + rf * wf.cross(&r_f) - rt * wt.cross(&r_t);
    Twist {
        pt,
        rt,
        vt,
        wt,
        pf,
        rf,
        vf,
        wf,
    }
}

/// ÿ from Kane's equations.
fn accel(p: &Params, y: &Y, yd: &Y, f: &[f64; 4], tau_roll: f64, tau_pitch: f64) -> Y {
    let tw = twist(p, y, yd);
    // Partial velocities: the twist is linear in ẏ.
    let mut part_v = [[V3::zeros(); 2]; 8];
    let mut part_w = [[V3::zeros(); 2]; 8];
    for k in 0..8 {
        let mut e = Y::zeros();
        e[k] = 1.0;
        let t = twist(p, y, &e);
        part_v[k] = [t.vt, t.vf];
        part_w[k] = [t.wt, t.wf];
    }
    // Bias accelerations (ÿ = 0): the derivative of the twist along ẏ.
    let h = 1e-5;
    let tp = twist(p, &(y + yd * h), yd);
    let tm = twist(p, &(y - yd * h), yd);
    let a_bias = [(tp.vt - tm.vt) / (2.0 * h), (tp.vf - tm.vf) / (2.0 * h)];
    let w_bias = [(tp.wt - tm.wt) / (2.0 * h), (tp.wf - tm.wf) / (2.0 * h)];
    // Applied forces (world) and torques (body).
    let d = p.arm / 2f64.sqrt();
    let total: f64 = f.iter().sum();
    let roll_axis = tw.rt * V3::x();
    let pitch_axis = tw.rf * V3::y();
    let servo_world = roll_axis * tau_roll + pitch_axis * tau_pitch;
    let force = [
        V3::new(0.0, 0.0, p.mt * p.g) + tw.rt * V3::new(0.0, 0.0, -total),
        V3::new(0.0, 0.0, p.mf * p.g),
    ];
    let torque = [
        V3::new(
            d * (-f[0] + f[1] + f[2] - f[3]),
            d * (f[0] - f[1] + f[2] - f[3]),
            p.km * (f[0] + f[1] - f[2] - f[3]),
        ) - tw.rt.transpose() * servo_world,
        tw.rf.transpose() * servo_world,
    ];
    let mass = [p.mt, p.mf];
    let inertia = [p.jt, p.jf];
    let omega = [tw.wt, tw.wf];
    let mut mm = SMatrix::<f64, 8, 8>::zeros();
    let mut rhs = Y::zeros();
    for k in 0..8 {
        for b in 0..2 {
            let jw = inertia[b].component_mul(&omega[b]);
            rhs[k] += part_v[k][b].dot(&(force[b] - a_bias[b] * mass[b]))
                + part_w[k][b]
                    .dot(&(torque[b] - inertia[b].component_mul(&w_bias[b]) - omega[b].cross(&jw)));
            for l in 0..8 {
                mm[(k, l)] += mass[b] * part_v[k][b].dot(&part_v[l][b])
                    + part_w[k][b].dot(&inertia[b].component_mul(&part_w[l][b]));
            }
        }
    }
    mm.lu().solve(&rhs).expect("reduced mass matrix is regular")
}

fn euler_of(r: &M3) -> V3 {
    V3::new(
        r[(2, 1)].atan2(r[(2, 2)]),
        (-r[(2, 0)]).asin(),
        r[(1, 0)].atan2(r[(0, 0)]),
    )
}

/// Largest angle difference, wrapped to (−π, π] (the U-K yaw is not wrapped).
fn wrapped(d: V3) -> f64 {
    d.iter()
        .map(|x| x.sin().atan2(x.cos()).abs())
        .fold(0.0, f64::max)
}

type Inputs = fn(f64, f64) -> ([f64; 4], f64, f64);

fn compare(inputs: Inputs, y0: Y, seconds: f64) -> f64 {
    let v = t3_config::Vehicle::default();
    let p = Params {
        mt: v.tgp.mass,
        mf: v.fp.mass,
        jt: V3::from(v.tgp.inertia),
        jf: V3::from(v.fp.inertia),
        lut: v.tgp.joint_offset,
        luf: v.fp.joint_offset,
        g: v.gravity,
        arm: v.rotors.arm,
        km: v.rotors.yaw_moment_coeff,
    };
    let hover = v.hover_thrust_per_rotor();
    let dt = 1e-3;
    let model = Model::from_vehicle(&v);
    assert_eq!(model.joint_model, JointModel::Cardan);
    let mut s: State = model.state_at_rest(
        V3::new(y0[0], y0[1], y0[2]),
        V3::new(y0[3], y0[4], y0[5]),
        y0[6],
        y0[7],
    );
    let (mut y, mut yd) = (y0, Y::zeros());
    let mut worst = 0.0f64;
    let n = (seconds / dt).round() as usize;
    for i in 0..n {
        let t = i as f64 * dt;
        let (f, tr, tp) = inputs(t, hover);
        // U-K.
        s = rk4_step(&model, &s, dt, |_, _, kin: &Kinematics| {
            let mut w = Wrenches::default();
            w.add_gravity(&model);
            w.add_rotors(kin, v.rotors.arm, v.rotors.yaw_moment_coeff, &f);
            w.add_joint_torque(kin, tr, tp);
            w
        });
        // Reduced model, RK4 on (y, ẏ).
        let acc = |y: &Y, yd: &Y| accel(&p, y, yd, &f, tr, tp);
        let k1 = acc(&y, &yd);
        let (y2, yd2) = (y + yd * (dt / 2.0), yd + k1 * (dt / 2.0));
        let k2 = acc(&y2, &yd2);
        let (y3, yd3) = (y + yd2 * (dt / 2.0), yd + k2 * (dt / 2.0));
        let k3 = acc(&y3, &yd3);
        let (y4, yd4) = (y + yd3 * dt, yd + k3 * dt);
        let k4 = acc(&y4, &yd4);
        y += (yd + (yd2 + yd3) * 2.0 + yd4) * (dt / 6.0);
        yd += (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0);
        // Compare poses.
        let tw = twist(&p, &y, &yd);
        let diffs = [
            (tw.pt - s.position(t3_sim::state::Part::Tgp)).amax(),
            (tw.pf - s.position(t3_sim::state::Part::Fp)).amax(),
            wrapped(euler_of(&tw.rt) - s.euler(t3_sim::state::Part::Tgp)),
            wrapped(euler_of(&tw.rf) - s.euler(t3_sim::state::Part::Fp)),
            (tw.vt - s.velocity(t3_sim::state::Part::Tgp)).amax(),
            (tw.vf - s.velocity(t3_sim::state::Part::Fp)).amax(),
        ];
        worst = diffs.iter().fold(worst, |a, &b| a.max(b));
        let _ = (tw.wt, tw.wf);
    }
    worst
}

#[test]
fn reduced_coordinate_model_agrees_with_uk_within_1e6_over_3s() {
    let histories: [(&str, Inputs, Y); 4] = [
        (
            "hover, servo sinusoids",
            |t, h| ([h; 4], 0.02 * (2.0 * t).sin(), 0.015 * (3.0 * t).cos()),
            Y::from_column_slice(&[0.0, 0.0, -10.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        ),
        (
            "differential thrust and yaw",
            |t, h| {
                (
                    [h * 1.01, h * 0.99, h * (1.0 + 0.01 * t.sin()), h],
                    -0.01,
                    0.01,
                )
            },
            Y::from_column_slice(&[0.0, 0.0, -10.0, 0.1, -0.05, 0.3, 0.05, -0.1]),
        ),
        (
            "tilted start, climbing",
            |t, h| {
                (
                    [h * 1.2; 4].map(|x| x + 0.02 * (5.0 * t).sin()),
                    0.03 * (t * 1.5).sin(),
                    -0.02,
                )
            },
            Y::from_column_slice(&[1.0, -2.0, -20.0, -0.2, 0.15, -1.0, -0.2, 0.25]),
        ),
        (
            "free fall, servo steps",
            |t, _| {
                (
                    [0.0; 4],
                    if t < 1.0 { 0.02 } else { -0.02 },
                    if t < 2.0 { 0.0 } else { 0.02 },
                )
            },
            Y::from_column_slice(&[0.0, 0.0, -50.0, 0.0, 0.1, 0.0, 0.0, 0.0]),
        ),
    ];
    for (name, inputs, y0) in histories {
        let worst = compare(inputs, y0, 3.0);
        println!("{name}: worst pose/velocity difference {worst:e}");
        assert!(
            worst < 1e-6,
            "{name}: U-K and reduced model differ by {worst:e}"
        );
    }
}
