//! The servo–linkage mechanism of the paper's Fig. 3–4: two servo horns on the fuselage, each
//! joined by a tie rod to an attach point on the TGP.
//!
//! Geometry, in the FP frame with its origin at the joint centre `O_u` (FRD):
//! - attach points fixed in the TGP, from `O_u`: `A_pitch = [L, 0, −l_ut]` (servo 1, in front of
//!   the TGP COM) and `A_roll = [0, L, −l_ut]` (servo 2, to its right); in the FP frame
//!   `A = Ry(pitch)·Rx(roll)·A_tgp`;
//! - servo 1 turns about the FP y axis: horn tip `H_pitch = S_pitch + h·[cos β₁, 0, −sin β₁]`;
//!   servo 2 about the FP x axis: `H_roll = S_roll + h·[0, cos β₂, sin β₂]`; the shafts sit where
//!   a level TGP puts each tie rod vertical under its attach point with the horn horizontal
//!   (`β = 0` ↔ joint at centre);
//! - each tie rod holds `|H − A| = l`.
//!
//! Positive `β₁` raises the front of the TGP (positive relative pitch), positive `β₂` lowers its
//! right side (positive relative roll); near the centre `d(angle)/dβ ≈ h/L`, and each servo moves
//! the other axis only to second order — the near-linear, weakly coupled map of Fig. 4.
//!
//! Shaft torques `τ_β` and joint torques `Q` (generalised forces on the Cardan angles) are
//! related by virtual work through the Jacobian `J = ∂(roll, pitch)/∂(β_roll, β_pitch)`:
//! `Q = J⁻ᵀ·τ_β`.

use nalgebra::{Matrix2, Vector2};

use crate::math::Vec3;

/// Why a linkage configuration cannot be solved.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LinkageError {
    /// The tie rod cannot reach: no servo angle gives these joint angles.
    #[error("joint angles (roll {roll:.4}, pitch {pitch:.4}) rad are out of the linkage's reach")]
    OutOfReach {
        /// Relative roll, rad.
        roll: f64,
        /// Relative pitch, rad.
        pitch: f64,
    },
    /// The forward map did not converge (servo angles beyond the mechanism's range).
    #[error("servo angles (roll {roll:.4}, pitch {pitch:.4}) rad have no joint solution")]
    NoSolution {
        /// Roll servo angle, rad.
        roll: f64,
        /// Pitch servo angle, rad.
        pitch: f64,
    },
}

/// The error for joint angles out of the linkage's reach.
fn out_of_reach(joint: Pair) -> LinkageError {
    LinkageError::OutOfReach {
        roll: joint[0],
        pitch: joint[1],
    }
}

/// The two-servo linkage.
#[derive(Debug, Clone, PartialEq)]
pub struct Linkage {
    h: f64,
    l: f64,
    a_roll_tgp: Vec3,
    a_pitch_tgp: Vec3,
    s_roll: Vec3,
    s_pitch: Vec3,
}

/// A pair of values in (roll, pitch) order: servo angles, joint angles or torques.
pub type Pair = Vector2<f64>;

/// The joint's rotations `R_y(pitch)`, `R_x(roll)` and their derivatives, applied in closed form
/// (each is a rotation about one axis: four or six products a vector, not nine).
struct JointTrig {
    sr: f64,
    cr: f64,
    sp: f64,
    cp: f64,
}

impl JointTrig {
    /// `R_x(roll)·v`.
    #[inline]
    fn rx(&self, v: &Vec3) -> Vec3 {
        Vec3::new(
            v[0],
            self.cr * v[1] - self.sr * v[2],
            self.sr * v[1] + self.cr * v[2],
        )
    }
    /// `∂R_x/∂roll·v`.
    #[inline]
    fn drx(&self, v: &Vec3) -> Vec3 {
        Vec3::new(
            0.0,
            -self.sr * v[1] - self.cr * v[2],
            self.cr * v[1] - self.sr * v[2],
        )
    }
    /// `R_y(pitch)·v`.
    #[inline]
    fn ry(&self, v: &Vec3) -> Vec3 {
        Vec3::new(
            self.cp * v[0] + self.sp * v[2],
            v[1],
            -self.sp * v[0] + self.cp * v[2],
        )
    }
    /// `∂R_y/∂pitch·v`.
    #[inline]
    fn dry(&self, v: &Vec3) -> Vec3 {
        Vec3::new(
            -self.sp * v[0] + self.cp * v[2],
            0.0,
            -self.cp * v[0] - self.sp * v[2],
        )
    }
}

