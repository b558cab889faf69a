//! The paper-comparison tables computed from our runs: the DP row of tab_comp and the selected
//! SC sizes beside the paper's Table 4 choices, with their Markdown renderings.

use crate::config::Preset;
use crate::cycle::Cycle;
use crate::dp;
use crate::paper;
use crate::sim::compare::Comparison;
use crate::sizing::sweep::{CandidateResult, ScenarioResult, SocResult};
use anyhow::Result;
use serde::Serialize;
use std::fmt::Write as _;

/// One scenario of the DP row of the paper's strategy table (tab_comp): the DP at the paper's
/// Table 4 size from SoC_sc 0.75, re-simulated, beside the paper's DP cost.
#[derive(Debug, Clone, Serialize)]
pub struct DpRow {
    pub scenario: String,
    pub vehicle: String,
    pub cycle: String,
    pub stand_in: bool,
    pub sc: String,
    pub battery_only_cost_per_100km: f64,
    pub dp_cost_per_100km: f64,
    pub paper_dp_cost_per_100km: f64,
    pub diff_pct: f64,
    pub cost_reduction_pct: f64,
    pub paper_cost_reduction_pct: f64,
    pub capacity_loss_reduction_pct: f64,
    pub final_soc_sc: f64,
    pub resim_vs_model_rel: f64,
}

/// The DP row of tab_comp for the paper's six scenarios, with each run's trace (for Fig. 8).
pub fn dp_table() -> Result<Vec<(DpRow, Vec<crate::sim::simulate::TraceRow>)>> {
    paper::SCENARIOS
        .iter()
        .map(|s| {
            let p = Preset::load(s.vehicle)?;
            let c = Cycle::builtin(s.cycle)?;
            let (r, run) = dp::run_dp(&p, &c, s.paper_sc.parse()?, p.dp.soc_final, None, true)?;
            let row = DpRow {
                scenario: s.label.into(),
                vehicle: s.vehicle.into(),
                cycle: s.cycle.into(),
                stand_in: s.stand_in,
                sc: s.paper_sc.into(),
                battery_only_cost_per_100km: r.battery_only_cost_per_100km,
                dp_cost_per_100km: r.summary.cost_per_100km,
                paper_dp_cost_per_100km: s.dp_cost_per_100km,
                diff_pct: paper::diff_pct(r.summary.cost_per_100km, s.dp_cost_per_100km),
                cost_reduction_pct: r.cost_reduction_pct,
                paper_cost_reduction_pct: dp::reduction_pct(
                    s.dp_cost_per_100km,
                    s.battery_only_cost_per_100km,
                ),
                capacity_loss_reduction_pct: r.capacity_loss_reduction_pct,
                final_soc_sc: r.summary.final_soc_sc.unwrap_or(f64::NAN),
                resim_vs_model_rel: r.resim_vs_model_rel,
            };
            Ok((row, run.trace))
        })
        .collect()
}

pub fn dp_markdown(rows: &[DpRow]) -> String {
    let mut md = String::from(
        "## DP operation cost of the six scenarios (paper Table tab_comp, row DP)\n\n\
         DP at the paper's Table 4 size, SoC_sc 0.75 → 0.75 ± 0.001, re-simulated through the scalar plant \
         (SoC_bat integrated); CNY/100 km, 2026 prices. Reductions against the battery-only vehicle without SC. \
         *Stand-in*: our cycle replaces the paper's (MODEL.md §14), so its paper value is for another cycle.\n\n\
         | scenario | size | battery-only | **DP ours** | DP paper | diff % | cost reduction ours % | paper % | capacity-loss reduction % | final SoC_sc | re-sim vs model |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let _ = writeln!(
            md,
            "| {}{} | {} | {:.2} | **{:.2}** | {:.2} | {:+.1} | {:.1} | {:.1} | {:.1} | {:.4} | {:+.1e} |",
            r.scenario,
            if r.stand_in { " (stand-in)" } else { "" },
            r.sc,
            r.battery_only_cost_per_100km,
            r.dp_cost_per_100km,
            r.paper_dp_cost_per_100km,
            r.diff_pct,
            r.cost_reduction_pct,
            r.paper_cost_reduction_pct,
            r.capacity_loss_reduction_pct,
            r.final_soc_sc,
            r.resim_vs_model_rel
        );
    }
    md
}

/// One row of the selected-size comparison (paper Table 4 choice beside ours).
#[derive(Debug, Clone, Serialize)]
pub struct SelectionRow {
    pub scenario: String,
    pub candidates: usize,
    pub pareto: usize,
    pub rule: String,
    pub selected: String,
    pub selected_cells: u32,
    pub selected_mass_kg: f64,
    pub selected_loss_reduction_pct: f64,
    pub selected_cost_reduction_pct: f64,
    pub paper: String,
    pub paper_cells: u32,
    pub paper_mass_kg: f64,
    pub paper_loss_reduction_pct: f64,
    pub paper_cost_reduction_pct: f64,
    /// 1-based rank of the paper's size by mean capacity loss among our feasible candidates.
    pub paper_rank_by_loss: usize,
    pub paper_on_pareto: bool,
}

