//! The Udwadia–Kalaba model of the T³-multirotor (paper §III-A, as `shared/T3-MODEL.md` states it).
//!
//! Each part is a free rigid body in `q = [p, Θ]`: translational mass block `m·I₃`, rotational
//! block `M_Θ = Wᵀ·J·W`, generalised force `Q_Θ = Wᵀ·(τ_body − ω×(J·ω) − J·Ẇ·Θ̇)`. The joint adds
//! four constraints `A(q)·q̈ = b(q, q̇)`: point coincidence as a 3-vector and either the exact
//! Cardan constraint `(R_f·e_y)·(R_t·e_x) = 0` or the paper's Euler-yaw equality `ψ_t = ψ_f`.
//! The constrained acceleration is `q̈ = a + M⁻¹Aᵀ(A·M⁻¹·Aᵀ)⁻¹(b − A·a)`, `a = M⁻¹Q` (one 4×4 SPD
//! solve), or eq. (5) with the Moore–Penrose pseudoinverse for a rank-deficient `A`.
//!
//! Constraint drift is stabilised with Baumgarte terms: `b ← b − 2α·ċ − α²·c` (critically damped,
//! `α` = [`Model::baumgarte`], 1/s). The residual that remains is measured by the tests
//! (below 1e-12 m over 60 s of random inputs at dt = 1 ms; see `tests/validation.rs`).

use nalgebra::{Matrix4, SMatrix, Vector4};

use crate::math::{Mat3, Vec3, skew};
use crate::state::{BodyKinematics, Kinematics, Part, State, Vec12};

/// How the universal joint's rotational freedom is constrained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum JointModel {
    /// Exact Cardan joint: the roll axis (TGP x) stays orthogonal to the pitch axis (FP y).
    #[default]
    Cardan,
    /// The paper's eq. (6)–(7): equal Euler yaw angles. A Cardan joint only while the FP roll is
    /// zero; kept to reproduce the paper.
    PaperYaw,
}

/// How the U-K equation is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UkSolver {
    /// `A` has full row rank: one 4×4 Cholesky solve of `A·M⁻¹·Aᵀ`.
    #[default]
    FullRank,
    /// Eq. (5) literally: `M^{-1/2}·(A·M^{-1/2})⁺`, with an SVD; valid for any `A`.
    Pseudoinverse,
}

/// Rigid-body and joint parameters of the two-part vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// TGP mass, kg.
    pub m_t: f64,
    /// FP mass, kg.
    pub m_f: f64,
    /// TGP principal inertia, kg·m².
    pub j_t: Vec3,
    /// FP principal inertia, kg·m².
    pub j_f: Vec3,
    /// Joint centre from the TGP COM, TGP frame: `[0, 0, l_ut]`.
    pub r_t: Vec3,
    /// Joint centre from the FP COM, FP frame: `[0, 0, −l_uf]`.
    pub r_f: Vec3,
    /// Gravity along world +z, m/s².
    pub gravity: f64,
    /// Rotational joint constraint.
    pub joint_model: JointModel,
    /// U-K solution path.
    pub solver: UkSolver,
    /// Baumgarte rate `α`, 1/s (0 disables stabilisation).
    pub baumgarte: f64,
}

impl Model {
    /// The rigid-body model of a vehicle description.
    pub fn from_vehicle(v: &t3_config::Vehicle) -> Self {
        Self {
            m_t: v.tgp.mass,
            m_f: v.fp.mass,
            j_t: Vec3::from(v.tgp.inertia),
            j_f: Vec3::from(v.fp.inertia),
            r_t: Vec3::new(0.0, 0.0, v.tgp.joint_offset),
            r_f: Vec3::new(0.0, 0.0, -v.fp.joint_offset),
            gravity: v.gravity,
            joint_model: JointModel::Cardan,
            solver: UkSolver::FullRank,
            baumgarte: 20.0,
        }
    }

    /// Mass and inertia of a part.
    #[inline]
    pub fn body(&self, part: Part) -> (f64, &Vec3) {
        match part {
            Part::Tgp => (self.m_t, &self.j_t),
            Part::Fp => (self.m_f, &self.j_f),
        }
    }

