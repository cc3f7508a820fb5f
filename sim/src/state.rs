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

    /// Index of the part in per-part arrays (TGP 0, FP 1).
    #[inline]
    pub const fn index(self) -> usize {
        match self {
            Part::Tgp => 0,
            Part::Fp => 1,
        }
    }
}

/// Position and velocity in generalised coordinates: `q = [p_t, Θ_t, p_f, Θ_f]` (NED metres,
/// ZYX radians) and `q̇`.
///
/// **Charts.** ZYX Euler angles are singular at ±90° of pitch, so each part's angles are taken
/// in a chart: its body-to-world rotation is `C·R_zyx(Θ)`, with `C` the identity (`None`, the
/// paper's coordinates exactly) until the part's pitch in its chart passes
/// [`CHART_PITCH_LIMIT`]; then [`State::rebase_charts`] moves the attitude into `C` and restarts
/// `Θ` at zero (the body rates, hence `Θ̇ = ω`, and the U-K equations are unchanged: `W`, `M_Θ`
/// and the constraint rows depend on the body rates and the rotation only). A flip, a tumble or
/// a vehicle upside down on the ground is simulated like any other attitude. [`State::euler`]
/// gives the ZYX angles of the whole rotation (for reports and the replay CSV).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Generalised coordinates.
    pub q: Vec12,
    /// Their time derivatives.
    pub qd: Vec12,
    /// Each part's chart `C` (TGP, FP): `None` is the identity.
    pub chart: [Option<Mat3>; 2],
}

/// The pitch (rad, in a part's chart) beyond which its chart is moved: far from the singularity
/// at 90°, and beyond anything ordinary flight reaches, so a flight that never tumbles keeps the
/// paper's coordinates bit for bit.
pub const CHART_PITCH_LIMIT: f64 = 1.0;

/// Roll and yaw (rad) beyond which a chart is moved too: not a singularity, but a part spinning
/// for minutes would lose the angles' precision.
pub const CHART_ANGLE_LIMIT: f64 = 8.0 * std::f64::consts::PI;

impl State {
    /// A state in the identity charts.
    pub fn new(q: Vec12, qd: Vec12) -> Self {
        Self {
            q,
            qd,
            chart: [None; 2],
        }
    }

    /// The same charts, other coordinates (the integrator's stages).
    #[inline]
    pub fn with(&self, q: Vec12, qd: Vec12) -> Self {
        Self {
            q,
            qd,
            chart: self.chart,
        }
    }

    /// Body-to-world rotation of a part.
    pub fn rotation(&self, part: Part) -> Mat3 {
        let r = EulerTrig::new(&self.coordinates(part)).rotation();
        match self.chart[part.index()] {
            Some(c) => c * r,
            None => r,
        }
    }

    /// Moves the chart of each part whose angles passed [`CHART_PITCH_LIMIT`] (or
    /// [`CHART_ANGLE_LIMIT`]): the same physical state, with `Θ = 0` and `Θ̇ = ω`. Returns
    /// whether any chart moved.
    #[inline]
    pub fn rebase_charts(&mut self) -> bool {
        let mut moved = false;
        for part in [Part::Tgp, Part::Fp] {
            let o = part.offset() + 3;
            let (roll, pitch, yaw) = (self.q[o], self.q[o + 1], self.q[o + 2]);
            if pitch.abs() > CHART_PITCH_LIMIT
                || roll.abs() > CHART_ANGLE_LIMIT
                || yaw.abs() > CHART_ANGLE_LIMIT
            {
                self.rebase(part);
                moved = true;
            }
        }
        moved
    }

    /// Moves a part's chart to its present attitude (see [`State`]).
    pub fn rebase(&mut self, part: Part) {
        let o = part.offset() + 3;
        let trig = EulerTrig::new(&self.coordinates(part));
        let omega = trig.w() * self.euler_rate(part);
        let r = self.rotation(part);
        // Re-orthonormalised, so that rounding does not accumulate over many moves.
        let c = nalgebra::Rotation3::from_matrix(&r).into_inner();
        self.chart[part.index()] = Some(c);
        self.q.fixed_rows_mut::<3>(o).fill(0.0);
        self.qd.fixed_rows_mut::<3>(o).copy_from(&omega);
    }

    /// COM position of a part, NED, m.
    pub fn position(&self, part: Part) -> Vec3 {
        self.q.fixed_rows::<3>(part.offset()).into_owned()
    }
    /// ZYX Euler angles `[φ, θ, ψ]` of a part's attitude, rad (of the whole rotation: equal to
    /// the coordinates in the identity chart).
    pub fn euler(&self, part: Part) -> Vec3 {
        match self.chart[part.index()] {
            None => self.coordinates(part),
            Some(_) => euler_zyx(&self.rotation(part)),
        }
    }

    /// The part's angular coordinates `Θ`, in its chart, rad.
    pub fn coordinates(&self, part: Part) -> Vec3 {
        self.q.fixed_rows::<3>(part.offset() + 3).into_owned()
    }
    /// COM velocity of a part, NED, m/s.
    pub fn velocity(&self, part: Part) -> Vec3 {
        self.qd.fixed_rows::<3>(part.offset()).into_owned()
    }
    /// Euler-angle rates of a part (of its coordinates, in its chart), rad/s.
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
        Self::new(q, Vec12::zeros())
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
    /// Sines and cosines of the Euler angles (the coordinates, in the part's chart).
    pub trig: EulerTrig,
    /// Body-to-world rotation (the chart's included).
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
        let euler = state.q.fixed_rows::<3>(part.offset() + 3).into_owned();
        Self::with_trig(state, part, EulerTrig::new(&euler))
    }

    /// Kinematics of `part` in `state`, an RK4 stage of the step from `base` (whose kinematics
    /// are `base_kin`, in the same chart): the angles' trigonometry by [`EulerTrig::near`].
    #[inline]
    pub fn near(state: &State, part: Part, base: &State, base_kin: &BodyKinematics) -> Self {
        let o = part.offset() + 3;
        let euler = state.q.fixed_rows::<3>(o).into_owned();
        let delta = euler - base.q.fixed_rows::<3>(o);
        Self::with_trig(state, part, base_kin.trig.near(&euler, &delta))
    }

    #[inline]
    fn with_trig(state: &State, part: Part, trig: EulerTrig) -> Self {
        let o = part.offset();
        let euler_rate = state.qd.fixed_rows::<3>(o + 3).into_owned();
        let w = trig.w();
        let r = match state.chart[part.index()] {
            Some(c) => c * trig.rotation(),
            None => trig.rotation(),
        };
        Self {
            p: state.q.fixed_rows::<3>(o).into_owned(),
            v: state.qd.fixed_rows::<3>(o).into_owned(),
            euler_rate,
            trig,
            r,
            w,
            w_inv: trig.w_inv(),
            // W·Θ̇ with W's zeros and ones left out (the same value).
            omega: Vec3::new(
                euler_rate[0] + w[(0, 2)] * euler_rate[2],
                w[(1, 1)] * euler_rate[1] + w[(1, 2)] * euler_rate[2],
                w[(2, 1)] * euler_rate[1] + w[(2, 2)] * euler_rate[2],
            ),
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

    /// Kinematics of both parts in `state`, a stage of the step from `base` (see
    /// [`BodyKinematics::near`]).
    #[inline]
    pub fn near(state: &State, base: &State, base_kin: &Kinematics) -> Self {
        Self {
            tgp: BodyKinematics::near(state, Part::Tgp, base, &base_kin.tgp),
            fp: BodyKinematics::near(state, Part::Fp, base, &base_kin.fp),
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
