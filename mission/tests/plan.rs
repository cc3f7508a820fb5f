//! Plan files: the examples load, `.plan` and `QGC WPL 110` round-trip, complex items are read as
//! their generated waypoints, DO_JUMP targets map between doJumpId/file index and item index, and
//! errors name the JSON path or the line.

use std::path::PathBuf;

use t3_mission::{Plan, PlanError, cmd};

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/missions")
        .join(name)
}

#[test]
fn the_examples_load() {
    let square = Plan::load(example("square.plan")).unwrap();
    assert_eq!(square.mission.len(), 7);
    assert_eq!(square.mission[0].command, cmd::NAV_TAKEOFF);
    assert_eq!(square.mission[6].command, cmd::NAV_RETURN_TO_LAUNCH);
    assert_eq!(square.fence.len(), 5, "a 4-vertex polygon and a circle");
    assert_eq!(square.rally.len(), 1);
    let home = square.home.unwrap();
    assert!((home.lat_deg - 47.397742).abs() < 1e-9 && (home.alt_m - 488.0).abs() < 1e-9);

    let survey = Plan::load(example("survey.plan")).unwrap();
    // Take-off, the survey's 8 generated waypoints, land.
    assert_eq!(survey.mission.len(), 10);
    assert!(
        survey.mission[1..9]
            .iter()
            .all(|i| i.command == cmd::NAV_WAYPOINT)
    );

    let jump = Plan::load(example("jump-loop.waypoints")).unwrap();
    assert_eq!(jump.mission.len(), 5, "the home line is not an item");
    let j = &jump.mission[3];
    assert_eq!(j.command, cmd::DO_JUMP);
    assert_eq!(j.params[0], 1.0, "file index 2 is item 1");
    assert_eq!(j.params[1], 2.0, "repeat count");

    Plan::load(example("posture.plan")).unwrap();
    Plan::load(example("fence-violation.plan")).unwrap();
}

#[test]
fn plan_and_wpl_round_trip() {
    for name in [
        "square.plan",
        "survey.plan",
        "posture.plan",
        "fence-violation.plan",
    ] {
        let a = Plan::load(example(name)).unwrap();
        let b = Plan::from_plan_json(&a.to_plan_json(), name).unwrap();
        assert_eq!(a, b, "{name} through .plan");
        let c = Plan::from_wpl(&a.to_wpl(), name).unwrap();
        assert_eq!(a.mission, c.mission, "{name} through QGC WPL 110");
        let (ha, hc) = (a.home.unwrap(), c.home.unwrap());
        assert!((ha.lat_deg - hc.lat_deg).abs() < 1e-8 && (ha.alt_m - hc.alt_m).abs() < 1e-3);
    }
    let a = Plan::load(example("jump-loop.waypoints")).unwrap();
    let b = Plan::from_wpl(&a.to_wpl(), "x.waypoints").unwrap();
    assert_eq!(a, b);
    let c = Plan::from_plan_json(&a.to_plan_json(), "x.plan").unwrap();
    assert_eq!(a.mission, c.mission, "DO_JUMP through doJumpId");
}

fn plan_error(text: &str) -> String {
    match Plan::from_plan_json(text, "bad.plan") {
        Err(e) => e.to_string(),
        Ok(p) => panic!("accepted {p:?}"),
    }
}

#[test]
fn errors_name_the_path_or_the_line() {
    let base = std::fs::read_to_string(example("square.plan")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&base).unwrap();
    v["mission"]["items"][2]["params"] = serde_json::json!([0, 1, 0]);
    let e = plan_error(&v.to_string());
    assert!(e.starts_with("bad.plan: mission.items[2].params"), "{e}");

    let mut v: serde_json::Value = serde_json::from_str(&base).unwrap();
    v["mission"]["items"][3]["command"] = serde_json::json!(31999);
    let e = plan_error(&v.to_string());
    assert!(e.contains("mission item 3") && e.contains("31999"), "{e}");

    let mut v: serde_json::Value = serde_json::from_str(&base).unwrap();
    v["mission"]["items"][1] =
        serde_json::json!({"type": "ComplexItem", "complexItemType": "StructureScan"});
    let e = plan_error(&v.to_string());
    assert!(
        e.contains("mission.items[1]") && e.contains("StructureScan"),
        "{e}"
    );

    let mut v: serde_json::Value = serde_json::from_str(&base).unwrap();
    v["fileType"] = serde_json::json!("Mission");
    assert!(plan_error(&v.to_string()).contains("fileType"));

    let mut v: serde_json::Value = serde_json::from_str(&base).unwrap();
    v["geoFence"]["polygons"][0]["polygon"] = serde_json::json!([[47.3, 8.5], [47.4, 8.5]]);
    assert!(plan_error(&v.to_string()).contains("geoFence.polygons[0].polygon"));

    let e = plan_error("{ not json");
    assert!(e.contains("line 1"), "{e}");

    let wpl = |text: &str| match Plan::from_wpl(text, "bad.waypoints") {
        Err(e @ PlanError::Line { .. }) => e.to_string(),
        other => panic!("{other:?}"),
    };
    assert!(wpl("QGC WPL 100\n").contains("line 1"));
    let good = std::fs::read_to_string(example("jump-loop.waypoints")).unwrap();
    let mut lines: Vec<String> = good.lines().map(str::to_owned).collect();
    lines[3] = lines[3].replace("\t16\t", "\tsixteen\t");
    let e = wpl(&lines.join("\n"));
    assert!(e.contains("line 4") && e.contains("sixteen"), "{e}");
    let mut lines: Vec<String> = good.lines().map(str::to_owned).collect();
    lines[2] = "7\t0\t3\t16\t0\t0\t0\t0\t47.39\t8.54\t6\t1".into();
    assert!(wpl(&lines.join("\n")).contains("index 7, expected 1"));
}
