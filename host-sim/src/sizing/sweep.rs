//! `hess size`: the SC sizing sweep (MODEL.md §9, §10). For every candidate (Ns, Np) of a vehicle,
//! one DP backward pass serves the initial SoC_sc of `dp.soc0` (0.50 / 0.75 / 0.95); each is
//! re-simulated through the scalar plant. Candidates run in parallel (rayon, one pass per core);
//! each finished candidate is written atomically to its own file, so Ctrl-C or a crash loses
//! nothing finished and a rerun skips it (`--fresh` starts over).

use crate::config::Preset;
use crate::cycle::Cycle;
use crate::dp::{self, DpSetup, KernelMode};
use crate::io::atomic::{csv_string, write_atomic};
use crate::paper;
use crate::plant::supercap::ScConfig;
use crate::sizing::{candidate_configs, pack_physicals};
use anyhow::{anyhow, bail, Context, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Instant;

/// The default selection rule (see [`Rule`]).
pub const DEFAULT_RULE: &str = "fewest-cells-within=5";

/// How the sweep picks one size among the feasible candidates. "Loss" is the battery capacity
/// loss averaged over the initial SoC of `dp.soc0`; "cost" the operation cost averaged likewise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Rule {
    /// The smallest mean capacity loss (ties: fewer cells).
    MinLoss,
    /// The smallest mean operation cost (ties: fewer cells).
    MinCost,
    /// The fewest cells whose capacity-loss reduction (against the battery-only vehicle) is at
    /// least (100 − PCT) % of the best reduction of any candidate (ties: smaller loss).
    FewestCellsWithin(f64),
}

impl FromStr for Rule {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Rule> {
        match s {
            "min-loss" => Ok(Rule::MinLoss),
            "min-cost" => Ok(Rule::MinCost),
            _ => {
                let pct = s
                    .strip_prefix("fewest-cells-within=")
                    .ok_or_else(|| anyhow!("unknown selection rule `{s}` (expected min-loss, min-cost or fewest-cells-within=PCT)"))?;
                let pct: f64 = pct
                    .parse()
                    .map_err(|_| anyhow!("selection rule `{s}`: `{pct}` is not a number"))?;
                if !(0.0..=100.0).contains(&pct) {
                    bail!("selection rule `{s}`: PCT must lie in [0, 100]");
                }
                Ok(Rule::FewestCellsWithin(pct))
            }
        }
    }
}

impl std::fmt::Display for Rule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rule::MinLoss => write!(f, "min-loss"),
            Rule::MinCost => write!(f, "min-cost"),
            Rule::FewestCellsWithin(p) => write!(f, "fewest-cells-within={p}"),
        }
    }
}

#[derive(Debug, Clone)]
pub struct SizeOptions {
    pub out_dir: PathBuf,
    pub rule: Rule,
    pub era: Option<String>,
    pub fresh: bool,
    pub progress: bool,
}

/// One initial SoC of one candidate (re-simulated figures).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SocResult {
    pub soc_sc0: f64,
    pub feasible: bool,
    pub capacity_loss_pct: f64,
    pub cost_per_100km: f64,
    pub cost_cny: f64,
    pub final_soc_sc: f64,
    pub sc_energy_change_cny: f64,
    pub dp_value_cny: f64,
    pub dp_model_cost_cny: f64,
    pub capacity_loss_reduction_pct: f64,
    pub cost_reduction_pct: f64,
    pub over_limit_steps: usize,
}

/// One candidate: physicals and the DP results for every initial SoC.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CandidateResult {
    pub sc: String,
    pub ns: u32,
    pub np: u32,
    pub cells: u32,
    pub mass_kg: f64,
    pub volume_m3: f64,
    pub mass_ratio_pct: f64,
    pub volume_ratio_pct: f64,
    pub sc_cost_cny: f64,
    pub sc_cost_ratio_pct: f64,
    pub feasible: bool,
    pub mean_capacity_loss_pct: f64,
    pub mean_cost_per_100km: f64,
    pub per_soc0: Vec<SocResult>,
}

/// The battery-only vehicle without SC (the reference of every reduction).
#[derive(Debug, Clone, Serialize)]
pub struct Reference {
    pub capacity_loss_pct: f64,
    pub cost_per_100km: f64,
    pub over_limit_steps: usize,
}

/// The sweep of one vehicle on one cycle.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioResult {
    pub label: String,
    pub vehicle: String,
    pub cycle: String,
    pub era: String,
    pub dir: String,
    pub rule: String,
    pub candidates_total: usize,
    pub computed_now: usize,
    pub resumed: usize,
    pub battery_only: Reference,
    /// Non-dominated in (cells, mean capacity loss, mean operation cost).
    pub pareto: Vec<String>,
    pub selected: Option<String>,
    pub paper_sc: Option<String>,
    /// The paper's Table 4 size in our sweep (if it is a candidate).
    pub paper_candidate: Option<CandidateResult>,
    pub selected_candidate: Option<CandidateResult>,
    pub candidates: Vec<CandidateResult>,
}

