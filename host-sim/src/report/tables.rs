//! The paper-comparison tables computed from our runs: the DP row of tab_comp, the whole strategy
//! table tab_comp, and the selected SC sizes beside the paper's Table 4 choices, with their
//! Markdown renderings.

use crate::config::Preset;
use crate::cycle::Cycle;
use crate::dp;
use crate::ems::compare::{self, Comparison};
use crate::ems::{rule, StrategySpec};
use crate::io::policies::PolicySet;
use crate::paper;
use crate::sim::scenario::{ScenarioInputs, ScenarioSpec};
use crate::sizing::sweep::{CandidateResult, ScenarioResult, SocResult};
use anyhow::{Context, Result};
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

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
        .par_iter()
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
    for w in &c.warnings {
        let _ = write!(
            md,
            "\n**Warning:** {}\n",
            crate::io::weights::terminal_safe(w)
        );
    }
    md
}

/// The strategies of tab_comp we compute, in row order after Bat-only and DP.
pub const ONLINE_METHODS: [&str; 2] = ["Rule", "MPC"];

/// One paper scenario's strategy runs: battery-only (no SC), DP, Rule and MPC from SoC_sc 0.75 at
/// the paper's Table 4 size, rows in that order.
#[derive(Debug, Clone)]
pub struct StrategyRuns {
    pub scenario: &'static paper::PaperScenario,
    /// The scenario whose DP the rules were extracted from (label), and the rules file's name.
    pub rules_from: String,
    pub rules_file: String,
    /// The shipped policies found for this scenario, with their rows in the comparison.
    pub policies: Vec<PolicyRows>,
    pub comparison: Comparison,
}

/// A shipped policy's two SIL rows (f32 and integer actor) in a [`StrategyRuns`] comparison.
#[derive(Debug, Clone)]
pub struct PolicyRows {
    /// tab_comp's method label (`BC`, `TD3`, `DRL-BC`).
    pub method: &'static str,
    /// The blob: `builtin:<method>/<stem>` or its path.
    pub blob: String,
    /// Its CRC-32 (as `hess weights inspect` prints it).
    pub fingerprint: String,
    /// The training phase its checkpoint comes from (its JSON summary's `shipped_phase`:
    /// `dagger` for the BC stage, `drl-bc`/`td3` for the RL phase), if it has a summary.
    pub shipped_phase: Option<String>,
    pub f32_row: usize,
    pub int_row: usize,
}

/// The scenario whose DP gives a scenario's rules: the first scenario of the same vehicle, i.e.
/// its own cycle, except the Truck's mine cycles, which reuse the Truck CHTC rules (`chtc_ht`, our
/// stand-in for CHTC-D), as the paper does (tab_comp footnote 1).
pub fn rules_scenario(s: &paper::PaperScenario) -> &'static paper::PaperScenario {
    paper::SCENARIOS
        .iter()
        .find(|x| x.vehicle == s.vehicle)
        .unwrap_or(&paper::SCENARIOS[0])
}

/// The inputs of paper scenario `s` (its vehicle at its Table 4 pack) on `cycle`.
pub(crate) fn paper_inputs(s: &paper::PaperScenario, cycle: &str) -> Result<ScenarioInputs> {
    ScenarioSpec {
        vehicle: s.vehicle,
        cycle: Some(cycle),
        sc: Some(s.paper_sc),
        ..Default::default()
    }
    .load()
}

/// Extract the rules of every vehicle into `rules_dir` (`rules_<vehicle>_<cycle>.toml`) and run
/// battery-only, DP, Rule and MPC on the six paper scenarios (traces recorded for the figures).
pub fn strategy_runs(rules_dir: &Path, policies: &PolicySet) -> Result<Vec<StrategyRuns>> {
    let rules_file = |s: &paper::PaperScenario| {
        let src = rules_scenario(s);
        format!("rules_{}_{}.toml", src.vehicle, src.cycle)
    };
    // the rules of every vehicle first (in parallel), then the six comparisons (in parallel:
    // each runs one scenario's strategies one after the other), results in scenario order
    let scenarios: &'static [paper::PaperScenario] = &paper::SCENARIOS;
    scenarios
        .par_iter()
        .filter(|s| rules_scenario(s).label == s.label)
        .map(|src| -> Result<()> {
            rule::extract(&paper_inputs(src, src.cycle)?)
                .with_context(|| format!("rules of {}", src.label))?
                .write(&rules_dir.join(rules_file(src)))?;
            Ok(())
        })
        .collect::<Result<()>>()?;
    scenarios
        .par_iter()
        .map(|s| strategy_run(s, rules_dir, &rules_file(s), policies))
        .collect()
}

