//! Sensor models, seeded and deterministic: an IMU on each part, GPS, barometer, magnetometer,
//! servo position feedback and the battery monitor. Each sensor samples at its own rate (a
//! whole number of physics steps), draws from its own noise stream, and stamps each sample with
//! its time of validity; GPS samples are delivered after their latency.

use std::collections::VecDeque;

use crate::linkage::Pair;
use crate::math::Vec3;
use crate::rng::Rng;
use crate::truth::{BodyTruth, Truth};

/// One IMU sample, body FRD frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Time of validity, s.
    pub t: f64,
    /// Angular rate, rad/s.
    pub gyro_frd: Vec3,
    /// Specific force at the mount point, m/s².
    pub accel_frd: Vec3,
}

/// One GNSS fix, local NED about the simulator's origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsSample {
    /// Time of validity, s (delivered `latency` later).
    pub t: f64,
    /// Antenna position, NED, m.
    pub position_ned: Vec3,
    /// Antenna velocity, NED, m/s.
    pub velocity_ned: Vec3,
    /// Horizontal accuracy (1σ), m.
    pub h_acc: f64,
    /// Vertical accuracy (1σ), m.
    pub v_acc: f64,
    /// Speed accuracy (1σ), m/s.
    pub s_acc: f64,
}

/// One barometer sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaroSample {
    /// Time of validity, s.
    pub t: f64,
    /// Pressure altitude above mean sea level, m.
    pub altitude_m: f64,
    /// Static pressure, Pa (ISA).
    pub pressure_pa: f64,
    /// Air temperature, °C (ISA).
    pub temperature_c: f64,
}

/// One magnetometer sample, FP FRD frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagSample {
    /// Time of validity, s.
    pub t: f64,
    /// Magnetic field, gauss.
    pub field_frd: Vec3,
}

/// One servo present-position readback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoFeedbackSample {
    /// Time of validity, s.
    pub t: f64,
    /// Shaft angles (roll servo, pitch servo), rad.
    pub shaft_angle: Pair,
}

/// One battery monitor sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatterySample {
    /// Time of validity, s.
    pub t: f64,
    /// Terminal voltage, V.
    pub voltage: f64,
    /// Current drawn, A.
    pub current: f64,
}

/// The samples that became available during one physics step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorOutputs {
    /// TGP IMU.
    pub imu_tgp: Option<ImuSample>,
    /// FP IMU.
    pub imu_fp: Option<ImuSample>,
    /// GNSS.
    pub gps: Option<GpsSample>,
    /// Barometer.
    pub baro: Option<BaroSample>,
    /// Magnetometer.
    pub mag: Option<MagSample>,
    /// Servo feedback.
    pub servo: Option<ServoFeedbackSample>,
    /// Battery monitor.
    pub battery: Option<BatterySample>,
}

/// Fires every `period` steps.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Schedule {
    period: u64,
}

impl Schedule {
    fn new(rate_hz: f64, dt: f64) -> Self {
        Self {
            period: ((1.0 / (rate_hz * dt)).round() as u64).max(1),
        }
    }
    fn due(&self, step: u64) -> bool {
        step.is_multiple_of(self.period)
    }
    fn interval(&self, dt: f64) -> f64 {
        self.period as f64 * dt
    }
}

#[derive(Debug, Clone, PartialEq)]
struct ImuModel {
    cfg: t3_config::Imu,
    sched: Schedule,
    rng: Rng,
    gyro_bias: Vec3,
    accel_bias: Vec3,
    /// The noise and bias-walk scales of one sample (gyro noise, accel noise, gyro walk, accel
    /// walk), from the densities and the sample interval: made once.
    scale: [f64; 4],
}

impl ImuModel {
    fn new(cfg: &t3_config::Imu, dt: f64, mut rng: Rng) -> Self {
        let gyro_bias = Vec3::from_fn(|_, _| cfg.gyro_bias_initial * rng.normal());
        let accel_bias = Vec3::from_fn(|_, _| cfg.accel_bias_initial * rng.normal());
        let sched = Schedule::new(cfg.rate_hz, dt);
        let ts = sched.interval(dt);
        Self {
            cfg: cfg.clone(),
            sched,
            rng,
            gyro_bias,
            accel_bias,
            scale: [
                cfg.gyro_noise_density / ts.sqrt(),
                cfg.accel_noise_density / ts.sqrt(),
                cfg.gyro_bias_walk * ts.sqrt(),
                cfg.accel_bias_walk * ts.sqrt(),
            ],
        }
    }

