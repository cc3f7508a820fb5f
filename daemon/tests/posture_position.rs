//! Position servo mode holds and changes a fuselage posture as torque (current) mode does
//! (issue 13 §5), in lockstep: take-off, a 10° nose-up posture, 10° → 0° → 10°, hovering, over
//! seeds, in both servo modes. The bench had found the thrust part swinging by ±6° at 0.6 Hz in
//! position mode, and seed 2 turned a full circle in yaw during the spool-up (the rotors' roll
//! and pitch torques fought the servos that set the tilt on the ground, the mixer saturated).
//! The plant's servos may also differ from the vehicle file (`servos.position_gain`,
//! `servos.damping`): position mode must stay within the same bounds for a servo twice as stiff
//! as configured (see `t3_daemon::core::flight_core::DAMPING_FF` for the measured margins).

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use t3_daemon::commander::{Outcome, Request};
use t3_daemon::core::FuselageMode;
use t3_daemon::runtime::FlightLoop;
use t3_hal::Hal;
use t3_hal::sim::{SimHal, SimHalConfig};

/// What one posture flight measured.
#[derive(Debug)]
struct Flown {
    /// The thrust part's pitch range while a posture is held, deg.
    tgp: [f64; 2],
    /// The fuselage's pitch range while the 10° posture is held, deg.
    fp: [f64; 2],
    /// The largest heading change from the arming to the end of the climb, deg.
    yaw_excursion: f64,
    /// A failsafe acted, or the vehicle disarmed, after the arming.
    failsafe: bool,
}

fn wrap_deg(a: f64) -> f64 {
    (a + 180.0).rem_euclid(360.0) - 180.0
}

fn fly(plant_gain: f64, plant_damping: f64, servo_mode: i32, seed: u64) -> Flown {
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
    let (mut armed_yaw, mut t0) = (None, None);
    let mut f = Flown {
        tgp: [f64::MAX, f64::MIN],
        fp: [f64::MAX, f64::MIN],
        yaw_excursion: 0.0,
        failsafe: false,
    };
    loop {
        let tick = hal.wait_tick().unwrap();
        let t = tick.now.as_secs_f64();
        let mut end = false;
        fl.step_with(&tick, &mut hal, |fl, hal| {
            let tr = *hal.world().truth();
            if armed_yaw.is_none() && fl.core().estimate().healthy && fl.core().origin().is_some() {
                assert_eq!(fl.request(Request::Arm { force: false }), Outcome::Accepted);
                fl.request(Request::Takeoff { altitude: 5.0 });
                armed_yaw = Some(tr.tgp.euler[2].to_degrees());
            }
            let Some(yaw0) = armed_yaw else {
                return;
            };
            if t0.is_none() {
                let dyaw = wrap_deg(tr.tgp.euler[2].to_degrees() - yaw0).abs();
                f.yaw_excursion = f.yaw_excursion.max(dyaw);
                if t > 15.0 {
                    t0 = Some(t);
                }
            }
            if let Some(t0) = t0 {
                let s = t - t0;
                if s > 10.0 {
                    end = true;
                    return;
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
                // Settled in each posture: 1.5 s after the first, 1.5 s after the change back.
                if (1.5..4.0).contains(&s) || s > 6.5 {
                    let (a, b) = (tr.tgp.euler[1].to_degrees(), tr.fp.euler[1].to_degrees());
                    f.tgp = [f.tgp[0].min(a), f.tgp[1].max(a)];
                    f.fp = [f.fp[0].min(b), f.fp[1].max(b)];
                }
            }
            f.failsafe |= fl.failsafe().action != t3_daemon::failsafe::Action::None
                || !fl.commander().armed();
        })
        .unwrap();
        if end {
            break;
        }
        assert!(t < 200.0);
    }
    f
}

fn check(label: &str, f: &Flown) {
    println!(
        "{label}: TGP pitch {:.1}..{:.1}°, FP pitch {:.1}..{:.1}°, yaw excursion {:.1}°, failsafe {}",
        f.tgp[0], f.tgp[1], f.fp[0], f.fp[1], f.yaw_excursion, f.failsafe
    );
    assert!(!f.failsafe, "{label}: a failsafe acted");
    assert!(
        f.tgp[1] - f.tgp[0] < 5.0,
        "{label}: the thrust part swung by {:.1}°",
        f.tgp[1] - f.tgp[0]
    );
    assert!(
        f.fp[0] > 9.0 && f.fp[1] < 11.0,
        "{label}: fuselage {:?}",
        f.fp
    );
    assert!(
        f.yaw_excursion < 20.0,
        "{label}: turned {:.1}° in yaw while taking off",
        f.yaw_excursion
    );
}

#[test]
fn position_mode_holds_and_changes_postures_as_torque_mode_does() {
    let seeds: u64 = std::env::var("T3_POSTURE_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(6);
    for seed in 1..=seeds {
        for mode in [0, 1] {
            let name = if mode == 1 { "position" } else { "torque" };
            check(
                &format!("{name} mode, seed {seed}"),
                &fly(20.0, 0.3, mode, seed),
            );
        }
    }
}

#[test]
fn position_mode_holds_postures_with_a_servo_stiffer_than_configured() {
    for (gain, damping) in [(40.0, 0.3), (100.0, 1.0)] {
        for seed in 1..=3 {
            check(
                &format!("plant servo {gain} N·m/rad, {damping} N·m·s/rad, seed {seed}"),
                &fly(gain, damping, 1, seed),
            );
        }
    }
}