    /// Joint centre from the part's COM, body frame.
    #[inline]
    pub fn joint_offset(&self, part: Part) -> &Vec3 {
        match part {
            Part::Tgp => &self.r_t,
            Part::Fp => &self.r_f,
        }
    }

    /// A state at rest: FP COM at `p_f`, FP attitude `euler_f`, joint angles `(roll, pitch)`.
    pub fn state_at_rest(&self, p_f: Vec3, euler_f: Vec3, roll: f64, pitch: f64) -> State {
        State::at_rest(p_f, euler_f, roll, pitch, &self.r_t, &self.r_f)
    }

    /// The generalised mass matrix `M` (12×12, block diagonal).
    pub fn mass_matrix(&self, kin: &Kinematics) -> SMatrix<f64, 12, 12> {
        let mut m = SMatrix::<f64, 12, 12>::zeros();
        for part in [Part::Tgp, Part::Fp] {
            let (mass, j) = self.body(part);
            let b = kin.part(part);
            let o = part.offset();
            m.fixed_view_mut::<3, 3>(o, o).fill_diagonal(mass);
            m.fixed_view_mut::<3, 3>(o + 3, o + 3)
                .copy_from(&(b.w.transpose() * Mat3::from_diagonal(j) * b.w));
        }
        m
    }

    /// Constraint values `c(q)`: joint point mismatch (m, 3 rows) and the rotational constraint.
    pub fn constraint(&self, kin: &Kinematics) -> Vector4<f64> {
        let cp = kin.tgp.point(&self.r_t) - kin.fp.point(&self.r_f);
        let cj = match self.joint_model {
            JointModel::Cardan => {
                let (roll_axis, pitch_axis) = kin.joint_axes();
                pitch_axis.dot(&roll_axis)
            }
            JointModel::PaperYaw => {
                let d = kin.tgp.trig_yaw() - kin.fp.trig_yaw();
                (d.sin()).atan2(d.cos())
            }
        };
        Vector4::new(cp[0], cp[1], cp[2], cj)
    }