    fn sample(&mut self, t: f64, body: &BodyTruth, gravity: f64) -> ImuSample {
        let c = &self.cfg;
        let r = Vec3::from(c.position);
        // Acceleration of the mount point; specific force f = Rᵀ·(a − g).
        let a_point = body.acceleration_ned
            + body.rotation
                * (body.angular_acceleration_frd.cross(&r)
                    + body.rates_frd.cross(&body.rates_frd.cross(&r)));
        let f = body.rotation.transpose() * (a_point - Vec3::new(0.0, 0.0, gravity));
        let [gn, an, gw, aw] = self.scale;
        let rng = &mut self.rng;
        let gyro = (body.rates_frd + self.gyro_bias + Vec3::from_fn(|_, _| gn * rng.normal()))
            .map(|x| x.clamp(-c.gyro_range, c.gyro_range));
        let accel = (f + self.accel_bias + Vec3::from_fn(|_, _| an * rng.normal()))
            .map(|x| x.clamp(-c.accel_range, c.accel_range));
        self.gyro_bias += Vec3::from_fn(|_, _| gw * rng.normal());
        self.accel_bias += Vec3::from_fn(|_, _| aw * rng.normal());
        ImuSample {
            t,
            gyro_frd: gyro,
            accel_frd: accel,
        }
    }
}

/// All sensors of the vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorSuite {
    dt: f64,
    gravity: f64,
    origin_altitude: f64,
    imu_tgp: ImuModel,
    imu_fp: ImuModel,
    gps: t3_config::Gps,
    gps_sched: Schedule,
    gps_rng: Rng,
    gps_queue: VecDeque<GpsSample>,
    baro: t3_config::Baro,
    baro_sched: Schedule,
    baro_rng: Rng,
    baro_bias: f64,
    mag: t3_config::Mag,
    mag_sched: Schedule,
    mag_rng: Rng,
    servo: t3_config::ServoFeedback,
    servo_sched: Schedule,
    servo_rng: Rng,
    battery: t3_config::BatterySensor,
    battery_sched: Schedule,
    battery_rng: Rng,
}

impl SensorSuite {
    /// The sensors of `vehicle` at physics step `dt`, noise from `seed`; `origin_altitude` is
    /// the altitude above mean sea level of the NED origin, m.
    pub fn new(vehicle: &t3_config::Vehicle, dt: f64, seed: u64, origin_altitude: f64) -> Self {
        let s = &vehicle.sensors;
        let gps_sched = Schedule::new(s.gps.rate_hz, dt);
        let queue_len = (s.gps.latency / gps_sched.interval(dt)).ceil() as usize + 2;
        Self {
            dt,
            gravity: vehicle.gravity,
            origin_altitude,
            imu_tgp: ImuModel::new(&s.imu_tgp, dt, Rng::stream(seed, 1)),
            imu_fp: ImuModel::new(&s.imu_fp, dt, Rng::stream(seed, 2)),
            gps: s.gps.clone(),
            gps_sched,
            gps_rng: Rng::stream(seed, 3),
            gps_queue: VecDeque::with_capacity(queue_len),
            baro: s.baro.clone(),
            baro_sched: Schedule::new(s.baro.rate_hz, dt),
            baro_rng: Rng::stream(seed, 4),
            baro_bias: 0.0,
            mag: s.mag.clone(),
            mag_sched: Schedule::new(s.mag.rate_hz, dt),
            mag_rng: Rng::stream(seed, 5),
            servo: s.servo_feedback.clone(),
            servo_sched: Schedule::new(s.servo_feedback.rate_hz, dt),
            servo_rng: Rng::stream(seed, 6),
            battery: s.battery.clone(),
            battery_sched: Schedule::new(s.battery.rate_hz, dt),
            battery_rng: Rng::stream(seed, 7),
        }
    }

