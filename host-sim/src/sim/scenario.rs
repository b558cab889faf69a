//! A scenario = vehicle preset + cycle + optional SC pack + era: the one place that wires the
//! demand to the plant, used by the CLI, `reproduce`, the DP and SIL.
//!
//! [`ScenarioSpec`] is the one entry point from names and paths (what a user types): it loads the
//! vehicle and the cycle, parses the SC size, resolves the era and checks the initial SC state of
//! charge, returning a validated [`ScenarioInputs`] or an error naming the bad input.

use crate::config::Era;
use crate::config::Preset;
use crate::cycle::Cycle;
use crate::plant::supercap::ScConfig;
use crate::plant::Plant;
use crate::sim::simulate::{self, RunOptions, RunResult};
use crate::sim::strategy::Strategy;
use crate::vehicle::demand::{self, Demand};
use anyhow::{anyhow, bail, Context, Result};

/// Everything a run needs, with the demand computed once for the vehicle + SC mass.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub preset: Preset,
    pub cycle: Cycle,
    pub plant: Plant,
    pub demand: Demand,
}

/// A scenario as the user names it: vehicle (built-in name or TOML file), cycle (built-in name or
/// CSV file; None = the vehicle's default cycle), SC pack (`NsXpY`; None = battery-only), era
/// (None = the preset's default) and the initial SC state of charge (None = not checked here).
#[derive(Debug, Clone, Copy, Default)]
pub struct ScenarioSpec<'a> {
    pub vehicle: &'a str,
    pub cycle: Option<&'a str>,
    pub sc: Option<&'a str>,
    pub era: Option<&'a str>,
    pub soc_sc0: Option<f64>,
}

/// Loaded and validated scenario inputs (see [`ScenarioSpec::load`]).
#[derive(Debug, Clone)]
pub struct ScenarioInputs {
    pub preset: Preset,
    pub cycle: Cycle,
    pub sc: Option<ScConfig>,
    pub era: Era,
}

impl ScenarioSpec<'_> {
    /// Load the vehicle and cycle, parse the SC size, resolve the era and check `soc_sc0`
    /// against the preset's SC window (MODEL.md §5); every error names the input.
    pub fn load(&self) -> Result<ScenarioInputs> {
        let preset = Preset::load(self.vehicle)?;
        let cycle = Cycle::load(self.cycle.unwrap_or(&preset.default_cycle))?;
        ScenarioInputs::new(preset, cycle, self.sc, self.era, self.soc_sc0)
    }
}

impl ScenarioInputs {
    /// The checks of [`ScenarioSpec::load`] on a preset and cycle already loaded (the Python
    /// API's `Vehicle` and `Cycle` objects): SC size parsed, era resolved, `soc_sc0` checked.
    pub fn new(
        preset: Preset,
        cycle: Cycle,
        sc: Option<&str>,
        era: Option<&str>,
        soc_sc0: Option<f64>,
    ) -> Result<ScenarioInputs> {
        let sc = sc
            .map(|s| s.parse::<ScConfig>().with_context(|| format!("--sc {s}")))
            .transpose()?;
        let era = resolve_era(&preset, era)?;
        let inputs = ScenarioInputs {
            preset,
            cycle,
            sc,
            era,
        };
        if let Some(soc) = soc_sc0 {
            inputs.check_soc_sc0(soc)?;
        }
        Ok(inputs)
    }
}

/// The era named `name` of the preset (None: its default era), or an error listing the names.
pub fn resolve_era(preset: &Preset, name: Option<&str>) -> Result<Era> {
    match name {
        None => Ok(preset.default_era().clone()),
        Some(name) => preset.era(name).cloned().ok_or_else(|| {
            let names: Vec<_> = preset.prices.era.iter().map(|e| e.name.as_str()).collect();
            anyhow!("unknown era `{name}` (preset has: {})", names.join(", "))
        }),
    }
}

impl ScenarioInputs {
    /// An initial SC state of charge must lie in the preset's SC window (MODEL.md §5) and needs
    /// an SC pack to mean anything.
    pub fn check_soc_sc0(&self, soc: f64) -> Result<()> {
        let Some(cfg) = self.sc else {
            return Ok(());
        };
        let (lo, hi) = (self.preset.sc_cell.soc_min, self.preset.sc_cell.soc_max);
        if !(lo..=hi).contains(&soc) {
            bail!("initial SoC_sc {soc} is outside the SC window [{lo}, {hi}] of {cfg}");
        }
        Ok(())
    }

    /// The SC size, or an error saying that `what` needs one.
    pub fn require_sc(&self, what: &str) -> Result<ScConfig> {
        self.sc
            .ok_or_else(|| anyhow!("{what} needs an SC pack (--sc NsXpY)"))
    }

    /// Wire the demand to the plant.
    pub fn scenario(&self) -> Result<Scenario> {
        Scenario::with_era(&self.preset, &self.cycle, self.sc, &self.era)
    }
}

impl Scenario {
    /// `era` = None for the preset's default era.
    pub fn new(
        preset: &Preset,
        cycle: &Cycle,
        sc: Option<ScConfig>,
        era: Option<&str>,
    ) -> Result<Scenario> {
        Scenario::with_era(preset, cycle, sc, &resolve_era(preset, era)?)
    }

    /// A scenario at a resolved era.
    pub fn with_era(
        preset: &Preset,
        cycle: &Cycle,
        sc: Option<ScConfig>,
        era: &Era,
    ) -> Result<Scenario> {
        let plant = Plant::new(preset, sc, era);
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
        self.run_observed(strategy, soc_sc0, record_trace, |_| {})
    }

    /// [`Scenario::run`], handing every step's outcome to `observe` ([`simulate::run_observed`]).
    pub fn run_observed(
        &self,
        strategy: &mut dyn Strategy,
        soc_sc0: f64,
        record_trace: bool,
        observe: impl FnMut(&crate::plant::StepOutcome),
    ) -> RunResult {
        let mut r = simulate::run_observed(
            &self.plant,
            &self.demand,
            strategy,
            RunOptions {
                soc_sc0,
                record_trace,
            },
            observe,
        );
        r.summary.vehicle = self.preset.name.clone();
        r.summary.cycle = self.cycle.name.clone();
        r
    }
}