    /// The constraint rows in body-rate form, `A_p·p̈ + G_t·ω̇_t + G_f·ω̇_f = b'`. The rotational
    /// block of `A` is `G·W` (so `A·M⁻¹·Aᵀ` needs no `W`: `G·J⁻¹·Gᵀ`) and
    /// `b = b' − G_t·Ẇ_t·Θ̇_t − G_f·Ẇ_f·Θ̇_f`.
    fn joint_rows(&self, kin: &Kinematics) -> JointRows {
        let (t, f) = (&kin.tgp, &kin.fp);
        let mut g_t = SMatrix::<f64, 4, 3>::zeros();
        let mut g_f = SMatrix::<f64, 4, 3>::zeros();

        // Joint point coincidence: c_p = p_t + R_t·r_t − p_f − R_f·r_f.
        g_t.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-r_skew(&t.r, &self.r_t)));
        g_f.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&r_skew(&f.r, &self.r_f));
        let centripetal = |b: &BodyKinematics, r: &Vec3| b.r * b.omega.cross(&b.omega.cross(r));
        let bp = centripetal(f, &self.r_f) - centripetal(t, &self.r_t);

        // Rotational constraint.
        let bj = match self.joint_model {
            JointModel::Cardan => {
                // c = u·v, u = R_f·e_y (pitch axis), v = R_t·e_x (roll axis); ċ = (ω_f − ω_t)·(u×v).
                let (v, u) = kin.joint_axes();
                let n = u.cross(&v);
                let (wt, wf) = (t.omega_world(), f.omega_world());
                let nt = t.r.transpose() * n; // n in the TGP frame
                let nf = f.r.transpose() * n; // n in the FP frame
                g_t.fixed_view_mut::<1, 3>(3, 0)
                    .copy_from(&(-nt.transpose()));
                g_f.fixed_view_mut::<1, 3>(3, 0).copy_from(&nf.transpose());
                let n_dot = wf.cross(&u).cross(&v) + u.cross(&wt.cross(&v));
                -(wf - wt).dot(&n_dot)
            }
            JointModel::PaperYaw => {
                // c = ψ_t − ψ_f: the Euler-rate row of ψ is the third row of W⁻¹ (G = e₃ᵀ·W⁻¹).
                g_t.fixed_view_mut::<1, 3>(3, 0).copy_from(&t.w_inv.row(2));
                g_f.fixed_view_mut::<1, 3>(3, 0)
                    .copy_from(&(-f.w_inv.row(2)));
                // ψ̈_t − ψ̈_f = G·(ω̇ − Ẇ·Θ̇) = 0: the Ẇ·Θ̇ part moves to b'.
                (g_t * t.w_dot_rate + g_f * f.w_dot_rate)[3]
            }
        };
        JointRows {
            g_t,
            g_f,
            b: Vector4::new(bp[0], bp[1], bp[2], bj),
        }
    }

    /// The constraint Jacobian `A` and the right-hand side `b` of `A·q̈ = b` (without stabilisation).
    pub fn constraint_rows(&self, kin: &Kinematics) -> (SMatrix<f64, 4, 12>, Vector4<f64>) {
        let rows = self.joint_rows(kin);
        let mut a = SMatrix::<f64, 4, 12>::zeros();
        a.fixed_view_mut::<3, 3>(0, 0).fill_diagonal(1.0);
        a.fixed_view_mut::<4, 3>(0, 3)
            .copy_from(&(rows.g_t * kin.tgp.w));
        a.fixed_view_mut::<3, 3>(0, 6).fill_diagonal(-1.0);
        a.fixed_view_mut::<4, 3>(0, 9)
            .copy_from(&(rows.g_f * kin.fp.w));
        let b = rows.b - rows.g_t * kin.tgp.w_dot_rate - rows.g_f * kin.fp.w_dot_rate;
        (a, b)
    }

    /// Unconstrained accelerations `a = M⁻¹·Q` of both parts under the applied wrenches.
    #[inline]
    pub fn unconstrained(&self, kin: &Kinematics, wrenches: &Wrenches) -> Vec12 {
        let mut acc = Vec12::zeros();
        for part in [Part::Tgp, Part::Fp] {
            let (mass, j) = self.body(part);
            let b = kin.part(part);
            let wr = wrenches.part(part);
            let o = part.offset();
            let lin = wr.force / mass;
            let gyro = b.omega.cross(&j.component_mul(&b.omega));
            let omega_dot = (wr.torque - gyro).component_div(j);
            let euler_acc = b.w_inv * (omega_dot - b.w_dot_rate);
            acc.fixed_rows_mut::<3>(o).copy_from(&lin);
            acc.fixed_rows_mut::<3>(o + 3).copy_from(&euler_acc);
        }
        acc
    }

    /// Constrained accelerations and constraint multipliers in `state` under `wrenches`.
    pub fn accelerations(
        &self,
        state: &State,
        kin: &Kinematics,
        wrenches: &Wrenches,
    ) -> Accelerations {
        match self.solver {
            UkSolver::FullRank => self.accelerations_full_rank(kin, wrenches),
            UkSolver::Pseudoinverse => self.accelerations_pseudoinverse(state, kin, wrenches),
        }
    }

    /// `q̈ = a + M⁻¹Aᵀ(A·M⁻¹·Aᵀ)⁻¹(b − A·a)` in body-rate form: with `A_Θ = G·W` and
    /// `M_Θ = Wᵀ·J·W`, `A·M⁻¹·Aᵀ = (1/m_t + 1/m_f)·I₃ ⊕ 0 + Σ G·J⁻¹·Gᵀ` and the rotational
    /// correction is `Θ̈ = W⁻¹·(ω̇ − Ẇ·Θ̇)`, `ω̇ = ω̇_u + J⁻¹·Gᵀ·λ`. One 4×4 Cholesky solve.
    fn accelerations_full_rank(&self, kin: &Kinematics, wrenches: &Wrenches) -> Accelerations {
        let (t, f) = (&kin.tgp, &kin.fp);
        let rows = self.joint_rows(kin);
        // Reciprocals once: eight divisions an evaluation instead of twenty.
        let jinv_t = self.j_t.map(|x| 1.0 / x);
        let jinv_f = self.j_f.map(|x| 1.0 / x);
        let (inv_mt, inv_mf) = (1.0 / self.m_t, 1.0 / self.m_f);
        // Unconstrained accelerations.
        let lin_t = wrenches.tgp.force * inv_mt;
        let lin_f = wrenches.fp.force * inv_mf;
        let wd_t = (wrenches.tgp.torque - t.omega.cross(&self.j_t.component_mul(&t.omega)))
            .component_mul(&jinv_t);
        let wd_f = (wrenches.fp.torque - f.omega.cross(&self.j_f.component_mul(&f.omega)))
            .component_mul(&jinv_f);

        // b − A·a, with the Baumgarte terms.
        let mut rhs = rows.b - rows.g_t * wd_t - rows.g_f * wd_f;
        let dl = lin_t - lin_f;
        let mut c_dot = rows.g_t * t.omega + rows.g_f * f.omega;
        let dv = t.v - f.v;
        for i in 0..3 {
            rhs[i] -= dl[i];
            c_dot[i] += dv[i];
        }
        if self.baumgarte > 0.0 {
            let c = self.constraint(kin);
            let al = self.baumgarte;
            rhs -= c_dot * (2.0 * al) + c * (al * al);
        }

        // S = A·M⁻¹·Aᵀ: G·J⁻¹ scales G's columns; S is symmetric (the upper triangle made,
        // mirrored).
        let scale = |g: &SMatrix<f64, 4, 3>, d: &Vec3| {
            let mut out = *g;
            for j in 0..3 {
                for i in 0..4 {
                    out[(i, j)] *= d[j];
                }
            }
            out
        };
        let gjt = scale(&rows.g_t, &jinv_t);
        let gjf = scale(&rows.g_f, &jinv_f);
        // Column-major 4×3 storage: element (i, k) at 4k + i.
        let (a, b) = (gjt.as_slice(), rows.g_t.as_slice());
        let (c, d) = (gjf.as_slice(), rows.g_f.as_slice());
        let mut s = Matrix4::<f64>::zeros();
        for i in 0..4 {
            for j in i..4 {
                let v = a[i] * b[j] + a[4 + i] * b[4 + j] + a[8 + i] * b[8 + j];
                let w = c[i] * d[j] + c[4 + i] * d[4 + j] + c[8 + i] * d[8 + j];
                s[(i, j)] = v + w;
                s[(j, i)] = v + w;
            }
        }
        let inv_m = inv_mt + inv_mf;
        for i in 0..3 {
            s[(i, i)] += inv_m;
        }
        let lambda = match cholesky4_solve(&s, &rhs) {
            Some(x) => x,
            // A singular Gram matrix means a rank-deficient A: the least-squares multiplier.
            None => pinv4(&s) * rhs,
        };

        let lp = Vec3::new(lambda[0], lambda[1], lambda[2]);
        let omega_dot_t = wd_t + gjt.transpose() * lambda;
        let omega_dot_f = wd_f + gjf.transpose() * lambda;
        let mut qdd = Vec12::zeros();
        qdd.fixed_rows_mut::<3>(0).copy_from(&(lin_t + lp * inv_mt));
        qdd.fixed_rows_mut::<3>(3)
            .copy_from(&(t.w_inv * (omega_dot_t - t.w_dot_rate)));
        qdd.fixed_rows_mut::<3>(6).copy_from(&(lin_f - lp * inv_mf));
        qdd.fixed_rows_mut::<3>(9)
            .copy_from(&(f.w_inv * (omega_dot_f - f.w_dot_rate)));
        Accelerations { qdd, lambda }
    }

    /// Eq. (5) literally: `q̈ = a + M^{-1/2}·(A·M^{-1/2})⁺·(b − A·a)`, with explicit 12×12
    /// matrices and an SVD. Valid for a rank-deficient `A`; slower.
    fn accelerations_pseudoinverse(
        &self,
        state: &State,
        kin: &Kinematics,
        wrenches: &Wrenches,
    ) -> Accelerations {
        let a_u = self.unconstrained(kin, wrenches);
        let (a, mut b) = self.constraint_rows(kin);
        if self.baumgarte > 0.0 {
            let c = self.constraint(kin);
            let c_dot = a * state.qd;
            let al = self.baumgarte;
            b -= c_dot * (2.0 * al) + c * (al * al);
        }
        let rhs = b - a * a_u;
        let m = self.mass_matrix(kin);
        let m_inv_sqrt = block_inverse_sqrt(&m);
        let am = a * m_inv_sqrt;
        let am_pinv = if am.iter().all(|x| x.is_finite()) {
            nalgebra::SVD::try_new(am, true, true, f64::EPSILON, 200)
                .and_then(|svd| svd.pseudo_inverse(1e-12).ok())
        } else {
            None
        }
        .unwrap_or_else(|| SMatrix::<f64, 12, 4>::from_element(f64::NAN));
        let qdd = a_u + m_inv_sqrt * (am_pinv * rhs);
        // Q_c = M^{1/2}·B⁺·(b − A·a) = Aᵀ·λ with λ = (B·Bᵀ)⁺·(b − A·a) = B⁺ᵀ·B⁺·(b − A·a),
        // B = A·M^{-1/2}.
        let lambda = am_pinv.transpose() * (am_pinv * rhs);
        Accelerations { qdd, lambda }
    }

    /// Constraint-force decomposition of a multiplier vector: the joint reaction force on the FP
    /// in the FP frame (`F_f` of the paper), on the TGP in the TGP frame (`F_t`), and the world
    /// torque the joint carries onto the FP about its yaw direction.
    pub fn joint_reaction(&self, kin: &Kinematics, lambda: &Vector4<f64>) -> JointReaction {
        let on_tgp_world = Vec3::new(lambda[0], lambda[1], lambda[2]);
        let torque_on_fp_world = match self.joint_model {
            JointModel::Cardan => {
                let (v, u) = kin.joint_axes();
                u.cross(&v) * lambda[3]
            }
            JointModel::PaperYaw => {
                // Generalised force −λ on ψ_f: the world torque whose ψ-component of Wᵀ·Rᵀ·τ is −λ.
                let b = &kin.fp;
                b.r * (b.w.transpose().try_inverse().unwrap_or_else(Mat3::identity)
                    * Vec3::new(0.0, 0.0, -lambda[3]))
            }
        };
        JointReaction {
            force_on_fp: kin.fp.r.transpose() * (-on_tgp_world),
            force_on_tgp: kin.tgp.r.transpose() * on_tgp_world,
            torque_on_fp_world,
        }
    }
}

