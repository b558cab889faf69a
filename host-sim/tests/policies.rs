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
    // two methods × (cltc_p + wltc_3b, udds, hwfet)
    assert_eq!(rows.len(), 8);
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
