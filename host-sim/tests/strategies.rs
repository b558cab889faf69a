//! The strategies of the `--strategy` syntax (MODEL.md §11) on the plant:
//!
//! - the MPC with its horizon over the whole cycle is the DP (same grid, same controls);
//! - every strategy keeps SoC_sc inside the SC window at every step, on every vehicle's default
//!   cycle from 0.75 (fast) and on every built-in cycle × vehicle from the window's edges too
//!   (`#[ignore]`d: minutes).

use hess::config::Preset;
use hess::cycle::{Cycle, CycleSource};
use hess::ems::mpc::Mpc;
use hess::ems::{rule, StrategySpec};
use hess::sim::scenario::{Scenario, ScenarioSpec};
use hess::sim::strategy::sil::paper_sc_for;
use std::path::{Path, PathBuf};

/// The first `steps` steps of a built-in cycle, as a cycle of its own.
fn head(name: &str, steps: usize) -> Cycle {
    let text = Cycle::builtin(name).unwrap().to_csv_string();
    let cut: Vec<&str> = text.lines().take(steps + 2).collect();
    Cycle::from_csv_str(
        &format!("{name} (first {steps} s)"),
        &(cut.join("\n") + "\n"),
        CycleSource::Generated,
    )
    .unwrap()
}

#[test]
fn mpc_over_the_whole_cycle_is_the_dp() {
    for (vehicle, cycle, sc, steps) in [
        ("sedan", "cltc_p", "109s1p", 240),
        ("truck", "chtc_ht", "200s5p", 160),
    ] {
        let preset = Preset::load(vehicle).unwrap();
        let c = head(cycle, steps);
        let scen = Scenario::new(&preset, &c, Some(sc.parse().unwrap()), None).unwrap();
        assert_eq!(scen.demand.steps.len(), steps);
        for soc0 in [0.75, 0.62] {
            let mut dp = StrategySpec::Dp.build(&scen, soc0).unwrap();
            let d = scen.run(dp.as_mut(), soc0, true);
            // a horizon of the whole cycle: every window reaches the cycle's end, where the
            // terminal rule is the DP's, so each solve is the DP's tail problem from the state
            let mut mpc = Mpc::new(&scen, steps as f64).unwrap();
            let m = scen.run(&mut mpc, soc0, true);
            assert_eq!(mpc.stats.extended_steps, 0);
            assert_eq!(mpc.stats.infeasible_steps, 0);
            let differ = d
                .trace
                .iter()
                .zip(&m.trace)
                .filter(|(a, b)| a.u_w != b.u_w)
                .count();
            assert_eq!(differ, 0, "{vehicle} from {soc0}: {differ} controls differ");
            let (a, b) = (d.summary.cost_cny, m.summary.cost_cny);
            assert!(
                (a - b).abs() <= 1e-12 * a.abs(),
                "{vehicle} from {soc0}: DP {a} vs MPC {b}"
            );
            assert_eq!(d.summary.final_soc_sc, m.summary.final_soc_sc);
        }
    }
}

#[test]
fn a_short_horizon_still_ends_in_the_terminal_band() {
    let preset = Preset::load("bus").unwrap();
    let c = head("china_city_bus", 300);
    let scen = Scenario::new(&preset, &c, Some("166s1p".parse().unwrap()), None).unwrap();
    for soc0 in [0.5, 0.75, 0.95] {
        let mut mpc = Mpc::new(&scen, 10.0).unwrap();
        let r = scen.run(&mut mpc, soc0, false);
        let end = r.summary.final_soc_sc.unwrap();
        assert!((end - 0.75).abs() <= 0.001, "from {soc0}: ends at {end}");
        assert_eq!(mpc.stats.infeasible_steps, 0);
        assert_eq!(
            r.summary.sc_limited_steps, 0,
            "the MPC's commands are feasible"
        );
    }
}

fn placeholder() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../firmware-example/weights/placeholder.bin")
}

