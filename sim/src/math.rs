//! Rotations and the Euler-rate map, ZYX convention (`shared/T3-MODEL.md`).
//!
//! `R = Rz(ψ)·Ry(θ)·Rx(φ)` maps body to world; body rates `ω = W(Θ)·Θ̇`.

use nalgebra::{Matrix3, Vector3};

/// A 3-vector of f64.
pub type Vec3 = Vector3<f64>;
/// A 3×3 matrix of f64.
pub type Mat3 = Matrix3<f64>;

/// Sines and cosines of one set of ZYX Euler angles, computed once and shared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EulerTrig {
    sphi: f64,
    cphi: f64,
    sth: f64,
    cth: f64,
    spsi: f64,
    cpsi: f64,
}

/// The largest angle step [`EulerTrig::near`] takes by its series, rad (20 rad/s over a 1 ms
/// step; faster, `sin_cos`).
pub const NEAR_LIMIT: f64 = 0.02;

impl EulerTrig {
    /// From `[φ, θ, ψ]`, rad.
    #[inline]
    pub fn new(euler: &Vec3) -> Self {
        let (sphi, cphi) = euler[0].sin_cos();
        let (sth, cth) = euler[1].sin_cos();
        let (spsi, cpsi) = euler[2].sin_cos();
        Self {
            sphi,
            cphi,
            sth,
            cth,
            spsi,
            cpsi,
        }
    }

    /// The trigonometry of `[φ, θ, ψ] + δ` from that of `[φ, θ, ψ]` (`self`) by the angle-sum
    /// identities, the sine and cosine of each small `δ` by their series — no trigonometric
    /// call for an RK4 stage, whose angles are the step's plus a little. Agrees with
    /// [`EulerTrig::new`] to a few units in the last place; a `δ` over [`NEAR_LIMIT`] is
    /// computed with `sin_cos` of the whole angle (`euler`, the angles themselves).
    #[inline]
    pub fn near(&self, euler: &Vec3, delta: &Vec3) -> Self {
        if delta.iter().any(|d| d.is_nan() || d.abs() > NEAR_LIMIT) {
            return Self::new(euler);
        }
        let add = |s: f64, c: f64, d: f64| {
            // sin δ to δ⁷ and cos δ − 1 to δ⁸: the next terms are below 2e-21 for
            // |δ| ≤ NEAR_LIMIT, a thousandth of a unit in the last place.
            let d2 = d * d;
            let sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0))));
            let cd_m1 = -d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0 - d2 * (1.0 / 40320.0))));
            // sin(a + δ) = s·cos δ + c·sin δ, with cos δ = 1 + (cos δ − 1) for precision.
            (s + (s * cd_m1 + c * sd), c + (c * cd_m1 - s * sd))
        };
        let (sphi, cphi) = add(self.sphi, self.cphi, delta[0]);
        let (sth, cth) = add(self.sth, self.cth, delta[1]);
        let (spsi, cpsi) = add(self.spsi, self.cpsi, delta[2]);
        Self {
            sphi,
            cphi,
            sth,
            cth,
            spsi,
            cpsi,
        }
    }

    /// Body-to-world rotation `Rz(ψ)·Ry(θ)·Rx(φ)`.
    #[inline]
    pub fn rotation(&self) -> Mat3 {
        let Self {
            sphi,
            cphi,
            sth,
            cth,
            spsi,
            cpsi,
        } = *self;
        Mat3::new(
            cpsi * cth,
            cpsi * sth * sphi - spsi * cphi,
            cpsi * sth * cphi + spsi * sphi,
            spsi * cth,
            spsi * sth * sphi + cpsi * cphi,
            spsi * sth * cphi - cpsi * sphi,
            -sth,
            cth * sphi,
            cth * cphi,
        )
    }

    /// The Euler-rate map `W`: `ω_body = W·Θ̇`.
    #[inline]
    pub fn w(&self) -> Mat3 {
        let Self {
            sphi,
            cphi,
            sth,
            cth,
            ..
        } = *self;
        Mat3::new(
            1.0,
            0.0,
            -sth,
            0.0,
            cphi,
            sphi * cth,
            0.0,
            -sphi,
            cphi * cth,
        )
    }

    /// `W⁻¹`: `Θ̇ = W⁻¹·ω_body` (singular at θ = ±90°).
    #[inline]
    pub fn w_inv(&self) -> Mat3 {
        let Self {
            sphi,
            cphi,
            sth,
            cth,
            ..
        } = *self;
        // One division (1/cos θ) instead of three.
        let sec = 1.0 / cth;
        let tth = sth * sec;
        Mat3::new(
            1.0,
            sphi * tth,
            cphi * tth,
            0.0,
            cphi,
            -sphi,
            0.0,
            sphi * sec,
            cphi * sec,
        )
    }

    /// `Ẇ·Θ̇`, the rate-product term of `ω̇ = W·Θ̈ + Ẇ·Θ̇`.
    #[inline]
    pub fn w_dot_times_rate(&self, rate: &Vec3) -> Vec3 {
        let Self {
            sphi,
            cphi,
            sth,
            cth,
            ..
        } = *self;
        let (dphi, dth, dpsi) = (rate[0], rate[1], rate[2]);
        Vec3::new(
            -cth * dth * dpsi,
            -sphi * dphi * dth + (cphi * cth * dphi - sphi * sth * dth) * dpsi,
            -cphi * dphi * dth + (-sphi * cth * dphi - cphi * sth * dth) * dpsi,
        )
    }
}

