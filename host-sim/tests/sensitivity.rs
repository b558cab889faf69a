//! `hess sensitivity` (MODEL.md §12, Figs. 15–17): the JSON keys, the files of `--out`, the online
//! EMS through SIL, and the bad input (`--param`, `--values`, an out-of-range point).

mod common;
use common::{hess, ok_stdout};

use std::path::PathBuf;

fn placeholder() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../firmware-example/weights/placeholder.bin")
}

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_str(&ok_stdout(args)).unwrap()
}

#[test]
fn json_keys_and_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let v = json(&[
        "sensitivity",
        "--param",
        "temp",
        "--values",
        "5,45",
        "--vehicle",
        "bus",
        "--ems",
        "dp",
        "--json",
        "--out",
        out,
    ]);
    assert_eq!(v["point_count"], 2);
    let s = &v["studies"][0];
    assert_eq!(s["param"], "temp");
    assert_eq!(s["keys"][0], "aging.temp_k");
    let pts = s["points"].as_array().unwrap();
    assert_eq!(pts.len(), 2);
    for key in [
        "param",
        "value",
        "overrides",
        "label",
        "vehicle",
        "cycle",
        "sc",
        "era",
        "ems",
        "battery_only_capacity_loss_pct",
        "ems_capacity_loss_pct",
        "degradation_reduction_pct",
        "battery_only_cost_per_100km",
        "ems_cost_per_100km",
        "cost_reduction_pct",
        "dp_cost_reduction_pct",
        "mass_ratio_pct",
        "volume_ratio_pct",
    ] {
        assert!(pts[0].get(key).is_some(), "missing {key}");
    }
    assert_eq!(pts[0]["overrides"], "aging.temp_k=278.15");
    let loss = |i: usize| pts[i]["battery_only_capacity_loss_pct"].as_f64().unwrap();
    assert!(loss(1) > loss(0), "Arrhenius: 45 °C ages faster than 5 °C");
    for f in [
        "sensitivity.json",
        "sensitivity_temp.csv",
        "sensitivity_temp.md",
        "fig15_temp.svg",
    ] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
}

/// ssb-degradation runs in the solid-state era whatever `--era` says; a policy runs through SIL.
#[test]
fn ssb_era_and_policy_ems() {
    let spec = format!("policy={}", placeholder().display());
    let v = json(&[
        "sensitivity",
        "--param",
        "ssb-degradation",
        "--values",
        "0.5,2",
        "--vehicle",
        "bus",
        "--era",
        "2026",
        "--ems",
        &spec,
        "--json",
    ]);
    let pts = v["studies"][0]["points"].as_array().unwrap();
    for p in pts {
        assert_eq!(p["era"], "2030+");
        assert!(p["ems"].as_str().unwrap().starts_with("policy="), "{p}");
    }
    let loss = |i: usize| pts[i]["ems_capacity_loss_pct"].as_f64().unwrap();
    assert!(loss(1) > loss(0));
}

#[test]
fn bad_input_is_named() {
    for (args, want) in [
        (vec!["--param", "humidity", "--vehicle", "bus"], "humidity"),
        (
            vec!["--param", "temp", "--values", "5,hot", "--vehicle", "bus"],
            "`hot`",
        ),
        (
            vec![
                "--param",
                "electricity",
                "--values",
                "60",
                "--vehicle",
                "bus",
            ],
            "prices.electricity_cny_kwh",
        ),
        (
            vec!["--param", "temp", "--vehicle", "bus", "--era", "1999"],
            "1999",
        ),
    ] {
        let mut a = vec!["sensitivity"];
        a.extend(args.iter().copied());
        let o = hess(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{a:?}");
        assert!(err.contains(want), "{a:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
