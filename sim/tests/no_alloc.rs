//! The physics step allocates nothing: a counting global allocator watches the bare RK4 step
//! and the full `World::step` (sensors, contact, servos, wind).

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test
#![allow(unsafe_code)] // a global allocator is unsafe by definition; it only counts and forwards

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use t3_sim::environment::WindParams;
use t3_sim::linkage::Pair;
use t3_sim::servo::ServoCommand;
use t3_sim::world::{Input, World, WorldParams};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_allocates_nothing() {
    let probe = ALLOCS.load(Ordering::Relaxed);
    std::hint::black_box(vec![1u8; 16]);
    assert!(
        ALLOCS.load(Ordering::Relaxed) > probe,
        "the counting allocator is in effect"
    );

    let v = t3_config::Vehicle::default();
    let mut bench = t3_sim::bench::HoverBench::new(&v);
    bench.step();
    let before = ALLOCS.load(Ordering::Relaxed);
    for _ in 0..5000 {
        std::hint::black_box(bench.step());
    }
    assert_eq!(
        ALLOCS.load(Ordering::Relaxed) - before,
        0,
        "bare RK4 step allocated"
    );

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
    let before = ALLOCS.load(Ordering::Relaxed);
    for _ in 0..3000 {
        std::hint::black_box(world.step(&input).unwrap());
    }
    assert_eq!(
        ALLOCS.load(Ordering::Relaxed) - before,
        0,
        "World::step allocated"
    );
}
