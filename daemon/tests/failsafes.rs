//! Failsafes under injected faults: the square mission flown by the mission runner (the daemon's
//! own flight loop, in lockstep with the simulator) with one fault injected mid-flight. Each test
//! asserts the failsafe that fired, its action, and the outcome — on the ground, disarmed, not
//! crashed (or, for a motor failure, the designed termination) — and that nothing panicked.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use t3_daemon::failsafe::{Action, Fault};
use t3_daemon::mission_run::{FaultSpec, RunOptions, RunResult, run};

fn fly(faults: &[&str], params: &[(&str, f64)]) -> RunResult {
    fly_with(RunOptions::default(), faults, params)
}

/// [`fly`] from `base`'s options (seed, wind, gusts…).
fn fly_with(base: RunOptions, faults: &[&str], params: &[(&str, f64)]) -> RunResult {
    let plan =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/missions/square.plan");
    let plan = t3_mission::Plan::load(&plan).unwrap();
    let opts = RunOptions {
        faults: faults
            .iter()
            .map(|f| f.parse::<FaultSpec>().unwrap())
            .collect(),
        params: params.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
        ..base
    };
    let r = run(&plan, &opts).unwrap();
    println!(
        "{faults:?}: passed {} {:?}; failsafes {:?}; end at {:.1?} m at {:.1} s; impact {:.2} m/s; max FP tilt {:.1}°, TGP {:.1}°",
        r.passed,
        r.reasons,
        r.failsafes,
        r.final_position.as_slice(),
        r.sim_time_s,
        r.impact_speed,
        r.max_fuselage_tilt_deg,
        r.max_tgp_tilt_deg
    );
    r
}

/// The first failsafe is `fault` taking `action`, and the run passed (on the ground, disarmed,
/// at rest and upright).
fn assert_lands(r: &RunResult, fault: Fault, action: Action) {
    assert!(r.passed, "{:?}", r.reasons);
    assert!(!r.crashed);
    assert_eq!(
        r.failsafes.first().map(|(_, f, a)| (*f, *a)),
        Some((fault, action)),
        "{:?}",
        r.failsafes
    );
    assert!(
        r.events.iter().any(|(_, e)| *e == fault.text(action)),
        "STATUSTEXT {:?} in {:?}",
        fault.text(action),
        r.events
    );
    assert!(r.impact_speed < 1.0, "came down at {} m/s", r.impact_speed);
}

#[test]
fn gnss_loss_lands_on_dead_reckoning() {
    let r = fly(&["gnss-loss@25"], &[]);
    assert_lands(&r, Fault::GnssLost, Action::Land);
    // Within COM_POS_FS_DELAY (1 s) and a tick.
    assert!((r.failsafes[0].0 - 26.0).abs() < 0.1, "{:?}", r.failsafes);
}

#[test]
fn degraded_gnss_lands() {
    let r = fly(&["gnss-degraded@25"], &[]);
    assert_lands(&r, Fault::GnssDegraded, Action::Land);
}

#[test]
fn a_lost_ground_station_returns_home_when_configured() {
    let r = fly(&["gcs-loss@20"], &[("NAV_DLL_ACT", 2.0)]);
    assert_lands(&r, Fault::GcsLink, Action::Return);
    assert!(
        r.final_position.xy().norm() < 1.5,
        "landed {:.2} m from home",
        r.final_position.xy().norm()
    );
    // PX4's default: no action — the mission flies on to its end.
    let r = fly(&["gcs-loss@20"], &[]);
    assert!(r.faults_seen.contains(Fault::GcsLink));
    assert!(r.failsafes.iter().all(|(_, _, a)| *a == Action::None));
}

#[test]
fn a_lost_rc_receiver_returns_home_or_lands_as_configured() {
    // The simulated receiver (CRSF's 50 Hz frames) goes silent at 20 s: lost after
    // COM_RC_LOSS_T (0.5 s); NAV_RCL_ACT 2 (PX4's default) returns.
    let r = fly(&["rc-loss@20"], &[]);
    assert_lands(&r, Fault::Rc, Action::Return);
    assert!((r.failsafes[0].0 - 20.5).abs() < 0.05, "{:?}", r.failsafes);
    assert!(r.final_position.xy().norm() < 1.5, "{:?}", r.final_position);
    let r = fly(
        &["rc-loss@20"],
        &[("NAV_RCL_ACT", 3.0), ("COM_RC_LOSS_T", 1.0)],
    );
    assert_lands(&r, Fault::Rc, Action::Land);
    assert!((r.failsafes[0].0 - 21.0).abs() < 0.05, "{:?}", r.failsafes);
    assert!(r.final_position.xy().norm() > 10.0, "landed where it was");
}

