//! The DP's shortfall mode (MODEL.md §10): where the power limits cannot be met on some steps,
//! `hess dp` minimises the unserved energy and reports it instead of refusing. The Sedan on
//! CLTC-P with a raised cell resistance (`battery_cell.r_cell_ohm`): at 0.03 Ω the pack limit
//! V_oc²/(4R) and the SC's energy cannot cover the highway peaks; at 0.02 Ω every step can be
//! served, but the ordinary DP's grid cannot find it (an interpolation that touches an infeasible
//! node is infeasible, and over the peaks the feasible band shrinks to nothing).

mod common;
use common::hess;

use hess::api::{error_kind, ErrorKind};
use hess::config::Preset;
use hess::cycle::Cycle;
use hess::dp::{self, DpSetup, KernelMode, Shortfall};
use hess::report::text::{dp_text, step_ranges};

fn sedan_with_r_cell(r: f64) -> Preset {
    let mut p = Preset::load("sedan").unwrap();
    p.battery_cell.r_cell_ohm = r;
    p
}

fn cltc_p() -> Cycle {
    Cycle::builtin("cltc_p").unwrap()
}

/// A lower bound of the unserved energy of any trajectory of the DP's model \[kWh\]: over any
/// interval of steps, the SC can add to the bus at most η·(its usable energy + what it takes in
/// the interval), and it can take at most η·(the battery's spare power P_max − P_d) on the steps
/// with spare power; so Σ(P_d − P_max)⁺ − η²·Σ(spare) − η·ΔE_usable over the interval is left
/// unserved (losses on R_sc only add to it). Maximised over intervals (Kadane).
fn interval_lower_bound_kwh(setup: &DpSetup) -> f64 {
    let plant = &setup.scenario.plant;
    let eta = plant.dcdc.efficiency;
    let sc = plant.sc.as_ref().unwrap();
    let usable = sc.energy_j(sc.soc_max) - sc.energy_j(sc.soc_min);
    let (mut best, mut run) = (0.0f64, 0.0f64);
    for (&p_d, &voc) in setup.p_d_w.iter().zip(&setup.voc_v) {
        let d = (p_d - plant.battery.max_power_w(voc)) * plant.ts_s;
        run = (run + if d > 0.0 { d } else { eta * eta * d }).max(0.0);
        best = best.max(run);
    }
    (best - eta * usable).max(0.0) / 3.6e6
}

/// What the battery-only control (u = 0 throughout, a trajectory of the model that ends where it
/// starts) leaves unserved in the DP's model \[kWh\].
fn battery_only_unserved_kwh(setup: &DpSetup) -> f64 {
    let b = &setup.scenario.plant.battery;
    let ts = setup.scenario.plant.ts_s;
    let w: f64 = setup
        .p_d_w
        .iter()
        .zip(&setup.voc_v)
        .map(|(&p_d, &voc)| (p_d - b.max_power_w(voc)).max(0.0))
        .sum();
    w * ts / 3.6e6
}

