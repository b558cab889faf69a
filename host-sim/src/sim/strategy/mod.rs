//! Energy-management strategies: each decides the SC command u from what it observes.
//!
//! A new strategy is one file implementing [`Strategy`]; the simulation loop is written once
//! ([`crate::sim::simulate::run`]).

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

/// Parse a `--strategy` value: `battery-only` or `constant-split=FRACTION` (FRACTION in [0, 1]).
pub fn parse(spec: &str) -> Result<Box<dyn Strategy>, String> {
    if spec == "battery-only" {
        return Ok(Box::new(BatteryOnly));
    }
    if let Some(f) = spec.strip_prefix("constant-split=") {
        let fraction: f64 = f
            .parse()
            .map_err(|_| format!("--strategy {spec}: `{f}` is not a number"))?;
        if !(0.0..=1.0).contains(&fraction) {
            return Err(format!(
                "--strategy {spec}: the fraction must lie in [0, 1]"
            ));
        }
        return Ok(Box::new(ConstantSplit { fraction }));
    }
    Err(format!(
        "unknown strategy `{spec}` (expected battery-only or constant-split=FRACTION)"
    ))
}
