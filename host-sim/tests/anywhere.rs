//! Results never depend on the working directory: the shipped policies are built into `hess`
//! (`io::policies`), so the same command gives the same JSON at the repository root and in an
//! empty directory, and every row names the policy it ran and its fingerprint.

mod common;
use common::repo;
use std::path::Path;
use std::process::Command;

/// `hess args` run in `dir`: its JSON, with the wall times (which differ between runs) removed.
fn json_in(dir: &Path, args: &[&str]) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_hess"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run hess");
    assert!(
        o.status.success(),
        "{args:?} in {}: {}",
        dir.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    strip_times(&mut v);
    v
}

fn strip_times(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(m) => {
            m.retain(|k, _| !k.ends_with("time_s"));
            m.values_mut().for_each(strip_times);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(strip_times),
        _ => {}
    }
}

const SEDAN_DRL_BC: &str = "builtin:drl-bc/sedan-cltc_p-109s1p";

/// The blob's CRC-32 as `hess weights inspect` prints it for the repository's file.
fn crc_of_file(rel: &str) -> String {
    let v = json_in(&repo(), &["weights", "inspect", rel, "--json"]);
    format!("crc32:{}", v["crc32"].as_str().unwrap())
}

#[test]
fn same_json_at_the_repository_root_and_in_an_empty_directory() {
    let empty = tempfile::tempdir().unwrap();
    let policy = format!("battery-only,policy={SEDAN_DRL_BC}:int");
    let commands: [&[&str]; 5] = [
        &[
            "feasibility",
            "--vehicle",
            "sedan",
            "--era",
            "2026",
            "--json",
        ],
        &[
            "sensitivity",
            "--vehicle",
            "sedan",
            "--param",
            "temp",
            "--values",
            "25",
            "--json",
        ],
        &["policies", "--training-only", "--json"],
        &[
            "compare",
            "--vehicle",
            "sedan",
            "--sc",
            "109s1p",
            "--strategies",
            &policy,
            "--json",
        ],
        &[
            "sil",
            "--vehicle",
            "sedan",
            "--weights",
            SEDAN_DRL_BC,
            "--json",
        ],
    ];
    for args in commands {
        let at_root = json_in(&repo(), args);
        let elsewhere = json_in(empty.path(), args);
        assert_eq!(at_root, elsewhere, "{args:?}");
    }
    // nothing was written into the empty directory
    assert_eq!(std::fs::read_dir(empty.path()).unwrap().count(), 0);
}

#[test]
fn rows_name_the_builtin_policy_and_its_fingerprint() {
    let crc = crc_of_file("policies/drl-bc/sedan-cltc_p-109s1p.bin");
    let empty = tempfile::tempdir().unwrap();
    let f = json_in(
        empty.path(),
        &[
            "feasibility",
            "--vehicle",
            "sedan",
            "--era",
            "2026",
            "--json",
        ],
    );
    let row = &f["rows"][0];
    assert_eq!(row["ems"], "drl-bc", "{row}");
    assert_eq!(row["policy"], SEDAN_DRL_BC);
    assert_eq!(row["policy_fingerprint"], crc.as_str());
    let note = row["ems_note"].as_str().unwrap();
    assert!(note.contains(SEDAN_DRL_BC) && note.contains(&crc), "{note}");
    // the built-in copy is the repository's file byte for byte: same figures from --policies
    let from_dir = json_in(
        &repo(),
        &[
            "feasibility",
            "--vehicle",
            "sedan",
            "--era",
            "2026",
            "--policies",
            "policies",
            "--json",
        ],
    );
    let r2 = &from_dir["rows"][0];
    assert_eq!(r2["policy"], "policies/drl-bc/sedan-cltc_p-109s1p.bin");
    assert_eq!(r2["policy_fingerprint"], row["policy_fingerprint"]);
    assert_eq!(r2["ems_cost_per_100km"], row["ems_cost_per_100km"]);
    // `hess weights inspect` reads the built-in one too
    let v = json_in(
        empty.path(),
        &["weights", "inspect", SEDAN_DRL_BC, "--json"],
    );
    assert_eq!(format!("crc32:{}", v["crc32"].as_str().unwrap()), crc);
    assert_eq!(v["file"], SEDAN_DRL_BC);
    // every policy row of `hess policies` carries its name and fingerprint
    let p = json_in(empty.path(), &["policies", "--training-only", "--json"]);
    let rows = p["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 18, "3 methods × 6 paper scenarios");
    for r in rows {
        let blob = r["policy_blob"].as_str().unwrap();
        let rel = format!(
            "policies/{}.bin",
            blob.strip_prefix("builtin:").expect("a built-in name")
        );
        assert_eq!(r["policy_fingerprint"], crc_of_file(&rel).as_str(), "{r}");
    }
}

#[test]
fn an_unknown_builtin_or_a_directory_of_the_old_layout_is_a_named_error() {
    let o = common::hess(&[
        "sil",
        "--vehicle",
        "sedan",
        "--weights",
        "builtin:drl-bc/sedan-nowhere-1s1p",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("builtin:drl-bc/sedan-nowhere-1s1p") && err.contains(SEDAN_DRL_BC),
        "{err}"
    );
    // `--policies` takes a directory laid out like policies/, never silently the DP instead
    let old = repo().join("policies/drl-bc");
    let o = common::hess(&[
        "feasibility",
        "--vehicle",
        "sedan",
        "--policies",
        old.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("no drl-bc/ folder"), "{err}");
}