/// Every strategy for `vehicle`: the rules are extracted once from its default cycle.
fn strategies(vehicle: &str, dir: &Path) -> Vec<StrategySpec> {
    let sc = paper_sc_for(vehicle).unwrap();
    let inputs = ScenarioSpec {
        vehicle,
        sc: Some(sc),
        ..Default::default()
    }
    .load()
    .unwrap();
    let file = dir.join(format!("{vehicle}.toml"));
    rule::extract(&inputs).unwrap().write(&file).unwrap();
    [
        "battery-only".to_string(),
        "constant-split=0.5".into(),
        "constant-split=1".into(),
        format!("rules={}", file.display()),
        "mpc".into(),
        format!("policy={}:f32", placeholder().display()),
        format!("policy={}:int", placeholder().display()),
        "dp".into(),
    ]
    .iter()
    .map(|s| s.parse().unwrap())
    .collect()
}

/// Run every strategy on `vehicle` × `cycle`; false if the vehicle cannot drive the cycle at all
/// (a single-speed motor above n_max, MODEL.md §2).
fn keeps_window(vehicle: &str, cycle: &str, specs: &[StrategySpec], all_soc0: bool) -> bool {
    let spec = ScenarioSpec {
        vehicle,
        cycle: Some(cycle),
        sc: paper_sc_for(vehicle),
        ..Default::default()
    };
    let inputs = spec.load().unwrap();
    let scen = match inputs.scenario() {
        Ok(s) => s,
        Err(e) => {
            let e = format!("{e:#}");
            assert!(e.contains("exceeds n_max"), "{vehicle} {cycle}: {e}");
            return false;
        }
    };
    let (lo, hi) = (inputs.preset.sc_cell.soc_min, inputs.preset.sc_cell.soc_max);
    for s in specs {
        let soc0s = if all_soc0 {
            vec![lo, 0.75, hi]
        } else {
            vec![0.75]
        };
        for soc0 in soc0s {
            let mut strat = match s.build(&scen, soc0) {
                Ok(x) => x,
                // the DP may have no feasible trajectory to 0.75 from a window edge
                Err(e) if *s == StrategySpec::Dp => {
                    assert!(format!("{e:#}").contains("no feasible"), "{e:#}");
                    continue;
                }
                Err(e) => panic!("{vehicle} {cycle} {s}: {e:#}"),
            };
            let r = scen.run(strat.as_mut(), soc0, true);
            for t in &r.trace {
                assert!(
                    (lo..=hi).contains(&t.soc_sc),
                    "{vehicle} {cycle} {s} from {soc0}: SoC_sc {} at step {}",
                    t.soc_sc,
                    t.k
                );
            }
            let end = r.summary.final_soc_sc.unwrap();
            assert!(
                (lo..=hi).contains(&end),
                "{vehicle} {cycle} {s}: ends at {end}"
            );
        }
    }
    true
}

#[test]
fn every_strategy_keeps_the_soc_window_on_the_default_cycles() {
    let dir = tempfile::tempdir().unwrap();
    for vehicle in ["sedan", "suv", "bus", "truck"] {
        let specs = strategies(vehicle, dir.path());
        let cycle = Preset::load(vehicle).unwrap().default_cycle;
        assert!(keeps_window(vehicle, &cycle, &specs, false));
    }
}

#[test]
#[ignore = "slow: every built-in cycle × vehicle × strategy from SoC_sc,0 0.5, 0.75 and 1 (minutes)"]
fn every_strategy_keeps_the_soc_window_on_every_builtin_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let mut ran = 0;
    for vehicle in ["sedan", "suv", "bus", "truck"] {
        let specs = strategies(vehicle, dir.path());
        for cycle in Cycle::builtin_names() {
            ran += usize::from(keeps_window(vehicle, cycle, &specs, true));
        }
    }
    // 48 pairs, of which 10 are beyond a motor's n_max (bus: 7, truck: 3)
    assert_eq!(ran, 38);
}

