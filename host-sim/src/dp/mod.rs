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
//!
//! Where the power limits cannot be met on some steps the ordinary DP has no trajectory; `hess
//! dp` then solves the shortfall mode ([`solve_shortfall`], MODEL.md §10, ours): the battery
//! saturates at its pack limit as in the simulator, and the unserved energy is priced at
//! `dp.unserved_penalty_cny_per_kwh`, so the DP serves all it can and reports which steps it
//! could not serve instead of refusing ([`Shortfall`] says when).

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

    /// The problem in the shortfall mode (MODEL.md §10, ours): unserved energy priced at
    /// `dp.unserved_penalty_cny_per_kwh` ([`HessProblem::set_shortfall`]).
    pub fn shortfall_problem(&self) -> Result<HessProblem<'_>> {
        let mut p = self.problem(KernelMode::Scalar)?;
        p.set_shortfall(self.scenario.preset.dp.unserved_penalty_cny_per_kwh);
        Ok(p)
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
    /// Solved in the shortfall mode (MODEL.md §10, ours: power beyond the limits allowed and
    /// priced, [`solve_shortfall`]).
    pub shortfall_mode: bool,
    /// Per step, the power the DP's model leaves unserved (the battery at its pack limit, MODEL.md
    /// §6) \[W\]; empty outside the shortfall mode, where no step leaves any.
    pub unserved_w: Vec<f64>,
    /// The model's penalty on that power, Σ price·unserved·Ts \[CNY\] (in `value0_cny`, not in
    /// `model_cost_cny`); 0 outside the shortfall mode.
    pub unserved_penalty_cny: f64,
    /// The energy the DP's model leaves unserved, Σ unserved·Ts \[kWh\] (0 outside the mode).
    pub unserved_energy_kwh: f64,
    /// Steps k where the re-simulation found the battery beyond its pack limit (its
    /// `over_limit_steps`, listed).
    pub resim_unserved_steps: Vec<usize>,
}

impl DpTrajectory {
    /// Steps k where the DP's model leaves power unserved.
    pub fn unserved_steps(&self) -> Vec<usize> {
        self.unserved_w
            .iter()
            .enumerate()
            .filter(|(_, &w)| w > 0.0)
            .map(|(k, _)| k)
            .collect()
    }
}

/// Backward pass once, then one forward pass + re-simulation per initial SoC.
pub fn solve(
    setup: &DpSetup,
    soc0: &[f64],
    mode: KernelMode,
    record_trace: bool,
) -> Result<(Tables, Vec<DpTrajectory>)> {
    let p = setup.problem(mode)?;
    solve_problem(setup, &p, soc0, record_trace)
}

/// [`solve`] in the shortfall mode (MODEL.md §10, ours): where the power limits cannot be met,
/// the battery gives its maximum and the DP minimises Σ J_k + `dp.unserved_penalty_cny_per_kwh` ·
/// (unserved energy), so a reference exists for every cycle whose terminal set is reachable. Runs
/// the scalar reference minimisation ([`HessProblem::set_shortfall`]). Each trajectory's
/// `model_cost_cny` is Σ J_k without the penalty, its `unserved_w` the power left unserved per
/// step; `feasible` only if none is.
pub fn solve_shortfall(
    setup: &DpSetup,
    soc0: &[f64],
    record_trace: bool,
) -> Result<(Tables, Vec<DpTrajectory>)> {
    let p = setup.shortfall_problem()?;
    solve_problem(setup, &p, soc0, record_trace)
}

