//! Position and velocity estimation: a Kalman filter per NED axis with states position, velocity
//! and accelerometer bias (and, on the down axis, the barometer offset), driven by the FP
//! accelerometer rotated into NED, corrected by GNSS position and velocity (delayed by the
//! receiver's latency: each fix is compared with the state of its own epoch from a short history,
//! and the correction is applied to the present state) and by the barometer. Every measurement
//! passes an innovation gate (5σ).

use nalgebra::{SMatrix, SVector, Vector3};

type V3 = Vector3<f64>;
const N: usize = 4; // p, v, accel bias, baro offset (only observable on the down axis)
type X = SVector<f64, N>;
type P = SMatrix<f64, N, N>;

/// Noise and gate settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionEstimatorParams {
    /// Accelerometer noise fed to the process model, m/s² (1σ over one tick).
    pub accel_noise: f64,
    /// Accelerometer bias random walk, m/s³/√Hz.
    pub accel_bias_walk: f64,
    /// Baro offset random walk, m/√s.
    pub baro_offset_walk: f64,
    /// Barometer noise, m.
    pub baro_noise: f64,
    /// Innovation gate, σ.
    pub gate_sigma: f64,
}

impl Default for PositionEstimatorParams {
    fn default() -> Self {
        Self { accel_noise: 0.35, accel_bias_walk: 0.003, baro_offset_walk: 0.01, baro_noise: 0.15, gate_sigma: 5.0 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Axis {
    x: X,
    p: P,
}

impl Axis {
    fn new(pos_var: f64, vel_var: f64, bias_var: f64, baro_var: f64) -> Self {
        Self { x: X::zeros(), p: P::from_diagonal(&X::new(pos_var, vel_var, bias_var, baro_var)) }
    }

    fn predict(&mut self, accel: f64, dt: f64, q_acc: f64, q_bias: f64, q_baro: f64) {
        let (p, v, b, o) = (self.x[0], self.x[1], self.x[2], self.x[3]);
        let a = accel - b;
        self.x = X::new(p + v * dt + 0.5 * a * dt * dt, v + a * dt, b, o);
        let mut f = P::identity();
        f[(0, 1)] = dt;
        f[(0, 2)] = -0.5 * dt * dt;
        f[(1, 2)] = -dt;
        let mut q = P::zeros();
        let s = q_acc * q_acc;
        q[(0, 0)] = 0.25 * dt.powi(4) * s;
        q[(0, 1)] = 0.5 * dt.powi(3) * s;
        q[(1, 0)] = q[(0, 1)];
        q[(1, 1)] = dt * dt * s;
        q[(2, 2)] = q_bias * q_bias * dt;
        q[(3, 3)] = q_baro * q_baro * dt;
        self.p = f * self.p * f.transpose() + q;
    }

    /// Scalar update with measurement row `h`, innovation `y`, variance `r`; false when gated.
    fn update(&mut self, h: &SVector<f64, N>, y: f64, r: f64, gate: f64) -> bool {
        let ph = self.p * h;
        let s = h.dot(&ph) + r;
        if !(s > 0.0) || y * y > gate * gate * s {
            return false;
        }
        let k = ph / s;
        self.x += k * y;
        let i_kh = P::identity() - k * h.transpose();
        // Joseph form: stays symmetric positive definite.
        self.p = i_kh * self.p * i_kh.transpose() + k * k.transpose() * r;
        true
    }
}

/// A past estimate, for fusing delayed measurements.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Past {
    t: f64,
    p: V3,
    v: V3,
}

const HISTORY: usize = 128;

/// Position, velocity and acceleration in local NED.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionEstimator {
    params: PositionEstimatorParams,
    axes: [Axis; 3],
    accel_ned: V3,
    history: [Past; HISTORY],
    head: usize,
    filled: usize,
    initialised: bool,
    last_gnss: Option<f64>,
    baro_initialised: bool,
    rejected: u32,
    resets: u32,
}

/// One GNSS measurement in local NED.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GnssMeasurement {
    /// Epoch, s.
    pub t: f64,
    /// Position, NED, m.
    pub position: V3,
    /// Velocity, NED, m/s.
    pub velocity: V3,
    /// Horizontal accuracy, m.
    pub h_acc: f64,
    /// Vertical accuracy, m.
    pub v_acc: f64,
    /// Speed accuracy, m/s.
    pub s_acc: f64,
}

impl PositionEstimator {
    /// A filter that waits for its first GNSS fix.
    pub fn new(params: PositionEstimatorParams) -> Self {
        Self {
            params,
            axes: [Axis::new(100.0, 1.0, 0.04, 0.0), Axis::new(100.0, 1.0, 0.04, 0.0), Axis::new(100.0, 1.0, 0.04, 4.0)],
            accel_ned: V3::zeros(),
            history: [Past::default(); HISTORY],
            head: 0,
            filled: 0,
            initialised: false,
            last_gnss: None,
            baro_initialised: false,
            rejected: 0,
            resets: 0,
        }
    }