/// The strategies of one paper scenario (its vehicle's rules file `name` written under
/// `rules_dir`).
fn strategy_run(
    s: &'static paper::PaperScenario,
    rules_dir: &Path,
    name: &str,
    set: &PolicySet,
) -> Result<StrategyRuns> {
    let src = rules_scenario(s);
    let file = rules_dir.join(name);
    let inputs = paper_inputs(s, s.cycle)?;
    let soc0 = inputs.preset.dp.soc_final;
    let mut specs = vec![
        StrategySpec::BatteryOnly,
        StrategySpec::Dp,
        StrategySpec::Rules { file },
        StrategySpec::Mpc { horizon_s: None },
    ];
    let mut policies = Vec::new();
    for (method, blob) in super::policies::scenario_blobs(set, s)? {
        policies.push(PolicyRows {
            method,
            blob: blob.to_string(),
            fingerprint: blob.fingerprint()?,
            shipped_phase: shipped_phase(&blob)?,
            f32_row: specs.len(),
            int_row: specs.len() + 1,
        });
        for int in [false, true] {
            specs.push(StrategySpec::Policy {
                blob: blob.clone(),
                int,
            });
        }
    }
    let comparison = compare::compare(
        &inputs,
        &specs,
        soc0,
        true,
        crate::ems::ForeignPolicy::Refuse,
    )
    .with_context(|| format!("strategies on {}", s.label))?;
    Ok(StrategyRuns {
        scenario: s,
        rules_from: src.label.into(),
        rules_file: name.into(),
        policies,
        comparison,
    })
}

/// The `shipped_phase` of a policy's JSON summary; None without a summary (a bare blob file).
fn shipped_phase(blob: &crate::io::policies::PolicyRef) -> Result<Option<String>> {
    Ok(blob
        .summary()?
        .and_then(|v| v["shipped_phase"].as_str().map(str::to_owned)))
}

/// One cell of tab_comp: a method on a scenario, ours (when we have the strategy) beside the
/// paper's.
#[derive(Debug, Clone, Default, Serialize)]
pub struct TabCompRow {
    pub scenario: String,
    pub vehicle: String,
    pub cycle: String,
    pub paper_cycle: String,
    pub stand_in: bool,
    pub sc: String,
    pub method: String,
    /// "ours", or "missing" (no trained policy shipped: never filled in).
    pub status: String,
    /// For Rule: the scenario whose DP the rules come from.
    pub rules_from: Option<String>,
    pub cost_per_100km: Option<f64>,
    pub final_soc_sc: Option<f64>,
    pub cost_traction_per_100km: Option<f64>,
    pub cost_loss_per_100km: Option<f64>,
    pub cost_degradation_per_100km: Option<f64>,
    pub capacity_loss_pct: Option<f64>,
    pub capacity_loss_reduction_pct: Option<f64>,
    pub cost_reduction_pct: Option<f64>,
    pub gap_to_dp_pct: Option<f64>,
    /// The cost corrected to end at the initial SoC_sc ([`compare::corrected_per_100km`]) and
    /// the gap on corrected costs.
    pub corrected_cost_per_100km: Option<f64>,
    pub gap_to_dp_corrected_pct: Option<f64>,
    /// A policy's integer actor path (the f32 path is the row's main figures).
    pub int_cost_per_100km: Option<f64>,
    pub int_final_soc_sc: Option<f64>,
    pub int_gap_to_dp_corrected_pct: Option<f64>,
    /// The policy blob the row ran (`builtin:<method>/<stem>` or its path) and its CRC-32.
    pub policy_blob: Option<String>,
    pub policy_fingerprint: Option<String>,
    /// The training phase the policy's shipped checkpoint comes from ([`PolicyRows`]).
    pub shipped_phase: Option<String>,
    pub paper_cost_per_100km: f64,
    pub paper_final_soc_sc: Option<f64>,
    /// (ours − paper) / paper [%].
    pub diff_pct: Option<f64>,
    pub paper_gap_to_dp_pct: f64,
}

