//! A scripted mission in lockstep, end to end (`t3d mission run`'s runner): the square example
//! (57 s of flight) at the validated 1 kHz physics and at 500 Hz. The target is a
//! three-minute mission in ≤ 0.9 s on one core (≥ 200× real time), 500× as the aim: divide the
//! simulated time by the figure criterion prints.
//!
//! Run: `cargo bench -p t3-daemon --bench mission`.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use t3_daemon::mission_run::{RunOptions, run};

fn mission(c: &mut Criterion) {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/missions/square.plan");
    let plan = t3_mission::Plan::load(path).unwrap();
    let simulated = run(&plan, &RunOptions::default()).unwrap().sim_time_s;
    println!("square.plan: {simulated:.1} s simulated per run");
    let mut g = c.benchmark_group("mission");
    g.sample_size(10);
    for hz in [1000.0, 500.0] {
        let opts = RunOptions {
            physics_hz: hz,
            ..RunOptions::default()
        };
        g.bench_function(format!("square_{hz:.0}hz"), |b| {
            b.iter(|| black_box(run(black_box(&plan), &opts).unwrap().passed))
        });
    }
    g.finish();
}

criterion_group!(benches, mission);
criterion_main!(benches);