pub fn selection_rows(results: &[ScenarioResult]) -> Vec<SelectionRow> {
    let mean = |c: &CandidateResult, f: fn(&SocResult) -> f64| {
        c.per_soc0.iter().map(f).sum::<f64>() / c.per_soc0.len().max(1) as f64
    };
    results
        .iter()
        .filter_map(|r| {
            let s = r.selected_candidate.as_ref()?;
            let p = r.paper_candidate.as_ref()?;
            let mut by_loss: Vec<&CandidateResult> =
                r.candidates.iter().filter(|c| c.feasible).collect();
            by_loss.sort_by(|a, b| {
                a.mean_capacity_loss_pct
                    .total_cmp(&b.mean_capacity_loss_pct)
            });
            Some(SelectionRow {
                scenario: r.label.clone(),
                candidates: r.candidates_total,
                pareto: r.pareto.len(),
                rule: r.rule.clone(),
                selected: s.sc.clone(),
                selected_cells: s.cells,
                selected_mass_kg: s.mass_kg,
                selected_loss_reduction_pct: mean(s, |x| x.capacity_loss_reduction_pct),
                selected_cost_reduction_pct: mean(s, |x| x.cost_reduction_pct),
                paper: p.sc.clone(),
                paper_cells: p.cells,
                paper_mass_kg: p.mass_kg,
                paper_loss_reduction_pct: mean(p, |x| x.capacity_loss_reduction_pct),
                paper_cost_reduction_pct: mean(p, |x| x.cost_reduction_pct),
                paper_rank_by_loss: by_loss
                    .iter()
                    .position(|c| c.sc == p.sc)
                    .map_or(0, |i| i + 1),
                paper_on_pareto: r.pareto.contains(&p.sc),
            })
        })
        .collect()
}

pub fn selection_markdown(rows: &[SelectionRow]) -> String {
    if rows.is_empty() {
        return "## SC size selection (paper Table 4 choice beside ours)\n\nNot run (`hess reproduce --skip-sizing`); `hess size --paper` runs the sweep.\n".into();
    }
    let mut md = String::from(
        "## SC size selection (paper Table 4 choice beside ours)\n\n\
         Every candidate of MODEL.md §9 × SoC_sc,0 ∈ {0.50, 0.75, 0.95}, DP re-simulated. Reductions are the \
         means over the three initial SoC against the battery-only vehicle without SC. The rule is \
         `hess size --rule` (see README).\n\n\
         | scenario | candidates | Pareto | rule | **selected** | cells | kg | loss red. % | cost red. % | paper | cells | kg | loss red. % | cost red. % | paper's rank by loss | paper on Pareto |\n\
         |---|---:|---:|---|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | **{}** | {} | {:.1} | {:.1} | {:.1} | {} | {} | {:.1} | {:.1} | {:.1} | {} | {} |",
            r.scenario,
            r.candidates,
            r.pareto,
            r.rule,
            r.selected,
            r.selected_cells,
            r.selected_mass_kg,
            r.selected_loss_reduction_pct,
            r.selected_cost_reduction_pct,
            r.paper,
            r.paper_cells,
            r.paper_mass_kg,
            r.paper_loss_reduction_pct,
            r.paper_cost_reduction_pct,
            r.paper_rank_by_loss,
            if r.paper_on_pareto { "yes" } else { "no" }
        );
    }
    md
}

/// `hess compare --out`: the comparison as a Markdown table.
pub fn compare_markdown(c: &Comparison) -> String {
    let opt = |x: Option<f64>, prec: usize| x.map_or("–".to_string(), |v| format!("{v:.prec$}"));
    let mut md = format!(
        "## Strategies on {} / {} (SC {}, era {}, SoC_sc,0 {})\n\n\
         Operation cost in CNY/100 km split into traction / loss / degradation (MODEL.md §8); \
         reductions against the battery-only vehicle without SC (cost {:.3}, capacity loss {:.4e} %); \
         gap relative to the DP optimum{}.\n\n\
         | strategy | cost | traction | loss | degradation | final SoC_sc | capacity loss % | loss reduction % | cost reduction % | gap to DP % | projected steps | run time s |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        c.vehicle,
        c.cycle,
        c.sc,
        c.era,
        c.soc_sc0,
        c.battery_only_cost_per_100km,
        c.battery_only_capacity_loss_pct,
        c.dp_cost_per_100km
            .map_or(" (none: the DP is infeasible from this SoC_sc,0)".to_string(), |d| format!(" ({d:.3})"))
    );
    for r in &c.rows {
        let _ = writeln!(
            md,
            "| {} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {:.4e} | {:.1} | {:.1} | {} | {} | {:.3} |",
            r.strategy,
            r.cost_per_100km,
            r.cost_traction_per_100km,
            r.cost_loss_per_100km,
            r.cost_degradation_per_100km,
            opt(r.final_soc_sc, 4),
            r.capacity_loss_pct,
            r.capacity_loss_reduction_pct,
            r.cost_reduction_pct,
            opt(r.gap_to_dp_pct, 2),
            r.projected_steps,
            r.run_time_s
        );
    }
    md
}