/// The backward pass, the forward passes from `soc0` and their re-simulations, on a problem built
/// from `setup`.
fn solve_problem(
    setup: &DpSetup,
    p: &HessProblem,
    soc0: &[f64],
    record_trace: bool,
) -> Result<(Tables, Vec<DpTrajectory>)> {
    let sc = &setup.scenario.plant.sc;
    let (lo, hi) = sc.as_ref().map_or((0.0, 0.0), |s| (s.soc_min, s.soc_max));
    for &x in soc0 {
        if !(lo..=hi).contains(&x) {
            bail!("initial SoC_sc {x} is outside the SC window [{lo}, {hi}]");
        }
    }
    let need = memory_estimate_bytes(p, soc0.len(), record_trace);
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
    let tables = engine::backward(p);
    let forwards = engine::forward_many(p, &tables, soc0);
    let trajs = soc0
        .iter()
        .zip(forwards)
        .map(|(&x0, f)| {
            let u_w: Vec<f64> = f
                .controls
                .iter()
                .map(|&j| p.controls_w()[j as usize])
                .collect();
            let mut forward = Forward {
                cost: f.cost,
                value0: f.value0,
                feasible: f.feasible,
                shortfall_mode: false,
                unserved_w: Vec::new(),
                unserved_penalty_cny: 0.0,
                unserved_energy_kwh: 0.0,
                u_w,
            };
            if p.shortfall_mode() {
                model_shortfall(p, &f.states, &mut forward);
            }
            trajectory(setup, x0, forward, record_trace)
        })
        .collect();
    Ok((tables, trajs))
}

/// The shortfall mode's split of a forward pass (states `states`, controls `f.u_w`) into the
/// model's Σ J_k (`f.cost`, BIG if infeasible), the power left unserved per step and its penalty,
/// by stepping the model again ([`HessProblem::model_step`]: the same arithmetic as the pass).
fn model_shortfall(p: &HessProblem, states: &[f64], f: &mut Forward) {
    let (mut cost, mut penalty, mut unserved_j) = (0.0, 0.0, 0.0);
    f.unserved_w = Vec::with_capacity(f.u_w.len());
    for (k, (&u, &x)) in f.u_w.iter().zip(states).enumerate() {
        let shortfall = match p.model_step(k, x, u) {
            Ok(o) => {
                cost += o.cost_cny();
                penalty += p.unserved_penalty_cny(o.shortfall_w);
                unserved_j += o.shortfall_w * p.plant.ts_s;
                o.shortfall_w
            }
            Err(_) => 0.0,
        };
        f.unserved_w.push(shortfall);
    }
    f.shortfall_mode = true;
    f.unserved_penalty_cny = penalty;
    f.unserved_energy_kwh = unserved_j / 3.6e6;
    if f.feasible {
        f.cost = cost;
    }
}

/// One forward pass of the DP's model: the controls and what the model says of them.
#[derive(Debug, Clone)]
struct Forward {
    u_w: Vec<f64>,
    cost: f64,
    value0: f64,
    feasible: bool,
    /// [`DpTrajectory`]'s fields of the same names.
    shortfall_mode: bool,
    unserved_w: Vec<f64>,
    unserved_penalty_cny: f64,
    unserved_energy_kwh: f64,
}

/// A forward pass re-simulated through the scalar plant from `x0`.
fn trajectory(setup: &DpSetup, x0: f64, f: Forward, record_trace: bool) -> DpTrajectory {
    let mut replay = Replay {
        label: "dp".into(),
        u_w: f.u_w,
    };
    let mut resim_unserved_steps = Vec::new();
    let mut k = 0;
    let run = setup
        .scenario
        .run_observed(&mut replay, x0, record_trace, |o| {
            if o.shortfall_w > 0.0 {
                resim_unserved_steps.push(k);
            }
            k += 1;
        });
    let s = &run.summary;
    let window_ok = setup.reference_window_steps == 0
        && s.battery_empty_steps == 0
        && s.battery_full_steps == 0;
    let served = f.unserved_w.iter().all(|&w| w <= 0.0);
    DpTrajectory {
        soc_sc0: x0,
        u_w: replay.u_w,
        model_cost_cny: f.cost,
        value0_cny: f.value0,
        model_feasible: f.feasible,
        feasible: f.feasible && window_ok && served,
        run,
        shortfall_mode: f.shortfall_mode,
        unserved_w: f.unserved_w,
        unserved_penalty_cny: f.unserved_penalty_cny,
        unserved_energy_kwh: f.unserved_energy_kwh,
        resim_unserved_steps,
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
                shortfall_mode: t.shortfall_mode,
                unserved_w: t.unserved_w.clone(),
                unserved_penalty_cny: t.unserved_penalty_cny,
                unserved_energy_kwh: t.unserved_energy_kwh,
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
    /// Solved in the shortfall mode (MODEL.md §10, ours): the power limits cannot be met on
    /// some steps, so the DP minimised the unserved energy (priced at `dp.unserved_penalty_cny_per_kwh`)
    /// and then the usual cost.
    pub shortfall_mode: bool,
    /// The energy the DP's model leaves unserved \[kWh\] (0 outside the shortfall mode; the
    /// re-simulation's own figure is `shortfall_kwh`).
    pub unserved_energy_kwh: f64,
    /// Steps k (0-based, as the trace's `k`) where the DP's model leaves power unserved.
    pub unserved_steps: Vec<usize>,
    /// The model's penalty on that energy \[CNY\] (in `dp_value_cny`, not in `dp_model_cost_cny`).
    pub unserved_penalty_cny: f64,
    /// Steps k where the re-simulation finds the battery beyond its pack limit (its
    /// `over_limit_steps`, listed).
    pub resim_unserved_steps: Vec<usize>,
}

/// When `hess dp` solves the shortfall mode (MODEL.md §10, ours; `--shortfall`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Shortfall {
    /// Only if the ordinary DP finds no feasible trajectory and the battery-only run that gives
    /// the DP its V_oc(k) stays inside the battery's SoC window (outside it V_oc(k) is no model
    /// of SoC_bat, and the refusal with its reason is the honest answer).
    Auto,
    /// Never: an infeasible DP is refused with an error.
    Off,
    /// Always (a feasible cycle then gives a trajectory with nothing unserved, from the scalar
    /// minimisation).
    On,
}