    /// Position, NED, m.
    pub fn position(&self) -> V3 {
        V3::new(self.axes[0].x[0], self.axes[1].x[0], self.axes[2].x[0])
    }
    /// Velocity, NED, m/s.
    pub fn velocity(&self) -> V3 {
        V3::new(self.axes[0].x[1], self.axes[1].x[1], self.axes[2].x[1])
    }
    /// Bias-corrected acceleration, NED, m/s².
    pub fn acceleration(&self) -> V3 {
        self.accel_ned
    }
    /// Accelerometer bias estimate in NED, m/s².
    pub fn accel_bias(&self) -> V3 {
        V3::new(self.axes[0].x[2], self.axes[1].x[2], self.axes[2].x[2])
    }
    /// Position standard deviations, m.
    pub fn position_std(&self) -> V3 {
        V3::new(self.axes[0].p[(0, 0)].sqrt(), self.axes[1].p[(0, 0)].sqrt(), self.axes[2].p[(0, 0)].sqrt())
    }
    /// Has fused a first fix.
    pub fn initialised(&self) -> bool {
        self.initialised
    }
    /// Measurements refused by the innovation gate so far.
    pub fn rejected(&self) -> u32 {
        self.rejected
    }
    /// Resets to a GNSS fix after a fusion timeout so far.
    pub fn resets(&self) -> u32 {
        self.resets
    }
    /// Seconds since the last fused GNSS fix at time `now` (∞ before the first).
    pub fn gnss_age(&self, now: f64) -> f64 {
        self.last_gnss.map(|t| now - t).unwrap_or(f64::INFINITY)
    }

    /// Prediction with the specific force rotated into NED (`f_ned = R·f_body`), `g` m/s².
    pub fn predict(&mut self, t: f64, f_ned: &V3, gravity: f64, dt: f64) {
        if !self.initialised || !(dt > 0.0 && dt < 0.1) || !f_ned.iter().all(|x| x.is_finite()) {
            return;
        }
        let a = f_ned + V3::new(0.0, 0.0, gravity);
        let pr = self.params;
        for (i, ax) in self.axes.iter_mut().enumerate() {
            let q_baro = if i == 2 { pr.baro_offset_walk } else { 0.0 };
            ax.predict(a[i], dt, pr.accel_noise, pr.accel_bias_walk, q_baro);
        }
        self.accel_ned = a - self.accel_bias();
        self.history[self.head] = Past { t, p: self.position(), v: self.velocity() };
        self.head = (self.head + 1) % HISTORY;
        self.filled = (self.filled + 1).min(HISTORY);
    }

    fn past(&self, t: f64) -> Option<Past> {
        // Newest first; the entry closest to t.
        (0..self.filled)
            .map(|k| self.history[(self.head + HISTORY - 1 - k) % HISTORY])
            .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
    }

    /// Fuses a GNSS fix (delayed: compared with the estimate of its own epoch).
    pub fn fuse_gnss(&mut self, m: &GnssMeasurement) {
        if !m.position.iter().chain(m.velocity.iter()).all(|x| x.is_finite()) {
            return;
        }
        // A filter whose fixes have all been refused for a second has diverged: start again from
        // the fix (PX4's reset on fusion timeout).
        let timed_out = self.last_gnss.is_some_and(|t| m.t - t > 1.0);
        if !self.initialised || timed_out {
            if timed_out {
                self.resets += 1;
                self.baro_initialised = false;
            }
            for i in 0..3 {
                self.axes[i].x[0] = m.position[i];
                self.axes[i].x[1] = m.velocity[i];
                self.axes[i].p[(0, 0)] = if i == 2 { m.v_acc } else { m.h_acc }.powi(2).max(1e-4);
                self.axes[i].p[(1, 1)] = m.s_acc.powi(2).max(1e-4);
            }
            self.initialised = true;
            self.last_gnss = Some(m.t);
            return;
        }
        let then = self.past(m.t).unwrap_or(Past { t: m.t, p: self.position(), v: self.velocity() });
        let gate = self.params.gate_sigma;
        let hp = SVector::<f64, N>::new(1.0, 0.0, 0.0, 0.0);
        let hv = SVector::<f64, N>::new(0.0, 1.0, 0.0, 0.0);
        let mut fused = false;
        for i in 0..3 {
            let sp = if i == 2 { m.v_acc } else { m.h_acc }.max(0.01);
            let sv = m.s_acc.max(0.01);
            let ax = &mut self.axes[i];
            let ok_p = ax.update(&hp, m.position[i] - then.p[i], sp * sp, gate);
            let ok_v = ax.update(&hv, m.velocity[i] - then.v[i], sv * sv, gate);
            fused |= ok_p || ok_v;
            self.rejected += u32::from(!ok_p) + u32::from(!ok_v);
        }
        if fused {
            self.last_gnss = Some(m.t);
        }
    }

    /// Fuses a barometric altitude (m above the local origin, positive up).
    pub fn fuse_baro(&mut self, height: f64) {
        if !self.initialised || !height.is_finite() {
            return;
        }
        // baro height = −p_d + offset
        let h = SVector::<f64, N>::new(-1.0, 0.0, 0.0, 1.0);
        let ax = &mut self.axes[2];
        if !self.baro_initialised {
            ax.x[3] = height + ax.x[0];
            self.baro_initialised = true;
            return;
        }
        let y = height - (-ax.x[0] + ax.x[3]);
        let r = self.params.baro_noise.powi(2);
        if !ax.update(&h, y, r, self.params.gate_sigma) {
            self.rejected += 1;
        }
    }
}