impl JointTrig {
    #[inline]
    fn new(joint: &Pair) -> Self {
        let (sr, cr) = joint[0].sin_cos();
        let (sp, cp) = joint[1].sin_cos();
        Self::from_sin_cos([sr, cr], [sp, cp])
    }

    /// From the sines and cosines of roll and pitch.
    #[inline]
    fn from_sin_cos([sr, cr]: [f64; 2], [sp, cp]: [f64; 2]) -> Self {
        Self { sr, cr, sp, cp }
    }
}

/// A horn's angle, as its sine and cosine (the angle itself is one `atan2` away, taken only
/// where it is needed).
#[derive(Debug, Clone, Copy, Default)]
struct Horn {
    sin: f64,
    cos: f64,
}

impl Horn {
    #[inline]
    fn beta(&self) -> f64 {
        self.sin.atan2(self.cos)
    }
}

/// The servo horns' angles where the linkage was solved (as sines and cosines: see
/// [`Linkage::solve_at`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct HornAngles([Horn; 2]);

impl HornAngles {
    /// The servo angles (β_roll, β_pitch), rad.
    #[inline]
    pub fn beta(&self) -> Pair {
        Pair::new(self.0[0].beta(), self.0[1].beta())
    }
}

impl Linkage {
    /// The linkage of a vehicle description.
    pub fn from_vehicle(v: &t3_config::Vehicle) -> Self {
        Self::new(
            v.linkage.horn,
            v.linkage.tie_rod,
            v.linkage.attach_radius,
            v.tgp.joint_offset,
        )
    }

    /// A linkage with horn `h`, tie rod `l`, attach radius `L` and TGP joint offset `l_ut`, m.
    pub fn new(h: f64, l: f64, attach_radius: f64, l_ut: f64) -> Self {
        let a_pitch_tgp = Vec3::new(attach_radius, 0.0, -l_ut);
        let a_roll_tgp = Vec3::new(0.0, attach_radius, -l_ut);
        Self {
            h,
            l,
            s_pitch: a_pitch_tgp + Vec3::new(-h, 0.0, l),
            s_roll: a_roll_tgp + Vec3::new(0.0, -h, l),
            a_roll_tgp,
            a_pitch_tgp,
        }
    }

