//! Flight logs: the flight thread hands each tick's state to a logger thread through a bounded
//! queue (never waiting: a full queue drops the sample and counts it), and the logger writes ULog
//! files (`crate::ulog`) into the log directory — from arm to disarm by default, or always — named
//! by the vehicle's UTC date and time, the oldest removed when the directory exceeds its size limit.
//!
//! Topics carry PX4's names where one exists (`vehicle_attitude`, `vehicle_local_position`,
//! `actuator_motors`, `sensor_combined`, `vehicle_gps_position`, `vehicle_air_data`,
//! `vehicle_magnetometer`, `vehicle_status`) and a `t3_` prefix for ours (the thrust part's
//! attitude, the joint, the setpoints, the allocation, the force estimate, the servos, the
//! fuselage mode).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

use crate::ulog::{FieldType as T, Format, Level, Writer};
use t3_core::{CoreStatus, FuselageMode};
use t3_vehicle::flight_loop::FlightLoop;
use t3_vehicle::status::Snapshot;

/// When a log is written (the configuration's type: arm to disarm by default, always, off).
pub use t3_config::daemon::LogMode;

/// Where and how logs are written.
#[derive(Debug, Clone, PartialEq)]
pub struct LogConfig {
    /// The directory.
    pub dir: PathBuf,
    /// When.
    pub mode: LogMode,
    /// Largest total size of the directory's logs, bytes; the oldest go first.
    pub max_bytes: u64,
}

impl LogConfig {
    /// Logs in `dir`, arm to disarm, within the configuration's default size limit.
    pub fn with_defaults(dir: PathBuf) -> Self {
        Self {
            dir,
            mode: LogMode::OnArm,
            max_bytes: (t3_config::daemon::DEFAULT_LOG_MAX_MB * 1e6) as u64,
        }
    }
}

/// One tick's state, as the flight thread hands it over.
#[derive(Debug, Clone, Copy)]
pub struct LogSample {
    /// The hardware's samples of the tick.
    pub tick: t3_hal::types::Tick,
    /// The vehicle's state after it.
    pub snapshot: Snapshot,
    /// What the flight core computed.
    pub core: CoreStatus,
    /// UTC now, Unix seconds (file names), when the vehicle has a clock.
    pub utc: Option<f64>,
    /// The commander's position setpoint.
    pub setpoint: t3_core::position_control::PositionSetpoint,
    /// In simulation, the truth.
    pub truth: Option<Truth>,
    /// What the flight core was given besides the tick (replay feeds it back).
    pub core_input: CoreInput,
    /// The failsafe monitor's decision, and its estimate of the battery's charge (fraction).
    pub failsafe: (t3_vehicle::failsafe::Decision, f64),
}

/// The flight core's inputs of a tick besides the hardware's samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreInput {
    /// The position setpoint (`None`: none, disarmed).
    pub setpoint: Option<t3_core::position_control::PositionSetpoint>,
    /// The collective thrust limit, N.
    pub thrust_limit: Option<f64>,
    /// The fuselage mode.
    pub fuselage: FuselageMode,
    /// The servo mode.
    pub servo_mode: t3_core::ServoMode,
    /// The IMU the failsafe monitor declared failed.
    pub failed_imu: Option<t3_hal::types::Part>,
    /// The servos were declared failed.
    pub servo_failed: bool,
}

/// The simulator's truth of a tick (logged as `t3_truth`).
pub use t3_hal::TruthSample as Truth;

/// What goes to the logger (moved through a preallocated queue: nothing is allocated per tick).
#[derive(Debug, Clone, Copy)]
#[allow(clippy::large_enum_variant)] // a sample is the common case; boxing it would allocate
pub enum LogRecord {
    /// A tick.
    Sample(LogSample),
    /// A parameter changed (index into the table, value).
    Param(usize, f64),
}

/// The flight thread's end: sends without waiting.
#[derive(Debug, Clone)]
pub struct LogSender {
    tx: SyncSender<LogRecord>,
    dropped: Arc<AtomicU64>,
    failing: Arc<std::sync::atomic::AtomicBool>,
}

