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

#[test]
fn injected_failures_become_simulator_faults_and_real_devices_refuse() {
    use t3_hal::failure::{Failure, FailureKind as K, FailureRefused, FailureUnit as U};
    use t3_hal::sim::SimFault;
    use t3_hal::types::Part;
    let f = |unit, kind, instance| Failure {
        unit,
        kind,
        instance,
    };
    let mut h = hal();
    assert!(h.inject_failure(f(U::Gnss, K::Off, 0)).is_ok());
    assert_eq!(h.faults(), &[SimFault::GnssLoss]);
    // Wrong replaces off; OK mends.
    h.inject_failure(f(U::Gnss, K::Wrong, 1)).unwrap();
    assert_eq!(h.faults(), &[SimFault::GnssDegraded]);
    h.inject_failure(f(U::Gnss, K::Ok, 0)).unwrap();
    assert!(h.faults().is_empty());
    // Instance 0 of an IMU is both, 2 the fuselage's.
    h.inject_failure(f(U::Gyro, K::Stuck, 0)).unwrap();
    assert_eq!(
        h.faults(),
        &[SimFault::ImuStuck(Part::Tgp), SimFault::ImuStuck(Part::Fp)]
    );
    h.inject_failure(f(U::Accel, K::Ok, 1)).unwrap();
    assert_eq!(h.faults(), &[SimFault::ImuStuck(Part::Fp)]);
    h.inject_failure(f(U::Accel, K::Garbage, 2)).unwrap();
    assert_eq!(h.faults(), &[SimFault::ImuImplausible(Part::Fp)]);
    // Motors are 1-based; a motor that does not exist, or all of them, is not injected.
    h.inject_failure(f(U::Motor, K::Off, 3)).unwrap();
    assert!(h.faults().contains(&SimFault::MotorFailure(2)));
    for bad in [
        f(U::Motor, K::Off, 0),
        f(U::Motor, K::Off, 5),
        f(U::Mag, K::Off, 0),
        f(U::Baro, K::Stuck, 0),
        f(U::Gnss, K::Slow, 0),
        f(U::Other(5), K::Off, 0),
        f(U::Gyro, K::Off, 3),
    ] {
        let before = h.faults().to_vec();
        assert_eq!(
            h.inject_failure(bad),
            Err(FailureRefused::Unsupported),
            "{bad:?}"
        );
        assert_eq!(h.faults(), &before[..], "refused {bad:?} changed nothing");
    }
    // The battery drill: the charge drops to a tenth.
    h.inject_failure(f(U::Battery, K::Wrong, 0)).unwrap();
    assert!((h.world_mut().battery_mut().truth().remaining - 0.1).abs() < 1e-9);
    // Real devices break nothing.
    let mut d = DeviceHal::new(Devices::default(), 1, 1000).unwrap();
    assert_eq!(
        d.inject_failure(f(U::Gnss, K::Off, 0)),
        Err(FailureRefused::NotSimulated)
    );
}