    #[inline]
    fn horn_dirs(servo: usize) -> (Vec3, Vec3) {
        // e(β) = a·cos β + b·sin β
        if servo == 0 {
            (Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 0.0, 1.0)) // roll servo, about FP x
        } else {
            (Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, -1.0)) // pitch servo, about FP y
        }
    }

    #[inline]
    fn shaft(&self, servo: usize) -> Vec3 {
        if servo == 0 {
            self.s_roll
        } else {
            self.s_pitch
        }
    }

    #[inline]
    fn attach_tgp(&self, servo: usize) -> Vec3 {
        if servo == 0 {
            self.a_roll_tgp
        } else {
            self.a_pitch_tgp
        }
    }

    /// Joint angles (roll, pitch) → servo angles (β_roll, β_pitch), closed form: each horn tip
    /// lies on a circle that meets the sphere of radius `l` about its attach point.
    pub fn inverse(&self, joint: &Pair) -> Result<Pair, LinkageError> {
        let horns = self
            .solve(&JointTrig::new(joint))
            .ok_or_else(|| out_of_reach(*joint))?;
        Ok(HornAngles(horns).beta())
    }

    /// [`inverse`](Self::inverse) and [`jacobian`](Self::jacobian) at once, as the simulator
    /// needs them at every evaluation: the trigonometry of the joint and of the horns is computed
    /// once for both (the horns' sine and cosine follow from the closed form, no `sin_cos`).
    pub fn inverse_and_jacobian(&self, joint: &Pair) -> Result<(Pair, Matrix2<f64>), LinkageError> {
        let (horns, jac) = self
            .solve_with_jacobian(&JointTrig::new(joint))
            .ok_or_else(|| out_of_reach(*joint))?;
        Ok((horns.beta(), jac))
    }

    /// The Jacobian of [`inverse_and_jacobian`](Self::inverse_and_jacobian) alone (the servo
    /// angles are not taken: no `atan2`), for a controller mapping joint torques to shafts.
    pub fn jacobian_at_joint(&self, joint: &Pair) -> Result<Matrix2<f64>, LinkageError> {
        self.solve_with_jacobian(&JointTrig::new(joint))
            .map(|(_, jac)| jac)
            .ok_or_else(|| out_of_reach(*joint))
    }

    /// The horns' angles and the Jacobian `∂(roll, pitch)/∂(β_roll, β_pitch)` at the joint angles
    /// given by their sines and cosines (`[sin, cos]` of roll, then of pitch) — what the simulator
    /// needs at every evaluation, without one trigonometric call: the joint's from the relative
    /// rotation, the horns' from the closed form (the angles are taken only to name the
    /// configuration in an error).
    pub fn solve_at(
        &self,
        roll: [f64; 2],
        pitch: [f64; 2],
    ) -> Result<(HornAngles, Matrix2<f64>), LinkageError> {
        self.solve_with_jacobian(&JointTrig::from_sin_cos(roll, pitch))
            .ok_or_else(|| {
                out_of_reach(Pair::new(roll[0].atan2(roll[1]), pitch[0].atan2(pitch[1])))
            })
    }

    /// The horns' angles and the inverse Jacobian `∂(β_roll, β_pitch)/∂(roll, pitch)` at the
    /// joint angles given by their sines and cosines — what the simulator maps joint rates to
    /// shaft rates and shaft torques to joint torques with. Straight from the residuals'
    /// derivatives: `J⁻¹ = −(∂g/∂β)⁻¹·∂g/∂x` with `∂g/∂β` diagonal (each residual has its own
    /// horn), so no 2×2 inverse (`J` itself is `−(∂g/∂x)⁻¹·∂g/∂β`, and its inverse was taken
    /// again). `None` beyond the linkage's reach; `Some((horns, None))` where `J` is singular.
    pub fn solve_inverse_at(
        &self,
        roll: [f64; 2],
        pitch: [f64; 2],
    ) -> Option<(HornAngles, Option<Matrix2<f64>>)> {
        let trig = JointTrig::from_sin_cos(roll, pitch);
        let horns = self.solve(&trig)?;
        let (_, dg_dbeta, dg_dx) = self.residual_at(&trig, &horns);
        let (d0, d1) = (dg_dbeta[(0, 0)], dg_dbeta[(1, 1)]);
        let det = dg_dx[(0, 0)] * dg_dx[(1, 1)] - dg_dx[(0, 1)] * dg_dx[(1, 0)];
        let inv = (d0 != 0.0 && d1 != 0.0 && det != 0.0).then(|| {
            let (k0, k1) = (-1.0 / d0, -1.0 / d1);
            Matrix2::new(
                dg_dx[(0, 0)] * k0,
                dg_dx[(0, 1)] * k0,
                dg_dx[(1, 0)] * k1,
                dg_dx[(1, 1)] * k1,
            )
        });
        Some((HornAngles(horns), inv))
    }

    /// [`solve`](Self::solve) and the Jacobian there.
    fn solve_with_jacobian(&self, trig: &JointTrig) -> Option<(HornAngles, Matrix2<f64>)> {
        let horns = self.solve(trig)?;
        let (_, dg_dbeta, dg_dx) = self.residual_at(trig, &horns);
        let jac = -(dg_dx.try_inverse().unwrap_or_else(Matrix2::zeros)) * dg_dbeta;
        Some((HornAngles(horns), jac))
    }

    /// The horns where the joint is at `trig`; `None` beyond the linkage's reach.
    fn solve(&self, trig: &JointTrig) -> Option<[Horn; 2]> {
        let mut horns = [Horn::default(); 2];
        for (servo, horn) in horns.iter_mut().enumerate() {
            let d = self.shaft(servo) - trig.ry(&trig.rx(&self.attach_tgp(servo)));
            let (a, b) = Self::horn_dirs(servo);
            // |d + h·e(β)|² = l²  ⇒  e(β)·d = k
            let k = (self.l * self.l - self.h * self.h - d.norm_squared()) / (2.0 * self.h);
            let (p, q) = (a.dot(&d), b.dot(&d));
            let r = (p * p + q * q).sqrt(); // p, q are lengths of the linkage: no overflow
            if r.is_nan() || r <= 0.0 || (k / r).abs() > 1.0 || !k.is_finite() {
                return None;
            }
            // The solutions are β = γ ± δ with γ = atan2(q, p) and δ = acos(k/r); the one nearer
            // zero (the larger cosine) is the mechanism's. Only their sines and cosines are
            // needed: cos γ = p/r, sin γ = q/r, cos δ = k/r, sin δ ≥ 0.
            let (cg, sg, cd) = (p / r, q / r, k / r);
            let sd = (1.0 - cd * cd).max(0.0).sqrt();
            let plus = Horn {
                sin: sg * cd + cg * sd,
                cos: cg * cd - sg * sd,
            };
            let minus = Horn {
                sin: sg * cd - cg * sd,
                cos: cg * cd + sg * sd,
            };
            *horn = if plus.cos >= minus.cos { plus } else { minus };
        }
        Some(horns)
    }

    /// Residuals `|H − A|² − l²` and their derivatives with respect to servo and joint angles.
    fn residual(&self, beta: &Pair, joint: &Pair) -> (Pair, Matrix2<f64>, Matrix2<f64>) {
        self.residual_at(&JointTrig::new(joint), &Self::horns(beta))
    }

    fn horns(beta: &Pair) -> [Horn; 2] {
        [0, 1].map(|i| {
            let (sin, cos) = beta[i].sin_cos();
            Horn { sin, cos }
        })
    }

    fn residual_at(&self, t: &JointTrig, horns: &[Horn; 2]) -> (Pair, Matrix2<f64>, Matrix2<f64>) {
        let mut g = Pair::zeros();
        let mut dg_dbeta = Matrix2::zeros();
        let mut dg_dx = Matrix2::zeros();
        for (servo, horn) in horns.iter().enumerate() {
            let a_t = self.attach_tgp(servo);
            let (a, b) = Self::horn_dirs(servo);
            let (s, c) = (horn.sin, horn.cos);
            let hpt = self.shaft(servo) + (a * c + b * s) * self.h;
            let rx_a = t.rx(&a_t);
            let att = t.ry(&rx_a);
            let e = hpt - att;
            g[servo] = e.norm_squared() - self.l * self.l;
            dg_dbeta[(servo, servo)] = 2.0 * e.dot(&((b * c - a * s) * self.h));
            dg_dx[(servo, 0)] = -2.0 * e.dot(&t.ry(&t.drx(&a_t)));
            dg_dx[(servo, 1)] = -2.0 * e.dot(&t.dry(&rx_a));
        }
        (g, dg_dbeta, dg_dx)
    }

    /// Servo angles (β_roll, β_pitch) → joint angles (roll, pitch), by Newton's method from the
    /// linear estimate.
    pub fn forward(&self, beta: &Pair) -> Result<Pair, LinkageError> {
        let gain = self.h / self.a_roll_tgp[1];
        self.forward_from(beta, &(beta * gain))
    }

    /// [`forward`](Self::forward) from an initial guess of the joint angles (the last solution,
    /// when tracking a moving linkage: two or three Newton steps instead of five or six).
    pub fn forward_from(&self, beta: &Pair, guess: &Pair) -> Result<Pair, LinkageError> {
        let mut x = if guess.iter().all(|v| v.is_finite()) {
            *guess
        } else {
            Pair::zeros()
        };
        let horns = Self::horns(beta);
        let no_solution = LinkageError::NoSolution {
            roll: beta[0],
            pitch: beta[1],
        };
        for _ in 0..30 {
            let (g, _, dg_dx) = self.residual_at(&JointTrig::new(&x), &horns);
            let step = dg_dx.try_inverse().map(|inv| inv * g).ok_or(no_solution)?;
            x -= step;
            if !x.iter().all(|v| v.is_finite()) || x.amax() > 1.5 {
                break;
            }
            // Newton converges quadratically: after a step this small the next would be below
            // the rounding of x.
            if step.amax() < 1e-10 {
                return Ok(x);
            }
        }
        let (g, _, _) = self.residual_at(&JointTrig::new(&x), &horns);
        if g.amax() < 1e-12 * self.l * self.l && x.amax() <= 1.5 {
            Ok(x)
        } else {
            Err(no_solution)
        }
    }

    /// The Jacobian `∂(roll, pitch)/∂(β_roll, β_pitch)` at a configuration.
    pub fn jacobian(&self, beta: &Pair, joint: &Pair) -> Matrix2<f64> {
        let (_, dg_dbeta, dg_dx) = self.residual(beta, joint);
        -(dg_dx.try_inverse().unwrap_or_else(Matrix2::zeros)) * dg_dbeta
    }

    /// Joint generalised torques `Q = J⁻ᵀ·τ_β` of servo shaft torques `τ_β` (virtual work).
    pub fn joint_torque(&self, jacobian: &Matrix2<f64>, shaft_torque: &Pair) -> Pair {
        jacobian
            .transpose()
            .try_inverse()
            .map(|m| m * shaft_torque)
            .unwrap_or_else(Pair::zeros)
    }

    /// Linearity of the servo → joint map over `±range` rad of one servo with the other at zero:
    /// the worst deviation from the straight line through the origin with the central slope, and
    /// the worst cross-coupling (motion of the other joint angle), both in rad.
    pub fn linearity(&self, range: f64, samples: usize) -> Result<LinearityReport, LinkageError> {
        let mut rep = LinearityReport::default();
        let slope_h = 1e-6;
        for servo in 0..2 {
            let mut unit = Pair::zeros();
            unit[servo] = slope_h;
            let slope =
                (self.forward(&unit)?[servo] - self.forward(&(-unit))?[servo]) / (2.0 * slope_h);
            rep.slope[servo] = slope;
            for i in 0..=samples {
                let b = -range + 2.0 * range * i as f64 / samples as f64;
                let mut beta = Pair::zeros();
                beta[servo] = b;
                let x = self.forward(&beta)?;
                rep.max_deviation[servo] =
                    rep.max_deviation[servo].max((x[servo] - slope * b).abs());
                rep.max_cross_coupling[servo] =
                    rep.max_cross_coupling[servo].max(x[1 - servo].abs());
            }
        }
        Ok(rep)
    }
}