#[test]
fn tab_comp_and_figures_9_to_11() {
    use hess::report::tables;
    let dir = tempfile::tempdir().unwrap();
    let runs = tables::strategy_runs(
        dir.path(),
        &hess::io::policies::PolicySet::Dir(dir.path().join("no-policies")),
    )
    .unwrap();
    // the rules: one file per vehicle, extracted on its first scenario's cycle
    for f in [
        "rules_sedan_cltc_p.toml",
        "rules_suv_cltc_p.toml",
        "rules_bus_china_city_bus.toml",
        "rules_truck_chtc_ht.toml",
    ] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    let rows = tables::tab_comp_rows(&runs);
    assert_eq!(rows.len(), 6 * 7);
    for r in &rows {
        match r.method.as_str() {
            "Bat-only" | "DP" | "Rule" | "MPC" => {
                assert_eq!(r.status, "ours", "{} {}", r.scenario, r.method);
                assert!(r.cost_per_100km.is_some_and(|c| c > 0.0));
            }
            _ => {
                assert_eq!(r.status, "missing", "{} {}", r.scenario, r.method);
                assert!(r.cost_per_100km.is_none() && r.final_soc_sc.is_none());
                assert!(r.gap_to_dp_pct.is_none() && r.diff_pct.is_none());
            }
        }
        if r.method == "DP" || r.method == "MPC" {
            let end = r.final_soc_sc.unwrap();
            assert!(
                (end - 0.75).abs() <= 0.001,
                "{} {}: {end}",
                r.scenario,
                r.method
            );
        }
        if r.method == "DP" {
            assert_eq!(r.gap_to_dp_pct, Some(0.0));
        }
    }
    // the mine cycles run the Truck CHTC rules, as in the paper
    for r in rows.iter().filter(|r| r.method == "Rule") {
        let want = if r.vehicle == "truck" {
            "Truck CHTC"
        } else {
            r.scenario.as_str()
        };
        assert_eq!(r.rules_from.as_deref(), Some(want));
    }
    let md = tables::tab_comp_markdown(&rows);
    assert!(md.contains("missing (paper 19.25 / 0.77)"), "{md}");
    assert!(md.contains("| MPC² |") && md.contains("| Rule¹ |"));
    // Figs. 9–11 from the same runs (rows: battery-only, DP, Rule, MPC)
    use hess::report::figures::{self, CostBar, Labelled};
    fn lab<'a>(c: &'a hess::ems::compare::Comparison, i: usize, label: &'a str) -> Labelled<'a> {
        Labelled {
            label,
            trace: &c.runs[i].trace,
            light: label == "Rule",
        }
    }
    let c = &runs[2].comparison;
    let f9 = dir.path().join("fig9.svg");
    figures::fig9(
        &lab(c, 3, "MPC"),
        &c.runs[1].trace,
        &[lab(c, 3, "MPC"), lab(c, 2, "Rule")],
        "Bus",
        &f9,
    )
    .unwrap();
    let panels10: Vec<_> = runs
        .iter()
        .map(|r| {
            let c = &r.comparison;
            (
                r.scenario.label.to_string(),
                vec![lab(c, 0, "battery-only"), lab(c, 3, "MPC"), lab(c, 1, "DP")],
            )
        })
        .collect();
    let f10 = dir.path().join("fig10.svg");
    figures::fig10(&panels10, &f10).unwrap();
    let panels11: Vec<_> = runs
        .iter()
        .map(|r| {
            let bars = r
                .comparison
                .rows
                .iter()
                .map(|row| CostBar {
                    label: row.strategy.clone(),
                    traction: row.cost_traction_per_100km,
                    loss: row.cost_loss_per_100km,
                    degradation: row.cost_degradation_per_100km,
                })
                .collect();
            (r.scenario.label.to_string(), bars)
        })
        .collect();
    let f11 = dir.path().join("fig11.svg");
    figures::fig11(&panels11, &f11).unwrap();
    for (f, needles) in [
        (
            &f9,
            vec!["Fig. 9", "MPC power split", "DP power split", "Rule"],
        ),
        (&f10, vec!["Fig. 10", "Truck Uphill", "battery-only"]),
        (&f11, vec!["Fig. 11", "degradation", "battery-only"]),
    ] {
        let svg = std::fs::read_to_string(f).unwrap();
        assert!(svg.starts_with("<svg"), "{}", f.display());
        for n in needles {
            assert!(svg.contains(n), "{}: no `{n}`", f.display());
        }
    }
    // Fig. 11 labels each bar with its total cost
    let svg11 = std::fs::read_to_string(&f11).unwrap();
    let dp_total = format!("{:.2}", runs[0].comparison.rows[1].cost_per_100km);
    assert!(svg11.contains(&dp_total), "no total {dp_total}");
    assert!(figures::fig11(&[], &f11).is_err());
}