/// tab_comp in long form: for every scenario the rows Bat-only, DP, Rule, MPC, BC, TD3, DRL-BC.
pub fn tab_comp_rows(runs: &[StrategyRuns]) -> Vec<TabCompRow> {
    let mut rows = Vec::new();
    for (si, r) in runs.iter().enumerate() {
        let s = r.scenario;
        let paper_rows: Vec<(&str, f64, Option<f64>)> = [
            ("Bat-only", s.battery_only_cost_per_100km, None),
            ("DP", s.dp_cost_per_100km, Some(paper::DP_FINAL_SOC_SC)),
        ]
        .into_iter()
        .chain(paper::TAB_COMP.iter().map(|m| {
            let (c, soc) = m.per_scenario[si];
            (m.method, c, Some(soc))
        }))
        .collect();
        for (i, (method, paper_cost, paper_soc)) in paper_rows.into_iter().enumerate() {
            // our rows of the comparison are battery-only, DP, Rule, MPC (the first four methods),
            // then the f32 and integer rows of each policy found
            let policy = r.policies.iter().find(|p| p.method == method);
            let ours = match policy {
                Some(p) => r.comparison.rows.get(p.f32_row),
                None => r.comparison.rows.get(i).filter(|_| i < 4),
            };
            let int = policy.and_then(|p| r.comparison.rows.get(p.int_row));
            rows.push(TabCompRow {
                scenario: s.label.into(),
                vehicle: s.vehicle.into(),
                cycle: s.cycle.into(),
                paper_cycle: s.paper_cycle.into(),
                stand_in: s.stand_in,
                sc: s.paper_sc.into(),
                method: method.into(),
                status: if ours.is_some() { "ours" } else { "missing" }.into(),
                rules_from: (method == "Rule").then(|| r.rules_from.clone()),
                cost_per_100km: ours.map(|o| o.cost_per_100km),
                final_soc_sc: ours.and_then(|o| o.final_soc_sc),
                cost_traction_per_100km: ours.map(|o| o.cost_traction_per_100km),
                cost_loss_per_100km: ours.map(|o| o.cost_loss_per_100km),
                cost_degradation_per_100km: ours.map(|o| o.cost_degradation_per_100km),
                capacity_loss_pct: ours.map(|o| o.capacity_loss_pct),
                capacity_loss_reduction_pct: ours.map(|o| o.capacity_loss_reduction_pct),
                cost_reduction_pct: ours.map(|o| o.cost_reduction_pct),
                gap_to_dp_pct: ours.and_then(|o| o.gap_to_dp_pct),
                corrected_cost_per_100km: ours.map(|o| o.corrected_cost_per_100km),
                gap_to_dp_corrected_pct: ours.and_then(|o| o.gap_to_dp_corrected_pct),
                int_cost_per_100km: int.map(|o| o.cost_per_100km),
                int_final_soc_sc: int.and_then(|o| o.final_soc_sc),
                int_gap_to_dp_corrected_pct: int.and_then(|o| o.gap_to_dp_corrected_pct),
                policy_blob: policy.map(|p| p.blob.clone()),
                policy_fingerprint: policy.map(|p| p.fingerprint.clone()),
                shipped_phase: policy.and_then(|p| p.shipped_phase.clone()),
                paper_cost_per_100km: paper_cost,
                paper_final_soc_sc: paper_soc,
                diff_pct: ours.map(|o| paper::diff_pct(o.cost_per_100km, paper_cost)),
                paper_gap_to_dp_pct: paper::diff_pct(paper_cost, s.dp_cost_per_100km),
            });
        }
    }
    rows
}

