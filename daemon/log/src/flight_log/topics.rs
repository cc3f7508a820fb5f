//! The flight log's topics: their formats (PX4's names where one exists, `t3_` for ours), how
//! often each is written ([`INTERVALS_MS`], PX4's default logging profile) and what one tick
//! writes into them — the replay rows every tick, the other samples and estimates at their rates,
//! the rarely changing state when it changes, and the parameters.

use t3_core::FuselageMode;

use super::LogSample;
use super::row::{CORE_INPUT_LEN, CORE_OUTPUT_LEN, core_input_row, core_output_row};
use crate::ulog::{FieldType as T, Format, Writer};

pub(super) fn formats() -> Vec<Format> {
    let f = |name, fields| Format { name, fields };
    vec![
        f("vehicle_attitude", vec![(T::F32, 4, "q")]),
        f("t3_tgp_attitude", vec![(T::F32, 4, "q")]),
        f(
            "vehicle_angular_velocity",
            vec![(T::F32, 3, "xyz"), (T::F32, 3, "tgp_xyz")],
        ),
        f(
            "vehicle_local_position",
            vec![
                (T::F32, 1, "x"),
                (T::F32, 1, "y"),
                (T::F32, 1, "z"),
                (T::F32, 1, "vx"),
                (T::F32, 1, "vy"),
                (T::F32, 1, "vz"),
                (T::F32, 1, "ax"),
                (T::F32, 1, "ay"),
                (T::F32, 1, "az"),
                (T::Bool, 1, "xy_valid"),
            ],
        ),
        f("t3_joint", vec![(T::F32, 1, "roll"), (T::F32, 1, "pitch")]),
        f(
            "t3_attitude_setpoint",
            vec![
                (T::F32, 4, "q_tgp_d"),
                (T::F32, 4, "q_fp_d"),
                (T::F32, 1, "thrust"),
            ],
        ),
        f(
            "vehicle_rates_setpoint",
            vec![(T::F32, 3, "xyz"), (T::F32, 3, "tgp_xyz")],
        ),
        f(
            "t3_torque_setpoint",
            vec![(T::F32, 3, "tgp"), (T::F32, 3, "fp")],
        ),
        f(
            "t3_allocation",
            vec![
                (T::F32, 1, "tau_roll"),
                (T::F32, 1, "tau_pitch"),
                (T::F32, 1, "tau_unproduced"),
                (T::F32, 3, "tau_rotors"),
            ],
        ),
        f(
            "t3_joint_force",
            vec![(T::F32, 3, "on_fp"), (T::F32, 3, "on_tgp")],
        ),
        f(
            "actuator_motors",
            vec![(T::F32, 4, "control"), (T::F32, 4, "thrust_n")],
        ),
        f("t3_servo", vec![(T::U8, 1, "mode"), (T::F32, 2, "value")]),
        f(
            "sensor_combined",
            vec![(T::F32, 3, "gyro_rad"), (T::F32, 3, "accelerometer_m_s2")],
        ),
        f(
            "t3_sensor_fp",
            vec![(T::F32, 3, "gyro_rad"), (T::F32, 3, "accelerometer_m_s2")],
        ),
        f(
            "vehicle_gps_position",
            vec![
                (T::F64, 1, "latitude_deg"),
                (T::F64, 1, "longitude_deg"),
                (T::F64, 1, "altitude_msl_m"),
                (T::F32, 1, "vel_n_m_s"),
                (T::F32, 1, "vel_e_m_s"),
                (T::F32, 1, "vel_d_m_s"),
                (T::F32, 1, "eph"),
                (T::F32, 1, "epv"),
                (T::U8, 1, "satellites_used"),
            ],
        ),
        f(
            "vehicle_air_data",
            vec![
                (T::F32, 1, "baro_alt_meter"),
                (T::F32, 1, "baro_pressure_pa"),
            ],
        ),
        f("vehicle_magnetometer", vec![(T::F32, 3, "magnetometer_ga")]),
        f(
            "vehicle_status",
            vec![
                (T::U8, 1, "arming_state"),
                (T::U8, 1, "nav_state"),
                (T::U8, 1, "failsafe"),
            ],
        ),
        f(
            "t3_failsafe",
            vec![(T::I32, 1, "active"), (T::U8, 1, "action")],
        ),
        f(
            "t3_fuselage_mode",
            vec![
                (T::U8, 1, "mode"),
                (T::F32, 1, "roll"),
                (T::F32, 1, "pitch"),
            ],
        ),
        f(
            "battery_status",
            vec![
                (T::F32, 1, "voltage_v"),
                (T::F32, 1, "current_a"),
                (T::F32, 1, "remaining"),
            ],
        ),
        f(
            "vehicle_local_position_setpoint",
            vec![
                (T::F32, 1, "x"),
                (T::F32, 1, "y"),
                (T::F32, 1, "z"),
                (T::F32, 1, "vx"),
                (T::F32, 1, "vy"),
                (T::F32, 1, "vz"),
                (T::F32, 3, "acceleration"),
                (T::F32, 1, "yaw"),
            ],
        ),
        f("t3_servo_feedback", vec![(T::F32, 2, "shaft_angle")]),
        // Replay: the core's inputs and outputs of every tick, exact (doubles).
        f("t3_core_input", vec![(T::F64, CORE_INPUT_LEN, "v")]),
        f("t3_core_output", vec![(T::F64, CORE_OUTPUT_LEN, "v")]),
        f(
            "t3_truth",
            vec![
                (T::F32, 3, "fp_position"),
                (T::F32, 4, "q_fp"),
                (T::F32, 4, "q_tgp"),
                (T::F32, 2, "joint"),
            ],
        ),
    ]
}

