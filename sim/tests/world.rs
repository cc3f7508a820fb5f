//! The full world: ground contact, friction on a slope, motors, servos, hard stops, sensors,
//! determinism.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use t3_sim::environment::{GroundPlane, WindParams};
use t3_sim::linkage::Pair;
use t3_sim::math::Vec3;
use t3_sim::servo::ServoCommand;
use t3_sim::world::{Input, Start, World, WorldParams};

fn vehicle() -> t3_config::Vehicle {
    t3_config::Vehicle::default()
}

fn run(world: &mut World, seconds: f64, input: Input) {
    let n = (seconds / world.params().dt).round() as usize;
    for _ in 0..n {
        world.step(&input).expect("world steps");
    }
}

#[test]
fn standing_on_level_ground_carries_the_weight_and_stays_put() {
    let v = vehicle();
    let mut w = World::new(&v, WorldParams::default()).unwrap();
    let p0 = w.truth().fp.position_ned;
    run(&mut w, 3.0, Input::default());
    let t = w.truth();
    let (load, touching) = t.ground_load;
    assert_eq!(touching, 4, "the four feet touch");
    let weight = v.total_mass() * v.gravity;
    assert!(
        (load - weight).abs() < 1e-3 * weight,
        "ground load {load} vs weight {weight}"
    );
    assert!(
        (t.fp.position_ned - p0).norm() < 1e-3,
        "moved {:?}",
        t.fp.position_ned - p0
    );
    assert!(t.fp.velocity_ned.norm() < 1e-4);
}

fn slope(deg: f64) -> WorldParams {
    WorldParams {
        ground: Some(GroundPlane {
            z: 0.0,
            slope: deg.to_radians(),
            downhill: 30f64.to_radians(),
        }),
        start: Start::OnGround {
            north: 0.0,
            east: 0.0,
            yaw: 0.0,
            tgp_level: true,
        },
        ..WorldParams::default()
    }
}

#[test]
fn static_friction_holds_the_vehicle_on_a_15_degree_slope() {
    let v = vehicle();
    let mut w = World::new(&v, slope(15.0)).unwrap();
    // The servos hold the TGP level (the slope take-off stance of Fig. 11).
    let x0 = Pair::new(w.truth().joint.angles.roll, w.truth().joint.angles.pitch);
    let hold = Input {
        thrust: [0.0; 4],
        servo: ServoCommand::ShaftAngle(w.linkage().inverse(&x0).unwrap()),
    };
    run(&mut w, 1.0, hold);
    let p1 = w.truth().fp.position_ned;
    run(&mut w, 3.0, hold);
    let t = w.truth();
    let creep = (t.fp.position_ned - p1).norm();
    println!(
        "creep on 15°: {creep:e} m in 3 s; TGP roll/pitch {:?}°",
        [t.tgp.euler[0].to_degrees(), t.tgp.euler[1].to_degrees()]
    );
    assert!(creep < 1e-4, "slid {creep} m");
    assert!(
        t.tgp.euler[0].abs() < 2f64.to_radians() && t.tgp.euler[1].abs() < 2f64.to_radians(),
        "TGP level"
    );
    let fp_tilt = (t.fp.rotation * Vec3::z()).angle(&Vec3::z());
    assert!(
        (fp_tilt - 15f64.to_radians()).abs() < 1f64.to_radians(),
        "FP lies on the slope: {}",
        fp_tilt.to_degrees()
    );
}

#[test]
fn a_slope_steeper_than_the_friction_angle_slides() {
    let v = vehicle();
    assert!(v.landing_gear.friction < 45f64.to_radians().tan());
    let mut w = World::new(&v, slope(45.0)).unwrap();
    let p0 = w.truth().fp.position_ned;
    run(&mut w, 0.5, Input::default());
    let moved = (w.truth().fp.position_ned - p0).norm();
    assert!(moved > 0.1, "slid only {moved} m");
}

