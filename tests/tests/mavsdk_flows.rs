//! The standard client flows of MAVSDK-Python 4.1 (and pymavlink where MAVSDK has no call), one
//! test each, against a fresh `t3d` on its simulator (`python/mavsdk_flows.py`,
//! `python/pymavlink_flows.py`): what each example says happens, happens.

mod support;

use t3_daemon::link::LinkKind;

async fn flow(script: &str, name: &str, seed: u64) -> String {
    flow_at(script, name, seed, 4.0).await
}

/// [`flow`] with the simulator at `speed` times real time. With `T3_FLOW_LOG_DIR` set, the
/// daemon writes its flight log into that folder (to look into a failing flow).
async fn flow_at(script: &str, name: &str, seed: u64, speed: f64) -> String {
    let name = name.to_owned();
    let log = std::env::var_os("T3_FLOW_LOG_DIR").map(std::path::PathBuf::from);
    let (out, _) = support::fly_client_full(
        script,
        speed,
        seed,
        LinkKind::Onboard,
        |cfg| cfg.log = log.map(t3_daemon::flight_log::LogConfig::with_defaults),
        move |peer, d| vec![name, peer.to_string(), speed.to_string(), d.to_string()],
    )
    .await;
    assert!(out.contains("done"), "{out}");
    out
}

/// MAVSDK's goto example: `goto_location` a moment after `takeoff`, the vehicle still on the
/// ground (MAVSDK switches to Hold first, which PX4 takes): it takes off and flies there.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn goto_location_right_after_takeoff_flies_there() {
    let out = flow("mavsdk_flows.py", "goto", 11).await;
    assert!(out.contains("goto: arrived"), "{out}");
}

/// Armed on the ground and left alone: disarmed after COM_DISARM_PRFLT, with a STATUSTEXT.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn armed_and_left_on_the_ground_it_disarms() {
    flow("mavsdk_flows.py", "preflight", 12).await;
}

/// Telemetry.battery: a remaining percentage that falls and the charge drawn.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn telemetry_battery_reports_remaining_and_drawn() {
    flow("mavsdk_flows.py", "battery", 13).await;
}

/// Telemetry.landed_state goes through taking off and landing.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn landed_state_reports_taking_off_and_landing() {
    flow("mavsdk_flows.py", "landed_state", 14).await;
}

/// MAVProxy's `takeoff 5` (5 m AMSL, below home): raised to MIS_TAKEOFF_ALT, not refused.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_takeoff_below_home_climbs_to_mis_takeoff_alt() {
    flow("pymavlink_flows.py", "takeoff_low", 15).await;
}

/// BATTERY_STATUS and SYS_STATUS carry the battery as PX4 fills them, without stray bits.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn battery_messages_are_filled_as_px4_does() {
    flow("pymavlink_flows.py", "battery_msgs", 16).await;
}

/// MAVSDK's documented offboard sequence — arm, set a setpoint, start — fifty times in a row:
/// `start()` never fails with NO_SETPOINT_SET (no heartbeat without Offboard lands between the
/// setpoint and the start).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn offboard_start_after_arming_succeeds_fifty_times_in_fifty() {
    // At real time, as the example runs: the flight thread's snapshots (and so the moment a
    // heartbeat sent "on the change" would go out) are as far apart as on the vehicle.
    let out = flow_at("mavsdk_flows.py", "offboard_start", 17, 1.0).await;
    assert!(out.contains("succeeded 50 of 50"), "{out}");
}

/// Gimbal.gimbal_list: the fuselage, named (GIMBAL_DEVICE_INFORMATION's vendor and model).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_gimbal_list_names_the_fuselage() {
    flow("mavsdk_flows.py", "gimbal_info", 18).await;
}

/// A companion computer's process (1/191) and a camera (1/100) of our own system: what they
/// send reaches the ground station; nothing comes back to its sender.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn other_components_of_our_system_are_routed_to_the_ground_station() {
    flow("pymavlink_flows.py", "companion", 19).await;
}

/// MAVSDK's geofence flow: an inclusion polygon uploaded, downloaded, and the vehicle armable
/// inside it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_geofence_polygon_is_taken_and_the_vehicle_arms_inside_it() {
    flow("mavsdk_flows.py", "geofence", 20).await;
}

/// MAVSDK's offboard attitude example (roll ±30° at 60 % thrust from the ground) flies and ends
/// in the air; a descent under hover thrust onto the ground ends landed and armed — never the
/// attitude-failure termination.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn offboard_attitude_flies_and_a_hard_touchdown_ends_landed() {
    let out = flow("mavsdk_flows.py", "offboard_attitude", 21).await;
    assert!(out.contains("landed, armed True"), "{out}");
}