impl std::str::FromStr for Shortfall {
    type Err = String;
    fn from_str(s: &str) -> Result<Shortfall, String> {
        match s {
            "auto" => Ok(Shortfall::Auto),
            "off" => Ok(Shortfall::Off),
            "on" => Ok(Shortfall::On),
            _ => Err(format!("{s:?}: expected auto, off or on")),
        }
    }
}

/// The DP found no trajectory into the terminal set (a typed error, so callers such as the
/// Python API can tell an infeasible scenario from bad input; the message is the CLI's).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct NoFeasibleTrajectory(pub String);

/// The DP trajectory from `soc0`, in the shortfall mode when `shortfall` asks for it
/// ([`Shortfall`]): the one rule `hess dp` and `hess compare`'s `dp` row share, so both have a
/// reference on a cycle whose power limits cannot be met. The trajectory may be infeasible
/// (`model_feasible` false); the caller says why.
pub fn solve_one(
    setup: &DpSetup,
    soc0: f64,
    shortfall: Shortfall,
    record_trace: bool,
) -> Result<DpTrajectory> {
    if shortfall == Shortfall::On {
        return Ok(solve_shortfall(setup, &[soc0], record_trace)?.1.remove(0));
    }
    let t = solve_shared(setup, &[soc0], KernelMode::Pruned, record_trace)?.remove(0);
    if !t.model_feasible && shortfall == Shortfall::Auto && setup.reference_window_steps == 0 {
        Ok(solve_shortfall(setup, &[soc0], record_trace)?.1.remove(0))
    } else {
        Ok(t)
    }
}

/// `hess dp`: [`run_dp_with`] with [`Shortfall::Auto`].
pub fn run_dp(
    preset: &Preset,
    cycle: &Cycle,
    sc: ScConfig,
    soc0: f64,
    era: Option<&str>,
    record_trace: bool,
) -> Result<(DpReport, RunResult)> {
    run_dp_with(preset, cycle, sc, soc0, era, Shortfall::Auto, record_trace)
}

