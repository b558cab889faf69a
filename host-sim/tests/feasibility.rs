//! The feasibility analysis (MODEL.md §12): each era re-solved, the command's JSON keys and
//! files, the EMS choice (shipped policy, `--ems`), and the bad-input catalogue of `hess feasibility`.

mod common;
use common::{hess, ok_stdout};

use hess::feasibility::{self, solve_dp, EmsChoice, Sizes, Target};
use hess::sim::scenario::Scenario;
use hess::sim::strategy::Replay;
use std::path::{Path, PathBuf};

fn placeholder() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../firmware-example/weights/placeholder.bin")
}

fn truck_chtc() -> Target {
    Target::single("truck", Some("chtc_ht"), Some("200s5p"), &Sizes::Paper).unwrap()
}

/// The 2030+ row is a DP solved at 2030+ prices and battery, not the 2026 optimum rescaled or
/// replayed: the re-solved optimum beats the 2026 controls in the 2030+ plant, its controls
/// differ, and its reductions are not 2026's.
#[test]
fn era_resolve_is_not_a_rescaled_2026() {
    let t = truck_chtc();
    let p = &t.preset;
    let soc0 = p.dp.soc_final;
    let (e26, e30p) = (p.era("2026").unwrap(), p.era("2030+").unwrap());
    assert_eq!(e30p.battery_capacity_factor, 2.0);
    let row = feasibility::evaluate(&t, e30p, &EmsChoice::Dp, Default::default()).unwrap();
    let row26 = feasibility::evaluate(&t, e26, &EmsChoice::Dp, Default::default()).unwrap();
    let s26 = Scenario::with_era(p, &t.cycle, Some(t.sc), e26).unwrap();
    let s30 = Scenario::with_era(p, &t.cycle, Some(t.sc), e30p).unwrap();
    let (dp26, dp30) = (solve_dp(&s26, soc0).unwrap(), solve_dp(&s30, soc0).unwrap());
    assert_eq!(row.dp_cost_per_100km, dp30.run.summary.cost_per_100km);
    assert_eq!(row.ems_cost_per_100km, row.dp_cost_per_100km);
    assert_ne!(
        dp26.u_w, dp30.u_w,
        "2030+ prices and battery change the optimum"
    );
    let replayed = s30
        .run(
            &mut Replay {
                label: "2026 DP".into(),
                u_w: dp26.u_w.clone(),
            },
            soc0,
            false,
        )
        .summary;
    assert!(
        row.dp_cost_per_100km < replayed.cost_per_100km,
        "re-solved {} vs the 2026 controls {}",
        row.dp_cost_per_100km,
        replayed.cost_per_100km
    );
    // the 2030+ battery halves the C-rate (less to protect) and prices degradation higher
    assert!(row.degradation_reduction_pct < row26.degradation_reduction_pct);
    assert!(row.cost_reduction_pct > row26.cost_reduction_pct + 1.0);
    // its asset value is the doubled capacity at the solid-state price
    let ratio = row.battery_asset_cny / row26.battery_asset_cny;
    let want = 2.0 * e30p.battery_cny_kwh / e26.battery_cny_kwh;
    assert!((ratio - want).abs() < 1e-9 * want, "{ratio} vs {want}");
    // the physical ratios do not change with the era
    assert_eq!(row.mass_ratio_pct, row26.mass_ratio_pct);
    assert_eq!(row.volume_ratio_pct, row26.volume_ratio_pct);
}

