//! The serial backend's fallbacks against emulated devices: a GNSS receiver that talks NMEA only
//! (no answer to UBX) still gives fixes, and an SBUS receiver gives the sticks.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use t3_config::daemon::RcProtocol;
use t3_emu::rig::{Rig, RigConfig};
use t3_hal::Hal;
use t3_hal::geo::{GeoPoint, LocalFrame};
use t3_hal::serial::SerialHal;

const HOME: GeoPoint = GeoPoint {
    lat_deg: 47.397742,
    lon_deg: 8.545594,
    alt_m: 488.0,
};

/// The rig as `tweak` sets it up, and the serial backend open on it (the runtime must outlive it).
fn open(
    name: &str,
    seed: u64,
    tweak: impl FnOnce(&mut RigConfig),
) -> (Rig, tokio::runtime::Runtime, SerialHal, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("t3-{name}-{}", std::process::id()));
    let mut cfg = RigConfig::new(t3_config::Vehicle::default(), HOME, seed, dir.clone());
    tweak(&mut cfg);
    let rig = Rig::start(cfg).unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let hal = SerialHal::open(rig.settings(), rt.handle()).unwrap();
    (rig, rt, hal, dir)
}

#[test]
fn nmea_only_gnss_and_an_sbus_receiver() {
    let (rig, _rt, mut hal, dir) = open("fallbacks", 3, |c| {
        c.gnss_nmea = true;
        c.rc_sbus = true;
    });
    assert_eq!(
        rig.settings().rc.as_ref().unwrap().protocol,
        RcProtocol::Sbus
    );
    let (mut fixes, mut rc, mut gaps) = (Vec::new(), Vec::new(), 0);
    for _ in 0..1500 {
        // A loaded machine may starve the rig's thread for a moment: an IMU gap, not a failure.
        match hal.wait_tick() {
            Ok(tick) => {
                fixes.extend(tick.gnss);
                rc.extend(tick.rc);
            }
            Err(t3_hal::HalError::ImuTimeout { .. }) => gaps += 1,
            Err(e) => panic!("{e}"),
        }
    }
    assert!(gaps < 100, "{gaps} IMU gaps");
    assert!(fixes.len() >= 3, "{} fixes in 3 s at 5 Hz", fixes.len());
    let frame = LocalFrame::new(HOME);
    for f in &fixes {
        let ned = frame.to_ned(&f.position);
        assert!(
            ned[0].hypot(ned[1]) < 3.0 && (f.position.alt_m - HOME.alt_m).abs() < 3.0,
            "fix {:?} is {ned:?} from home",
            f.position
        );
    }
    assert!(rc.len() > 50, "SBUS frames: {}", rc.len());
    assert!(rc.iter().all(|r| r.channels == [992; 16] && !r.failsafe));
    let gnss = hal
        .device_info()
        .iter()
        .find(|d| d.name == "gnss")
        .unwrap()
        .health
        .snapshot();
    assert!(
        gnss.last_error.as_deref().unwrap_or("").contains("NMEA"),
        "{gnss:?}"
    );
    drop(hal);
    drop(rig);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn feetech_sts_servos_take_positions_and_report_them() {
    use t3_hal::types::ServoOutput;
    let (rig, _rt, mut hal, dir) = open("sts", 4, |c| {
        c.servos_feetech = true;
    });
    assert!(rig.settings().servos_position_only());
    let want = [0.10, -0.05];
    let mut last = None;
    for _ in 0..400 {
        hal.write_outputs(None, &ServoOutput::Angle(want)).unwrap();
        if let Ok(t) = hal.wait_tick()
            && let Some(f) = t.servo
        {
            last = Some(f);
        }
    }
    let sts = rig.devices.servos_sts.as_ref().unwrap();
    {
        let b = t3_emu::port::lock(sts.shared());
        assert!(b.device.torque.iter().all(|&t| t), "torque on");
        let steps = want.map(|a| (2048.0 + a / std::f64::consts::TAU * 4096.0).round() as i32);
        assert_eq!(b.device.goal, steps);
    }
    let f = last.expect("present positions read back");
    println!("goal {want:?}, present {:?}", f.shaft_angle);
    for (k, (got, asked)) in f.shaft_angle.iter().zip(want).enumerate() {
        assert!(
            (got - asked).abs() < 0.03,
            "servo {k} at {got} rad, asked {asked}"
        );
    }
    drop(hal);
    drop(rig);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn four_vescs_one_on_the_uart_three_over_can() {
    use t3_hal::types::ServoOutput;
    let (rig, _rt, mut hal, dir) = open("vesc", 5, |c| {
        c.motors_vesc = true;
    });
    let thrust = [0.25, 0.5, 0.0, 1.0];
    let mut battery = None;
    for _ in 0..300 {
        hal.write_outputs(Some(&thrust), &ServoOutput::Angle([0.0, 0.0]))
            .unwrap();
        if let Ok(t) = hal.wait_tick() {
            battery = t.battery.or(battery);
        }
    }
    let vesc = rig.devices.vesc.as_ref().unwrap();
    let erpm = t3_emu::port::lock(vesc.shared()).device.erpm;
    // ERPM = 40000 * sqrt(u): thrust goes with the square of the speed; 0 releases the motor.
    assert_eq!(erpm, [20_000, 28_284, 0, 40_000]);
    let b = battery.expect("telemetry gives the battery");
    let truth = rig.truth().unwrap().battery.voltage;
    println!(
        "battery {:.1} V (sim {truth:.2} V), {:.2} A",
        b.voltage, b.current
    );
    assert!((b.voltage - truth).abs() < 0.2, "{} vs {truth}", b.voltage);
    // Disarmed: every motor released (within half a second, however loaded the machine).
    let mut released = false;
    for _ in 0..250 {
        hal.write_outputs(None, &ServoOutput::Angle([0.0, 0.0]))
            .unwrap();
        let _ = hal.wait_tick();
        if t3_emu::port::lock(vesc.shared()).device.erpm == [0; 4] {
            released = true;
            break;
        }
    }
    assert!(
        released,
        "{:?}",
        t3_emu::port::lock(vesc.shared()).device.erpm
    );
    drop(hal);
    drop(rig);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The hardware failsafes fire when the flight core stops commanding, even while the drivers
/// live on: the Maestro's serial timeout sends the ESCs home and the servos' bus watchdog trips,
/// and both stay so (no driver poll keeps them alive) until commands resume.
#[test]
fn hardware_failsafes_fire_when_commands_stop_and_clear_when_they_resume() {
    use t3_hal::serial::maestro::error::SERIAL_TIMEOUT;
    use t3_hal::types::ServoOutput;
    let (rig, _rt, mut hal, dir) = open("quiet", 6, |_| {});
    let thrust = [0.5; 4];
    let command = |hal: &mut SerialHal, ticks: usize| {
        for _ in 0..ticks {
            hal.write_outputs(Some(&thrust), &ServoOutput::Angle([0.05, 0.0]))
                .unwrap();
            let _ = hal.wait_tick();
        }
    };
    let failsafe = |rig: &Rig| {
        let m = t3_emu::port::lock(rig.devices.motors.shared());
        let b = t3_emu::port::lock(rig.devices.servos.shared());
        (
            m.device.errors & SERIAL_TIMEOUT != 0 && m.device.targets[..4] == [4000; 4],
            b.device.servos.iter().all(|s| s.watchdog == 0xFF),
        )
    };
    command(&mut hal, 1000);
    assert_eq!(failsafe(&rig), (false, false), "flying: no failsafe");
    let spinning = t3_emu::port::lock(rig.devices.motors.shared())
        .device
        .targets[0];
    assert!(spinning > 4000, "motor 0 at {} quarter-µs", spinning);
    // Quiet for 1.5 s: the ticks go on (the HAL reads the IMUs), no output is written.
    for _ in 0..1500 {
        let _ = hal.wait_tick();
    }
    let (esc_home, servos_off) = failsafe(&rig);
    assert!(esc_home, "the Maestro's serial timeout sent the ESCs home");
    assert!(
        servos_off,
        "the servos' bus watchdog tripped and stayed tripped"
    );
    // Commands again: the watchdog is cleared and the outputs follow.
    command(&mut hal, 600);
    assert_eq!(failsafe(&rig), (false, false), "commanding again");
    {
        let b = t3_emu::port::lock(rig.devices.servos.shared());
        let goal = t3_hal::serial::dxl::angle_to_steps(0.05);
        assert!(b.device.servos.iter().all(|s| s.watchdog == 5));
        assert_eq!(b.device.servos[0].goal_position, goal);
    }
    drop(hal);
    drop(rig);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Switching the DYNAMIXEL servos to current mode (the torque command at arming) never drives
/// them at the Current Limit the mode change leaves in Goal Current: the driver writes Goal
/// Current 0 before it enables the torque (before: full current, about 3.2 A, for 0.4–2.5 ms at
/// every arming — a twitch of up to 4.1 N·m).
#[test]
fn the_switch_to_current_mode_never_drives_the_current_limit() {
    use t3_hal::types::ServoOutput;
    let (rig, _rt, mut hal, dir) = open("dxl-current", 7, |_| {});
    for output in [
        ServoOutput::Angle([0.0, 0.0]),
        ServoOutput::Torque([0.01, -0.01]),
        ServoOutput::Angle([0.02, 0.0]),
        ServoOutput::Torque([0.0, 0.0]),
    ] {
        for _ in 0..300 {
            hal.write_outputs(Some(&[0.0; 4]), &output).unwrap();
            let _ = hal.wait_tick();
        }
    }
    let (peak, modes) = {
        let b = t3_emu::port::lock(rig.devices.servos.shared());
        (
            b.device
                .servos
                .iter()
                .map(|s| s.peak_torqued_current)
                .max()
                .unwrap(),
            b.device.servos.map(|s| s.mode),
        )
    };
    println!(
        "largest goal current with torque on: {peak} units of {} (the limit)",
        t3_emu::devices::DXL_CURRENT_LIMIT
    );
    assert_eq!(modes, [t3_hal::serial::dxl::mode::CURRENT; 2]);
    assert!(peak < 50, "drove {peak} units");
    drop(hal);
    drop(rig);
    let _ = std::fs::remove_dir_all(&dir);
}
