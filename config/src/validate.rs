//! Physical validation of a vehicle: every check names its key and says why.

use crate::vehicle::{Body, Imu, Vehicle};

type Check = Result<(), (String, String)>;

fn fail(key: &str, reason: impl Into<String>) -> Check {
    Err((key.to_owned(), reason.into()))
}

fn finite(key: &str, v: f64) -> Check {
    if v.is_finite() {
        Ok(())
    } else {
        fail(key, format!("must be a finite number, got {v}"))
    }
}

fn positive(key: &str, v: f64) -> Check {
    finite(key, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        fail(key, format!("must be positive, got {v}"))
    }
}

fn non_negative(key: &str, v: f64) -> Check {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        fail(key, format!("must not be negative, got {v}"))
    }
}

fn in_range(key: &str, v: f64, lo: f64, hi: f64) -> Check {
    finite(key, v)?;
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        fail(key, format!("must lie in [{lo}, {hi}], got {v}"))
    }
}

fn finite3(key: &str, v: &[f64; 3]) -> Check {
    v.iter().try_for_each(|x| finite(key, *x))
}

fn body(prefix: &str, b: &Body) -> Check {
    positive(&format!("{prefix}.mass"), b.mass)?;
    let key = format!("{prefix}.inertia");
    for (axis, i) in ["x", "y", "z"].iter().zip(b.inertia) {
        if !(i.is_finite() && i > 0.0) {
            return fail(
                &key,
                format!("every principal moment must be positive, I{axis} = {i}"),
            );
        }
    }
    let [a, bb, c] = b.inertia;
    // A rigid body's principal moments obey the triangle inequality (each is at most the sum of
    // the other two); a tolerance of a part in 1e9 admits flat plates exactly on the boundary.
    let tol = 1e-9 * (a + bb + c);
    if a > bb + c + tol || bb > a + c + tol || c > a + bb + tol {
        return fail(
            &key,
            format!(
                "[{a}, {bb}, {c}] breaks the triangle inequality: no rigid body has these moments"
            ),
        );
    }
    non_negative(&format!("{prefix}.joint_offset"), b.joint_offset)
}

fn imu(prefix: &str, s: &Imu) -> Check {
    positive(&format!("{prefix}.rate_hz"), s.rate_hz)?;
    finite3(&format!("{prefix}.position"), &s.position)?;
    non_negative(
        &format!("{prefix}.gyro_noise_density"),
        s.gyro_noise_density,
    )?;
    non_negative(&format!("{prefix}.gyro_bias_walk"), s.gyro_bias_walk)?;
    non_negative(&format!("{prefix}.gyro_bias_initial"), s.gyro_bias_initial)?;
    positive(&format!("{prefix}.gyro_range"), s.gyro_range)?;
    non_negative(
        &format!("{prefix}.accel_noise_density"),
        s.accel_noise_density,
    )?;
    non_negative(&format!("{prefix}.accel_bias_walk"), s.accel_bias_walk)?;
    non_negative(
        &format!("{prefix}.accel_bias_initial"),
        s.accel_bias_initial,
    )?;
    positive(&format!("{prefix}.accel_range"), s.accel_range)
}

