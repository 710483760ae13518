//! The CLI as later checks call it: exact flags, JSON keys, exit codes.

use std::process::Command;

fn bench(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tube-bench"))
        .args(args)
        .output()
        .expect("runs");
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s.trim()).expect("one JSON object")
}

#[test]
fn release_prints_the_documented_object() {
    let (ok, out, _) = bench(&[
        "release",
        "--elements",
        "8",
        "--steps",
        "50",
        "--json",
        "--dofs",
        "--hash",
    ]);
    assert!(ok);
    let v = json(&out);
    assert_eq!(v["elements"], 8);
    assert_eq!(v["ndof"], 18 * 9);
    assert_eq!(v["steps"], 50);
    assert!((v["time"].as_f64().unwrap() - 0.25).abs() < 1e-12);
    assert_eq!(v["bc"], "pinned");
    assert_eq!(v["s"].as_array().unwrap().len(), 9);
    assert_eq!(v["position"].as_array().unwrap().len(), 9);
    assert_eq!(v["rotation"][8].as_array().unwrap().len(), 3);
    assert_eq!(v["position_dofs"][3].as_array().unwrap().len(), 3);
    for key in [
        "tip_position",
        "tip_rotation",
        "step_us",
        "setup_us",
        "memory_bytes",
        "state_hash",
    ] {
        assert!(!v[key].is_null(), "{key}");
    }
    // The tip is the last node, and node 0 is held.
    assert_eq!(v["tip_position"], v["position"][8]);
    assert_eq!(v["position"][0], serde_json::json!([0.0, 0.0, 0.0]));
    // Planar: the force is along y, the torque about z.
    assert_eq!(v["position"][5][0], 0.0);
    assert_eq!(v["rotation"][5][1], 0.0);
    assert!(v["memory_bytes"].as_u64().unwrap() > 0);
}

#[test]
fn release_is_deterministic_bit_for_bit() {
    let args = [
        "release",
        "--elements",
        "16",
        "--steps",
        "300",
        "--bc",
        "clamped",
        "--force",
        "0.1,-0.2,0.3",
        "--json",
        "--hash",
    ];
    let (_, a, _) = bench(&args);
    let (_, b, _) = bench(&args);
    assert_eq!(json(&a)["state_hash"], json(&b)["state_hash"]);
    assert_eq!(json(&a)["bc"], "clamped");
    // and the hash sees the state: another force, another hash
    let (_, c, _) = bench(&[
        "release",
        "--elements",
        "16",
        "--steps",
        "300",
        "--bc",
        "clamped",
        "--json",
        "--hash",
    ]);
    assert_ne!(json(&a)["state_hash"], json(&c)["state_hash"]);
}

#[test]
fn release_flags_reach_the_model() {
    // Static initial state under a tip force f with Fixed: X(L) = f L / k̂ at t = 0.
    let (ok, out, _) = bench(&[
        "release",
        "--elements",
        "4",
        "--steps",
        "0",
        "--force",
        "0,0,0.3",
        "--torque",
        "0,0,0",
        "--k",
        "2.0",
        "--length",
        "6",
        "--json",
    ]);
    assert!(ok);
    let v = json(&out);
    let z = v["tip_position"][2].as_f64().unwrap();
    assert!((z - 0.3 * 6.0 / 2.0).abs() < 1e-12, "{z}");
    assert!(v["step_us"].is_null());
}

#[test]
fn bad_arguments_fail_with_a_message() {
    let release = |extra: &[&'static str]| {
        let mut a = vec!["release", "--elements", "4", "--steps", "1", "--json"];
        a.extend_from_slice(extra);
        a
    };
    let mut cases = vec![
        vec!["release", "--elements", "0", "--steps", "1", "--json"],
        vec!["release", "--steps", "1", "--json"],
        vec!["nonsense"],
    ];
    for extra in [
        &["--a", "0.5"][..],
        &["--dt", "-1"],
        &["--beta2", "0.25"],
        &["--force", "1,2"],
        &["--force", "1,nan,2"],
        &["--bc", "glued"],
        &["--k", "0"],
    ] {
        cases.push(release(extra));
    }
    for args in cases {
        let (ok, out, err) = bench(&args);
        assert!(!ok, "{args:?} should fail");
        assert!(out.is_empty(), "{args:?} printed {out}");
        assert!(!err.trim().is_empty(), "{args:?} gave no message");
    }
}