/// The least time between two samples of a topic, ms, as PX4's default logging profile
/// (`logged_topics.cpp`) has it for the topic of that name or of that kind; 0 writes every
/// tick. The replay rows (`t3_core_input`, `t3_core_output`) and the IMU samples
/// (`sensor_combined`, PX4's estimator-replay input, and the fuselage's) are written every tick;
/// a topic not listed here is too.
pub const INTERVALS_MS: &[(&str, u64)] = &[
    ("vehicle_attitude", 50),
    ("t3_tgp_attitude", 50),
    ("vehicle_angular_velocity", 20),
    ("vehicle_local_position", 100),
    ("t3_joint", 50),
    ("t3_attitude_setpoint", 50),
    ("vehicle_rates_setpoint", 20),
    ("t3_torque_setpoint", 20),
    ("t3_allocation", 20),
    ("t3_joint_force", 50),
    ("actuator_motors", 100),
    ("t3_servo", 100),
    ("sensor_combined", 0),
    ("t3_sensor_fp", 0),
    ("vehicle_gps_position", 100),
    ("vehicle_air_data", 200),
    ("vehicle_magnetometer", 200),
    ("battery_status", 200),
    ("vehicle_local_position_setpoint", 100),
    ("t3_servo_feedback", 100),
    ("t3_core_input", 0),
    ("t3_core_output", 0),
    // PX4's SITL logs its ground truth at 100 Hz (attitude) and 50 Hz (position).
    ("t3_truth", 10),
];

/// When each topic was last written into a file, so each keeps its interval.
#[derive(Debug, Default)]
pub(super) struct Pacer {
    last: Vec<(&'static str, u64)>,
}

impl Pacer {
    /// Whether a sample of `name` at `t` (µs) is due, marking it written if so.
    fn due(&mut self, name: &'static str, t: u64) -> bool {
        let every = INTERVALS_MS
            .iter()
            .find(|(n, _)| *n == name)
            .map_or(0, |(_, ms)| ms * 1000);
        match self.last.iter_mut().find(|(n, _)| *n == name) {
            Some((_, last)) if t < last.saturating_add(every) => false,
            Some((_, last)) => {
                *last = t;
                true
            }
            None => {
                self.last.push((name, t));
                true
            }
        }
    }
}

/// A writer that writes a topic's sample only when its interval has passed.
struct Paced<'a> {
    w: &'a mut Writer,
    pacer: &'a mut Pacer,
    t: u64,
}

impl Paced<'_> {
    fn data(&mut self, name: &'static str, values: &[f64]) {
        if self.pacer.due(name, self.t) {
            self.w.data(name, self.t, values);
        }
    }
}

