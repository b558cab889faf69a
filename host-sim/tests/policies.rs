//! `hess policies`: shipped policies through SIL on their training and unseen cycles.

mod common;
use common::{hess, ok_stdout};
use std::path::Path;

/// A policies directory holding the placeholder blob as the Sedan's BC and DRL-BC policies.
fn policies_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let blob =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware-example/weights/placeholder.bin");
    for m in ["bc", "drl-bc"] {
        std::fs::create_dir_all(dir.path().join(m)).unwrap();
        std::fs::copy(&blob, dir.path().join(m).join("sedan-cltc_p-109s1p.bin")).unwrap();
    }
    dir
}

#[test]
fn json_rows_have_the_training_and_unseen_cycles_with_dp_gaps() {
    let dir = policies_dir();
    let out = ok_stdout(&["policies", "--dir", dir.path().to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = v["rows"].as_array().unwrap();
    // two methods × (cltc_p + the car class's other cycles: udds, nedc, wltc_3b, hwfet)
    assert_eq!(rows.len(), 10);
    let cycles: Vec<&str> = rows.iter().map(|r| r["cycle"].as_str().unwrap()).collect();
    assert_eq!(&cycles[..2], &["cltc_p", "cltc_p"]);
    for r in rows {
        assert_eq!(r["unseen"].as_bool().unwrap(), r["cycle"] != "cltc_p");
        let gap = r["gap_to_dp_corrected_pct"].as_f64().unwrap();
        // the placeholder is no optimum: positive gap, and both actor paths within 0.5 points
        assert!(gap > 0.0, "{r}");
        let int_gap = r["int_gap_to_dp_corrected_pct"].as_f64().unwrap();
        assert!((gap - int_gap).abs() < 0.5, "{r}");
        let dp = r["dp_cost_per_100km"].as_f64().unwrap();
        let corr = r["corrected_cost_per_100km"].as_f64().unwrap();
        assert!((100.0 * (corr - dp) / dp - gap).abs() < 0.2, "{r}");
    }
    let text = ok_stdout(&[
        "policies",
        "--dir",
        dir.path().to_str().unwrap(),
        "--training-only",
    ]);
    assert!(text.contains("### Training cycle") && !text.contains("### Unseen"));
}

/// The specialists fly as the general policies do: their own cycle from five starts (role
/// `train`), every other car-class cycle from 0.75 (role `test`), both paths, the preset's
/// ±0.001 band; every gap is the one its costs give, and the summary has the DRL-BC rows only.
#[test]
fn specialist_rows_cover_other_starts_and_every_other_class_cycle() {
    let dir = policies_dir();
    let d = dir.path().to_str().unwrap();
    let out = ok_stdout(&["policies", "--specialists", "--dir", d, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = v["rows"].as_array().unwrap();
    // two methods × (cltc_p × 5 starts + 4 other cycles) × two paths
    assert_eq!(rows.len(), 2 * (5 + 4) * 2);
    for r in rows {
        let own = r["cycle"] == "cltc_p";
        assert_eq!(r["role"], if own { "train" } else { "test" }, "{r}");
        if !own {
            assert_eq!(r["soc_sc0"], 0.75, "{r}");
        }
        assert_eq!(r["band"], 0.001, "{r}");
        assert_eq!(r["sensing"], "exact", "{r}");
        let fin = r["final_soc_sc"].as_f64().unwrap();
        assert_eq!(r["in_band"], (fin - 0.75).abs() <= 0.001, "{r}");
        let dp = r["dp_corrected_cost_cny"].as_f64().unwrap();
        let corr = r["corrected_cost_cny"].as_f64().unwrap();
        let gap = r["gap_to_dp_corrected_pct"].as_f64().unwrap();
        assert!((100.0 * (corr - dp) / dp - gap).abs() < 1e-9, "{r}");
        assert!(gap > 0.0, "{r}");
    }
    let starts: Vec<f64> = rows
        .iter()
        .filter(|r| {
            r["cycle"] == "cltc_p" && r["path"] == "f32" && r["policy"] == "bc/sedan-cltc_p-109s1p"
        })
        .map(|r| r["soc_sc0"].as_f64().unwrap())
        .collect();
    assert_eq!(starts, [0.75, 0.65, 0.70, 0.80, 0.85]);
    let md = ok_stdout(&["policies", "--specialists", "--dir", d]);
    assert!(
        md.contains("### drl-bc/sedan-cltc_p-109s1p") && md.contains("### bc/sedan-cltc_p-109s1p")
    );
    assert!(md.contains("| hwfet | 0.75 | exact | test |"), "{md}");
}

#[test]
fn missing_or_empty_policies_directory_is_a_named_error() {
    let o = hess(&["policies", "--dir", "/nonexistent/policies"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/policies"));
    let empty = tempfile::tempdir().unwrap();
    let o = hess(&["policies", "--dir", empty.path().to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no shipped policy"));
}

/// A policies directory holding the placeholder blob as the general Sedan policy, with the
/// summary fields `hess policies --general` reads.
fn general_dir(summary: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let blob =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware-example/weights/placeholder.bin");
    let g = dir.path().join("general");
    std::fs::create_dir_all(&g).unwrap();
    std::fs::copy(&blob, g.join("sedan.bin")).unwrap();
    std::fs::write(g.join("sedan.json"), summary).unwrap();
    dir
}

const SEDAN_SUMMARY: &str = r#"{"config": {"vehicle": "sedan", "sc": "109s1p", "era": null, "seed": 1, "band": 0.02, "synth_duration_s": 0}, "drives": []}"#;

/// Every cycle of the car class in its role, from three starts, on both paths; the test cycles
/// also with the four robustness variants; every gap is the one its costs give.
#[test]
fn general_rows_cover_every_role_start_and_sensing_variant() {
    let dir = general_dir(SEDAN_SUMMARY);
    let out = ok_stdout(&[
        "policies",
        "--general",
        "--dir",
        dir.path().to_str().unwrap(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = v["rows"].as_array().unwrap();
    // 5 cycles × 3 starts + 2 test cycles × 4 variants, two paths each
    assert_eq!(rows.len(), 2 * (5 * 3 + 2 * 4));
    let role = |c: &str| match c {
        "cltc_p" | "udds" => "train",
        "nedc" => "validation",
        "wltc_3b" | "hwfet" => "test",
        other => panic!("{other} is not a car-class cycle"),
    };
    for r in rows {
        let cycle = r["cycle"].as_str().unwrap();
        assert_eq!(r["role"], role(cycle), "{r}");
        if r["sensing"] != "exact" {
            assert_eq!(r["role"], "test", "{r}");
            assert_eq!(r["soc_sc0"], 0.75, "{r}");
        }
        let dp = r["dp_corrected_cost_cny"].as_f64().unwrap();
        let corr = r["corrected_cost_cny"].as_f64().unwrap();
        let gap = r["gap_to_dp_corrected_pct"].as_f64().unwrap();
        assert!((100.0 * (corr - dp) / dp - gap).abs() < 1e-9, "{r}");
        // the placeholder is no optimum
        assert!(gap > 0.0, "{r}");
    }
    let md = ok_stdout(&[
        "policies",
        "--general",
        "--dir",
        dir.path().to_str().unwrap(),
    ]);
    assert!(md.contains("### sedan") && md.contains("| wltc_3b | 0.75 | trip unknown | test |"));
}

#[test]
fn general_policy_without_its_summary_or_class_is_a_named_error() {
    let dir = general_dir(SEDAN_SUMMARY);
    std::fs::remove_file(dir.path().join("general/sedan.json")).unwrap();
    let o = hess(&[
        "policies",
        "--general",
        "--dir",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("sedan.json"));
    let dir = general_dir(r#"{"config": {"vehicle": "sedan"}}"#);
    let o = hess(&[
        "policies",
        "--general",
        "--dir",
        dir.path().to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("config.sc missing"));
    let empty = tempfile::tempdir().unwrap();
    let o = hess(&[
        "policies",
        "--general",
        "--dir",
        empty.path().to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("no general policy"));
}
