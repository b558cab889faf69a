//! The shipped policies evaluated through SIL (MODEL.md §11): each paper scenario's BC, TD3 and
//! DRL-BC blobs on their own training cycle and, frozen (no retraining, no renormalising: μ and σ
//! stay the training cycle's), on unseen cycles — the paper's generalisation check. Every row has
//! the DP of the same vehicle, pack and cycle as its reference; `hess policies` prints them.

use crate::ems::compare::{self, CompareRow};
use crate::ems::{ForeignPolicy, StrategySpec, POLICY_METHODS};
use crate::io::policies::{PolicyKey, PolicyRef, PolicySet};
use crate::paper::{self, PaperScenario};
use crate::sim::strategy::foreign::{self, Flight};
use anyhow::{Context, Result};
use serde::Serialize;
use std::fmt::Write as _;

/// One policy on one cycle: the f32 actor's figures, its integer twin's, the DP of the cycle.
#[derive(Debug, Clone, Serialize)]
pub struct PolicyRow {
    /// The paper scenario the policy was trained on.
    pub scenario: String,
    pub vehicle: String,
    pub train_cycle: String,
    pub cycle: String,
    /// The cycle was not the training cycle.
    pub unseen: bool,
    pub sc: String,
    pub method: String,
    /// `builtin:<method>/<stem>` or the file's path.
    pub policy_blob: String,
    /// The blob's CRC-32 (as `hess weights inspect` prints it).
    pub policy_fingerprint: String,
    pub cost_per_100km: f64,
    pub final_soc_sc: Option<f64>,
    /// The cost corrected to end at the initial SoC_sc ([`compare::corrected_per_100km`]).
    pub corrected_cost_per_100km: f64,
    pub dp_cost_per_100km: Option<f64>,
    pub gap_to_dp_pct: Option<f64>,
    pub gap_to_dp_corrected_pct: Option<f64>,
    /// |SoC_sc,T − 0.75| ≤ 0.001 (MODEL.md §11).
    pub success: bool,
    pub cost_reduction_pct: f64,
    pub capacity_loss_reduction_pct: f64,
    pub controller_fault_steps: Option<usize>,
    pub int_cost_per_100km: f64,
    pub int_final_soc_sc: Option<f64>,
    pub int_gap_to_dp_corrected_pct: Option<f64>,
    /// The policy was trained for another vehicle, pack or converter than the scenario its file
    /// name says (a renamed blob in `--dir`) and `--allow-foreign-policy` let it fly: what differs.
    pub warning: Option<String>,
}

/// The shipped policies of paper scenario `s` in `set`, (tab_comp label, blob) in
/// [`POLICY_METHODS`] order.
pub fn scenario_blobs(
    set: &PolicySet,
    s: &PaperScenario,
) -> Result<Vec<(&'static str, PolicyRef)>> {
    let mut out = Vec::new();
    for &(m, folder) in &POLICY_METHODS {
        let key = PolicyKey {
            method: folder,
            vehicle: s.vehicle,
            scenario: Some((s.cycle, s.paper_sc)),
            era: None,
        };
        if let Some(b) = set.find(&key)? {
            out.push((m, b));
        }
    }
    Ok(out)
}

/// Every shipped policy (in `set`) of every paper scenario, on its training cycle (with
/// `training`) and on every other cycle of its vehicle's class in `cycles/split.toml` (with
/// `unseen`). Scenarios without a shipped policy are skipped. A blob trained for another
/// scenario than its file name says is refused unless `foreign` allows it.
pub fn rows(
    set: &PolicySet,
    training: bool,
    unseen: bool,
    foreign: ForeignPolicy,
) -> Result<Vec<PolicyRow>> {
    let split = crate::cycle::split::Split::builtin()?;
    let mut out = Vec::new();
    for s in &paper::SCENARIOS {
        let blobs = scenario_blobs(set, s)?;
        if blobs.is_empty() {
            continue;
        }
        let mut cycles = Vec::new();
        if training {
            cycles.push(s.cycle);
        }
        if unseen {
            if let Some(class) = split.class_of(s.vehicle) {
                cycles.extend(class.drives().map(|(c, _)| c).filter(|c| *c != s.cycle));
            }
        }
        for cycle in cycles {
            out.extend(scenario_rows(s, cycle, &blobs, foreign)?);
        }
    }
    Ok(out)
}

