//! Dynamic programming (MODEL.md §10): a generic engine ([`engine`]), the HESS problem on it
//! ([`hess`]) with its fast kernels ([`kernel`]), and the `hess dp` command.
//!
//! The figures reported for a DP solution always come from re-simulating its controls through
//! the scalar plant ([`Scenario::run`] with [`Replay`], SoC_bat integrated); the DP's own model
//! cost (V_oc fixed to the battery-only run) is reported beside them.
//!
//! The battery's SoC window (MODEL.md §4) enters the DP through that split: its state is SoC_sc
//! alone, and SoC_bat only through V_oc(k) of the battery-only run, which is a model of SoC_bat
//! only while that run stays inside the window. So a trajectory is feasible only if the DP's
//! forward pass is (terminal set reached, every step within the limits of §4–§6) **and** neither
//! the battery-only reference run nor the re-simulation of the DP's controls takes SoC_bat to an
//! edge of its window (the plant step then gives or takes less than asked, MODEL.md §6). The
//! sweep drops such candidates; `hess dp` reports them with `dp_feasible = false` and flagged.

pub mod engine;
pub mod hess;
pub mod kernel;

use crate::config::Preset;
use crate::cycle::Cycle;
use crate::plant::supercap::ScConfig;
use crate::sim::scenario::Scenario;
use crate::sim::simulate::{self, RunOptions, RunResult, RunSummary};
use crate::sim::strategy::{BatteryOnly, Replay};
use anyhow::{bail, Result};
use engine::Tables;
pub use hess::{HessProblem, Isa, KernelMode};
use serde::Serialize;

/// A vehicle with its SC pack on a cycle, and the battery OCV series of its battery-only run
/// (SC mass included) that the DP uses as V_oc(k).
pub struct DpSetup {
    pub scenario: Scenario,
    pub voc_v: Vec<f64>,
    pub p_d_w: Vec<f64>,
    /// Steps where that run found the battery empty or full (MODEL.md §4): V_oc(k) is then no
    /// model of SoC_bat, and every trajectory is infeasible (see the module doc).
    pub reference_window_steps: usize,
}

impl DpSetup {
    pub fn new(preset: &Preset, cycle: &Cycle, sc: ScConfig, era: Option<&str>) -> Result<DpSetup> {
        let scenario = Scenario::new(preset, cycle, Some(sc), era)?;
        Ok(Self::from_scenario(scenario))
    }

    pub fn from_scenario(scenario: Scenario) -> DpSetup {
        let (voc_v, reference_window_steps) = battery_only_voc_and_window(&scenario);
        DpSetup {
            voc_v,
            reference_window_steps,
            p_d_w: scenario.demand.p_d_w(),
            scenario,
        }
    }

    pub fn problem(&self, mode: KernelMode) -> Result<HessProblem<'_>> {
        HessProblem::new(
            &self.scenario.plant,
            &self.scenario.preset.dp,
            self.p_d_w.clone(),
            self.voc_v.clone(),
            mode,
        )
    }
}

/// V_oc(k) of the battery-only run of `scenario`'s vehicle (SC mass included): the battery OCV
/// series the DP's model uses (MODEL.md §10). It follows from the demand P_d alone.
pub fn battery_only_voc(scenario: &Scenario) -> Vec<f64> {
    battery_only_voc_and_window(scenario).0
}

/// [`battery_only_voc`] and the number of steps that run spends at an edge of the battery's SoC
/// window; V_oc is collected without the run's trace (a few hundred bytes per step).
fn battery_only_voc_and_window(scenario: &Scenario) -> (Vec<f64>, usize) {
    let mut voc_v = Vec::with_capacity(scenario.demand.steps.len());
    let opts = RunOptions {
        soc_sc0: scenario.preset.dp.soc_final,
        record_trace: false,
    };
    let (plant, demand) = (&scenario.plant, &scenario.demand);
    let bo = simulate::run_observed(plant, demand, &mut BatteryOnly, opts, |o| {
        voc_v.push(o.voc_v)
    });
    let window_steps = bo.summary.battery_empty_steps + bo.summary.battery_full_steps;
    (voc_v, window_steps)
}

/// One DP trajectory from one initial SoC_sc.
#[derive(Debug, Clone)]
pub struct DpTrajectory {
    pub soc_sc0: f64,
    pub u_w: Vec<f64>,
    /// Σ J_k of the forward pass with V_oc(k) fixed (the DP's model) \[CNY\].
    pub model_cost_cny: f64,
    /// Cost-to-go promised by the backward pass at SoC_sc0 \[CNY\].
    pub value0_cny: f64,
    /// The DP's forward pass reached the terminal set within the limits of MODEL.md §4–§6.
    pub model_feasible: bool,
    /// `model_feasible`, and SoC_bat stayed inside its window in the battery-only reference run
    /// and in the re-simulation (see the module doc).
    pub feasible: bool,
    /// The re-simulation through the scalar plant (SoC_bat integrated).
    pub run: RunResult,
}

