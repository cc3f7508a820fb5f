//! Loading vehicle files: overlay, and the errors a user sees.

use t3_config::{ConfigError, ServoMode, Vehicle};

fn err(text: &str) -> ConfigError {
    Vehicle::from_toml_str(text, "user.toml").expect_err("must be refused")
}

#[test]
fn default_is_the_documented_vehicle() {
    let v = Vehicle::default();
    assert_eq!(v.gravity, 9.81);
    assert_eq!(v.tgp.mass, 1.0);
    assert_eq!(v.tgp.inertia, [0.0123, 0.0123, 0.0224]);
    assert_eq!(v.tgp.joint_offset, 0.06);
    assert_eq!(v.fp.mass, 1.2);
    assert_eq!(v.fp.inertia, [0.015, 0.018, 0.010]);
    assert_eq!(v.fp.joint_offset, 0.09);
    assert_eq!(v.rotors.arm, 0.225);
    assert_eq!(v.rotors.yaw_moment_coeff, 0.0165);
    assert_eq!(v.rotors.max_thrust, 9.0);
    assert_eq!(v.rotors.time_constant, 0.03);
    assert_eq!(v.servos.mode, ServoMode::Position);
    assert!((v.hover_thrust_per_rotor() - 2.2 * 9.81 / 4.0).abs() < 1e-12);
}

#[test]
fn empty_file_is_the_default() {
    assert_eq!(
        Vehicle::from_toml_str("", "empty.toml").unwrap(),
        Vehicle::default()
    );
}

#[test]
fn a_subset_of_keys_overlays_the_default() {
    let v = Vehicle::from_toml_str(
        "gravity = 9.80665\n[tgp]\nmass = 1.3\n[sensors.gps]\nrate_hz = 5\n[servos]\nmode = \"torque\"\n",
        "user.toml",
    )
    .unwrap();
    assert_eq!(v.gravity, 9.80665);
    assert_eq!(v.tgp.mass, 1.3);
    assert_eq!(v.tgp.joint_offset, 0.06, "untouched keys keep the default");
    assert_eq!(
        v.sensors.gps.rate_hz, 5.0,
        "an integer is accepted for a float key"
    );
    assert_eq!(v.sensors.gps.latency, 0.1);
    assert_eq!(v.servos.mode, ServoMode::Torque);
}

#[test]
fn round_trip_through_toml() {
    let v = Vehicle::default();
    let text = v.to_toml_string();
    assert_eq!(Vehicle::from_toml_str(&text, "rt.toml").unwrap(), v);
}

#[test]
fn unknown_key_names_file_and_key() {
    let e = err("[tgp]\nmas = 1.0\n");
    let msg = e.to_string();
    assert!(msg.starts_with("user.toml: key `tgp"), "{msg}");
    assert!(msg.contains("unknown field `mas`"), "{msg}");
    let e = err("[rotor]\narm = 0.2\n");
    assert!(e.to_string().contains("unknown field `rotor`"), "{e}");
}

#[test]
fn wrong_type_names_the_key() {
    let e = err("[fp]\nmass = \"heavy\"\n");
    assert_eq!(e.key(), Some("fp.mass"), "{e}");
    let e = err("[fp]\ninertia = [1.0, 2.0]\n");
    assert_eq!(e.key(), Some("fp.inertia"), "{e}");
    let e = err("[servos]\nmode = \"velocity\"\n");
    assert_eq!(e.key(), Some("servos.mode"), "{e}");
}

#[test]
fn non_physical_values_are_refused_with_a_reason() {
    let cases = [
        ("[tgp]\nmass = 0\n", "tgp.mass", "positive"),
        ("[fp]\nmass = -1.2\n", "fp.mass", "positive"),
        (
            "[fp]\ninertia = [0.01, 0.01, 0.05]\n",
            "fp.inertia",
            "triangle inequality",
        ),
        (
            "[tgp]\ninertia = [0.01, -0.01, 0.01]\n",
            "tgp.inertia",
            "positive",
        ),
        (
            "[tgp]\njoint_offset = -0.06\n",
            "tgp.joint_offset",
            "negative",
        ),
        ("[rotors]\narm = -0.2\n", "rotors.arm", "positive"),
        (
            "[rotors]\nmin_thrust = 10.0\n",
            "rotors.min_thrust",
            "below",
        ),
        ("[linkage]\ntie_rod = 0.01\n", "linkage.tie_rod", "longer"),
        ("gravity = nan\n", "gravity", "finite"),
        ("[battery]\ncells = 0\n", "battery.cells", "at least 1"),
    ];
    for (text, key, why) in cases {
        let e = err(text);
        assert_eq!(e.key(), Some(key), "{text}: {e}");
        assert!(e.to_string().contains(why), "{text}: {e}");
        assert!(e.to_string().starts_with("user.toml: "), "{e}");
    }
}

#[test]
fn syntax_error_names_file_and_line() {
    let e = err("[tgp]\nmass = = 1\n");
    let msg = e.to_string();
    assert!(matches!(e, ConfigError::Syntax { .. }));
    assert!(msg.starts_with("user.toml: not valid TOML"), "{msg}");
    assert!(msg.contains("line 2"), "{msg}");
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let e = Vehicle::from_file("/nonexistent/vehicle.toml").expect_err("no such file");
    assert!(matches!(e, ConfigError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/vehicle.toml"));
}