/// Linearity of the linkage map (see [`Linkage::linearity`]); index 0 roll, 1 pitch.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LinearityReport {
    /// Central slope d(joint)/d(servo), rad/rad.
    pub slope: [f64; 2],
    /// Worst deviation of the joint angle from the central-slope line, rad.
    pub max_deviation: [f64; 2],
    /// Worst motion of the other joint angle, rad.
    pub max_cross_coupling: [f64; 2],
}

#[cfg(test)]
mod tests {
    use super::*;

    fn linkage() -> Linkage {
        Linkage::from_vehicle(&t3_config::Vehicle::default())
    }

    #[test]
    fn forward_of_inverse_is_the_identity_over_the_travel() {
        let lk = linkage();
        let travel = 30f64.to_radians();
        let mut worst = 0.0f64;
        for i in 0..=20 {
            for j in 0..=20 {
                let x = Pair::new(
                    -travel + travel * i as f64 / 10.0,
                    -travel + travel * j as f64 / 10.0,
                );
                let beta = lk.inverse(&x).unwrap();
                let back = lk.forward(&beta).unwrap();
                worst = worst.max((back - x).amax());
            }
        }
        assert!(worst < 1e-12, "forward∘inverse error {worst:e} rad");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let lk = linkage();
        for (r, p) in [(0.0, 0.0), (0.3, -0.2), (-0.45, 0.4), (0.1, 0.5)] {
            let x = Pair::new(r, p);
            let beta = lk.inverse(&x).unwrap();
            let j = lk.jacobian(&beta, &x);
            let h = 1e-6;
            for k in 0..2 {
                let mut db = Pair::zeros();
                db[k] = h;
                let col = (lk.forward(&(beta + db)).unwrap() - lk.forward(&(beta - db)).unwrap())
                    / (2.0 * h);
                assert!(
                    (col - j.column(k)).amax() < 1e-8,
                    "at {x:?}: column {k} {col:?} vs {:?}",
                    j.column(k)
                );
            }
            // The combined form gives the same servo angles and Jacobian.
            let (beta2, j2) = lk.inverse_and_jacobian(&x).unwrap();
            assert_eq!(beta2, beta, "at {x:?}");
            assert!((j2 - j).amax() < 1e-12, "at {x:?}: {j2} vs {j}");
            // The inverse Jacobian straight from the residuals is J's inverse, and the horns
            // are those of the Jacobian's solve.
            let sc = |a: f64| [a.sin(), a.cos()];
            let (horns, inv) = lk.solve_inverse_at(sc(r), sc(p)).unwrap();
            let (horns_j, j3) = lk.solve_at(sc(r), sc(p)).unwrap();
            assert_eq!(horns.beta(), horns_j.beta());
            let inv = inv.unwrap();
            assert!(
                (inv * j3 - Matrix2::identity()).amax() < 1e-12,
                "at {x:?}: {inv} is not the inverse of {j3}"
            );
        }
    }