/// One scenario of a sweep: preset, cycle and where its results live.
struct Job {
    label: String,
    preset: Preset,
    cycle: Cycle,
    dir: PathBuf,
    paper_sc: Option<String>,
    all: Vec<ScConfig>,
    pending: Vec<ScConfig>,
}

/// FNV-1a 64: a stable fingerprint of the inputs a results directory was computed from.
fn fingerprint(parts: &[&str]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.bytes().chain([0u8]) {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

#[derive(Debug, Serialize, Deserialize, PartialEq)]
struct Meta {
    vehicle: String,
    cycle: String,
    era: String,
    fingerprint: String,
}

fn cand_path(dir: &Path, sc: &ScConfig) -> PathBuf {
    dir.join("candidates").join(format!("{sc}.json"))
}

fn prepare_job(
    label: &str,
    preset: Preset,
    cycle: Cycle,
    paper_sc: Option<String>,
    opts: &SizeOptions,
) -> Result<Job> {
    let era = match &opts.era {
        Some(e) => preset
            .era(e)
            .ok_or_else(|| anyhow!("unknown era `{e}`"))?
            .name
            .clone(),
        None => preset.default_era().name.clone(),
    };
    let dir = opts.out_dir.join(format!(
        "{}_{}_{}",
        preset.name,
        cycle.name,
        era.replace('+', "plus")
    ));
    let meta = Meta {
        vehicle: preset.name.clone(),
        cycle: cycle.name.clone(),
        era: era.clone(),
        fingerprint: fingerprint(&[
            env!("CARGO_PKG_VERSION"),
            "hess-dp-1",
            &preset.to_toml_string_for_dp(),
            &cycle.to_csv_string(),
            &era,
        ]),
    };
    let meta_path = dir.join("meta.json");
    if opts.fresh && dir.join("candidates").exists() {
        std::fs::remove_dir_all(dir.join("candidates"))
            .with_context(|| format!("--fresh: cannot clear {}", dir.display()))?;
    }
    if meta_path.exists() && !opts.fresh {
        let text = std::fs::read_to_string(&meta_path)
            .with_context(|| format!("cannot read {}", meta_path.display()))?;
        let old: Meta = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a sweep meta file", meta_path.display()))?;
        if old != meta {
            bail!(
                "{}: these results were computed from different inputs (preset, cycle, era or code version); rerun with --fresh or choose another --out",
                dir.display()
            );
        }
    }
    write_atomic(&meta_path, serde_json::to_string_pretty(&meta)?.as_bytes())?;
    let all = candidate_configs(&preset);
    let pending = all
        .iter()
        .copied()
        .filter(|c| !cand_path(&dir, c).exists())
        .collect();
    Ok(Job {
        label: label.into(),
        preset,
        cycle,
        dir,
        paper_sc,
        all,
        pending,
    })
}

/// Solve one candidate (one backward pass, a forward pass + re-simulation per initial SoC).
pub fn evaluate_candidate(
    preset: &Preset,
    cycle: &Cycle,
    sc: ScConfig,
    era: Option<&str>,
    reference: &Reference,
) -> Result<CandidateResult> {
    let setup = DpSetup::new(preset, cycle, sc, era)?;
    let (_, trajs) = dp::solve(&setup, &preset.dp.soc0, KernelMode::Pruned, false)?;
    let ph = pack_physicals(preset, sc);
    let era_name = setup.scenario.plant.era.name.clone();
    let cost = ph
        .cost
        .iter()
        .find(|e| e.era == era_name)
        .ok_or_else(|| anyhow!("era `{era_name}` missing from the pack costs"))?;
    let per_soc0: Vec<SocResult> = trajs
        .iter()
        .map(|t| {
            let s = &t.run.summary;
            SocResult {
                soc_sc0: t.soc_sc0,
                feasible: t.feasible,
                capacity_loss_pct: s.capacity_loss_pct,
                cost_per_100km: s.cost_per_100km,
                cost_cny: s.cost_cny,
                final_soc_sc: s.final_soc_sc.unwrap_or(f64::NAN),
                sc_energy_change_cny: s.sc_energy_change_cny,
                dp_value_cny: t.value0_cny,
                dp_model_cost_cny: t.model_cost_cny,
                capacity_loss_reduction_pct: dp::reduction_pct(
                    s.capacity_loss_pct,
                    reference.capacity_loss_pct,
                ),
                cost_reduction_pct: dp::reduction_pct(s.cost_per_100km, reference.cost_per_100km),
                over_limit_steps: s.over_limit_steps,
            }
        })
        .collect();
    let nf = per_soc0.len().max(1) as f64;
    Ok(CandidateResult {
        sc: sc.to_string(),
        ns: sc.ns,
        np: sc.np,
        cells: sc.cells(),
        mass_kg: ph.mass_kg,
        volume_m3: ph.volume_m3,
        mass_ratio_pct: ph.mass_ratio_pct,
        volume_ratio_pct: ph.volume_ratio_pct,
        sc_cost_cny: cost.sc_cost_cny,
        sc_cost_ratio_pct: cost.sc_cost_ratio_pct,
        feasible: per_soc0.iter().all(|r| r.feasible),
        mean_capacity_loss_pct: per_soc0.iter().map(|r| r.capacity_loss_pct).sum::<f64>() / nf,
        mean_cost_per_100km: per_soc0.iter().map(|r| r.cost_per_100km).sum::<f64>() / nf,
        per_soc0,
    })
}

fn reference_of(job: &Job, era: Option<&str>) -> Result<Reference> {
    let s = dp::battery_only_reference(&job.preset, &job.cycle, era)?;
    Ok(Reference {
        capacity_loss_pct: s.capacity_loss_pct,
        cost_per_100km: s.cost_per_100km,
        over_limit_steps: s.over_limit_steps,
    })
}

/// Candidates non-dominated in (cells, mean capacity loss, mean operation cost).
pub fn pareto(cands: &[CandidateResult]) -> Vec<String> {
    let f: Vec<&CandidateResult> = cands.iter().filter(|c| c.feasible).collect();
    f.iter()
        .filter(|a| {
            !f.iter().any(|b| {
                let le = b.cells <= a.cells
                    && b.mean_capacity_loss_pct <= a.mean_capacity_loss_pct
                    && b.mean_cost_per_100km <= a.mean_cost_per_100km;
                let lt = b.cells < a.cells
                    || b.mean_capacity_loss_pct < a.mean_capacity_loss_pct
                    || b.mean_cost_per_100km < a.mean_cost_per_100km;
                le && lt
            })
        })
        .map(|c| c.sc.clone())
        .collect()
}

/// Apply a selection rule to the feasible candidates.
pub fn select<'c>(
    cands: &'c [CandidateResult],
    rule: Rule,
    reference: &Reference,
) -> Option<&'c CandidateResult> {
    let f = cands.iter().filter(|c| c.feasible);
    let by = |key: fn(&CandidateResult) -> f64| {
        f.clone().min_by(|a, b| {
            key(a)
                .total_cmp(&key(b))
                .then(a.cells.cmp(&b.cells))
                .then(a.sc.cmp(&b.sc))
        })
    };
    match rule {
        Rule::MinLoss => by(|c| c.mean_capacity_loss_pct),
        Rule::MinCost => by(|c| c.mean_cost_per_100km),
        Rule::FewestCellsWithin(pct) => {
            let red = |c: &CandidateResult| {
                dp::reduction_pct(c.mean_capacity_loss_pct, reference.capacity_loss_pct)
            };
            let best = f.clone().map(red).fold(f64::NEG_INFINITY, f64::max);
            let need = best * (1.0 - pct / 100.0);
            f.filter(|c| red(c) >= need).min_by(|a, b| {
                a.cells
                    .cmp(&b.cells)
                    .then(
                        a.mean_capacity_loss_pct
                            .total_cmp(&b.mean_capacity_loss_pct),
                    )
                    .then(a.sc.cmp(&b.sc))
            })
        }
    }
}

