//! The flight-core tick allocates nothing, and neither does a lockstep tick of the simulator HAL:
//! a counting global allocator watches 3000 ticks of flight.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

#[path = "../../sim/tests/alloc/mod.rs"]
mod alloc;

use alloc::{Counting, assert_installed, counting};
use t3_daemon::core::position_control::PositionSetpoint;
use t3_daemon::core::{FlightCore, FuselageMode, ServoMode};
use t3_daemon::scenario::{GnssGrade, scenario_vehicle};
use t3_hal::Hal;
use t3_hal::sim::{SimHal, SimHalConfig};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn flying_allocates_nothing_per_tick() {
    assert_installed();
    let v = scenario_vehicle(&t3_config::Vehicle::default(), GnssGrade::Rtk);
    let mut hal = SimHal::new(&v, SimHalConfig::default()).unwrap();
    let mut core = FlightCore::new(&v, FuselageMode::Level, ServoMode::Torque);
    let mut sp = None;
    let fly =
        |n: u32, hal: &mut SimHal, core: &mut FlightCore, sp: &mut Option<PositionSetpoint>| {
            for _ in 0..n {
                let tick = hal.wait_tick().unwrap();
                if sp.is_none() && core.estimate().healthy && tick.now.as_secs_f64() > 3.5 {
                    let p = core.estimate().position;
                    *sp = Some(PositionSetpoint {
                        position: p - nalgebra::Vector3::new(0.0, 0.0, 3.0),
                        velocity: Default::default(),
                        acceleration: Default::default(),
                        yaw: 0.0,
                    });
                }
                let cmd = core.update(&tick, sp.as_ref());
                hal.write_actuators(&cmd).unwrap();
            }
        };
    fly(2500, &mut hal, &mut core, &mut sp); // past arming, climbing
    assert!(sp.is_some(), "armed and flying");
    let (n, ()) = counting(|| fly(3000, &mut hal, &mut core, &mut sp));
    assert_eq!(n, 0, "a tick allocated");
}

/// The full lockstep step — the HAL's tick, the requests, the failsafe monitor, the pre-arm
/// state, the commander, the core, the write — as the scenarios and missions fly it.
#[test]
fn a_full_lockstep_step_allocates_nothing() {
    use t3_daemon::commander::{Outcome, Request};
    assert_installed();
    let v = scenario_vehicle(&t3_config::Vehicle::default(), GnssGrade::Rtk);
    let mut hal = SimHal::new(&v, SimHalConfig::default()).unwrap();
    let mut fl = t3_daemon::runtime::FlightLoop::new(&v);
    let mut armed = false;
    let mut fly = |n: u32, hal: &mut SimHal, fl: &mut t3_daemon::runtime::FlightLoop| {
        for _ in 0..n {
            let tick = hal.wait_tick().unwrap();
            fl.step_with(&tick, hal, |fl, _| {
                if !armed && tick.now.as_secs_f64() > 3.5 {
                    armed = fl.request(Request::Arm { force: false }) == Outcome::Accepted;
                    fl.request(Request::Takeoff { altitude: 3.0 });
                }
            })
            .unwrap();
        }
    };
    fly(4000, &mut hal, &mut fl); // armed, taking off
    assert!(!fl.commander().landed(), "flying");
    let (n, ()) = counting(|| fly(3000, &mut hal, &mut fl));
    assert_eq!(n, 0, "a lockstep step allocated");
}
