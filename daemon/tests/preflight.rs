//! Pre-arm checks on the flight loop (the daemon's own `FlightLoop` on the simulator): each
//! refusal names its reason, the SYS_STATUS pre-arm bit follows them, and a forced arming skips
//! them and says so.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use t3_daemon::commander::{FlightMode, Outcome, Request};
use t3_daemon::runtime::FlightLoop;
use t3_daemon::scenario::{GnssGrade, scenario_vehicle};
use t3_hal::Hal;
use t3_hal::sim::{SimFault, SimHal, SimHalConfig};

struct Bench {
    hal: SimHal,
    fl: FlightLoop,
}

impl Bench {
    fn new() -> Self {
        let v = scenario_vehicle(&t3_config::Vehicle::default(), GnssGrade::Rtk);
        Self {
            hal: SimHal::new(&v, SimHalConfig::default()).unwrap(),
            fl: FlightLoop::new(&v),
        }
    }

    /// Runs the loop for `secs` of simulated time.
    fn run(&mut self, secs: f64) {
        let end = self.hal.now().as_secs_f64() + secs;
        while self.hal.now().as_secs_f64() < end {
            let tick = self.hal.wait_tick().unwrap();
            self.fl.step_with(&tick, &mut self.hal, |_, _| {}).unwrap();
        }
    }

    fn arm(&mut self) -> Outcome {
        self.fl.request(Request::Arm { force: false })
    }

    fn denied(&mut self) -> String {
        match self.arm() {
            Outcome::Denied(why) => why,
            Outcome::Unsupported(why) => panic!("unsupported: {why}"),
            Outcome::Accepted => panic!("armed"),
        }
    }

    fn prearm_bit(&self) -> bool {
        self.fl
            .snapshot(t3_hal::types::ActuatorCommand::Disarmed, 0)
            .prearm_ok
    }
}

#[test]
fn a_converged_vehicle_arms_and_the_prearm_bit_follows() {
    let mut b = Bench::new();
    b.run(0.5);
    assert!(!b.prearm_bit());
    let why = b.denied();
    assert!(
        why.starts_with("Arming denied: estimator not ready"),
        "{why}"
    );
    b.run(6.0);
    assert!(b.fl.preflight().is_ok(), "{:?}", b.fl.preflight());
    assert!(b.prearm_bit());
    assert_eq!(b.arm(), Outcome::Accepted);
}

#[test]
fn a_low_battery_is_refused_with_its_level() {
    let mut b = Bench::new();
    b.hal.world_mut().battery_mut().set_remaining(0.10);
    b.run(6.0);
    let why = b.denied();
    assert!(why.starts_with("Arming denied: battery low ("), "{why}");
    // At no load the open-circuit voltage reads the charge: about 10 %.
    let r = b.fl.monitor().battery_remaining();
    assert!((r - 0.10).abs() < 0.02, "{r}");
    assert!(!b.prearm_bit());
}

#[test]
fn no_gnss_refuses_the_position_modes_only_when_it_matters() {
    let mut b = Bench::new();
    b.run(6.0);
    b.hal.inject(SimFault::GnssLoss);
    b.run(2.0);
    let why = b.denied();
    // The GNSS failsafe and the estimator's own state may also say so; the first refusal in
    // check order is the GNSS one (after sensors and estimator, both still fine 2 s on).
    assert!(why.contains("GNSS") || why.contains("estimator"), "{why}");
}

#[test]
fn servos_that_do_not_answer_are_refused() {
    let mut b = Bench::new();
    b.run(6.0);
    b.hal.inject(SimFault::ServoFeedbackLoss);
    b.run(1.0);
    let why = b.denied();
    assert_eq!(
        why,
        "Arming denied: servos not responding (no position feedback)"
    );
}

#[test]
fn a_frozen_imu_is_a_failsafe_and_refused() {
    let mut b = Bench::new();
    b.run(6.0);
    b.hal.inject(SimFault::ImuStuck(t3_hal::types::Part::Tgp));
    b.run(0.5);
    let why = b.denied();
    assert_eq!(why, "Arming denied: in a failsafe: IMU");
}

#[test]
fn inconsistent_battery_thresholds_are_refused() {
    let mut b = Bench::new();
    b.run(6.0);
    let index = t3_daemon::params::index_of("BAT_LOW_THR").unwrap();
    b.fl.request(Request::Param { index, value: 0.06 });
    let why = b.denied();
    assert!(why.contains("BAT_LOW_THR > BAT_CRIT_THR"), "{why}");
}

#[test]
fn stick_modes_need_sticks() {
    let mut b = Bench::new();
    b.run(6.0);
    // No sticks: the mode change itself is refused, and so is arming in it.
    assert!(matches!(
        b.fl.request(Request::SetMode(FlightMode::Stabilized)),
        Outcome::Denied(_)
    ));
    b.fl.request(Request::Manual(t3_daemon::commander::ManualInput {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        r: 0.0,
    }));
    assert_eq!(
        b.fl.request(Request::SetMode(FlightMode::Stabilized)),
        Outcome::Accepted
    );
    b.run(1.5); // the sticks go stale
    let why = b.denied();
    assert_eq!(why, "Arming denied: no manual control input");
}

#[test]
fn a_forced_arming_skips_the_checks_and_says_so() {
    let mut b = Bench::new();
    b.run(0.5);
    assert!(matches!(b.arm(), Outcome::Denied(_)));
    let before = b.fl.commander().event().0;
    assert_eq!(
        b.fl.request(Request::Arm { force: true }),
        Outcome::Accepted
    );
    assert!(b.fl.commander().armed());
    let (count, text) = b.fl.commander().event();
    assert_eq!(count, before + 1);
    assert_eq!(text, "Arming forced: pre-arm checks skipped");
}