fn run_jobs(jobs: Vec<Job>, opts: &SizeOptions) -> Result<Vec<ScenarioResult>> {
    let era = opts.era.as_deref();
    let refs: Vec<Reference> = jobs
        .iter()
        .map(|j| reference_of(j, era))
        .collect::<Result<_>>()?;
    let work: Vec<(usize, ScConfig)> = jobs
        .iter()
        .enumerate()
        .flat_map(|(i, j)| j.pending.iter().map(move |c| (i, *c)))
        .collect();
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(work.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} candidates ({per_sec}, eta {eta}) {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let started = Instant::now();
    work.par_iter().try_for_each(|&(i, sc)| -> Result<()> {
        let j = &jobs[i];
        let r = evaluate_candidate(&j.preset, &j.cycle, sc, era, &refs[i])
            .with_context(|| format!("{} {sc}", j.label))?;
        write_atomic(
            &cand_path(&j.dir, &sc),
            serde_json::to_string_pretty(&r)?.as_bytes(),
        )?;
        bar.set_message(format!("{} {sc}", j.label));
        bar.inc(1);
        Ok(())
    })?;
    bar.finish_and_clear();
    let _ = started;
    jobs.iter()
        .zip(refs)
        .map(|(j, reference)| collect(j, reference, opts))
        .collect()
}

/// Read every candidate file of a finished job and summarise it.
fn collect(j: &Job, reference: Reference, opts: &SizeOptions) -> Result<ScenarioResult> {
    let mut cands = Vec::with_capacity(j.all.len());
    for sc in &j.all {
        let p = cand_path(&j.dir, sc);
        let text =
            std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))?;
        let c: CandidateResult = serde_json::from_str(&text).with_context(|| {
            format!(
                "{}: not a candidate result (rerun with --fresh)",
                p.display()
            )
        })?;
        cands.push(c);
    }
    let selected = select(&cands, opts.rule, &reference).cloned();
    let paper_candidate = j
        .paper_sc
        .as_ref()
        .and_then(|p| cands.iter().find(|c| &c.sc == p).cloned());
    let res = ScenarioResult {
        label: j.label.clone(),
        vehicle: j.preset.name.clone(),
        cycle: j.cycle.name.clone(),
        era: opts
            .era
            .clone()
            .unwrap_or_else(|| j.preset.default_era().name.clone()),
        dir: j.dir.display().to_string(),
        rule: opts.rule.to_string(),
        candidates_total: j.all.len(),
        computed_now: j.pending.len(),
        resumed: j.all.len() - j.pending.len(),
        battery_only: reference,
        pareto: pareto(&cands),
        selected: selected.as_ref().map(|c| c.sc.clone()),
        paper_sc: j.paper_sc.clone(),
        paper_candidate,
        selected_candidate: selected,
        candidates: cands,
    };
    write_atomic(
        &j.dir.join("summary.json"),
        serde_json::to_string_pretty(&res)?.as_bytes(),
    )?;
    write_atomic(
        &j.dir.join("candidates.csv"),
        candidates_csv(&res.candidates)?.as_bytes(),
    )?;
    Ok(res)
}