/// tab_comp as Markdown: the paper's layout (method × scenario, "cost / final SoC_sc") with ours
/// beside the paper's, then the gaps to the DP and the notes.
pub fn tab_comp_markdown(rows: &[TabCompRow]) -> String {
    let scenarios: Vec<&TabCompRow> = rows.iter().filter(|r| r.method == "Bat-only").collect();
    let methods: Vec<&str> = rows
        .iter()
        .filter(|r| r.scenario == scenarios[0].scenario)
        .map(|r| r.method.as_str())
        .collect();
    let cell = |scen: &str, method: &str| {
        rows.iter()
            .find(|r| r.scenario == scen && r.method == method)
    };
    let soc = |x: Option<f64>, prec: usize| x.map_or("–".to_string(), |v| format!("{v:.prec$}"));
    let mut md = String::from(
        "## Strategy comparison of the six scenarios (paper Table tab_comp)\n\n\
         Operation cost [CNY/100 km] / final SoC_sc, **ours** beside the paper's, at the paper's Table 4 SC sizes \
         from SoC_sc 0.75, 2026 prices. Bat-only is the vehicle without SC. *Stand-in*: our cycle replaces the \
         paper's (MODEL.md §14), so its paper value is for another cycle. BC, TD3 and DRL-BC are the policies \
         shipped under `policies/` run through SIL (the controller crate, f32 actor here, both actor paths in the \
         gap table); a policy not shipped is marked missing, never filled in.\n\n| method |",
    );
    for s in &scenarios {
        let _ = write!(
            md,
            " {}{} ({}) |",
            s.scenario,
            if s.stand_in { " (stand-in)" } else { "" },
            s.sc
        );
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(scenarios.len()));
    md.push('\n');
    for m in &methods {
        let label = match *m {
            "Rule" => "Rule¹",
            "MPC" => "MPC²",
            x => x,
        };
        let _ = write!(md, "| {label} |");
        for s in &scenarios {
            let Some(c) = cell(&s.scenario, m) else {
                md.push_str(" |");
                continue;
            };
            let paper = format!(
                "paper {:.2} / {}",
                c.paper_cost_per_100km,
                soc(c.paper_final_soc_sc, 2)
            );
            match c.cost_per_100km {
                Some(ours) => {
                    let _ = write!(
                        md,
                        " **{ours:.2} / {}** ({paper}) |",
                        soc(c.final_soc_sc, 3)
                    );
                }
                None => {
                    let _ = write!(md, " missing ({paper}) |");
                }
            }
        }
        md.push('\n');
    }
    md.push_str(
        "\n### Gap to the DP and reductions against battery-only\n\n\
         Gap = (cost − DP cost) / DP cost, ours against our DP, the paper's against its DP. Corrected: both \
         costs corrected to end at the initial SoC_sc 0.75, cost − price_ele·(E_sc,T − E_sc,0) (MODEL.md §10), \
         so a run that ends with the SC emptier pays for the energy it took. Int: the same policy's integer \
         actor (the firmware's fast path).\n\n\
         | scenario | method | gap to DP ours % | corrected gap % | paper % | cost reduction % | capacity-loss reduction % | final SoC_sc | int: cost / final SoC / corrected gap % | rules from |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---|---|\n",
    );
    for r in rows
        .iter()
        .filter(|r| r.status == "ours" && r.method != "Bat-only")
    {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {:.1} | {} | {} | {} | {} | {} |",
            r.scenario,
            r.method,
            soc(r.gap_to_dp_pct, 1),
            soc(r.gap_to_dp_corrected_pct, 2),
            r.paper_gap_to_dp_pct,
            soc(r.cost_reduction_pct, 1),
            soc(r.capacity_loss_reduction_pct, 1),
            soc(r.final_soc_sc, 4),
            match r.int_cost_per_100km {
                Some(c) => format!(
                    "{c:.2} / {} / {}",
                    soc(r.int_final_soc_sc, 4),
                    soc(r.int_gap_to_dp_corrected_pct, 2)
                ),
                None => String::new(),
            },
            r.rules_from.as_deref().unwrap_or("")
        );
    }
    let _ = write!(
        md,
        "\n¹ {}\n\
         Ours: `hess rules extract` on the scenario's own cycle ({}); each Truck mine cycle runs the Truck CHTC \
         rules (`chtc_ht`, our stand-in for CHTC-D), as the paper does. Method: {}.\n\n\
         ² {} Ours: an exact DP on the DP's grid over the 10 s window, re-solved every step, with the DP's terminal \
         band 0.75 ± 0.001 at the window's end (`mpc.horizon_s`).\n",
        paper::TAB_COMP[0].note,
        ["sedan", "suv", "bus", "truck"]
            .iter()
            .filter_map(|v| rows.iter().find(|r| r.vehicle == *v && r.method == "Rule"))
            .map(|r| r.rules_from.clone().unwrap_or_default())
            .collect::<Vec<_>>()
            .join(", "),
        rule::METHOD,
        paper::TAB_COMP[1].note
    );
    md.push_str(&bc_stage_note(rows));
    md
}

