//! Generalised coordinates of the two-body system and their per-body kinematics.

use nalgebra::SVector;

use crate::math::{EulerTrig, Mat3, Vec3, cardan_angles, euler_zyx, rot_x, rot_y};

/// A 12-vector: `q = [p_t, Θ_t, p_f, Θ_f]` or its derivatives.
pub type Vec12 = SVector<f64, 12>;

/// Which of the two rigid parts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// Thrust generation part (upper, rotors).
    Tgp,
    /// Fuselage part (lower).
    Fp,
}

impl Part {
    /// Offset of the part's block in `q`.
    #[inline]
    pub const fn offset(self) -> usize {
        match self {
            Part::Tgp => 0,
            Part::Fp => 6,
        }
    }
}

/// Position and velocity in generalised coordinates: `q = [p_t, Θ_t, p_f, Θ_f]` (NED metres,
/// ZYX radians) and `q̇`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Generalised coordinates.
    pub q: Vec12,
    /// Their time derivatives.
    pub qd: Vec12,
}

impl State {
    /// COM position of a part, NED, m.
    pub fn position(&self, part: Part) -> Vec3 {
        self.q.fixed_rows::<3>(part.offset()).into_owned()
    }
    /// ZYX Euler angles `[φ, θ, ψ]` of a part, rad.
    pub fn euler(&self, part: Part) -> Vec3 {
        self.q.fixed_rows::<3>(part.offset() + 3).into_owned()
    }
    /// COM velocity of a part, NED, m/s.
    pub fn velocity(&self, part: Part) -> Vec3 {
        self.qd.fixed_rows::<3>(part.offset()).into_owned()
    }
    /// Euler-angle rates of a part, rad/s.
    pub fn euler_rate(&self, part: Part) -> Vec3 {
        self.qd.fixed_rows::<3>(part.offset() + 3).into_owned()
    }

    /// A state at rest with the FP COM at `p_f` (NED), FP attitude `euler_f` and Cardan joint
    /// angles `(roll, pitch)` of the TGP relative to the FP; the TGP is placed so the joint
    /// centres coincide. `r_t`, `r_f`: joint centre from each COM in the body frame.
    pub fn at_rest(
        p_f: Vec3,
        euler_f: Vec3,
        roll: f64,
        pitch: f64,
        r_t: &Vec3,
        r_f: &Vec3,
    ) -> Self {
        let r_f_w = EulerTrig::new(&euler_f).rotation();
        let r_t_w = r_f_w * rot_y(pitch) * rot_x(roll);
        let euler_t = euler_zyx(&r_t_w);
        let joint = p_f + r_f_w * r_f;
        let p_t = joint - r_t_w * r_t;
        let mut q = Vec12::zeros();
        q.fixed_rows_mut::<3>(0).copy_from(&p_t);
        q.fixed_rows_mut::<3>(3).copy_from(&euler_t);
        q.fixed_rows_mut::<3>(6).copy_from(&p_f);
        q.fixed_rows_mut::<3>(9).copy_from(&euler_f);
        Self {
            q,
            qd: Vec12::zeros(),
        }
    }
}

/// Everything about one part's motion that the force model and the constraints need, computed
/// once per evaluation.
#[derive(Debug, Clone, Copy)]
pub struct BodyKinematics {
    /// COM position, NED, m.
    pub p: Vec3,
    /// COM velocity, NED, m/s.
    pub v: Vec3,
    /// Euler-angle rates, rad/s.
    pub euler_rate: Vec3,
    /// Sines and cosines of the Euler angles.
    pub trig: EulerTrig,
    /// Body-to-world rotation.
    pub r: Mat3,
    /// Euler-rate map `W`.
    pub w: Mat3,
    /// Its inverse.
    pub w_inv: Mat3,
    /// Angular velocity in the body frame, rad/s.
    pub omega: Vec3,
    /// `Ẇ·Θ̇`.
    pub w_dot_rate: Vec3,
}

impl BodyKinematics {
    /// Kinematics of `part` in `state`.
    #[inline]
    pub fn new(state: &State, part: Part) -> Self {
        let o = part.offset();
        let euler = state.q.fixed_rows::<3>(o + 3).into_owned();
        let euler_rate = state.qd.fixed_rows::<3>(o + 3).into_owned();
        let trig = EulerTrig::new(&euler);
        let w = trig.w();
        Self {
            p: state.q.fixed_rows::<3>(o).into_owned(),
            v: state.qd.fixed_rows::<3>(o).into_owned(),
            euler_rate,
            trig,
            r: trig.rotation(),
            w,
            w_inv: trig.w_inv(),
            omega: w * euler_rate,
            w_dot_rate: trig.w_dot_times_rate(&euler_rate),
        }
    }

    /// Angular velocity in the world frame, rad/s.
    #[inline]
    pub fn omega_world(&self) -> Vec3 {
        self.r * self.omega
    }

    /// World position of a point fixed in the body at `r` (body frame, from the COM).
    #[inline]
    pub fn point(&self, r: &Vec3) -> Vec3 {
        self.p + self.r * r
    }

    /// World velocity of a point fixed in the body at `r`.
    #[inline]
    pub fn point_velocity(&self, r: &Vec3) -> Vec3 {
        self.v + self.r * self.omega.cross(r)
    }
}

/// Kinematics of both parts.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics {
    /// Thrust generation part.
    pub tgp: BodyKinematics,
    /// Fuselage part.
    pub fp: BodyKinematics,
}

/// Relative attitude of the TGP with respect to the FP, as the two Cardan angles.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointAngles {
    /// Relative roll, about the inner axis (TGP x), rad.
    pub roll: f64,
    /// Relative pitch, about the outer axis (FP y), rad.
    pub pitch: f64,
}

impl Kinematics {
    /// Kinematics of both parts in `state`.
    #[inline]
    pub fn new(state: &State) -> Self {
        Self {
            tgp: BodyKinematics::new(state, Part::Tgp),
            fp: BodyKinematics::new(state, Part::Fp),
        }
    }

    /// The part's kinematics.
    #[inline]
    pub fn part(&self, part: Part) -> &BodyKinematics {
        match part {
            Part::Tgp => &self.tgp,
            Part::Fp => &self.fp,
        }
    }

    /// World directions of the joint's roll axis (TGP x) and pitch axis (FP y).
    #[inline]
    pub fn joint_axes(&self) -> (Vec3, Vec3) {
        (
            self.tgp.r.column(0).into_owned(),
            self.fp.r.column(1).into_owned(),
        )
    }

    /// Cardan angles of the TGP relative to the FP, `R_fᵀ·R_t = Ry(pitch)·Rx(roll)`.
    #[inline]
    pub fn joint_angles(&self) -> JointAngles {
        let (roll, pitch) = cardan_angles(&(self.fp.r.transpose() * self.tgp.r));
        JointAngles { roll, pitch }
    }

    /// Rates of the two joint angles, rad/s: the relative angular velocity projected on the
    /// joint axes (orthogonal while the Cardan constraint holds).
    #[inline]
    pub fn joint_rates(&self) -> JointAngles {
        let rel = self.tgp.omega_world() - self.fp.omega_world();
        let (roll_axis, pitch_axis) = self.joint_axes();
        JointAngles {
            roll: rel.dot(&roll_axis),
            pitch: rel.dot(&pitch_axis),
        }
    }
}
