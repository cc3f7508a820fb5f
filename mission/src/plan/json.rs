//! QGroundControl's `.plan` (JSON: mission, geoFence, rallyPoints, the planned home), read
//! through `serde_json` values (so complex items can be flattened) and written.

use super::*;

impl Plan {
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
