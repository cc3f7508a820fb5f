//! The navigation filter of the fuselage: an error-state extended Kalman filter (16 states) on
//! the FP IMU, as PX4's EKF2 in miniature.
//!
//! A little over ~600 lines for a reason: one filter — its state, the propagation, the four
//! fusions and the resets share the covariance and the delayed-state history; 578 lines of code
//! and its tests.
//!
//! Nominal state: attitude `q` (FP body → NED), velocity `v` and position `p` of the FP (local
//! NED), gyro bias `b_g`, accelerometer bias `b_a` (body), barometer offset `o`. Error state
//! `δx = [δθ (world-frame attitude error), δv, δp, δb_g, δb_a, δo]`. The IMU propagates the
//! nominal state every tick and the covariance every few ticks; GNSS position and velocity
//! (delayed by the receiver latency: the innovation is formed against the state of the fix's own
//! epoch from a short history and the correction applied now), barometric height and magnetic
//! heading correct it, each through a 5σ innovation gate. A group of GNSS measurements (horizontal
//! position, horizontal velocity, vertical) that the gate refuses for [`DIVERGENCE_TIMEOUT`] while
//! fixes keep coming is reset to the fix, as PX4's EKF2 resets a timed-out aiding source, and the
//! accelerometer-bias uncertainty is raised again so that the filter can learn a bias that stepped.
//! Before the first fix the vehicle is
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

/// How long a group of GNSS measurements may be refused by the gate, while fixes keep coming,
/// before it is reset to the fix (a divergence), s.
pub const DIVERGENCE_TIMEOUT: f64 = 1.0;

/// The accelerometer-bias uncertainty (1σ, m/s²) restored by a divergence reset: a bias that
/// stepped is what a converged filter cannot follow on its random walk alone.
const ACCEL_BIAS_RESET_STD: f64 = 0.3;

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
    /// Resets while fixes kept coming (all of them, or the horizontal ones, refused by the gate for
    /// [`DIVERGENCE_TIMEOUT`]): the filter had left its measurements — a divergence, not an
    /// outage.
    pub divergence_resets: u32,
    /// Times the inertial samples changed sensor ([`Ekf::switch_imu`]).
    pub imu_switches: u32,
    /// Innovation test ratio of the last GNSS horizontal position (the worse axis): innovation²
    /// over gate² × innovation variance, as PX4's `estimator_status.pos_test_ratio`; above 1 the
    /// gate refused it.
    pub pos_test_ratio: f64,
    /// The same for the GNSS horizontal velocity.
    pub vel_test_ratio: f64,
    /// The same for the GNSS vertical position and velocity (the worse).
    pub hgt_test_ratio: f64,
}

/// The epoch at which each group of GNSS measurements last passed the gate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct FusedAt {
    horizontal_position: f64,
    horizontal_velocity: f64,
    vertical: f64,
}