/// The ordinary DP refuses; the shortfall mode gives a trajectory that leaves energy unserved on
/// the steps it lists, consistent with its re-simulation, within 5 % of the lower bound above and
/// far below battery-only; `--shortfall off` keeps the refusal.
#[test]
fn an_infeasible_cycle_gets_a_minimal_shortfall_reference() {
    let p = sedan_with_r_cell(0.03);
    let c = cltc_p();
    let sc = "109s1p".parse().unwrap();
    let e = dp::run_dp_with(&p, &c, sc, 0.75, None, Shortfall::Off, false).unwrap_err();
    assert_eq!(error_kind(&e), ErrorKind::Infeasible);
    assert!(e.to_string().contains("no feasible DP trajectory"), "{e}");

    let (r, _) = dp::run_dp(&p, &c, sc, 0.75, None, false).unwrap();
    assert!(r.shortfall_mode && !r.dp_feasible && r.summary.flagged);
    assert!(r.unserved_energy_kwh > 0.0);
    assert!(!r.unserved_steps.is_empty());
    assert!(r.unserved_steps.windows(2).all(|w| w[0] < w[1]));
    // the penalty is the preset's price on that energy, in the cost-to-go and not in the cost
    let price = p.dp.unserved_penalty_cny_per_kwh;
    let rel = (r.unserved_penalty_cny - price * r.unserved_energy_kwh).abs()
        / (price * r.unserved_energy_kwh);
    assert!(rel <= 1e-9, "{rel}");
    assert!(r.dp_value_cny > r.unserved_penalty_cny);
    assert!(
        r.resim_vs_model_rel.abs() < 1e-3,
        "{}",
        r.resim_vs_model_rel
    );
    // the re-simulation's pack-limit steps are the same shortfall, to its V_oc's difference
    let s = &r.summary;
    assert_eq!(s.over_limit_steps, r.resim_unserved_steps.len());
    assert!((s.shortfall_kwh - r.unserved_energy_kwh).abs() <= 0.01 * r.unserved_energy_kwh);
    let common = r
        .unserved_steps
        .iter()
        .filter(|k| r.resim_unserved_steps.contains(k))
        .count();
    assert!(common + 5 >= r.unserved_steps.len().max(s.over_limit_steps));
    // minimal: never below the bound, within 5 % of it, far below battery-only
    let setup = DpSetup::new(&p, &c, sc, None).unwrap();
    let lb = interval_lower_bound_kwh(&setup);
    let bo = battery_only_unserved_kwh(&setup);
    assert!(lb > 0.0);
    assert!(
        lb <= r.unserved_energy_kwh && r.unserved_energy_kwh <= 1.05 * lb,
        "lower bound {lb} kWh, DP {} kWh",
        r.unserved_energy_kwh
    );
    assert!(r.unserved_energy_kwh < 0.2 * bo, "battery-only {bo} kWh");
    // the summary names the steps
    let text = dp_text(&r);
    assert!(text.contains("SHORTFALL"), "{text}");
    assert!(text.contains(&step_ranges(&r.unserved_steps)), "{text}");
    assert!(
        !text.contains("INFEASIBLE: SoC_bat leaves its window"),
        "{text}"
    );
}

/// At 0.02 Ω every step can be served, but the ordinary DP's grid finds no trajectory; the
/// shortfall mode's cost-to-go has no infeasible nodes to spread, and finds one that serves
/// everything (a feasible trajectory, nothing unserved).
#[test]
fn the_shortfall_mode_finds_a_served_trajectory_the_ordinary_grid_misses() {
    let p = sedan_with_r_cell(0.02);
    let c = cltc_p();
    let sc = "109s1p".parse().unwrap();
    let setup = DpSetup::new(&p, &c, sc, None).unwrap();
    let (_, ordinary) = dp::solve(&setup, &[0.75], KernelMode::Pruned, false).unwrap();
    assert!(!ordinary[0].model_feasible);
    let (r, _) = dp::run_dp(&p, &c, sc, 0.75, None, false).unwrap();
    assert!(r.shortfall_mode && r.dp_feasible);
    assert_eq!(r.unserved_energy_kwh, 0.0);
    assert!(r.unserved_steps.is_empty());
    assert_eq!(r.summary.over_limit_steps, 0);
}

/// Where every step is servable nothing changes: `auto` and `off` give the ordinary DP's
/// trajectory bit for bit, with nothing unserved. `on` forces the shortfall mode, which then
/// serves everything too, at the ordinary optimum up to the scalar plant's rounding and the grid.
#[test]
fn a_feasible_cycle_is_unchanged() {
    let p = Preset::load("sedan").unwrap();
    let c = cltc_p();
    let sc = "109s1p".parse().unwrap();
    let setup = DpSetup::new(&p, &c, sc, None).unwrap();
    let (_, direct) = dp::solve(&setup, &[0.75], KernelMode::Pruned, false).unwrap();
    let d = &direct[0];
    assert!(d.feasible && !d.shortfall_mode && d.unserved_w.is_empty());
    for mode in [Shortfall::Auto, Shortfall::Off] {
        let (r, _) = dp::run_dp_with(&p, &c, sc, 0.75, None, mode, false).unwrap();
        assert!(!r.shortfall_mode && r.dp_feasible);
        assert_eq!(r.unserved_energy_kwh, 0.0);
        assert!(r.unserved_steps.is_empty() && r.resim_unserved_steps.is_empty());
        assert_eq!(r.dp_model_cost_cny.to_bits(), d.model_cost_cny.to_bits());
        assert_eq!(r.dp_value_cny.to_bits(), d.value0_cny.to_bits());
        assert_eq!(
            r.summary.cost_cny.to_bits(),
            d.run.summary.cost_cny.to_bits()
        );
        assert!(!dp_text(&r).contains("SHORTFALL"));
    }
    let (r, _) = dp::run_dp_with(&p, &c, sc, 0.75, None, Shortfall::On, false).unwrap();
    assert!(r.shortfall_mode && r.dp_feasible);
    assert_eq!((r.unserved_energy_kwh, r.unserved_penalty_cny), (0.0, 0.0));
    let rel = (r.dp_model_cost_cny - d.model_cost_cny).abs() / d.model_cost_cny;
    assert!(rel < 1e-4, "{rel}");
}

