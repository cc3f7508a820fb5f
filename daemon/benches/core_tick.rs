//! One flight-core tick (estimation + both attitude loops + allocation + mixer), one lockstep tick
//! of the HAL and the core (2 physics steps + sensors + core), and one full lockstep step as the
//! scenarios and missions fly it (`FlightLoop::step`: the HAL's tick, the requests, the failsafe
//! monitor, the commander, the core, the write), on a hover. Beside them, `t3-sim`'s `step`
//! bench is the bare U-K step.
//!
//! Run: `cargo bench -p t3-daemon --bench core_tick`.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use t3_daemon::core::position_control::PositionSetpoint;
use t3_daemon::core::{FlightCore, FuselageMode, ServoMode};
use t3_daemon::scenario::{GnssGrade, scenario_vehicle};
use t3_hal::Hal;
use t3_hal::sim::{SimHal, SimHalConfig};
use t3_hal::types::Tick;

type V3 = nalgebra::Vector3<f64>;

/// Flies 12 s (take-off, hover at 3 m) and records the ticks and the core state after 10 s.
fn recorded() -> (FlightCore, Vec<Tick>, PositionSetpoint) {
    let v = scenario_vehicle(&t3_config::Vehicle::default(), GnssGrade::Rtk);
    let mut hal = SimHal::new(&v, SimHalConfig::default()).unwrap();
    let mut core = FlightCore::new(&v, FuselageMode::Level, ServoMode::Torque);
    let mut ticks = Vec::new();
    let mut sp: Option<PositionSetpoint> = None;
    let mut snapshot = None;
    for k in 0..6000u32 {
        let tick = hal.wait_tick().unwrap();
        let t = tick.now.as_secs_f64();
        if sp.is_none() && core.estimate().healthy && t > 3.5 {
            let p = core.estimate().position;
            sp = Some(PositionSetpoint {
                position: p - V3::new(0.0, 0.0, 3.0),
                velocity: V3::zeros(),
                acceleration: V3::zeros(),
                yaw: 0.0,
            });
        }
        if k == 5000 {
            snapshot = Some(core.clone());
        }
        if k >= 5000 {
            ticks.push(tick);
        }
        let cmd = core.update(&tick, sp.as_ref());
        hal.write_actuators(&cmd).unwrap();
    }
    (snapshot.unwrap(), ticks, sp.unwrap())
}

fn core_tick(c: &mut Criterion) {
    let (core0, ticks, sp) = recorded();
    let mut core = core0.clone();
    let mut i = 0;
    c.bench_function("flight_core_tick", |b| {
        b.iter(|| {
            if i == ticks.len() {
                core = core0.clone();
                i = 0;
            }
            let out = core.update(&ticks[i], Some(&sp));
            i += 1;
            black_box(out)
        })
    });
}

fn lockstep_tick(c: &mut Criterion) {
    let v = scenario_vehicle(&t3_config::Vehicle::default(), GnssGrade::Rtk);
    let (core0, _, sp) = recorded();
    let mut hal = SimHal::new(&v, SimHalConfig::default()).unwrap();
    let mut core = core0;
    let mut cmd = t3_hal::types::ActuatorCommand::Disarmed;
    c.bench_function("lockstep_tick_sim_sensors_core", |b| {
        b.iter(|| {
            hal.write_actuators(&cmd).unwrap();
            let tick = hal.wait_tick().unwrap();
            // Keep flying a hover: the core holds the vehicle whatever its state.
            cmd = core.update(&tick, Some(&sp));
            black_box(&cmd);
            if hal.world().time() > 60.0 {
                hal = SimHal::new(&v, SimHalConfig::default()).unwrap();
            }
        })
    });
}

/// A FlightLoop armed and hovering 3 m up by the commander's take-off, on its SimHal.
fn hovering_loop() -> (t3_daemon::runtime::FlightLoop, SimHal) {
    use t3_daemon::commander::{Outcome, Request};
    let v = scenario_vehicle(&t3_config::Vehicle::default(), GnssGrade::Rtk);
    let mut hal = SimHal::new(&v, SimHalConfig::default()).unwrap();
    let mut fl = t3_daemon::runtime::FlightLoop::new(&v);
    let mut armed = false;
    for _ in 0..6000 {
        let tick = hal.wait_tick().unwrap();
        fl.step_with(&tick, &mut hal, |fl, _| {
            if !armed && tick.now.as_secs_f64() > 3.5 {
                armed = fl.request(Request::Arm { force: false }) == Outcome::Accepted;
                fl.request(Request::Takeoff { altitude: 3.0 });
            }
        })
        .unwrap();
    }
    assert!(armed && !fl.commander().landed(), "hovering");
    (fl, hal)
}

fn lockstep_step(c: &mut Criterion) {
    let (mut fl, mut hal) = hovering_loop();
    let mut n = 0u32;
    c.bench_function("lockstep_step_full", |b| {
        b.iter(|| {
            let tick = hal.wait_tick().unwrap();
            let cmd = fl.step_with(&tick, &mut hal, |_, _| {}).unwrap();
            black_box(cmd);
            n += 1;
            if n == 20_000 {
                // Start over from a hover, so every sample is one of a hovering flight (40 s of
                // it, then 12 s of setting up, rarely enough not to show).
                (fl, hal) = hovering_loop();
                n = 0;
            }
        })
    });
}

criterion_group!(benches, core_tick, lockstep_tick, lockstep_step);
criterion_main!(benches);
