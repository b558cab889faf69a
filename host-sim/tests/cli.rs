//! The `hess` command line: happy paths and the bad-input catalogue (clear error, non-zero exit,
//! never a panic, never a half-written output).

mod common;
use common::{hess, ok_stdout};
#[path = "common/browser.rs"]
mod browser;

use std::path::Path;
use std::process::Command;

/// Fails with exit code 1, an `error:` line mentioning every `needle`, and no panic.
fn assert_clean_error(args: &[&str], needles: &[&str]) {
    let o = hess(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} should fail");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` missing from: {err}");
    }
}

#[test]
fn simulate_json_has_the_summary_keys() {
    let out = ok_stdout(&[
        "simulate",
        "--vehicle",
        "sedan",
        "--cycle",
        "cltc_p",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    for k in [
        "distance_km",
        "energy_demand_kwh",
        "peak_demand_kw",
        "over_limit_steps",
        "trace_miss_steps",
        "capacity_loss_pct",
        "cost_per_100km",
        "cost_traction_per_100km",
        "cost_loss_per_100km",
        "cost_degradation_per_100km",
    ] {
        assert!(v.get(k).is_some_and(|x| !x.is_null()), "missing {k}");
    }
    assert!(
        v["over_limit_steps"].as_u64().unwrap() > 0,
        "the Sedan's pack-limit steps are reported"
    );
}

#[test]
fn simulate_with_sc_writes_a_full_trace() {
    let dir = tempfile::tempdir().unwrap();
    let trace = dir.path().join("t.csv");
    let t = trace.to_str().unwrap();
    ok_stdout(&[
        "simulate",
        "--vehicle",
        "bus",
        "--sc",
        "166s1p",
        "--strategy",
        "constant-split=0.5",
        "--out",
        t,
    ]);
    let text = std::fs::read_to_string(&trace).unwrap();
    let header = text.lines().next().unwrap();
    for col in [
        "p_d_w",
        "p_bat_w",
        "p_sc_w",
        "u_w",
        "i_bat_a",
        "i_sc_a",
        "soc_bat",
        "soc_sc",
        "dq_loss",
        "cost_deg_cny",
        "gear",
        "flag_over_limit",
    ] {
        assert!(header.split(',').any(|c| c == col), "trace lacks {col}");
    }
    assert_eq!(text.lines().count(), 1313 + 1);
}

#[test]
fn mine_generator_reproduces_the_shipped_files() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cycles");
    for kind in ["uphill", "downhill"] {
        let out = ok_stdout(&["cycle", "mine", "--kind", kind]);
        let shipped = std::fs::read_to_string(root.join(format!("mine_{kind}.csv"))).unwrap();
        assert!(out == shipped, "mine_{kind}.csv differs from the generator");
    }
}

/// `hess cycle synth` end to end: stdout and `--out` give the same bytes, the same seed the
/// same cycle and another seed another; the JSON reports the result's statistics beside the
/// sources'; the file is a valid cycle that `hess cycle stats` reads; a CSV source works too.
#[test]
fn cycle_synth_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sub/synth.csv");
    let o = out.to_str().unwrap();
    let args = [
        "cycle",
        "synth",
        "--like",
        "udds,nedc",
        "--seed",
        "5",
        "--duration",
        "1800",
    ];
    let stdout_csv = ok_stdout(&args);
    assert_eq!(stdout_csv, ok_stdout(&args), "same seed, same bytes");
    let mut other = args;
    other[5] = "6";
    assert_ne!(stdout_csv, ok_stdout(&other), "another seed, another cycle");
    assert!(stdout_csv.starts_with("time_s,speed_kmh\n0,0\n"));
    assert!(stdout_csv.ends_with("\n1800,0\n"));
    assert_eq!(stdout_csv.lines().count(), 1 + 1801);

    let mut with_out = args.to_vec();
    with_out.extend(["--out", o, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&ok_stdout(&with_out)).unwrap();
    assert_eq!(std::fs::read_to_string(&out).unwrap(), stdout_csv);
    assert_eq!(v["out"], o);
    assert_eq!(v["name"], "synth-udds+nedc-s5-d1800");
    assert_eq!(
        (v["seed"].as_u64(), v["duration_s"].as_u64()),
        (Some(5), Some(1800))
    );
    assert_eq!(v["sources"], serde_json::json!(["udds", "nedc"]));
    for k in [
        "mean_speed_kmh",
        "stop_fraction",
        "max_speed_kmh",
        "rms_accel_ms2",
    ] {
        let (got, src) = (
            v["stats"][k].as_f64().unwrap(),
            v["source_stats"][k].as_f64().unwrap(),
        );
        assert!(got > 0.0 && src > 0.0, "{k}: {got} {src}");
    }
    assert_eq!(v["stats"]["duration_s"].as_f64(), Some(1800.0));
    assert_eq!(
        v["source_stats"]["duration_s"].as_f64(),
        Some(1369.0 + 1179.0)
    );
    assert!(v["stats"]["max_speed_kmh"].as_f64() <= v["source_stats"]["max_speed_kmh"].as_f64());
    let stats: serde_json::Value =
        serde_json::from_str(&ok_stdout(&["cycle", "stats", o, "--json"])).unwrap();
    assert_eq!(stats["duration_s"].as_f64(), Some(1800.0));
    assert_eq!(stats["stop_time_s"], v["stats"]["stop_time_s"]);

    // the text summary, and a CSV file as a source (named after its stem)
    let text = ok_stdout(&[
        "cycle",
        "synth",
        "--like",
        o,
        "--seed",
        "1",
        "--duration",
        "600",
        "--out",
        o,
    ]);
    assert!(
        text.contains("synth-synth-s1-d600") && text.contains("mean speed km/h"),
        "{text}"
    );
}

#[test]
fn cycle_synth_bad_input() {
    let base = |like: &str, duration: &str| {
        vec![
            "cycle",
            "synth",
            "--like",
            like,
            "--seed",
            "1",
            "--duration",
            duration,
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>()
    };
    let dir = tempfile::tempdir().unwrap();
    let parked = dir.path().join("parked.csv");
    std::fs::write(&parked, "time_s,speed_kmh\n0,0\n1,0\n2,0\n").unwrap();
    let parked = parked.to_str().unwrap().to_string();
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            base("nope", "100"),
            vec!["--like nope", "neither a built-in"],
        ),
        (base("", "100"), vec!["--like", "no source cycle"]),
        (base(",", "100"), vec!["--like", "no source cycle"]),
        (
            base("cltc_p,,udds", "100"),
            vec!["--like cltc_p,,udds", "empty name"],
        ),
        (base(&parked, "100"), vec!["--like", "'parked' never moves"]),
        (
            base("cltc_p", "0"),
            vec!["--duration", "0 s is not in 1 to 999999"],
        ),
        (base("cltc_p", "1000000"), vec!["--duration", "1000000 s"]),
        (base("cltc_p", "99999999999999"), vec!["--duration"]),
        (base("cltc_p", "-5"), vec!["--duration"]),
        (
            [base("cltc_p", "100"), vec!["--json".into()]].concat(),
            vec!["--json", "--out"],
        ),
    ];
    for (args, needles) in cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_clean_error(&a, &needles);
    }
}

