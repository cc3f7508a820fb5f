//! The physics step allocates nothing: a counting global allocator watches the bare RK4 step
//! and the full `World::step` (sensors, contact, servos, wind).

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod alloc;

use alloc::{Counting, assert_installed, counting};
use t3_sim::environment::WindParams;
use t3_sim::linkage::Pair;
use t3_sim::servo::ServoCommand;
use t3_sim::world::{Input, World, WorldParams};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_allocates_nothing() {
    assert_installed();

    let v = t3_config::Vehicle::default();
    let mut bench = t3_sim::bench::HoverBench::new(&v);
    bench.step();
    let (n, ()) = counting(|| {
        for _ in 0..5000 {
            std::hint::black_box(bench.step());
        }
    });
    assert_eq!(n, 0, "bare RK4 step allocated");

    let params = WorldParams {
        seed: 3,
        wind: WindParams::from_direction(4.0, 1.0, 1.0),
        ..WorldParams::default()
    };
    let mut world = World::new(&v, params).unwrap();
    let h = v.hover_thrust_per_rotor();
    let input = Input {
        thrust: [1.1 * h; 4],
        servo: ServoCommand::ShaftAngle(Pair::new(0.02, -0.02)),
    };
    world.step(&input).unwrap();
    let (n, ()) = counting(|| {
        for _ in 0..3000 {
            std::hint::black_box(world.step(&input).unwrap());
        }
    });
    assert_eq!(n, 0, "World::step allocated");
}
