//! Force estimation (paper eq. 18–19), allocation (eq. 20–21) and the quad-X mixer.
//!
//! The FP accelerometer measures the specific force `f = R_fᵀ·(p̈_f − g)` at the FP COM, so the
//! joint force on the FP is `F̂_f = m_f·f` (FP frame) and on the TGP `F̂_t = −R_tᵀ·R_f·F̂_f`. The servo
//! torque on the FP is `τ_s = τ_f,tot^des − λ_uf × F̂_f`; the servos act only about the two joint
//! axes (roll: TGP x, pitch: FP y), so `τ_s` is resolved onto them — its component along the
//! joint's yaw direction `n = pitch × roll` is carried by the joint and not produced. The rotor
//! torque is then `τ_t = τ_t,tot^des + τ_s,produced − λ_ut × F̂_t` (TGP frame).

use nalgebra::{Matrix3, Vector3};

type V3 = Vector3<f64>;
type M3 = Matrix3<f64>;

/// Joint forces estimated from the FP accelerometer.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForceEstimate {
    /// Joint force on the FP, FP frame, N (`F̂_f`).
    pub on_fp: V3,
    /// Joint force on the TGP, TGP frame, N (`F̂_t`).
    pub on_tgp: V3,
}

/// Eq. 18–19: `accel_fp` is the FP's specific force at its COM (FP frame, m/s²).
pub fn estimate_forces(m_f: f64, accel_fp: &V3, r_f: &M3, r_t: &M3) -> ForceEstimate {
    let on_fp = accel_fp * m_f;
    ForceEstimate {
        on_fp,
        on_tgp: -(r_t.transpose() * (r_f * on_fp)),
    }
}

/// The allocation's result.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Allocation {
    /// Servo torque on the FP about the roll axis (TGP x), N·m.
    pub tau_roll: f64,
    /// Servo torque on the FP about the pitch axis (FP y), N·m.
    pub tau_pitch: f64,
    /// The part of `τ_s` along the joint's yaw direction, left to the joint, N·m.
    pub tau_unproduced: f64,
    /// Torque the rotors must produce on the TGP, TGP frame, N·m.
    pub tau_rotors: V3,
}

/// Eq. 20–21 with the servo torque resolved onto the joint axes.
pub fn allocate(
    tau_tgp_total: &V3,
    tau_fp_total: &V3,
    forces: &ForceEstimate,
    r_f: &M3,
    r_t: &M3,
    l_uf: f64,
    l_ut: f64,
) -> Allocation {
    let lambda_uf = V3::new(0.0, 0.0, -l_uf);
    let lambda_ut = V3::new(0.0, 0.0, l_ut);
    let tau_s_world = r_f * (tau_fp_total - lambda_uf.cross(&forces.on_fp));
    let roll_axis = r_t.column(0).into_owned();
    let pitch_axis = r_f.column(1).into_owned();
    let n = pitch_axis.cross(&roll_axis);
    let tau_roll = tau_s_world.dot(&roll_axis);
    let tau_pitch = tau_s_world.dot(&pitch_axis);
    let produced_world = roll_axis * tau_roll + pitch_axis * tau_pitch;
    let tau_rotors =
        tau_tgp_total + r_t.transpose() * produced_world - lambda_ut.cross(&forces.on_tgp);
    Allocation {
        tau_roll,
        tau_pitch,
        tau_unproduced: tau_s_world.dot(&n),
        tau_rotors,
    }
}

/// Quad-X geometry and rotor limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mixer {
    /// Hub offset `d = arm/√2`, m.
    pub d: f64,
    /// Yaw moment coefficient, m.
    pub k_m: f64,
    /// Rotor thrust limits, N.
    pub f_min: f64,
    /// Rotor thrust limits, N.
    pub f_max: f64,
}

/// The mixer's result.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MixerOutput {
    /// Rotor thrusts, N (PX4 numbering).
    pub thrust: [f64; 4],
    /// Roll, pitch, yaw could not be produced in full.
    pub saturated: [bool; 3],
    /// The collective had to move.
    pub thrust_saturated: bool,
}

