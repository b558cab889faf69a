//! Dynamic programming (MODEL.md §10): a generic engine ([`engine`]), the HESS problem on it
//! ([`hess`]) with its fast kernels ([`kernel`]), and the `hess dp` command.
//!
//! The figures reported for a DP solution always come from re-simulating its controls through
//! the scalar plant ([`Scenario::run`] with [`Replay`], SoC_bat integrated); the DP's own model
//! cost (V_oc fixed to the battery-only run) is reported beside them.

pub mod engine;
pub mod hess;
pub mod kernel;

use crate::config::Preset;
use crate::cycle::Cycle;
use crate::plant::supercap::ScConfig;
use crate::sim::scenario::Scenario;
use crate::sim::simulate::{RunResult, RunSummary};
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
}

impl DpSetup {
    pub fn new(preset: &Preset, cycle: &Cycle, sc: ScConfig, era: Option<&str>) -> Result<DpSetup> {
        let scenario = Scenario::new(preset, cycle, Some(sc), era)?;
        Ok(Self::from_scenario(scenario))
    }

    pub fn from_scenario(scenario: Scenario) -> DpSetup {
        DpSetup {
            voc_v: battery_only_voc(&scenario),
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
    let bo = scenario.run(&mut BatteryOnly, scenario.preset.dp.soc_final, true);
    bo.outcomes.iter().map(|o| o.voc_v).collect()
}

/// One DP trajectory from one initial SoC_sc.
#[derive(Debug, Clone)]
pub struct DpTrajectory {
    pub soc_sc0: f64,
    pub u_w: Vec<f64>,
    /// Σ J_k of the forward pass with V_oc(k) fixed (the DP's model) [CNY].
    pub model_cost_cny: f64,
    /// Cost-to-go promised by the backward pass at SoC_sc0 [CNY].
    pub value0_cny: f64,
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
    let tables = engine::backward(&p);
    let forwards = engine::forward_many(&p, &tables, soc0);
    let trajs = soc0
        .iter()
        .zip(forwards)
        .map(|(&x0, f)| {
            let u_w: Vec<f64> = f
                .controls
                .iter()
                .map(|&j| p.controls_w()[j as usize])
                .collect();
            let mut replay = Replay {
                label: "dp".into(),
                u_w: u_w.clone(),
            };
            let run = setup.scenario.run(&mut replay, x0, record_trace);
            DpTrajectory {
                soc_sc0: x0,
                u_w,
                model_cost_cny: f.cost,
                value0_cny: f.value0,
                feasible: f.feasible,
                run,
            }
        })
        .collect();
    Ok((tables, trajs))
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
    /// The backward pass's cost-to-go at SoC_sc0 [CNY].
    pub dp_value_cny: f64,
    /// Σ J_k of the forward pass with V_oc(k) from the battery-only run [CNY].
    pub dp_model_cost_cny: f64,
    /// (re-simulated − model) / model.
    pub resim_vs_model_rel: f64,
    pub dp_feasible: bool,
    pub kernel: String,
}

/// `hess dp`: solve, re-simulate, compare with the battery-only vehicle.
pub fn run_dp(
    preset: &Preset,
    cycle: &Cycle,
    sc: ScConfig,
    soc0: f64,
    era: Option<&str>,
    record_trace: bool,
) -> Result<(DpReport, RunResult)> {
    let setup = DpSetup::new(preset, cycle, sc, era)?;
    let (_, mut trajs) = solve(&setup, &[soc0], KernelMode::Pruned, record_trace)?;
    let t = trajs.remove(0);
    if !t.feasible {
        bail!("no feasible DP trajectory for {sc} on {} from SoC_sc {soc0}: the terminal set |SoC_sc,N − {}| ≤ {} cannot be reached without breaking a limit", cycle.name, preset.dp.soc_final, preset.dp.soc_final_tol);
    }
    let base = battery_only_reference(preset, cycle, era)?;
    let s = t.run.summary.clone();
    let report = DpReport {
        capacity_loss_reduction_pct: reduction_pct(s.capacity_loss_pct, base.capacity_loss_pct),
        cost_reduction_pct: reduction_pct(s.cost_per_100km, base.cost_per_100km),
        battery_only_capacity_loss_pct: base.capacity_loss_pct,
        battery_only_cost_per_100km: base.cost_per_100km,
        dp_value_cny: t.value0_cny,
        dp_model_cost_cny: t.model_cost_cny,
        resim_vs_model_rel: (s.cost_cny - t.model_cost_cny) / t.model_cost_cny,
        dp_feasible: t.feasible,
        kernel: format!("{:?}/{:?}", Isa::detect(), KernelMode::Pruned),
        summary: s,
    };
    Ok((report, t.run))
}
