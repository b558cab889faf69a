//! `hess compare` on a user's own vehicle TOML and cycle CSV: one row per strategy with the keys
//! the issue asks for, the battery-only reference, the DP's gap, the output files, and clear
//! errors for bad strategy lists.

mod common;
use common::{hess, ok_stdout as ok};

use std::path::Path;

/// A van (a heavier sedan with a 60 kW converter, as a user would write it) and a 4-minute
/// stop-and-go cycle with a grade, both as user files.
fn user_files(dir: &Path) -> (String, String) {
    let van = dir.join("van.toml");
    std::fs::write(
        &van,
        "name = \"van\"\ndescription = \"user van\"\ndefault_cycle = \"cltc_p\"\n\
         [vehicle]\nm_veh_kg = 2600.0\nm_load_kg = 300.0\ncr = 0.011\ncd = 0.32\nrho_kg_m3 = 1.18\n\
         af_m2 = 3.4\nr_w_m = 0.35\ni0 = 9.34\namt_ratios = []\ncargo_m3 = [2.0, 2.0]\nannual_km = 20000.0\n\
         [motor]\nt_max_nm = 400.0\nn_max_rpm = 13122.0\n\
         [battery]\nns = 118\nnp = 1\ncell_ah = 150.0\ncell_kg = 3.0\ncell_m3 = 13.97e-4\nk_m = 1.17\n\
         [dcdc]\nrating_w = 60000.0\nmodule_kg = 47.0\nmodule_m3 = 0.0462\n",
    )
    .unwrap();
    let cycle = dir.join("stop_go.csv");
    let mut csv = String::from("time_s,speed_kmh,grade_pct\n");
    for t in 0..=240 {
        let phase = t % 80;
        let v = match phase {
            0..=9 => 0.0,
            10..=29 => 3.0 * (phase - 9) as f64,
            30..=59 => 60.0,
            _ => (60.0 - 3.0 * (phase - 59) as f64).max(0.0),
        };
        csv.push_str(&format!("{t},{v},{}\n", if t < 120 { 2.0 } else { -2.0 }));
    }
    std::fs::write(&cycle, csv).unwrap();
    (
        van.to_str().unwrap().to_string(),
        cycle.to_str().unwrap().to_string(),
    )
}

