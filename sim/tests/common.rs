//! Helpers shared by the validation tests.
#![allow(dead_code, missing_docs)]
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use t3_sim::dynamics::{Model, Wrenches};
use t3_sim::integrator::rk4_step;
use t3_sim::math::Vec3;
use t3_sim::state::{Kinematics, Part, State};

pub fn model() -> Model {
    Model::from_vehicle(&t3_config::Vehicle::default())
}

pub fn vehicle() -> t3_config::Vehicle {
    t3_config::Vehicle::default()
}

/// Kinetic plus potential energy (NED: potential −m·g·z).
pub fn energy(m: &Model, s: &State) -> f64 {
    let k = Kinematics::new(s);
    [Part::Tgp, Part::Fp]
        .iter()
        .map(|&p| {
            let (mass, j) = m.body(p);
            let b = k.part(p);
            0.5 * mass * b.v.norm_squared() + 0.5 * b.omega.dot(&j.component_mul(&b.omega))
                - mass * m.gravity * b.p[2]
        })
        .sum()
}

/// Total linear momentum and angular momentum about the system COM, world frame.
pub fn momenta(m: &Model, s: &State) -> (Vec3, Vec3) {
    let k = Kinematics::new(s);
    let c = (k.tgp.p * m.m_t + k.fp.p * m.m_f) / (m.m_t + m.m_f);
    let mut lin = Vec3::zeros();
    let mut ang = Vec3::zeros();
    for p in [Part::Tgp, Part::Fp] {
        let (mass, j) = m.body(p);
        let b = k.part(p);
        lin += b.v * mass;
        ang += (b.p - c).cross(&(b.v * mass)) + b.r * j.component_mul(&b.omega);
    }
    (lin, ang)
}

/// Steps `n` times with rotor thrusts and joint torques (on the FP) from `input(t)`.
pub fn run<F>(m: &Model, s0: State, dt: f64, n: usize, gravity: bool, mut input: F) -> Vec<State>
where
    F: FnMut(f64, &State) -> ([f64; 4], f64, f64),
{
    let v = vehicle();
    let mut out = Vec::with_capacity(n + 1);
    let mut s = s0;
    out.push(s);
    for i in 0..n {
        let t = i as f64 * dt;
        let (f, tr, tp) = input(t, &s);
        s = rk4_step(m, &s, dt, |_, _, kin: &Kinematics| {
            let mut w = Wrenches::default();
            if gravity {
                w.add_gravity(m);
            }
            w.add_rotors(kin, v.rotors.arm, v.rotors.yaw_moment_coeff, &f);
            w.add_joint_torque(kin, tr, tp);
            w
        });
        out.push(s);
    }
    out
}

/// A deterministic pseudo-random sequence in [-1, 1] (test inputs only).
pub struct Lcg(pub u64);
impl Lcg {
    pub fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// Rotor thrusts for a collective `total` and TGP body torques `tau` (inverse of the quad-X map).
pub fn mix(total: f64, tau: Vec3, arm: f64, k_m: f64) -> [f64; 4] {
    let d = arm * std::f64::consts::FRAC_1_SQRT_2;
    let (x, y, z) = (tau[0] / d, tau[1] / d, tau[2] / k_m);
    [
        (total - x + y + z) / 4.0,
        (total + x - y + z) / 4.0,
        (total + x + y - z) / 4.0,
        (total - x - y - z) / 4.0,
    ]
}

/// A bounded stabilising input with random perturbations: PD on the TGP attitude through the
/// rotors, PD on the joint angles through the servo torques, new random offsets every 50 ms.
pub struct RandomStabilised {
    rng: Lcg,
    next: f64,
    offsets: [f64; 6],
    pub hover: f64,
}

impl RandomStabilised {
    pub fn new(seed: u64, hover: f64) -> Self {
        Self {
            rng: Lcg(seed),
            next: 0.0,
            offsets: [0.0; 6],
            hover,
        }
    }
    pub fn input(&mut self, t: f64, s: &State) -> ([f64; 4], f64, f64) {
        if t >= self.next {
            self.next += 0.05;
            for o in &mut self.offsets {
                *o = self.rng.uniform();
            }
        }
        let k = Kinematics::new(s);
        let o = self.offsets;
        let e = s.euler(Part::Tgp);
        let tau = Vec3::new(-0.6 * e[0], -0.6 * e[1], -0.3 * e[2]) - k.tgp.omega * 0.1
            + Vec3::new(0.05 * o[0], 0.05 * o[1], 0.01 * o[2]);
        let total = 4.0 * self.hover * (1.0 + 0.1 * o[3]);
        let j = k.joint_angles();
        let jr = k.joint_rates();
        let roll = 0.8 * j.roll + 0.1 * jr.roll + 0.1 * o[4];
        let pitch = 0.8 * j.pitch + 0.1 * jr.pitch + 0.1 * o[5];
        (mix(total, tau, 0.225, 0.0165), roll, pitch)
    }
}