impl BodyKinematics {
    /// The Euler yaw angle ψ of the part, rad.
    #[inline]
    fn trig_yaw(&self) -> f64 {
        self.r[(1, 0)].atan2(self.r[(0, 0)])
    }
}

/// `M^{-1/2}` of a block-diagonal mass matrix: translational blocks `m^{-1/2}·I`, rotational
/// blocks through a symmetric eigendecomposition.
fn block_inverse_sqrt(m: &SMatrix<f64, 12, 12>) -> SMatrix<f64, 12, 12> {
    let mut out = SMatrix::<f64, 12, 12>::zeros();
    for o in (0..12).step_by(3) {
        let blk: Mat3 = m.fixed_view::<3, 3>(o, o).into_owned();
        let eig = blk.symmetric_eigen();
        let d = eig
            .eigenvalues
            .map(|x| if x > 0.0 { 1.0 / x.sqrt() } else { 0.0 });
        let s = eig.eigenvectors * Mat3::from_diagonal(&d) * eig.eigenvectors.transpose();
        out.fixed_view_mut::<3, 3>(o, o).copy_from(&s);
    }
    out
}

/// `R·[r]×`, whose columns are `R·(r × e_j)`: with the joint offsets along z only (`r = [0, 0, l]`
/// for this vehicle) two columns of `R` scaled and a zero column, else the general product.
#[inline]
fn r_skew(rot: &Mat3, r: &Vec3) -> Mat3 {
    if r[0] == 0.0 && r[1] == 0.0 {
        let l = r[2];
        let mut m = Mat3::zeros();
        for i in 0..3 {
            m[(i, 0)] = rot[(i, 1)] * l;
            m[(i, 1)] = -(rot[(i, 0)] * l);
        }
        m
    } else {
        rot * skew(r)
    }
}

