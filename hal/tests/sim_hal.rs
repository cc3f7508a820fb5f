//! The simulator backend through the `Hal` trait.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use t3_hal::Hal;
use t3_hal::HalError;
use t3_hal::device::{DeviceHal, Devices, Imu};
use t3_hal::sim::{Pacing, SimHal, SimHalConfig};
use t3_hal::types::{ActuatorCommand, ImuSample, ServoOutput, Timestamp};

fn hal() -> SimHal {
    SimHal::new(&t3_config::Vehicle::default(), SimHalConfig::default()).unwrap()
}

#[test]
fn ticks_step_the_physics_at_the_core_rate() {
    let mut h = hal();
    let mut gnss = 0;
    let mut baro = 0;
    for k in 1..=500 {
        let t = h.wait_tick().unwrap();
        assert_eq!(t.now, Timestamp::from_micros(2000 * k));
        let imu = t.imu_tgp.unwrap();
        assert_eq!(
            imu.count, 2,
            "two 1 kHz IMU samples averaged per 500 Hz tick"
        );
        assert!(t.imu_fp.is_some());
        gnss += usize::from(t.gnss.is_some());
        baro += usize::from(t.baro.is_some());
    }
    assert_eq!(h.world().steps(), 1000);
    let g = &t3_config::Vehicle::default().sensors.gps;
    let want = ((1.0 - g.latency) * g.rate_hz).floor() as usize;
    assert!(
        (want..=want + 1).contains(&gnss),
        "{} Hz GNSS over 1 s (first after its latency): {gnss}",
        g.rate_hz
    );
    assert_eq!(baro, 50);
}

#[test]
fn gnss_is_geodetic_about_home_and_baro_is_amsl() {
    let mut h = hal();
    let home = SimHalConfig::default().home;
    let mut fix = None;
    let mut baro = None;
    for _ in 0..200 {
        let t = h.wait_tick().unwrap();
        fix = t.gnss.or(fix);
        baro = t.baro.or(baro);
    }
    let f = fix.unwrap();
    assert!((f.position.lat_deg - home.lat_deg).abs() < 1e-4);
    assert!((f.position.lon_deg - home.lon_deg).abs() < 1e-4);
    // The FP COM stands ~0.2 m above the ground at home altitude.
    assert!((f.position.alt_m - (home.alt_m + 0.2)).abs() < 4.0 * 0.8);
    assert!((baro.unwrap().altitude_m - (home.alt_m + 0.2)).abs() < 1.0);
}

#[test]
fn normalised_motor_commands_lift_the_vehicle_and_disarmed_stops_it() {
    let v = t3_config::Vehicle::default();
    let mut h = hal();
    let u = 1.2 * v.hover_thrust_per_rotor() / v.rotors.max_thrust;
    h.write_actuators(&ActuatorCommand::Armed {
        motors: [u; 4],
        servos: ServoOutput::Angle([0.0, 0.0]),
    })
    .unwrap();
    for _ in 0..500 {
        h.wait_tick().unwrap();
    }
    let z = h.world().truth().fp.position_ned[2];
    assert!(z < -0.5, "climbed: z = {z}");
    assert!((h.world().truth().motor_thrust[0] - 1.2 * v.hover_thrust_per_rotor()).abs() < 1e-6);
    h.write_actuators(&ActuatorCommand::Disarmed).unwrap();
    for _ in 0..100 {
        h.wait_tick().unwrap(); // 0.2 s: more than six motor time constants
    }
    assert!(
        h.world().truth().motor_thrust[0] < 0.01,
        "motors stop when disarmed"
    );
    let nan = ActuatorCommand::Armed {
        motors: [f64::NAN, 2.0, -1.0, 0.5],
        servos: ServoOutput::Off,
    };
    assert_eq!(nan.motors(), [0.0, 1.0, 0.0, 0.5]);
}

#[test]
fn paced_mode_follows_the_wall_clock() {
    let mut h = SimHal::new(
        &t3_config::Vehicle::default(),
        SimHalConfig {
            pacing: Pacing::RealTime { speed: 10.0 },
            ..SimHalConfig::default()
        },
    )
    .unwrap();
    #[allow(clippy::disallowed_methods)]
    let start = std::time::Instant::now();
    for _ in 0..250 {
        h.wait_tick().unwrap(); // 0.5 s of simulated time at 10× → 50 ms of wall time
    }
    let wall = start.elapsed().as_secs_f64();
    assert!(wall >= 0.049, "paced: {wall} s");
}

#[test]
fn a_core_rate_that_does_not_divide_the_physics_rate_is_refused() {
    let r = SimHal::new(
        &t3_config::Vehicle::default(),
        SimHalConfig {
            core_rate_hz: 300.0,
            ..SimHalConfig::default()
        },
    );
    assert!(matches!(r, Err(HalError::Config(_))));
}

/// A primary IMU that delivers a fixed number of samples, then times out.
struct Countdown(u64);
impl Imu for Countdown {
    fn wait_sample(&mut self, _timeout_us: u64) -> Result<Option<ImuSample>, HalError> {
        Ok(self.poll())
    }
    fn poll(&mut self) -> Option<ImuSample> {
        (self.0 > 0).then(|| {
            self.0 -= 1;
            ImuSample {
                t: Timestamp::from_micros(1000 * (10 - self.0)),
                gyro_frd: Default::default(),
                accel_frd: Default::default(),
                count: 1,
            }
        })
    }
}

#[test]
fn device_hal_paces_on_the_primary_imu_and_reports_its_absence() {
    let devices = Devices {
        imu_tgp: Box::new(Countdown(10)),
        ..Devices::default()
    };
    let mut h = DeviceHal::new(devices, 2, 5000).unwrap();
    for k in 1..=5 {
        let t = h.wait_tick().unwrap();
        assert_eq!(t.now, Timestamp::from_micros(2000 * k));
        assert_eq!(t.imu_tgp.unwrap().count, 2);
        assert!(
            t.gnss.is_none() && t.imu_fp.is_none(),
            "null devices deliver nothing"
        );
    }
    assert_eq!(h.wait_tick(), Err(HalError::ImuTimeout { timeout_ms: 5 }));
    let mut none = DeviceHal::new(Devices::default(), 1, 1000).unwrap();
    assert!(
        matches!(none.wait_tick(), Err(HalError::ImuTimeout { .. })),
        "absent primary IMU"
    );
    h.write_actuators(&ActuatorCommand::Disarmed).unwrap();
}