impl LogSender {
    /// Hands a record over; drops (and counts) it when the queue is full.
    pub fn send(&self, r: LogRecord) {
        match self.tx.try_send(r) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
            Err(TrySendError::Disconnected(_)) => {}
        }
    }

    /// The log is being written (false while a file cannot be opened or written: a full or
    /// read-only disk; SYS_STATUS's logging health and a STATUSTEXT say so).
    pub fn healthy(&self) -> bool {
        !self.failing.load(Ordering::Relaxed)
    }

    /// Hands a record over, waiting for room: for lockstep runs (the mission runner), where time
    /// is not real and a replayable log must have every tick.
    pub fn send_blocking(&self, r: LogRecord) {
        let _ = self.tx.send(r);
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// Starts the logger thread; `params` are the values at start (index, value).
pub fn start(
    cfg: LogConfig,
    params: Vec<(usize, f64)>,
    vehicle: &t3_config::Vehicle,
) -> std::io::Result<(LogSender, std::thread::JoinHandle<()>)> {
    // The vehicle as TOML in every log (`t3_vehicle`): replay rebuilds the same flight core.
    let vehicle = toml::to_string(vehicle).unwrap_or_default();
    // One second of ticks at 500 Hz.
    let (tx, rx) = std::sync::mpsc::sync_channel(512);
    let dropped = Arc::new(AtomicU64::new(0));
    let failing = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let (d, f) = (dropped.clone(), failing.clone());
    let handle = std::thread::Builder::new()
        .name("logger".into())
        .spawn(move || run(cfg, params, vehicle, rx, d, &Failures::new(f)))?;
    Ok((
        LogSender {
            tx,
            dropped,
            failing,
        },
        handle,
    ))
}

/// A UTC time as `YYYY-MM-DD_HH-MM-SS` (the proleptic Gregorian calendar, no time zone).
pub fn file_stamp(utc: f64) -> String {
    let secs = if utc.is_finite() && utc > 0.0 {
        utc as i64
    } else {
        0
    };
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Days since 1970-01-01 to a civil date (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}-{m:02}-{d:02}_{:02}-{:02}-{:02}",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}

fn formats() -> Vec<Format> {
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

/// Doubles in a `t3_core_input` row.
pub const CORE_INPUT_LEN: usize = 63;
/// Doubles in a `t3_core_output` row.
pub const CORE_OUTPUT_LEN: usize = 8;

/// A tick and the core's other inputs as one row of doubles (presence flags first per sample).
pub fn core_input_row(tick: &t3_hal::types::Tick, c: &CoreInput) -> [f64; CORE_INPUT_LEN] {
    use t3_hal::types::FixType;
    let mut r = [0.0; CORE_INPUT_LEN];
    let mut k = 0;
    let mut put = |vals: &[f64]| {
        for v in vals {
            r[k] = *v;
            k += 1;
        }
    };
    for imu in [tick.imu_tgp, tick.imu_fp] {
        match imu {
            Some(i) => put(&[
                1.0,
                i.t.as_micros() as f64,
                i.gyro_frd[0],
                i.gyro_frd[1],
                i.gyro_frd[2],
                i.accel_frd[0],
                i.accel_frd[1],
                i.accel_frd[2],
                f64::from(i.count),
            ]),
            None => put(&[0.0; 9]),
        }
    }
    match tick.gnss {
        Some(g) => put(&[
            1.0,
            g.t.as_micros() as f64,
            g.position.lat_deg,
            g.position.lon_deg,
            g.position.alt_m,
            g.velocity_ned[0],
            g.velocity_ned[1],
            g.velocity_ned[2],
            g.h_acc,
            g.v_acc,
            g.s_acc,
            match g.fix {
                FixType::None => 0.0,
                FixType::Fix2d => 2.0,
                FixType::Fix3d => 3.0,
                FixType::RtkFloat => 5.0,
                FixType::RtkFixed => 6.0,
            },
            f64::from(g.satellites),
        ]),
        None => put(&[0.0; 13]),
    }
    match tick.baro {
        Some(b) => put(&[
            1.0,
            b.t.as_micros() as f64,
            b.pressure_pa,
            b.altitude_m,
            b.temperature_c,
        ]),
        None => put(&[0.0; 5]),
    }
    match tick.mag {
        Some(m) => put(&[
            1.0,
            m.t.as_micros() as f64,
            m.field_frd[0],
            m.field_frd[1],
            m.field_frd[2],
        ]),
        None => put(&[0.0; 5]),
    }
    match tick.servo {
        Some(s) => put(&[
            1.0,
            s.t.as_micros() as f64,
            s.shaft_angle[0],
            s.shaft_angle[1],
        ]),
        None => put(&[0.0; 4]),
    }
    match c.setpoint {
        Some(sp) => put(&[
            1.0,
            sp.position[0],
            sp.position[1],
            sp.position[2],
            sp.velocity[0],
            sp.velocity[1],
            sp.velocity[2],
            sp.acceleration[0],
            sp.acceleration[1],
            sp.acceleration[2],
            sp.yaw,
        ]),
        None => put(&[0.0; 11]),
    }
    put(&[
        c.thrust_limit.map_or(0.0, |_| 1.0),
        c.thrust_limit.unwrap_or(0.0),
    ]);
    let (m, a, b) = match c.fuselage {
        FuselageMode::Level => (0.0, 0.0, 0.0),
        FuselageMode::Follow => (1.0, 0.0, 0.0),
        FuselageMode::Hold { roll, pitch } => (2.0, roll, pitch),
    };
    put(&[m, a, b]);
    put(&[match c.servo_mode {
        t3_core::ServoMode::Torque => 0.0,
        t3_core::ServoMode::Position => 1.0,
    }]);
    // The failsafe monitor's degradations: bit 0 TGP IMU failed, 1 FP IMU failed, 2 servos.
    let imu = match c.failed_imu {
        Some(t3_hal::types::Part::Tgp) => 1,
        Some(t3_hal::types::Part::Fp) => 2,
        None => 0,
    };
    put(&[f64::from(imu | (u8::from(c.servo_failed) << 2))]);
    r
}

/// The tick, the core's other inputs and the tick's time back from a row.
pub fn core_input_from_row(t_us: u64, r: &[f64]) -> Option<(t3_hal::types::Tick, CoreInput)> {
    use t3_hal::types::*;
    // 62: written before the failsafe monitor's degradations were logged (none then).
    if r.len() != CORE_INPUT_LEN && r.len() != 62 {
        return None;
    }
    let degraded = r.get(62).map_or(0, |x| *x as u8);
    let ts = |x: f64| Timestamp::from_micros(x as u64);
    let v3 = |a: f64, b: f64, c: f64| nalgebra::Vector3::new(a, b, c);
    let imu = |o: usize| {
        (r[o] == 1.0).then(|| ImuSample {
            t: ts(r[o + 1]),
            gyro_frd: v3(r[o + 2], r[o + 3], r[o + 4]),
            accel_frd: v3(r[o + 5], r[o + 6], r[o + 7]),
            count: r[o + 8] as u32,
        })
    };
    let g = 18;
    let gnss = (r[g] == 1.0).then(|| GnssSample {
        t: ts(r[g + 1]),
        position: t3_hal::geo::GeoPoint {
            lat_deg: r[g + 2],
            lon_deg: r[g + 3],
            alt_m: r[g + 4],
        },
        velocity_ned: v3(r[g + 5], r[g + 6], r[g + 7]),
        h_acc: r[g + 8],
        v_acc: r[g + 9],
        s_acc: r[g + 10],
        fix: match r[g + 11] as u8 {
            2 => FixType::Fix2d,
            3 => FixType::Fix3d,
            5 => FixType::RtkFloat,
            6 => FixType::RtkFixed,
            _ => FixType::None,
        },
        satellites: r[g + 12] as u8,
    });
    let b = 31;
    let baro = (r[b] == 1.0).then(|| BaroSample {
        t: ts(r[b + 1]),
        pressure_pa: r[b + 2],
        altitude_m: r[b + 3],
        temperature_c: r[b + 4],
    });
    let m = 36;
    let mag = (r[m] == 1.0).then(|| MagSample {
        t: ts(r[m + 1]),
        field_frd: v3(r[m + 2], r[m + 3], r[m + 4]),
    });
    let s = 41;
    let servo = (r[s] == 1.0).then(|| ServoFeedback {
        t: ts(r[s + 1]),
        shaft_angle: [r[s + 2], r[s + 3]],
    });
    let p = 45;
    let setpoint = (r[p] == 1.0).then(|| t3_core::position_control::PositionSetpoint {
        position: v3(r[p + 1], r[p + 2], r[p + 3]),
        velocity: v3(r[p + 4], r[p + 5], r[p + 6]),
        acceleration: v3(r[p + 7], r[p + 8], r[p + 9]),
        yaw: r[p + 10],
    });
    let l = 56;
    let thrust_limit = (r[l] == 1.0).then_some(r[l + 1]);
    let fuselage = match r[58] as u8 {
        1 => FuselageMode::Follow,
        2 => FuselageMode::Hold {
            roll: r[59],
            pitch: r[60],
        },
        _ => FuselageMode::Level,
    };
    let servo_mode = if r[61] == 1.0 {
        t3_core::ServoMode::Position
    } else {
        t3_core::ServoMode::Torque
    };
    let failed_imu = match degraded & 3 {
        1 => Some(t3_hal::types::Part::Tgp),
        2 => Some(t3_hal::types::Part::Fp),
        _ => None,
    };
    let servo_failed = degraded & 4 != 0;
    let tick = Tick {
        now: Timestamp::from_micros(t_us),
        imu_tgp: imu(0),
        imu_fp: imu(9),
        gnss,
        baro,
        mag,
        servo,
        battery: None,
        rc: None,
    };
    Some((
        tick,
        CoreInput {
            setpoint,
            thrust_limit,
            fuselage,
            servo_mode,
            failed_imu,
            servo_failed,
        },
    ))
}

/// The core's output of a tick as a row: armed, four motors, the servo command's kind and values.
pub fn core_output_row(cmd: &t3_hal::types::ActuatorCommand) -> [f64; CORE_OUTPUT_LEN] {
    use t3_hal::types::{ActuatorCommand, ServoOutput};
    match cmd {
        ActuatorCommand::Disarmed => [0.0; CORE_OUTPUT_LEN],
        ActuatorCommand::Armed { motors, servos } => {
            let (k, v) = match servos {
                ServoOutput::Off => (0.0, [0.0; 2]),
                ServoOutput::Angle(a) => (1.0, *a),
                ServoOutput::Torque(x) => (2.0, *x),
            };
            [
                1.0, motors[0], motors[1], motors[2], motors[3], k, v[0], v[1],
            ]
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
    })
}

/// Writes one tick's topics.
fn write_sample(w: &mut Writer, s: &LogSample) {
    let t = s.tick.now.as_micros();
    let e = &s.snapshot.estimate;
    let c = &s.core;
    w.data("vehicle_attitude", t, &q(&e.q_fp));
    w.data("t3_tgp_attitude", t, &q(&e.q_tgp));
    let r = [e.rates_fp, e.rates_tgp];
    w.data(
        "vehicle_angular_velocity",
        t,
        &[r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2]],
    );
    let (p, v, a) = (e.position, e.velocity, e.acceleration);
    w.data(
        "vehicle_local_position",
        t,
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
    w.data("t3_joint", t, &[e.joint[0], e.joint[1]]);
    let unit = nalgebra::UnitQuaternion::identity();
    let mut sp = q(&c.q_tgp_sp.unwrap_or(unit)).to_vec();
    sp.extend(q(&c.q_fp_sp.unwrap_or(unit)));
    sp.push(c.thrust);
    w.data("t3_attitude_setpoint", t, &sp);
    let (rf, rt) = (c.rates_fp_sp, c.rates_tgp_sp);
    w.data(
        "vehicle_rates_setpoint",
        t,
        &[rf[0], rf[1], rf[2], rt[0], rt[1], rt[2]],
    );
    let (tt, tf) = (c.tau_tgp_total, c.tau_fp_total);
    w.data(
        "t3_torque_setpoint",
        t,
        &[tt[0], tt[1], tt[2], tf[0], tf[1], tf[2]],
    );
    let al = &c.allocation;
    w.data(
        "t3_allocation",
        t,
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
        t,
        &[ff[0], ff[1], ff[2], ft[0], ft[1], ft[2]],
    );
    let m = s.snapshot.actuators.motors();
    let n = c.mixer.thrust;
    w.data(
        "actuator_motors",
        t,
        &[m[0], m[1], m[2], m[3], n[0], n[1], n[2], n[3]],
    );
    let (mode, val) = match c.servo {
        t3_hal::types::ServoOutput::Off => (0.0, [0.0; 2]),
        t3_hal::types::ServoOutput::Angle(a) => (1.0, a),
        t3_hal::types::ServoOutput::Torque(x) => (2.0, x),
    };
    w.data("t3_servo", t, &[mode, val[0], val[1]]);
    if let Some(i) = s.tick.imu_tgp {
        let (g, a) = (i.gyro_frd, i.accel_frd);
        w.data("sensor_combined", t, &[g[0], g[1], g[2], a[0], a[1], a[2]]);
    }
    if let Some(i) = s.tick.imu_fp {
        let (g, a) = (i.gyro_frd, i.accel_frd);
        w.data("t3_sensor_fp", t, &[g[0], g[1], g[2], a[0], a[1], a[2]]);
    }
    if let Some(g) = s.tick.gnss {
        let v = g.velocity_ned;
        w.data(
            "vehicle_gps_position",
            t,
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
        w.data("vehicle_air_data", t, &[b.altitude_m, b.pressure_pa]);
    }
    if let Some(m) = s.tick.mag {
        let f = m.field_frd;
        w.data("vehicle_magnetometer", t, &[f[0], f[1], f[2]]);
    }
    if let Some(b) = s.tick.battery {
        w.data("battery_status", t, &[b.voltage, b.current, s.failsafe.1]);
    }
    let sp = &s.setpoint;
    let (p, v, a) = (sp.position, sp.velocity, sp.acceleration);
    w.data(
        "vehicle_local_position_setpoint",
        t,
        &[p[0], p[1], p[2], v[0], v[1], v[2], a[0], a[1], a[2], sp.yaw],
    );
    if let Some(f) = s.tick.servo {
        w.data("t3_servo_feedback", t, &f.shaft_angle);
    }
    w.data("t3_core_input", t, &core_input_row(&s.tick, &s.core_input));
    w.data("t3_core_output", t, &core_output_row(&s.snapshot.actuators));
    if let Some(tr) = &s.truth {
        let mut v = tr.fp_position.to_vec();
        v.extend(tr.q_fp);
        v.extend(tr.q_tgp);
        v.extend(tr.joint);
        w.data("t3_truth", t, &v);
    }
}

/// The per-tick topics that change rarely, written when they change.
fn write_state(w: &mut Writer, t: u64, sample: &LogSample) {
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

struct Open {
    file: std::io::BufWriter<std::fs::File>,
    writer: Writer,
    path: PathBuf,
    last_state: Option<(
        bool,
        t3_vehicle::commander::FlightMode,
        FuselageMode,
        t3_vehicle::failsafe::FaultSet,
        t3_vehicle::failsafe::Action,
    )>,
    last_event: u32,
    last_note: u32,
}

fn open(
    cfg: &LogConfig,
    s: &LogSample,
    params: &[(usize, f64)],
    vehicle: &str,
) -> std::io::Result<Open> {
    std::fs::create_dir_all(&cfg.dir)?;
    let stamp = file_stamp(s.utc.unwrap_or(0.0));
    let mut path = cfg.dir.join(format!("{stamp}.ulg"));
    let mut k = 1;
    while path.exists() {
        path = cfg.dir.join(format!("{stamp}_{k}.ulg"));
        k += 1;
    }
    let file = std::io::BufWriter::new(std::fs::File::create(&path)?);
    let mut writer = Writer::new(s.tick.now.as_micros());
    writer.info("sys_name", "t3d");
    writer.info("ver_sw", env!("CARGO_PKG_VERSION"));
    writer.info("ver_hw", "T3-multirotor");
    if !vehicle.is_empty() {
        writer.info("t3_vehicle", vehicle);
    }
    for f in formats() {
        writer.format(f);
    }
    // Every parameter of the table: its value at start where one was set, else its default.
    for (i, def) in t3_vehicle::params::PARAMS.iter().enumerate() {
        let v = params
            .iter()
            .rev()
            .find(|(k, _)| *k == i)
            .map_or(def.default.as_f64(), |(_, v)| *v);
        param(&mut writer, i, v);
    }
    Ok(Open {
        file,
        writer,
        path,
        last_state: None,
        last_event: s.snapshot.event.0,
        last_note: s.snapshot.hal_note.seq,
    })
}

fn param(w: &mut Writer, index: usize, value: f64) {
    if let Some(def) = t3_vehicle::params::PARAMS.get(index) {
        if def.default.is_int() {
            w.param_i32(def.name, value as i32);
        } else {
            w.param_f32(def.name, value as f32);
        }
    }
}

fn flush(o: &mut Open) -> std::io::Result<()> {
    use std::io::Write as _;
    let bytes = o.writer.take();
    o.file.write_all(&bytes)
}

fn close(mut o: Open, dropped: u64) {
    use std::io::Write as _;
    if dropped > 0 {
        let t = 0;
        o.writer.log(
            Level::Warning,
            t,
            &format!("{dropped} log samples dropped (the logger fell behind)"),
        );
    }
    let r = flush(&mut o)
        .and_then(|()| o.file.flush())
        .and_then(|()| o.file.get_ref().sync_all());
    match r {
        Ok(()) => tracing::info!("flight log {}", o.path.display()),
        Err(e) => tracing::error!("flight log {}: {e}", o.path.display()),
    }
}

/// Removes the oldest logs until the directory holds at most `max` bytes of them.
fn rotate(dir: &Path, max: u64) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut logs: Vec<(PathBuf, u64)> = entries
        .filter_map(Result::ok)
        .filter(|e| e.path().extension().is_some_and(|x| x == "ulg"))
        .filter_map(|e| Some((e.path(), e.metadata().ok()?.len())))
        .collect();
    logs.sort(); // names are date and time: oldest first
    let mut total: u64 = logs.iter().map(|l| l.1).sum();
    for (p, n) in logs {
        if total <= max {
            break;
        }
        if std::fs::remove_file(&p).is_ok() {
            tracing::info!(
                "flight log {} removed (log directory above its size limit)",
                p.display()
            );
            total -= n;
        }
    }
}

/// The writer's failures: the flag the flight thread reads, and the error lines rate-limited
/// (the first, then one every [`FAILURE_REPORT_INTERVAL`] with how many were like it), so a full
/// disk is one line in ten seconds, not seven a second.
struct Failures {
    failing: Arc<std::sync::atomic::AtomicBool>,
    /// When the last line was written, and how many failures since.
    state: std::cell::Cell<(Option<std::time::Instant>, u64)>,
    /// When opening a file was last tried while failing.
    last_try: std::cell::Cell<Option<std::time::Instant>>,
}

/// How often a persisting log failure is written to the daemon's own log.
const FAILURE_REPORT_INTERVAL: std::time::Duration = std::time::Duration::from_secs(10);

impl Failures {
    fn new(failing: Arc<std::sync::atomic::AtomicBool>) -> Self {
        Self {
            failing,
            state: std::cell::Cell::new((None, 0)),
            last_try: std::cell::Cell::new(None),
        }
    }

    fn failed(&self, what: &dyn std::fmt::Display) {
        self.failing.store(true, Ordering::Relaxed);
        #[allow(clippy::disallowed_methods)] // rate-limiting the logger's own error lines
        let now = std::time::Instant::now();
        let (last, suppressed) = self.state.get();
        if last.is_none_or(|l| now - l >= FAILURE_REPORT_INTERVAL) {
            if suppressed > 0 {
                tracing::error!("flight log: {what} (and {suppressed} more failures)");
            } else {
                tracing::error!("flight log: {what}");
            }
            self.state.set((Some(now), 0));
        } else {
            self.state.set((last, suppressed + 1));
        }
    }

    fn succeeded(&self) {
        if self.failing.swap(false, Ordering::Relaxed) {
            tracing::info!("flight log: written again");
            self.state.set((None, 0));
        }
    }

    /// Whether to try opening a log again now (once a second while it fails).
    fn may_retry(&self) -> bool {
        if !self.failing.load(Ordering::Relaxed) {
            return true;
        }
        #[allow(clippy::disallowed_methods)] // pacing the retries of a failing disk
        let now = std::time::Instant::now();
        match self.last_try.get() {
            Some(t) if now - t < std::time::Duration::from_secs(1) => false,
            _ => {
                self.last_try.set(Some(now));
                true
            }
        }
    }
}

fn run(
    cfg: LogConfig,
    mut params: Vec<(usize, f64)>,
    vehicle: String,
    rx: Receiver<LogRecord>,
    dropped: Arc<AtomicU64>,
    failures: &Failures,
) {
    let mut log: Option<Open> = None;
    let mut n = 0u64;
    while let Ok(r) = rx.recv() {
        let s = match r {
            LogRecord::Param(i, v) => {
                params.retain(|(k, _)| *k != i);
                params.push((i, v));
                if let Some(o) = log.as_mut() {
                    param(&mut o.writer, i, v);
                }
                continue;
            }
            LogRecord::Sample(s) => s,
        };
        let want = match cfg.mode {
            LogMode::Off => false,
            LogMode::Always => true,
            LogMode::OnArm => s.snapshot.armed,
        };
        if want && log.is_none() && failures.may_retry() {
            match open(&cfg, &s, &params, &vehicle) {
                Ok(o) => log = Some(o),
                Err(e) => failures.failed(&format_args!("in {}: {e}", cfg.dir.display())),
            }
        }
        if !want && let Some(mut o) = log.take() {
            let t = s.tick.now.as_micros();
            write_state(&mut o.writer, t, &s);
            close(o, dropped.swap(0, Ordering::Relaxed));
            rotate(&cfg.dir, cfg.max_bytes);
            continue;
        }
        let Some(o) = log.as_mut() else { continue };
        let t = s.tick.now.as_micros();
        let state = (
            s.snapshot.armed,
            s.snapshot.mode,
            s.snapshot.fuselage,
            s.failsafe.0.active,
            s.failsafe.0.action,
        );
        if o.last_state != Some(state) {
            write_state(&mut o.writer, t, &s);
            o.last_state = Some(state);
        }
        if s.snapshot.event.0 != o.last_event {
            o.last_event = s.snapshot.event.0;
            o.writer.log(Level::Warning, t, s.snapshot.event.1);
        }
        if s.snapshot.hal_note.seq != o.last_note {
            o.last_note = s.snapshot.hal_note.seq;
            o.writer.log(Level::Error, t, s.snapshot.hal_note.text());
        }
        write_sample(&mut o.writer, &s);
        n += 1;
        if n.is_multiple_of(50) {
            match flush(o) {
                Ok(()) => failures.succeeded(),
                Err(e) => failures.failed(&format_args!("{}: {e}", o.path.display())),
            }
        }
    }
    if let Some(o) = log.take() {
        close(o, dropped.swap(0, Ordering::Relaxed));
        rotate(&cfg.dir, cfg.max_bytes);
    }
}

/// One tick's state of `fl` for the flight log (`truth`: the simulator's, where there is one).
pub fn log_sample(
    fl: &FlightLoop,
    tick: &t3_hal::types::Tick,
    snapshot: Snapshot,
    truth: Option<t3_hal::TruthSample>,
) -> LogSample {
    let core = fl.core();
    LogSample {
        tick: *tick,
        snapshot,
        core: *core.status(),
        utc: fl.commander().utc(),
        setpoint: fl.commander().setpoint(),
        truth,
        core_input: CoreInput {
            setpoint: fl.core_setpoint(),
            thrust_limit: core.thrust_limit(),
            fuselage: core.fuselage_mode(),
            servo_mode: core.servo_mode(),
            failed_imu: core.failed_imu(),
            servo_failed: core.servo_failed(),
        },
        failsafe: (fl.failsafe(), fl.monitor().battery_remaining()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_removes_the_oldest_logs_above_the_limit() {
        let dir = std::env::temp_dir().join(format!("t3-rotate-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap_or_default();
        for (name, n) in [
            ("2026-01-01_00-00-00", 400),
            ("2026-01-02_00-00-00", 300),
            ("2026-01-03_00-00-00", 200),
        ] {
            std::fs::write(dir.join(format!("{name}.ulg")), vec![0u8; n]).unwrap_or_default();
        }
        std::fs::write(dir.join("notes.txt"), vec![0u8; 1000]).unwrap_or_default();
        rotate(&dir, 600);
        let mut left: Vec<String> = std::fs::read_dir(&dir)
            .map(|rd| {
                rd.filter_map(Result::ok)
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        left.sort();
        assert_eq!(
            left,
            [
                "2026-01-02_00-00-00.ulg",
                "2026-01-03_00-00-00.ulg",
                "notes.txt"
            ],
            "the oldest log went, other files stay"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn file_names_are_utc_dates() {
        assert_eq!(file_stamp(0.0), "1970-01-01_00-00-00");
        assert_eq!(file_stamp(1_797_170_709.0), "2026-12-13_14-05-09");
        assert_eq!(file_stamp(951_782_400.0), "2000-02-29_00-00-00");
    }
}
