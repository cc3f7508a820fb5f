//! Golden change indication (as PX4's EKF change-indication CSVs): the key signals of one
//! scenario, decimated to 5 Hz, are committed in `tests/golden/`. Any behaviour change shows as a
//! diff in review; accept an intended one with `T3_UPDATE_GOLDEN=1 cargo test -p t3-daemon --test golden`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use t3_daemon::report::csv;
use t3_daemon::scenario::{self, CircleParams, ScenarioOptions};

const FILE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/circle_seed1.csv");

fn current() -> String {
    let r = scenario::circle(&ScenarioOptions::default(), &CircleParams::default()).unwrap();
    let decimated: Vec<_> = r.samples.iter().step_by(10).copied().collect();
    csv(&decimated)
}

#[test]
fn circle_key_signals_match_the_committed_golden_file() {
    let now = current();
    if std::env::var_os("T3_UPDATE_GOLDEN").is_some() {
        std::fs::write(FILE, &now).unwrap();
        return;
    }
    let golden =
        std::fs::read_to_string(FILE).expect("golden file present (T3_UPDATE_GOLDEN=1 writes it)");
    let (g, n): (Vec<&str>, Vec<&str>) = (golden.lines().collect(), now.lines().collect());
    assert_eq!(g.len(), n.len(), "row count changed");
    assert_eq!(g[0], n[0], "columns changed");
    // Values are printed with 4 decimals; allow one unit in the last place for libm differences
    // between machines, nothing more.
    for (row, (a, b)) in g.iter().zip(&n).enumerate().skip(1) {
        for (col, (x, y)) in a.split(',').zip(b.split(',')).enumerate() {
            if x == y {
                continue;
            }
            let (x, y): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
            assert!(
                (x - y).abs() <= 1.5e-4,
                "row {row}, column {col}: golden {x}, now {y} (behaviour changed?)"
            );
        }
    }
}