/// Where a DRL-BC policy ships the checkpoint of its BC (DAgger) stage: its TD3 phase never beat
/// that checkpoint on the selection run, so the row flies the BC stage's network (and has BC's
/// figures where the two runs share their seed and BC settings, as the shipped ones do). Said
/// from each blob's JSON `shipped_phase` and the rows' costs, never by hand.
fn bc_stage_note(rows: &[TabCompRow]) -> String {
    let mut same = Vec::new();
    let mut differ = Vec::new();
    for r in rows
        .iter()
        .filter(|r| r.method == "DRL-BC" && r.shipped_phase.as_deref() == Some("dagger"))
    {
        let bc = rows
            .iter()
            .find(|b| b.scenario == r.scenario && b.method == "BC")
            .and_then(|b| b.cost_per_100km);
        if bc.is_some() && bc == r.cost_per_100km {
            same.push(r.scenario.as_str());
        } else {
            differ.push(r.scenario.as_str());
        }
    }
    if same.is_empty() && differ.is_empty() {
        return String::new();
    }
    let mut note = String::from(
        "\nDRL-BC ships the checkpoint of its BC (DAgger) stage where its TD3 phase never beat it \
         on the selection run (`shipped_phase = dagger` in the policy's JSON)",
    );
    if !same.is_empty() {
        let _ = write!(
            note,
            ": {}, whose DRL-BC rows therefore equal BC's (same seed and BC settings)",
            same.join(", ")
        );
    }
    if !differ.is_empty() {
        let _ = write!(
            note,
            "{}{}",
            if same.is_empty() { ": " } else { "; also " },
            differ.join(", ")
        );
    }
    note.push_str(".\n");
    note
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(scenario: &str, method: &str, cost: f64, phase: Option<&str>) -> TabCompRow {
        TabCompRow {
            scenario: scenario.into(),
            method: method.into(),
            cost_per_100km: Some(cost),
            shipped_phase: phase.map(str::to_owned),
            ..Default::default()
        }
    }

    /// The note names the scenarios whose DRL-BC flies its BC stage, says "equal BC's" only
    /// where the costs are equal, and is empty where every DRL-BC ships its RL phase.
    #[test]
    fn bc_stage_note_comes_from_the_phase_and_the_costs() {
        let rows = [
            row("Alpha", "BC", 10.0, Some("dagger")),
            row("Alpha", "DRL-BC", 10.0, Some("dagger")),
            row("Beta", "BC", 10.0, Some("dagger")),
            row("Beta", "DRL-BC", 9.0, Some("drl-bc")),
            row("Gamma", "BC", 10.0, Some("dagger")),
            row("Gamma", "DRL-BC", 10.5, Some("dagger")),
        ];
        let note = bc_stage_note(&rows);
        assert!(
            note.contains(": Alpha, whose DRL-BC rows therefore equal BC's")
                && note.contains("; also Gamma."),
            "{note}"
        );
        assert!(!note.contains("Beta"), "{note}");
        assert_eq!(bc_stage_note(&rows[2..4]), "");
    }
}
