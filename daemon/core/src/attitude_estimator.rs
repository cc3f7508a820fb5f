//! Attitude estimation for one IMU: a nonlinear complementary filter on SO(3) (Mahony) with gyro
//! bias estimation. The accelerometer correction compares the measured specific force with the
//! one predicted from the vehicle's estimated acceleration, `f̂ = Rᵀ·(a − g)`, so it stays right
//! while the vehicle accelerates; a heading reference (the magnetometer, or for the TGP the FP
//! attitude carried through the joint) corrects yaw only.

use nalgebra::{UnitQuaternion, Vector3};

type V3 = Vector3<f64>;

/// Gains and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeEstimatorParams {
    /// Proportional gain of the tilt correction, rad/s per unit error.
    pub k_tilt: f64,
    /// Proportional gain of the heading correction, rad/s per rad.
    pub k_heading: f64,
    /// Integral gain of the gyro-bias estimate, rad/s² per unit error.
    pub k_bias: f64,
    /// Largest bias estimate, rad/s.
    pub bias_max: f64,
    /// Seconds of filtering after which the estimate is declared converged (and the gains drop
    /// from the fast start-up values).
    pub converge_time: f64,
}

impl Default for AttitudeEstimatorParams {
    fn default() -> Self {
        Self {
            k_tilt: 0.5,
            k_heading: 0.3,
            k_bias: 0.02,
            bias_max: 0.1,
            converge_time: 3.0,
        }
    }
}

/// Attitude of one rigid part.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeEstimator {
    params: AttitudeEstimatorParams,
    q: UnitQuaternion<f64>,
    bias: V3,
    rate: V3,
    initialised: bool,
    elapsed: f64,
}

/// What a heading reference says: the yaw the part should have, rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingReference {
    /// Yaw, rad.
    pub yaw: f64,
}

impl AttitudeEstimator {
    /// A new estimator; it initialises its tilt from the first accelerometer sample.
    pub fn new(params: AttitudeEstimatorParams) -> Self {
        Self {
            params,
            q: UnitQuaternion::identity(),
            bias: V3::zeros(),
            rate: V3::zeros(),
            initialised: false,
            elapsed: 0.0,
        }
    }

    /// Body-to-NED attitude.
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        self.q
    }
    /// Bias-corrected body rates, rad/s.
    pub fn rates(&self) -> V3 {
        self.rate
    }
    /// Gyro bias estimate, rad/s.
    pub fn gyro_bias(&self) -> V3 {
        self.bias
    }
    /// Initialised and past the start-up phase.
    pub fn converged(&self) -> bool {
        self.initialised && self.elapsed >= self.params.converge_time
    }

    /// Forgets the gyro bias estimate: the rates now come from another sensor (corrected
    /// already, or with a bias of their own to learn).
    pub fn reset_gyro_bias(&mut self) {
        self.bias = V3::zeros();
    }

    /// Sets the attitude (e.g. from a known pose on the ground).
    pub fn reset(&mut self, q: UnitQuaternion<f64>) {
        self.q = q;
        self.initialised = true;
    }

    /// One update against a full attitude reference `q_ref` (for the TGP: the FP attitude carried
    /// through the measured joint angles), `k` the correction gain, rad/s per rad.
    pub fn update_with_reference(
        &mut self,
        gyro: &V3,
        dt: f64,
        q_ref: &UnitQuaternion<f64>,
        k: f64,
    ) {
        if !(dt > 0.0 && dt < 0.1 && gyro.iter().all(|x| x.is_finite())) {
            return;
        }
        if !self.initialised {
            self.q = *q_ref;
            self.initialised = true;
        }
        self.elapsed += dt;
        let e = self.q.inverse() * q_ref;
        let e = if e.w < 0.0 {
            UnitQuaternion::new_unchecked(-e.into_inner())
        } else {
            e
        };
        let error = e.scaled_axis() * k;
        self.bias -= error * (self.params.k_bias * dt);
        self.bias = self
            .bias
            .map(|b| b.clamp(-self.params.bias_max, self.params.bias_max));
        self.rate = gyro - self.bias;
        self.q *= UnitQuaternion::from_scaled_axis((self.rate + error) * dt);
    }

    /// One update: `gyro`, `accel` (specific force) in the body frame, `dt` s since the last,
    /// `accel_ned` the vehicle's estimated acceleration (NED, m/s²), `gravity` m/s², `heading` an
    /// optional yaw reference.
    pub fn update(
        &mut self,
        gyro: &V3,
        accel: &V3,
        dt: f64,
        accel_ned: &V3,
        gravity: f64,
        heading: Option<HeadingReference>,
    ) {
        if !(dt > 0.0 && dt < 0.1 && gyro.iter().chain(accel.iter()).all(|x| x.is_finite())) {
            return;
        }
        if !self.initialised {
            // Tilt from gravity: the specific force at rest points up (−z of NED) in the body.
            let f = accel.normalize();
            let roll = (-f[1]).atan2(-f[2]);
            let pitch = f[0].atan2((f[1] * f[1] + f[2] * f[2]).sqrt());
            let yaw = heading.map(|h| h.yaw).unwrap_or(0.0);
            self.q = UnitQuaternion::from_euler_angles(roll, pitch, yaw);
            self.initialised = true;
        }
        self.elapsed += dt;
        let boost = if self.elapsed < self.params.converge_time {
            10.0
        } else {
            1.0
        };
        let r = self.q.to_rotation_matrix();
        // Tilt: measured vs predicted specific force, both normalised.
        let predicted = r.inverse() * (accel_ned - V3::new(0.0, 0.0, gravity));
        let mut error = V3::zeros();
        let (fm, fp) = (accel.norm(), predicted.norm());
        if fm > 1.0 && fp > 1.0 {
            // Trust the accelerometer less when its magnitude disagrees with the prediction.
            let w = (1.0 - ((fm - fp) / fp).abs() * 2.0).clamp(0.0, 1.0);
            error += (accel / fm).cross(&(predicted / fp)) * (w * self.params.k_tilt);
        }
        if let Some(h) = heading {
            let (_, _, yaw) = self.q.euler_angles();
            let d = h.yaw - yaw;
            let dyaw = d.sin().atan2(d.cos());
            // A world-z rotation error expressed in the body.
            error += r.inverse() * V3::new(0.0, 0.0, dyaw * self.params.k_heading);
        }
        error *= boost;
        if self.elapsed >= 0.5 {
            self.bias -= error * (self.params.k_bias * dt);
            self.bias = self
                .bias
                .map(|b| b.clamp(-self.params.bias_max, self.params.bias_max));
        }
        self.rate = gyro - self.bias;
        let omega = self.rate + error;
        self.q *= UnitQuaternion::from_scaled_axis(omega * dt);
    }
}