impl FusedAt {
    /// Every group at `t`.
    fn all(t: f64) -> Self {
        Self {
            horizontal_position: t,
            horizontal_velocity: t,
            vertical: t,
        }
    }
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
    fused_at: FusedAt,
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
            fused_at: FusedAt::default(),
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
        let ra = r * f_body;
        let mut cov = propagate(&self.cov, &transition_blocks(&r, &ra, dt));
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
    /// (`extra`: a second (index, coefficient) in the same row). Returns the innovation test
    /// ratio y² / (gate² · s): above 1 (infinite for a bad value) the gate refused it.
    fn fuse_scalar(
        &mut self,
        i: usize,
        h: f64,
        y: f64,
        r: f64,
        extra: Option<(usize, f64)>,
    ) -> f64 {
        let mut hrow = Row::zeros();
        hrow[i] = h;
        if let Some((j, hj)) = extra {
            hrow[j] = hj;
        }
        // The innovation against the state as corrected by this fusion's earlier updates.
        let y = y - hrow.dot(&self.pending);
        let ph = self.cov * hrow;
        let s = hrow.dot(&ph) + r;
        let ratio = if s > 0.0 && s.is_finite() && y.is_finite() {
            y * y / (self.params.gate.powi(2) * s)
        } else {
            f64::INFINITY
        };
        if ratio > 1.0 {
            self.status.rejected += 1;
            return ratio;
        }
        let k = ph / s;
        self.pending += k * y;
        self.cov -= k * ph.transpose();
        self.cov = (self.cov + self.cov.transpose()) * 0.5;
        for d in 0..N {
            self.cov[(d, d)] = self.cov[(d, d)].max(1e-12);
        }
        ratio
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
        let accuracy = [h_acc, h_acc, v_acc];
        if !self.status.gnss_initialised || timed_out {
            self.reset_to_gnss(t, &[0, 1, 2], position, velocity, &accuracy, s_acc);
            self.status.resets += u32::from(timed_out);
            if timed_out && refused_all_along {
                self.status.divergence_resets += 1;
                self.raise_accel_bias_uncertainty();
            }
            self.status.gnss_initialised = true;
            self.last_gnss = Some(t);
            self.fused_at = FusedAt::all(t);
            return;
        }
        if !refused_all_along {
            // The fixes had stopped (an outage shorter than the fusion timeout): the time they
            // may now be refused before it counts as a divergence starts again.
            self.fused_at = FusedAt::all(t);
        }
        let then = self.past(t);
        // Test ratios: horizontal position, horizontal velocity, height, vertical velocity.
        let mut ratio = [0.0f64; 4];
        for i in 0..3 {
            let sp = accuracy[i].max(0.01);
            let yp = position[i] - then.p[i];
            let rp = self.fuse_scalar(POS + i, 1.0, yp, sp * sp, None);
            let yv = velocity[i] - then.v[i];
            let rv = self.fuse_scalar(VEL + i, 1.0, yv, s_acc.max(0.01).powi(2), None);
            if i < 2 {
                ratio[0] = ratio[0].max(rp);
                ratio[1] = ratio[1].max(rv);
            } else {
                ratio[2] = rp;
                ratio[3] = rv;
            }
        }
        self.inject_errors();
        self.status.pos_test_ratio = ratio[0];
        self.status.vel_test_ratio = ratio[1];
        self.status.hgt_test_ratio = ratio[2].max(ratio[3]);
        if ratio.iter().any(|r| *r <= 1.0) {
            self.last_gnss = Some(t);
        }
        let f = &mut self.fused_at;
        if ratio[0] <= 1.0 {
            f.horizontal_position = t;
        }
        if ratio[1] <= 1.0 {
            f.horizontal_velocity = t;
        }
        if ratio[2] <= 1.0 || ratio[3] <= 1.0 {
            f.vertical = t;
        }
        // A group refused while the fixes kept coming: the filter has left its measurements.
        let horizontal = t - f.horizontal_position.min(f.horizontal_velocity) > DIVERGENCE_TIMEOUT;
        let vertical = t - f.vertical > DIVERGENCE_TIMEOUT;
        if horizontal || vertical {
            let axes: &[usize] = match (horizontal, vertical) {
                (true, true) => &[0, 1, 2],
                (true, false) => &[0, 1],
                _ => &[2],
            };
            self.reset_to_gnss(t, axes, position, velocity, &accuracy, s_acc);
            if horizontal {
                self.fused_at.horizontal_position = t;
                self.fused_at.horizontal_velocity = t;
            }
            if vertical {
                self.fused_at.vertical = t;
            }
            self.status.resets += 1;
            // Only a horizontal one is a divergence: the height is held by the barometer as
            // well, and a receiver's vertical fixes lag a climb (a late fix on a loaded serial
            // path is refused for a second); the reset heals the state either way.
            self.status.divergence_resets += u32::from(horizontal);
            self.raise_accel_bias_uncertainty();
            self.last_gnss = Some(t);
        }
    }