/// Backward pass once, then one forward pass + re-simulation per initial SoC.
pub fn solve(
    setup: &DpSetup,
    soc0: &[f64],
    mode: KernelMode,
    record_trace: bool,
) -> Result<(Tables, Vec<DpTrajectory>)> {
    let p = setup.problem(mode)?;
    let sc = &setup.scenario.plant.sc;
    let (lo, hi) = sc.as_ref().map_or((0.0, 0.0), |s| (s.soc_min, s.soc_max));
    for &x in soc0 {
        if !(lo..=hi).contains(&x) {
            bail!("initial SoC_sc {x} is outside the SC window [{lo}, {hi}]");
        }
    }
    let need = memory_estimate_bytes(&p, soc0.len(), record_trace);
    if let Some(avail) = available_memory_bytes() {
        if need > avail {
            bail!(
                "the DP of this cycle ({} steps) needs about {} MB, but only {} MB are available: use a shorter cycle or free memory",
                p.voc_v().len(),
                need >> 20,
                avail >> 20
            );
        }
    }
    let tables = engine::backward(&p);
    let forwards = engine::forward_many(&p, &tables, soc0);
    let trajs = soc0
        .iter()
        .zip(forwards)
        .map(|(&x0, f)| {
            let forward = Forward {
                u_w: f
                    .controls
                    .iter()
                    .map(|&j| p.controls_w()[j as usize])
                    .collect(),
                cost: f.cost,
                value0: f.value0,
                feasible: f.feasible,
            };
            trajectory(setup, x0, forward, record_trace)
        })
        .collect();
    Ok((tables, trajs))
}

/// One forward pass of the DP's model: the controls and what the model says of them.
#[derive(Debug, Clone)]
struct Forward {
    u_w: Vec<f64>,
    cost: f64,
    value0: f64,
    feasible: bool,
}

/// A forward pass re-simulated through the scalar plant from `x0`.
fn trajectory(setup: &DpSetup, x0: f64, f: Forward, record_trace: bool) -> DpTrajectory {
    let mut replay = Replay {
        label: "dp".into(),
        u_w: f.u_w,
    };
    let run = setup.scenario.run(&mut replay, x0, record_trace);
    let s = &run.summary;
    let window_ok = setup.reference_window_steps == 0
        && s.battery_empty_steps == 0
        && s.battery_full_steps == 0;
    DpTrajectory {
        soc_sc0: x0,
        u_w: replay.u_w,
        model_cost_cny: f.cost,
        value0_cny: f.value0,
        model_feasible: f.feasible,
        feasible: f.feasible && window_ok,
        run,
    }
}

/// Forward passes kept by [`solve_shared`] (bounded: a few hundred problems of the longest
/// built-in cycle are a few tens of MB).
const SHARED_CAPACITY: usize = 1024;

type SharedKey = ([u8; 32], u64);

/// Forward passes [`solve_shared`] reused (for tests and benchmarks).
static SHARED_HITS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// How many forward passes [`solve_shared`] has reused in this process.
pub fn shared_hits() -> u64 {
    SHARED_HITS.load(std::sync::atomic::Ordering::Relaxed)
}

fn shared() -> &'static std::sync::Mutex<std::collections::HashMap<SharedKey, Forward>> {
    static SHARED: std::sync::OnceLock<
        std::sync::Mutex<std::collections::HashMap<SharedKey, Forward>>,
    > = std::sync::OnceLock::new();
    SHARED.get_or_init(Default::default)
}

/// SHA-256 of everything the backward and forward passes read ([`DpSetup::problem`]): the
/// plant (battery, SC pack, converter, aging, prices, era), the DP grid settings, the kernel
/// mode, P_d(k) and V_oc(k). `Debug` prints every f64 in its shortest round-trip form, so equal
/// digests mean bit-equal inputs (the vehicle's name and the cycle's name are not read).
fn problem_digest(setup: &DpSetup, mode: KernelMode) -> [u8; 32] {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    h.update(format!("{:?}", setup.scenario.plant).as_bytes());
    h.update(format!("{:?}", setup.scenario.preset.dp).as_bytes());
    h.update(format!("{mode:?}").as_bytes());
    for series in [&setup.p_d_w, &setup.voc_v] {
        h.update((series.len() as u64).to_le_bytes());
        for x in series.iter() {
            h.update(x.to_bits().to_le_bytes());
        }
    }
    h.finalize().into()
}

