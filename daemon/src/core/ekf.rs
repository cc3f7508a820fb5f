//! The navigation filter of the fuselage: an error-state extended Kalman filter (16 states) on
//! the FP IMU, as PX4's EKF2 in miniature.
//!
//! Nominal state: attitude `q` (FP body → NED), velocity `v` and position `p` of the FP (local
//! NED), gyro bias `b_g`, accelerometer bias `b_a` (body), barometer offset `o`. Error state
//! `δx = [δθ (world-frame attitude error), δv, δp, δb_g, δb_a, δo]`. The IMU propagates the
//! nominal state every tick and the covariance every few ticks; GNSS position and velocity
//! (delayed by the receiver latency: the innovation is formed against the state of the fix's own
//! epoch from a short history and the correction applied now), barometric height and magnetic
//! heading correct it, each through a 5σ innovation gate. Before the first fix the vehicle is
//! assumed still on the ground (zero-velocity updates), which levels the filter and starts the
//! gyro-bias estimate.
//!
//! Because the attitude error enters the velocity prediction through the specific force, the
//! GNSS velocity corrects the tilt while the vehicle accelerates — no differentiated-GNSS
//! acceleration and no assumption that the accelerometer measures gravity alone.

use nalgebra::{SMatrix, SVector, UnitQuaternion, Vector3};

type V3 = Vector3<f64>;
type M3 = nalgebra::Matrix3<f64>;
const N: usize = 16;
type Cov = SMatrix<f64, N, N>;
type Row = SVector<f64, N>;

const TH: usize = 0;
const VEL: usize = 3;
const POS: usize = 6;
const BG: usize = 9;
const BA: usize = 12;
const BARO: usize = 15;

/// Noise, initial uncertainty and gate settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfParams {
    /// Gyro white noise density, rad/s/√Hz.
    pub gyro_noise: f64,
    /// Accelerometer white noise density, m/s²/√Hz.
    pub accel_noise: f64,
    /// Gyro bias random walk, rad/s²/√Hz.
    pub gyro_bias_walk: f64,
    /// Accelerometer bias random walk, m/s³/√Hz.
    pub accel_bias_walk: f64,
    /// Baro offset random walk, m/√s.
    pub baro_walk: f64,
    /// Initial gyro bias uncertainty, rad/s.
    pub gyro_bias_init: f64,
    /// Initial accelerometer bias uncertainty, m/s².
    pub accel_bias_init: f64,
    /// Barometer noise, m.
    pub baro_noise: f64,
    /// Magnetic heading noise, rad.
    pub heading_noise: f64,
    /// Innovation gate, σ.
    pub gate: f64,
    /// Ticks per covariance prediction.
    pub cov_decimation: u32,
}

