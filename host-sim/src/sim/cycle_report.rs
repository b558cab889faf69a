//! `hess cycle stats`: a cycle's statistics and its load spectral centroid (MODEL.md §13).

use crate::config::Preset;
use crate::cycle::spectrum::spectral_centroid_mhz;
use crate::cycle::{Cycle, CycleStats};
use crate::vehicle::demand;
use anyhow::Result;
use serde::Serialize;

/// `hess cycle stats`: the cycle's statistics plus the load spectral centroid f_c (MODEL.md §13)
/// of the battery-only P_d of `vehicle`.
#[derive(Debug, Clone, Serialize)]
pub struct CycleReport {
    pub cycle: String,
    #[serde(flatten)]
    pub stats: CycleStats,
    pub f_c_vehicle: String,
    pub f_c_mhz: f64,
}

/// The vehicle a built-in cycle is meant for (used for f_c when none is given).
pub fn default_vehicle_for(cycle: &str) -> &'static str {
    match cycle {
        "china_city_bus" | "manhattan" | "ny_bus" => "bus",
        c if c.starts_with("chtc") || c.starts_with("mine") => "truck",
        _ => "sedan",
    }
}

pub fn cycle_report(cycle: &Cycle, preset: &Preset) -> Result<CycleReport> {
    let d = demand::compute(preset, cycle, 0.0)?;
    Ok(CycleReport {
        cycle: cycle.name.clone(),
        stats: cycle.stats(),
        f_c_vehicle: preset.name.clone(),
        f_c_mhz: spectral_centroid_mhz(&d.p_d_w())?,
    })
}