/// The keys the issue lists, on every row, and the scores follow from the ratios.
#[test]
fn json_rows_have_the_keys() {
    let out = ok_stdout(&[
        "feasibility",
        "--vehicle",
        "bus",
        "--era",
        "all",
        "--ems",
        "dp",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3, "one row per era");
    let eras: Vec<&str> = rows.iter().map(|r| r["era"].as_str().unwrap()).collect();
    assert_eq!(eras, ["2026", "2030", "2030+"]);
    for r in rows {
        for k in [
            "vehicle",
            "cycle",
            "era",
            "score_degradation",
            "score_cost",
            "score_sc_cost",
            "score_mass",
            "score_placement",
            "degradation_reduction_pct",
            "cost_reduction_pct",
            "sc_cost_ratio_pct",
            "mass_ratio_pct",
            "volume_ratio_pct",
            "payback_years",
            "verdict",
            "deciding_dimension",
            "ems",
        ] {
            assert!(r.get(k).is_some_and(|x| !x.is_null()), "missing {k} in {r}");
        }
        assert_eq!(r["ems"], "dp");
        // placement: 45 % → 0 points, 0 % → 100 (MODEL.md §12)
        let vol = r["volume_ratio_pct"].as_f64().unwrap();
        let score = r["score_placement"].as_f64().unwrap();
        assert!((score - 100.0 * (45.0 - vol) / 45.0).abs() < 1e-9);
    }
    assert_eq!(v["claims"].as_array().unwrap().len(), 4);
    assert!(!v["breakeven"].as_array().unwrap().is_empty());
}

#[test]
fn out_writes_tables_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f");
    let text = ok_stdout(&[
        "feasibility",
        "--vehicle",
        "truck",
        "--cycle",
        "mine_uphill",
        "--era",
        "2026",
        "--ems",
        "dp",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        text.contains("Truck Uphill") && text.contains("mine-below-threshold"),
        "{text}"
    );
    for f in [
        "feasibility.json",
        "feasibility.csv",
        "feasibility_scores.md",
        "feasibility_payback.md",
        "feasibility_recommendations.md",
        "feasibility_paper.md",
        "fig12_radar.svg",
        "fig13_bubble.svg",
        "fig14_fc.svg",
        "breakeven_truck.svg",
    ] {
        let body = std::fs::read_to_string(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(body.len() > 100, "{f}");
        if f.ends_with(".svg") {
            assert!(body.contains("<svg"), "{f}");
        }
    }
    let rec = std::fs::read_to_string(out.join("feasibility_recommendations.md")).unwrap();
    assert!(
        rec.contains("infeasible") && rec.contains("operation-cost reduction"),
        "{rec}"
    );
}

/// The online EMS: a blob given by --ems, the shipped policy found by name, the DP otherwise.
#[test]
fn ems_policy_shipped_and_dp() {
    let blob = placeholder();
    let spec = format!("policy={}", blob.display());
    let out = ok_stdout(&[
        "feasibility",
        "--vehicle",
        "bus",
        "--era",
        "2026",
        "--ems",
        &spec,
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let r = &v["rows"][0];
    assert!(r["ems"].as_str().unwrap().starts_with("policy="), "{r}");
    assert_ne!(r["ems_cost_per_100km"], r["dp_cost_per_100km"]);
    // a shipped policy under --policies (laid out like policies/) is found by vehicle, cycle
    // and size, and the row names it with its fingerprint
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("drl-bc")).unwrap();
    std::fs::copy(
        &blob,
        dir.path().join("drl-bc/bus-china_city_bus-166s1p.bin"),
    )
    .unwrap();
    let run = |policies: &Path| {
        let out = ok_stdout(&[
            "feasibility",
            "--vehicle",
            "bus",
            "--era",
            "2026",
            "--policies",
            policies.to_str().unwrap(),
            "--json",
        ]);
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        (
            v["rows"][0]["ems"].as_str().unwrap().to_string(),
            v["rows"][0]["ems_note"].as_str().unwrap().to_string(),
        )
    };
    let (ems, note) = run(dir.path());
    assert_eq!(ems, "drl-bc");
    assert!(note.contains("bus-china_city_bus-166s1p.bin"), "{note}");
    let empty = tempfile::tempdir().unwrap();
    std::fs::create_dir(empty.path().join("drl-bc")).unwrap();
    let (ems, note) = run(empty.path());
    assert_eq!(ems, "dp");
    assert!(note.contains("no shipped policy"), "{note}");
}

/// Outside the preset's default era the shipped set flies the vehicle's general policy of that
/// era (`general/<vehicle>-<era>`, trained for the same pack); a set without one falls back to
/// the 2026 specialist and the row says so.
#[test]
fn other_eras_fly_the_era_policies() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies");
    let row = |policies: &Path, era: &str| {
        let out = ok_stdout(&[
            "feasibility",
            "--vehicle",
            "bus",
            "--era",
            era,
            "--policies",
            policies.to_str().unwrap(),
            "--json",
        ]);
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        v["rows"][0].clone()
    };
    let r = row(&repo, "2030+");
    assert_eq!(r["ems"], "general", "{r}");
    assert!(
        r["policy"]
            .as_str()
            .unwrap()
            .ends_with("general/bus-2030+.bin"),
        "{r}"
    );
    let r = row(&repo, "2026");
    assert_eq!(r["ems"], "drl-bc", "{r}");
    // a set with the specialists only
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("drl-bc")).unwrap();
    std::fs::copy(
        repo.join("drl-bc/bus-china_city_bus-166s1p.bin"),
        dir.path().join("drl-bc/bus-china_city_bus-166s1p.bin"),
    )
    .unwrap();
    let r = row(dir.path(), "2030");
    assert_eq!(r["ems"], "drl-bc", "{r}");
    let note = r["ems_note"].as_str().unwrap();
    assert!(
        note.contains("trained in era 2026") && note.contains("no general 2030 policy"),
        "{note}"
    );
}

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
fn bad_input_is_a_named_error() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.bin");
    std::fs::write(&junk, b"not a weights blob").unwrap();
    let junk_spec = format!("policy={}", junk.display());
    let f = "feasibility";
    assert_clean_error(
        &[f, "--vehicle", "bus", "--era", "2040"],
        &["unknown era `2040`", "2026"],
    );
    assert_clean_error(&[f, "--vehicle", "bus", "--ems", &junk_spec], &["junk.bin"]);
    assert_clean_error(
        &[f, "--vehicle", "bus", "--ems", "policy=/nonexistent/p.bin"],
        &["/nonexistent/p.bin"],
    );
    assert_clean_error(
        &[f, "--vehicle", "bus", "--ems", "mpc"],
        &["--ems mpc", "dp"],
    );
    assert_clean_error(&[f, "--vehicle", "bus", "--ems", "bogus"], &["bogus"]);
    assert_clean_error(&[f, "--paper", "--cycle", "cltc_p"], &["--paper"]);
    assert_clean_error(&[f, "--vehicle", "bus", "--paper"], &["--paper"]);
    assert_clean_error(&[f], &["--vehicle"]);
    assert_clean_error(&[f, "--vehicle", "lorry"], &["lorry"]);
    assert_clean_error(&[f, "--vehicle", "bus", "--sc", "12x"], &["--sc 12x"]);
    assert_clean_error(
        &[
            f,
            "--vehicle",
            "bus",
            "--sc",
            "166s1p",
            "--sizes",
            "selected",
        ],
        &["--sc and --sizes selected"],
    );
    // a shipped policy that does not load is an error, not a silent fall-back to the DP
    std::fs::create_dir(dir.path().join("drl-bc")).unwrap();
    std::fs::write(
        dir.path().join("drl-bc/bus-china_city_bus-166s1p.bin"),
        b"broken",
    )
    .unwrap();
    assert_clean_error(
        &[
            f,
            "--vehicle",
            "bus",
            "--policies",
            dir.path().to_str().unwrap(),
        ],
        &["shipped policy", "bus-china_city_bus-166s1p.bin"],
    );
    // a failed output leaves nothing half-written
    assert_clean_error(
        &[
            f,
            "--vehicle",
            "bus",
            "--era",
            "2026",
            "--ems",
            "dp",
            "--out",
            "/proc/hess-cannot",
        ],
        &["/proc/hess-cannot"],
    );
}

