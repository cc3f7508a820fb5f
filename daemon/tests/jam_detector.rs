//! The jammed-joint detector against aggressive but ordinary flying (issue 13 §3): stick
//! reversals at 5 Hz, full deflection, a fast offboard dash, go-to reversals at 5 m/s and gusts,
//! each over several seeds, must raise no servo failsafe; injected jams are still caught, and
//! after a landing the vehicle can be armed again once the joint is back at centre.
//!
//! `T3_JAM_SEEDS=N` flies each manoeuvre over N seeds (3 by default); the figures printed are
//! those of `docs/safety.md`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use t3_daemon::commander::{FlightMode, ManualInput, OffboardSetpoint, Outcome, Request};
use t3_daemon::failsafe::Fault;
use t3_daemon::runtime::FlightLoop;
use t3_hal::Hal;
use t3_hal::sim::{SimFault, SimHal, SimHalConfig};

type V3 = nalgebra::Vector3<f64>;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Manoeuvre {
    /// Position mode, full pitch stick reversed every 0.1 s (5 Hz).
    StickReversals,
    /// Position mode, both sticks at full deflection, the diagonal changed every 3 s.
    FullDeflection,
    /// Offboard velocity: 10 m/s north, stop, 10 m/s south, stop.
    OffboardDash,
    /// Go-to (DO_REPOSITION) at 5 m/s, 25 m north and back, reversed mid-leg every 2.5 s.
    GotoReversals,
    /// Holding in 8 m/s of wind with 3 m/s gusts.
    Gusts,
}

const ALL: [Manoeuvre; 5] = [
    Manoeuvre::StickReversals,
    Manoeuvre::FullDeflection,
    Manoeuvre::OffboardDash,
    Manoeuvre::GotoReversals,
    Manoeuvre::Gusts,
];

/// What a flight showed.
struct Flown {
    /// When the servo failsafe fired (flight time, s), if it did.
    servo_fault: Option<f64>,
    /// The first failsafe that acted, and when.
    first_failsafe: Option<(f64, Fault)>,
    /// Largest TGP tilt, degrees.
    tilt_max: f64,
    /// Largest speed, m/s.
    speed_max: f64,
    /// Largest joint tracking error (the servos' side), degrees.
    tracking_max: f64,
    /// Largest TGP attitude error while the TGP turns slower than JAM_RATE, degrees.
    stuck_max: f64,
    /// The longest the jam evidence held without a jam, s (the detector waits JAM_TIME).
    evidence_max: f64,
    /// The flight loop at the end.
    fl: FlightLoop,
    /// Its HAL.
    hal: SimHal,
}

