//! `skyisles scenario`, `skyisles evaluate` and `skyisles plot`, and their input errors.

use crate::support::{Sandbox, run, straight_solution_json};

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

/// Keep-out zones end to end: zones that wall the end off are diagnosed impossible, a
/// way around them longer than the flight allows is named with both lengths, a start
/// inside a zone is refused naming it, a straight plan through a zone is infeasible for
/// `evaluate` (which names the zone's clearance), and a run's answer keeps out of it.
#[test]
fn keep_out_zones_are_diagnosed_evaluated_and_kept_out_of() {
    let sb = Sandbox::new();
    let wall = "geometry.keep_out=[{center=[18,10],radius_m=1.5},{center=[20,8],radius_m=1.5},{center=[18.5,8.5],radius_m=1.5}]";
    run(sb.skyisles().args(["scenario", "check", "--set", wall])).expect_code(1).stdout_has(&["wall the end off"]);
    let long = ["--set", "geometry.keep_out=[{center=[10,7],radius_m=4}]", "--set", "time.flight_s=1"];
    run(sb.skyisles().args(["scenario", "check"]).args(long))
        .expect_code(1)
        .stdout_has(&["out of reach around the keep-out zones", "allows only 20.000 m"]);
    run(sb.skyisles().args(["scenario", "check", "--set", "geometry.keep_out=[{center=[1,9],radius_m=2}]"]))
        .expect_code(2)
        .stderr_has(&["geometry.keep_out[0]", "the start (0, 10) lies inside"]);
    let zone = "geometry.keep_out=[{center=[10,9],radius_m=1.5}]";
    let sol = sb.write("straight.json", &straight_solution_json(40, 0.5));
    run(sb.skyisles().args(["evaluate", "--set", zone, "--solution"]).arg(&sol)).expect_code(0).stdout_has(&[
        "INFEASIBLE",
        "keep-out",
        "VIOLATED",
        "keep-out zone 0: smallest clearance -0.500000 m",
    ]);
    run(sb.skyisles().args(["evaluate", "--solution"]).arg(&sol)).expect_code(0).stdout_has(&["(feasible"]);
    run(sb.skyisles().args(["run", "--set", zone, "--out", "z"]).args(TINY_RUN)).expect_code(0);
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sb.path().join("z/result.json")).unwrap()).unwrap();
    assert_eq!(result["feasible"], true, "{}", result["report"]["slack"]);
    assert!(result["report"]["slack"]["keep_out"].as_f64().unwrap() >= 0.0, "{}", result["report"]["slack"]);
    run(sb.skyisles().args(["evaluate", "--solution", "z"])).expect_code(0).stdout_has(&["keep-out zone 0"]);
}

/// One GA island of 8 for 5 generations, quietly.
const TINY_RUN: [&str; 7] = ["--islands", "ga:1", "--population", "8", "--max-generations", "5", "--quiet"];