impl Default for EkfParams {
    fn default() -> Self {
        Self {
            gyro_noise: 3.4e-4,
            accel_noise: 4.0e-3,
            gyro_bias_walk: 3e-5,
            accel_bias_walk: 3e-4,
            baro_walk: 0.01,
            gyro_bias_init: 0.01,
            accel_bias_init: 0.05,
            baro_noise: 0.15,
            heading_noise: 0.05,
            gate: 5.0,
            cov_decimation: 5,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Past {
    t: f64,
    p: V3,
    v: V3,
}

const HISTORY: usize = 128;

/// Health and counters of the filter.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EkfStatus {
    /// Tilt initialised from the accelerometer.
    pub aligned: bool,
    /// Position and velocity initialised from GNSS.
    pub gnss_initialised: bool,
    /// Measurements refused by the gate.
    pub rejected: u32,
    /// Resets to GNSS after a fusion timeout.
    pub resets: u32,
    /// Of those, the resets while fixes kept coming (refused by the gate): the filter had left
    /// its measurements — a divergence, not an outage.
    pub divergence_resets: u32,
}

/// The filter.
#[derive(Debug, Clone, PartialEq)]
pub struct Ekf {
    params: EkfParams,
    gravity: f64,
    q: UnitQuaternion<f64>,
    v: V3,
    p: V3,
    bg: V3,
    ba: V3,
    baro: f64,
    cov: Cov,
    // covariance prediction accumulators
    acc_dt: f64,
    acc_f: V3,
    ticks: u32,
    rates: V3,
    accel_ned: V3,
    history: [Past; HISTORY],
    head: usize,
    filled: usize,
    last_gnss: Option<f64>,
    /// The epoch of the last fix offered, fused or not.
    last_gnss_offered: Option<f64>,
    baro_initialised: bool,
    status: EkfStatus,
    /// Error-state correction accumulated by the sequential updates of one fusion.
    pending: Row,
}

fn skew(v: &V3) -> M3 {
    M3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

impl Ekf {
    /// A filter waiting for its first IMU sample.
    pub fn new(params: EkfParams, gravity: f64) -> Self {
        let mut diag = Row::zeros();
        for i in 0..3 {
            diag[TH + i] = 0.05f64.powi(2);
            diag[VEL + i] = 0.5f64.powi(2);
            diag[POS + i] = 1.0;
            diag[BG + i] = params.gyro_bias_init.powi(2);
            diag[BA + i] = params.accel_bias_init.powi(2);
        }
        diag[TH + 2] = 1.0; // yaw unknown until the magnetometer speaks
        diag[BARO] = 4.0;
        Self {
            params,
            gravity,
            q: UnitQuaternion::identity(),
            v: V3::zeros(),
            p: V3::zeros(),
            bg: V3::zeros(),
            ba: V3::zeros(),
            baro: 0.0,
            cov: Cov::from_diagonal(&diag),
            acc_dt: 0.0,
            acc_f: V3::zeros(),
            ticks: 0,
            rates: V3::zeros(),
            accel_ned: V3::zeros(),
            history: [Past::default(); HISTORY],
            head: 0,
            filled: 0,
            last_gnss: None,
            last_gnss_offered: None,
            baro_initialised: false,
            status: EkfStatus::default(),
            pending: Row::zeros(),
        }
    }

    /// Attitude, FP body → NED.
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        self.q
    }
    /// Bias-corrected body rates, rad/s.
    pub fn rates(&self) -> V3 {
        self.rates
    }
    /// Velocity, NED, m/s.
    pub fn velocity(&self) -> V3 {
        self.v
    }
    /// Position, local NED, m.
    pub fn position(&self) -> V3 {
        self.p
    }
    /// Acceleration, NED, m/s².
    pub fn acceleration(&self) -> V3 {
        self.accel_ned
    }
    /// Gyro bias, rad/s.
    pub fn gyro_bias(&self) -> V3 {
        self.bg
    }
    /// Accelerometer bias, m/s².
    pub fn accel_bias(&self) -> V3 {
        self.ba
    }
    /// Health and counters.
    pub fn status(&self) -> EkfStatus {
        self.status
    }
    /// Tilt standard deviation (roll, pitch about NED axes), rad.
    pub fn tilt_std(&self) -> f64 {
        (self.cov[(TH, TH)] + self.cov[(TH + 1, TH + 1)]).sqrt()
    }

    /// Propagates with one IMU sample (mean over the tick): `gyro` rad/s, `accel` m/s², body.
    pub fn predict(&mut self, t: f64, gyro: &V3, accel: &V3, dt: f64) {
        if !(dt > 0.0 && dt < 0.1 && gyro.iter().chain(accel.iter()).all(|x| x.is_finite())) {
            return;
        }
        if !self.status.aligned {
            let f = accel.normalize();
            let roll = (-f[1]).atan2(-f[2]);
            let pitch = f[0].atan2((f[1] * f[1] + f[2] * f[2]).sqrt());
            self.q = UnitQuaternion::from_euler_angles(roll, pitch, 0.0);
            self.status.aligned = true;
        }
        self.rates = gyro - self.bg;
        let f_body = accel - self.ba;
        let r = self.q.to_rotation_matrix();
        let a = r * f_body + V3::new(0.0, 0.0, self.gravity);
        self.accel_ned = a;
        self.q *= UnitQuaternion::from_scaled_axis(self.rates * dt);
        if self.status.gnss_initialised {
            self.p += self.v * dt + a * (0.5 * dt * dt);
            self.v += a * dt;
        }
        self.history[self.head] = Past {
            t,
            p: self.p,
            v: self.v,
        };
        self.head = (self.head + 1) % HISTORY;
        self.filled = (self.filled + 1).min(HISTORY);

        self.acc_dt += dt;
        self.acc_f += f_body * dt;
        self.ticks += 1;
        if self.ticks >= self.params.cov_decimation {
            let f_mean = self.acc_f / self.acc_dt;
            self.predict_covariance(self.acc_dt, &f_mean);
            self.acc_dt = 0.0;
            self.acc_f = V3::zeros();
            self.ticks = 0;
        }
        if !self.status.gnss_initialised {
            // Still on the ground: zero-velocity pseudo-measurements level the filter.
            for i in 0..3 {
                self.fuse_scalar(VEL + i, 1.0, -self.v[i], 0.3f64.powi(2), None);
            }
            self.inject_errors();
        }
    }

    fn predict_covariance(&mut self, dt: f64, f_body: &V3) {
        let r = *self.q.to_rotation_matrix().matrix();
        let mut phi = Cov::identity();
        let ra = r * f_body;
        phi.fixed_view_mut::<3, 3>(TH, BG).copy_from(&(-r * dt));
        phi.fixed_view_mut::<3, 3>(VEL, TH)
            .copy_from(&(-skew(&ra) * dt));
        phi.fixed_view_mut::<3, 3>(VEL, BA).copy_from(&(-r * dt));
        phi.fixed_view_mut::<3, 3>(POS, VEL)
            .copy_from(&(M3::identity() * dt));
        let mut cov = phi * self.cov * phi.transpose();
        let pr = &self.params;
        for i in 0..3 {
            cov[(TH + i, TH + i)] += pr.gyro_noise.powi(2) * dt;
            cov[(VEL + i, VEL + i)] += pr.accel_noise.powi(2) * dt;
            cov[(BG + i, BG + i)] += pr.gyro_bias_walk.powi(2) * dt;
            cov[(BA + i, BA + i)] += pr.accel_bias_walk.powi(2) * dt;
        }
        cov[(BARO, BARO)] += pr.baro_walk.powi(2) * dt;
        self.cov = (cov + cov.transpose()) * 0.5;
    }

    /// Scalar update of error-state index `i` with coefficient `h`, innovation `y`, variance `r`
    /// (`extra`: a second (index, coefficient) in the same row). Returns false when gated.
    fn fuse_scalar(
        &mut self,
        i: usize,
        h: f64,
        y: f64,
        r: f64,
        extra: Option<(usize, f64)>,
    ) -> bool {
        let mut hrow = Row::zeros();
        hrow[i] = h;
        if let Some((j, hj)) = extra {
            hrow[j] = hj;
        }
        // The innovation against the state as corrected by this fusion's earlier updates.
        let y = y - hrow.dot(&self.pending);
        let ph = self.cov * hrow;
        let s = hrow.dot(&ph) + r;
        if s.is_nan() || s <= 0.0 || !y.is_finite() || y * y > self.params.gate.powi(2) * s {
            self.status.rejected += 1;
            return false;
        }
        let k = ph / s;
        self.pending += k * y;
        self.cov -= k * ph.transpose();
        self.cov = (self.cov + self.cov.transpose()) * 0.5;
        for d in 0..N {
            self.cov[(d, d)] = self.cov[(d, d)].max(1e-12);
        }
        true
    }

    fn inject_errors(&mut self) {
        let dx = std::mem::replace(&mut self.pending, Row::zeros());
        let dth = V3::new(dx[TH], dx[TH + 1], dx[TH + 2]);
        self.q = UnitQuaternion::from_scaled_axis(dth) * self.q;
        self.v += V3::new(dx[VEL], dx[VEL + 1], dx[VEL + 2]);
        self.p += V3::new(dx[POS], dx[POS + 1], dx[POS + 2]);
        self.bg += V3::new(dx[BG], dx[BG + 1], dx[BG + 2]);
        self.ba += V3::new(dx[BA], dx[BA + 1], dx[BA + 2]);
        self.baro += dx[BARO];
    }

    fn past(&self, t: f64) -> Past {
        (0..self.filled)
            .map(|k| self.history[(self.head + HISTORY - 1 - k) % HISTORY])
            .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
            .unwrap_or(Past {
                t,
                p: self.p,
                v: self.v,
            })
    }

    /// Fuses a GNSS fix (local NED position and velocity at epoch `t`, with accuracies).
    pub fn fuse_gnss(
        &mut self,
        t: f64,
        position: &V3,
        velocity: &V3,
        h_acc: f64,
        v_acc: f64,
        s_acc: f64,
    ) {
        if !self.status.aligned
            || !position
                .iter()
                .chain(velocity.iter())
                .all(|x| x.is_finite())
        {
            return;
        }
        let timed_out = self.last_gnss.is_some_and(|last| t - last > 1.0);
        // Fixes were offered all along (the previous within 0.5 s) and none was taken.
        let refused_all_along = self.last_gnss_offered.is_some_and(|o| t - o < 0.5);
        self.last_gnss_offered = Some(t);
        if !self.status.gnss_initialised || timed_out {
            self.p = *position;
            self.v = *velocity;
            for i in 0..3 {
                for j in 0..N {
                    for (a, b) in [(POS + i, j), (VEL + i, j)] {
                        self.cov[(a, b)] = 0.0;
                        self.cov[(b, a)] = 0.0;
                    }
                }
                self.cov[(POS + i, POS + i)] = if i == 2 { v_acc } else { h_acc }.max(0.01).powi(2);
                self.cov[(VEL + i, VEL + i)] = s_acc.max(0.01).powi(2);
            }
            self.status.resets += u32::from(timed_out);
            self.status.divergence_resets += u32::from(timed_out && refused_all_along);
            self.status.gnss_initialised = true;
            self.baro_initialised = false;
            self.last_gnss = Some(t);
            return;
        }
        let then = self.past(t);
        let mut fused = false;
        for i in 0..3 {
            let sp = if i == 2 { v_acc } else { h_acc }.max(0.01);
            let yp = position[i] - then.p[i];
            fused |= self.fuse_scalar(POS + i, 1.0, yp, sp * sp, None);
            let yv = velocity[i] - then.v[i];
            fused |= self.fuse_scalar(VEL + i, 1.0, yv, s_acc.max(0.01).powi(2), None);
        }
        self.inject_errors();
        if fused {
            self.last_gnss = Some(t);
        }
    }

    /// Fuses a barometric height above the local origin (m, positive up).
    pub fn fuse_baro(&mut self, height: f64) {
        if !self.status.gnss_initialised || !height.is_finite() {
            return;
        }
        if !self.baro_initialised {
            self.baro = height + self.p[2];
            self.baro_initialised = true;
            return;
        }
        // h = −p_d + o
        let y = height - (-self.p[2] + self.baro);
        self.fuse_scalar(
            POS + 2,
            -1.0,
            y,
            self.params.baro_noise.powi(2),
            Some((BARO, 1.0)),
        );
        self.inject_errors();
    }

    /// Fuses the magnetic heading: `field_frd` measured, `field_yaw` the azimuth of Earth's
    /// horizontal field at the site (rad).
    pub fn fuse_mag(&mut self, field_frd: &V3, field_yaw: f64) {
        if !self.status.aligned
            || !field_frd.iter().all(|x| x.is_finite())
            || field_frd.norm() < 1e-6
        {
            return;
        }
        let mw = self.q * field_frd;
        let d = mw[1].atan2(mw[0]) - field_yaw;
        let d = d.sin().atan2(d.cos());
        // A world-frame attitude error δθ_z turns the estimated field by −δθ_z: d = −δθ_z.
        self.fuse_scalar(TH + 2, -1.0, d, self.params.heading_noise.powi(2), None);
        self.inject_errors();
    }
}