/// `S·x = b` for a symmetric positive-definite 4×4 `S` by Cholesky (`S = L·Lᵀ`), written out:
/// `None` when `S` is not positive definite (or not finite). As nalgebra's `cholesky().solve()`,
/// without its generic column views.
#[inline]
// The index loops are the factorisation's own formulas.
#[allow(clippy::needless_range_loop)]
fn cholesky4_solve(s: &Matrix4<f64>, b: &Vector4<f64>) -> Option<Vector4<f64>> {
    let mut l = [[0.0f64; 4]; 4];
    for j in 0..4 {
        let mut d = s[(j, j)];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let ljj = d.sqrt();
        l[j][j] = ljj;
        let inv = 1.0 / ljj;
        for i in j + 1..4 {
            let mut v = s[(i, j)];
            for k in 0..j {
                v -= l[i][k] * l[j][k];
            }
            l[i][j] = v * inv;
        }
    }
    // L·y = b, then Lᵀ·x = y.
    let mut y = [0.0f64; 4];
    for i in 0..4 {
        let mut v = b[i];
        for k in 0..i {
            v -= l[i][k] * y[k];
        }
        y[i] = v / l[i][i];
    }
    let mut x = [0.0f64; 4];
    for i in (0..4).rev() {
        let mut v = y[i];
        for k in i + 1..4 {
            v -= l[k][i] * x[k];
        }
        x[i] = v / l[i][i];
    }
    Some(Vector4::new(x[0], x[1], x[2], x[3]))
}