    /// Sets position and velocity of `axes` to the fix of epoch `t`, with its accuracies and no
    /// correlation: the step that takes the state of that epoch to the fix moves the current
    /// state and the history alike, so the next (delayed) fix is compared with a consistent past.
    fn reset_to_gnss(
        &mut self,
        t: f64,
        axes: &[usize],
        position: &V3,
        velocity: &V3,
        accuracy: &[f64; 3],
        s_acc: f64,
    ) {
        let then = self.past(t);
        for &i in axes {
            let (dp, dv) = (position[i] - then.p[i], velocity[i] - then.v[i]);
            self.p[i] += dp;
            self.v[i] += dv;
            for past in &mut self.history[..] {
                past.p[i] += dp;
                past.v[i] += dv;
            }
            for j in 0..N {
                for (a, b) in [(POS + i, j), (VEL + i, j)] {
                    self.cov[(a, b)] = 0.0;
                    self.cov[(b, a)] = 0.0;
                }
            }
            self.cov[(POS + i, POS + i)] = accuracy[i].max(0.01).powi(2);
            self.cov[(VEL + i, VEL + i)] = s_acc.max(0.01).powi(2);
        }
        if axes.contains(&2) {
            self.baro_initialised = false;
        }
    }

    /// After a divergence: the accelerometer bias may have stepped, so its uncertainty is raised
    /// to [`ACCEL_BIAS_RESET_STD`] (uncorrelated) and the filter learns it again from the fixes.
    fn raise_accel_bias_uncertainty(&mut self) {
        let var = ACCEL_BIAS_RESET_STD.powi(2);
        for i in BA..BA + 3 {
            if self.cov[(i, i)] < var {
                self.reset_variance(i, var);
            }
        }
    }

    /// State `i` uncorrelated from the others, with variance `var`.
    fn reset_variance(&mut self, i: usize, var: f64) {
        for j in 0..N {
            self.cov[(i, j)] = 0.0;
            self.cov[(j, i)] = 0.0;
        }
        self.cov[(i, i)] = var;
    }

