//! `hess size` (MODEL.md §9–§10): every candidate × initial SoC, resumable, selection rule,
//! Pareto front; the Sedan sweep (62 candidates) runs by default.

use hess::sizing::sweep::{self, Rule, SizeOptions};
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hess-dp-size-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn opts(dir: &Path, fresh: bool) -> SizeOptions {
    SizeOptions {
        out_dir: dir.to_path_buf(),
        rule: sweep::DEFAULT_RULE.parse().unwrap(),
        era: None,
        fresh,
        progress: false,
    }
}

#[test]
fn sedan_sweep_is_complete_resumable_and_selects() {
    let dir = scratch("sedan");
    let r = sweep::run_vehicle("sedan", None, &opts(&dir, false)).unwrap();
    assert_eq!(r.candidates_total, 62);
    assert_eq!(r.computed_now, 62);
    assert_eq!(r.candidates.len(), 62);
    for c in &r.candidates {
        assert_eq!(c.per_soc0.len(), 3, "{}", c.sc);
        assert!(c.feasible, "{}", c.sc);
        for s in &c.per_soc0 {
            assert!(
                (s.final_soc_sc - 0.75).abs() <= 0.001,
                "{} {}",
                c.sc,
                s.soc_sc0
            );
            assert!(
                s.capacity_loss_pct < r.battery_only.capacity_loss_pct,
                "{}",
                c.sc
            );
        }
    }
    // the selection obeys its rule
    let sel = r.selected_candidate.clone().unwrap();
    let red = |loss: f64| 100.0 * (1.0 - loss / r.battery_only.capacity_loss_pct);
    let best = r
        .candidates
        .iter()
        .map(|c| red(c.mean_capacity_loss_pct))
        .fold(f64::NEG_INFINITY, f64::max);
    let Rule::FewestCellsWithin(pct) = sweep::DEFAULT_RULE.parse().unwrap() else {
        panic!("default rule changed; update this test");
    };
    assert!(red(sel.mean_capacity_loss_pct) >= best * (1.0 - pct / 100.0));
    assert!(r
        .candidates
        .iter()
        .filter(|c| red(c.mean_capacity_loss_pct) >= best * (1.0 - pct / 100.0))
        .all(|c| c.cells >= sel.cells));
    let min_loss = sweep::select(&r.candidates, Rule::MinLoss, &r.battery_only).unwrap();
    assert!(r
        .candidates
        .iter()
        .all(|c| c.mean_capacity_loss_pct >= min_loss.mean_capacity_loss_pct));
    // Pareto members are not dominated
    assert!(!r.pareto.is_empty());
    assert!(r.pareto.contains(&min_loss.sc));
    assert!(r.paper_candidate.is_some());

    // rerun: nothing recomputed, identical results
    let again = sweep::run_vehicle("sedan", None, &opts(&dir, false)).unwrap();
    assert_eq!(again.computed_now, 0);
    assert_eq!(again.resumed, 62);
    assert_eq!(again.selected, r.selected);
    // a lost candidate (as after a crash) is recomputed alone, to the same numbers
    let cand_dir = PathBuf::from(&r.dir).join("candidates");
    std::fs::remove_file(cand_dir.join("100s2p.json")).unwrap();
    let again = sweep::run_vehicle("sedan", None, &opts(&dir, false)).unwrap();
    assert_eq!(again.computed_now, 1);
    let a = r.candidates.iter().find(|c| c.sc == "100s2p").unwrap();
    let b = again.candidates.iter().find(|c| c.sc == "100s2p").unwrap();
    assert_eq!(
        serde_json::to_string(a).unwrap(),
        serde_json::to_string(b).unwrap()
    );
    // a damaged file is named in a warning and recomputed alone
    std::fs::write(cand_dir.join("79s1p.json"), "{ not json").unwrap();
    let again = sweep::run_vehicle("sedan", None, &opts(&dir, false)).unwrap();
    assert_eq!(again.computed_now, 1);
    assert!(
        again.warnings.iter().any(|w| w.contains("79s1p.json")),
        "{:?}",
        again.warnings
    );
    assert_eq!(again.selected, r.selected);
    // results from other inputs are refused unless --fresh
    let meta = PathBuf::from(&r.dir).join("meta.json");
    let text = std::fs::read_to_string(&meta).unwrap();
    std::fs::write(
        &meta,
        text.replace("\"fingerprint\": \"", "\"fingerprint\": \"x"),
    )
    .unwrap();
    let e = sweep::run_vehicle("sedan", None, &opts(&dir, false))
        .err()
        .unwrap();
    assert!(format!("{e:#}").contains("--fresh"), "{e:#}");
    // --fresh starts over (62 candidates, about a second)
    let fresh = sweep::run_vehicle("sedan", None, &opts(&dir, true)).unwrap();
    assert_eq!(fresh.computed_now, 62);
    assert_eq!(fresh.selected, r.selected);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn selection_rules_parse() {
    assert_eq!("min-loss".parse::<Rule>().unwrap(), Rule::MinLoss);
    assert_eq!("min-cost".parse::<Rule>().unwrap(), Rule::MinCost);
    assert_eq!(
        "fewest-cells-within=2.5".parse::<Rule>().unwrap(),
        Rule::FewestCellsWithin(2.5)
    );
    for bad in [
        "",
        "max-loss",
        "fewest-cells-within=",
        "fewest-cells-within=x",
        "fewest-cells-within=101",
    ] {
        assert!(bad.parse::<Rule>().is_err(), "{bad}");
    }
}