#[test]
fn sizing_json_keys() {
    let v: serde_json::Value = serde_json::from_str(&ok_stdout(&[
        "sizing",
        "candidates",
        "--vehicle",
        "bus",
        "--json",
    ]))
    .unwrap();
    assert_eq!(v["ns_min"], 120);
    assert_eq!(v["ns_max"], 166);
    assert_eq!(
        v["count"].as_u64().unwrap() as usize,
        v["candidates"].as_array().unwrap().len()
    );
    let v: serde_json::Value = serde_json::from_str(&ok_stdout(&[
        "sizing",
        "pack",
        "--vehicle",
        "truck",
        "--sc",
        "200s5p",
        "--json",
    ]))
    .unwrap();
    assert_eq!(v["cells"], 1000);
}

#[test]
fn presets_list_and_show() {
    let l = ok_stdout(&["presets", "list"]);
    for n in ["sedan", "suv", "bus", "truck"] {
        assert!(l.contains(n));
    }
    // --json: one object, the same names as the text
    let j: serde_json::Value =
        serde_json::from_str(&ok_stdout(&["presets", "list", "--json"])).unwrap();
    let names: Vec<&str> = j["presets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["sedan", "suv", "bus", "truck"]);
    assert!(j["presets"][0]["default_cycle"].is_string());
    let c: serde_json::Value =
        serde_json::from_str(&ok_stdout(&["cycle", "list", "--json"])).unwrap();
    let cycles = c["cycles"].as_array().unwrap();
    assert_eq!(cycles.len(), hess::cycle::Cycle::builtin_names().len());
    let text = ok_stdout(&["cycle", "list"]);
    for x in cycles {
        assert!(text.contains(x["name"].as_str().unwrap()));
        assert!(!x["description"].as_str().unwrap().is_empty());
    }
    let shown = ok_stdout(&["presets", "show", "truck"]);
    // the shown preset is itself a loadable preset file
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("truck-copy.toml");
    std::fs::write(&f, shown).unwrap();
    let a = ok_stdout(&["simulate", "--vehicle", "truck", "--json"]);
    let b = ok_stdout(&["simulate", "--vehicle", f.to_str().unwrap(), "--json"]);
    let (a, b): (serde_json::Value, serde_json::Value) = (
        serde_json::from_str(&a).unwrap(),
        serde_json::from_str(&b).unwrap(),
    );
    assert_eq!(a["cost_per_100km"], b["cost_per_100km"]);
}

#[test]
fn bad_names_and_flags() {
    assert_clean_error(&["simulate", "--vehicle", "lorry"], &["lorry", "sedan"]);
    assert_clean_error(
        &["simulate", "--vehicle", "sedan", "--cycle", "nope"],
        &["nope", "cltc_p"],
    );
    assert_clean_error(
        &["simulate", "--vehicle", "sedan", "--cycle", "/no/such.csv"],
        &["/no/such.csv"],
    );
    assert_clean_error(
        &["simulate", "--vehicle", "sedan", "--strategy", "greedy"],
        &["greedy"],
    );
    assert_clean_error(
        &[
            "simulate",
            "--vehicle",
            "sedan",
            "--sc",
            "109s1p",
            "--strategy",
            "constant-split=2",
        ],
        &["[0, 1]"],
    );
    assert_clean_error(
        &[
            "simulate",
            "--vehicle",
            "sedan",
            "--sc",
            "109s1p",
            "--soc-sc0",
            "0.2",
        ],
        &["--soc-sc0"],
    );
    assert_clean_error(
        &["simulate", "--vehicle", "sedan", "--era", "1999"],
        &["1999", "2030+"],
    );
    assert_clean_error(&["presets", "show", "lorry"], &["lorry"]);
    assert_clean_error(&["cycle", "stats", "nope"], &["nope"]);
    assert_clean_error(
        &["cycle", "mine", "--kind", "uphill", "--leg-km=-1"],
        &["leg"],
    );
}

#[test]
fn bad_sc_strings() {
    for bad in [
        "",
        "109",
        "109s",
        "s1p",
        "0s1p",
        "109s0p",
        "-3s1p",
        "1.5s1p",
        "109x1p",
        "99999999999s1p",
        "NaNsNaNp",
    ] {
        let flag = format!("--sc={bad}");
        assert_clean_error(
            &["sizing", "pack", "--vehicle", "sedan", &flag],
            &["SC configuration"],
        );
        assert_clean_error(
            &["simulate", "--vehicle", "sedan", &flag],
            &["SC configuration"],
        );
    }
}

#[test]
fn broken_presets() {
    let dir = tempfile::tempdir().unwrap();
    let base = ok_stdout(&["presets", "show", "sedan"]);
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "syntax.toml",
            "[vehicle\nm_veh_kg = 1".into(),
            vec!["syntax.toml", "line"],
        ),
        (
            "unknown.toml",
            base.replace("[motor]", "[motor]\ntorque_boost = 2.0"),
            vec!["unknown.toml", "torque_boost"],
        ),
        (
            "negative.toml",
            base.replace("m_veh_kg = 1800.0", "m_veh_kg = -5.0"),
            vec!["negative.toml", "vehicle.m_veh_kg"],
        ),
        (
            "nan.toml",
            base.replace("cd = 0.26", "cd = nan"),
            vec!["nan.toml", "vehicle.cd"],
        ),
        (
            "type.toml",
            base.replace("ns = 118", "ns = \"many\""),
            vec!["type.toml", "battery.ns"],
        ),
        (
            "ocv.toml",
            base.replace("ocv_soc = [", "ocv_soc = [0.5, "),
            vec!["ocv.toml", "ocv_soc"],
        ),
        ("empty.toml", String::new(), vec!["empty.toml"]),
        (
            "era.toml",
            base.replace("default_era = \"2026\"", "default_era = \"1990\""),
            vec!["era.toml", "default_era"],
        ),
        (
            "law.toml",
            base.replace("current_law = \"exact\"", "current_law = \"magic\""),
            vec!["law.toml", "current_law"],
        ),
    ];
    for (name, text, needles) in cases {
        let f = dir.path().join(name);
        std::fs::write(&f, text).unwrap();
        assert_clean_error(&["simulate", "--vehicle", f.to_str().unwrap()], &needles);
    }
    assert_clean_error(
        &["simulate", "--vehicle", "/no/such/preset.toml"],
        &["/no/such/preset.toml"],
    );
}