    /// The present (gyro, accelerometer) biases of an IMU — truth, for estimator tests.
    pub fn imu_bias(&self, part: crate::state::Part) -> (Vec3, Vec3) {
        let imu = match part {
            crate::state::Part::Tgp => &self.imu_tgp,
            crate::state::Part::Fp => &self.imu_fp,
        };
        (imu.gyro_bias, imu.accel_bias)
    }

    /// Samples the sensors due at physics step `step` (time `truth.t`).
    pub fn sample(&mut self, step: u64, truth: &Truth) -> SensorOutputs {
        let mut out = SensorOutputs::default();
        self.sample_into(step, truth, &mut out);
        out
    }

    /// [`sample`](Self::sample) into `out` (every field written: a sensor not due is `None`).
    pub fn sample_into(&mut self, step: u64, truth: &Truth, out: &mut SensorOutputs) {
        let t = truth.t;
        let dt = self.dt;
        *out = SensorOutputs::default();
        if self.imu_tgp.sched.due(step) {
            out.imu_tgp = Some(self.imu_tgp.sample(t, &truth.tgp, self.gravity));
        }
        if self.imu_fp.sched.due(step) {
            out.imu_fp = Some(self.imu_fp.sample(t, &truth.fp, self.gravity));
        }
        if self.gps_sched.due(step) {
            let g = &self.gps;
            let r = Vec3::from(g.position);
            let fp = &truth.fp;
            let pos = fp.position_ned + fp.rotation * r;
            let vel = fp.velocity_ned + fp.rotation * fp.rates_frd.cross(&r);
            let rng = &mut self.gps_rng;
            let noise_p = Vec3::new(
                g.horizontal_noise * rng.normal(),
                g.horizontal_noise * rng.normal(),
                g.vertical_noise * rng.normal(),
            );
            let noise_v = Vec3::from_fn(|_, _| g.velocity_noise * rng.normal());
            if self.gps_queue.len() == self.gps_queue.capacity() {
                self.gps_queue.pop_front();
            }
            self.gps_queue.push_back(GpsSample {
                t,
                position_ned: pos + noise_p,
                velocity_ned: vel + noise_v,
                h_acc: g.horizontal_noise,
                v_acc: g.vertical_noise,
                s_acc: g.velocity_noise,
            });
        }
        if self
            .gps_queue
            .front()
            .is_some_and(|front| front.t + self.gps.latency <= t + 1e-9)
        {
            out.gps = self.gps_queue.pop_front();
        }
        if self.baro_sched.due(step) {
            let ts = self.baro_sched.interval(dt);
            self.baro_bias += self.baro.bias_walk * ts.sqrt() * self.baro_rng.normal();
            let alt = self.origin_altitude - truth.fp.position_ned[2]
                + self.baro_bias
                + self.baro.noise * self.baro_rng.normal();
            out.baro = Some(BaroSample {
                t,
                altitude_m: alt,
                pressure_pa: 101_325.0 * (1.0 - 2.255_77e-5 * alt).powf(5.255_88),
                temperature_c: 15.0 - 0.0065 * alt,
            });
        }
        if self.mag_sched.due(step) {
            let field = truth.fp.rotation.transpose() * Vec3::from(self.mag.field_ned);
            let rng = &mut self.mag_rng;
            let n = self.mag.noise;
            out.mag = Some(MagSample {
                t,
                field_frd: field + Vec3::from_fn(|_, _| n * rng.normal()),
            });
        }
        if self.servo_sched.due(step) {
            let res = self.servo.resolution_deg.to_radians();
            let noise = self.servo.noise_deg.to_radians();
            let rng = &mut self.servo_rng;
            let read = truth.servo.shaft_angle.map(|b| {
                let v = b + noise * rng.normal();
                if res > 0.0 {
                    (v / res).round() * res
                } else {
                    v
                }
            });
            out.servo = Some(ServoFeedbackSample {
                t,
                shaft_angle: read,
            });
        }
        if self.battery_sched.due(step) {
            let rng = &mut self.battery_rng;
            out.battery = Some(BatterySample {
                t,
                voltage: truth.battery.voltage + self.battery.voltage_noise * rng.normal(),
                current: truth.battery.current + self.battery.current_noise * rng.normal(),
            });
        }
    }
}