#[test]
fn motors_follow_a_first_order_lag_and_the_battery_sags() {
    let v = vehicle();
    let mut w = World::new(&v, WorldParams::free_flight(Vec3::new(0.0, 0.0, -50.0))).unwrap();
    let cmd = Input {
        thrust: [6.0; 4],
        servo: ServoCommand::Off,
    };
    let v_rest = w.truth().battery.voltage;
    run(&mut w, v.rotors.time_constant, cmd);
    let f = w.truth().motor_thrust[0];
    let want = 6.0 * (1.0 - (-1f64).exp());
    assert!(
        (f - want).abs() < 1e-9,
        "thrust after one time constant {f} vs {want}"
    );
    run(
        &mut w,
        1.0,
        Input {
            thrust: [100.0; 4],
            servo: ServoCommand::Off,
        },
    );
    assert!(
        (w.truth().motor_thrust[0] - v.rotors.max_thrust).abs() < 1e-6,
        "clamped to max"
    );
    let b = w.truth().battery;
    assert!(b.current > 10.0 && b.voltage < v_rest - 0.3, "{b:?}");
    let nan = Input {
        thrust: [f64::NAN; 4],
        servo: ServoCommand::Off,
    };
    w.step(&nan)
        .expect("a NaN command is treated as minimum thrust, not a crash");
}

#[test]
fn position_servos_hold_the_commanded_joint_angle_in_hover() {
    let v = vehicle();
    let mut w = World::new(
        &v,
        WorldParams {
            drag: false,
            ..WorldParams::free_flight(Vec3::new(0.0, 0.0, -50.0))
        },
    )
    .unwrap();
    let goal = Pair::new(-5f64.to_radians(), 10f64.to_radians());
    let beta = w.linkage().inverse(&goal).unwrap();
    let h = v.hover_thrust_per_rotor();
    run(
        &mut w,
        0.4,
        Input {
            thrust: [h; 4],
            servo: ServoCommand::ShaftAngle(beta),
        },
    );
    let j = w.truth().joint.angles;
    println!(
        "joint after 0.4 s: roll {:.3}°, pitch {:.3}°",
        j.roll.to_degrees(),
        j.pitch.to_degrees()
    );
    // The servo's proportional loop leaves a small droop under the joint's load.
    assert!((j.roll - goal[0]).abs() < 0.5f64.to_radians());
    assert!((j.pitch - goal[1]).abs() < 0.5f64.to_radians());
    let fb = w.sensors();
    let _ = fb;
}

#[test]
fn hard_stops_end_the_joint_travel() {
    let v = vehicle();
    let mut w = World::new(
        &v,
        WorldParams {
            drag: false,
            ..WorldParams::free_flight(Vec3::new(0.0, 0.0, -50.0))
        },
    )
    .unwrap();
    let push = Input {
        thrust: [0.0; 4],
        servo: ServoCommand::JointTorque(Pair::new(0.0, -0.5)),
    };
    let mut worst = 0.0f64;
    for _ in 0..1500 {
        w.step(&push).unwrap();
        worst = worst.max(w.truth().joint.angles.pitch.abs());
    }
    let travel = v.joint.pitch_travel_deg.to_radians();
    let stop = w.truth().joint.stop_torque_on_fp[1];
    println!(
        "0.5 N·m against the stop: worst pitch {:.2}°, stop torque {stop:.3} N·m",
        worst.to_degrees()
    );
    assert!(worst > travel, "reached the stop");
    assert!(
        worst < travel + 2.5f64.to_radians(),
        "held within 2.5° past the travel: {}",
        worst.to_degrees()
    );
    assert!(
        (stop - 0.5).abs() < 0.05,
        "the stop carries the torque: {stop}"
    );
}

#[test]
fn imus_measure_gravity_at_rest_and_gps_arrives_after_its_latency() {
    let v = vehicle();
    let mut w = World::new(
        &v,
        WorldParams {
            seed: 5,
            ..WorldParams::default()
        },
    )
    .unwrap();
    let (mut acc, mut n) = (Vec3::zeros(), 0);
    let mut gps = Vec::new();
    for _ in 0..3000 {
        let out = *w.step(&Input::default()).unwrap();
        if let Some(s) = out.imu_fp.filter(|_| w.time() > 1.0) {
            acc += s.accel_frd;
            n += 1;
        }
        if let Some(g) = out.gps {
            gps.push((w.time(), g));
        }
    }
    let mean = acc / n as f64;
    assert_eq!(n, 2000, "1 kHz IMU");
    // Level on the ground: f = (0, 0, −g) plus the turn-on bias (σ 0.05 m/s²).
    assert!(
        (mean - Vec3::new(0.0, 0.0, -v.gravity)).amax() < 0.2,
        "{mean:?}"
    );
    // 3 s of fixes at the configured rate, the first delivered after the latency.
    let want = ((3.0 - v.sensors.gps.latency) * v.sensors.gps.rate_hz).floor() as usize;
    assert!(
        (want..=want + 1).contains(&gps.len()),
        "{} Hz GPS: {}",
        v.sensors.gps.rate_hz,
        gps.len()
    );
    for (delivered, g) in &gps {
        assert!(
            (delivered - g.t - v.sensors.gps.latency).abs() < 1.5e-3,
            "latency"
        );
    }
}

