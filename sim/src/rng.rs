//! Seeded, portable random numbers for noise and gusts.
//!
//! xoshiro256++ seeded through SplitMix64, with Marsaglia's polar-method normals (no
//! trigonometry: only `ln` and `sqrt`, so cheaper than Box–Muller and less dependent on the
//! platform's libm). Written here rather than
//! taken from a crate so that a dependency update can never change the noise streams: the same
//! seed gives the same bits on every platform and every version, which replays and golden files
//! rely on. Each consumer draws from its own stream ([`Rng::stream`]), so adding a sensor does not
//! shift the noise of the others.

/// A deterministic pseudo-random generator.
#[derive(Debug, Clone, PartialEq)]
pub struct Rng {
    s: [u64; 4],
    spare: Option<f64>,
}

fn splitmix(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// The generator of `seed`.
    pub fn new(seed: u64) -> Self {
        let mut x = seed;
        Self {
            s: [
                splitmix(&mut x),
                splitmix(&mut x),
                splitmix(&mut x),
                splitmix(&mut x),
            ],
            spare: None,
        }
    }

    /// An independent stream `id` of `seed`.
    pub fn stream(seed: u64, id: u64) -> Self {
        let mut x = id.wrapping_mul(0xD1B5_4A32_D192_ED03);
        Self::new(seed ^ splitmix(&mut x))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let out = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        out
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Marsaglia's polar method; the second normal of each pair is kept for the
    /// next call).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let s = u * u + v * v;
            // Accepted with probability π/4; s > 0 keeps ln finite.
            if s > 0.0 && s < 1.0 {
                let m = (-2.0 * s.ln() / s).sqrt();
                self.spare = Some(v * m);
                return u * m;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_and_normals_have_unit_variance() {
        let mut a = Rng::stream(42, 3);
        let mut b = Rng::stream(42, 3);
        assert!((0..100).all(|_| a.next_u64() == b.next_u64()));
        assert_ne!(Rng::stream(42, 3).next_u64(), Rng::stream(42, 4).next_u64());
        let mut r = Rng::new(1);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.01,
            "mean {mean}, var {var}"
        );
        // The shape, not only two moments: the tail masses of the standard normal.
        let beyond = |k: f64| xs.iter().filter(|x| x.abs() > k).count() as f64 / n as f64;
        for (k, p) in [(1.0, 0.3173), (2.0, 0.0455), (3.0, 0.0027)] {
            let got = beyond(k);
            assert!(
                (got - p).abs() < 4.0 * (p * (1.0 - p) / n as f64).sqrt(),
                "P(|z| > {k}) = {got}, not {p}"
            );
        }
    }
}
