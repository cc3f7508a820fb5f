//! A run's draw: from the campaign seed and the run's index alone (each dispersed key from its
//! own random stream, so adding a key to a spec leaves the others' draws as they were), the
//! [`RunOptions`] it flies with and the `t3d mission run` command that flies it again.

use std::path::Path;

use t3_sim::rng::Rng;

use super::spec::{Range, Spec};
use crate::mission_run::{FaultSpec, RunOptions, VehicleDispersion};
use crate::scenario::GnssGrade;
use t3_core::FuselageMode;

/// A drawn value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A number.
    Num(f64),
    /// A choice.
    Text(String),
}

impl Value {
    fn num(&self) -> Option<f64> {
        match self {
            Value::Num(x) => Some(*x),
            Value::Text(_) => None,
        }
    }
    fn text(&self) -> Option<&str> {
        match self {
            Value::Text(s) => Some(s),
            Value::Num(_) => None,
        }
    }
    /// As JSON.
    pub fn to_json(&self) -> serde_json::Value {
        match self {
            Value::Num(x) => serde_json::json!(x),
            Value::Text(s) => serde_json::json!(s),
        }
    }
    /// From JSON (a run record read back).
    pub fn from_json(v: &serde_json::Value) -> Option<Self> {
        match v {
            serde_json::Value::Number(n) => n.as_f64().map(Value::Num),
            serde_json::Value::String(s) => Some(Value::Text(s.clone())),
            _ => None,
        }
    }
}

/// What run `index` of a campaign flies.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    /// The run's index.
    pub index: u64,
    /// Which of the spec's plans.
    pub plan: usize,
    /// The run's noise seed.
    pub seed: u64,
    /// The dispersed keys, in the spec's order, with their values.
    pub values: Vec<(&'static str, Value)>,
}

/// The keys and their random streams: a stream number is never reused for another key.
const KEYS: [(&str, u64); 17] = [
    ("wind_speed_m_s", 2),
    ("wind_from_deg", 3),
    ("gust_m_s", 4),
    ("tgp_mass_kg", 5),
    ("fp_mass_kg", 6),
    ("vehicle_mass_kg", 18),
    ("fp_cg_x_m", 7),
    ("fp_cg_y_m", 8),
    ("fp_cg_z_m", 9),
    ("accel_bias_m_s2", 10),
    ("gyro_bias_rad_s", 11),
    ("battery", 12),
    ("gnss", 13),
    ("servo_mode", 14),
    ("fuselage", 15),
    ("fault", 16),
    ("fault_at_s", 17),
];

/// Each key's rounding, as steps per unit: the drawn value is rounded to it, so the
/// reproduction command's numbers are short and the very values the run flew (`n / steps` is
/// the double nearest the decimal, which prints as it).
fn quantum(key: &str) -> f64 {
    match key {
        "wind_speed_m_s" | "gust_m_s" => 100.0,
        "wind_from_deg" | "fault_at_s" => 10.0,
        "tgp_mass_kg" | "fp_mass_kg" | "vehicle_mass_kg" | "battery" => 1000.0,
        "fp_cg_x_m" | "fp_cg_y_m" | "fp_cg_z_m" => 10_000.0,
        _ => 100_000.0, // the biases
    }
}

fn mix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn uniform(rng: &mut Rng, r: &Range, steps: f64) -> f64 {
    if r.min == r.max {
        return r.min;
    }
    let x = r.min + (r.max - r.min) * rng.uniform();
    // Rounded, and kept inside the range by the rounding.
    ((x * steps).round() / steps).clamp(r.min, r.max)
}

impl Draw {
    /// Run `index` of `spec`.
    pub fn new(spec: &Spec, index: u64) -> Self {
        let base = mix(spec.file.seed ^ mix(index));
        let stream = |id: u64| Rng::stream(base, id);
        let seed = stream(0).next_u64() >> 32;
        let plan = (index % spec.plans.len() as u64) as usize;
        let d = &spec.file.dispersion;
        let mut values = Vec::new();
        for (key, id) in KEYS {
            let mut rng = stream(id);
            let range = match key {
                "wind_speed_m_s" => d.wind_speed_m_s,
                "wind_from_deg" => d.wind_from_deg,
                "gust_m_s" => d.gust_m_s,
                "tgp_mass_kg" => d.tgp_mass_kg,
                "fp_mass_kg" => d.fp_mass_kg,
                "vehicle_mass_kg" => d.vehicle_mass_kg,
                "fp_cg_x_m" => d.fp_cg_x_m,
                "fp_cg_y_m" => d.fp_cg_y_m,
                "fp_cg_z_m" => d.fp_cg_z_m,
                "accel_bias_m_s2" => d.accel_bias_m_s2,
                "gyro_bias_rad_s" => d.gyro_bias_rad_s,
                "battery" => d.battery,
                _ => None,
            };
            if let Some(r) = range {
                values.push((key, Value::Num(uniform(&mut rng, &r, quantum(key)))));
                continue;
            }
            let list = match key {
                "gnss" => d.gnss.as_ref(),
                "servo_mode" => d.servo_mode.as_ref(),
                "fuselage" => d.fuselage.as_ref(),
                _ => None,
            };
            if let Some(l) = list.filter(|l| !l.is_empty()) {
                let k = (rng.next_u64() % l.len() as u64) as usize;
                values.push((key, Value::Text(l[k].clone())));
                continue;
            }
            if key == "fault" && !spec.faults.is_empty() {
                let k = (rng.next_u64() % spec.faults.len() as u64) as usize;
                if let Some(f) = &spec.faults[k] {
                    let at = uniform(&mut stream(17), &f.at, quantum("fault_at_s"));
                    values.push(("fault", Value::Text(format!("{}@{at}", f.kind))));
                } else {
                    values.push(("fault", Value::Text("none".into())));
                }
            }
        }
        Draw {
            index,
            plan,
            seed,
            values,
        }
    }

