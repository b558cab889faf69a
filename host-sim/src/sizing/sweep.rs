//! `hess size`: the SC sizing sweep (MODEL.md §9, §10). For every candidate (Ns, Np) of a vehicle,
//! one DP backward pass serves the initial SoC_sc of `dp.soc0` (0.50 / 0.75 / 0.95); each is
//! re-simulated through the scalar plant. Candidates run in parallel (rayon, one pass per core);
//! each finished candidate is written atomically to its own file of the result store
//! ([`super::store`]), so Ctrl-C or a crash loses nothing finished and a rerun skips it
//! (`--fresh` starts over); runs of the same inputs may share the store, others are refused.
//!
//! This is the engine of every sweep: [`SweepCase`] says what to solve and where, [`open_job`]
//! opens and scans its store (optionally only a shard's candidates), [`compute`] solves what is
//! missing in one pool, [`summarise`] selects. `hess size --vehicle` runs one case through it;
//! `hess size --paper` and every study (`crate::study`: files, shards, merge) run theirs.

use crate::config::Preset;
use crate::cycle::Cycle;
use crate::dp::{self, DpSetup, KernelMode};
use crate::io::atomic::{csv_string, write_atomic};
use crate::paper;
use crate::plant::supercap::ScConfig;
use crate::sizing::store::{self, Manifest, Reuse, Store};
use crate::sizing::{candidate_configs, pack_physicals};
use anyhow::{anyhow, bail, Context, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::path::PathBuf;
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// Problems found in the store and repaired (damaged, misplaced or stale candidate files;
    /// each was also printed on stderr when found).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// The solver setting of every candidate (part of the store's fingerprint).
const KERNEL: KernelMode = KernelMode::Pruned;

/// One scenario of a sweep: what to sweep and where its results go. `hess size` makes one per
/// vehicle; a study (`crate::study`) one per scenario, era and grid point.
#[derive(Debug, Clone)]
pub struct SweepCase {
    pub label: String,
    /// The store directory under the output directory ([`store::scenario_name`] for a plain
    /// sweep).
    pub dir: String,
    /// A study's preset overrides, for the manifest (`aging.temp_k=288.15`); `None` for a plain
    /// sweep.
    pub variant: Option<String>,
    pub preset: Preset,
    pub cycle: Cycle,
    /// The era (`None`: the preset's default).
    pub era: Option<String>,
    pub paper_sc: Option<String>,
    /// The candidates to solve, in their reporting order.
    pub candidates: Vec<ScConfig>,
}

impl SweepCase {
    /// The plain sweep of every §9 candidate of `preset` on `cycle` (`hess size --vehicle`).
    pub fn all_candidates(
        label: &str,
        preset: Preset,
        cycle: Cycle,
        era: Option<&str>,
        paper_sc: Option<String>,
    ) -> Result<SweepCase> {
        let m = manifest(&preset, &cycle, era)?;
        Ok(SweepCase {
            label: label.into(),
            dir: store::scenario_name(&m.vehicle, &m.cycle, &m.era),
            variant: None,
            candidates: candidate_configs(&preset),
            preset,
            cycle,
            era: era.map(str::to_string),
            paper_sc,
        })
    }

    /// What its result is labelled with.
    pub fn info(&self) -> CaseInfo {
        CaseInfo {
            label: self.label.clone(),
            vehicle: self.preset.name.clone(),
            cycle: self.cycle.name.clone(),
            era: self.era_name(),
            paper_sc: self.paper_sc.clone(),
        }
    }

    /// The era's name as reported (the preset's default if none was given).
    pub fn era_name(&self) -> String {
        self.era
            .clone()
            .unwrap_or_else(|| self.preset.default_era().name.clone())
    }

    /// The store manifest of this case.
    pub fn manifest(&self) -> Result<Manifest> {
        let mut m = manifest(&self.preset, &self.cycle, self.era.as_deref())?;
        m.variant = self.variant.clone();
        Ok(m)
    }
}

/// The labels of a case's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseInfo {
    pub label: String,
    pub vehicle: String,
    pub cycle: String,
    pub era: String,
    pub paper_sc: Option<String>,
}