/// Pseudoinverse of a 4×4 matrix; NaN when the input is not finite (an SVD of a non-finite
/// matrix need not terminate, so it is never attempted).
fn pinv4(s: &Matrix4<f64>) -> Matrix4<f64> {
    if !s.iter().all(|x| x.is_finite()) {
        return Matrix4::from_element(f64::NAN);
    }
    nalgebra::SVD::try_new(*s, true, true, f64::EPSILON, 200)
        .and_then(|svd| svd.pseudo_inverse(1e-12).ok())
        .unwrap_or_else(|| Matrix4::from_element(f64::NAN))
}

/// Constraint rows in body-rate form (see [`Model::joint_rows`]).
struct JointRows {
    g_t: SMatrix<f64, 4, 3>,
    g_f: SMatrix<f64, 4, 3>,
    b: Vector4<f64>,
}

/// Force (world frame, at the COM) and torque (body frame) applied to one part.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Force through the COM, world (NED) frame, N.
    pub force: Vec3,
    /// Torque, body frame, N·m.
    pub torque: Vec3,
}

/// Applied wrenches of both parts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrenches {
    /// On the TGP.
    pub tgp: Wrench,
    /// On the FP.
    pub fp: Wrench,
}

impl Wrenches {
    /// The wrench on `part`.
    #[inline]
    pub fn part(&self, part: Part) -> &Wrench {
        match part {
            Part::Tgp => &self.tgp,
            Part::Fp => &self.fp,
        }
    }

    /// Mutable wrench on `part`.
    #[inline]
    pub fn part_mut(&mut self, part: Part) -> &mut Wrench {
        match part {
            Part::Tgp => &mut self.tgp,
            Part::Fp => &mut self.fp,
        }
    }

