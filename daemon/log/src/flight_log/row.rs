//! The replay rows: a tick's hardware samples and the core's other inputs as one row of doubles
//! (`t3_core_input`), and the core's output (`t3_core_output`), exact, so a log replays bit for
//! bit. Each sample type encodes and decodes itself ([`Cells`]); an optional sample is a presence
//! flag then its cells, or zeros. The layout, in order: TGP IMU, FP IMU, GNSS, barometer,
//! magnetometer, servo feedback, position setpoint (each 1 + its cells), the thrust limit (flag,
//! value), the fuselage mode (kind, roll, pitch), the servo mode, the failsafe monitor's
//! degradations (a bit set) — 63 doubles. Logs written before the degradations were logged have
//! 62, and read as none.

use t3_core::position_control::PositionSetpoint;
use t3_core::{FuselageMode, ServoMode};
use t3_hal::geo::GeoPoint;
use t3_hal::types::{
    ActuatorCommand, BaroSample, FixType, GnssSample, ImuSample, MagSample, Part, ServoFeedback,
    ServoOutput, Tick, Timestamp,
};

use super::CoreInput;

/// Doubles in a `t3_core_input` row.
pub const CORE_INPUT_LEN: usize = 63;
/// Doubles in a `t3_core_output` row.
pub const CORE_OUTPUT_LEN: usize = 8;
/// A `t3_core_input` row of the logs written before the degradations were.
const CORE_INPUT_LEN_V1: usize = 62;

/// Writes doubles into a row, in order.
struct Put<'a> {
    row: &'a mut [f64],
    at: usize,
}

impl Put<'_> {
    fn f(&mut self, v: f64) {
        if let Some(c) = self.row.get_mut(self.at) {
            *c = v;
        }
        self.at += 1;
    }
    fn v3(&mut self, v: &nalgebra::Vector3<f64>) {
        v.iter().for_each(|x| self.f(*x));
    }
    fn t(&mut self, t: Timestamp) {
        self.f(t.as_micros() as f64);
    }
}

/// Reads doubles from a row, in order (zero past its end).
struct Take<'a> {
    row: &'a [f64],
    at: usize,
}

impl Take<'_> {
    fn f(&mut self) -> f64 {
        let v = self.row.get(self.at).copied().unwrap_or(0.0);
        self.at += 1;
        v
    }
    fn v3(&mut self) -> nalgebra::Vector3<f64> {
        let (x, y, z) = (self.f(), self.f(), self.f());
        nalgebra::Vector3::new(x, y, z)
    }
    fn t(&mut self) -> Timestamp {
        Timestamp::from_micros(self.f() as u64)
    }
    fn skip(&mut self, n: usize) {
        self.at += n;
    }
}

/// A value that is a fixed number of cells of a row.
trait Cells: Sized {
    /// How many.
    const LEN: usize;
    fn put(&self, w: &mut Put);
    fn take(r: &mut Take) -> Self;
}

/// Present or not: a flag (1 or 0), then the value's cells or as many zeros.
impl<T: Cells> Cells for Option<T> {
    const LEN: usize = 1 + T::LEN;
    fn put(&self, w: &mut Put) {
        match self {
            Some(v) => {
                w.f(1.0);
                v.put(w);
            }
            None => (0..Self::LEN).for_each(|_| w.f(0.0)),
        }
    }
    fn take(r: &mut Take) -> Self {
        if r.f() == 1.0 {
            Some(T::take(r))
        } else {
            r.skip(T::LEN);
            None
        }
    }
}

impl Cells for ImuSample {
    const LEN: usize = 8;
    fn put(&self, w: &mut Put) {
        w.t(self.t);
        w.v3(&self.gyro_frd);
        w.v3(&self.accel_frd);
        w.f(f64::from(self.count));
    }
    fn take(r: &mut Take) -> Self {
        Self {
            t: r.t(),
            gyro_frd: r.v3(),
            accel_frd: r.v3(),
            count: r.f() as u32,
        }
    }
}

impl Cells for GnssSample {
    const LEN: usize = 12;
    fn put(&self, w: &mut Put) {
        w.t(self.t);
        w.f(self.position.lat_deg);
        w.f(self.position.lon_deg);
        w.f(self.position.alt_m);
        w.v3(&self.velocity_ned);
        w.f(self.h_acc);
        w.f(self.v_acc);
        w.f(self.s_acc);
        w.f(match self.fix {
            FixType::None => 0.0,
            FixType::Fix2d => 2.0,
            FixType::Fix3d => 3.0,
            FixType::RtkFloat => 5.0,
            FixType::RtkFixed => 6.0,
        });
        w.f(f64::from(self.satellites));
    }
    fn take(r: &mut Take) -> Self {
        Self {
            t: r.t(),
            position: GeoPoint {
                lat_deg: r.f(),
                lon_deg: r.f(),
                alt_m: r.f(),
            },
            velocity_ned: r.v3(),
            h_acc: r.f(),
            v_acc: r.f(),
            s_acc: r.f(),
            fix: match r.f() as u8 {
                2 => FixType::Fix2d,
                3 => FixType::Fix3d,
                5 => FixType::RtkFloat,
                6 => FixType::RtkFixed,
                _ => FixType::None,
            },
            satellites: r.f() as u8,
        }
    }
}

