//! `t3d mission campaign` and `t3d mission merge` (issue 17): the sharding identity (three
//! shards merged are the unsharded campaign, to the byte), every example spec flown with a small
//! N, a run flown again alone from its command, the spec's refusals, `--shard auto`, and the CI
//! workflow and Kubernetes manifest of docs/campaigns.md checked as their engines read them.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::Command;

use t3_daemon::campaign::{self, Quiet, Shard, Spec};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("t3-campaign-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A short plan (take-off to 4 m, 8 m north, return and land: about 25 s flown) and a spec that
/// disperses everything a run can draw but the faults.
fn hop_spec(dir: &Path, runs: u64) -> PathBuf {
    std::fs::write(
        dir.join("hop.waypoints"),
        "QGC WPL 110\n\
         0\t1\t0\t16\t0\t0\t0\t0\t47.39774200\t8.54559400\t488.000\t1\n\
         1\t0\t3\t22\t0\t0\t0\t0\t47.39774200\t8.54559400\t4\t1\n\
         2\t0\t3\t16\t0\t1\t0\tnan\t47.39781395\t8.54559400\t4\t1\n\
         3\t0\t2\t20\t0\t0\t0\t0\t0\t0\t0\t1\n",
    )
    .unwrap();
    // Not NAME.toml beside the plan: that would be read as the plan's criteria.
    let spec = dir.join("campaign.toml");
    std::fs::write(
        &spec,
        format!(
            "plans = [\"hop.waypoints\"]\nruns = {runs}\nseed = 42\n\n[dispersion]\n\
             wind_speed_m_s = [0.0, 4.0]\nwind_from_deg = [0.0, 360.0]\ngust_m_s = [0.0, 0.8]\n\
             tgp_mass_kg = [0.95, 1.05]\nfp_mass_kg = [1.14, 1.26]\nfp_cg_x_m = [-0.01, 0.01]\n\
             accel_bias_m_s2 = [0.0, 0.05]\ngyro_bias_rad_s = [0.0, 0.003]\n\
             battery = [0.7, 1.0]\ngnss = [\"rtk\", \"standard\"]\n\
             servo_mode = [\"torque\", \"position\"]\n"
        ),
    )
    .unwrap();
    spec
}

fn sorted_lines(path: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    v.sort();
    v
}

#[test]
fn three_shards_merged_are_the_unsharded_campaign_to_the_byte() {
    let dir = scratch("identity");
    let spec = Spec::load(&hop_spec(&dir, 60)).unwrap();
    let whole = campaign::fly(&spec, &Shard::whole(), &dir.join("whole"), &Quiet).unwrap();
    assert_eq!(whole.records.len(), 60);
    let mut shard_dirs = Vec::new();
    for k in 0..3 {
        let d = dir.join(format!("shard{k}"));
        let shard = Shard::parse(&format!("{k}/3")).unwrap();
        let o = campaign::fly(&spec, &shard, &d, &Quiet).unwrap();
        assert_eq!(o.records.len(), 20);
        assert!(o.records.iter().all(|r| r.index % 3 == k));
        shard_dirs.push(d);
    }
    // Merged in another order than the shards' numbers: the result does not depend on it.
    shard_dirs.reverse();
    let merged = campaign::merge(&shard_dirs, &dir.join("merged")).unwrap();
    let whole_lines = sorted_lines(&dir.join("whole/runs.jsonl"));
    assert_eq!(whole_lines.len(), 60);
    assert_eq!(whole_lines, sorted_lines(&dir.join("merged/runs.jsonl")));
    for f in ["summary.json", "report/index.md", "report/landing.svg"] {
        let (a, b) = (
            std::fs::read_to_string(dir.join("whole").join(f)).unwrap(),
            std::fs::read_to_string(dir.join("merged").join(f)).unwrap(),
        );
        if let Some((n, (x, y))) = a
            .lines()
            .zip(b.lines())
            .enumerate()
            .find(|(_, (x, y))| x != y)
        {
            panic!("{f} differs at line {}: {x:?} vs {y:?}", n + 1);
        }
        assert_eq!(a.len(), b.len(), "{f}: lengths differ");
    }
    assert_eq!(
        campaign::junit("hop", &whole.records),
        campaign::junit("hop", &merged.records)
    );
    // The campaign flew what it drew: every run has its own seed and its draw in the ranges,
    // both GNSS grades and both servo modes came up, and the figures are a real flight's.
    let s = &whole.summary;
    let seeds: std::collections::BTreeSet<u64> = whole.records.iter().map(|r| r.seed).collect();
    assert_eq!(seeds.len(), 60);
    for r in &whole.records {
        let num = |k: &str| match r.draw.iter().find(|(key, _)| key == k) {
            Some((_, campaign::Value::Num(x))) => *x,
            other => panic!("run {}: {k} not drawn: {other:?}", r.index),
        };
        assert!((0.0..=4.0).contains(&num("wind_speed_m_s")));
        assert!((1.14..=1.26).contains(&num("fp_mass_kg")));
        assert!((-0.01..=0.01).contains(&num("fp_cg_x_m")));
        assert!((0.7..=1.0).contains(&num("battery")));
    }
    for key in ["gnss", "servo_mode"] {
        let values = s["by_variable"][key]["values"].as_object().unwrap();
        assert_eq!(values.len(), 2, "{key}: {values:?}");
    }
    let passed = s["passed"].as_u64().unwrap();
    println!(
        "hop campaign: {passed}/60 passed, track error p50 {} p95 {}, landing CEP {} m",
        s["metrics"]["max_track_error_m"]["p50"],
        s["metrics"]["max_track_error_m"]["p95"],
        s["landing"]["cep_m"]
    );
    assert!(passed >= 54, "{passed}/60 passed: {:#}", s["failures"]);
    let ci = s["pass_rate_ci95"].as_array().unwrap();
    let rate = s["pass_rate"].as_f64().unwrap();
    assert!(ci[0].as_f64().unwrap() <= rate && rate <= ci[1].as_f64().unwrap());
    let p95 = s["metrics"]["max_track_error_m"]["p95"].as_f64().unwrap();
    assert!(p95 > 0.05 && p95 < 3.0, "track error p95 {p95} m");
    assert!(s["landing"]["cep_m"].as_f64().unwrap() < 1.0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_merge_refuses_missing_runs_and_another_campaign() {
    let dir = scratch("refuse");
    let spec_path = hop_spec(&dir, 4);
    let spec = Spec::load(&spec_path).unwrap();
    let a = dir.join("a");
    campaign::fly(&spec, &Shard::parse("0/2").unwrap(), &a, &Quiet).unwrap();
    let e = campaign::merge(std::slice::from_ref(&a), &dir.join("m")).unwrap_err();
    assert!(e.to_string().contains("2 of the campaign's 4 runs"), "{e}");
    let mut other = Spec::load(&spec_path).unwrap();
    other.file.seed = 43;
    let b = dir.join("b");
    campaign::fly(&other, &Shard::parse("1/2").unwrap(), &b, &Quiet).unwrap();
    let e = campaign::merge(&[a, b], &dir.join("m")).unwrap_err();
    assert!(e.to_string().contains("another campaign"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_example_spec_flies_with_a_small_n() {
    for (name, runs) in [
        ("survey-wind.toml", 2),
        ("failsafes.toml", 8),
        ("landings.toml", 12),
        ("imu-faults.toml", 10),
        ("mass-cg.toml", 4),
        ("square-wind-imu.toml", 4),
    ] {
        let dir = scratch(name);
        let mut spec = Spec::load(&root().join("examples/campaigns").join(name)).unwrap();
        spec.file.runs = runs;
        let o = campaign::fly(&spec, &Shard::whole(), &dir, &Quiet).unwrap();
        let s = &o.summary;
        println!(
            "{name}: {}/{runs} passed, track error max {}, failures {:#}",
            s["passed"], s["metrics"]["max_track_error_m"]["max"], s["failures"]
        );
        assert_eq!(o.records.len() as u64, runs);
        let crashed: Vec<u64> = o
            .records
            .iter()
            .filter(|r| r.metrics.as_ref().is_some_and(|m| m.crashed))
            .map(|r| r.index)
            .collect();
        assert_eq!(s["crashed"], serde_json::json!(crashed), "{name}");
        assert!(
            o.records.iter().all(|r| r.metrics.is_some()),
            "{name}: a run not flown"
        );
        for f in [
            "summary.json",
            "runs.jsonl",
            "campaign.json",
            "report/index.md",
            "report/landing.svg",
        ] {
            let len = std::fs::metadata(dir.join(f)).map(|m| m.len()).unwrap_or(0);
            assert!(len > 100, "{name}: {f} is {len} bytes");
        }
        let index = std::fs::read_to_string(dir.join("report/index.md")).unwrap();
        for img in index
            .split("](")
            .skip(1)
            .filter_map(|s| s.split(')').next())
        {
            assert!(
                dir.join("report").join(img).is_file(),
                "{name}: {img} is linked, not written"
            );
        }
        if name == "failsafes.toml" {
            // Each drawn fault's failsafe fired (the run is judged on it), none without one.
            for r in &o.records {
                let fault = r.draw.iter().find(|(k, _)| k == "fault").map(|(_, v)| v);
                let fired = &r.metrics.as_ref().unwrap().failsafes;
                match fault {
                    Some(campaign::Value::Text(f)) if f != "none" => {
                        assert!(
                            !fired.is_empty() || r.passed,
                            "run {}: {f}: no failsafe",
                            r.index
                        )
                    }
                    _ => assert!(
                        fired.is_empty(),
                        "run {}: failsafes {fired:?} without a fault",
                        r.index
                    ),
                }
            }
        }
        if name == "mass-cg.toml" {
            assert_eq!(s["passed"], runs, "{:#}", s["failures"]);
        }
        if matches!(name, "landings.toml" | "failsafes.toml" | "imu-faults.toml") {
            // Each failsafe landing ends upright (before the landing fixes of 2026-12-24, 3 of
            // the landings campaign's first 12 runs tipped over at the touchdown).
            assert_eq!(s["passed"], runs, "{name}: {:#}", s["failures"]);
            assert!(crashed.is_empty(), "{name}: runs {crashed:?} tipped over");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

fn t3d(args: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_t3d"));
    c.args(args).current_dir(root());
    for v in [
        "T3_SHARD_INDEX",
        "T3_SHARD_COUNT",
        "CI_NODE_INDEX",
        "CI_NODE_TOTAL",
        "JOB_COMPLETION_INDEX",
        "JOB_COMPLETIONS",
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_COUNT",
    ] {
        c.env_remove(v);
    }
    c.envs(env.iter().copied());
    c.output().unwrap()
}

#[test]
fn the_cli_shards_by_the_engines_variables_and_a_run_flies_again_from_its_command() {
    let dir = scratch("cli");
    let spec = hop_spec(&dir, 3);
    let out = dir.join("k8s");
    let junit = dir.join("junit.xml");
    let o = t3d(
        &[
            "mission",
            "campaign",
            spec.to_str().unwrap(),
            "--shard",
            "auto",
            "--out",
            out.to_str().unwrap(),
            "--json",
            "--junit",
            junit.to_str().unwrap(),
        ],
        &[("JOB_COMPLETION_INDEX", "1"), ("JOB_COMPLETIONS", "2")],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("shard 1/2 from Kubernetes Indexed Job"),
        "{stderr}"
    );
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // Runs 0..3 in two shards: this one has run 1 only.
    assert_eq!(summary["runs"], 1);
    let x = std::fs::read_to_string(&junit).unwrap();
    assert_eq!(x.matches("<testcase ").count(), 1);
    assert!(x.contains("run 00001 hop.waypoints"), "{x}");
    assert_eq!(
        o.status.code(),
        Some(if summary["failed"] == 0 { 0 } else { 1 })
    );

    // Its command, as the record gives it, flies the same flight alone.
    let line = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
    let rec: serde_json::Value = serde_json::from_str(line.lines().next().unwrap()).unwrap();
    let cmd = rec["command"].as_str().unwrap();
    let args: Vec<&str> = cmd.split_whitespace().skip(1).chain(["--json"]).collect();
    let again = t3d(&args, &[]);
    let r: serde_json::Value = serde_json::from_slice(&again.stdout)
        .unwrap_or_else(|e| panic!("{cmd}: {e}: {}", String::from_utf8_lossy(&again.stderr)));
    for key in ["max_track_error_m", "energy_wh", "max_fuselage_tilt_deg"] {
        assert_eq!(r[key], rec["metrics"][key], "{key}: `{cmd}`");
    }
    assert_eq!(r["passed"], rec["passed"]);

    // Refusals: exit 2 and the reason.
    std::fs::write(
        dir.join("bad.toml"),
        "plans = [\"hop.waypoints\"]\nruns = 2\nseed = 1\n[dispersion]\nwind_sped_m_s = [0, 3]\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("range.toml"),
        "plans = [\"hop.waypoints\"]\nruns = 2\nseed = 1\n[dispersion]\nfp_mass_kg = [3.0, 9.0]\n",
    )
    .unwrap();
    for (file, shard, env, want) in [
        ("bad.toml", "0/1", &[][..], "wind_sped_m_s"),
        ("range.toml", "0/1", &[][..], "FP mass"),
        ("campaign.toml", "auto", &[][..], "no shard variables"),
        ("campaign.toml", "2/2", &[][..], "0 <= K < N"),
        (
            "campaign.toml",
            "auto",
            &[
                ("SLURM_ARRAY_TASK_ID", "3"),
                ("SLURM_ARRAY_TASK_COUNT", "3"),
            ][..],
            "shard 3 of 3",
        ),
    ] {
        let o = t3d(
            &[
                "mission",
                "campaign",
                dir.join(file).to_str().unwrap(),
                "--shard",
                shard,
                "--out",
                dir.join("x").to_str().unwrap(),
            ],
            env,
        );
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{file} {shard}: {stderr}");
        assert!(stderr.contains(want), "{file} {shard}: {stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn yaml(path: &Path) -> yaml_rust2::Yaml {
    let text = std::fs::read_to_string(path).unwrap();
    let mut docs = yaml_rust2::YamlLoader::load_from_str(&text)
        .unwrap_or_else(|e| panic!("{}: not YAML: {e}", path.display()));
    assert_eq!(docs.len(), 1, "{}: one document", path.display());
    docs.remove(0)
}

#[test]
fn the_docs_workflow_and_manifest_are_what_their_engines_require() {
    let docs = std::fs::read_to_string(root().join("docs/campaigns.md")).unwrap();
    let dir = root().join("examples/campaigns");

    // GitHub Actions: a matrix of shards that upload their folders, a merge job that needs
    // them and downloads them.
    let wf_path = dir.join("github-actions.yml");
    let wf_text = std::fs::read_to_string(&wf_path).unwrap();
    assert!(
        docs.contains(wf_text.trim()),
        "docs/campaigns.md does not show {}",
        wf_path.display()
    );
    let wf = yaml(&wf_path);
    assert!(!wf["on"].is_badvalue(), "no `on`");
    let jobs = wf["jobs"].as_hash().expect("jobs");
    assert!(jobs.len() >= 2);
    for (name, job) in jobs {
        assert!(job["runs-on"].as_str().is_some(), "{name:?}: no runs-on");
        assert!(
            job["steps"].as_vec().is_some_and(|s| !s.is_empty()),
            "{name:?}: no steps"
        );
        for step in job["steps"].as_vec().unwrap() {
            assert!(
                step["uses"].as_str().is_some() || step["run"].as_str().is_some(),
                "{name:?}: a step without uses or run"
            );
        }
    }
    let shards = &wf["jobs"]["shard"];
    let matrix = shards["strategy"]["matrix"]["shard"]
        .as_vec()
        .expect("a matrix of shards");
    let run_text: String = shards["steps"]
        .as_vec()
        .unwrap()
        .iter()
        .filter_map(|s| s["run"].as_str())
        .collect();
    assert!(run_text.contains("--shard"), "{run_text}");
    let env = &shards["env"];
    assert!(env["T3_SHARD_INDEX"].as_str().is_some() && env["T3_SHARD_COUNT"].as_str().is_some());
    assert!(matrix.len() >= 2);
    let merge = &wf["jobs"]["merge"];
    assert_eq!(merge["needs"].as_str(), Some("shard"));
    let merge_text: String = merge["steps"]
        .as_vec()
        .unwrap()
        .iter()
        .map(|s| {
            format!(
                "{} {}",
                s["uses"].as_str().unwrap_or(""),
                s["run"].as_str().unwrap_or("")
            )
        })
        .collect();
    assert!(
        merge_text.contains("actions/download-artifact")
            && merge_text.contains("t3d mission merge")
    );
    assert!(run_text.contains("mission campaign"));

    // Kubernetes: an Indexed Job whose pods are told the completions count.
    let k_path = dir.join("k8s-indexed-job.yaml");
    let k_text = std::fs::read_to_string(&k_path).unwrap();
    assert!(
        docs.contains(k_text.trim()),
        "docs/campaigns.md does not show {}",
        k_path.display()
    );
    let k = yaml(&k_path);
    assert_eq!(k["apiVersion"].as_str(), Some("batch/v1"));
    assert_eq!(k["kind"].as_str(), Some("Job"));
    assert!(k["metadata"]["name"].as_str().is_some());
    let spec = &k["spec"];
    assert_eq!(spec["completionMode"].as_str(), Some("Indexed"));
    let completions = spec["completions"].as_i64().expect("completions");
    assert!(
        spec["parallelism"]
            .as_i64()
            .is_some_and(|p| p >= 1 && p <= completions)
    );
    let pod = &spec["template"]["spec"];
    assert!(matches!(
        pod["restartPolicy"].as_str(),
        Some("Never" | "OnFailure")
    ));
    let c = &pod["containers"][0];
    assert!(c["name"].as_str().is_some() && c["image"].as_str().is_some());
    let args: Vec<&str> = c["command"]
        .as_vec()
        .into_iter()
        .chain(c["args"].as_vec())
        .flatten()
        .filter_map(|a| a.as_str())
        .collect();
    assert!(
        args.windows(2).any(|w| w == ["--shard", "auto"]),
        "{args:?}"
    );
    let env: Vec<(&str, String)> = c["env"]
        .as_vec()
        .expect("env")
        .iter()
        .map(|e| {
            (
                e["name"].as_str().unwrap_or(""),
                e["value"].as_str().map(str::to_string).unwrap_or_default(),
            )
        })
        .collect();
    assert!(
        env.contains(&("JOB_COMPLETIONS", completions.to_string())),
        "{env:?}"
    );
}