    /// Gravity on both parts.
    #[inline]
    pub fn add_gravity(&mut self, model: &Model) {
        self.tgp.force[2] += model.m_t * model.gravity;
        self.fp.force[2] += model.m_f * model.gravity;
    }

    /// A world force `f` applied at the body point `r` (body frame, from the COM) of `part`.
    #[inline]
    pub fn add_force_at(&mut self, kin: &Kinematics, part: Part, r: &Vec3, f: &Vec3) {
        let rot = kin.part(part).r;
        let w = self.part_mut(part);
        w.force += f;
        w.torque += r.cross(&(rot.transpose() * f));
    }

    /// A world torque on `part`.
    #[inline]
    pub fn add_world_torque(&mut self, kin: &Kinematics, part: Part, tau: &Vec3) {
        let rot = kin.part(part).r;
        self.part_mut(part).torque += rot.transpose() * tau;
    }

    /// Torques about the joint axes, ON THE FP (`roll` about the TGP x axis, `pitch` about the
    /// FP y axis); the TGP receives the exact opposite.
    #[inline]
    pub fn add_joint_torque(&mut self, kin: &Kinematics, roll: f64, pitch: f64) {
        let (roll_axis, pitch_axis) = kin.joint_axes();
        let tau = roll_axis * roll + pitch_axis * pitch;
        self.add_world_torque(kin, Part::Fp, &tau);
        self.add_world_torque(kin, Part::Tgp, &(-tau));
    }

    /// Rotor thrusts `f` (N, along TGP −z) at quad-X hubs `d = arm/√2` and their yaw reactions
    /// `k_m·f_i·s_i`, `s = (+1, +1, −1, −1)` (PX4 numbering, `shared/T3-MODEL.md`).
    #[inline]
    pub fn add_rotors(&mut self, kin: &Kinematics, arm: f64, k_m: f64, f: &[f64; 4]) {
        let d = arm * std::f64::consts::FRAC_1_SQRT_2;
        let total = f[0] + f[1] + f[2] + f[3];
        let tau = Vec3::new(
            d * (-f[0] + f[1] + f[2] - f[3]),
            d * (f[0] - f[1] + f[2] - f[3]),
            k_m * (f[0] + f[1] - f[2] - f[3]),
        );
        self.tgp.force += kin.tgp.r.column(2) * (-total);
        self.tgp.torque += tau;
    }
}

/// Constrained accelerations and the constraint multipliers of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Accelerations {
    /// `q̈`.
    pub qdd: Vec12,
    /// Multipliers `λ` with `Q_c = Aᵀ·λ`: the first three are the world force the joint applies
    /// to the TGP, the fourth the rotational constraint's.
    pub lambda: Vector4<f64>,
}

/// The forces the joint transmits.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointReaction {
    /// Joint force on the FP, FP frame, N (`F_f`, paper eq. 15).
    pub force_on_fp: Vec3,
    /// Joint force on the TGP, TGP frame, N (`F_t`, paper eq. 13).
    pub force_on_tgp: Vec3,
    /// Torque the joint's rotational constraint applies to the FP, world frame, N·m.
    pub torque_on_fp_world: Vec3,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_written_out_cholesky_solves_as_nalgebras() {
        let a = Matrix4::new(
            4.0, 1.0, 0.5, 0.2, 1.0, 3.0, 0.3, 0.1, 0.5, 0.3, 2.0, 0.4, 0.2, 0.1, 0.4, 1.5,
        );
        let b = Vector4::new(1.0, -2.0, 0.5, 3.0);
        let x = cholesky4_solve(&a, &b).expect("positive definite");
        let y = a.cholesky().expect("positive definite").solve(&b);
        assert!((x - y).amax() < 1e-14, "{x} vs {y}");
        assert!((a * x - b).amax() < 1e-14);
        // Not positive definite, not finite: refused (the pseudoinverse takes over).
        let mut n = a;
        n[(2, 2)] = -1.0;
        assert!(cholesky4_solve(&n, &b).is_none());
        n[(2, 2)] = f64::NAN;
        assert!(cholesky4_solve(&n, &b).is_none());
    }
}
