//! What the flight loop reads of the core and sets between ticks: modes, limits, the
//! degradations the failsafe monitor asks for, the estimate and the status.

use super::*;

impl FlightCore {
    /// The fuselage mode.
    pub fn fuselage_mode(&self) -> FuselageMode {
        self.fuselage
    }
    /// Changes the fuselage mode (between ticks; after a servo or IMU failure it stays
    /// `follow`).
    pub fn set_fuselage_mode(&mut self, mode: FuselageMode) {
        if !self.servo_failed && self.failed_imu.is_none() {
            self.fuselage = mode;
        }
    }
    /// The outer loop's gains and limits (parameters change them between ticks).
    pub fn position_params_mut(&mut self) -> &mut PositionControlParams {
        self.pos_ctrl.params_mut()
    }

    /// The IMUs' calibration (parameters change it between ticks).
    pub fn imu_calibration_mut(&mut self) -> &mut ImuCalibration {
        &mut self.imu_cal
    }

    /// The servo mode.
    pub fn servo_mode(&self) -> ServoMode {
        self.servo_mode
    }

    /// The collective thrust limit in force, N.
    pub fn thrust_limit(&self) -> Option<f64> {
        self.thrust_limit
    }

    /// Changes the servo mode (between ticks; after a servo failure it stays `position`).
    pub fn set_servo_mode(&mut self, mode: ServoMode) {
        if !self.servo_failed {
            self.servo_mode = mode;
        }
    }

    /// The IMU declared failed, if any.
    pub fn failed_imu(&self) -> Option<t3_hal::types::Part> {
        self.failed_imu
    }

    /// The servos were declared failed.
    pub fn servo_failed(&self) -> bool {
        self.servo_failed
    }

    /// Limits the collective thrust (N) — the spool-up before a take-off, while the TGP levels on
    /// the ground — or lifts the limit (`None`). The outer loop's integrators are held meanwhile.
    pub fn set_thrust_limit(&mut self, limit: Option<f64>) {
        self.thrust_limit = limit;
    }

    /// The local frame's origin (the first GNSS fix), once known.
    pub fn origin(&self) -> Option<GeoPoint> {
        self.frame.map(|f| f.origin())
    }
    /// The navigation filter.
    pub fn ekf(&self) -> &Ekf {
        &self.ekf
    }
    /// The last tick's status.
    pub fn status(&self) -> &CoreStatus {
        &self.status
    }

    /// The state estimate.
    pub fn estimate(&self) -> Estimate {
        Estimate {
            q_tgp: self.att_tgp.attitude(),
            q_fp: self.ekf.attitude(),
            rates_tgp: self.att_tgp.rates(),
            rates_fp: self.ekf.rates(),
            joint: self.joint,
            position: self.ekf.position(),
            velocity: self.ekf.velocity(),
            acceleration: self.ekf.acceleration(),
            healthy: self.att_tgp.converged()
                && self.ekf.status().gnss_initialised
                && self.ekf.tilt_std() < 1f64.to_radians(),
        }
    }

    /// Declares an IMU failed (the failsafe monitor): from now on the other part's IMU, carried
    /// through the measured joint angles, stands in for it, and the fuselage is locked to the
    /// thrust part (`follow`). `None` trusts both again.
    pub fn set_failed_imu(&mut self, part: Option<t3_hal::types::Part>) {
        use t3_hal::types::Part;
        let before = self.failed_imu;
        self.failed_imu = part;
        // The navigation filter runs on the FP's inertial samples: when they change sensor
        // (the TGP's through the joint stand in, or the FP's own return), its biases restart.
        let changed = |p: Part| (before == Some(p)) != (part == Some(p));
        if changed(Part::Fp) {
            let bias = if part == Some(Part::Fp) {
                self.joint_rotation() * self.att_tgp.gyro_bias()
            } else {
                V3::zeros()
            };
            self.ekf.switch_imu(&bias);
        }
        // The TGP's estimator, likewise: the FP's rates that stand in for its own are corrected
        // by the filter's bias already.
        if changed(Part::Tgp) {
            self.att_tgp.reset_gyro_bias();
        }
        if part.is_some() {
            // The joint locked at its centre: the stand-in then differs from the lost sensor
            // by nothing but noise (a moving joint's rates would enter it).
            self.fuselage = FuselageMode::Follow;
        }
    }

    /// Declares the servos failed (no feedback, or jammed): the joint angles are no longer
    /// trusted, the thrust part's attitude comes from its own IMU, and the servos are held at
    /// the joint's centre by their own position loop (`follow`).
    pub fn set_servo_failed(&mut self) {
        if !self.servo_failed {
            self.before_servo_failure = Some((self.servo_mode, self.fuselage));
        }
        self.servo_failed = true;
        self.joint_measured = false;
        self.servo_mode = ServoMode::Position;
        self.fuselage = FuselageMode::Follow;
    }

    /// Trusts the servos again (on the ground, disarmed, once the failsafe monitor has let go
    /// of the fault): their feedback is read again and the modes of before come back, so the
    /// pre-arm checks judge the joint as it is now, not as it was when it failed.
    pub fn clear_servo_failed(&mut self) {
        if let Some((servo, fuselage)) = self.before_servo_failure.take() {
            self.servo_mode = servo;
            self.fuselage = fuselage;
        }
        self.servo_failed = false;
    }
}
