//! The straight move every automatic mode flies: a [`Leg`] from one point to another with a
//! trapezoidal speed profile, joined without a jump to the motion the setpoint already has, and
//! the braking distance a stop needs.

use super::V3;

/// Acceleration of a leg's profile, m/s².
pub(super) const ACCEL: f64 = 1.5;
/// Largest climb rate of a leg (and of the sticks), m/s.
pub(super) const VZ_UP: f64 = 1.5;
/// Largest descent rate of a leg (and of the sticks), m/s.
pub(super) const VZ_DOWN: f64 = 1.0;
/// Largest extra acceleration of the blend that carries the setpoint's velocity into a new
/// leg, m/s².
pub(super) const BLEND_ACCEL: f64 = 2.0;

/// A straight move from `from` to `to` with a trapezoidal speed profile: it starts at `v0` and
/// ends at `v1` along the line (zero for a stop; more when the next leg carries on, so a
/// pass-through waypoint is not a stop).
///
/// A leg that starts while the setpoint moves across it (a corner, a new target in flight) carries
/// the difference `Δv` between the setpoint's velocity and the profile's through a blend
/// `e(t) = Δv·t·(1 − t/T)³` added to the profile: position, velocity and acceleration join the old
/// motion without a jump in velocity, and `e`, `ė` and `ë` are all zero at `T`. `T` is chosen so
/// that the blend's acceleration stays under [`BLEND_ACCEL`] (its largest, `6|Δv|/T`, is at the
/// start), and is never longer than the leg — except for a leg of no length, a stop, which lasts
/// as long as its blend: the setpoint brakes, overshoots by `0.1·|Δv|·T` at most and comes back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Leg {
    from: V3,
    pub(super) to: V3,
    t0: f64,
    speed: f64,
    v0: f64,
    pub(super) v1: f64,
    blend: Option<(V3, f64)>,
}

impl Leg {
    pub(super) fn new(from: V3, to: V3, t0: f64, cruise: f64) -> Self {
        Self::with_speeds(from, to, t0, cruise, 0.0, 0.0)
    }

    pub(super) fn with_speeds(from: V3, to: V3, t0: f64, cruise: f64, v0: f64, v1: f64) -> Self {
        let d = to - from;
        let len = d.norm();
        let mut speed = cruise.max(0.1);
        if len > 1e-6 {
            let vz_max = if d[2] < 0.0 { VZ_UP } else { VZ_DOWN };
            let dz = (d[2] / len).abs();
            if dz > 1e-6 {
                speed = speed.min(vz_max / dz);
            }
        }
        let v0 = v0.clamp(0.0, speed);
        // No faster at the end than the leg lets it accelerate to.
        let v1 = v1
            .clamp(0.0, speed)
            .min((v0 * v0 + 2.0 * ACCEL * len).sqrt());
        Self {
            from,
            to,
            t0,
            speed,
            v0,
            v1,
            blend: None,
        }
    }

    /// This leg, joined to a setpoint moving at `velocity` when it starts (see the type's docs).
    pub(super) fn joining(mut self, velocity: V3) -> Self {
        let d = self.to - self.from;
        let len = d.norm();
        let profile_v0 = if len > 1e-6 {
            d / len * self.v0
        } else {
            V3::zeros()
        };
        let dv = velocity - profile_v0;
        if dv.norm() > 0.05 && dv.iter().all(|x| x.is_finite()) {
            // A leg of no length (a stop) lasts as long as its blend: it brakes and comes back.
            let cap = if len > 1e-6 {
                self.duration()
            } else {
                f64::INFINITY
            };
            let t = (6.0 * dv.norm() / BLEND_ACCEL).min(cap);
            if t > 0.05 {
                self.blend = Some((dv, t));
            }
        }
        self
    }

    /// How long the profile lasts, s.
    fn duration(&self) -> f64 {
        self.timing().map_or(0.0, |(_, t1, t2, t3)| t1 + t2 + t3)
    }

    /// The profile's peak speed and the durations of its three phases (none for a leg of no
    /// length).
    fn timing(&self) -> Option<(f64, f64, f64, f64)> {
        let len = (self.to - self.from).norm();
        if len < 1e-6 {
            return None;
        }
        let (v, v0, v1, a) = (self.speed, self.v0, self.v1, ACCEL);
        let a_d = self.decel(len);
        // Accelerate v0 → vp, cruise, decelerate vp → v1.
        let full = (v * v - v0 * v0) / (2.0 * a) + (v * v - v1 * v1) / (2.0 * a_d);
        let vp = if full <= len {
            v
        } else {
            ((2.0 * len * a * a_d + a_d * v0 * v0 + a * v1 * v1) / (a + a_d))
                .sqrt()
                .max(v0.max(v1))
        };
        let t1 = (vp - v0) / a;
        let s1 = 0.5 * (v0 + vp) * t1;
        let t3 = (vp - v1) / a_d;
        let s3 = 0.5 * (vp + v1) * t3;
        let t2 = ((len - s1 - s3) / vp).max(0.0);
        Some((vp, t1, t2, t3))
    }

    /// Braking harder than ACCEL only when the leg is too short to stop from v0.
    fn decel(&self, len: f64) -> f64 {
        ACCEL.max((self.v0 * self.v0 - self.v1 * self.v1) / (2.0 * len))
    }

