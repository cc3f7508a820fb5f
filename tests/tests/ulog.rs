//! The ULog writer's files read by pyulog (PyPI, pinned) and its `ulog_info`: the topics with
//! PX4's names and ours, the parameters (and a change), the info strings, the logged messages.

mod support;

use t3_daemon::ulog::{FieldType, Format, Level, Writer};

#[test]
fn pyulog_reads_what_the_writer_writes() {
    let mut w = Writer::new(1_000_000);
    w.info("sys_name", "t3d");
    w.info("ver_hw", "T3-multirotor (simulated)");
    w.format(Format {
        name: "vehicle_attitude",
        fields: vec![(FieldType::F32, 4, "q")],
    });
    w.format(Format {
        name: "vehicle_local_position",
        fields: vec![
            (FieldType::F32, 1, "x"),
            (FieldType::F32, 1, "y"),
            (FieldType::F32, 1, "z"),
            (FieldType::F32, 1, "vx"),
            (FieldType::F32, 1, "vy"),
            (FieldType::F32, 1, "vz"),
        ],
    });
    w.format(Format {
        name: "actuator_motors",
        fields: vec![(FieldType::F32, 4, "control")],
    });
    w.format(Format {
        name: "t3_fuselage_attitude",
        fields: vec![(FieldType::F32, 4, "q"), (FieldType::U8, 1, "mode")],
    });
    w.param_f32("MPC_XY_P", 1.5);
    w.param_i32("GF_ACTION", 2);
    for k in 0..200u64 {
        let t = 1_000_000 + k * 2_000;
        let a = k as f64 * 0.01;
        w.data("vehicle_attitude", t, &[a.cos(), 0.0, 0.0, a.sin()]);
        if k % 2 == 0 {
            w.data("vehicle_local_position", t, &[a, -a, -2.0, 1.0, -1.0, 0.0]);
            w.data("actuator_motors", t, &[0.5; 4]);
            w.data("t3_fuselage_attitude", t, &[1.0, 0.0, 0.0, 0.0, 1.0]);
        }
        if k == 100 {
            w.log(Level::Warning, t, "Geofence breached: holding");
            w.param_f32("MPC_XY_P", 2.0);
        }
    }
    w.log(Level::Info, 1_400_000, "landed");
    let dir = std::env::temp_dir().join(format!("t3-ulog-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("log.ulg");
    std::fs::write(&path, w.take()).unwrap();

    let py = support::venv_python();
    let out = std::process::Command::new(&py)
        .arg(support::root().join("python/ulog_check.py"))
        .arg(&path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{text}");
    let j: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    let topics: Vec<&str> = j["topics"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    assert_eq!(
        topics,
        [
            "actuator_motors",
            "t3_fuselage_attitude",
            "vehicle_attitude",
            "vehicle_local_position"
        ]
    );
    assert_eq!(j["samples"]["vehicle_attitude"], 200);
    assert_eq!(j["samples"]["actuator_motors"], 100);
    assert_eq!(j["params"]["MPC_XY_P"], 1.5);
    assert_eq!(j["params"]["GF_ACTION"], 2.0);
    assert_eq!(j["changed"][0][1], "MPC_XY_P");
    assert_eq!(j["changed"][0][2], 2.0);
    assert_eq!(j["info"]["sys_name"], "t3d");
    assert_eq!(j["messages"][0][1], "Geofence breached: holding");
    assert_eq!(j["first_q"][0], 1.0);
    assert_eq!(j["last_t"], 1_000_000 + 199 * 2_000);
    assert_eq!(j["dropouts"], 0);

    // pyulog's own checker: no error.
    let info = std::process::Command::new(py.with_file_name("ulog_info"))
        .arg(&path)
        .output()
        .unwrap();
    let report =
        String::from_utf8_lossy(&info.stdout).into_owned() + &String::from_utf8_lossy(&info.stderr);
    assert!(info.status.success(), "{report}");
    assert!(!report.to_lowercase().contains("error"), "{report}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_flown_mission_logs_every_topic_and_pyulog_reads_it() {
    let dir = std::env::temp_dir().join(format!("t3-ulog-flight-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let plan =
        t3_mission::Plan::load(support::root().join("../examples/missions/square.plan")).unwrap();
    let r = t3_daemon::mission_run::run(
        &plan,
        &t3_daemon::mission_run::RunOptions {
            log_dir: Some(dir.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(r.passed, "{:?}", r.reasons);
    let logs: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "ulg"))
        .collect();
    assert_eq!(logs.len(), 1, "one log: {logs:?}");
    let name = logs[0].file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        name.starts_with("1970-01-01_00-00"),
        "named by the vehicle's UTC: {name}"
    );
    let py = support::venv_python();
    let out = std::process::Command::new(&py)
        .arg(support::root().join("python/ulog_check.py"))
        .arg(&logs[0])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    for topic in [
        "vehicle_attitude",
        "t3_tgp_attitude",
        "vehicle_angular_velocity",
        "vehicle_local_position",
        "t3_joint",
        "t3_attitude_setpoint",
        "t3_torque_setpoint",
        "vehicle_rates_setpoint",
        "t3_allocation",
        "t3_joint_force",
        "actuator_motors",
        "t3_servo",
        "sensor_combined",
        "t3_sensor_fp",
        "vehicle_gps_position",
        "vehicle_air_data",
        "vehicle_magnetometer",
        "vehicle_status",
        "t3_failsafe",
        "battery_status",
        "t3_fuselage_mode",
        "vehicle_local_position_setpoint",
        "t3_servo_feedback",
        "t3_truth",
    ] {
        assert!(
            j["topics"].as_array().unwrap().iter().any(|t| t == topic),
            "{topic} missing from {}",
            j["topics"]
        );
    }
    // Logged from the first tick (a mission run's log can be replayed): the replay rows at
    // 500 Hz, every other topic at its interval (PX4's default logging profile).
    let span = r.sim_time_s;
    let rate = |topic: &str| j["samples"][topic].as_u64().unwrap_or(0) as f64 / span;
    for (topic, ms) in t3_daemon::flight_log::INTERVALS_MS {
        let got = rate(topic);
        let tick = 500.0;
        // Written at most every `ms` (on a tick: every ceil(ms / 2 ms) ticks).
        let want = if *ms == 0 {
            tick
        } else {
            tick / (*ms as f64 / 2.0).ceil()
        };
        // The sensors' own rates bound some (GNSS 10 Hz, the barometer 50 Hz).
        assert!(
            got <= want * 1.02 + 0.1,
            "{topic}: {got:.1} Hz, at most {want:.1}"
        );
        if matches!(
            *topic,
            "vehicle_attitude"
                | "t3_core_input"
                | "t3_core_output"
                | "t3_truth"
                | "actuator_motors"
        ) {
            assert!(got >= want * 0.98, "{topic}: {got:.1} Hz, want {want:.1}");
        }
    }
    let bytes = std::fs::metadata(&logs[0]).unwrap().len() as f64;
    let per_minute = bytes / 1e6 / span * 60.0;
    println!(
        "{:.1} MB over {span:.1} s simulated: {per_minute:.1} MB a minute; {}",
        bytes / 1e6,
        j["samples"]
    );
    // README gives the figure (21 MB): the replay rows make four fifths of it.
    assert!(per_minute < 24.0, "{per_minute:.1} MB a minute");
    assert_eq!(j["params"]["MPC_XY_P"], 1.5, "the parameters at start");
    assert_eq!(j["dropouts"], 0);
    let info = std::process::Command::new(py.with_file_name("ulog_info"))
        .arg(&logs[0])
        .output()
        .unwrap();
    let report =
        String::from_utf8_lossy(&info.stdout).into_owned() + &String::from_utf8_lossy(&info.stderr);
    assert!(
        info.status.success() && !report.to_lowercase().contains("error"),
        "{report}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
