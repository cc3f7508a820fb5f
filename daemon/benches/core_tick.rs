//! One flight-core tick (estimation + both attitude loops + allocation + mixer), and one whole
//! lockstep tick (2 physics steps + sensors + core), on ticks recorded from a hover.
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

criterion_group!(benches, core_tick, lockstep_tick);
criterion_main!(benches);