    /// Position, velocity, acceleration at `now`, and whether the profile has ended.
    pub(super) fn eval(&self, now: f64) -> (V3, V3, V3, bool) {
        let t = (now - self.t0).max(0.0);
        let (p, v, a, done) = self.eval_profile(t);
        match self.blend {
            Some((dv, tb)) if t < tb => {
                let tau = t / tb;
                let r = 1.0 - tau;
                (
                    p + dv * (t * r * r * r),
                    v + dv * (r * r * r - 3.0 * tau * r * r),
                    a + dv * ((-6.0 * r * r + 6.0 * tau * r) / tb),
                    false,
                )
            }
            _ => (p, v, a, done),
        }
    }

    /// The straight profile `t` s after its start.
    fn eval_profile(&self, t: f64) -> (V3, V3, V3, bool) {
        let Some((vp, t1, t2, t3)) = self.timing() else {
            return (self.to, V3::zeros(), V3::zeros(), true);
        };
        let d = self.to - self.from;
        let len = d.norm();
        let u = d / len;
        let (v0, a) = (self.v0, ACCEL);
        let a_d = self.decel(len);
        let s1 = 0.5 * (v0 + vp) * t1;
        let (s, sv, sa) = if t < t1 {
            (v0 * t + 0.5 * a * t * t, v0 + a * t, a)
        } else if t < t1 + t2 {
            (s1 + vp * (t - t1), vp, 0.0)
        } else if t < t1 + t2 + t3 {
            let td = t - t1 - t2;
            (
                s1 + vp * t2 + vp * td - 0.5 * a_d * td * td,
                vp - a_d * td,
                -a_d,
            )
        } else {
            return (self.to, V3::zeros(), V3::zeros(), true);
        };
        (self.from + u * s.min(len), u * sv, u * sa, false)
    }
}

/// How far a setpoint moving at `v` goes while braking to a stop at [`ACCEL`].
pub(super) fn stopping_offset(v: &V3) -> V3 {
    if v.iter().all(|x| x.is_finite()) {
        v * (v.norm() / (2.0 * ACCEL))
    } else {
        V3::zeros()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;

    /// Samples a leg every 2 ms to its end: (largest velocity step, largest acceleration, end).
    fn sample(leg: &Leg) -> (f64, f64, V3, f64) {
        let dt = 0.002;
        let (mut last_v, mut max_dv, mut max_a) = (leg.eval(leg.t0).1, 0.0f64, 0.0f64);
        let mut t = leg.t0;
        loop {
            let (p, v, a, done) = leg.eval(t);
            max_dv = max_dv.max((v - last_v).norm());
            max_a = max_a.max(a.norm());
            last_v = v;
            if done {
                return (max_dv, max_a, p, t - leg.t0);
            }
            t += dt;
            assert!(t < leg.t0 + 100.0, "never done");
        }
    }

    #[test]
    fn a_leg_joins_the_motion_it_starts_from_without_a_jump() {
        // A 90° corner taken at 1.25 m/s: the new leg starts at rest along itself.
        let v_in = V3::new(1.25, 0.0, 0.0);
        let from = V3::new(10.0, 0.0, -5.0);
        let to = from + V3::new(0.0, 20.0, 0.0);
        let leg = Leg::with_speeds(from, to, 3.0, 5.0, 0.0, 0.0).joining(v_in);
        let (p0, v0, a0, _) = leg.eval(3.0);
        assert!(
            (p0 - from).norm() < 1e-12 && (v0 - v_in).norm() < 1e-12,
            "{p0} {v0}"
        );
        // The blend's own acceleration is at most BLEND_ACCEL, on top of the profile's ACCEL.
        assert!(
            a0.norm() <= (ACCEL * ACCEL + BLEND_ACCEL * BLEND_ACCEL).sqrt() + 1e-9,
            "{a0}"
        );
        let (max_dv, max_a, end, _) = sample(&leg);
        assert!(
            max_dv <= (ACCEL + BLEND_ACCEL) * 0.002 + 1e-9,
            "velocity step {max_dv}"
        );
        assert!(max_a <= ACCEL + BLEND_ACCEL, "acceleration {max_a}");
        assert!((end - to).norm() < 1e-9, "ends at the target: {end}");
        // Without the blend the velocity jumps by the whole 1.25 m/s.
        let plain = Leg::with_speeds(from, to, 3.0, 5.0, 0.0, 0.0);
        assert!((plain.eval(3.0).1 - v_in).norm() > 1.2);
    }

    #[test]
    fn a_stop_brakes_at_accel_and_holds_where_braking_ends() {
        let v = V3::new(4.0, -3.0, 0.0); // 5 m/s
        let from = V3::new(0.0, 0.0, -10.0);
        let to = from + stopping_offset(&v);
        assert!((to - from).norm() - 25.0 / (2.0 * ACCEL) < 1e-9);
        let leg = Leg::with_speeds(from, to, 0.0, 5.0, 5.0, 0.0).joining(v);
        assert!(leg.blend.is_none(), "the velocity lies along the stop");
        let (max_dv, max_a, end, took) = sample(&leg);
        assert!(max_dv <= ACCEL * 0.002 + 1e-9 && max_a <= ACCEL + 1e-9);
        assert!((end - to).norm() < 1e-9);
        assert!((took - 5.0 / ACCEL).abs() < 0.01, "braked in {took} s");
        // A stop of no length while moving brakes and comes back, never jumping.
        let back = Leg::new(from, from, 0.0, 1.0).joining(V3::new(1.0, 0.0, 0.0));
        let (max_dv, _, end, took) = sample(&back);
        assert!(max_dv <= BLEND_ACCEL * 0.002 + 1e-9, "{max_dv}");
        assert!((end - from).norm() < 1e-9 && (took - 6.0 / BLEND_ACCEL).abs() < 0.01);
    }
}
