//! `skyisles scenario`, `skyisles evaluate` and `skyisles plot`, and their input errors.

use skyisles_tests::{Sandbox, run, straight_solution_json};

#[test]
fn scenario_show_prints_a_file_that_checks_back() {
    let sb = Sandbox::new();
    for preset in ["seed", "zeng-physical"] {
        let shown = run(sb.skyisles().args(["scenario", "show", "--preset", preset])).expect_code(0);
        assert!(shown.stdout.contains("# P_WPT"), "{}", shown.stdout);
        let file = sb.write(&format!("{preset}.toml"), &shown.stdout);
        let checked = run(sb.skyisles().args(["scenario", "check", "--scenario"]).arg(&file));
        assert_eq!(checked.code, Some(if preset == "seed" { 0 } else { 1 }), "{}", checked.stdout);
    }
}

#[test]
fn scenario_check_diagnoses_zeng_physical_with_numbers() {
    let sb = Sandbox::new();
    run(sb.skyisles().args(["scenario", "check"])).expect_code(0).stdout_has(&["N = 40", "no impossibility"]);
    run(sb.skyisles().args(["scenario", "check", "--preset", "zeng-physical"])).expect_code(1).stdout_has(&[
        "energy can never balance",
        "125.991 W",
        "power.p_wpt_w would have to be at least",
    ]);
    run(sb.skyisles().args(["scenario", "check", "--set", "geometry.v_max_mps=0.1"]))
        .expect_code(1)
        .stdout_has(&["unreachable"]);
}

#[test]
fn set_overrides_parse_units_and_every_problem_is_named() {
    let sb = Sandbox::new();
    run(sb.skyisles().args(["scenario", "check", "--set", "power.p_wpt_w=\"30 dBW\""]))
        .expect_code(0)
        .stdout_has(&["P_WPT = 1000"]);
    run(sb.skyisles().args([
        "scenario",
        "check",
        "--set",
        "power.p_wpt_w=\"30 dBx\"",
        "--set",
        "time.slot_s=-1",
        "--set",
        "power.bogus=1",
        "--set",
        "channel.doppler=bessel",
    ]))
    .expect_code(2)
    .stderr_has(&[
        "power.p_wpt_w",
        "unknown power unit",
        "time.slot_s",
        "must be positive",
        "power.bogus",
        "unknown key",
        "channel.doppler",
    ]);
}

#[test]
fn bad_scenario_files_exit_2_naming_file_and_key() {
    let sb = Sandbox::new();
    let f = sb.write("bad.toml", "[power]\np_s_w = -1\n[geometry]\nend = [30, 10]\n");
    run(sb.skyisles().args(["scenario", "check", "--scenario"]).arg(&f)).expect_code(2).stderr_has(&[
        "bad.toml",
        "power.p_s_w",
        "must not be negative",
        "geometry.end",
        "outside the area",
    ]);
    let f = sb.write("broken.toml", "[power\n");
    run(sb.skyisles().args(["scenario", "check", "--scenario"]).arg(&f))
        .expect_code(2)
        .stderr_has(&["broken.toml", "not valid TOML"]);
    run(sb.skyisles().args(["scenario", "check", "--scenario", "missing.toml"]))
        .expect_code(2)
        .stderr_has(&["missing.toml", "cannot read"]);
    run(sb.skyisles().args(["scenario", "check", "--preset", "mars"]))
        .expect_code(2)
        .stderr_has(&["unknown preset `mars`"]);
    run(sb.skyisles().args(["scenario", "check", "--preset", "seed", "--scenario", "x.toml"])).expect_code(2);
    run(sb.skyisles().args(["scenario", "check", "--frobnicate"])).expect_code(2);
}

#[test]
fn evaluate_prints_a_summary_and_the_json_report() {
    let sb = Sandbox::new();
    let sol = sb.write("straight.json", &straight_solution_json(40, 0.5));
    run(sb.skyisles().arg("evaluate").arg("--solution").arg(&sol)).expect_code(0).stdout_has(&[
        "delivered:",
        "feasible",
        "relay",
        "demand",
        "energy",
        "speed",
        "slot",
    ]);
    let json = run(sb.skyisles().arg("evaluate").arg("--json").arg("--solution").arg(&sol)).expect_code(0);
    let report: serde_json::Value = serde_json::from_str(&json.stdout).expect("JSON report");
    assert_eq!(report["feasible"], true);
    let bits = report["delivered_bits"].as_f64().unwrap();
    let per_slot: f64 = report["slots"]["bits_d"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).sum();
    assert!((bits - per_slot).abs() < 1e-6 * bits);
    for key in [
        "speed_mps",
        "d_su_m",
        "d_du_m",
        "zeta",
        "rate_u_bps",
        "rate_d_bps",
        "bits_d",
        "e_harvest_j",
        "e_fly_j",
        "e_back_j",
        "e_cache_j",
    ] {
        assert_eq!(report["slots"][key].as_array().map(Vec::len), Some(40), "slots.{key}");
    }
    for key in ["relay", "demand", "energy", "speed"] {
        assert!(report["slack"][key].is_f64(), "slack.{key}");
    }
    // Halving the power of the charger lowers the harvest but keeps the bits.
    let low =
        run(sb.skyisles().args(["evaluate", "--json", "--set", "power.p_wpt_w=\"37 dBW\"", "--solution"]).arg(&sol))
            .expect_code(0);
    let low: serde_json::Value = serde_json::from_str(&low.stdout).unwrap();
    assert_eq!(low["delivered_bits"], report["delivered_bits"]);
    assert!(low["totals"]["e_harvest_j"].as_f64().unwrap() < report["totals"]["e_harvest_j"].as_f64().unwrap());
}