#[test]
fn an_emptying_battery_warns_returns_then_lands() {
    // 8 % left at 20 s: low, critical (7 %) a few seconds later, emergency (5 %) later.
    let r = fly(&["battery:0.08@20"], &[]);
    assert!(r.passed, "{:?}", r.reasons);
    let seq: Vec<_> = r.failsafes.iter().map(|(_, f, a)| (*f, *a)).collect();
    assert_eq!(
        seq,
        vec![
            (Fault::BatteryLow, Action::Warn),
            (Fault::BatteryCritical, Action::Return),
            (Fault::BatteryEmergency, Action::Land),
        ]
    );
    // The return went to the plan's rally point (5 m S, 5 m E of home), the nearest.
    let rally = nalgebra::Vector2::new(-5.0, 5.0);
    assert!(
        (r.final_position.xy() - rally).norm() < 1.5,
        "{:?}",
        r.final_position
    );
    // The voltage is filtered (τ 2 s): the drop is seen in about 5 s.
    assert!(r.failsafes[0].0 - 20.0 < 6.0);
}

#[test]
fn a_failed_imu_on_either_part_is_stood_in_for_by_the_other_through_the_joint() {
    for (fault, part) in [
        ("imu-tgp-stale@25", Fault::ImuTgp),
        ("imu-tgp-stuck@15", Fault::ImuTgp),
        ("imu-tgp-implausible@40", Fault::ImuTgp),
        ("imu-fp-stale@25", Fault::ImuFp),
        ("imu-fp-stuck@15", Fault::ImuFp),
        ("imu-fp-stuck@30", Fault::ImuFp),
    ] {
        let r = fly(&[fault], &[]);
        assert_lands(&r, part, Action::Land);
        // Detected within 50 ms of the fault (25 frozen samples, or 30 ms of silence).
        let at: f64 = fault.rsplit_once('@').unwrap().1.parse().unwrap();
        assert!(r.failsafes[0].0 - at < 0.06, "{fault}: {:?}", r.failsafes);
    }
}

#[test]
fn jammed_servos_and_lost_servo_feedback_lock_the_fuselage_and_land() {
    for fault in ["servo-stuck@25", "servo-stuck@22", "servo-feedback@25"] {
        let r = fly(&[fault], &[]);
        assert_lands(&r, Fault::Servo, Action::Land);
    }
}

#[test]
fn an_accelerometer_bias_step_is_learnt_or_caught_as_a_divergence_and_lands() {
    // Small: the estimator learns it on its random walk and the mission flies on, on track.
    let r = fly(&["accel-bias:0.1@25"], &[]);
    assert!(r.passed, "{:?}", r.reasons);
    assert!(r.failsafes.is_empty(), "{:?}", r.failsafes);
    assert!(r.max_track_error_m < 1.0, "{}", r.max_track_error_m);
    // Larger: the gate refuses the fixes, the estimator resets to them within a second
    // (a divergence) and the vehicle lands where it is — before this, 0.3 m/s² flew it 100 m
    // away and crashed it. The fault strikes at the (20, 20) corner. The landing brakes the
    // mission's 4 m/s at a leg's 1.5 m/s² first: up to 5.3 m more.
    let braking = 4.0f64.powi(2) / (2.0 * 1.5);
    for (bias, by) in [(0.3, 29.0), (3.0, 28.0)] {
        let r = fly(&[&format!("accel-bias:{bias}@25")], &[]);
        assert_lands(&r, Fault::Estimator, Action::Land);
        assert!(r.failsafes[0].0 < by, "{bias}: {:?}", r.failsafes);
        let off = (r.final_position.xy() - nalgebra::Vector2::new(20.0, 20.0)).norm();
        assert!(
            off < 10.0 + braking,
            "{bias}: landed {off:.1} m from where the fault struck"
        );
    }
}

#[test]
fn weak_motors_saturate_and_land_or_fly_on_with_a_margin() {
    // 65 % of the thrust (hover needs 60 %): saturated while braking for 2 s → land, softly.
    let r = fly(&["motor-weak:0.65@25"], &[]);
    assert_lands(&r, Fault::MotorSaturation, Action::Land);
    // 80 %: enough margin to fly the mission on, on track, without a failsafe.
    let r = fly(&["motor-weak:0.8@25"], &[]);
    assert!(r.passed, "{:?}", r.reasons);
    assert!(r.failsafes.is_empty(), "{:?}", r.failsafes);
}

#[test]
fn a_motor_failure_terminates_the_flight() {
    // One rotor out: the attitude passes FD_FAIL_R/P and the motors stop (PX4's failure
    // detector without a parachute). Controlled flight on three rotors — shifting the centre of
    // gravity with the servos — is not achieved.
    let r = fly(&["motor:1@25"], &[]);
    assert!(r.passed, "{:?}", r.reasons);
    assert_eq!(
        r.failsafes.last().map(|(_, f, a)| (*f, *a)),
        Some((Fault::MotorFailure, Action::Disarm))
    );
    assert!(r.failsafes.last().unwrap().0 - 25.0 < 1.0);
}

