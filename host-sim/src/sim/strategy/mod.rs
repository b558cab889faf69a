//! Energy-management strategies: each decides the SC command u from what it observes.
//!
//! A new strategy is one file implementing [`Strategy`]; the simulation loop is written once
//! ([`crate::sim::simulate::run`]). The strategies that need the DP (rules extracted from it, the
//! MPC, the DP replayed) and the one `--strategy` syntax live a layer up, in [`crate::ems`].

pub mod foreign;
pub mod sil;

use crate::plant::Plant;
use serde::Serialize;

/// What a strategy sees at the start of step k.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Observation {
    pub k: usize,
    pub time_s: f64,
    /// DC-side power demand of this step \[W\].
    pub p_d_w: f64,
    pub soc_bat: f64,
    pub soc_sc: f64,
    /// SC pack voltage SoC_sc·V_max \[V\] (0 without a pack).
    pub v_sc_v: f64,
    /// Distance covered before this step \[m\].
    pub distance_m: f64,
    /// The cycle's whole distance \[m\] (the "expected trip distance" of trip-progress estimates).
    pub trip_distance_m: f64,
}

/// An energy-management strategy.
pub trait Strategy {
    /// A short name for reports.
    fn name(&self) -> String;
    /// Called once before a run.
    fn reset(&mut self, _plant: &Plant) {}
    /// The SC command u = P_sc,total \[W\] (positive = discharge). The simulator projects it into
    /// the feasible range and reports when it had to.
    fn command(&mut self, obs: &Observation, plant: &Plant) -> f64;
    /// Counters of the last run beyond the simulator's summary (controller limits, MPC solves).
    fn stats(&self) -> StrategyStats {
        StrategyStats::default()
    }
}

/// What a strategy reports about its own run (none for the simple strategies).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct StrategyStats {
    /// The controller crate's counters (`policy=`).
    pub limiter: Option<sil::SilStats>,
    /// The MPC's solve counters and times (`mpc`).
    pub mpc: Option<MpcStats>,
}

/// Counters of one MPC run.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct MpcStats {
    pub horizon_s: f64,
    pub horizon_steps: usize,
    /// Steps solved.
    pub steps: usize,
    /// Steps where the terminal band was out of reach within the horizon and the window grew.
    pub extended_steps: usize,
    /// The longest window solved [steps].
    pub longest_window_steps: usize,
    /// Steps without any feasible command (0 was sent; the plant projects it).
    pub infeasible_steps: usize,
    /// Wall time of the solves [s] (total and the slowest step).
    pub solve_time_total_s: f64,
    pub solve_time_max_s: f64,
}

/// u = 0: the battery supplies everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct BatteryOnly;

impl Strategy for BatteryOnly {
    fn name(&self) -> String {
        "battery-only".into()
    }
    fn command(&mut self, _obs: &Observation, _plant: &Plant) -> f64 {
        0.0
    }
}

/// u = fraction·P_d: a fixed share of the demand from the SC (a simple baseline).
#[derive(Debug, Clone, Copy)]
pub struct ConstantSplit {
    pub fraction: f64,
}

impl Strategy for ConstantSplit {
    fn name(&self) -> String {
        format!("constant-split={}", self.fraction)
    }
    fn command(&mut self, obs: &Observation, _plant: &Plant) -> f64 {
        self.fraction * obs.p_d_w
    }
}

/// A fixed command sequence (for example the controls chosen by the DP), replayed step by step.
#[derive(Debug, Clone)]
pub struct Replay {
    pub label: String,
    pub u_w: Vec<f64>,
}

impl Strategy for Replay {
    fn name(&self) -> String {
        self.label.clone()
    }
    fn command(&mut self, obs: &Observation, _plant: &Plant) -> f64 {
        self.u_w.get(obs.k).copied().unwrap_or(0.0)
    }
}