#[test]
fn table_json_has_the_paper_rows_and_the_error_pattern() {
    let (ok, out, _) = bench(&["table", "--json"]);
    assert!(ok);
    let v = json(&out);
    let rows = v["rows"].as_array().unwrap();
    let elements: Vec<u64> = rows
        .iter()
        .map(|r| r["elements"].as_u64().unwrap())
        .collect();
    assert_eq!(elements, [16, 32, 64, 96, 128]);
    for r in rows {
        for key in [
            "ndof",
            "step_us",
            "setup_us",
            "memory_kb",
            "paper_step_ms",
            "speedup",
        ] {
            assert!(r[key].is_number(), "{key}");
        }
    }
    assert!(rows[4]["eps"].is_null());
    // PaperClamp's artefact is first order in 1/Nelt: eps ∝ (1/N - 1/128),
    // whose successive ratios are 2.33, 3.0, 3.0 (the paper's pattern).
    let eps: Vec<f64> = rows[..4]
        .iter()
        .map(|r| r["eps"].as_f64().unwrap())
        .collect();
    let expected = [7.0 / 3.0, 3.0, 3.0];
    for (w, e) in eps.windows(2).zip(expected) {
        assert!((w[0] / w[1] - e).abs() < 0.1 * e, "ratios of {eps:?}");
    }
}