/// The bits of a run: state, IMU, GPS, baro, mag and servo samples. The servo command changes every
/// other step, as a 500 Hz controller's does under 1 kHz physics. `fresh_k1` makes every step
/// evaluate its first RK4 stage itself (touching the wind drops the one kept from the truth).
fn record_with(seed: u64, fresh_k1: bool) -> Vec<u64> {
    let v = vehicle();
    let params = WorldParams {
        seed,
        wind: WindParams::from_direction(3.0, 0.5, 1.0),
        ..slope(8.0)
    };
    let mut w = World::new(&v, params).unwrap();
    let h = v.hover_thrust_per_rotor();
    let mut bits = Vec::new();
    for k in 0..2000 {
        let f = if k < 500 { 0.0 } else { 1.05 * h };
        let wiggle = 0.01 * ((k / 2) % 3) as f64;
        if fresh_k1 {
            w.wind_mut();
        }
        let out = *w
            .step(&Input {
                thrust: [f; 4],
                servo: ServoCommand::ShaftAngle(Pair::new(0.05 + wiggle, -0.05)),
            })
            .unwrap();
        bits.extend(w.state().q.iter().map(|x| x.to_bits()));
        for s in [out.imu_tgp, out.imu_fp].into_iter().flatten() {
            bits.extend(
                s.accel_frd
                    .iter()
                    .chain(s.gyro_frd.iter())
                    .map(|x| x.to_bits()),
            );
        }
        if let Some(g) = out.gps {
            bits.extend(g.position_ned.iter().map(|x| x.to_bits()));
        }
        if let Some(b) = out.baro {
            bits.push(b.altitude_m.to_bits());
        }
        if let Some(m) = out.mag {
            bits.extend(m.field_frd.iter().map(|x| x.to_bits()));
        }
        if let Some(s) = out.servo {
            bits.extend(s.shaft_angle.iter().map(|x| x.to_bits()));
        }
    }
    bits
}

fn record(seed: u64) -> Vec<u64> {
    record_with(seed, false)
}

#[test]
fn reusing_the_truth_evaluation_as_the_next_first_stage_changes_no_bit() {
    assert!(record(11) == record_with(11, true));
}

#[test]
fn the_same_seed_gives_bit_identical_runs() {
    let a = record(11);
    let b = record(11);
    assert_eq!(a.len(), b.len());
    assert!(a == b, "runs with the same seed differ");
    let c = record(12);
    assert!(a != c, "a different seed changes the noise");
}

#[test]
fn bad_world_parameters_are_errors() {
    let v = vehicle();
    assert!(
        World::new(
            &v,
            WorldParams {
                dt: 0.0,
                ..WorldParams::default()
            }
        )
        .is_err()
    );
    assert!(
        World::new(
            &v,
            WorldParams {
                dt: f64::NAN,
                ..WorldParams::default()
            }
        )
        .is_err()
    );
    assert!(
        World::new(
            &v,
            WorldParams {
                ground: None,
                ..WorldParams::default()
            }
        )
        .is_err(),
        "OnGround without ground"
    );
}

/// Standard deviation of a sample.
fn std(xs: &[f64]) -> f64 {
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}