/// A run of a scenario the diagnosis proves impossible says so before it searches (the
/// warning is the first line it prints, even with --quiet), then finds the least
/// violating plan; a scenario bandwidth_hz = 1e308 overflows is refused naming the key.
#[test]
fn a_run_says_first_what_the_diagnosis_proves_and_overflows_are_refused() {
    let sb = Sandbox::new();
    let id = crate::support::run_id("impossible");
    let out = run(sb
        .skyisles()
        .args(["run", "--run-id", &id, "--out", "out", "--no-polish", "--set", "power.p_wpt_w=0 dBW"])
        .args(TINY_RUN))
    .expect_code(0);
    let first = out.stderr.lines().next().unwrap_or_default();
    assert!(first.contains("proved before any search") && first.contains("energy can never balance"), "{}", out.stderr);
    run(sb.skyisles().args(["scenario", "check", "--set", "channel.bandwidth_hz=1e308"]))
        .expect_code(2)
        .stderr_has(&["channel.bandwidth_hz", "overflow"]);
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

/// Runs `skyisles evaluate --genomes - <args>` in `sb` with `input` on stdin.
fn evaluate_genomes(sb: &Sandbox, args: &[&str], input: &str) -> crate::support::Finished {
    use std::io::Write;
    let mut child = sb
        .skyisles()
        .args(["evaluate", "--genomes", "-"])
        .args(args)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    child.stdin.take().expect("stdin").write_all(input.as_bytes()).expect("write genomes");
    let out = child.wait_with_output().expect("wait");
    let f = crate::support::Finished {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    };
    assert!(!f.stderr.contains("panicked"), "the program panicked:\n{}", f.stderr);
    f
}

/// The scenario's `--genome-info`: (N, genome length, straight genome).
fn genome_info(sb: &Sandbox, set: &[&str]) -> (u64, u64, Vec<f64>) {
    let info = run(sb.skyisles().args(["evaluate", "--genome-info"]).args(set)).expect_code(0);
    let v: serde_json::Value = serde_json::from_str(&info.stdout).expect("one line of JSON");
    let straight =
        v["straight_genome"].as_array().expect("straight_genome").iter().map(|g| g.as_f64().unwrap()).collect();
    (v["slots"].as_u64().unwrap(), v["genome_len"].as_u64().unwrap(), straight)
}

fn genome_line(g: &[f64]) -> String {
    let words: Vec<String> = g.iter().map(|v| format!("{v:?}")).collect();
    words.join(" ") + "\n"
}

/// One answer line: (Mbit, violation, feasible, the rest).
fn answer(line: &str) -> (f64, f64, bool, Vec<f64>) {
    let words: Vec<&str> = line.split_whitespace().collect();
    assert!(words.len() >= 3, "answer {line:?}");
    let feasible = match words[2] {
        "0" => false,
        "1" => true,
        other => panic!("feasible is {other:?} in {line:?}"),
    };
    let num = |w: &str| w.parse::<f64>().unwrap_or_else(|_| panic!("{w:?} in {line:?}"));
    (num(words[0]), num(words[1]), feasible, words[3..].iter().map(|w| num(w)).collect())
}

/// With N = 32 (T = 16 s) every test genome is dyadic, so the solution files below
/// decode to exactly the same waypoints as the genomes and the answers must agree to
/// the bit with `evaluate --solution`: the batch mode is the islands' fitness.
#[test]
fn evaluate_genomes_answers_each_line_as_evaluate_solution_does() {
    let sb = Sandbox::new();
    let set = ["--set", "time.flight_s=16"];
    let (n, len, straight) = genome_info(&sb, &set);
    assert_eq!((n, len), (32, 94));
    let m = 31;
    let xs: Vec<f64> = (1..=m).map(|j| j as f64 / 32.0).collect();
    assert_eq!(straight, [xs.clone(), vec![1.0; m], vec![0.5; 32]].concat(), "the model's straight genome");
    let low = [xs.clone(), vec![0.25; m], vec![0.25; 32]].concat();
    let zigzag = [xs.clone(), (0..m).map(|j| (j % 2) as f64).collect(), vec![0.75; 32]].concat();
    let genomes = [straight, low, zigzag];
    let input: String = genomes.iter().map(|g| genome_line(g)).collect();
    let done = evaluate_genomes(&sb, &set, &input).expect_code(0);
    let lines: Vec<&str> = done.stdout.lines().collect();
    assert_eq!(lines.len(), 3, "{}", done.stdout);
    // The same genomes as IEEE-754 bit patterns get the same answers.
    let bits: String = genomes
        .iter()
        .map(|g| g.iter().map(|v| format!("{:016x}", v.to_bits())).collect::<Vec<_>>().join(" ") + "\n")
        .collect();
    let as_bits = evaluate_genomes(&sb, &[&set[..], &["--gene-format", "bits"]].concat(), &bits).expect_code(0);
    assert_eq!(as_bits.stdout, done.stdout);
    for (k, (g, line)) in genomes.iter().zip(&lines).enumerate() {
        let (mbit, violation, feasible, rest) = answer(line);
        assert!(rest.is_empty(), "{line}");
        let mut waypoints = vec![[0.0, 10.0]];
        waypoints.extend((0..m).map(|j| [20.0 * g[j], 10.0 * g[m + j]]));
        waypoints.push([20.0, 10.0]);
        let sol = serde_json::json!({ "waypoints": waypoints, "delta": g[2 * m..].to_vec() }).to_string();
        let file = sb.write(&format!("genome-{k}.json"), &sol);
        let json =
            run(sb.skyisles().args(["evaluate", "--json"]).args(set).arg("--solution").arg(&file)).expect_code(0);
        // The report's numbers are read as text with Rust's correctly rounded parser:
        // serde_json's default float parsing may land one ulp off.
        let field = |key: &str| -> String {
            let from = json.stdout.find(&format!("\n  \"{key}\": ")).unwrap_or_else(|| panic!("{key} in report"));
            let text = &json.stdout[from + key.len() + 7..];
            text[..text.find([',', '\n']).unwrap()].to_string()
        };
        assert_eq!(mbit.to_bits(), field("delivered_mbit").parse::<f64>().unwrap().to_bits(), "genome {k}: Mbit");
        assert_eq!(violation.to_bits(), field("violation").parse::<f64>().unwrap().to_bits(), "genome {k}: violation");
        assert_eq!(feasible.to_string(), field("feasible"), "genome {k}: feasible");
    }
    // The three differ, and the answers show it: a feasible straight path, a zigzag
    // that breaks the speed limit.
    let (straight_mbit, _, straight_ok, _) = answer(lines[0]);
    let (_, zigzag_violation, zigzag_ok, _) = answer(lines[2]);
    assert!(straight_ok && straight_mbit > 20.0, "{}", lines[0]);
    assert!(!zigzag_ok && zigzag_violation > 0.0, "{}", lines[2]);
    assert_ne!(lines[0], lines[1]);
}

#[test]
fn evaluate_genomes_repair_prints_the_repaired_genome() {
    let sb = Sandbox::new();
    let (n, len, straight) = genome_info(&sb, &[]);
    let m = n as usize - 1;
    let mut zigzag = straight.clone();
    for j in 0..m {
        zigzag[m + j] = (j % 2) as f64;
    }
    let input = genome_line(&straight) + &genome_line(&zigzag);
    let repaired = evaluate_genomes(&sb, &["--repair"], &input).expect_code(0);
    let lines: Vec<&str> = repaired.stdout.lines().collect();
    assert_eq!(lines.len(), 2, "{}", repaired.stdout);
    let (_, _, _, kept) = answer(lines[0]);
    assert_eq!(kept, straight, "a path within the speed limit is kept bit for bit");
    let (mbit, violation, feasible, fixed) = answer(lines[1]);
    assert_eq!(fixed.len(), len as usize);
    assert_ne!(fixed, zigzag);
    let plain = evaluate_genomes(&sb, &[], &(genome_line(&zigzag) + &genome_line(&fixed))).expect_code(0);
    let plain: Vec<&str> = plain.stdout.lines().collect();
    let (_, zigzag_violation, _, _) = answer(plain[0]);
    assert!(violation < zigzag_violation, "the repair removes the speed violation: {violation} vs {zigzag_violation}");
    // The repaired genome, printed and read back, evaluates to the same answer, and
    // repairing it again changes nothing.
    let (mbit2, violation2, feasible2, _) = answer(plain[1]);
    assert_eq!((mbit.to_bits(), violation.to_bits(), feasible), (mbit2.to_bits(), violation2.to_bits(), feasible2));
    let again = evaluate_genomes(&sb, &["--repair"], &genome_line(&fixed)).expect_code(0);
    assert_eq!(again.stdout.trim_end(), lines[1]);
}

#[test]
fn evaluate_genomes_refuses_a_bad_line_naming_it() {
    let sb = Sandbox::new();
    let (_, len, straight) = genome_info(&sb, &[]);
    let good = genome_line(&straight);
    let mut words: Vec<String> = straight.iter().map(|v| v.to_string()).collect();
    words[4] = "abc".into();
    let not_a_number = words.join(" ") + "\n";
    words[4] = "1.5".into();
    let outside = words.join(" ") + "\n";
    let cases = [
        (good.clone() + "0.5 0.5 0.5\n" + &good, "line 2: expected 118 values (3N − 2), found 3"),
        (good.clone() + &good + &good.replace('\n', " 0.5\n"), "line 3: expected 118 values (3N − 2), found 119"),
        (good.clone() + "\n", "line 2: expected 118 values (3N − 2), found 0"),
        (not_a_number, "line 1: gene g_4: `abc` is not a number"),
        (good.clone() + &outside, "line 2: gene g_4: 1.5 lies outside [0, 1]"),
    ];
    for (input, reason) in cases {
        let bad_line: usize = reason[5..reason.find(':').unwrap()].parse().unwrap();
        let done = evaluate_genomes(&sb, &[], &input).expect_code(2).stderr_has(&["--genomes stdin", reason]);
        assert_eq!(done.stdout.lines().count(), bad_line - 1, "the lines before the bad one are answered");
    }
    assert_eq!(len, 118);
    // The end of the input ends the batch: nothing in, nothing out, exit 0.
    let empty = evaluate_genomes(&sb, &[], "").expect_code(0);
    assert!(empty.stdout.is_empty());
    // A missing file is named.
    run(sb.skyisles().args(["evaluate", "--genomes", "nowhere.txt"]))
        .expect_code(2)
        .stderr_has(&["--genomes nowhere.txt: cannot read"]);
}

/// SKYISLES_KERNEL forces a build of the kernel: a run records the one it ran, a build
/// this CPU lacks or a name that is no build is refused (exit 2, naming the variable).
#[test]
fn skyisles_kernel_forces_a_build_or_is_refused() {
    let sb = Sandbox::new();
    let dir = sb.path().join("portable");
    let id = crate::support::run_id("kernel");
    run(sb
        .skyisles()
        .env("SKYISLES_KERNEL", "portable")
        .args(["run", "--run-id", &id, "--out"])
        .arg(&dir)
        .args(TINY_RUN))
    .expect_code(0);
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["kernel"], "portable", "{}", result["kernel"]);
    run(sb.skyisles().env("SKYISLES_KERNEL", "sse9").args(["scenario", "check"]))
        .expect_code(2)
        .stderr_has(&["SKYISLES_KERNEL", "\"sse9\" is not a build"]);
    let cpu = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    if !cpu.contains("avx512f") {
        run(sb.skyisles().env("SKYISLES_KERNEL", "avx512").args(["scenario", "check"]))
            .expect_code(2)
            .stderr_has(&["SKYISLES_KERNEL", "cannot run the avx512 build"]);
    }
}