#[test]
fn bad_solution_files_exit_2_with_the_reason() {
    let sb = Sandbox::new();
    let good: serde_json::Value = serde_json::from_str(&straight_solution_json(40, 0.5)).unwrap();
    let cases: Vec<(&str, String, &str)> = vec![
        ("syntax.json", "{\"waypoints\": [".to_string(), "not a valid solution file"),
        ("short.json", straight_solution_json(10, 0.5), "the scenario needs 41"),
        (
            "delta.json",
            {
                let mut v = good.clone();
                v["delta"][3] = 1.5.into();
                v.to_string()
            },
            "delta[3]: 1.5 lies outside [0, 1]",
        ),
        (
            "end.json",
            {
                let mut v = good.clone();
                v["waypoints"][40] = serde_json::json!([19.0, 10.0]);
                v.to_string()
            },
            "is not the scenario's end",
        ),
        (
            "area.json",
            {
                let mut v = good.clone();
                v["waypoints"][7] = serde_json::json!([3.0, 12.0]);
                v.to_string()
            },
            "waypoints[7]: (3, 12) lies outside the area",
        ),
        ("huge.json", good.to_string().replacen("0.5", "1e999", 1), "not a valid solution file"),
        (
            "extra.json",
            {
                let mut v = good.clone();
                v["speed"] = 3.into();
                v.to_string()
            },
            "unknown field",
        ),
    ];
    for (name, text, reason) in cases {
        let f = sb.write(name, &text);
        run(sb.skyisles().arg("evaluate").arg("--solution").arg(&f)).expect_code(2).stderr_has(&[name, reason]);
    }
}

/// `skyisles plot` once drew 200001 waypoints for a scenario with N = 40: a run's
/// result.json is input like a solution file, checked against its scenario by the same
/// check as `skyisles evaluate`, exit 2 naming the field, and nothing is drawn.
#[test]
fn plot_checks_the_solution_against_the_scenario_as_evaluate_does() {
    let sb = Sandbox::new();
    let dir = sb.tiny_run("tiny");
    let result_path = dir.join("result.json");
    let good: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&result_path).unwrap()).unwrap();
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut result = good.clone();
        f(&mut result);
        result
    };
    let cases: Vec<(&str, serde_json::Value, Vec<&str>)> = vec![
        (
            "too-many-waypoints",
            edit(&|r| {
                let first = r["solution"]["waypoints"][0].clone();
                r["solution"]["waypoints"] = serde_json::Value::Array(vec![first; 2001]);
            }),
            vec!["result.json: solution: waypoints: has 2001 entries, the scenario needs 41 (N = 40)"],
        ),
        (
            "delta",
            edit(&|r| r["solution"]["delta"][5] = 7.0.into()),
            vec!["result.json: solution: delta[5]: 7 lies outside [0, 1]"],
        ),
        (
            "scenario",
            edit(&|r| r["scenario"]["time"]["slot_s"] = (-1.0).into()),
            vec!["result.json: scenario: time.slot_s", "must be positive"],
        ),
    ];
    for (name, result, fragments) in cases {
        let run_dir = sb.path().join(name);
        std::fs::create_dir(&run_dir).unwrap();
        std::fs::write(run_dir.join("result.json"), result.to_string()).unwrap();
        let done = sb.run_bounded(sb.skyisles().arg("plot").arg(&run_dir));
        assert_eq!(done.code, Some(2), "{name}: stderr:\n{}", done.stderr);
        for f in fragments {
            assert!(done.stderr.contains(f), "{name}: stderr lacks {f:?}:\n{}", done.stderr);
        }
        assert!(!run_dir.join("trajectory.svg").exists(), "{name}: a refused plot draws nothing");
    }
    // The run as written plots.
    run(sb.skyisles().arg("plot").arg(&dir)).expect_code(0);
    assert!(dir.join("trajectory.svg").is_file());
}
