//! `hess compare`: several strategies on one vehicle + SC pack + cycle, one row each (the paper's
//! Table tab_comp for a user's own scenario).
//!
//! Every strategy runs through the same simulator from the same initial SoC_sc. The
//! `battery-only` row is the vehicle *without* the SC pack (no SC mass): the reference of every
//! reduction (MODEL.md §10). The gap to the DP is relative to the DP optimum of the same run
//! (solved even when `dp` is not among the strategies, so that every row has its gap).

use crate::dp::reduction_pct;
use crate::ems::{ForeignPolicy, StrategySpec};
use crate::sim::scenario::{Scenario, ScenarioInputs};
use crate::sim::simulate::{RunResult, RunSummary};
use crate::sim::strategy::BatteryOnly;
use anyhow::{Context, Result};
use serde::Serialize;
use std::time::Instant;

/// The strategies compared when none are given.
pub const DEFAULT_STRATEGIES: &str = "battery-only,mpc,dp";

/// One strategy's row (flat, so it is also a CSV row; counters a strategy lacks are empty).
#[derive(Debug, Clone, Serialize)]
pub struct CompareRow {
    pub strategy: String,
    /// A `policy=` row's blob fingerprint (its CRC-32, as `hess weights inspect` prints it).
    pub policy_fingerprint: Option<String>,
    pub cost_per_100km: f64,
    pub cost_traction_per_100km: f64,
    pub cost_loss_per_100km: f64,
    pub cost_degradation_per_100km: f64,
    /// None for the battery-only vehicle (no SC).
    pub final_soc_sc: Option<f64>,
    pub min_soc_sc: Option<f64>,
    pub max_soc_sc: Option<f64>,
    /// price_ele·(E_sc,N − E_sc,0) [CNY] (MODEL.md §10), beside the cost.
    pub sc_energy_change_cny: f64,
    pub capacity_loss_pct: f64,
    /// Against the battery-only vehicle without SC [%].
    pub capacity_loss_reduction_pct: f64,
    pub cost_reduction_pct: f64,
    /// (cost − DP cost) / DP cost [%]; None if the DP has no feasible trajectory.
    pub gap_to_dp_pct: Option<f64>,
    /// The cost corrected to end where it started: (cost − `sc_energy_change_cny`) / distance
    /// [CNY/100 km] (MODEL.md §10: SC energy valued at the electricity price).
    pub corrected_cost_per_100km: f64,
    /// The gap on the corrected costs (the row's and the DP's) [%].
    pub gap_to_dp_corrected_pct: Option<f64>,
    /// Steps where the simulator projected the command into the SC's feasible range.
    pub projected_steps: usize,
    /// Steps where the battery was asked beyond its pack limit (MODEL.md §6).
    pub over_limit_steps: usize,
    /// The controller crate's counters (`policy=` only).
    pub controller_fault_steps: Option<usize>,
    pub limiter_rating_steps: Option<usize>,
    pub limiter_current_steps: Option<usize>,
    pub limiter_soc_window_steps: Option<usize>,
    pub limiter_slew_steps: Option<usize>,
    /// The MPC's counters (`mpc` only).
    pub mpc_extended_steps: Option<usize>,
    pub mpc_infeasible_steps: Option<usize>,
    pub mpc_solve_mean_ms: Option<f64>,
    pub mpc_solve_max_ms: Option<f64>,
    /// Wall time to build the strategy (the DP solve for `dp`) and run the cycle [s].
    pub run_time_s: f64,
}

/// The result of `hess compare`.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub vehicle: String,
    pub cycle: String,
    pub sc: String,
    pub era: String,
    pub soc_sc0: f64,
    pub distance_km: f64,
    pub battery_only_cost_per_100km: f64,
    pub battery_only_capacity_loss_pct: f64,
    /// The DP optimum's cost [CNY/100 km] (the gaps' reference); None if infeasible.
    pub dp_cost_per_100km: Option<f64>,
    pub rows: Vec<CompareRow>,
    /// What the reader must know before trusting a row: a policy trained for another vehicle,
    /// pack or converter that `--allow-foreign-policy` let run ([`crate::sim::strategy::foreign`]).
    pub warnings: Vec<String>,
    /// Each row's run (traces when asked for), in row order.
    #[serde(skip)]
    pub runs: Vec<RunResult>,
}

/// A run's cost corrected to its initial SoC_sc \[CNY/100 km\] (see
/// [`CompareRow::corrected_cost_per_100km`]).
pub fn corrected_per_100km(s: &RunSummary) -> f64 {
    if s.distance_km > 0.0 {
        s.corrected_cost_cny() / s.distance_km * 100.0
    } else {
        0.0
    }
}