/// One case of a sweep with its open store: what is known, what is still to compute.
pub struct Job {
    pub case: SweepCase,
    pub store: Store,
    /// Per candidate of `case.candidates`: its result once known (reused or computed).
    pub found: Vec<Option<CandidateResult>>,
    /// Indices into `case.candidates` still to compute, and whether the file was absent when
    /// scanned (then another run of the same inputs may still write it: look again before
    /// computing).
    pending: Vec<(usize, bool)>,
    pub warnings: Vec<String>,
}

impl Job {
    /// How many candidates this run still has to compute (or find written by another run).
    pub fn pending(&self) -> usize {
        self.pending.len()
    }
}

/// The store manifest of a sweep of `preset` on `cycle` in `era` (default: the preset's).
pub fn manifest(preset: &Preset, cycle: &Cycle, era: Option<&str>) -> Result<Manifest> {
    let era = match era {
        Some(e) => {
            &preset
                .era(e)
                .ok_or_else(|| anyhow!("unknown era `{e}`"))?
                .name
        }
        None => &preset.default_era().name,
    };
    let fingerprint = store::fingerprint(preset, cycle, era, &format!("{KERNEL:?}"))?;
    Ok(Manifest::new(&preset.name, &cycle.name, era, fingerprint))
}

/// Open the store of `case` under `out` and scan it. `study`: the fingerprint of the study the
/// store belongs to (its files are stamped); `only`: the indices into `case.candidates` this run
/// computes (a shard), `None` for all. Warnings are printed at once, before the minutes of work.
pub fn open_job(
    case: SweepCase,
    out: &Path,
    fresh: bool,
    study: Option<&str>,
    only: Option<&[usize]>,
) -> Result<Job> {
    if study.is_none() {
        // a plain sweep's files in a study directory would spoil its merge
        crate::io::outdir::refuse_foreign(out, "hess size", crate::io::outdir::RunKind::Store)?;
    }
    let (store, mut warnings) = Store::open_named(out, &case.dir, case.manifest()?, fresh)?;
    let store = match study {
        Some(fp) => store.for_study(fp),
        None => store,
    };
    let mut found: Vec<Option<CandidateResult>> = vec![None; case.candidates.len()];
    let wanted: Vec<usize> = match only {
        Some(ks) => ks.to_vec(),
        None => (0..case.candidates.len()).collect(),
    };
    let scs: Vec<ScConfig> = wanted.iter().map(|&k| case.candidates[k]).collect();
    let (scanned, scan_warnings) = store.scan(&scs);
    warnings.extend(scan_warnings);
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let mut pending = Vec::new();
    for (&k, r) in wanted.iter().zip(scanned) {
        match r {
            Some(r) => found[k] = Some(r),
            None => pending.push((k, !store.candidate_path(case.candidates[k]).exists())),
        }
    }
    Ok(Job {
        case,
        store,
        found,
        pending,
        warnings,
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
    let (_, trajs) = dp::solve(&setup, &preset.dp.soc0, KERNEL, false)?;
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

/// The battery-only vehicle on the cycle (the reference of every reduction).
pub fn battery_only(preset: &Preset, cycle: &Cycle, era: Option<&str>) -> Result<Reference> {
    let s = dp::battery_only_reference(preset, cycle, era)?;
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

/// What [`compute`] did: per job the candidates computed by this run, and where its time went.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ComputeStats {
    pub computed: Vec<usize>,
    /// Σ over the computed candidates of their solve time, in thread CPU time and in wall time
    /// [s].
    pub compute_cpu_s: f64,
    pub compute_wall_s: f64,
    /// Σ of the wall time the solver threads spend around the solves: the look for a file
    /// another run may have written meanwhile, serialising and writing the result [s].
    pub store_wall_s: f64,
    /// How long the run waited at its end for the flusher to get the last files to disk [s].
    pub flush_wait_s: f64,
}

/// One candidate done in [`compute`]: (job, candidate, result, computed by this run, times).
type Done = (usize, usize, CandidateResult, bool, UnitTime);

/// The time of one candidate in [`compute`].
#[derive(Default)]
struct UnitTime {
    cpu_s: f64,
    wall_s: f64,
    store_s: f64,
}

/// `clock_gettime(clock)` [s]; None where the system has no such clock.
#[cfg_attr(not(unix), allow(unused_variables))]
fn cpu_clock_s(clock: CpuClock) -> Option<f64> {
    #[cfg(unix)]
    {
        let id = match clock {
            CpuClock::Thread => libc::CLOCK_THREAD_CPUTIME_ID,
            CpuClock::Process => libc::CLOCK_PROCESS_CPUTIME_ID,
        };
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `t` is a valid, writable timespec for the duration of the call.
        if unsafe { libc::clock_gettime(id, &mut t) } == 0 {
            return Some(t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9);
        }
    }
    None
}

/// Whose CPU time [`cpu_clock_s`] reads.
#[derive(Clone, Copy)]
enum CpuClock {
    Thread,
    Process,
}

/// The CPU time of the calling thread [s] (wall time where the system has no thread clock).
pub fn thread_cpu_s() -> f64 {
    cpu_clock_s(CpuClock::Thread).unwrap_or_else(|| {
        static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
        START.get_or_init(Instant::now).elapsed().as_secs_f64()
    })
}

/// CPU time of this process, every thread [s] (0 where the system has no process clock).
pub fn process_cpu_s() -> f64 {
    cpu_clock_s(CpuClock::Process).unwrap_or(0.0)
}

/// Compute every pending candidate of `jobs` in one parallel pool (rayon), each written to its
/// store as it finishes; `refs[i]` is job i's battery-only reference. A flusher thread gets each
/// written file to disk ([`store::flush_file`]) while the pool goes on; the call returns once it
/// has flushed them all.
pub fn compute(jobs: &mut [Job], refs: &[Reference], progress: bool) -> Result<ComputeStats> {
    compute_with(jobs, refs, progress, &Hook::default())
}

/// Told of every finished candidate as (done, total) from the pool's threads; returning false
/// stops the run with [`Interrupted`] before the next candidate starts (finished candidates are
/// in the store, so a rerun resumes). The Python API's progress callback and Ctrl-C go through
/// it; the CLI's progress bar does not need it.
#[derive(Clone, Default)]
pub struct Hook(pub Option<std::sync::Arc<dyn Fn(usize, usize) -> bool + Send + Sync>>);

impl std::fmt::Debug for Hook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() {
            "Hook(set)"
        } else {
            "Hook(none)"
        })
    }
}

