//! A scenario = vehicle preset + cycle + optional SC pack + era: the one place that wires the
//! demand to the plant, used by the CLI, `reproduce`, the DP and SIL.

use crate::config::Preset;
use crate::cycle::Cycle;
use crate::plant::supercap::ScConfig;
use crate::plant::Plant;
use crate::sim::simulate::{self, RunOptions, RunResult};
use crate::sim::strategy::Strategy;
use crate::vehicle::demand::{self, Demand};
use anyhow::{anyhow, Result};

/// Everything a run needs, with the demand computed once for the vehicle + SC mass.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub preset: Preset,
    pub cycle: Cycle,
    pub plant: Plant,
    pub demand: Demand,
}

impl Scenario {
    /// `era` = None for the preset's default era.
    pub fn new(
        preset: &Preset,
        cycle: &Cycle,
        sc: Option<ScConfig>,
        era: Option<&str>,
    ) -> Result<Scenario> {
        let era = match era {
            None => preset.default_era().clone(),
            Some(name) => preset.era(name).cloned().ok_or_else(|| {
                let names: Vec<_> = preset.prices.era.iter().map(|e| e.name.as_str()).collect();
                anyhow!("unknown era `{name}` (preset has: {})", names.join(", "))
            })?,
        };
        let plant = Plant::new(preset, sc, &era);
        let demand = demand::compute(preset, cycle, plant.added_mass_kg())?;
        Ok(Scenario {
            preset: preset.clone(),
            cycle: cycle.clone(),
            plant,
            demand,
        })
    }

    /// Run a strategy; the summary carries the vehicle and cycle names.
    pub fn run(&self, strategy: &mut dyn Strategy, soc_sc0: f64, record_trace: bool) -> RunResult {
        let mut r = simulate::run(
            &self.plant,
            &self.demand,
            strategy,
            RunOptions {
                soc_sc0,
                record_trace,
            },
        );
        r.summary.vehicle = self.preset.name.clone();
        r.summary.cycle = self.cycle.name.clone();
        r
    }
}