/// Body-to-world rotation of ZYX Euler angles `[φ, θ, ψ]`.
pub fn rotation_zyx(euler: &Vec3) -> Mat3 {
    EulerTrig::new(euler).rotation()
}

/// ZYX Euler angles `[φ, θ, ψ]` of a rotation matrix (θ in [−90°, 90°]).
pub fn euler_zyx(r: &Mat3) -> Vec3 {
    let sth = (-r[(2, 0)]).clamp(-1.0, 1.0);
    Vec3::new(
        r[(2, 1)].atan2(r[(2, 2)]),
        sth.asin(),
        r[(1, 0)].atan2(r[(0, 0)]),
    )
}

/// Rotation about x by `a`, rad.
pub fn rot_x(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Rotation about y by `a`, rad.
pub fn rot_y(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    Mat3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// The cross-product matrix `[v]×`: `[v]×·u = v × u`.
#[inline]
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

/// Cardan joint angles `(roll, pitch)` of the relative rotation `R_rel = R_fᵀ·R_t = Ry(pitch)·Rx(roll)`.
#[inline]
pub fn cardan_angles(r_rel: &Mat3) -> (f64, f64) {
    let roll = (-r_rel[(1, 2)]).atan2(r_rel[(1, 1)]);
    let pitch = (-r_rel[(2, 0)]).atan2(r_rel[(0, 0)]);
    (roll, pitch)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_agrees_with_sin_cos_to_a_few_units_in_the_last_place() {
        let mut worst: f64 = 0.0;
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..20_000 {
            let e = Vec3::new(next() * 3.0, next() * 1.5, next() * 3.0);
            let d = Vec3::new(next(), next(), next()) * NEAR_LIMIT;
            let a = EulerTrig::new(&e).near(&(e + d), &d);
            let b = EulerTrig::new(&(e + d));
            for (u, v) in [
                (a.sphi, b.sphi),
                (a.cphi, b.cphi),
                (a.sth, b.sth),
                (a.cth, b.cth),
                (a.spsi, b.spsi),
                (a.cpsi, b.cpsi),
            ] {
                worst = worst.max((u - v).abs());
            }
        }
        // Both are within an ulp or two of the exact value (e + d itself is rounded).
        assert!(worst < 2e-15, "worst difference {worst:e}");
        // A step over the limit is taken whole.
        let e = Vec3::new(0.1, 0.2, 0.3);
        let d = Vec3::new(0.5, 0.0, 0.0);
        assert_eq!(
            EulerTrig::new(&e).near(&(e + d), &d),
            EulerTrig::new(&(e + d))
        );
    }

    #[test]
    fn rotation_matches_the_product_of_elementary_rotations() {
        let e = Vec3::new(0.3, -0.4, 1.1);
        let rz = {
            let (s, c) = e[2].sin_cos();
            Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
        };
        let r = rz * rot_y(e[1]) * rot_x(e[0]);
        assert!((rotation_zyx(&e) - r).norm() < 1e-15);
        assert!((euler_zyx(&r) - e).norm() < 1e-14);
    }

    #[test]
    fn w_maps_euler_rates_to_body_rates() {
        // ω_body from the finite difference of R: [ω]× = Rᵀ·Ṙ.
        let e = Vec3::new(0.2, 0.5, -0.7);
        let de = Vec3::new(0.3, -0.8, 0.5);
        let h = 1e-6;
        let rdot = (rotation_zyx(&(e + de * h)) - rotation_zyx(&(e - de * h))) / (2.0 * h);
        let wx = rotation_zyx(&e).transpose() * rdot;
        let omega = Vec3::new(wx[(2, 1)], wx[(0, 2)], wx[(1, 0)]);
        let t = EulerTrig::new(&e);
        assert!((t.w() * de - omega).norm() < 1e-9);
        assert!((t.w_inv() * t.w() - Mat3::identity()).norm() < 1e-14);
        // Ẇ·Θ̇ against a finite difference of W along the motion.
        let wd =
            (EulerTrig::new(&(e + de * h)).w() - EulerTrig::new(&(e - de * h)).w()) / (2.0 * h);
        assert!((t.w_dot_times_rate(&de) - wd * de).norm() < 1e-9);
    }

    #[test]
    fn cardan_angles_invert_ry_rx() {
        let r = rot_y(-0.35) * rot_x(0.2);
        let (roll, pitch) = cardan_angles(&r);
        assert!((roll - 0.2).abs() < 1e-15 && (pitch + 0.35).abs() < 1e-15);
    }
}
