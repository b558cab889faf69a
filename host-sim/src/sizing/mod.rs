//! SC sizing arithmetic (MODEL.md §9): the series range, parallel limits and pack physicals.

pub mod store;
pub mod sweep;

use crate::config::Preset;
use crate::plant::battery::BatteryPack;
use crate::plant::cost::sc_initial_cost_cny;
use crate::plant::supercap::{ScConfig, ScPack};
use serde::Serialize;

/// The candidate set of one vehicle.
#[derive(Debug, Clone, Serialize)]
pub struct Candidates {
    pub vehicle: String,
    pub ns_min: u32,
    pub ns_max: u32,
    /// (Ns, Np,max) for every Ns of the range.
    pub np_max: Vec<(u32, u32)>,
    pub count: usize,
    pub candidates: Vec<String>,
}

/// MODEL.md §9 series bounds ceil(V_bat,max/(k_max·V_sc,cell,min)) ≤ Ns ≤ floor(V_bat,min/(k_min·V_sc,cell,max)),
/// evaluated with ±ε so bounds that are exact integers in exact arithmetic stay exact.
pub fn ns_range(p: &Preset) -> (u32, u32) {
    let b = BatteryPack::from_preset(p, p.default_era());
    let eps = p.sizing.bound_epsilon;
    let lo = (b.v_pack_max() / (p.dcdc.k_max * p.sc_cell.v_min) - eps).ceil();
    let hi = (b.v_pack_min() / (p.dcdc.k_min * p.sc_cell.v_max) + eps).floor();
    (lo.max(1.0) as u32, hi.max(0.0) as u32)
}

/// MODEL.md §9 parallel limits before rounding: (0.3·m_bat/(Ns·m_cell·k_m),
/// Vol_bat/(Ns·Vol_cell·k_vol)) — the mass and the volume limit on Np at `ns` (real-valued, so a
/// figure can draw them as curves).
pub fn np_limits(p: &Preset, ns: f64) -> (f64, f64) {
    let b = BatteryPack::from_preset(p, p.default_era());
    let c = &p.sc_cell;
    let by_mass = p.sizing.mass_ratio_max * b.mass_kg / (ns * c.mass_kg * c.k_m);
    let by_vol = p.sizing.volume_ratio_max * b.volume_m3 / (ns * c.volume_m3 * c.k_vol);
    (by_mass, by_vol)
}

/// MODEL.md §9 Np,max = min(floor(0.3·m_bat/(Ns·m_cell·k_m)), floor(Vol_bat/(Ns·Vol_cell·k_vol)))
/// ([`np_limits`] floored with +ε).
pub fn np_max(p: &Preset, ns: u32) -> u32 {
    let eps = p.sizing.bound_epsilon;
    let (by_mass, by_vol) = np_limits(p, ns as f64);
    (by_mass + eps).floor().min((by_vol + eps).floor()).max(0.0) as u32
}

/// Every feasible (Ns, Np), ordered by Ns then Np.
pub fn candidate_configs(p: &Preset) -> Vec<ScConfig> {
    let (lo, hi) = ns_range(p);
    (lo..=hi)
        .flat_map(|ns| (1..=np_max(p, ns)).map(move |np| ScConfig { ns, np }))
        .collect()
}

pub fn candidates(p: &Preset) -> Candidates {
    let (ns_min, ns_max) = ns_range(p);
    let list = candidate_configs(p);
    Candidates {
        vehicle: p.name.clone(),
        ns_min,
        ns_max,
        np_max: (ns_min..=ns_max).map(|ns| (ns, np_max(p, ns))).collect(),
        count: list.len(),
        candidates: list.iter().map(|c| c.to_string()).collect(),
    }
}

/// SC cost of a pack in one era.
#[derive(Debug, Clone, Serialize)]
pub struct EraCost {
    pub era: String,
    pub sc_cost_cny: f64,
    /// SC cost / battery asset value of that era [%].
    pub sc_cost_ratio_pct: f64,
}

/// The physicals of one pack on one vehicle (paper Table 4 columns and ratios).
#[derive(Debug, Clone, Serialize)]
pub struct PackPhysicals {
    pub vehicle: String,
    pub sc: String,
    pub cells: u32,
    pub v_max_v: f64,
    pub v_min_v: f64,
    pub capacitance_f: f64,
    pub r_ohm: f64,
    pub stored_energy_kwh: f64,
    pub mass_kg: f64,
    pub volume_m3: f64,
    pub battery_mass_kg: f64,
    pub battery_volume_m3: f64,
    pub mass_ratio_pct: f64,
    pub volume_ratio_pct: f64,
    pub within_ns_range: bool,
    pub within_np_max: bool,
    pub cost: Vec<EraCost>,
}

pub fn pack_physicals(p: &Preset, cfg: ScConfig) -> PackPhysicals {
    let sc = ScPack::new(&p.sc_cell, cfg);
    let b = BatteryPack::from_preset(p, p.default_era());
    let (lo, hi) = ns_range(p);
    let cost = p
        .prices
        .era
        .iter()
        .map(|e| {
            let be = BatteryPack::from_preset(p, e);
            let asset = be.q_ah * be.v_nom_pack * e.battery_cny_kwh / 1000.0;
            let c = sc_initial_cost_cny(sc.cost_basis_kwh, e.sc_cny_kwh);
            EraCost {
                era: e.name.clone(),
                sc_cost_cny: c,
                sc_cost_ratio_pct: 100.0 * c / asset,
            }
        })
        .collect();
    PackPhysicals {
        vehicle: p.name.clone(),
        sc: cfg.to_string(),
        cells: cfg.cells(),
        v_max_v: sc.v_max,
        v_min_v: sc.v_min,
        capacitance_f: sc.capacitance_f,
        r_ohm: sc.r_ohm,
        stored_energy_kwh: sc.stored_energy_kwh,
        mass_kg: sc.mass_kg,
        volume_m3: sc.volume_m3,
        battery_mass_kg: b.mass_kg,
        battery_volume_m3: b.volume_m3,
        mass_ratio_pct: 100.0 * sc.mass_kg / b.mass_kg,
        volume_ratio_pct: 100.0 * sc.volume_m3 / b.volume_m3,
        within_ns_range: (lo..=hi).contains(&cfg.ns),
        within_np_max: cfg.np <= np_max(p, cfg.ns),
        cost,
    }
}