impl Cells for BaroSample {
    const LEN: usize = 4;
    fn put(&self, w: &mut Put) {
        w.t(self.t);
        w.f(self.pressure_pa);
        w.f(self.altitude_m);
        w.f(self.temperature_c);
    }
    fn take(r: &mut Take) -> Self {
        Self {
            t: r.t(),
            pressure_pa: r.f(),
            altitude_m: r.f(),
            temperature_c: r.f(),
        }
    }
}

impl Cells for MagSample {
    const LEN: usize = 4;
    fn put(&self, w: &mut Put) {
        w.t(self.t);
        w.v3(&self.field_frd);
    }
    fn take(r: &mut Take) -> Self {
        Self {
            t: r.t(),
            field_frd: r.v3(),
        }
    }
}

impl Cells for ServoFeedback {
    const LEN: usize = 3;
    fn put(&self, w: &mut Put) {
        w.t(self.t);
        w.f(self.shaft_angle[0]);
        w.f(self.shaft_angle[1]);
    }
    fn take(r: &mut Take) -> Self {
        Self {
            t: r.t(),
            shaft_angle: [r.f(), r.f()],
        }
    }
}

impl Cells for PositionSetpoint {
    const LEN: usize = 10;
    fn put(&self, w: &mut Put) {
        w.v3(&self.position);
        w.v3(&self.velocity);
        w.v3(&self.acceleration);
        w.f(self.yaw);
    }
    fn take(r: &mut Take) -> Self {
        Self {
            position: r.v3(),
            velocity: r.v3(),
            acceleration: r.v3(),
            yaw: r.f(),
        }
    }
}

/// The thrust limit, N.
impl Cells for f64 {
    const LEN: usize = 1;
    fn put(&self, w: &mut Put) {
        w.f(*self);
    }
    fn take(r: &mut Take) -> Self {
        r.f()
    }
}

impl Cells for FuselageMode {
    const LEN: usize = 3;
    fn put(&self, w: &mut Put) {
        let (m, a, b) = match *self {
            FuselageMode::Level => (0.0, 0.0, 0.0),
            FuselageMode::Follow => (1.0, 0.0, 0.0),
            FuselageMode::Hold { roll, pitch } => (2.0, roll, pitch),
        };
        w.f(m);
        w.f(a);
        w.f(b);
    }
    fn take(r: &mut Take) -> Self {
        let (m, roll, pitch) = (r.f() as u8, r.f(), r.f());
        match m {
            1 => FuselageMode::Follow,
            2 => FuselageMode::Hold { roll, pitch },
            _ => FuselageMode::Level,
        }
    }
}

impl Cells for ServoMode {
    const LEN: usize = 1;
    fn put(&self, w: &mut Put) {
        w.f(match self {
            ServoMode::Torque => 0.0,
            ServoMode::Position => 1.0,
        });
    }
    fn take(r: &mut Take) -> Self {
        if r.f() == 1.0 {
            ServoMode::Position
        } else {
            ServoMode::Torque
        }
    }
}

/// The failsafe monitor's degradations: bit 0 TGP IMU failed, 1 FP IMU failed, 2 servos.
struct Degraded {
    failed_imu: Option<Part>,
    servo_failed: bool,
}

impl Cells for Degraded {
    const LEN: usize = 1;
    fn put(&self, w: &mut Put) {
        let imu = match self.failed_imu {
            Some(Part::Tgp) => 1,
            Some(Part::Fp) => 2,
            None => 0,
        };
        w.f(f64::from(imu | (u8::from(self.servo_failed) << 2)));
    }
    fn take(r: &mut Take) -> Self {
        let bits = r.f() as u8;
        Self {
            failed_imu: match bits & 3 {
                1 => Some(Part::Tgp),
                2 => Some(Part::Fp),
                _ => None,
            },
            servo_failed: bits & 4 != 0,
        }
    }
}

/// The layout adds up to the row's length.
const _: () = assert!(
    2 * <Option<ImuSample>>::LEN
        + <Option<GnssSample>>::LEN
        + <Option<BaroSample>>::LEN
        + <Option<MagSample>>::LEN
        + <Option<ServoFeedback>>::LEN
        + <Option<PositionSetpoint>>::LEN
        + <Option<f64>>::LEN
        + FuselageMode::LEN
        + ServoMode::LEN
        + Degraded::LEN
        == CORE_INPUT_LEN
);

/// A tick and the core's other inputs as one row of doubles.
pub fn core_input_row(tick: &Tick, c: &CoreInput) -> [f64; CORE_INPUT_LEN] {
    let mut row = [0.0; CORE_INPUT_LEN];
    let w = &mut Put {
        row: &mut row,
        at: 0,
    };
    tick.imu_tgp.put(w);
    tick.imu_fp.put(w);
    tick.gnss.put(w);
    tick.baro.put(w);
    tick.mag.put(w);
    tick.servo.put(w);
    c.setpoint.put(w);
    c.thrust_limit.put(w);
    c.fuselage.put(w);
    c.servo_mode.put(w);
    Degraded {
        failed_imu: c.failed_imu,
        servo_failed: c.servo_failed,
    }
    .put(w);
    row
}