impl Mixer {
    /// From the vehicle description.
    pub fn from_vehicle(v: &t3_config::Vehicle) -> Self {
        Self {
            d: v.rotors.arm * std::f64::consts::FRAC_1_SQRT_2,
            k_m: v.rotors.yaw_moment_coeff,
            f_min: v.rotors.min_thrust,
            f_max: v.rotors.max_thrust,
        }
    }

    fn raw(&self, total: f64, tau: &V3) -> [f64; 4] {
        let (x, y, z) = (tau[0] / self.d, tau[1] / self.d, tau[2] / self.k_m);
        [
            (total - x + y + z) / 4.0,
            (total + x - y + z) / 4.0,
            (total + x + y - z) / 4.0,
            (total - x - y - z) / 4.0,
        ]
    }

    /// Rotor thrusts for a collective and a TGP torque. Priorities: roll and pitch over the
    /// collective over yaw; what could not be produced is reported (anti-windup).
    pub fn mix(&self, total: f64, tau: &V3) -> MixerOutput {
        let mut out = MixerOutput::default();
        let span = self.f_max - self.f_min;
        // Roll and pitch alone.
        let rp = V3::new(tau[0], tau[1], 0.0);
        let mut f = self.raw(0.0, &rp);
        let (lo, hi) = f
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let mut scale = 1.0;
        if hi - lo > span {
            scale = span / (hi - lo);
            f = f.map(|x| x * scale);
            out.saturated[0] = tau[0].abs() > 0.0;
            out.saturated[1] = tau[1].abs() > 0.0;
        }
        let (lo, hi) = (lo * scale, hi * scale);
        // Collective, shifted into the feasible band.
        let mut c = total / 4.0;
        if c + hi > self.f_max {
            c = self.f_max - hi;
            out.thrust_saturated = true;
        }
        if c + lo < self.f_min {
            c = self.f_min - lo;
            out.thrust_saturated = true;
        }
        // Yaw, scaled down until it fits.
        let yaw = self.raw(0.0, &V3::new(0.0, 0.0, tau[2]));
        let mut s_yaw: f64 = 1.0;
        for i in 0..4 {
            let base = c + f[i];
            if yaw[i] > 0.0 && base + yaw[i] > self.f_max {
                s_yaw = s_yaw.min(((self.f_max - base) / yaw[i]).max(0.0));
            } else if yaw[i] < 0.0 && base + yaw[i] < self.f_min {
                s_yaw = s_yaw.min(((self.f_min - base) / yaw[i]).max(0.0));
            }
        }
        out.saturated[2] = s_yaw < 1.0;
        for i in 0..4 {
            out.thrust[i] = (c + f[i] + s_yaw * yaw[i]).clamp(self.f_min, self.f_max);
        }
        out
    }