    #[test]
    fn servo_to_joint_map_is_monotone_and_near_linear() {
        let lk = linkage();
        let range = 60f64.to_radians();
        for servo in 0..2 {
            let mut last = f64::NEG_INFINITY;
            for i in 0..=240 {
                let mut beta = Pair::zeros();
                beta[servo] = -range + 2.0 * range * i as f64 / 240.0;
                // also with the other servo displaced: monotone everywhere in the travel
                for other in [-0.5, 0.0, 0.5] {
                    beta[1 - servo] = other;
                    let _ = lk.forward(&beta).unwrap();
                }
                beta[1 - servo] = 0.0;
                let x = lk.forward(&beta).unwrap()[servo];
                assert!(
                    x > last,
                    "servo {servo} not monotone at β = {}",
                    beta[servo]
                );
                last = x;
            }
        }
        let rep = lk.linearity(range, 120).unwrap();
        println!(
            "linkage over ±60° of servo: slope {:?}, linearity error {:.2?}°, cross-coupling {:.2?}°",
            rep.slope,
            rep.max_deviation.map(f64::to_degrees),
            rep.max_cross_coupling.map(f64::to_degrees)
        );
        for k in 0..2 {
            assert!(
                (rep.slope[k] - 0.5).abs() < 0.05,
                "slope {k} = {}",
                rep.slope[k]
            );
            // near-linear: within 8 % of the end-point angle; weakly coupled: below 2° at ±30°
            assert!(
                rep.max_deviation[k] < 0.08 * rep.slope[k] * range,
                "{rep:?}"
            );
            assert!(rep.max_cross_coupling[k] < 2f64.to_radians(), "{rep:?}");
        }
    }

    #[test]
    fn torque_map_is_virtual_work() {
        let lk = linkage();
        let x = Pair::new(0.2, -0.3);
        let beta = lk.inverse(&x).unwrap();
        let j = lk.jacobian(&beta, &x);
        let tau = Pair::new(0.7, -0.4);
        let q = lk.joint_torque(&j, &tau);
        // τ_β·δβ = Q·δx for any δβ, δx = J·δβ
        for db in [
            Pair::new(1.0, 0.0),
            Pair::new(0.0, 1.0),
            Pair::new(0.3, -0.8),
        ] {
            assert!((tau.dot(&db) - q.dot(&(j * db))).abs() < 1e-12);
        }
    }

    #[test]
    fn out_of_reach_is_an_error_not_a_panic() {
        let lk = linkage();
        assert!(lk.inverse(&Pair::new(0.0, 2.5)).is_err());
        assert!(lk.inverse(&Pair::new(f64::NAN, 0.0)).is_err());
        assert!(lk.forward(&Pair::new(3.0, 3.0)).is_err());
    }
}