/// [`solve`] without the tables, sharing work between the calls of one process: a problem
/// solved before (same inputs bit for bit, see `problem_digest`) from the same initial SoC
/// reuses that forward pass, and only the re-simulation (cheap; its figures are what is
/// reported) runs again. `hess reproduce` solves the same problems in several tables (the DP
/// row, the strategy comparison, the 2026 feasibility row, the sensitivities' default points);
/// the results are identical to [`solve`]'s, bit for bit.
pub fn solve_shared(
    setup: &DpSetup,
    soc0: &[f64],
    mode: KernelMode,
    record_trace: bool,
) -> Result<Vec<DpTrajectory>> {
    let digest = problem_digest(setup, mode);
    let cached: Option<Vec<Forward>> = {
        let map = shared().lock().unwrap_or_else(|e| e.into_inner());
        soc0.iter()
            .map(|x| map.get(&(digest, x.to_bits())).cloned())
            .collect()
    };
    if let Some(forwards) = cached {
        SHARED_HITS.fetch_add(soc0.len() as u64, std::sync::atomic::Ordering::Relaxed);
        return Ok(soc0
            .iter()
            .zip(forwards)
            .map(|(&x0, f)| trajectory(setup, x0, f, record_trace))
            .collect());
    }
    let (_, trajs) = solve(setup, soc0, mode, record_trace)?;
    let mut map = shared().lock().unwrap_or_else(|e| e.into_inner());
    if map.len() + trajs.len() > SHARED_CAPACITY {
        map.clear();
    }
    for t in &trajs {
        map.insert(
            (digest, t.soc_sc0.to_bits()),
            Forward {
                u_w: t.u_w.clone(),
                cost: t.model_cost_cny,
                value0: t.value0_cny,
                feasible: t.model_feasible,
            },
        );
    }
    Ok(trajs)
}

/// What [`solve`] holds at its peak \[bytes\], an estimate: the problem's tables
/// ([`HessProblem::memory_estimate_bytes`]) and, per step and initial SoC, the forward pass
/// (control, state), the controls in W (twice: trajectory and replay) and, if recorded, the
/// re-simulation's trace and outcomes.
pub fn memory_estimate_bytes(p: &HessProblem, n_soc0: usize, record_trace: bool) -> usize {
    let per_step = 4
        + 8
        + 2 * 8
        + if record_trace {
            std::mem::size_of::<simulate::TraceRow>()
                + std::mem::size_of::<crate::plant::StepOutcome>()
        } else {
            0
        };
    p.memory_estimate_bytes() + p.voc_v().len() * n_soc0 * per_step
}

/// The memory available to a new allocation [bytes] (`MemAvailable` of `/proc/meminfo`), `None`
/// where the system does not say.
fn available_memory_bytes() -> Option<usize> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: usize = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

/// The battery-only vehicle without SC mass: the reference of every reduction (MODEL.md §10).
pub fn battery_only_reference(
    preset: &Preset,
    cycle: &Cycle,
    era: Option<&str>,
) -> Result<RunSummary> {
    Ok(Scenario::new(preset, cycle, None, era)?
        .run(&mut BatteryOnly, 0.0, false)
        .summary)
}

/// Reduction of `ours` against `base` in % (positive = ours is lower).
pub fn reduction_pct(ours: f64, base: f64) -> f64 {
    if base == 0.0 {
        0.0
    } else {
        100.0 * (base - ours) / base
    }
}

/// The JSON of `hess dp`: the summary keys of `hess simulate` plus the DP's own figures.
#[derive(Debug, Clone, Serialize)]
pub struct DpReport {
    #[serde(flatten)]
    pub summary: RunSummary,
    /// Relative to the battery-only vehicle without SC mass [%].
    pub capacity_loss_reduction_pct: f64,
    pub cost_reduction_pct: f64,
    pub battery_only_capacity_loss_pct: f64,
    pub battery_only_cost_per_100km: f64,
    /// The backward pass's cost-to-go at SoC_sc0 \[CNY\].
    pub dp_value_cny: f64,
    /// Σ J_k of the forward pass with V_oc(k) from the battery-only run \[CNY\].
    pub dp_model_cost_cny: f64,
    /// (re-simulated − model) / model.
    pub resim_vs_model_rel: f64,
    /// The trajectory is feasible: the DP's model reached the terminal set, and SoC_bat stayed
    /// inside its window in the reference run and the re-simulation (see the module doc).
    pub dp_feasible: bool,
    /// Steps where the battery-only run that gives the DP its V_oc(k) found the battery empty or
    /// full (MODEL.md §4).
    pub reference_window_steps: usize,
    pub kernel: String,
}

/// The DP found no trajectory into the terminal set (a typed error, so callers such as the
/// Python API can tell an infeasible scenario from bad input; the message is the CLI's).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct NoFeasibleTrajectory(pub String);