/// MAVSDK's offboard velocity NED example: climbs, flies each leg at the velocity asked for and
/// turns to each heading; no failsafe fires (it once ended in a false jammed-joint alarm).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn offboard_velocity_ned_flies_each_leg_and_heading() {
    flow("mavsdk_flows.py", "offboard_velocity_ned", 22).await;
}

/// MAVSDK's offboard velocity body example: climbing turns at ±60°/s, a 5 m/s circle forward
/// and one sideways at 30°/s, each at the rates asked for.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn offboard_velocity_body_turns_and_circles_at_the_rates_asked() {
    flow("mavsdk_flows.py", "offboard_velocity_body", 23).await;
}

/// MAVSDK's offboard position NED example, its yaw turns included (East, then South).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn offboard_position_ned_reaches_each_point_and_heading() {
    flow("mavsdk_flows.py", "offboard_position_ned", 24).await;
}

/// The CSV trajectory example's setpoints (position, velocity and acceleration together): a
/// lap of a circle followed within a fraction of a metre.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn offboard_trajectory_setpoints_are_followed() {
    flow("mavsdk_flows.py", "offboard_trajectory", 25).await;
}

/// MAVSDK's manual control example in Position mode: the vehicle flies as the sticks say and
/// holds when they are centred; no failsafe fires.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn manual_control_in_position_mode_flies_the_sticks() {
    flow("mavsdk_flows.py", "manual_position", 26).await;
}

/// MAVSDK's do_orbit example: the vehicle flies to the example's circle and round it at the
/// radius, speed, height and heading asked for, the fuselage level, then returns.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn do_orbit_flies_the_circle_asked_for() {
    flow("mavsdk_flows.py", "do_orbit", 27).await;
}

/// QGroundControl's orbit (COMMAND_INT DO_ORBIT): reported by ORBIT_EXECUTION_STATUS in PX4's
/// encoding, in PX4's Orbit mode; absurd orbits refused without changing the one flown.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_orbit_is_reported_and_absurd_ones_refused() {
    flow("pymavlink_flows.py", "orbit", 28).await;
}

/// MAVSDK's failure-injection example: refused while SYS_FAILURE_EN is 0, an unsupported unit
/// UNSUPPORTED; the GPS failure is injected into the simulator, the operator told, and the
/// GNSS-loss failsafe brings the vehicle down safely.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn failure_injection_breaks_the_gps_and_the_failsafe_acts() {
    flow("mavsdk_flows.py", "failure_injection", 29).await;
}

/// MAVSDK's Gimbal.set_roi_location: the vehicle faces the point and the fuselage looks at it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_gimbal_region_of_interest_points_the_vehicle_and_the_fuselage() {
    flow("mavsdk_flows.py", "gimbal_roi", 30).await;
}

/// DO_SET_ROI_LOCATION then DO_SET_ROI_NONE: the fuselage looks at the point, then level again.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_region_of_interest_is_released_by_roi_none() {
    flow("pymavlink_flows.py", "roi", 31).await;
}

/// MAVSDK's Shell: the console's commands answer, a parameter set through it is the vehicle's,
/// nothing outside the console runs.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_console_answers_its_commands_over_serial_control() {
    flow("mavsdk_flows.py", "shell", 32).await;
}

/// MAVSDK's calibration example: gyro and level horizon complete and write their parameters, the
/// six-side accelerometer step fails as PX4's does untouched, none runs armed.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn gyro_and_level_calibration_complete_and_the_vehicle_flies() {
    flow("mavsdk_flows.py", "calibration", 33).await;
}

/// MAVSDK's Follow Me example: the FLW_TGT_* configuration is taken, the mode starts, and a
/// walking target is followed behind, at the height, faced and looked at by the fuselage; lost
/// target: the vehicle holds.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn follow_me_keeps_behind_a_walking_target() {
    flow("mavsdk_flows.py", "follow_me", 34).await;
}

/// MAVSDK's Ftp plugin against the MAVLink FTP server: every call it has, a flight log fetched
/// over FTP, the refusals (outside the served tree, armed). With a state and a log directory.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mavlink_ftp_serves_metadata_logs_and_files() {
    let dir = std::env::temp_dir().join(format!("t3-ftp-flow-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (state, log) = (dir.clone(), dir.join("log"));
    let (out, _) = support::fly_client_full(
        "mavsdk_flows.py",
        4.0,
        35,
        LinkKind::Onboard,
        |cfg| {
            cfg.state_dir = Some(state);
            cfg.log = Some(t3_daemon::flight_log::LogConfig::with_defaults(log));
        },
        |peer, d| vec!["ftp".into(), peer.to_string(), "4".into(), d.to_string()],
    )
    .await;
    let _ = std::fs::remove_dir_all(&dir);
    assert!(out.contains("done"), "{out}");
}