/// A row from a run's summary; reductions and gap filled by [`compare`].
fn row(label: String, s: &RunSummary, run_time_s: f64) -> CompareRow {
    CompareRow {
        strategy: label,
        policy_fingerprint: None,
        cost_per_100km: s.cost_per_100km,
        cost_traction_per_100km: s.cost_traction_per_100km,
        cost_loss_per_100km: s.cost_loss_per_100km,
        cost_degradation_per_100km: s.cost_degradation_per_100km,
        final_soc_sc: s.final_soc_sc,
        min_soc_sc: s.min_soc_sc,
        max_soc_sc: s.max_soc_sc,
        sc_energy_change_cny: s.sc_energy_change_cny,
        capacity_loss_pct: s.capacity_loss_pct,
        capacity_loss_reduction_pct: 0.0,
        cost_reduction_pct: 0.0,
        gap_to_dp_pct: None,
        corrected_cost_per_100km: corrected_per_100km(s),
        gap_to_dp_corrected_pct: None,
        projected_steps: s.sc_limited_steps,
        over_limit_steps: s.over_limit_steps,
        controller_fault_steps: None,
        limiter_rating_steps: None,
        limiter_current_steps: None,
        limiter_soc_window_steps: None,
        limiter_slew_steps: None,
        mpc_extended_steps: None,
        mpc_infeasible_steps: None,
        mpc_solve_mean_ms: None,
        mpc_solve_max_ms: None,
        run_time_s,
    }
}

/// Run every strategy of `strategies` on the scenario from `soc_sc0` (see the module doc); a
/// policy trained for another scenario is refused unless `foreign` allows it.
pub fn compare(
    inputs: &ScenarioInputs,
    strategies: &[StrategySpec],
    soc_sc0: f64,
    record_trace: bool,
    foreign: ForeignPolicy,
) -> Result<Comparison> {
    let sc = inputs.require_sc("hess compare")?;
    inputs.check_soc_sc0(soc_sc0)?;
    let scen = inputs.scenario()?;
    let t0 = Instant::now();
    let reference = Scenario::with_era(&inputs.preset, &inputs.cycle, None, &inputs.era)?.run(
        &mut BatteryOnly,
        0.0,
        record_trace,
    );
    let reference_time = t0.elapsed().as_secs_f64();
    let base = reference.summary.clone();
    let mut rows = Vec::new();
    let mut runs = Vec::new();
    let mut dp_cost = None;
    let mut dp_corrected = None;
    let mut warnings = Vec::new();
    for spec in strategies {
        if *spec == StrategySpec::BatteryOnly {
            rows.push(row(spec.to_string(), &base, reference_time));
            runs.push(reference.clone());
            continue;
        }
        let t0 = Instant::now();
        let (mut strategy, warning) = spec
            .build_with(&scen, soc_sc0, foreign)
            .with_context(|| format!("strategy `{spec}`"))?;
        // one warning per blob, not per actor path
        crate::sim::strategy::foreign::note_once(&mut warnings, warning);
        let r = scen.run(strategy.as_mut(), soc_sc0, record_trace);
        let mut row = row(spec.to_string(), &r.summary, t0.elapsed().as_secs_f64());
        if let StrategySpec::Policy { blob, .. } = spec {
            row.policy_fingerprint = Some(blob.fingerprint()?);
        }
        let stats = strategy.stats();
        if let Some(l) = stats.limiter {
            row.controller_fault_steps = Some(l.fault_steps);
            row.limiter_rating_steps = Some(l.rating_limited_steps);
            row.limiter_current_steps = Some(l.current_limited_steps);
            row.limiter_soc_window_steps = Some(l.soc_window_limited_steps);
            row.limiter_slew_steps = Some(l.slew_limited_steps);
        }
        if let Some(m) = stats.mpc {
            row.mpc_extended_steps = Some(m.extended_steps);
            row.mpc_infeasible_steps = Some(m.infeasible_steps);
            row.mpc_solve_mean_ms = Some(1e3 * m.solve_time_total_s / m.steps.max(1) as f64);
            row.mpc_solve_max_ms = Some(1e3 * m.solve_time_max_s);
        }
        if *spec == StrategySpec::Dp {
            dp_cost = Some(r.summary.cost_per_100km);
            dp_corrected = Some(corrected_per_100km(&r.summary));
        }
        rows.push(row);
        runs.push(r);
    }
    if dp_cost.is_none() {
        // the gap's reference: the DP of the same run (an infeasible DP leaves the gaps empty)
        if let Ok(mut dp) = StrategySpec::Dp.build(&scen, soc_sc0) {
            let s = scen.run(dp.as_mut(), soc_sc0, false).summary;
            dp_cost = Some(s.cost_per_100km);
            dp_corrected = Some(corrected_per_100km(&s));
        }
    }
    for r in &mut rows {
        r.capacity_loss_reduction_pct = reduction_pct(r.capacity_loss_pct, base.capacity_loss_pct);
        r.cost_reduction_pct = reduction_pct(r.cost_per_100km, base.cost_per_100km);
        r.gap_to_dp_pct = dp_cost.map(|d| 100.0 * (r.cost_per_100km - d) / d);
        r.gap_to_dp_corrected_pct =
            dp_corrected.map(|d| 100.0 * (r.corrected_cost_per_100km - d) / d);
    }
    Ok(Comparison {
        vehicle: inputs.preset.name.clone(),
        cycle: inputs.cycle.name.clone(),
        sc: sc.to_string(),
        era: inputs.era.name.clone(),
        soc_sc0,
        distance_km: base.distance_km,
        battery_only_cost_per_100km: base.cost_per_100km,
        battery_only_capacity_loss_pct: base.capacity_loss_pct,
        dp_cost_per_100km: dp_cost,
        rows,
        warnings,
        runs,
    })
}

/// A file-name-safe form of a strategy label (`rules=a/b.toml` → `rules_a_b_toml`).
pub fn file_stem(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}