    /// The value drawn for `key`.
    pub fn get(&self, key: &str) -> Option<&Value> {
        self.values.iter().find(|(k, _)| *k == key).map(|(_, v)| v)
    }

    fn num(&self, key: &str) -> Option<f64> {
        self.get(key).and_then(Value::num)
    }

    fn text(&self, key: &str) -> Option<&str> {
        self.get(key).and_then(Value::text)
    }

    /// The fault drawn, if one was.
    pub fn fault(&self) -> Option<&str> {
        self.text("fault").filter(|f| *f != "none")
    }

    /// The options the run flies with: `base` (the campaign's criteria) and the draw.
    pub fn options(&self, base: &RunOptions) -> Result<RunOptions, String> {
        let mut o = base.clone();
        o.seed = self.seed;
        let speed = self.num("wind_speed_m_s");
        let from = self.num("wind_from_deg");
        if speed.is_some() || from.is_some() {
            o.wind = Some((speed.unwrap_or(0.0), from.unwrap_or(0.0)));
        }
        o.gust_m_s = self.num("gust_m_s").unwrap_or(0.0);
        o.dispersion = VehicleDispersion {
            tgp_mass_kg: self.num("tgp_mass_kg"),
            fp_mass_kg: self.num("fp_mass_kg"),
            vehicle_mass_kg: self.num("vehicle_mass_kg"),
            fp_cg_offset_m: ["fp_cg_x_m", "fp_cg_y_m", "fp_cg_z_m"]
                .map(|k| self.num(k).unwrap_or(0.0)),
            accel_bias_m_s2: self.num("accel_bias_m_s2"),
            gyro_bias_rad_s: self.num("gyro_bias_rad_s"),
        };
        o.battery_remaining = self.num("battery");
        o.gnss = match self.text("gnss") {
            Some("standard") => GnssGrade::Standard,
            _ => GnssGrade::Rtk,
        };
        if let Some(mode) = self.text("servo_mode") {
            let v = if mode == "position" { 1.0 } else { 0.0 };
            o.params.retain(|(n, _)| n != "T3_SERVO_MODE");
            o.params.push(("T3_SERVO_MODE".into(), v));
        }
        o.fuselage = match self.text("fuselage") {
            Some("hold") => FuselageMode::Hold {
                roll: 0.0,
                pitch: 10f64.to_radians(),
            },
            Some("follow") => FuselageMode::Follow,
            Some(_) => FuselageMode::Level,
            None => o.fuselage,
        };
        if let Some(f) = self.fault() {
            o.faults = vec![f.parse::<FaultSpec>()?];
        }
        Ok(o)
    }

    /// The one command that flies this run again, alone (add `--log-dir DIR` for its flight
    /// log).
    pub fn command(&self, plan: &Path, corridor_m: Option<f64>) -> String {
        let mut c = format!(
            "t3d mission run {} --seed {}",
            shell_word(&plan.display().to_string()),
            self.seed
        );
        let speed = self.num("wind_speed_m_s");
        let from = self.num("wind_from_deg");
        if speed.is_some() || from.is_some() {
            c += &format!(" --wind {}@{}", speed.unwrap_or(0.0), from.unwrap_or(0.0));
        }
        let flag = |c: &mut String, name: &str, key: &str| {
            if let Some(v) = self.num(key) {
                *c += &format!(" --{name} {v}");
            }
        };
        flag(&mut c, "gust", "gust_m_s");
        flag(&mut c, "tgp-mass", "tgp_mass_kg");
        flag(&mut c, "fp-mass", "fp_mass_kg");
        flag(&mut c, "mass", "vehicle_mass_kg");
        let cg = ["fp_cg_x_m", "fp_cg_y_m", "fp_cg_z_m"].map(|k| self.num(k));
        if cg.iter().any(Option::is_some) {
            let [x, y, z] = cg.map(|v| v.unwrap_or(0.0));
            c += &format!(" --fp-cg={x},{y},{z}");
        }
        flag(&mut c, "imu-accel-bias", "accel_bias_m_s2");
        flag(&mut c, "imu-gyro-bias", "gyro_bias_rad_s");
        flag(&mut c, "battery", "battery");
        if let Some(g) = self.text("gnss") {
            c += &format!(" --gnss {g}");
        }
        if let Some(m) = self.text("servo_mode") {
            let v = if m == "position" { 1 } else { 0 };
            c += &format!(" --param T3_SERVO_MODE={v}");
        }
        if let Some(f) = self.text("fuselage") {
            c += &format!(" --fuselage {f}");
        }
        if let Some(f) = self.fault() {
            c += &format!(" --fault {}", shell_word(f));
        }
        if let Some(m) = corridor_m {
            c += &format!(" --corridor {m}");
        }
        c
    }

    /// The draw as JSON (`runs.jsonl`'s `draw`).
    pub fn to_json(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        m.insert("seed".into(), serde_json::json!(self.seed));
        for (k, v) in &self.values {
            m.insert((*k).into(), v.to_json());
        }
        serde_json::Value::Object(m)
    }
}

/// `s` quoted for a POSIX shell where it needs it.
fn shell_word(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-:@,+=".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The keys a draw may have, in order (the report's variables).
pub fn keys() -> impl Iterator<Item = &'static str> {
    KEYS.iter().map(|(k, _)| *k).filter(|k| *k != "fault_at_s")
}