#[test]
fn quick_report_writes_its_files_and_its_figures_hold() {
    let dir = std::env::temp_dir().join(format!("tube-bench-report-{}", std::process::id()));
    let (ok, out, err) = bench(&[
        "report",
        "--quick",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let v = json(&out);
    for f in [
        "benchmarks.md",
        "convergence_space.svg",
        "convergence_time.svg",
        "pareto.svg",
        "scaling.svg",
    ] {
        let text = std::fs::read_to_string(dir.join(f)).unwrap_or_else(|_| panic!("{f} written"));
        assert!(text.len() > 500, "{f} is too short");
    }
    // Space: h⁶ until round-off (orders between Nelt 4 and 32).
    for s in v["convergence"]["space"].as_array().unwrap() {
        let order: Vec<f64> = s["order"].as_array().unwrap()[2..5]
            .iter()
            .map(|o| o.as_f64().unwrap())
            .collect();
        assert!(order.iter().all(|&o| o > 5.0), "{}: {order:?}", s["label"]);
    }
    // Time: second order.
    for o in v["convergence"]["time"]["order"]
        .as_array()
        .unwrap()
        .iter()
        .skip(1)
    {
        assert!((o.as_f64().unwrap() - 2.0).abs() < 0.05, "time order {o}");
    }
    // Every row of the side-by-side table has every variant, and the same release error scale.
    for row in v["side_by_side"].as_array().unwrap() {
        for key in ["core", "core_portable", "scalar", "paper_layout"] {
            assert!(row["step_us"][key].as_f64().unwrap() > 0.0);
        }
        assert!(row["error_position"].as_f64().unwrap() < 1e-2);
        assert!(row["memory_bytes"]["core"].as_u64().unwrap() > 0);
    }
    // Newmark: the accepted region is exactly where no mode is amplified.
    for b in v["stability"]["newmark"].as_array().unwrap() {
        let worst = b["spectral_radius"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r.as_f64().unwrap())
            .fold(0.0, f64::max);
        let accepted = b["accepted"].as_bool().unwrap();
        assert_eq!(
            accepted,
            worst <= 1.0 + 1e-6,
            "β = ({}, {}): ρ = {worst}",
            b["beta1"],
            b["beta2"]
        );
    }
    // Stress: energy never grows beyond round-off; the long run repeats bit for bit.
    assert!(v["stability"]["worst_growth"].as_f64().unwrap() < 1e-8);
    assert_eq!(v["stability"]["long_run"]["deterministic"], true);
    assert!(v["stability"]["long_run"]["energy_drift"].as_f64().unwrap() < 1e-9);
    // The beam race: the tube's settled tip is the closed form (a polynomial
    // it holds) at every dt; the chain is within its discretisation error
    // (lumped segments: 3.9 % at N = 5, 0.9 % at N = 10) at dt = 1e-3.
    let race = &v["beam_race"];
    for row in race["rows"].as_array().unwrap() {
        let e = row["tip_error"].as_f64();
        if row["model"] == "tube (Timoshenko)" {
            assert!(e.unwrap().abs() < 1e-7, "tube row {row}");
        } else if row["dt"].as_f64().unwrap() == 1e-3 {
            assert!(e.unwrap().abs() < 5e-2, "chain row {row}");
        }
    }
    // Large deformation: each 16-element rod's static tip within the
    // issue's 0.1 % of its own elastica (shearable or not), the circle of a
    // tip moment within 0.1 % of its radius; released from horizontal, no
    // Newton-iterated step fails and H never rises beyond round-off. The
    // isotropic rod meets the inextensible elastica (its limit) to 0.1 %;
    // soft, its stretch-bending coupling leaves 0.55 % in x against the
    // extensible one and a circle 0.3 % small (λ³ L/2π, its own energy's).
    let large = &v["large"];
    for rod in ["Cosserat", "Kirchhoff", "Isotropic"] {
        let sixteen = large["statics"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["elements"] == 16 && r["rod"] == rod)
            .expect("a 16-element row");
        for key in [
            "error_x",
            "error_z",
            "stiff_error_x",
            "stiff_error_z",
            "circle_radius_error",
        ] {
            let bound = match (rod, key) {
                ("Isotropic", "error_x") => 1e-2,
                ("Isotropic", "circle_radius_error") => 4e-3,
                _ => 1e-3,
            };
            assert!(sixteen[key].as_f64().unwrap() < bound, "{key}: {sixteen}");
        }
    }
    // Every solver, the linearised one too (it retakes a step that raised
    // the energy): no failure, no energy from nowhere. The trajectory
    // against the dt = 2.5e-4 s reference: within 2 % of L at 1e-3 and
    // 1/60 s; at 0.05 s (10–20 steps through the whip) the midpoint rule's
    // phase error is larger, within 10 %. Lazy's iterations start from an
    // earlier step's tangent and can settle on another solution of a large
    // step's equations (the report shows it): its trajectory is held to
    // the bound at 1e-3 s only, where the step's solution is unique.
    // With dissipation H may only fall (a rise of round-off at most); the
    // energy-conserving step (χ = 0) holds it to its Newton iterations,
    // which near round-off accept an increment of up to 1e3× the
    // tolerance (1e-7 L): measured up to 2.3e-7 of the fall's work over 20 s.
    for row in large["dynamics"].as_array().unwrap() {
        let conserving = row["dissipation"].as_f64().unwrap() == 0.0;
        let rise = if conserving { 1e-6 } else { 1e-9 };
        assert!(row["energy_rise"].as_f64().unwrap() < rise, "{row}");
        assert!(row["failure"].is_null(), "{row}");
        let dt = row["dt"].as_f64().unwrap();
        if row["solver"] == "lazy" && dt > 0.002 {
            continue;
        }
        // One solve a step keeps its linearisation's error (the Cosserat
        // rod's the most: 0.16 L at 0.05 s, 3e-2 at 1/60 s).
        let single = row["solver"] == "single solve";
        let bound = match (dt > 0.02, single) {
            (true, false) => 0.1,
            (true, true) => 0.2,
            (false, false) => 2e-2,
            (false, true) => 5e-2,
        };
        assert!(row["trajectory_error"].as_f64().unwrap() < bound, "{row}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn asset(name: &str) -> String {
    format!("{}/../../assets/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn run_of_the_release_file_equals_the_release_command() {
    let (ok, out, err) = bench(&["run", &asset("paper_release.tube.ron"), "--json"]);
    assert!(ok, "{err}");
    let file = json(&out);
    let (ok, out, err) = bench(&["release", "--elements", "32", "--steps", "1000", "--json"]);
    assert!(ok, "{err}");
    let cli = json(&out);
    for key in [
        "elements",
        "ndof",
        "steps",
        "s",
        "position",
        "rotation",
        "tip_position",
        "tip_rotation",
    ] {
        assert_eq!(file[key], cli[key], "{key}");
    }
    assert!((file["time"].as_f64().unwrap() - 5.0).abs() < 1e-9);
    // Twice: the same bits.
    let (_, again, _) = bench(&["run", &asset("paper_release.tube.ron"), "--json"]);
    assert_eq!(json(&again)["state_hash"], file["state_hash"]);
}

#[test]
fn run_csv_has_the_requested_columns_every_period() {
    let (ok, out, err) = bench(&["run", &asset("paper_release.tube.ron"), "--csv"]);
    assert!(ok, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], "time,tip_x,tip_y,tip_z,energy");
    assert_eq!(lines.len(), 1 + 1 + 1000 / 20);
    let last: Vec<f64> = lines
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!((last[0] - 5.0).abs() < 1e-9);
    // Damped: the energy at 5 s is below the released state's.
    let first: Vec<f64> = lines[1].split(',').map(|v| v.parse().unwrap()).collect();
    assert!(last[4] < first[4]);
}

#[test]
fn run_reports_a_bad_file_with_its_position_and_fails() {
    let dir = std::env::temp_dir().join(format!("tube-bench-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(asset("paper_release.tube.ron")).unwrap();
    let bad = dir.join("bad.tube.ron");
    std::fs::write(&bad, text.replace("damping: 0.5,", "damping: -0.5,")).unwrap();
    let (ok, out, err) = bench(&["run", bad.to_str().unwrap(), "--json"]);
    assert!(!ok && out.is_empty());
    assert!(err.contains("bad.tube.ron:12:9: field `damping`"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn soak_on_one_and_two_threads_ends_on_the_same_bits() {
    let (ok, out, err) = bench(&[
        "soak",
        "--steps",
        "3000",
        "--threads",
        "2",
        "--json",
        "--hash",
    ]);
    assert!(ok, "{err}");
    let v = json(&out);
    let hashes = v["hashes"].as_array().unwrap();
    assert_eq!(hashes.len(), 3);
    assert!(hashes.iter().all(|h| *h == hashes[0]), "{hashes:?}");
    assert_eq!(v["identical"], true);
    assert!(v["largest_tip"].as_f64().unwrap() < 30.0);
}

#[test]
fn cable_times_the_real_time_rod_and_its_trajectory_holds() {
    // Two runs of the real-time rod's release at MuJoCo's 0.05 s: the
    // object `baselines/cable_vs_mujoco.py` reads, a positive step time
    // (median within its range) and the trajectory error of section 7
    // (8.6e-2 L at Nelt 4), within MuJoCo 4.0.1's 0.135 L here.
    let (ok, out, err) = bench(&["cable", "--elements", "4", "--dt", "0.05", "--runs", "2"]);
    assert!(ok, "{err}");
    let v = json(&out);
    let (lo, mid, hi) = (
        v["min_us"].as_f64().unwrap(),
        v["median_us"].as_f64().unwrap(),
        v["max_us"].as_f64().unwrap(),
    );
    assert!(lo > 0.0 && lo <= mid && mid <= hi, "{v}");
    assert_eq!(v["runs"], 2);
    let e = v["trajectory_error"].as_f64().unwrap();
    assert!(e > 0.0 && e < 0.135, "{v}");
}
