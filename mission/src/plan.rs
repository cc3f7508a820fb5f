//! Plan files: QGroundControl's `.plan` (JSON: mission, geoFence, rallyPoints, the planned home)
//! and the `QGC WPL 110` text format, read and written. Errors name the file and the JSON path or
//! the line. Complex items (survey, corridor scan) are read as the waypoints QGroundControl
//! generated and saved with them; one saved without them is refused with a clear error.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde_json::{Value, json};
use t3_hal::geo::GeoPoint;

use crate::item::{ItemError, MissionItem, MissionType, cmd, frame, validate};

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

    /// Parses QGroundControl's `.plan` JSON; `file` names it in errors.
    pub fn from_plan_json(text: &str, file: impl AsRef<Path>) -> Result<Self, PlanError> {
        let file = file.as_ref();
        let err = |path: String, reason: String| PlanError::Json {
            file: file.to_owned(),
            path,
            reason,
        };
        let root: Value = serde_json::from_str(text).map_err(|e| {
            err(
                format!("line {} column {}", e.line(), e.column()),
                e.to_string(),
            )
        })?;
        let typed = |v: &Value, path: &str| -> Result<PlanJson, PlanError> {
            serde_path_to_error::deserialize(v).map_err(|e| {
                let p = e.path().to_string();
                err(
                    if p == "." { path.to_owned() } else { p },
                    e.into_inner().to_string(),
                )
            })
        };
        let plan = typed(&root, ".")?;
        if plan.file_type != "Plan" {
            return Err(err(
                "fileType".into(),
                format!("`{}`, expected `Plan`", plan.file_type),
            ));
        }
        let mut mission = Vec::new();
        let mut jump_ids = Vec::new();
        for (i, v) in plan.mission.items.iter().enumerate() {
            let path = format!("mission.items[{i}]");
            match v.get("type").and_then(Value::as_str) {
                Some("SimpleItem") => {
                    let (it, id) = simple_item(v, &path, file)?;
                    mission.push(it);
                    jump_ids.push(id);
                }
                Some("ComplexItem") => {
                    let kind = v
                        .get("complexItemType")
                        .and_then(Value::as_str)
                        .unwrap_or("?");
                    let Some(items) = v
                        .get("TransectStyleComplexItem")
                        .and_then(|t| t.get("Items"))
                        .and_then(Value::as_array)
                    else {
                        return Err(err(
                            path,
                            format!(
                                "complex item `{kind}` carries no generated waypoints \
                                 (TransectStyleComplexItem.Items); open and save it in \
                                 QGroundControl, or replace it with simple items"
                            ),
                        ));
                    };
                    for (j, sv) in items.iter().enumerate() {
                        let (it, id) = simple_item(
                            sv,
                            &format!("{path}.TransectStyleComplexItem.Items[{j}]"),
                            file,
                        )?;
                        mission.push(it);
                        jump_ids.push(id);
                    }
                }
                other => {
                    return Err(err(
                        format!("{path}.type"),
                        format!("{other:?}: expected `SimpleItem` or `ComplexItem`"),
                    ));
                }
            }
        }
        // DO_JUMP names its target by doJumpId; the vehicle by index.
        for (i, it) in mission.iter_mut().enumerate() {
            if it.command == cmd::DO_JUMP {
                let id = it.params[0] as u32;
                match jump_ids.iter().position(|j| *j == Some(id)) {
                    Some(target) => it.params[0] = target as f32,
                    None => {
                        return Err(err(
                            format!("mission item {i}"),
                            format!("DO_JUMP to doJumpId {id}, which no item has"),
                        ));
                    }
                }
            }
        }
        let mut fence = Vec::new();
        if let Some(g) = &plan.geo_fence {
            for (i, poly) in g.polygons.iter().enumerate() {
                let n = poly.polygon.len();
                if n < 3 {
                    return Err(err(
                        format!("geoFence.polygons[{i}].polygon"),
                        format!("{n} vertices, at least 3 needed"),
                    ));
                }
                let command = if poly.inclusion {
                    cmd::FENCE_POLYGON_VERTEX_INCLUSION
                } else {
                    cmd::FENCE_POLYGON_VERTEX_EXCLUSION
                };
                for v in &poly.polygon {
                    fence.push(MissionItem::from_float_xy(
                        command,
                        frame::GLOBAL,
                        [n as f32, 0.0, 0.0, 0.0],
                        v[0],
                        v[1],
                        0.0,
                    ));
                }
            }
            for c in &g.circles {
                let command = if c.inclusion {
                    cmd::FENCE_CIRCLE_INCLUSION
                } else {
                    cmd::FENCE_CIRCLE_EXCLUSION
                };
                let [lat, lon] = c.circle.center;
                fence.push(MissionItem::from_float_xy(
                    command,
                    frame::GLOBAL,
                    [c.circle.radius as f32, 0.0, 0.0, 0.0],
                    lat,
                    lon,
                    0.0,
                ));
            }
        }
        let rally = plan
            .rally_points
            .as_ref()
            .map(|r| {
                r.points
                    .iter()
                    .map(|p| {
                        MissionItem::from_float_xy(
                            cmd::RALLY_POINT,
                            frame::GLOBAL_RELATIVE_ALT,
                            [0.0; 4],
                            p[0],
                            p[1],
                            p[2] as f32,
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        Plan {
            home: plan.mission.planned_home_position.map(|h| GeoPoint {
                lat_deg: h[0],
                lon_deg: h[1],
                alt_m: h[2],
            }),
            mission,
            fence,
            rally,
            speeds: plan.mission.cruise_speed.zip(plan.mission.hover_speed),
        }
        .validated(file)
    }

    /// Writes QGroundControl's `.plan` JSON (simple items only: complex items were flattened on
    /// reading).
    pub fn to_plan_json(&self) -> String {
        let num = |v: f32| -> Value {
            if v.is_finite() {
                json!(f64::from(v))
            } else {
                Value::Null
            }
        };
        let items: Vec<Value> = self
            .mission
            .iter()
            .enumerate()
            .map(|(i, it)| {
                let (x, y) = it.float_xy();
                let (x, y) = (json!(x), json!(y));
                let mut p0 = num(it.params[0]);
                if it.command == cmd::DO_JUMP {
                    p0 = json!(it.params[0] as u32 + 1); // doJumpId of the target
                }
                json!({
                    "type": "SimpleItem",
                    "autoContinue": it.autocontinue,
                    "command": it.command,
                    "doJumpId": i + 1,
                    "frame": it.frame,
                    "params": [p0, num(it.params[1]), num(it.params[2]), num(it.params[3]), x, y, num(it.z)],
                    "Altitude": num(it.z),
                    "AltitudeMode": if frame::is_relative(it.frame) { 1 } else { 2 },
                    "AMSLAltAboveTerrain": Value::Null,
                })
            })
            .collect();
        let mut polygons = Vec::new();
        let mut circles = Vec::new();
        let mut k = 0;
        while k < self.fence.len() {
            let it = &self.fence[k];
            match it.command {
                cmd::FENCE_POLYGON_VERTEX_INCLUSION | cmd::FENCE_POLYGON_VERTEX_EXCLUSION => {
                    let n = (it.params[0] as usize).max(1);
                    let verts: Vec<Value> = self.fence[k..(k + n).min(self.fence.len())]
                        .iter()
                        .map(|v| json!([v.lat(), v.lon()]))
                        .collect();
                    polygons.push(json!({
                        "inclusion": it.command == cmd::FENCE_POLYGON_VERTEX_INCLUSION,
                        "polygon": verts,
                        "version": 1,
                    }));
                    k += n;
                }
                _ => {
                    circles.push(json!({
                        "circle": {"center": [it.lat(), it.lon()], "radius": f64::from(it.params[0])},
                        "inclusion": it.command == cmd::FENCE_CIRCLE_INCLUSION,
                        "version": 1,
                    }));
                    k += 1;
                }
            }
        }
        let rally: Vec<Value> = self
            .rally
            .iter()
            .map(|r| json!([r.lat(), r.lon(), f64::from(r.z)]))
            .collect();
        let (cruise, hover) = self.speeds.unwrap_or((15.0, 5.0));
        let doc = json!({
            "fileType": "Plan",
            "groundStation": "t3d",
            "version": 1,
            "mission": {
                "cruiseSpeed": cruise,
                "hoverSpeed": hover,
                "firmwareType": 12,
                "vehicleType": 2,
                "globalPlanAltitudeMode": 1,
                "items": items,
                "plannedHomePosition": self.home.map(|h| json!([h.lat_deg, h.lon_deg, h.alt_m])),
                "version": 2,
            },
            "geoFence": {"circles": circles, "polygons": polygons, "version": 2},
            "rallyPoints": {"points": rally, "version": 2},
        });
        serde_json::to_string_pretty(&doc).unwrap_or_default()
    }

    /// Parses a `QGC WPL 110` file: line 0 after the header is home, the rest the mission.
    pub fn from_wpl(text: &str, file: impl AsRef<Path>) -> Result<Self, PlanError> {
        let file = file.as_ref();
        let err = |line: usize, reason: String| PlanError::Line {
            file: file.to_owned(),
            line,
            reason,
        };
        let mut lines = text.lines().enumerate();
        match lines.next() {
            Some((_, h)) if h.trim() == "QGC WPL 110" => {}
            Some((_, h)) => {
                return Err(err(
                    1,
                    format!("`{}`: expected the header `QGC WPL 110`", h.trim()),
                ));
            }
            None => return Err(err(1, "empty file".into())),
        }
        let mut plan = Plan::default();
        let mut expect = 0usize;
        for (n, line) in lines {
            let line_no = n + 1;
            let t = line.trim();
            if t.is_empty() {
                continue;
            }
            let f: Vec<&str> = t.split_whitespace().collect();
            if f.len() != 12 {
                return Err(err(line_no, format!("{} fields, expected 12", f.len())));
            }
            let int = |i: usize, what: &str| -> Result<i64, PlanError> {
                f[i].parse::<i64>()
                    .map_err(|_| err(line_no, format!("{what} `{}` is not an integer", f[i])))
            };
            let real = |i: usize, what: &str| -> Result<f64, PlanError> {
                f[i].parse::<f64>()
                    .map_err(|_| err(line_no, format!("{what} `{}` is not a number", f[i])))
            };
            let seq = int(0, "index")?;
            if seq != expect as i64 {
                return Err(err(line_no, format!("index {seq}, expected {expect}")));
            }
            expect += 1;
            let fr = int(2, "frame")?;
            let command = int(3, "command")?;
            if !(0..=255).contains(&fr) || !(0..=65535).contains(&command) {
                return Err(err(line_no, "frame or command out of range".into()));
            }
            let (fr, command) = (fr as u8, command as u16);
            let p = [
                real(4, "param 1")? as f32,
                real(5, "param 2")? as f32,
                real(6, "param 3")? as f32,
                real(7, "param 4")? as f32,
            ];
            let (x, y, z) = (real(8, "x")?, real(9, "y")?, real(10, "z")?);
            let autocontinue = int(11, "autocontinue")? != 0;
            if seq == 0 {
                plan.home = Some(GeoPoint {
                    lat_deg: x,
                    lon_deg: y,
                    alt_m: z,
                });
                continue;
            }
            let mut it = MissionItem::from_float_xy(command, fr, p, x, y, z as f32);
            it.autocontinue = autocontinue;
            if command == cmd::DO_JUMP {
                // Indices in the file count the home line; the vehicle's do not.
                it.params[0] -= 1.0;
            }
            plan.mission.push(it);
        }
        plan.validated(file)
    }

    /// Writes `QGC WPL 110` (home first: the planned home, or the origin when there is none).
    pub fn to_wpl(&self) -> String {
        let mut out = String::from("QGC WPL 110\n");
        let h = self.home.unwrap_or(GeoPoint {
            lat_deg: 0.0,
            lon_deg: 0.0,
            alt_m: 0.0,
        });
        out.push_str(&format!(
            "0\t1\t0\t16\t0\t0\t0\t0\t{:.8}\t{:.8}\t{:.3}\t1\n",
            h.lat_deg, h.lon_deg, h.alt_m
        ));
        for (i, it) in self.mission.iter().enumerate() {
            // As many decimals as the integer form holds: 7 (degrees), 4 (metres), none.
            let (x, y) = it.float_xy();
            let places = if frame::is_global(it.frame) {
                8
            } else if it.frame == frame::LOCAL_NED {
                4
            } else {
                0
            };
            let (x, y) = (format!("{x:.places$}"), format!("{y:.places$}"));
            let mut p = it.params;
            if it.command == cmd::DO_JUMP {
                p[0] += 1.0;
            }
            let f = |v: f32| {
                if v.is_finite() {
                    format!("{v}")
                } else {
                    "nan".to_owned()
                }
            };
            out.push_str(&format!(
                "{}\t0\t{}\t{}\t{}\t{}\t{}\t{}\t{x}\t{y}\t{}\t{}\n",
                i + 1,
                it.frame,
                it.command,
                f(p[0]),
                f(p[1]),
                f(p[2]),
                f(p[3]),
                f(it.z),
                u8::from(it.autocontinue)
            ));
        }
        out
    }
}

fn simple_item(
    v: &Value,
    path: &str,
    file: &Path,
) -> Result<(MissionItem, Option<u32>), PlanError> {
    let s: SimpleItemJson = serde_path_to_error::deserialize(v).map_err(|e| PlanError::Json {
        file: file.to_owned(),
        path: format!("{path}.{}", e.path()).replace("..", ""),
        reason: e.into_inner().to_string(),
    })?;
    let p = s.params.map(|v| v.unwrap_or(f64::NAN));
    let mut it = MissionItem::from_float_xy(
        s.command,
        s.frame,
        [p[0] as f32, p[1] as f32, p[2] as f32, p[3] as f32],
        p[4],
        p[5],
        p[6] as f32,
    );
    it.autocontinue = s.auto_continue;
    Ok((it, s.do_jump_id))
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct PlanJson {
    file_type: String,
    mission: MissionJson,
    #[serde(default)]
    geo_fence: Option<FenceJson>,
    #[serde(default)]
    rally_points: Option<RallyJson>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct MissionJson {
    items: Vec<Value>,
    #[serde(default)]
    planned_home_position: Option<[f64; 3]>,
    #[serde(default)]
    cruise_speed: Option<f64>,
    #[serde(default)]
    hover_speed: Option<f64>,
}

#[derive(Deserialize)]
struct SimpleItemJson {
    #[serde(rename = "autoContinue", default = "yes")]
    auto_continue: bool,
    command: u16,
    #[serde(rename = "doJumpId", default)]
    do_jump_id: Option<u32>,
    frame: u8,
    params: [Option<f64>; 7],
}

fn yes() -> bool {
    true
}

#[derive(Deserialize)]
struct FenceJson {
    #[serde(default)]
    polygons: Vec<PolygonJson>,
    #[serde(default)]
    circles: Vec<CircleJson>,
}

#[derive(Deserialize)]
struct PolygonJson {
    inclusion: bool,
    polygon: Vec<[f64; 2]>,
}

#[derive(Deserialize)]
struct CircleJson {
    inclusion: bool,
    circle: CircleShape,
}

#[derive(Deserialize)]
struct CircleShape {
    center: [f64; 2],
    radius: f64,
}

#[derive(Deserialize)]
struct RallyJson {
    #[serde(default)]
    points: Vec<[f64; 3]>,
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