/// `hess dp`: solve, re-simulate, compare with the battery-only vehicle. An error if the DP's
/// model has no feasible trajectory; a report with `dp_feasible = false` (and the summary
/// flagged) if SoC_bat leaves its window.
pub fn run_dp(
    preset: &Preset,
    cycle: &Cycle,
    sc: ScConfig,
    soc0: f64,
    era: Option<&str>,
    record_trace: bool,
) -> Result<(DpReport, RunResult)> {
    let setup = DpSetup::new(preset, cycle, sc, era)?;
    let mut trajs = solve_shared(&setup, &[soc0], KernelMode::Pruned, record_trace)?;
    let t = trajs.remove(0);
    if !t.model_feasible {
        let why = if setup.reference_window_steps > 0 {
            format!(" (and the battery-only run that gives the DP its V_oc(k) finds the battery empty or full on {} steps: SoC_bat leaves its window [{}, {}])", setup.reference_window_steps, preset.battery_cell.soc_min, preset.battery_cell.soc_max)
        } else {
            String::new()
        };
        return Err(NoFeasibleTrajectory(format!("no feasible DP trajectory for {sc} on {} from SoC_sc {soc0}: the terminal set |SoC_sc,N − {}| ≤ {} cannot be reached without breaking a limit{why}", cycle.name, preset.dp.soc_final, preset.dp.soc_final_tol)).into());
    }
    let base = battery_only_reference(preset, cycle, era)?;
    let mut s = t.run.summary.clone();
    s.flagged |= !t.feasible;
    let report = DpReport {
        capacity_loss_reduction_pct: reduction_pct(s.capacity_loss_pct, base.capacity_loss_pct),
        cost_reduction_pct: reduction_pct(s.cost_per_100km, base.cost_per_100km),
        battery_only_capacity_loss_pct: base.capacity_loss_pct,
        battery_only_cost_per_100km: base.cost_per_100km,
        dp_value_cny: t.value0_cny,
        dp_model_cost_cny: t.model_cost_cny,
        resim_vs_model_rel: (s.cost_cny - t.model_cost_cny) / t.model_cost_cny,
        dp_feasible: t.feasible,
        reference_window_steps: setup.reference_window_steps,
        kernel: format!("{:?}/{:?}", Isa::detect(), KernelMode::Pruned),
        summary: s,
    };
    Ok((report, t.run))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn json<T: Serialize>(v: &T) -> String {
        serde_json::to_string(v).unwrap()
    }

    #[test]
    fn solve_shared_equals_solve_bit_for_bit_and_reuses_only_equal_problems() {
        let p = Preset::load("sedan").unwrap();
        let c = Cycle::builtin("cltc_p").unwrap();
        let setup = DpSetup::new(&p, &c, "109s1p".parse().unwrap(), None).unwrap();
        let (_, direct) = solve(&setup, &[0.5, 0.75], KernelMode::Pruned, true).unwrap();
        let first = solve_shared(&setup, &[0.75, 0.5], KernelMode::Pruned, true).unwrap();
        let hits = shared_hits();
        // the same problem built again from scratch, asked in another order, without traces
        let again_setup = DpSetup::new(&p, &c, "109s1p".parse().unwrap(), None).unwrap();
        let again = solve_shared(&again_setup, &[0.5, 0.75], KernelMode::Pruned, true).unwrap();
        assert!(shared_hits() >= hits + 2, "the second call reused nothing");
        for (d, (f, a)) in direct
            .iter()
            .zip([(&first[1], &again[0]), (&first[0], &again[1])])
        {
            for t in [f, a] {
                assert_eq!(d.soc_sc0.to_bits(), t.soc_sc0.to_bits());
                assert_eq!(d.u_w, t.u_w);
                assert_eq!(d.model_cost_cny.to_bits(), t.model_cost_cny.to_bits());
                assert_eq!(d.value0_cny.to_bits(), t.value0_cny.to_bits());
                assert_eq!(
                    (d.model_feasible, d.feasible),
                    (t.model_feasible, t.feasible)
                );
                assert_eq!(json(&d.run.summary), json(&t.run.summary));
                assert_eq!(json(&d.run.trace), json(&t.run.trace));
            }
        }
        // another era, another SC size or another kernel mode is another problem
        let digest = problem_digest(&setup, KernelMode::Pruned);
        assert_eq!(digest, problem_digest(&again_setup, KernelMode::Pruned));
        assert_ne!(digest, problem_digest(&setup, KernelMode::Exhaustive));
        let era = DpSetup::new(&p, &c, "109s1p".parse().unwrap(), Some("2030")).unwrap();
        assert_ne!(digest, problem_digest(&era, KernelMode::Pruned));
        let size = DpSetup::new(&p, &c, "110s1p".parse().unwrap(), None).unwrap();
        assert_ne!(digest, problem_digest(&size, KernelMode::Pruned));
    }
}