fn q(q: &nalgebra::UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// PX4's `nav_state` numbers of our modes.
fn nav_state(m: t3_vehicle::commander::FlightMode) -> f64 {
    use t3_vehicle::commander::FlightMode as F;
    f64::from(match m {
        F::Manual => 0u8,
        F::Altitude => 1,
        F::Position => 2,
        F::Mission => 3,
        F::Hold => 4,
        F::Return => 5,
        F::Stabilized => 15,
        F::Offboard => 14,
        F::Takeoff => 17,
        F::Land => 18,
        F::Orbit => 21,
        F::FollowTarget => 19,
    })
}

/// Writes one tick's topics, each when its interval has passed (`pacer`).
pub(super) fn write_sample(w: &mut Writer, pacer: &mut Pacer, s: &LogSample) {
    let t = s.tick.now.as_micros();
    let w = &mut Paced { w, pacer, t };
    let e = &s.snapshot.estimate;
    let c = &s.core;
    w.data("vehicle_attitude", &q(&e.q_fp));
    w.data("t3_tgp_attitude", &q(&e.q_tgp));
    let r = [e.rates_fp, e.rates_tgp];
    w.data(
        "vehicle_angular_velocity",
        &[r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2]],
    );
    let (p, v, a) = (e.position, e.velocity, e.acceleration);
    w.data(
        "vehicle_local_position",
        &[
            p[0],
            p[1],
            p[2],
            v[0],
            v[1],
            v[2],
            a[0],
            a[1],
            a[2],
            f64::from(u8::from(e.healthy)),
        ],
    );
    w.data("t3_joint", &[e.joint[0], e.joint[1]]);
    let unit = nalgebra::UnitQuaternion::identity();
    let mut sp = q(&c.q_tgp_sp.unwrap_or(unit)).to_vec();
    sp.extend(q(&c.q_fp_sp.unwrap_or(unit)));
    sp.push(c.thrust);
    w.data("t3_attitude_setpoint", &sp);
    let (rf, rt) = (c.rates_fp_sp, c.rates_tgp_sp);
    w.data(
        "vehicle_rates_setpoint",
        &[rf[0], rf[1], rf[2], rt[0], rt[1], rt[2]],
    );
    let (tt, tf) = (c.tau_tgp_total, c.tau_fp_total);
    w.data(
        "t3_torque_setpoint",
        &[tt[0], tt[1], tt[2], tf[0], tf[1], tf[2]],
    );
    let al = &c.allocation;
    w.data(
        "t3_allocation",
        &[
            al.tau_roll,
            al.tau_pitch,
            al.tau_unproduced,
            al.tau_rotors[0],
            al.tau_rotors[1],
            al.tau_rotors[2],
        ],
    );
    let (ff, ft) = (c.forces.on_fp, c.forces.on_tgp);
    w.data(
        "t3_joint_force",
        &[ff[0], ff[1], ff[2], ft[0], ft[1], ft[2]],
    );
    let m = s.snapshot.actuators.motors();
    let n = c.mixer.thrust;
    w.data(
        "actuator_motors",
        &[m[0], m[1], m[2], m[3], n[0], n[1], n[2], n[3]],
    );
    let (mode, val) = match c.servo {
        t3_hal::types::ServoOutput::Off => (0.0, [0.0; 2]),
        t3_hal::types::ServoOutput::Angle(a) => (1.0, a),
        t3_hal::types::ServoOutput::Torque(x) => (2.0, x),
    };
    w.data("t3_servo", &[mode, val[0], val[1]]);
    if let Some(i) = s.tick.imu_tgp {
        let (g, a) = (i.gyro_frd, i.accel_frd);
        w.data("sensor_combined", &[g[0], g[1], g[2], a[0], a[1], a[2]]);
    }
    if let Some(i) = s.tick.imu_fp {
        let (g, a) = (i.gyro_frd, i.accel_frd);
        w.data("t3_sensor_fp", &[g[0], g[1], g[2], a[0], a[1], a[2]]);
    }
    if let Some(g) = s.tick.gnss {
        let v = g.velocity_ned;
        w.data(
            "vehicle_gps_position",
            &[
                g.position.lat_deg,
                g.position.lon_deg,
                g.position.alt_m,
                v[0],
                v[1],
                v[2],
                g.h_acc,
                g.v_acc,
                f64::from(g.satellites),
            ],
        );
    }
    if let Some(b) = s.tick.baro {
        w.data("vehicle_air_data", &[b.altitude_m, b.pressure_pa]);
    }
    if let Some(m) = s.tick.mag {
        let f = m.field_frd;
        w.data("vehicle_magnetometer", &[f[0], f[1], f[2]]);
    }
    if let Some(b) = s.tick.battery {
        w.data("battery_status", &[b.voltage, b.current, s.failsafe.1]);
    }
    let sp = &s.setpoint;
    let (p, v, a) = (sp.position, sp.velocity, sp.acceleration);
    w.data(
        "vehicle_local_position_setpoint",
        &[p[0], p[1], p[2], v[0], v[1], v[2], a[0], a[1], a[2], sp.yaw],
    );
    if let Some(f) = s.tick.servo {
        w.data("t3_servo_feedback", &f.shaft_angle);
    }
    w.data("t3_core_input", &core_input_row(&s.tick, &s.core_input));
    w.data("t3_core_output", &core_output_row(&s.snapshot.actuators));
    if let Some(tr) = &s.truth {
        let mut v = tr.fp_position.to_vec();
        v.extend(tr.q_fp);
        v.extend(tr.q_tgp);
        v.extend(tr.joint);
        w.data("t3_truth", &v);
    }
}

/// The per-tick topics that change rarely, written when they change.
pub(super) fn write_state(w: &mut Writer, t: u64, sample: &LogSample) {
    let s = &sample.snapshot;
    let arming = if s.armed { 2.0 } else { 1.0 };
    let decision = sample.failsafe.0;
    w.data(
        "vehicle_status",
        t,
        &[
            arming,
            nav_state(s.mode),
            f64::from(u8::from(
                decision.action > t3_vehicle::failsafe::Action::Warn,
            )),
        ],
    );
    w.data(
        "t3_failsafe",
        t,
        &[
            f64::from(decision.active.0),
            f64::from(decision.action as u8),
        ],
    );
    let (mode, r, p) = match s.fuselage {
        FuselageMode::Level => (0.0, 0.0, 0.0),
        FuselageMode::Follow => (1.0, 0.0, 0.0),
        FuselageMode::Hold { roll, pitch } => (2.0, roll, pitch),
    };
    w.data("t3_fuselage_mode", t, &[mode, r, p]);
}

pub(super) fn param(w: &mut Writer, index: usize, value: f64) {
    if let Some(def) = t3_vehicle::params::PARAMS.get(index) {
        if def.default.is_int() {
            w.param_i32(def.name, value as i32);
        } else {
            w.param_f32(def.name, value as f32);
        }
    }
}