#[test]
fn the_log_tells_what_happened() {
    let dir = std::env::temp_dir().join(format!("t3-failsafe-log-{}", std::process::id()));
    let plan =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/missions/square.plan");
    let plan = t3_mission::Plan::load(&plan).unwrap();
    let opts = RunOptions {
        faults: vec!["gnss-loss@25".parse().unwrap()],
        log_dir: Some(dir.clone()),
        ..RunOptions::default()
    };
    let r = run(&plan, &opts).unwrap();
    assert!(r.passed, "{:?}", r.reasons);
    let file = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "ulg"))
        .unwrap();
    let log = t3_daemon::ulog::read(&std::fs::read(&file).unwrap()).unwrap();
    let mut failsafe_rows = Vec::new();
    let mut status_failsafe = false;
    for e in &log.events {
        if let t3_daemon::ulog::Event::Data(topic, t, row) = e {
            match topic.as_str() {
                "t3_failsafe" => failsafe_rows.push((*t, row.clone())),
                "vehicle_status" => status_failsafe |= row[2] == 1.0,
                _ => {}
            }
        }
    }
    let bit = f64::from(1u32 << Fault::GnssLost as u32);
    let first = failsafe_rows
        .iter()
        .find(|(_, row)| row[0] as u32 & bit as u32 != 0)
        .expect("t3_failsafe has the GNSS fault");
    assert_eq!(first.1[1], f64::from(Action::Land as u8));
    assert!((first.0 as f64 * 1e-6 - 26.0).abs() < 0.1);
    assert!(status_failsafe, "vehicle_status.failsafe set");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Landings a fault begins in the middle of the flight, found by fault campaigns
/// (`examples/campaigns/failsafes.toml` and a campaign over GNSS and IMU faults in both servo
/// modes, with wind and gusts): each of these tipped over at or after its touchdown before the
/// fixes named, and "attitude failure (motor?)" terminated it. Now each lands upright and
/// disarms on its own.
#[test]
fn landings_begun_in_flight_stay_upright() {
    struct Case {
        fault: &'static str,
        seed: u64,
        wind: (f64, f64),
        gust: f64,
        torque_servos: bool,
        /// What was wrong.
        why: &'static str,
    }
    let cases = [
        Case {
            fault: "imu-fp-stale@24.9",
            seed: 4_024_230_117,
            wind: (2.57, 103.6),
            gust: 0.0,
            torque_servos: true,
            why: "a landing begun at 1.8 m/s stood its setpoint still at once (38° of tilt), and \
                  the navigation filter on the TGP's IMU counted its gyro bias twice",
        },
        Case {
            fault: "gnss-degraded@21.8",
            seed: 3_410_539_535,
            wind: (2.58, 287.1),
            gust: 0.0,
            torque_servos: true,
            why: "on the ground the fuselage's loop levelled it against the ground through the \
                  servos, which pushed the thrust part onto its stops",
        },
        Case {
            fault: "gnss-loss@34.1",
            seed: 3_172_836_519,
            wind: (1.05, 295.7),
            gust: 0.21,
            torque_servos: true,
            why: "the land detector waited for a dead-reckoned horizontal speed that drifted to \
                  2 m/s: armed on the ground for a minute, then tipped",
        },
        Case {
            fault: "gnss-loss@23.2",
            seed: 2_538_823_864,
            wind: (3.19, 240.2),
            gust: 0.24,
            torque_servos: false,
            why: "the same in position servo mode",
        },
    ];
    for c in cases {
        let base = RunOptions {
            seed: c.seed,
            wind: Some(c.wind),
            gust_m_s: c.gust,
            ..RunOptions::default()
        };
        let servo_mode = if c.torque_servos { 0.0 } else { 1.0 };
        let r = fly_with(base, &[c.fault], &[("T3_SERVO_MODE", servo_mode)]);
        assert!(
            r.passed && !r.crashed,
            "{}: {:?} ({})",
            c.fault,
            r.reasons,
            c.why
        );
        // The landing's own failsafe only: no flight termination after it.
        assert_eq!(
            r.failsafes.len(),
            1,
            "{}: {:?} ({})",
            c.fault,
            r.failsafes,
            c.why
        );
        assert_eq!(r.failsafes[0].2, Action::Land, "{}", c.fault);
        assert!(
            r.max_tgp_tilt_deg < 40.0 && r.max_fuselage_tilt_deg < 20.0,
            "{}: FP {:.1}°, TGP {:.1}° ({})",
            c.fault,
            r.max_fuselage_tilt_deg,
            r.max_tgp_tilt_deg,
            c.why
        );
        assert!(r.impact_speed < 1.0, "{}: {} m/s", c.fault, r.impact_speed);
        // Disarmed by the land detector within a minute of the fault.
        let at: f64 = c.fault.rsplit_once('@').unwrap().1.parse().unwrap();
        assert!(
            r.sim_time_s < at + 60.0,
            "{}: ended at {:.1} s",
            c.fault,
            r.sim_time_s
        );
    }
}