#[test]
fn bad_cycles_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "nan.csv",
            "time_s,speed_kmh\n0,0\n1,NaN\n2,0\n",
            "nan.csv:3",
        ),
        (
            "back.csv",
            "time_s,speed_kmh\n0,0\n2,1\n1,0\n",
            "back.csv:3",
        ),
        ("neg.csv", "time_s,speed_kmh\n0,0\n1,-4\n", "neg.csv:3"),
        ("empty.csv", "", "empty.csv"),
    ];
    for (name, text, needle) in cases {
        let f = dir.path().join(name);
        std::fs::write(&f, text).unwrap();
        assert_clean_error(
            &[
                "simulate",
                "--vehicle",
                "sedan",
                "--cycle",
                f.to_str().unwrap(),
            ],
            &[needle],
        );
        assert_clean_error(&["cycle", "stats", f.to_str().unwrap()], &[needle]);
    }
    // a single-speed vehicle above n_max is an inconsistent preset/cycle pair
    let f = dir.path().join("fast.csv");
    std::fs::write(&f, "time_s,speed_kmh\n0,300\n1,300\n").unwrap();
    assert_clean_error(
        &[
            "simulate",
            "--vehicle",
            "bus",
            "--cycle",
            f.to_str().unwrap(),
        ],
        &["n_max"],
    );
}