#[test]
fn sensor_noise_matches_the_configured_densities() {
    let mut v = vehicle();
    // Switch off the slow terms so the white noise alone is measured.
    for imu in [&mut v.sensors.imu_tgp, &mut v.sensors.imu_fp] {
        imu.gyro_bias_walk = 0.0;
        imu.accel_bias_walk = 0.0;
    }
    v.sensors.baro.bias_walk = 0.0;
    let mut w = World::new(
        &v,
        WorldParams {
            seed: 9,
            ..WorldParams::default()
        },
    )
    .unwrap();
    run(&mut w, 0.5, Input::default()); // settle on the gear
    let (mut gx, mut az, mut baro, mut magx, mut gpsn) = (vec![], vec![], vec![], vec![], vec![]);
    for _ in 0..20_000 {
        let out = *w.step(&Input::default()).unwrap();
        if let Some(s) = out.imu_tgp {
            gx.push(s.gyro_frd[0]);
            az.push(s.accel_frd[2]);
        }
        if let Some(b) = out.baro {
            baro.push(b.altitude_m);
        }
        if let Some(m) = out.mag {
            magx.push(m.field_frd[0]);
        }
        if let Some(g) = out.gps {
            gpsn.push(g.position_ned[0]);
        }
    }
    let imu = &v.sensors.imu_tgp;
    let rate = imu.rate_hz;
    let checks = [
        ("gyro", std(&gx), imu.gyro_noise_density * rate.sqrt()),
        ("accel", std(&az), imu.accel_noise_density * rate.sqrt()),
        ("baro", std(&baro), v.sensors.baro.noise),
        ("mag", std(&magx), v.sensors.mag.noise),
        ("gps north", std(&gpsn), v.sensors.gps.horizontal_noise),
    ];
    for (name, got, want) in checks {
        println!("{name}: σ {got:.5} (configured {want:.5})");
        assert!((got / want - 1.0).abs() < 0.2, "{name}: σ {got} vs {want}");
    }
}

#[test]
fn drag_pushes_the_vehicle_with_the_wind() {
    let v = vehicle();
    let wind = WindParams::from_direction(4.0, 0.0, 0.0); // from the north: the air moves south
    let mut w = World::new(
        &v,
        WorldParams {
            wind,
            ..WorldParams::free_flight(Vec3::new(0.0, 0.0, -100.0))
        },
    )
    .unwrap();
    let h = v.hover_thrust_per_rotor();
    // Let the motors spin up to hover first, so the thrust balances gravity exactly.
    let input = Input {
        thrust: [h; 4],
        servo: ServoCommand::ShaftAngle(Pair::zeros()),
    };
    w.step(&input).unwrap();
    let tr = w.truth();
    // Newton for the whole vehicle: Σ m·a = gravity + thrust + drag; the joint forces cancel.
    let total = tr.tgp.acceleration_ned * v.tgp.mass + tr.fp.acceleration_ned * v.fp.mass;
    let thrust: f64 = tr.motor_thrust.iter().sum();
    let rel = |b: &t3_sim::truth::BodyTruth| b.velocity_ned - wind.steady_ned;
    let drag = -(rel(&tr.tgp) * v.aero.drag_tgp + rel(&tr.fp) * v.aero.drag_fp);
    let thrust_ned = tr.tgp.rotation * Vec3::new(0.0, 0.0, -thrust);
    let want = Vec3::new(0.0, 0.0, v.total_mass() * v.gravity) + thrust_ned + drag;
    assert!((total - want).norm() < 1e-9, "Σ m·a {total:?} vs {want:?}");
    assert!(drag[0] < -2.3, "the drag pushes south: {drag:?}");
}

#[test]
fn a_vehicle_on_its_side_rests_on_a_rotor_tip() {
    let v = vehicle();
    // Start rolled 60° just above the ground: the gear and a rotor tip take the weight.
    let params = WorldParams {
        start: Start::Pose {
            fp_position: Vec3::new(0.0, 0.0, -0.25),
            fp_euler: Vec3::new(60f64.to_radians(), 0.0, 0.0),
            joint: Pair::zeros(),
        },
        ..WorldParams::default()
    };
    let mut w = World::new(&v, params).unwrap();
    let mut tip_contact = false;
    for _ in 0..3000 {
        w.step(&Input {
            thrust: [0.0; 4],
            servo: ServoCommand::ShaftAngle(Pair::zeros()),
        })
        .unwrap();
        let tr = w.truth();
        // the right rotor tips sit at TGP y = +0.226 m; rolled right they touch first
        let tip = (v.rotors.arm + v.rotors.prop_radius) / 2f64.sqrt();
        for (x, y) in [(tip, tip), (-tip, tip)] {
            let p = tr.tgp.position_ned + tr.tgp.rotation * Vec3::new(x, y, 0.0);
            tip_contact |= p[2] > -1e-3;
        }
    }
    let tr = w.truth();
    assert!(tip_contact, "a rotor tip reached the ground");
    assert!(
        tr.fp.velocity_ned.norm() < 0.05,
        "came to rest: {:?}",
        tr.fp.velocity_ned
    );
    assert!(
        tr.ground_load.0 > 0.9 * v.total_mass() * v.gravity,
        "the ground carries it: {:?}",
        tr.ground_load
    );
}