impl Vehicle {
    /// Checks that every value is physical. On failure: the dotted key and the reason.
    pub fn validate(&self) -> Result<(), (String, String)> {
        in_range("gravity", self.gravity, 0.0, 100.0)?;
        body("tgp", &self.tgp)?;
        body("fp", &self.fp)?;

        let r = &self.rotors;
        positive("rotors.arm", r.arm)?;
        non_negative("rotors.yaw_moment_coeff", r.yaw_moment_coeff)?;
        positive("rotors.max_thrust", r.max_thrust)?;
        non_negative("rotors.min_thrust", r.min_thrust)?;
        if r.min_thrust >= r.max_thrust {
            return fail("rotors.min_thrust", "must be below rotors.max_thrust");
        }
        non_negative("rotors.time_constant", r.time_constant)?;
        non_negative("rotors.prop_radius", r.prop_radius)?;

        let j = &self.joint;
        in_range("joint.roll_travel_deg", j.roll_travel_deg, 0.0, 85.0)?;
        in_range("joint.pitch_travel_deg", j.pitch_travel_deg, 0.0, 85.0)?;
        non_negative("joint.stop_stiffness", j.stop_stiffness)?;
        non_negative("joint.stop_damping", j.stop_damping)?;

        let l = &self.linkage;
        positive("linkage.horn", l.horn)?;
        positive("linkage.tie_rod", l.tie_rod)?;
        positive("linkage.attach_radius", l.attach_radius)?;
        if l.tie_rod <= l.horn {
            return fail("linkage.tie_rod", "must be longer than linkage.horn");
        }

        let s = &self.servos;
        positive("servos.stall_torque", s.stall_torque)?;
        positive("servos.no_load_speed", s.no_load_speed)?;
        in_range("servos.travel_deg", s.travel_deg, 0.0, 180.0)?;
        non_negative("servos.position_gain", s.position_gain)?;
        non_negative("servos.damping", s.damping)?;

        let g = &self.landing_gear;
        for p in &g.points {
            finite3("landing_gear.points", p)?;
        }
        non_negative("landing_gear.stiffness", g.stiffness)?;
        non_negative("landing_gear.damping", g.damping)?;
        non_negative("landing_gear.friction", g.friction)?;
        non_negative("landing_gear.tangential_stiffness", g.tangential_stiffness)?;
        non_negative("landing_gear.tangential_damping", g.tangential_damping)?;

        let a = &self.aero;
        non_negative("aero.drag_tgp", a.drag_tgp)?;
        non_negative("aero.drag_fp", a.drag_fp)?;
        non_negative("aero.angular_drag", a.angular_drag)?;
        positive("aero.air_density", a.air_density)?;

        let b = &self.battery;
        if b.cells == 0 {
            return fail("battery.cells", "must be at least 1");
        }
        positive("battery.capacity_mah", b.capacity_mah)?;
        positive("battery.cell_empty_v", b.cell_empty_v)?;
        positive("battery.cell_full_v", b.cell_full_v)?;
        if b.cell_full_v <= b.cell_empty_v {
            return fail("battery.cell_full_v", "must exceed battery.cell_empty_v");
        }
        non_negative("battery.internal_resistance", b.internal_resistance)?;
        in_range(
            "battery.propulsive_efficiency",
            b.propulsive_efficiency,
            1e-3,
            1.0,
        )?;
        non_negative("battery.avionics_current", b.avionics_current)?;

        let s = &self.sensors;
        imu("sensors.imu_tgp", &s.imu_tgp)?;
        imu("sensors.imu_fp", &s.imu_fp)?;
        positive("sensors.gps.rate_hz", s.gps.rate_hz)?;
        non_negative("sensors.gps.latency", s.gps.latency)?;
        finite3("sensors.gps.position", &s.gps.position)?;
        non_negative("sensors.gps.horizontal_noise", s.gps.horizontal_noise)?;
        non_negative("sensors.gps.vertical_noise", s.gps.vertical_noise)?;
        non_negative("sensors.gps.velocity_noise", s.gps.velocity_noise)?;
        positive("sensors.baro.rate_hz", s.baro.rate_hz)?;
        non_negative("sensors.baro.noise", s.baro.noise)?;
        non_negative("sensors.baro.bias_walk", s.baro.bias_walk)?;
        positive("sensors.mag.rate_hz", s.mag.rate_hz)?;
        finite3("sensors.mag.field_ned", &s.mag.field_ned)?;
        non_negative("sensors.mag.noise", s.mag.noise)?;
        positive("sensors.servo_feedback.rate_hz", s.servo_feedback.rate_hz)?;
        non_negative(
            "sensors.servo_feedback.noise_deg",
            s.servo_feedback.noise_deg,
        )?;
        non_negative(
            "sensors.servo_feedback.resolution_deg",
            s.servo_feedback.resolution_deg,
        )?;
        positive("sensors.battery.rate_hz", s.battery.rate_hz)?;
        non_negative("sensors.battery.voltage_noise", s.battery.voltage_noise)?;
        non_negative("sensors.battery.current_noise", s.battery.current_noise)
    }
}
