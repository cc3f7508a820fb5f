//! The scenarios of issue 3 fly and pass, for several seeds and both servo modes.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use t3_daemon::core::{FuselageMode, ServoMode};
use t3_daemon::scenario::{self, CircleParams, GnssGrade, ScenarioOptions, ScenarioResult};

fn opts(seed: u64, servo_mode: ServoMode) -> ScenarioOptions {
    ScenarioOptions {
        seed,
        servo_mode,
        ..ScenarioOptions::default()
    }
}

fn metric(r: &ScenarioResult, name: &str) -> f64 {
    r.metrics
        .iter()
        .find(|(k, _)| k == name)
        .map(|(_, v)| *v)
        .unwrap_or_else(|| panic!("no metric {name}"))
}

fn assert_passed(r: &ScenarioResult) {
    assert!(
        r.passed,
        "{} seed {} failed: {:?}",
        r.name, r.seed, r.checks
    );
}

#[test]
fn hover_passes_for_several_seeds_in_both_servo_modes() {
    for seed in [1, 2, 3] {
        for mode in [ServoMode::Torque, ServoMode::Position] {
            let r = scenario::hover(&opts(seed, mode)).unwrap();
            assert_passed(&r);
            assert!(metric(&r, "pos_err_rms_m") < 0.10 && metric(&r, "fp_tilt_rms_deg") < 0.5);
        }
    }
}

#[test]
fn circle_keeps_the_fuselage_level_while_the_tgp_tilts() {
    for seed in [1, 2, 3] {
        for mode in [ServoMode::Torque, ServoMode::Position] {
            let r = scenario::circle(&opts(seed, mode), &CircleParams::default()).unwrap();
            assert_passed(&r);
            let expected = metric(&r, "tgp_tilt_expected_deg");
            let tgp = metric(&r, "tgp_tilt_mean_deg");
            assert!(
                (tgp - expected).abs() < 1.5,
                "TGP tilt {tgp}° vs atan(V²/Rg) = {expected}°"
            );
            assert!(metric(&r, "fp_tilt_max_deg") < 1.5);
        }
    }
}

#[test]
fn circle_in_follow_mode_tilts_the_fuselage_with_the_tgp() {
    let o = ScenarioOptions {
        fuselage: FuselageMode::Follow,
        ..ScenarioOptions::default()
    };
    let r = scenario::circle(&o, &CircleParams::default()).unwrap();
    assert_passed(&r);
    assert!(metric(&r, "fp_tilt_rms_deg") > 5.0);
}

#[test]
fn standard_gnss_still_flies_and_keeps_the_fuselage_level() {
    let o = ScenarioOptions {
        gnss: GnssGrade::Standard,
        ..ScenarioOptions::default()
    };
    for r in [
        scenario::hover(&o).unwrap(),
        scenario::circle(&o, &CircleParams::default()).unwrap(),
    ] {
        assert_passed(&r);
        assert!(metric(&r, "fp_tilt_rms_deg") < 0.5, "{}", r.name);
    }
}

#[test]
fn the_same_seed_replays_exactly() {
    let a = scenario::hover(&opts(4, ServoMode::Torque)).unwrap();
    let b = scenario::hover(&opts(4, ServoMode::Torque)).unwrap();
    assert_eq!(a.metrics, b.metrics);
    // Bit for bit (the reference is NaN before arming, so compare the printed bits).
    assert_eq!(format!("{:?}", a.samples), format!("{:?}", b.samples));
}

#[test]
fn dash_tilts_the_tgp_hard_while_the_fuselage_stays_level() {
    for seed in [1, 2] {
        for mode in [ServoMode::Torque, ServoMode::Position] {
            let r = scenario::dash(&opts(seed, mode)).unwrap();
            assert_passed(&r);
            assert!(metric(&r, "tgp_tilt_max_deg") >= 15.0 && metric(&r, "fp_tilt_max_deg") < 2.5);
        }
    }
}

#[test]
fn posture_holds_pitch_then_roll_in_hover_and_along_a_circle() {
    for seed in [1, 2] {
        for mode in [ServoMode::Torque, ServoMode::Position] {
            let r = scenario::posture(&opts(seed, mode)).unwrap();
            assert_passed(&r);
            for phase in [
                "posture_err_hover_pitch_deg",
                "posture_err_hover_roll_deg",
                "posture_err_circle_pitch_deg",
                "posture_err_circle_roll_deg",
            ] {
                assert!(metric(&r, phase) < 0.5, "{phase}");
            }
        }
    }
}

#[test]
fn a_side_gust_is_recovered_within_3_s() {
    for seed in [1, 2, 3] {
        for mode in [ServoMode::Torque, ServoMode::Position] {
            let r = scenario::gust(&opts(seed, mode)).unwrap();
            assert_passed(&r);
            assert!(metric(&r, "recovery_time_s") < 3.0 && metric(&r, "fp_tilt_max_deg") < 2.0);
        }
    }
}

#[test]
fn take_off_from_a_15_degree_slope_without_drift() {
    for seed in [1, 2, 3] {
        for mode in [ServoMode::Torque, ServoMode::Position] {
            let r = scenario::slope(&opts(seed, mode), 15.0).unwrap();
            assert_passed(&r);
            assert!(metric(&r, "liftoff_drift_m") < 0.15);
            assert_eq!(metric(&r, "tipped_over"), 0.0);
        }
    }
}

#[test]
fn every_scenario_flies_with_standard_gnss() {
    let o = ScenarioOptions {
        gnss: GnssGrade::Standard,
        ..ScenarioOptions::default()
    };
    let runs = [
        scenario::dash(&o).unwrap(),
        scenario::posture(&o).unwrap(),
        scenario::gust(&o).unwrap(),
        scenario::slope(&o, 15.0).unwrap(),
    ];
    for r in runs {
        assert_passed(&r);
    }
}

/// A check that cannot be judged with the options (the position errors with a standard
/// receiver, the fuselage's tilt when it follows) is said to be not judged: it is neither
/// printed as passed nor counted (before, `!judged || …` reported `[ok] pos_err_rms_m … < 0.10`).
#[test]
fn checks_that_cannot_be_judged_say_so_and_do_not_pass() {
    let standard = scenario::hover(&ScenarioOptions {
        gnss: GnssGrade::Standard,
        fuselage: FuselageMode::Follow,
        ..ScenarioOptions::default()
    })
    .unwrap();
    assert!(
        !standard
            .checks
            .iter()
            .any(|(c, _)| c.starts_with("pos_err_rms_m") || c.starts_with("fp_tilt_rms_deg")),
        "{:?}",
        standard.checks
    );
    assert_eq!(standard.not_judged.len(), 2, "{:?}", standard.not_judged);
    assert!(standard.not_judged[0].starts_with("pos_err_rms_m"));
    assert!(standard.not_judged[1].starts_with("fp_tilt_rms_deg"));
    let rtk = scenario::hover(&ScenarioOptions::default()).unwrap();
    assert!(rtk.not_judged.is_empty(), "{:?}", rtk.not_judged);
    assert!(
        rtk.checks
            .iter()
            .any(|(c, ok)| c.starts_with("pos_err_rms_m") && *ok),
        "{:?}",
        rtk.checks
    );
}