/// Flies `m` for `secs` after a take-off to 5 m, with `fault` injected at its time after the
/// manoeuvre starts.
fn fly(m: Manoeuvre, seed: u64, secs: f64, fault: Option<(f64, SimFault)>) -> Flown {
    let vehicle = t3_daemon::scenario::scenario_vehicle(
        &t3_config::Vehicle::default(),
        t3_daemon::scenario::GnssGrade::Rtk,
    );
    let mut world = t3_sim::world::WorldParams {
        seed,
        ..Default::default()
    };
    if m == Manoeuvre::Gusts {
        world.wind = t3_sim::environment::WindParams {
            steady_ned: t3_sim::math::Vec3::new(-8.0, 0.0, 0.0),
            gust_std: 3.0,
            gust_time: 1.0,
        };
    }
    let mut hal = SimHal::new(
        &vehicle,
        SimHalConfig {
            world,
            ..SimHalConfig::default()
        },
    )
    .unwrap();
    let mut fl = FlightLoop::new(&vehicle);
    let (mut armed, mut started): (bool, Option<f64>) = (false, None);
    let (mut servo_fault, mut tilt_max, mut speed_max) = (None, 0.0f64, 0.0f64);
    let (mut tracking_max, mut stuck_max) = (0.0f64, 0.0f64);
    let mut first_failsafe = None;
    let (mut evidence_since, mut evidence_max): (Option<f64>, f64) = (None, 0.0);
    let mut saturated_at = f64::NEG_INFINITY;
    let mut phase = usize::MAX;
    loop {
        let tick = hal.wait_tick().unwrap();
        let t = tick.now.as_secs_f64();
        let mut end = false;
        fl.step_with(&tick, &mut hal, |fl, hal| {
            let est = fl.core().estimate();
            if !armed && est.healthy && fl.core().origin().is_some() {
                assert_eq!(fl.request(Request::Arm { force: false }), Outcome::Accepted);
                assert_eq!(
                    fl.request(Request::Takeoff { altitude: 5.0 }),
                    Outcome::Accepted
                );
                armed = true;
            }
            if armed && started.is_none() && fl.commander().mode() == FlightMode::Hold && t > 10.0 {
                started = Some(t);
                if let Some((at, f)) = fault {
                    hal.schedule(t + at, f);
                }
            }
            if let Some(t0) = started {
                let s = t - t0;
                if s > secs {
                    end = true;
                    return;
                }
                let k = (s / step_of(m)) as usize;
                let new_phase = k != phase;
                phase = k;
                let manual = |x: f64, y: f64| {
                    Request::Manual(ManualInput {
                        x,
                        y,
                        z: 0.5,
                        r: 0.0,
                    })
                };
                match m {
                    Manoeuvre::StickReversals => {
                        if s < 0.01 {
                            fl.request(manual(0.0, 0.0));
                            fl.request(Request::SetMode(FlightMode::Position));
                        }
                        fl.request(manual(if k.is_multiple_of(2) { 1.0 } else { -1.0 }, 0.0));
                    }
                    Manoeuvre::FullDeflection => {
                        if s < 0.01 {
                            fl.request(manual(0.0, 0.0));
                            fl.request(Request::SetMode(FlightMode::Position));
                        }
                        let (x, y) = [(1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0)][k % 4];
                        fl.request(manual(x, y));
                    }
                    Manoeuvre::OffboardDash => {
                        let v = [10.0, 0.0, -10.0, 0.0][k % 4];
                        fl.request(Request::Offboard(OffboardSetpoint {
                            velocity: Some(V3::new(v, 0.0, 0.0)),
                            ..OffboardSetpoint::default()
                        }));
                        if s < 0.01 {
                            fl.request(Request::SetMode(FlightMode::Offboard));
                        }
                    }
                    Manoeuvre::GotoReversals => {
                        if new_phase {
                            let north = if k.is_multiple_of(2) { 25.0 } else { -25.0 };
                            fl.request(Request::Reposition {
                                target: V3::new(north, 0.0, f64::NAN),
                                speed: Some(5.0),
                                yaw: None,
                            });
                        }
                    }
                    Manoeuvre::Gusts => {}
                }
                if let (None, Some((f, _))) = (first_failsafe, fl.failsafe().new) {
                    first_failsafe = Some((s, f));
                }
                if servo_fault.is_none() && fl.failsafe().active.contains(Fault::Servo) {
                    servo_fault = Some(s);
                }
                let e = fl.core().estimate();
                let z = e.q_tgp * V3::z();
                tilt_max = tilt_max.max(z[2].clamp(-1.0, 1.0).acos().to_degrees());
                speed_max = speed_max.max(e.velocity.norm());
                let jt = fl.core().status().joint_tracking;
                let mx = fl.core().status().mixer;
                if mx.thrust_saturated || mx.saturated[0] || mx.saturated[1] {
                    saturated_at = s;
                }
                // The monitor's evidence, with the default T3_FD_JAM_ANG.
                let limit = 5f64.to_radians();
                let evidence = jt.error.iter().any(|e| e.abs() > limit)
                    || (jt.tgp_error > 2.0 * limit
                        && jt.tgp_rate < t3_daemon::failsafe::JAM_RATE
                        && s - saturated_at > t3_daemon::failsafe::JAM_TIME);
                if evidence && servo_fault.is_none() {
                    let since = *evidence_since.get_or_insert(s);
                    evidence_max = evidence_max.max(s - since);
                } else {
                    evidence_since = None;
                }
                if servo_fault.is_none() {
                    tracking_max =
                        tracking_max.max(jt.error[0].abs().max(jt.error[1].abs()).to_degrees());
                    if jt.tgp_rate < t3_daemon::failsafe::JAM_RATE {
                        stuck_max = stuck_max.max(jt.tgp_error.to_degrees());
                    }
                }
            }
        })
        .unwrap();
        if end {
            break;
        }
        assert!(t < 200.0, "{m:?}: never started");
    }
    Flown {
        servo_fault,
        first_failsafe,
        tilt_max,
        speed_max,
        tracking_max,
        stuck_max,
        evidence_max,
        fl,
        hal,
    }
}

/// How long each phase of a manoeuvre lasts, s.
fn step_of(m: Manoeuvre) -> f64 {
    match m {
        Manoeuvre::StickReversals => 0.1,
        Manoeuvre::FullDeflection => 3.0,
        Manoeuvre::OffboardDash => 4.0,
        Manoeuvre::GotoReversals => 2.5,
        Manoeuvre::Gusts => 1e9,
    }
}

