//! Software-in-the-loop: the `controller` crate (the code the MCU runs) as a [`Strategy`].
//!
//! Each step the observation is rounded to f32 exactly as the converter MCU would receive it
//! (P_d, SoC_bat, V_sc, distance, expected trip distance = the cycle's distance), then the
//! controller's own fault check, state mapping (MODEL.md §11), actor and limiter (MODEL.md §5)
//! produce the command. The plant still projects the command, so a limiter bug shows up as
//! `sc_limited_steps > 0` in the summary rather than as a broken SoC window.

use crate::plant::Plant;
use crate::sim::scenario::ScenarioSpec;
use crate::sim::simulate::RunResult;
use crate::sim::strategy::{Observation, Strategy, StrategyStats};
use anyhow::{anyhow, Context, Result};
use controller::weights::{self, Policy};
use controller::{Limiter, LimiterConfig, Measurement, Path as CtrlPath, QuantActor};
use serde::Serialize;
use std::path::Path;

/// Largest |P_d| the controller accepts as a plausible measurement (10 MW: above any preset's
/// peak demand; beyond it the measurement is treated as a sensor fault).
pub const P_D_PLAUSIBLE_MAX_W: f32 = 1.0e7;

/// Counters the controller reports over a run (beyond the simulator's summary).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct SilStats {
    pub steps: usize,
    /// Steps where the controller's fault path gave the safe command.
    pub fault_steps: usize,
    pub rating_limited_steps: usize,
    pub current_limited_steps: usize,
    pub soc_window_limited_steps: usize,
    pub slew_limited_steps: usize,
}

/// The controller crate behind the [`Strategy`] trait.
pub struct Sil {
    policy: Box<Policy>,
    quant: Box<QuantActor>,
    path: CtrlPath,
    limiter: Option<Limiter>,
    pub stats: SilStats,
    /// Every measurement handed to the controller (for PIL replays), if recording.
    pub recorded: Option<Vec<Measurement>>,
}

impl Sil {
    /// Wrap a decoded policy; the integer actor is quantised from it.
    pub fn new(policy: Box<Policy>, path: CtrlPath) -> Result<Sil> {
        let mut quant = Box::new(QuantActor::ZERO);
        quant
            .quantise_from(&policy.net)
            .map_err(|e| anyhow!("cannot quantise the policy: {e:?}"))?;
        Ok(Sil {
            policy,
            quant,
            path,
            limiter: None,
            stats: SilStats::default(),
            recorded: None,
        })
    }

    /// Load and validate a weights blob (errors name the file).
    pub fn from_file(file: &Path, path: CtrlPath) -> Result<Sil> {
        let bytes =
            std::fs::read(file).with_context(|| format!("{}: cannot read", file.display()))?;
        let mut policy = Box::new(Policy::ZERO);
        weights::decode_into(&bytes, &mut policy)
            .map_err(|e| anyhow!("{}: {e}", file.display()))?;
        Sil::new(policy, path)
    }

    /// The limiter configuration for `plant` (none without an SC pack).
    pub fn limiter_config(plant: &Plant) -> Option<LimiterConfig> {
        plant.sc.as_ref().map(|sc| LimiterConfig {
            rating_w: plant.dcdc.rating_w as f32,
            capacitance_f: sc.capacitance_f as f32,
            v_sc_max_v: sc.v_max as f32,
            i_sc_max_a: sc.i_max_a as f32,
            ts_s: plant.ts_s as f32,
            slew_w_per_s: None,
            p_d_abs_max_w: P_D_PLAUSIBLE_MAX_W,
        })
    }

    /// The measurement the MCU receives for `obs` (f32, as on the CAN bus / ADC).
    pub fn measurement(obs: &Observation) -> Measurement {
        Measurement {
            p_d_w: obs.p_d_w as f32,
            soc_bat: obs.soc_bat as f32,
            v_sc_v: obs.v_sc_v as f32,
            distance_m: obs.distance_m as f32,
            expected_trip_m: obs.trip_distance_m as f32,
        }
    }
}

impl Strategy for Sil {
    fn name(&self) -> String {
        match self.path {
            CtrlPath::F32 => "sil-f32".into(),
            CtrlPath::Int => "sil-int".into(),
        }
    }

    fn reset(&mut self, plant: &Plant) {
        self.limiter = Self::limiter_config(plant).and_then(|c| Limiter::new(c).ok());
        self.stats = SilStats::default();
        if let Some(r) = self.recorded.as_mut() {
            r.clear();
        }
    }

    fn command(&mut self, obs: &Observation, _plant: &Plant) -> f64 {
        let Some(limiter) = self.limiter.as_mut() else {
            return 0.0;
        };
        let m = Self::measurement(obs);
        if let Some(r) = self.recorded.as_mut() {
            r.push(m);
        }
        let c = controller::step(&self.policy, Some(&self.quant), limiter, &m, self.path);
        let s = &mut self.stats;
        s.steps += 1;
        s.fault_steps += usize::from(c.fault.is_some());
        s.rating_limited_steps += usize::from(c.active.rating);
        s.current_limited_steps += usize::from(c.active.sc_current);
        s.soc_window_limited_steps += usize::from(c.active.soc_window);
        s.slew_limited_steps += usize::from(c.active.slew);
        f64::from(c.u_w)
    }

    fn stats(&self) -> StrategyStats {
        StrategyStats {
            limiter: Some(self.stats),
            ..Default::default()
        }
    }
}

/// Inputs of one SIL run.
#[derive(Debug, Clone)]
pub struct SilRun<'a> {
    pub vehicle: &'a str,
    /// None: the vehicle's default cycle.
    pub cycle: Option<&'a str>,
    /// None: the paper's SC size for this vehicle (Table 4).
    pub sc: Option<&'a str>,
    pub weights: &'a Path,
    pub soc_sc0: f64,
    pub era: Option<&'a str>,
    pub path: CtrlPath,
    pub record_trace: bool,
}

/// The paper's SC size for a built-in vehicle (first scenario that uses it).
pub fn paper_sc_for(vehicle: &str) -> Option<&'static str> {
    crate::paper::SCENARIOS
        .iter()
        .find(|s| s.vehicle == vehicle)
        .map(|s| s.paper_sc)
}

/// Run the controller against the plant; the summary has the keys of `hess simulate`.
pub fn run(r: &SilRun<'_>) -> Result<(RunResult, SilStats)> {
    let sc = match r.sc {
        Some(s) => s,
        None => paper_sc_for(r.vehicle).ok_or_else(|| {
            anyhow!(
                "--vehicle {}: no default SC size, give --sc NsXpY",
                r.vehicle
            )
        })?,
    };
    let inputs = ScenarioSpec {
        vehicle: r.vehicle,
        cycle: r.cycle,
        sc: Some(sc),
        era: r.era,
        soc_sc0: Some(r.soc_sc0),
    }
    .load()?;
    let mut sil = Sil::from_file(r.weights, r.path)?;
    let scen = inputs.scenario()?;
    // The strategy cannot report errors from `reset`; refuse a bad converter/pack here instead.
    let cfg = Sil::limiter_config(&scen.plant).ok_or_else(|| anyhow!("SIL needs an SC pack"))?;
    Limiter::new(cfg).map_err(|e| anyhow!("{}: invalid controller limits: {e:?}", r.vehicle))?;
    let result = scen.run(&mut sil, r.soc_sc0, r.record_trace);
    Ok((result, sil.stats))
}