#[test]
fn compare_on_a_user_vehicle_and_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let (van, cycle) = user_files(dir.path());
    let rules = dir.path().join("van_rules.toml");
    let r = rules.to_str().unwrap();
    ok(&[
        "rules",
        "extract",
        "--vehicle",
        &van,
        "--cycle",
        &cycle,
        "--sc",
        "109s1p",
        "--out",
        r,
    ]);
    let strategies = format!("battery-only,constant-split=0.3,rules={r},mpc,mpc=5,dp");
    let out = dir.path().join("cmp");
    let json = ok(&[
        "compare",
        "--vehicle",
        &van,
        "--cycle",
        &cycle,
        "--sc",
        "109s1p",
        "--strategies",
        &strategies,
        "--soc0",
        "0.7",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["vehicle"], "van");
    assert_eq!(v["soc_sc0"], 0.7);
    let rows = v["rows"].as_array().unwrap();
    let names: Vec<&str> = rows
        .iter()
        .map(|r| r["strategy"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "battery-only",
            "constant-split=0.3",
            &format!("rules={r}"),
            "mpc",
            "mpc=5",
            "dp"
        ]
    );
    for row in rows {
        for k in [
            "strategy",
            "cost_per_100km",
            "final_soc_sc",
            "gap_to_dp_pct",
            "run_time_s",
            "cost_traction_per_100km",
            "cost_loss_per_100km",
            "cost_degradation_per_100km",
            "capacity_loss_pct",
            "capacity_loss_reduction_pct",
            "cost_reduction_pct",
            "projected_steps",
        ] {
            assert!(row.get(k).is_some(), "{}: missing {k}", row["strategy"]);
        }
        let f = |k: &str| row[k].as_f64().unwrap();
        // the split adds up to the cost
        let split = f("cost_traction_per_100km")
            + f("cost_loss_per_100km")
            + f("cost_degradation_per_100km");
        assert!((split - f("cost_per_100km")).abs() < 1e-9 * f("cost_per_100km"));
        assert!(f("run_time_s") >= 0.0);
    }
    let by = |name: &str| rows.iter().find(|r| r["strategy"] == name).unwrap();
    // battery-only: the vehicle without SC, the reference (no SoC_sc, no reductions)
    let bo = by("battery-only");
    assert!(bo["final_soc_sc"].is_null());
    assert_eq!(bo["cost_reduction_pct"], 0.0);
    assert_eq!(bo["cost_per_100km"], v["battery_only_cost_per_100km"]);
    // the gap is relative to the DP row's cost; the DP and the MPC end in the terminal band
    let dp = by("dp");
    let dp_cost = dp["cost_per_100km"].as_f64().unwrap();
    assert_eq!(dp["gap_to_dp_pct"], 0.0);
    assert_eq!(v["dp_cost_per_100km"], dp["cost_per_100km"]);
    assert!((dp["final_soc_sc"].as_f64().unwrap() - 0.75).abs() <= 0.001);
    for row in rows {
        let gap = 100.0 * (row["cost_per_100km"].as_f64().unwrap() - dp_cost) / dp_cost;
        assert!((row["gap_to_dp_pct"].as_f64().unwrap() - gap).abs() < 1e-9);
    }
    for name in ["mpc", "mpc=5"] {
        let m = by(name);
        assert!((m["final_soc_sc"].as_f64().unwrap() - 0.75).abs() <= 0.001);
        assert!(m["mpc_solve_mean_ms"].as_f64().unwrap() > 0.0);
        assert_eq!(m["mpc_infeasible_steps"], 0);
    }
    // the files: JSON, CSV, Markdown and one trace per strategy
    for f in ["compare.json", "compare.csv", "compare.md"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + rows.len());
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    assert!(md.contains("| dp |") && md.contains("| mpc=5 |"), "{md}");
    let traces: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("trace_"))
        .collect();
    assert_eq!(traces.len(), rows.len());
    let t = std::fs::read_to_string(out.join("trace_5_dp.csv")).unwrap();
    assert_eq!(t.lines().count(), 1 + 240, "header + one row per step");
    // the text form names every strategy
    let text = ok(&[
        "compare",
        "--vehicle",
        &van,
        "--cycle",
        &cycle,
        "--sc",
        "109s1p",
        "--strategies",
        "battery-only,dp",
    ]);
    assert!(
        text.contains("battery-only") && text.contains("dp"),
        "{text}"
    );
}

#[test]
fn bad_strategy_lists_are_clear_errors() {
    for (list, needle) in [
        ("greedy", "unknown strategy"),
        ("battery-only,,", "battery-only"),
        ("", "no strategy"),
        ("constant-split=1.5", "[0, 1]"),
        ("mpc=-3", "must lie in [1, 1e6] s"),
        ("mpc=soon", "soon"),
        ("rules", "rules=FILE"),
        ("policy=", "policy=BLOB"),
        ("dp=3", "takes no value"),
        ("policy=/no/such.bin", "/no/such.bin"),
    ] {
        let o = hess(&[
            "compare",
            "--vehicle",
            "sedan",
            "--cycle",
            "cltc_p",
            "--sc",
            "109s1p",
            "--strategies",
            list,
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        if list == "battery-only,," {
            // empty entries are ignored: this one is valid
            assert!(o.status.success(), "{list}: {err}");
            continue;
        }
        assert!(!o.status.success(), "`{list}` should fail");
        assert!(!err.contains("panicked"), "{list}: {err}");
        assert!(
            err.contains(needle),
            "`{list}`: `{needle}` missing from {err}"
        );
    }
    // compare needs an SC pack, and an initial SoC inside the window
    let o = hess(&["compare", "--vehicle", "sedan"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("--sc"));
    let o = hess(&[
        "compare",
        "--vehicle",
        "sedan",
        "--sc",
        "109s1p",
        "--soc0",
        "0.3",
    ]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("0.3"));
}