/// One CSV row per (candidate, initial SoC).
#[derive(Serialize)]
struct CsvRow<'a> {
    sc: &'a str,
    ns: u32,
    np: u32,
    cells: u32,
    mass_kg: f64,
    volume_m3: f64,
    sc_cost_cny: f64,
    soc_sc0: f64,
    feasible: bool,
    capacity_loss_pct: f64,
    cost_per_100km: f64,
    final_soc_sc: f64,
    capacity_loss_reduction_pct: f64,
    cost_reduction_pct: f64,
}

fn candidates_csv(cands: &[CandidateResult]) -> Result<String> {
    let rows: Vec<CsvRow> = cands
        .iter()
        .flat_map(|c| {
            c.per_soc0.iter().map(move |r| CsvRow {
                sc: &c.sc,
                ns: c.ns,
                np: c.np,
                cells: c.cells,
                mass_kg: c.mass_kg,
                volume_m3: c.volume_m3,
                sc_cost_cny: c.sc_cost_cny,
                soc_sc0: r.soc_sc0,
                feasible: r.feasible,
                capacity_loss_pct: r.capacity_loss_pct,
                cost_per_100km: r.cost_per_100km,
                final_soc_sc: r.final_soc_sc,
                capacity_loss_reduction_pct: r.capacity_loss_reduction_pct,
                cost_reduction_pct: r.cost_reduction_pct,
            })
        })
        .collect();
    csv_string(&rows)
}

/// `hess size --vehicle V [--cycle C]`.
pub fn run_vehicle(
    vehicle: &str,
    cycle: Option<&str>,
    opts: &SizeOptions,
) -> Result<ScenarioResult> {
    let preset = Preset::load(vehicle)?;
    let cycle = Cycle::load(cycle.unwrap_or(&preset.default_cycle))?;
    let paper_sc = paper::SCENARIOS
        .iter()
        .find(|s| s.vehicle == preset.name)
        .map(|s| s.paper_sc.to_string());
    let label = format!("{} {}", preset.name, cycle.name);
    let job = prepare_job(&label, preset, cycle, paper_sc, opts)?;
    Ok(run_jobs(vec![job], opts)?.remove(0))
}

/// `hess size --paper`: the paper's six scenarios, all candidates in one parallel pool.
pub fn run_paper(opts: &SizeOptions) -> Result<Vec<ScenarioResult>> {
    let jobs = paper::SCENARIOS
        .iter()
        .map(|s| {
            prepare_job(
                s.label,
                Preset::load(s.vehicle)?,
                Cycle::builtin(s.cycle)?,
                Some(s.paper_sc.to_string()),
                opts,
            )
        })
        .collect::<Result<Vec<_>>>()?;
    run_jobs(jobs, opts)
}