#[test]
fn failed_output_leaves_no_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("sub").join("trace.csv");
    // the run fails before writing (bad SC string), so nothing exists afterwards
    assert_clean_error(
        &[
            "simulate",
            "--vehicle",
            "sedan",
            "--sc",
            "bad",
            "--out",
            target.to_str().unwrap(),
        ],
        &["SC configuration"],
    );
    assert!(!target.exists());
    // an unwritable destination is a clear error
    assert_clean_error(
        &[
            "simulate",
            "--vehicle",
            "sedan",
            "--out",
            "/proc/hess-cannot/x.csv",
        ],
        &["/proc/hess-cannot"],
    );
}

#[test]
fn reproduce_writes_tables() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("results");
    ok_stdout(&["reproduce", "--skip-sizing", "--out", out.to_str().unwrap()]);
    for f in [
        "table4_physicals.md",
        "table4_physicals.csv",
        "battery_only.md",
        "battery_only.csv",
        "report.md",
        "report.html",
        "timings.json",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // every stage timed, the stages within the total
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("timings.json")).unwrap()).unwrap();
    let stages = t["stages"].as_array().unwrap();
    let names: Vec<&str> = stages
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    for n in ["sizing sweep", "feasibility", "sensitivity"] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
    let sum: f64 = stages.iter().map(|s| s["wall_s"].as_f64().unwrap()).sum();
    let total = t["total_wall_s"].as_f64().unwrap();
    assert!(
        sum > 0.0 && sum <= total + 1e-6,
        "stages {sum} s, total {total} s"
    );
    let md = std::fs::read_to_string(out.join("battery_only.md")).unwrap();
    assert!(md.contains("paper") && md.contains("stand-in"));
}