    /// The collective and torque that rotor thrusts produce (the forward map).
    pub fn forward(&self, f: &[f64; 4]) -> (f64, V3) {
        (
            f.iter().sum(),
            V3::new(
                self.d * (-f[0] + f[1] + f[2] - f[3]),
                self.d * (f[0] - f[1] + f[2] - f[3]),
                self.k_m * (f[0] + f[1] - f[2] - f[3]),
            ),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use t3_sim::dynamics::{Model, Wrenches};
    use t3_sim::state::Kinematics;

    fn mixer() -> Mixer {
        Mixer::from_vehicle(&t3_config::Vehicle::default())
    }

    #[test]
    fn mixer_matches_the_simulator_rotor_model() {
        let v = t3_config::Vehicle::default();
        let m = mixer();
        let tau = V3::new(0.2, -0.15, 0.03);
        let out = m.mix(20.0, &tau);
        assert_eq!(out.saturated, [false; 3]);
        // The simulator's own rotor force model on a level TGP.
        let model = Model::from_vehicle(&v);
        let s = model.state_at_rest(
            t3_sim::math::Vec3::zeros(),
            t3_sim::math::Vec3::zeros(),
            0.0,
            0.0,
        );
        let kin = Kinematics::new(&s);
        let mut w = Wrenches::default();
        w.add_rotors(&kin, v.rotors.arm, v.rotors.yaw_moment_coeff, &out.thrust);
        assert!((w.tgp.torque - t3_sim::math::Vec3::new(tau[0], tau[1], tau[2])).norm() < 1e-12);
        assert!((w.tgp.force[2] + 20.0).abs() < 1e-12);
    }

    #[test]
    fn saturation_keeps_roll_pitch_over_yaw_and_reports_it() {
        let m = mixer();
        // Big yaw near hover: yaw is cut, roll and pitch kept exactly.
        let out = m.mix(21.6, &V3::new(0.3, 0.0, 0.5));
        let (_, tau) = m.forward(&out.thrust);
        assert!((tau[0] - 0.3).abs() < 1e-12, "roll kept: {tau:?}");
        assert!(out.saturated[2] && tau[2] < 0.5);
        // Near full thrust: the collective gives way to roll.
        let out = m.mix(35.5, &V3::new(0.5, 0.0, 0.0));
        let (t, tau) = m.forward(&out.thrust);
        assert!((tau[0] - 0.5).abs() < 1e-12 && t < 35.5 && out.thrust_saturated);
        assert!(out.thrust.iter().all(|&f| (0.0..=9.0).contains(&f)));
    }

    #[test]
    fn force_estimate_matches_the_simulator_reaction_force() {
        use t3_sim::world::{Input, World, WorldParams};
        let v = t3_config::Vehicle::default();
        let mut w = World::new(
            &v,
            WorldParams {
                drag: false,
                ..WorldParams::free_flight(t3_sim::math::Vec3::new(0.0, 0.0, -50.0))
            },
        )
        .unwrap();
        let h = v.hover_thrust_per_rotor();
        for k in 0..600 {
            let f = [h * 1.1, h * 0.95, h * 1.05, h];
            let servo = t3_sim::servo::ServoCommand::JointTorque(t3_sim::linkage::Pair::new(
                0.05 * (k as f64 * 0.01).sin(),
                0.03,
            ));
            w.step(&Input { thrust: f, servo }).unwrap();
        }
        let tr = w.truth();
        // Exact specific force at the FP COM (no sensor noise): f = R_fᵀ·(a − g).
        let f = tr.fp.rotation.transpose()
            * (tr.fp.acceleration_ned - t3_sim::math::Vec3::new(0.0, 0.0, v.gravity));
        let est = estimate_forces(
            v.fp.mass,
            &V3::new(f[0], f[1], f[2]),
            &conv(&tr.fp.rotation),
            &conv(&tr.tgp.rotation),
        );
        let truth_fp = tr.joint.reaction.force_on_fp;
        let truth_tgp = tr.joint.reaction.force_on_tgp;
        assert!(
            (est.on_fp - V3::new(truth_fp[0], truth_fp[1], truth_fp[2])).norm() < 1e-9,
            "{est:?} vs {truth_fp:?}"
        );
        assert!((est.on_tgp - V3::new(truth_tgp[0], truth_tgp[1], truth_tgp[2])).norm() < 1e-9);
    }

    fn conv(m: &t3_sim::math::Mat3) -> M3 {
        M3::from_fn(|i, j| m[(i, j)])
    }

    #[test]
    fn servo_torque_is_resolved_onto_the_joint_axes() {
        // FP level, TGP rolled 20° and pitched 10° relative: a pure FP-frame x torque lands partly
        // on the roll axis and partly on the joint's yaw direction.
        let r_f = M3::identity();
        let r_t = *nalgebra::Rotation3::from_euler_angles(0.35, 0.17, 0.0).matrix();
        let a = allocate(
            &V3::zeros(),
            &V3::new(0.1, 0.0, 0.05),
            &ForceEstimate::default(),
            &r_f,
            &r_t,
            0.09,
            0.06,
        );
        let v = r_t.column(0).into_owned();
        let u = r_f.column(1).into_owned();
        let n = u.cross(&v);
        let back = v * a.tau_roll + u * a.tau_pitch + n * a.tau_unproduced;
        assert!((back - V3::new(0.1, 0.0, 0.05)).norm() < 1e-12, "{back:?}");
        assert!(a.tau_unproduced.abs() > 1e-3);
    }
}
