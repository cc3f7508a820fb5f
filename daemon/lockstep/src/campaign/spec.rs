//! The campaign spec: `SPEC.toml`'s keys (a public interface: more may be added, an unknown key
//! is an error that names it), validated as a whole before anything is flown.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::mission_run::{FaultSpec, RunOptions, VehicleDispersion};

/// A number drawn uniformly from `[min, max]` (written `[min, max]`, or one number for a fixed
/// value).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Range {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

impl<'de> Deserialize<'de> for Range {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Repr {
            One(f64),
            Two(Vec<f64>),
        }
        let (min, max) = match Repr::deserialize(d).map_err(|_| {
            serde::de::Error::custom("expected [min, max] (two numbers) or one number")
        })? {
            Repr::One(x) => (x, x),
            Repr::Two(v) if v.len() == 2 => (v[0], v[1]),
            Repr::Two(v) => {
                return Err(serde::de::Error::custom(format!(
                    "expected [min, max], got {} numbers",
                    v.len()
                )));
            }
        };
        if !(min.is_finite() && max.is_finite() && min <= max) {
            return Err(serde::de::Error::custom(format!(
                "[{min}, {max}] is not a range of finite numbers with min <= max"
            )));
        }
        Ok(Range { min, max })
    }
}

/// `[dispersion]`: what each run draws. A range is drawn uniformly, a list is picked from with
/// equal chances; a key left out is not dispersed (the vehicle's description, calm air).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dispersion {
    /// Steady wind speed, m/s.
    pub wind_speed_m_s: Option<Range>,
    /// The direction it blows from, degrees (0 north, 90 east).
    pub wind_from_deg: Option<Range>,
    /// Gusts on it, their standard deviation, m/s.
    pub gust_m_s: Option<Range>,
    /// The thrust part's mass, kg.
    pub tgp_mass_kg: Option<Range>,
    /// The fuselage's mass, kg.
    pub fp_mass_kg: Option<Range>,
    /// The whole vehicle's mass, kg: both parts scaled to it (after the two above).
    pub vehicle_mass_kg: Option<Range>,
    /// The fuselage's centre of mass off its place, forward, m.
    pub fp_cg_x_m: Option<Range>,
    /// … to the right, m.
    pub fp_cg_y_m: Option<Range>,
    /// … down, m.
    pub fp_cg_z_m: Option<Range>,
    /// Turn-on accelerometer bias, the standard deviation per axis, m/s².
    pub accel_bias_m_s2: Option<Range>,
    /// Turn-on gyro bias, the standard deviation per axis, rad/s.
    pub gyro_bias_rad_s: Option<Range>,
    /// The battery's charge at take-off, a fraction.
    pub battery: Option<Range>,
    /// GNSS grades to pick from: `rtk`, `standard`.
    pub gnss: Option<Vec<String>>,
    /// Servo modes: `torque`, `position`.
    pub servo_mode: Option<Vec<String>>,
    /// Fuselage modes: `level`, `hold`, `follow`.
    pub fuselage: Option<Vec<String>>,
    /// Faults to pick one from, `KIND@SECONDS` or `KIND@FROM..TO` (a time drawn in the
    /// range), as `t3d mission run --fault` takes them; `none` for a run without one.
    pub faults: Option<Vec<String>>,
}

/// The spec file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecFile {
    /// A name for the reports (default: the file's stem).
    pub name: Option<String>,
    /// Plans, relative to the spec's folder; run `i` flies plan `i mod len`.
    pub plans: Vec<String>,
    /// Runs.
    pub runs: u64,
    /// The campaign seed: with the run's index, all that a run's draw depends on.
    pub seed: u64,
    /// Largest distance from the planned track, m (else each plan's criteria, else 5).
    pub corridor_m: Option<f64>,
    /// The dispersions.
    #[serde(default)]
    pub dispersion: Dispersion,
}

/// A validated campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// The file as written (normalised into `campaign.json`).
    pub file: SpecFile,
    /// Its name.
    pub name: String,
    /// The plans' paths (the spec's folder joined).
    pub plans: Vec<PathBuf>,
    /// Faults, parsed: each `None` (no fault) or a kind with a time range.
    pub faults: Vec<Option<FaultChoice>>,
}

/// One entry of `faults`: the kind's text and when it strikes.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultChoice {
    /// `KIND` (with its `:ARG`), as `--fault` takes it before the `@`.
    pub kind: String,
    /// The time range, s.
    pub at: Range,
}

/// Why a spec was refused.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// It could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// It is not a valid spec: the key and why.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the key.
        message: String,
    },
}

impl Spec {
    /// Reads and validates `path` (its plans are loaded too, so a missing or broken plan is an
    /// error before the first run).
    pub fn load(path: &Path) -> Result<Self, SpecError> {
        let text = std::fs::read_to_string(path).map_err(|source| SpecError::Io {
            path: path.to_owned(),
            source,
        })?;
        let dir = path.parent().unwrap_or(Path::new(""));
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("campaign");
        Self::parse(&text, dir, stem).map_err(|message| SpecError::Invalid {
            path: path.to_owned(),
            message,
        })
    }

