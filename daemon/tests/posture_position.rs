//! Position servo mode holding and changing a fuselage posture (issue 13 §5), in lockstep: a
//! 10° nose-up posture, 10° → 0° → 10°, hovering. The plant's servos may be stiffer than the
//! vehicle file says (`servos.position_gain`), as a real XM430 is than a first guess.
//!
//! NOT FIXED: with the plant's servos five times stiffer than configured, position mode holds the
//! fuselage (10.0 ± 0.3°) but the thrust part oscillates by ±5–6° (the bench's finding); and even
//! with the stiffness as configured, seed 2 turns a full circle in yaw during the spool-up and
//! then swings ±6° at the hover (before the spool-up's tilt-only target it tipped over and was
//! terminated). Torque mode holds every case. The test is ignored until position mode is fixed:
//! `cargo test --release -p t3-daemon --test posture_position -- --ignored --nocapture`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use t3_daemon::commander::{Outcome, Request};
use t3_daemon::core::FuselageMode;
use t3_daemon::runtime::FlightLoop;
use t3_hal::Hal;
use t3_hal::sim::{SimHal, SimHalConfig};

/// Flies the posture script: the TGP's and the FP's pitch ranges while a posture is held, deg,
/// and whether a failsafe acted (or the vehicle disarmed) after the arming.
fn fly(
    plant_gain: f64,
    plant_damping: f64,
    servo_mode: i32,
    seed: u64,
) -> ([f64; 2], [f64; 2], bool) {
    let grade = t3_daemon::scenario::GnssGrade::Rtk;
    let mut base = t3_config::Vehicle::default();
    let vehicle = t3_daemon::scenario::scenario_vehicle(&base, grade);
    base.servos.position_gain = plant_gain;
    base.servos.damping = plant_damping;
    let plant = t3_daemon::scenario::scenario_vehicle(&base, grade);
    let world = t3_sim::world::WorldParams {
        seed,
        ..Default::default()
    };
    let mut hal = SimHal::new(
        &plant,
        SimHalConfig {
            world,
            ..SimHalConfig::default()
        },
    )
    .unwrap();
    let mut fl = FlightLoop::new(&vehicle);
    let index = t3_daemon::params::index_of("T3_SERVO_MODE").unwrap();
    fl.request(Request::Param {
        index,
        value: f64::from(servo_mode),
    });
    let (mut armed, mut t0) = (false, None);
    let (mut tgp, mut fp) = ([f64::MAX, f64::MIN], [f64::MAX, f64::MIN]);
    let mut failsafe = false;
    loop {
        let tick = hal.wait_tick().unwrap();
        let t = tick.now.as_secs_f64();
        fl.observe(&tick);
        if !armed && fl.core().estimate().healthy && fl.core().origin().is_some() {
            assert_eq!(fl.request(Request::Arm { force: false }), Outcome::Accepted);
            fl.request(Request::Takeoff { altitude: 5.0 });
            armed = true;
        }
        if armed && t0.is_none() && t > 15.0 {
            t0 = Some(t);
        }
        if let Some(t0) = t0 {
            let s = t - t0;
            if s > 10.0 {
                break;
            }
            let pitch = if (4.0..5.0).contains(&s) {
                0.0
            } else {
                10f64.to_radians()
            };
            let want = FuselageMode::Hold { roll: 0.0, pitch };
            if fl.core().fuselage_mode() != want {
                fl.request(Request::Fuselage(want));
            }
            if (1.5..4.0).contains(&s) || s > 6.5 {
                let tr = hal.world().truth();
                let (a, b) = (tr.tgp.euler[1].to_degrees(), tr.fp.euler[1].to_degrees());
                tgp = [tgp[0].min(a), tgp[1].max(a)];
                fp = [fp[0].min(b), fp[1].max(b)];
            }
        }
        if armed {
            failsafe |= fl.failsafe().action != t3_daemon::failsafe::Action::None
                || !fl.commander().armed();
        }
        let cmd = fl.control(&tick);
        hal.write_actuators(&cmd).unwrap();
        assert!(t < 200.0);
    }
    (tgp, fp, failsafe)
}

#[test]
#[ignore = "issue 13 §5: position mode with servos stiffer than configured oscillates; not fixed"]
fn position_mode_holds_and_changes_postures_with_a_stiffer_servo_than_configured() {
    for (gain, damping) in [(20.0, 0.3), (100.0, 1.0)] {
        for mode in [0, 1] {
            for seed in 1..=3 {
                let (tgp, fp, failsafe) = fly(gain, damping, mode, seed);
                println!(
                    "plant servo {gain} N·m/rad, mode {}, seed {seed}: TGP pitch {:.1}..{:.1}°, FP pitch {:.1}..{:.1}°, failsafe {failsafe}",
                    if mode == 1 { "position" } else { "torque" },
                    tgp[0],
                    tgp[1],
                    fp[0],
                    fp[1]
                );
                assert!(!failsafe);
                assert!(tgp[1] - tgp[0] < 4.0, "TGP swung {:.1}°", tgp[1] - tgp[0]);
                assert!(fp[0] > 9.0 && fp[1] < 11.0, "FP {fp:?}");
            }
        }
    }
}
