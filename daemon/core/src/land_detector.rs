//! Landed detection: the vehicle is landed when, while it is asked to descend, it stops
//! descending, barely moves, and the outer loop asks for well under its weight — for half a
//! second. On a slope the FP stands on its gear at an angle; none of the conditions use the
//! attitude, so it works there too.

use nalgebra::Vector3;

/// Thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandDetectorParams {
    /// Largest vertical speed, m/s.
    pub vz_max: f64,
    /// Largest horizontal speed, m/s.
    pub vxy_max: f64,
    /// Largest collective as a fraction of the weight.
    pub thrust_fraction_max: f64,
    /// How long the conditions must hold, s.
    pub hold_time: f64,
}

impl Default for LandDetectorParams {
    fn default() -> Self {
        Self {
            vz_max: 0.25,
            vxy_max: 0.4,
            thrust_fraction_max: 0.6,
            hold_time: 0.5,
        }
    }
}

/// The detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandDetector {
    params: LandDetectorParams,
    since: Option<f64>,
    landed: bool,
}

impl LandDetector {
    /// A detector that starts "not landed".
    pub fn new(params: LandDetectorParams) -> Self {
        Self {
            params,
            since: None,
            landed: false,
        }
    }

    /// Landed.
    pub fn landed(&self) -> bool {
        self.landed
    }

    /// Clears the state (at take-off).
    pub fn reset(&mut self) {
        self.since = None;
        self.landed = false;
    }

    /// One update at time `now` (s): estimated velocity (NED), whether its horizontal part is
    /// aided by position fixes, the collective asked for (N) and the weight (N). An unaided
    /// horizontal velocity (GNSS lost: dead reckoning) drifts — measured, to 1–2 m/s within a
    /// minute on the ground — and is not tested (as PX4's land detector skips its horizontal
    /// movement check without a valid local position): the vertical speed, held by the
    /// barometer, and the low thrust decide.
    pub fn update(
        &mut self,
        now: f64,
        velocity: &Vector3<f64>,
        horizontal_aided: bool,
        thrust: f64,
        weight: f64,
    ) -> bool {
        let p = &self.params;
        let still = velocity[2].abs() < p.vz_max
            && (!horizontal_aided || velocity.xy().norm() < p.vxy_max)
            && thrust < p.thrust_fraction_max * weight;
        if still {
            let t0 = *self.since.get_or_insert(now);
            if now - t0 >= p.hold_time {
                self.landed = true;
            }
        } else {
            self.since = None;
        }
        self.landed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn needs_stillness_and_low_thrust_for_the_hold_time() {
        let mut d = LandDetector::new(LandDetectorParams::default());
        let w = 21.6;
        let still = Vector3::zeros();
        // Hovering: thrust = weight → never landed.
        for k in 0..1000 {
            assert!(!d.update(k as f64 * 0.002, &still, true, w, w));
        }
        // Descending at 0.7 m/s with low thrust: not landed.
        assert!(!d.update(2.0, &Vector3::new(0.0, 0.0, 0.7), true, 0.3 * w, w));
        // On the ground: landed after 0.5 s, not before.
        assert!(!d.update(2.1, &still, true, 0.3 * w, w));
        assert!(!d.update(2.5, &still, true, 0.3 * w, w));
        assert!(d.update(2.61, &still, true, 0.3 * w, w));
    }

    #[test]
    fn an_unaided_horizontal_velocity_is_not_tested() {
        let w = 21.6;
        // Dead reckoning on the ground: the estimate drifts at 1.5 m/s, the vehicle is still.
        let drifting = Vector3::new(1.2, -0.9, 0.02);
        let mut aided = LandDetector::new(LandDetectorParams::default());
        let mut unaided = LandDetector::new(LandDetectorParams::default());
        for k in 0..=300 {
            let t = k as f64 * 0.002;
            assert!(
                !aided.update(t, &drifting, true, 0.3 * w, w),
                "aided at {t}"
            );
            unaided.update(t, &drifting, false, 0.3 * w, w);
        }
        assert!(
            unaided.landed(),
            "landed after 0.6 s without the horizontal test"
        );
        // Still no landing while it descends or the thrust is high, aided or not.
        let mut d = LandDetector::new(LandDetectorParams::default());
        for k in 0..=300 {
            let t = k as f64 * 0.002;
            assert!(!d.update(t, &Vector3::new(0.0, 0.0, 0.7), false, 0.3 * w, w));
            assert!(!d.update(t, &drifting, false, 0.9 * w, w));
        }
    }
}