/// `hess dp`: solve, re-simulate, compare with the battery-only vehicle. Where the ordinary DP
/// has no feasible trajectory, `shortfall` says whether to solve the shortfall mode instead
/// ([`Shortfall`]); an error if the solved model has none (the terminal set out of reach, or
/// the shortfall mode not asked for); a report with `dp_feasible = false` (and the summary
/// flagged) if SoC_bat leaves its window or power is left unserved.
pub fn run_dp_with(
    preset: &Preset,
    cycle: &Cycle,
    sc: ScConfig,
    soc0: f64,
    era: Option<&str>,
    shortfall: Shortfall,
    record_trace: bool,
) -> Result<(DpReport, RunResult)> {
    let setup = DpSetup::new(preset, cycle, sc, era)?;
    let t = solve_one(&setup, soc0, shortfall, record_trace)?;
    if !t.model_feasible {
        let why = if setup.reference_window_steps > 0 {
            format!(" (and the battery-only run that gives the DP its V_oc(k) finds the battery empty or full on {} steps: SoC_bat leaves its window [{}, {}])", setup.reference_window_steps, preset.battery_cell.soc_min, preset.battery_cell.soc_max)
        } else {
            String::new()
        };
        let even = if t.shortfall_mode {
            " (even leaving power unserved)"
        } else {
            ""
        };
        return Err(NoFeasibleTrajectory(format!("no feasible DP trajectory for {sc} on {} from SoC_sc {soc0}: the terminal set |SoC_sc,N − {}| ≤ {} cannot be reached without breaking a limit{even}{why}", cycle.name, preset.dp.soc_final, preset.dp.soc_final_tol)).into());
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
        kernel: if t.shortfall_mode {
            format!("{:?}/shortfall", KernelMode::Scalar)
        } else {
            format!("{:?}/{:?}", Isa::detect(), KernelMode::Pruned)
        },
        shortfall_mode: t.shortfall_mode,
        unserved_energy_kwh: t.unserved_energy_kwh,
        unserved_steps: t.unserved_steps(),
        unserved_penalty_cny: t.unserved_penalty_cny,
        resim_unserved_steps: t.resim_unserved_steps.clone(),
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

    /// The shortfall mode on a hand-made demand (MODEL.md §10): three steps ask more than the
    /// pack limit plus everything the converter can add, so the ordinary DP is infeasible; the
    /// shortfall mode serves all it can. With the SC's energy to spare, the least shortfall at
    /// each step is the analytic P_d − P_max − η·P_sc(u = +rating) at the state the DP reached,
    /// no control of the grid leaves less there, and nothing is left unserved elsewhere.
    #[test]
    fn shortfall_mode_meets_the_analytic_bound_on_a_hand_made_demand() {
        let p = Preset::load("sedan").unwrap();
        let c = Cycle::builtin("cltc_p").unwrap();
        let setup = DpSetup::new(&p, &c, "109s1p".parse().unwrap(), None).unwrap();
        let plant = &setup.scenario.plant;
        let voc = plant.battery.ocv_v(plant.battery.soc0);
        let p_max = plant.battery.max_power_w(voc);
        let over = 5..8;
        let mut p_d = vec![5e3; 40];
        for w in &mut p_d[over.clone()] {
            *w = p_max + 80e3;
        }
        let n = p_d.len();
        let mut prob =
            HessProblem::new(plant, &p.dp, p_d.clone(), vec![voc; n], KernelMode::Scalar).unwrap();
        let t = engine::backward(&prob);
        assert!(!engine::forward(&prob, &t, 0.75).feasible);
        prob.set_shortfall(p.dp.unserved_penalty_cny_per_kwh);
        let t = engine::backward(&prob);
        let f = engine::forward(&prob, &t, 0.75);
        assert!(f.feasible);
        let sc = plant.sc.as_ref().unwrap();
        let rating = plant.dcdc.rating_w;
        for (k, &p_d_k) in p_d.iter().enumerate() {
            let x = f.states[k];
            let u = prob.controls_w()[f.controls[k] as usize];
            let o = prob.model_step(k, x, u).unwrap();
            let least = prob
                .controls_w()
                .iter()
                .filter_map(|&v| prob.model_step(k, x, v).ok())
                .map(|o| o.shortfall_w)
                .fold(f64::INFINITY, f64::min);
            assert_eq!(o.shortfall_w, least, "step {k}");
            if over.contains(&k) {
                let p_sc = sc.terminal_power_w(sc.current_a(x, rating), rating);
                let bound = p_d_k - p_max - plant.dcdc.bus_power_w(p_sc);
                assert!(bound > 0.0);
                assert!(
                    (o.shortfall_w - bound).abs() <= 1e-9 * p_d_k,
                    "step {k}: {} vs {bound}",
                    o.shortfall_w
                );
            } else {
                assert_eq!(o.shortfall_w, 0.0, "step {k}");
            }
        }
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