/// The policies `blobs` of paper scenario `s` on `cycle` (one comparison: one DP solve).
fn scenario_rows(
    s: &PaperScenario,
    cycle: &str,
    blobs: &[(&str, PolicyRef)],
    foreign: ForeignPolicy,
) -> Result<Vec<PolicyRow>> {
    let inputs = super::tables::paper_inputs(s, cycle)?;
    let soc0 = inputs.preset.dp.soc_final;
    // before the DP solve: each blob against the scenario its file name says
    let flight = Flight::on(&inputs.preset, inputs.sc);
    let warnings = blobs
        .iter()
        .map(|(_, b)| foreign::check(b, &flight, foreign))
        .collect::<Result<Vec<_>>>()
        .with_context(|| format!("policies of {}", s.label))?;
    let tol = inputs.preset.dp.soc_final_tol;
    let specs: Vec<StrategySpec> = blobs
        .iter()
        .flat_map(|(_, b)| {
            [false, true].map(|int| StrategySpec::Policy {
                blob: b.clone(),
                int,
            })
        })
        .collect();
    let c = compare::compare(&inputs, &specs, soc0, false, foreign)
        .with_context(|| format!("policies of {} on {cycle}", s.label))?;
    let row = |(i, (method, blob)): (usize, &(&str, PolicyRef))| -> Result<PolicyRow> {
        let (f, q): (&CompareRow, &CompareRow) = (&c.rows[2 * i], &c.rows[2 * i + 1]);
        Ok(PolicyRow {
            scenario: s.label.into(),
            vehicle: s.vehicle.into(),
            train_cycle: s.cycle.into(),
            cycle: cycle.into(),
            unseen: cycle != s.cycle,
            sc: s.paper_sc.into(),
            method: (*method).into(),
            policy_blob: blob.to_string(),
            policy_fingerprint: blob.fingerprint()?,
            cost_per_100km: f.cost_per_100km,
            final_soc_sc: f.final_soc_sc,
            corrected_cost_per_100km: f.corrected_cost_per_100km,
            dp_cost_per_100km: c.dp_cost_per_100km,
            gap_to_dp_pct: f.gap_to_dp_pct,
            gap_to_dp_corrected_pct: f.gap_to_dp_corrected_pct,
            success: f.final_soc_sc.is_some_and(|x| (x - soc0).abs() <= tol),
            cost_reduction_pct: f.cost_reduction_pct,
            capacity_loss_reduction_pct: f.capacity_loss_reduction_pct,
            controller_fault_steps: f.controller_fault_steps,
            int_cost_per_100km: q.cost_per_100km,
            int_final_soc_sc: q.final_soc_sc,
            int_gap_to_dp_corrected_pct: q.gap_to_dp_corrected_pct,
            warning: warnings[i].clone(),
        })
    };
    blobs.iter().enumerate().map(row).collect()
}

/// The rows as Markdown: trained cycle and unseen cycles in two tables.
pub fn markdown(rows: &[PolicyRow]) -> String {
    let opt = |x: Option<f64>, p: usize| x.map_or("–".to_string(), |v| format!("{v:.p$}"));
    let mut md = String::from(
        "## Shipped policies through SIL: gap to the DP, training and unseen cycles\n\n\
         Each policy (`policies/<method>/<vehicle>-<cycle>-<NsXpY>.bin`) runs through the controller crate \
         from SoC_sc 0.75 (f32 actor; the integer actor beside it), against the DP of the same vehicle, pack \
         and cycle. Corrected: both costs corrected to end at 0.75, cost − price_ele·(E_sc,T − E_sc,0) \
         (MODEL.md §10). Success: |SoC_sc,T − 0.75| ≤ 0.001. Unseen cycles: the policy frozen, μ/σ of \
         its training cycle.\n",
    );
    for (title, unseen) in [
        ("Training cycle", false),
        ("Unseen cycles (frozen policies)", true),
    ] {
        let sel: Vec<&PolicyRow> = rows.iter().filter(|r| r.unseen == unseen).collect();
        if sel.is_empty() {
            continue;
        }
        let _ = write!(
            md,
            "\n### {title}\n\n\
             | scenario | cycle | method | cost CNY/100 km | final SoC_sc | DP cost | gap % | corrected gap % | success | int: corrected gap % / final SoC | cost reduction % |\n\
             |---|---|---|---:|---:|---:|---:|---:|---|---|---:|\n"
        );
        for r in sel {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.3} | {} | {} | {} | {} | {} | {} / {} | {:.1} |",
                r.scenario,
                r.cycle,
                r.method,
                r.cost_per_100km,
                opt(r.final_soc_sc, 4),
                opt(r.dp_cost_per_100km, 3),
                opt(r.gap_to_dp_pct, 2),
                opt(r.gap_to_dp_corrected_pct, 2),
                if r.success { "yes" } else { "no" },
                opt(r.int_gap_to_dp_corrected_pct, 2),
                opt(r.int_final_soc_sc, 4),
                r.cost_reduction_pct
            );
        }
    }
    let mut warned: Vec<&str> = Vec::new();
    for w in rows.iter().filter_map(|r| r.warning.as_deref()) {
        if !warned.contains(&w) {
            warned.push(w);
            let _ = write!(
                md,
                "\n**Warning:** {}\n",
                crate::io::weights::terminal_safe(w)
            );
        }
    }
    md
}
