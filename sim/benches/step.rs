//! Cost of one RK4 step of the U-K model (dt = 1 ms, inputs varied near hover).
//!
//! Run: `cargo bench -p t3-sim --bench step`.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use t3_sim::bench::HoverBench;

fn rk4_step(c: &mut Criterion) {
    let mut bench = HoverBench::new(&t3_config::Vehicle::default());
    c.bench_function("uk_rk4_step", |b| b.iter(|| black_box(bench.step())));
}

fn uk_accelerations(c: &mut Criterion) {
    let bench = HoverBench::new(&t3_config::Vehicle::default());
    c.bench_function("uk_accelerations", |b| {
        b.iter(|| black_box(bench.evaluate()))
    });
}

criterion_group!(benches, rk4_step, uk_accelerations);
criterion_main!(benches);