/// The README's main job end to end (runs the whole sizing sweep: minutes, so ignored by default;
/// CI runs it with --include-ignored).
#[test]
#[ignore = "slow (the whole sizing sweep and the browser check: 2-4 min on 2 cores); CI runs it with --include-ignored"]
fn reproduce_main_job() {
    // kept after the run (under target/tmp): the browser check's screenshots are artifacts
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("reproduce_main_job");
    if out.exists() {
        std::fs::remove_dir_all(&out).unwrap();
    }
    // from the repository root, as the README says: the shipped policies are read from
    // policies/ (relative to the working directory, which cargo sets to host-sim/ for tests)
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let o = Command::new(env!("CARGO_BIN_EXE_hess"))
        .args(["reproduce", "--out", out.to_str().unwrap()])
        .current_dir(&root)
        .output()
        .expect("run hess");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("paper"));
    // The result tables of the README and of the docs pages it links are generated from these
    // files and must match them, page by page.
    let readme_path = concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md");
    let (stale_pages, blocks) =
        hess::report::readme::stale_pages(Path::new(readme_path), &out).unwrap();
    assert!(
        blocks >= 8,
        "README and its docs pages lost their generated result blocks ({blocks} left)"
    );
    assert!(
        stale_pages.is_empty(),
        "result tables are stale in {stale_pages:?}: run `hess reproduce --out results --readme README.md`"
    );
    // every block name the docs test accepts is a file reproduce writes
    for name in hess::report::readme::BLOCK_FILES {
        assert!(out.join(name).is_file(), "reproduce wrote no {name}");
    }
    let stale = hess::report::readme::stale_figures(&out, Path::new(readme_path).parent().unwrap());
    assert!(
        stale.is_empty(),
        "README figures under docs/img are stale ({stale:?}): run `hess reproduce --out results --readme README.md`"
    );
    for entry in std::fs::read_dir(&out).unwrap() {
        let p = entry.unwrap().path();
        if p.is_file() {
            assert!(
                std::fs::metadata(&p).unwrap().len() > 0,
                "{} is empty",
                p.display()
            );
        }
    }
    let timings: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("timings.json")).unwrap()).unwrap();
    assert!(timings["total_wall_s"].as_f64().unwrap() > 0.0);
    // report.html in a real browser (issue 13, item 7): artifacts under OUT/browser/
    browser::check_report(&out);
}

#[test]
fn broken_pipe_is_quiet() {
    use std::io::Read;
    let mut child = Command::new(env!("CARGO_BIN_EXE_hess"))
        .args(["cycle", "mine", "--kind", "uphill"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away at once
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    child.wait().unwrap();
    assert!(!err.contains("panicked"), "{err}");
}

/// One name per concept (issue 23): `--soc-sc0` on dp and compare as on simulate and sil; the
/// old `--soc0` gives the same run, with a deprecation note on stderr.
#[test]
fn soc0_is_the_deprecated_spelling_of_soc_sc0() {
    let run = |flag: &str| {
        let o = hess(&[
            "compare",
            "--vehicle",
            "sedan",
            "--sc",
            "109s1p",
            "--strategies",
            "battery-only,constant-split=0.3",
            flag,
            "0.7",
            "--json",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        for r in v["rows"].as_array_mut().unwrap() {
            r.as_object_mut().unwrap().remove("run_time_s");
        }
        (v, String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (new, quiet) = run("--soc-sc0");
    let (old, note) = run("--soc0");
    assert_eq!(new, old);
    assert_eq!(new["soc_sc0"], 0.7);
    assert!(!quiet.contains("deprecated"), "{quiet}");
    assert!(
        note.contains("--soc0 is deprecated") && note.contains("--soc-sc0"),
        "{note}"
    );
}
