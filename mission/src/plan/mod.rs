//! Plan files: QGroundControl's `.plan` (JSON: mission, geoFence, rallyPoints, the planned home)
//! and the `QGC WPL 110` text format, read and written. Errors name the file and the JSON path or
//! the line. Complex items (survey, corridor scan) are read as the waypoints QGroundControl
//! generated and saved with them; one saved without them is refused with a clear error.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde_json::{Value, json};
use t3_hal::geo::GeoPoint;

use crate::item::{ItemError, MissionItem, MissionType, cmd, frame, validate};

mod json;
mod wpl;

/// A plan: the three lists and the planned home.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Plan {
    /// The planned home (where a simulated flight starts), if the file has one.
    pub home: Option<GeoPoint>,
    /// Mission items (no home item: sequence 0 is the first item, as PX4 has it).
    pub mission: Vec<MissionItem>,
    /// Fence items (polygon vertices, circles).
    pub fence: Vec<MissionItem>,
    /// Rally points.
    pub rally: Vec<MissionItem>,
    /// QGroundControl's planned cruise and hover speeds, m/s.
    pub speeds: Option<(f64, f64)>,
}

/// Why a plan file was refused.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// Not JSON, or a value of the wrong shape at a JSON path.
    #[error("{file}: {path}: {reason}")]
    Json {
        /// The file.
        file: PathBuf,
        /// Where, e.g. `mission.items[3].params`.
        path: String,
        /// Why.
        reason: String,
    },
    /// A line of a `QGC WPL 110` file.
    #[error("{file}: line {line}: {reason}")]
    Line {
        /// The file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// Why.
        reason: String,
    },
    /// An item that is not valid.
    #[error("{file}: {list} item {}: {source}", source.seq())]
    Item {
        /// The file.
        file: PathBuf,
        /// Which list.
        list: MissionType,
        /// The item's error.
        source: ItemError,
    },
    /// The file's kind is not known from its name.
    #[error("{file}: not a plan file (expected .plan, .waypoints or .txt)")]
    Kind {
        /// The file.
        file: PathBuf,
    },
}

impl Plan {
    /// Loads a `.plan` or a `QGC WPL 110` file (`.waypoints`, `.txt`), validated.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, PlanError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| PlanError::Io {
            file: path.to_owned(),
            source,
        })?;
        match path.extension().and_then(|e| e.to_str()) {
            Some("plan") => Self::from_plan_json(&text, path),
            Some("waypoints" | "txt" | "mission") => Self::from_wpl(&text, path),
            _ if text.starts_with("QGC WPL") => Self::from_wpl(&text, path),
            _ => Err(PlanError::Kind {
                file: path.to_owned(),
            }),
        }
    }

    fn validated(self, file: &Path) -> Result<Self, PlanError> {
        for (list, items) in [
            (MissionType::Mission, &self.mission),
            (MissionType::Fence, &self.fence),
            (MissionType::Rally, &self.rally),
        ] {
            validate(list, items).map_err(|source| PlanError::Item {
                file: file.to_owned(),
                list,
                source,
            })?;
        }
        Ok(self)
    }
}

/// Pass criteria of a scripted mission, from the plan's companion TOML (`NAME.toml` beside
/// `NAME.plan`): every key optional; flags given on the command line win.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Criteria {
    /// Largest distance from the planned track, m.
    pub corridor_m: Option<f64>,
    /// Largest fuselage tilt while it is to be level, degrees.
    pub level_tilt_deg: Option<f64>,
    /// Give up after this much simulated time, s.
    pub timeout_s: Option<f64>,
}

impl Criteria {
    /// The companion file of `plan` (same name, `.toml`), if there is one.
    pub fn beside(plan: &Path) -> Result<Option<Self>, PlanError> {
        let path = plan.with_extension("toml");
        if !path.is_file() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(|source| PlanError::Io {
            file: path.clone(),
            source,
        })?;
        let err = |p: String, reason: String| PlanError::Json {
            file: path.clone(),
            path: p,
            reason,
        };
        let table: toml::Table = toml::from_str(&text)
            .map_err(|e| err("syntax".into(), e.to_string().trim().to_owned()))?;
        let c: Criteria =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let p = e.path().to_string();
                err(
                    p,
                    e.into_inner()
                        .to_string()
                        .lines()
                        .next()
                        .unwrap_or("")
                        .to_owned(),
                )
            })?;
        for (key, v, positive) in [
            ("corridor_m", c.corridor_m, true),
            ("level_tilt_deg", c.level_tilt_deg, true),
            ("timeout_s", c.timeout_s, true),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && (!positive || v > 0.0))
            {
                return Err(err(key.into(), format!("{v} must be a positive number")));
            }
        }
        Ok(Some(c))
    }
}