    /// The inertial samples now come from another IMU (the other part's, carried through the
    /// joint, after this part's was declared failed): the bias states were learnt for the lost
    /// sensor, so they restart at `gyro_bias` (the new sensor's, as far as known, in this
    /// filter's body frame) and zero, with the start-up uncertainties, uncorrelated. (Raising
    /// the velocity and tilt uncertainties as well, for the failing sensor's last samples, was
    /// measured worse: the fixes then pulled the tilt about while the vehicle braked, the
    /// fuselage's largest tilt p95 22.9° → 27.2° over 200 IMU faults.)
    pub fn switch_imu(&mut self, gyro_bias: &V3) {
        self.bg = if gyro_bias.iter().all(|x| x.is_finite()) {
            *gyro_bias
        } else {
            V3::zeros()
        };
        self.ba = V3::zeros();
        for (start, var) in [
            (BG, self.params.gyro_bias_init.powi(2)),
            (BA, self.params.accel_bias_init.powi(2)),
        ] {
            for i in start..start + 3 {
                self.reset_variance(i, var);
            }
        }
        self.status.imu_switches += 1;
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

/// The error-state transition `Φ = I + E` over `dt`: `E`'s four 3×3 blocks (row, column,
/// block) — attitude from the gyro bias, velocity from the attitude and from the accelerometer
/// bias, position from the velocity.
fn transition_blocks(r: &M3, ra: &V3, dt: f64) -> [(usize, usize, M3); 4] {
    [
        (TH, BG, -r * dt),
        (VEL, TH, -skew(ra) * dt),
        (VEL, BA, -r * dt),
        (POS, VEL, M3::identity() * dt),
    ]
}

/// `Φ·P·Φᵀ` for `Φ = I + E` with `E` in `blocks`: `A = P + E·P` (the block rows), then
/// `A + A·Eᵀ` (the block columns) — about 1,200 products instead of the dense 8,200.
fn propagate(p: &Cov, blocks: &[(usize, usize, M3); 4]) -> Cov {
    let mut a = *p;
    for (row, col, m) in blocks {
        let add = m * p.fixed_view::<3, N>(*col, 0);
        let mut v = a.fixed_view_mut::<3, N>(*row, 0);
        v += add;
    }
    let mut c = a;
    for (row, col, m) in blocks {
        let add = a.fixed_view::<N, 3>(0, *col) * m.transpose();
        let mut v = c.fixed_view_mut::<N, 3>(0, *row);
        v += add;
    }
    c
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_block_propagation_is_the_dense_product() {
        let mut p = Cov::zeros();
        let mut x = 0.37f64;
        for i in 0..N {
            for j in 0..=i {
                x = (x * 3.7 + 0.11).fract();
                p[(i, j)] = x - 0.5;
                p[(j, i)] = x - 0.5;
            }
            p[(i, i)] += 4.0;
        }
        let r = *nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 1.1).matrix();
        let ra = V3::new(0.4, -0.3, -9.7);
        let blocks = transition_blocks(&r, &ra, 0.01);
        let mut phi = Cov::identity();
        for (row, col, m) in &blocks {
            phi.fixed_view_mut::<3, 3>(*row, *col).copy_from(m);
        }
        let dense = phi * p * phi.transpose();
        let fast = propagate(&p, &blocks);
        assert!((dense - fast).amax() < 1e-12, "{}", (dense - fast).amax());
    }

    const G: f64 = 9.80665;

    /// A vehicle at rest at the origin, level, its accelerometer's x bias stepping to `step` at
    /// 10 s; RTK-grade fixes (2 cm, 5 cm/s) at 10 Hz. Returns the filter and the largest position
    /// error after `judge_from` s.
    fn still_with_bias_step(step: f64, judge_from: f64) -> (Ekf, f64) {
        let mut ekf = Ekf::new(
            EkfParams {
                accel_bias_init: 0.02,
                ..EkfParams::default()
            },
            G,
        );
        let dt = 0.001;
        let mut worst = 0.0f64;
        for k in 0..30_000u32 {
            let t = f64::from(k) * dt;
            let bias = if t >= 10.0 { step } else { 0.0 };
            ekf.predict(t, &V3::zeros(), &V3::new(bias, 0.0, -G), dt);
            if k % 100 == 0 {
                ekf.fuse_gnss(t, &V3::zeros(), &V3::zeros(), 0.02, 0.05, 0.05);
            }
            if t > judge_from {
                worst = worst.max(ekf.position().norm());
            }
        }
        (ekf, worst)
    }

    #[test]
    fn a_filter_at_rest_stays_with_its_fixes() {
        let (ekf, worst) = still_with_bias_step(0.0, 5.0);
        let s = ekf.status();
        assert_eq!((s.resets, s.divergence_resets), (0, 0));
        assert!(worst < 0.02, "{worst}");
        assert!(s.pos_test_ratio < 1.0 && s.vel_test_ratio < 1.0, "{s:?}");
    }

    #[test]
    fn a_bias_step_the_gate_refuses_is_a_divergence_reset_then_learnt() {
        // 1 m/s² at once: a converged filter (bias σ ≈ 0.02 m/s²) cannot follow it and refuses
        // the fixes; the reset restores the bias uncertainty, and the filter then stays with its
        // fixes, having learnt the step (split between bias and tilt: at rest they look alike).
        let (ekf, worst) = still_with_bias_step(1.0, 15.0);
        let s = ekf.status();
        println!("{s:?}; worst {worst}; bias {}", ekf.accel_bias()[0]);
        assert!(s.divergence_resets >= 1, "{s:?}");
        assert_eq!(s.resets, s.divergence_resets, "{s:?}");
        assert!(worst < 0.05, "position error after the reset {worst} m");
        // What the filter takes for the bias and for the tilt explains the step together.
        let explained = ekf.accel_bias()[0] + G * ekf.attitude().euler_angles().1;
        assert!((explained - 1.0).abs() < 0.02, "{explained}");
        assert!(s.pos_test_ratio < 1.0 && s.vel_test_ratio < 1.0, "{s:?}");
    }

    /// At rest for `secs` from `t0` on a gyro with bias `bg`; fixes at the origin at 10 Hz (RTK
    /// grade). Returns the end time.
    fn rest(ekf: &mut Ekf, t0: f64, secs: f64, bg: &V3) -> f64 {
        let dt = 0.001;
        let n = (secs / dt).round() as u32;
        for k in 0..n {
            let t = t0 + f64::from(k) * dt;
            ekf.predict(t, bg, &V3::new(0.0, 0.0, -G), dt);
            if ((t * 1000.0).round() as u64).is_multiple_of(100) {
                ekf.fuse_gnss(t, &V3::zeros(), &V3::zeros(), 0.02, 0.05, 0.05);
            }
        }
        t0 + f64::from(n) * dt
    }

    #[test]
    fn a_switch_to_another_imu_restarts_the_biases() {
        let (b1, b2) = (V3::new(0.005, -0.004, 0.0), V3::new(-0.003, 0.002, 0.0));
        let run = |switch: bool| {
            let mut ekf = Ekf::new(EkfParams::default(), G);
            let t = rest(&mut ekf, 0.0, 30.0, &b1);
            let learnt = ekf.gyro_bias();
            if switch {
                ekf.switch_imu(&b2);
                assert_eq!(ekf.gyro_bias(), b2);
                assert_eq!(ekf.accel_bias(), V3::zeros());
                assert_eq!(ekf.status().imu_switches, 1);
            }
            // The new IMU: its own bias, no accelerometer error.
            let mut worst_tilt = 0.0f64;
            let mut t = t;
            for _ in 0..100 {
                t = rest(&mut ekf, t, 0.1, &b2);
                let (r, p, _) = ekf.attitude().euler_angles();
                worst_tilt = worst_tilt.max(r.hypot(p));
            }
            (learnt, ekf, worst_tilt)
        };
        let (learnt, ekf, worst_tilt) = run(true);
        // The first IMU's roll and pitch biases had been learnt (at rest, against the fixes).
        assert!((learnt - b1).xy().norm() < 5e-4, "learnt {learnt}");
        let s = ekf.status();
        println!("switched: {s:?}; tilt {:.3}°", worst_tilt.to_degrees());
        assert_eq!(s.divergence_resets, 0, "{s:?}");
        assert!(ekf.position().norm() < 0.02, "{}", ekf.position());
        assert!(
            (ekf.gyro_bias() - b2).xy().norm() < 5e-4,
            "{}",
            ekf.gyro_bias()
        );
        assert!(
            worst_tilt < 0.2f64.to_radians(),
            "{}°",
            worst_tilt.to_degrees()
        );
        // Without it the old bias is the new sensor's error: 0.5°/s off, the tilt wanders
        // until the filter has learnt again.
        let (_, old, old_tilt) = run(false);
        println!(
            "not switched: {:?}; tilt {:.3}°",
            old.status(),
            old_tilt.to_degrees()
        );
        assert!(
            old_tilt > 2.0 * worst_tilt,
            "{}° vs {}°",
            old_tilt.to_degrees(),
            worst_tilt.to_degrees()
        );
    }

    #[test]
    fn the_test_ratio_is_innovation_squared_over_gate_squared_variance() {
        let mut ekf = Ekf::new(EkfParams::default(), G);
        ekf.predict(0.0, &V3::zeros(), &V3::new(0.0, 0.0, -G), 0.001);
        ekf.fuse_gnss(0.0, &V3::zeros(), &V3::zeros(), 1.0, 1.0, 0.5);
        // P_pos = 1 (the reset to a 1 m fix), R = 1: s = 2; y = 2 m → 4 / (25 · 2).
        ekf.fuse_gnss(0.0, &V3::new(2.0, 0.0, 0.0), &V3::zeros(), 1.0, 1.0, 0.5);
        assert!((ekf.status().pos_test_ratio - 4.0 / 50.0).abs() < 1e-9);
    }
}