/// The paper's six scenarios in all three eras: every conclusion is evaluated, and the table has
/// a verdict for every scenario and era.
#[test]
#[ignore = "slow (18 DP solves and 52 for the break-even maps, several seconds on 2 cores); CI runs it with --include-ignored"]
fn paper_all_eras() {
    let out = ok_stdout(&[
        "feasibility",
        "--paper",
        "--era",
        "all",
        "--ems",
        "dp",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 18);
    for c in v["claims"].as_array().unwrap() {
        assert!(c["agrees"].is_boolean(), "not evaluated: {c}");
    }
    assert_eq!(v["breakeven"].as_array().unwrap().len(), 4);
    let cmp = v["paper_comparison"].as_array().unwrap();
    assert!(cmp.iter().any(|c| c["quantity"] == "f_c [mHz]"));
}

/// `--sizes selected` runs (or reuses) the sweep and evaluates the size it selects.
#[test]
#[ignore = "slow (the Bus's sizing sweep, tens of seconds on 2 cores); CI runs it with --include-ignored"]
fn sizes_selected_uses_the_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("size");
    let out = ok_stdout(&[
        "feasibility",
        "--vehicle",
        "bus",
        "--era",
        "2026",
        "--ems",
        "dp",
        "--sizes",
        "selected",
        "--size-dir",
        store.to_str().unwrap(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let r = &v["rows"][0];
    assert!(
        r["sizes"]
            .as_str()
            .unwrap()
            .starts_with("selected by the sweep"),
        "{r}"
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            std::fs::read_dir(&store)
                .unwrap()
                .map(|e| e.unwrap().path().join("summary.json"))
                .find(|p| p.exists())
                .unwrap(),
        )
        .unwrap(),
    )
    .unwrap();
    assert_eq!(r["sc"], summary["selected"]);
}