/// The tick (at `t_us`) and the core's other inputs back from a row; `None` for a row of
/// another length.
pub fn core_input_from_row(t_us: u64, row: &[f64]) -> Option<(Tick, CoreInput)> {
    if row.len() != CORE_INPUT_LEN && row.len() != CORE_INPUT_LEN_V1 {
        return None;
    }
    let r = &mut Take { row, at: 0 };
    let tick = Tick {
        now: Timestamp::from_micros(t_us),
        imu_tgp: Cells::take(r),
        imu_fp: Cells::take(r),
        gnss: Cells::take(r),
        baro: Cells::take(r),
        mag: Cells::take(r),
        servo: Cells::take(r),
        battery: None,
        rc: None,
    };
    let setpoint = Cells::take(r);
    let thrust_limit = Cells::take(r);
    let fuselage = Cells::take(r);
    let servo_mode = Cells::take(r);
    // Past the end of an old row: zero, none degraded.
    let d = Degraded::take(r);
    Some((
        tick,
        CoreInput {
            setpoint,
            thrust_limit,
            fuselage,
            servo_mode,
            failed_imu: d.failed_imu,
            servo_failed: d.servo_failed,
        },
    ))
}

/// The core's output of a tick as a row: armed, four motors, the servo command's kind and values.
pub fn core_output_row(cmd: &ActuatorCommand) -> [f64; CORE_OUTPUT_LEN] {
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;
    use nalgebra::Vector3;

    fn tick() -> Tick {
        let imu = |k: f64| ImuSample {
            t: Timestamp::from_micros(1_000 + k as u64),
            gyro_frd: Vector3::new(0.1 * k, -0.2, 0.3),
            accel_frd: Vector3::new(0.01, 0.02, -9.81 + k),
            count: 7 + k as u32,
        };
        Tick {
            now: Timestamp::from_micros(5_000),
            imu_tgp: Some(imu(1.0)),
            imu_fp: Some(imu(2.0)),
            gnss: Some(GnssSample {
                t: Timestamp::from_micros(4_000),
                position: GeoPoint {
                    lat_deg: 47.397_742_123_456,
                    lon_deg: 8.545_594_987_654,
                    alt_m: 488.125,
                },
                velocity_ned: Vector3::new(1.5, -0.5, 0.25),
                h_acc: 0.02,
                v_acc: 0.03,
                s_acc: 0.1,
                fix: FixType::RtkFixed,
                satellites: 21,
            }),
            baro: None,
            mag: Some(MagSample {
                t: Timestamp::from_micros(3_000),
                field_frd: Vector3::new(0.2, 0.0, 0.4),
            }),
            servo: Some(ServoFeedback {
                t: Timestamp::from_micros(4_900),
                shaft_angle: [0.1, -0.05],
            }),
            battery: None,
            rc: None,
        }
    }

    #[test]
    fn a_row_reads_back_exactly() {
        let input = CoreInput {
            setpoint: Some(PositionSetpoint {
                position: Vector3::new(1.0, 2.0, -3.0),
                velocity: Vector3::new(0.1, 0.2, 0.3),
                acceleration: Vector3::new(-0.1, 0.0, 0.05),
                yaw: 1.25,
            }),
            thrust_limit: Some(6.5),
            fuselage: FuselageMode::Hold {
                roll: 0.1,
                pitch: -0.2,
            },
            servo_mode: ServoMode::Position,
            failed_imu: Some(Part::Fp),
            servo_failed: true,
        };
        let t = tick();
        let row = core_input_row(&t, &input);
        let (back, back_input) = core_input_from_row(5_000, &row).unwrap();
        assert_eq!(back, t);
        assert_eq!(back_input, input);
        // The layout is the logs': presence flags where the old codec had them.
        assert_eq!(
            (row[0], row[9], row[18], row[31], row[36]),
            (1.0, 1.0, 1.0, 0.0, 1.0)
        );
        assert_eq!((row[45], row[56], row[57], row[58]), (1.0, 1.0, 6.5, 2.0));
        assert_eq!((row[61], row[62]), (1.0, 6.0));
    }

    #[test]
    fn an_old_row_has_no_degradations_and_other_lengths_are_refused() {
        let input = CoreInput {
            setpoint: None,
            thrust_limit: None,
            fuselage: FuselageMode::Level,
            servo_mode: ServoMode::Torque,
            failed_imu: Some(Part::Tgp),
            servo_failed: false,
        };
        let row = core_input_row(&tick(), &input);
        let (_, old) = core_input_from_row(5_000, &row[..CORE_INPUT_LEN_V1]).unwrap();
        assert_eq!(old.failed_imu, None);
        assert_eq!((old.setpoint, old.thrust_limit), (None, None));
        assert!(core_input_from_row(5_000, &row[..40]).is_none());
        assert!(core_input_from_row(5_000, &[0.0; 64]).is_none());
    }
}