#[test]
fn step_ranges_are_compact() {
    assert_eq!(step_ranges(&[]), "none");
    assert_eq!(step_ranges(&[4]), "4");
    assert_eq!(step_ranges(&[1, 2, 3, 7, 9, 10]), "1–3, 7, 9–10");
}

/// The command line: `--shortfall off` refuses, the default reports the shortfall in the JSON,
/// an unknown value is refused.
#[test]
fn cli_shortfall_flag() {
    let dir = tempfile::tempdir().unwrap();
    let veh = dir.path().join("sedan_r.toml");
    std::fs::write(
        &veh,
        "base = \"sedan\"\nname = \"sedan_r\"\n[battery_cell]\nr_cell_ohm = 0.03\n",
    )
    .unwrap();
    let veh = veh.to_str().unwrap();
    let args = |extra: &[&'static str]| {
        let mut a = vec![
            "dp",
            "--vehicle",
            veh,
            "--cycle",
            "cltc_p",
            "--sc",
            "109s1p",
        ];
        a.extend_from_slice(extra);
        a
    };
    let o = hess(&args(&["--shortfall", "off"]));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && !err.contains("panicked"), "{err}");
    assert!(err.contains("no feasible DP trajectory"), "{err}");
    let o = hess(&args(&["--json"]));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["shortfall_mode"], true);
    assert!(v["unserved_energy_kwh"].as_f64().unwrap() > 0.0);
    assert!(!v["unserved_steps"].as_array().unwrap().is_empty());
    assert_eq!(v["dp_feasible"], false);
    let o = hess(&args(&["--shortfall", "maybe"]));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && !err.contains("panicked"), "{err}");
    assert!(err.contains("expected auto, off or on"), "{err}");
}

/// `hess compare` takes the same reference `hess dp` does: on the 0.03 Ω sedan the ordinary DP
/// has no trajectory, and the `dp` row is the shortfall mode's (its re-simulation's pack-limit
/// steps and unserved energy are the reference's), so every row gets a gap instead of none; a
/// row that serves less than the DP's trajectory is visible in its `over_limit_steps`.
#[test]
fn compare_gets_the_shortfall_reference_too() {
    use hess::ems::StrategySpec;
    use hess::sim::scenario::ScenarioInputs;
    let p = sedan_with_r_cell(0.03);
    let inputs = ScenarioInputs::new(p.clone(), cltc_p(), Some("109s1p"), None, None).unwrap();
    let cmp = hess::api::compare(
        &inputs,
        &[
            StrategySpec::BatteryOnly,
            StrategySpec::Mpc {
                horizon_s: Some(30.0),
            },
            StrategySpec::Dp,
        ],
        0.75,
        false,
        hess::ems::ForeignPolicy::Refuse,
    )
    .unwrap();
    let (r, _) = dp::run_dp(&p, &cltc_p(), "109s1p".parse().unwrap(), 0.75, None, false).unwrap();
    let dp_row = cmp.rows.iter().find(|r| r.strategy == "dp").unwrap();
    assert_eq!(dp_row.over_limit_steps, r.summary.over_limit_steps);
    assert!(dp_row.over_limit_steps > 0);
    assert_eq!(dp_row.cost_per_100km, r.summary.cost_per_100km);
    assert_eq!(cmp.dp_cost_per_100km, Some(r.summary.cost_per_100km));
    assert!(cmp.rows.iter().all(|r| r.gap_to_dp_pct.is_some()));
    // battery-only leaves far more unserved than the reference
    let bo = &cmp.rows[0];
    assert!(
        bo.over_limit_steps > 2 * dp_row.over_limit_steps,
        "{} vs {}",
        bo.over_limit_steps,
        dp_row.over_limit_steps
    );
}