impl Hook {
    /// Whether to go on after `done` of `total` candidates.
    fn tell(&self, done: usize, total: usize) -> bool {
        self.0.as_ref().is_none_or(|f| f(done, total))
    }
}

/// A run stopped by its [`Hook`].
#[derive(Debug, thiserror::Error)]
#[error("interrupted (the finished candidates are stored; a rerun resumes)")]
pub struct Interrupted;

/// [`compute`] reporting to `hook`.
pub fn compute_with(
    jobs: &mut [Job],
    refs: &[Reference],
    progress: bool,
    hook: &Hook,
) -> Result<ComputeStats> {
    let work: Vec<(usize, usize, bool)> = jobs
        .iter()
        .enumerate()
        .flat_map(|(i, j)| j.pending.iter().map(move |&(k, recheck)| (i, k, recheck)))
        .collect();
    let bar = if progress {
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
    let jobs_ref: &[Job] = jobs;
    let total = work.len();
    let finished = std::sync::atomic::AtomicUsize::new(0);
    let stopped = std::sync::atomic::AtomicBool::new(false);
    let tick = || {
        let n = finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        if !hook.tell(n, total) {
            stopped.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    };
    let (to_flush, flush_queue) = std::sync::mpsc::channel::<PathBuf>();
    let (done, flush_wait_s) = std::thread::scope(|scope| -> Result<_> {
        let flusher = scope.spawn(move || -> Result<()> {
            // keep flushing after a failure (the others still deserve it); report the first
            let mut first = Ok(());
            for path in flush_queue {
                if let Err(e) = store::flush_file(&path) {
                    if first.is_ok() {
                        first = Err(e);
                    }
                }
            }
            first
        });
        let done: Result<Vec<Done>> = work
            .par_iter()
            .map(|&(i, k, recheck)| -> Result<_> {
                if stopped.load(std::sync::atomic::Ordering::Relaxed) {
                    return Err(Interrupted.into());
                }
                let j = &jobs_ref[i];
                let sc = j.case.candidates[k];
                let mut time = UnitTime::default();
                let t0 = Instant::now();
                // another run of the same inputs may have finished it meanwhile
                if recheck {
                    if let Reuse::Valid(r) = j.store.load(sc) {
                        bar.inc(1);
                        tick();
                        time.store_s = t0.elapsed().as_secs_f64();
                        return Ok((i, k, r, false, time));
                    }
                }
                let (c0, t1) = (thread_cpu_s(), Instant::now());
                time.store_s = (t1 - t0).as_secs_f64();
                let r = evaluate_candidate(
                    &j.case.preset,
                    &j.case.cycle,
                    sc,
                    j.case.era.as_deref(),
                    &refs[i],
                )
                .with_context(|| format!("{} {sc}", j.case.label))?;
                time.cpu_s = thread_cpu_s() - c0;
                let t2 = Instant::now();
                time.wall_s = (t2 - t1).as_secs_f64();
                let path = j.store.save(sc, &r)?;
                // the flusher only ends after the pool, so the queue is open
                let _ = to_flush.send(path);
                time.store_s += t2.elapsed().as_secs_f64();
                bar.set_message(format!("{} {sc}", j.case.label));
                bar.inc(1);
                tick();
                Ok((i, k, r, true, time))
            })
            .collect();
        drop(to_flush);
        let t = Instant::now();
        let flushed = flusher
            .join()
            .map_err(|_| anyhow!("the flusher thread panicked"))?;
        let wait = t.elapsed().as_secs_f64();
        // a failed solve first, then a failed flush
        let done = done?;
        flushed?;
        Ok((done, wait))
    })?;
    bar.finish_and_clear();
    let mut stats = ComputeStats {
        computed: vec![0; jobs.len()],
        flush_wait_s,
        ..ComputeStats::default()
    };
    for (i, k, r, here, t) in done {
        jobs[i].found[k] = Some(r);
        stats.computed[i] += usize::from(here);
        stats.compute_cpu_s += t.cpu_s;
        stats.compute_wall_s += t.wall_s;
        stats.store_wall_s += t.store_s;
    }
    Ok(stats)
}

/// The battery-only references of `jobs`, in parallel.
pub fn references(jobs: &[Job]) -> Result<Vec<Reference>> {
    jobs.par_iter()
        .map(|j| battery_only(&j.case.preset, &j.case.cycle, j.case.era.as_deref()))
        .collect()
}

/// Open, compute and summarise `cases` into `opts.out_dir` (`hess size`).
pub fn run_cases(cases: Vec<SweepCase>, opts: &SizeOptions) -> Result<Vec<ScenarioResult>> {
    run_cases_with(cases, opts, &Hook::default())
}

/// [`run_cases`] reporting to `hook`.
pub fn run_cases_with(
    cases: Vec<SweepCase>,
    opts: &SizeOptions,
    hook: &Hook,
) -> Result<Vec<ScenarioResult>> {
    let mut jobs = cases
        .into_iter()
        .map(|c| open_job(c, &opts.out_dir, opts.fresh, None, None))
        .collect::<Result<Vec<_>>>()?;
    let refs = references(&jobs)?;
    let stats = compute_with(&mut jobs, &refs, opts.progress, hook)?;
    jobs.into_iter()
        .zip(refs)
        .zip(stats.computed)
        .map(|((j, reference), n)| {
            let dir = j.store.dir().to_path_buf();
            let res = summarise(j, reference, n, opts.rule)?;
            write_summary(&res, &dir)?;
            Ok(res)
        })
        .collect()
}

/// The result of a finished job (`computed`: candidates this run computed).
pub fn summarise(
    j: Job,
    reference: Reference,
    computed: usize,
    rule: Rule,
) -> Result<ScenarioResult> {
    let c = &j.case;
    let cands: Vec<CandidateResult> = j
        .found
        .into_iter()
        .zip(&c.candidates)
        .map(|(r, sc)| r.ok_or_else(|| anyhow!("{} {sc}: no result (internal error)", c.label)))
        .collect::<Result<_>>()?;
    Ok(scenario_result(
        &c.info(),
        j.store.dir(),
        cands,
        reference,
        computed,
        rule,
        j.warnings,
    ))
}

/// Assemble the result of a case from its candidates' results (in the case's order).
pub fn scenario_result(
    case: &CaseInfo,
    dir: &Path,
    cands: Vec<CandidateResult>,
    reference: Reference,
    computed: usize,
    rule: Rule,
    warnings: Vec<String>,
) -> ScenarioResult {
    let selected = select(&cands, rule, &reference).cloned();
    let paper_candidate = case
        .paper_sc
        .as_ref()
        .and_then(|p| cands.iter().find(|c| &c.sc == p).cloned());
    ScenarioResult {
        label: case.label.clone(),
        vehicle: case.vehicle.clone(),
        cycle: case.cycle.clone(),
        era: case.era.clone(),
        dir: dir.display().to_string(),
        rule: rule.to_string(),
        candidates_total: cands.len(),
        computed_now: computed,
        resumed: cands.len() - computed,
        battery_only: reference,
        pareto: pareto(&cands),
        selected: selected.as_ref().map(|c| c.sc.clone()),
        paper_sc: case.paper_sc.clone(),
        paper_candidate,
        selected_candidate: selected,
        candidates: cands,
        warnings,
    }
}

/// `summary.json` and `candidates.csv` in the scenario's directory `dir`.
pub fn write_summary(res: &ScenarioResult, dir: &Path) -> Result<()> {
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(res)?.as_bytes(),
    )?;
    write_atomic(
        &dir.join("candidates.csv"),
        candidates_csv(&res.candidates)?.as_bytes(),
    )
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

pub fn candidates_csv(cands: &[CandidateResult]) -> Result<String> {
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
    // The one entry point validates the vehicle, the cycle and the era.
    let inputs = crate::sim::scenario::ScenarioSpec {
        vehicle,
        cycle,
        era: opts.era.as_deref(),
        ..Default::default()
    }
    .load()?;
    run_inputs(inputs, opts, &Hook::default())
}

/// [`run_vehicle`] on inputs already loaded (their SC size and era are not used: the sweep
/// covers every candidate at `opts.era`), reporting to `hook`.
pub fn run_inputs(
    inputs: crate::sim::scenario::ScenarioInputs,
    opts: &SizeOptions,
    hook: &Hook,
) -> Result<ScenarioResult> {
    let (preset, cycle) = (inputs.preset, inputs.cycle);
    let paper_sc = paper::SCENARIOS
        .iter()
        .find(|s| s.vehicle == preset.name)
        .map(|s| s.paper_sc.to_string());
    let label = format!("{} {}", preset.name, cycle.name);
    let case = SweepCase::all_candidates(&label, preset, cycle, opts.era.as_deref(), paper_sc)?;
    Ok(run_cases_with(vec![case], opts, hook)?.remove(0))
}