    /// Parses and validates a spec's text; plans are relative to `dir`.
    pub fn parse(text: &str, dir: &Path, default_name: &str) -> Result<Self, String> {
        let table: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
        let file: SpecFile =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let key = e.path().to_string();
                if key == "." || key.is_empty() {
                    e.inner().to_string()
                } else {
                    format!("`{key}`: {}", e.inner())
                }
            })?;
        Self::from_file(file, dir, default_name)
    }

    /// Validates a parsed spec.
    pub fn from_file(file: SpecFile, dir: &Path, default_name: &str) -> Result<Self, String> {
        if file.plans.is_empty() {
            return Err("`plans`: name at least one plan".into());
        }
        if file.runs == 0 || file.runs > 1_000_000 {
            return Err(format!("`runs`: {} is not in 1..=1000000", file.runs));
        }
        if let Some(c) = file.corridor_m
            && !(c.is_finite() && c > 0.0)
        {
            return Err(format!("`corridor_m`: {c} is not a positive distance"));
        }
        let plans: Vec<PathBuf> = file.plans.iter().map(|p| normalise(&dir.join(p))).collect();
        for (p, name) in plans.iter().zip(&file.plans) {
            t3_mission::Plan::load(p).map_err(|e| format!("`plans`: {name}: {e}"))?;
        }
        let d = &file.dispersion;
        let within = |key: &str, r: &Option<Range>, lo: f64, hi: f64| match r {
            Some(r) if r.min < lo || r.max > hi => Err(format!(
                "`dispersion.{key}`: [{}, {}] is outside [{lo}, {hi}]",
                r.min, r.max
            )),
            _ => Ok(()),
        };
        within("wind_speed_m_s", &d.wind_speed_m_s, 0.0, 30.0)?;
        within("wind_from_deg", &d.wind_from_deg, -360.0, 720.0)?;
        // The rest: what `t3d mission run` accepts, at both ends of every range.
        for pick_max in [false, true] {
            let end = |r: &Option<Range>| r.map(|r| if pick_max { r.max } else { r.min });
            let dispersion = VehicleDispersion {
                tgp_mass_kg: end(&d.tgp_mass_kg),
                fp_mass_kg: end(&d.fp_mass_kg),
                vehicle_mass_kg: end(&d.vehicle_mass_kg),
                fp_cg_offset_m: [
                    end(&d.fp_cg_x_m).unwrap_or(0.0),
                    end(&d.fp_cg_y_m).unwrap_or(0.0),
                    end(&d.fp_cg_z_m).unwrap_or(0.0),
                ],
                accel_bias_m_s2: end(&d.accel_bias_m_s2),
                gyro_bias_rad_s: end(&d.gyro_bias_rad_s),
            };
            RunOptions {
                gust_m_s: end(&d.gust_m_s).unwrap_or(0.0),
                battery_remaining: end(&d.battery),
                dispersion,
                ..RunOptions::default()
            }
            .check_dispersion()
            .map_err(|e| format!("`dispersion`: {e}"))?;
        }
        let choices = |key: &str, list: &Option<Vec<String>>, allowed: &[&str]| match list {
            Some(l) if l.is_empty() && key != "faults" => Err(format!(
                "`dispersion.{key}`: an empty list (leave the key out)"
            )),
            Some(l) => match l.iter().find(|x| !allowed.contains(&x.as_str())) {
                Some(bad) => Err(format!(
                    "`dispersion.{key}`: {bad:?} is not one of {}",
                    allowed.join(", ")
                )),
                None => Ok(()),
            },
            None => Ok(()),
        };
        choices("gnss", &d.gnss, &["rtk", "standard"])?;
        choices("servo_mode", &d.servo_mode, &["torque", "position"])?;
        choices("fuselage", &d.fuselage, &["level", "hold", "follow"])?;
        let faults = d
            .faults
            .iter()
            .flatten()
            .map(|f| parse_fault(f).map_err(|e| format!("`dispersion.faults`: {e}")))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Spec {
            name: file
                .name
                .clone()
                .unwrap_or_else(|| default_name.to_string()),
            file,
            plans,
            faults,
        })
    }

    /// The spec as JSON (in `campaign.json`): what the shards of one campaign share.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "name": self.name,
            "plans": self.plans.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            "runs": self.file.runs,
            "seed": self.file.seed,
            "corridor_m": self.file.corridor_m,
            "dispersion": serde_json::to_value(&self.file.dispersion).unwrap_or_default(),
        })
    }
}

/// `none`, `KIND@T` or `KIND@FROM..TO`.
fn parse_fault(text: &str) -> Result<Option<FaultChoice>, String> {
    if text == "none" {
        return Ok(None);
    }
    let (kind, at) = text
        .rsplit_once('@')
        .ok_or_else(|| format!("{text:?}: expected KIND@SECONDS or KIND@FROM..TO, or none"))?;
    let num = |s: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|t| t.is_finite() && *t >= 0.0)
            .ok_or_else(|| format!("{text:?}: {s:?} is not a time in seconds"))
    };
    let at = match at.split_once("..") {
        Some((a, b)) => Range {
            min: num(a)?,
            max: num(b)?,
        },
        None => {
            let t = num(at)?;
            Range { min: t, max: t }
        }
    };
    if at.min > at.max {
        return Err(format!("{text:?}: the range ends before it starts"));
    }
    // The kind as `--fault` parses it.
    format!("{kind}@{}", at.min).parse::<FaultSpec>()?;
    Ok(Some(FaultChoice {
        kind: kind.to_string(),
        at,
    }))
}

/// `a/b/../c` as `a/c`, lexically (the plans' paths in the reproduction commands).
fn normalise(p: &Path) -> PathBuf {
    use std::path::Component;
    let mut out: Vec<Component<'_>> = Vec::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(out.last(), Some(Component::Normal(_))) => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    if out.is_empty() {
        PathBuf::from(".")
    } else {
        out.iter().collect()
    }
}