fn seeds() -> u64 {
    std::env::var("T3_JAM_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3)
}

#[test]
fn aggressive_ordinary_flying_raises_no_servo_failsafe() {
    let mut alarms = Vec::new();
    let n = seeds();
    for m in ALL {
        let (mut tilt, mut speed, mut tracking, mut stuck) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let mut evidence = 0.0f64;
        for seed in 1..=n {
            let f = fly(m, seed, 20.0, None);
            evidence = evidence.max(f.evidence_max);
            tracking = tracking.max(f.tracking_max);
            stuck = stuck.max(f.stuck_max);
            tilt = tilt.max(f.tilt_max);
            speed = speed.max(f.speed_max);
            if let Some(at) = f.servo_fault {
                alarms.push((m, seed, at));
            }
        }
        println!(
            "{m:?}: {n} seeds × 20 s, TGP tilt up to {tilt:.1}°, speed up to {speed:.1} m/s, joint tracking error up to {tracking:.1}°, TGP error while not turning up to {stuck:.1}° (instants), jam evidence held at most {evidence:.3} s of {} s, false alarms {}",
            t3_daemon::failsafe::JAM_TIME,
            alarms.iter().filter(|a| a.0 == m).count()
        );
    }
    assert!(alarms.is_empty(), "false servo failsafes: {alarms:?}");
}

/// Jams injected into each manoeuvre are caught within 3 s. Over 5 Hz stick reversals the
/// locked vehicle rocks with the sticks and the motors saturate: the saturation failsafe may
/// land it first (the joint then locked), else the jam is caught within 12 s.
#[test]
fn jams_are_caught_in_the_manoeuvres() {
    for m in ALL {
        for at in [1.0, 5.0] {
            let f = fly(m, 1, 16.0, Some((at, SimFault::ServoStuck)));
            let caught = f.servo_fault.map(|t| t - at);
            println!(
                "servo jam at {at} s into {m:?}: caught after {caught:?} s; first failsafe {:?}",
                f.first_failsafe
            );
            if m == Manoeuvre::StickReversals {
                let (t, fault) = f.first_failsafe.expect("no failsafe after the jam");
                assert!(
                    matches!(fault, Fault::Servo | Fault::MotorSaturation) && t - at < 12.0,
                    "{fault:?} at {t:.2} s"
                );
                continue;
            }
            let dt = caught.expect("the jam was not caught");
            assert!((0.0..3.0).contains(&dt), "{m:?}: caught after {dt:.2} s");
        }
    }
}

/// Ticks `fl` on `hal` for up to `secs` (no requests) or until `done`; whether `done` held.
fn tick_until(
    fl: &mut FlightLoop,
    hal: &mut SimHal,
    secs: f64,
    done: impl Fn(&FlightLoop) -> bool,
) -> bool {
    let n = (secs * 500.0) as usize;
    for _ in 0..n {
        let tick = hal.wait_tick().unwrap();
        fl.step_with(&tick, hal, |_, _| {}).unwrap();
        if done(fl) {
            return true;
        }
    }
    false
}

/// After a servo failsafe has landed the vehicle, it can be armed again once the joint is back
/// at its centre (before: "joint not at its centre (30.0°)" until the daemon was restarted —
/// the joint angle the failed servos left in the estimate was never read again). The servos'
/// feedback drops out in a dash (a loose cable), the vehicle lands in `follow`; the cable back,
/// disarmed, the joint reads centred and it arms.
#[test]
fn after_a_servo_failsafe_has_landed_it_the_vehicle_arms_again_once_the_joint_is_centred() {
    let Flown {
        mut fl,
        mut hal,
        servo_fault,
        ..
    } = fly(
        Manoeuvre::OffboardDash,
        2,
        3.0,
        Some((1.0, SimFault::ServoFeedbackLoss)),
    );
    assert!(servo_fault.is_some(), "the feedback loss was not caught");
    assert!(
        tick_until(&mut fl, &mut hal, 60.0, |fl| !fl.commander().armed()),
        "never landed and disarmed"
    );
    let stale = fl.core().estimate().joint.map(f64::to_degrees);
    // Without feedback: refused.
    tick_until(&mut fl, &mut hal, 1.0, |_| false);
    let refused = fl.request(Request::Arm { force: false });
    println!("landed, the joint last read {stale:?}°, no feedback: arming → {refused:?}");
    assert!(
        matches!(&refused, Outcome::Denied(why) if why.contains("servos not responding")),
        "{refused:?}"
    );
    // The feedback back: the joint reads centred, and it arms.
    hal.clear_faults();
    tick_until(&mut fl, &mut hal, 2.0, |_| false);
    let joint = fl.core().estimate().joint.map(f64::to_degrees);
    let again = fl.request(Request::Arm { force: false });
    println!("feedback back, joint at {joint:?}°: arming → {again:?}");
    assert_eq!(again, Outcome::Accepted);
    assert!(!fl.core().servo_failed());
}
