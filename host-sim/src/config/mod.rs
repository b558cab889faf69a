//! Presets (MODEL.md §2–§10, §12): every model default is a key of a TOML file, never a literal in code.
//!
//! A preset is the built-in `common.toml` with a vehicle file deep-merged over it, so a user file needs
//! only what differs (usually `[vehicle]`, `[motor]`, `[battery]`, `[dcdc]`) but may override any key.
//! Unknown keys are rejected with their path; every value is range-checked with its path.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// Built-in preset files, embedded so the binary runs from any directory.
const COMMON_TOML: &str = include_str!("../../presets/common.toml");
const BUILTIN_VEHICLES: [(&str, &str); 4] = [
    ("sedan", include_str!("../../presets/sedan.toml")),
    ("suv", include_str!("../../presets/suv.toml")),
    ("bus", include_str!("../../presets/bus.toml")),
    ("truck", include_str!("../../presets/truck.toml")),
];

#[derive(Debug, thiserror::Error)]
pub enum PresetError {
    #[error("unknown vehicle preset `{0}` (built-in: sedan, suv, bus, truck; or give a path to a .toml file)")]
    UnknownName(String),
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Syntax { file: String, message: String },
    #[error("{file}: key `{key}`: {message}")]
    Field {
        file: String,
        key: String,
        message: String,
    },
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Constants {
    pub g_ms2: f64,
    pub gas_constant: f64,
    pub ts_s: f64,
}

/// Inverter and motor loss-model constants (MODEL.md §2).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Powertrain {
    pub eta_dcac: f64,
    pub k_fw: f64,
    pub eta_h: f64,
    pub k0: f64,
    pub eta_min: f64,
    pub eta_max: f64,
    pub p_aux_w: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CurrentLaw {
    /// Exact Rint solution, smaller root (MODEL.md §4).
    Exact,
    /// I = P / V_oc, the paper's possible simplification (MODEL.md §15).
    POverVoc,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatteryCell {
    pub v_nom: f64,
    pub v_min: f64,
    pub v_max: f64,
    pub r_cell_ohm: f64,
    pub soc0: f64,
    pub k_vol: f64,
    pub current_law: CurrentLaw,
    pub ocv_soc: Vec<f64>,
    pub ocv_v: Vec<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScCell {
    pub v_max: f64,
    pub v_min: f64,
    pub capacitance_f: f64,
    pub r_ohm: f64,
    pub mass_kg: f64,
    pub volume_m3: f64,
    pub stored_energy_wh: f64,
    pub cost_basis_wh: f64,
    pub k_vol: f64,
    pub k_m: f64,
    pub i_max_a: f64,
    pub soc_min: f64,
    pub soc_max: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dcdc {
    pub efficiency: f64,
    pub k_max: f64,
    pub k_min: f64,
    pub rating_w: f64,
    pub module_kg: f64,
    pub module_m3: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgingMode {
    /// Increment with Q_loss frozen at Q_ref: Markov, identical in DP, EMS and reporting.
    Frozen,
    /// Integrate the exact state D = Q^(1/z) from `q_loss0`.
    Exact,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aging {
    pub coeff: f64,
    pub activation_j_mol: f64,
    pub c_rate_j_mol: f64,
    pub z: f64,
    pub q_ref: f64,
    pub q_ref_exponent: f64,
    pub temp_k: f64,
    pub eol_loss: f64,
    pub rate_multiplier: f64,
    pub mode: AgingMode,
    pub q_loss0: f64,
    pub d_coeff: f64,
    pub closed_form_b: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Era {
    pub name: String,
    pub battery_cny_kwh: f64,
    pub sc_cny_kwh: f64,
    pub battery_capacity_factor: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Prices {
    pub electricity_cny_kwh: f64,
    pub default_era: String,
    pub era: Vec<Era>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sizing {
    pub mass_ratio_max: f64,
    pub volume_ratio_max: f64,
    pub bound_epsilon: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DpConfig {
    pub soc_points: usize,
    pub control_points: usize,
    pub soc_final: f64,
    pub soc_final_tol: f64,
    pub soc0: Vec<f64>,
}

/// The online MPC (MODEL.md §11).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcConfig {
    /// Prediction horizon [s] (the paper's footnote 2: 10 s, perfect P_d preview).
    pub horizon_s: f64,
}

/// Rule extraction from DP results (MODEL.md §11): the resolution of the rule table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RulesConfig {
    /// Bands of P_d (edges at quantiles of the DP trajectories' demand, plus 0).
    pub p_d_bands: usize,
    /// Equal bands of SoC_sc over the SC window.
    pub soc_bands: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Feasibility {
    pub degradation_reduction_pct: [f64; 2],
    pub cost_reduction_pct: [f64; 2],
    pub sc_cost_ratio_pct: [f64; 2],
    pub mass_ratio_pct: [f64; 2],
    pub volume_ratio_pct: [f64; 2],
    pub commercial_threshold_pct: f64,
}

/// Vehicle body and driveline (MODEL.md §2–§3).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleBody {
    pub m_veh_kg: f64,
    pub m_load_kg: f64,
    pub cr: f64,
    pub cd: f64,
    pub rho_kg_m3: f64,
    pub af_m2: f64,
    pub r_w_m: f64,
    pub i0: f64,
    /// AMT ratios, gear 1 first; empty for a single-speed vehicle (i1 = 1).
    pub amt_ratios: Vec<f64>,
    pub v_max_kmh: f64,
    pub cargo_m3: [f64; 2],
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    pub t_max_nm: f64,
    pub n_max_rpm: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatteryPackCfg {
    pub ns: u32,
    pub np: u32,
    pub cell_ah: f64,
    pub cell_kg: f64,
    pub cell_m3: f64,
    pub k_m: f64,
}

/// One complete, validated preset: a vehicle with every model parameter it needs.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    pub name: String,
    pub description: String,
    pub default_cycle: String,
    pub constants: Constants,
    pub powertrain: Powertrain,
    pub battery_cell: BatteryCell,
    pub sc_cell: ScCell,
    pub dcdc: Dcdc,
    pub aging: Aging,
    pub prices: Prices,
    pub sizing: Sizing,
    pub dp: DpConfig,
    pub mpc: MpcConfig,
    pub rules: RulesConfig,
    pub feasibility: Feasibility,
    pub vehicle: VehicleBody,
    pub motor: Motor,
    pub battery: BatteryPackCfg,
}

/// Names of the built-in vehicle presets.
pub fn builtin_names() -> impl Iterator<Item = &'static str> {
    BUILTIN_VEHICLES.iter().map(|(n, _)| *n)
}

/// The TOML text of a built-in vehicle file (without the common defaults).
pub fn builtin_text(name: &str) -> Option<&'static str> {
    BUILTIN_VEHICLES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
}

/// The built-in common defaults every vehicle file is merged over.
pub fn common_text() -> &'static str {
    COMMON_TOML
}

impl Preset {
    /// A built-in name (`sedan`, `suv`, `bus`, `truck`) or a path to a TOML file.
    pub fn load(name_or_path: &str) -> Result<Preset, PresetError> {
        if let Some(text) = builtin_text(name_or_path) {
            return Preset::from_toml_str(&format!("built-in preset `{name_or_path}`"), text);
        }
        let looks_like_path = name_or_path.ends_with(".toml") || name_or_path.contains('/');
        if !looks_like_path && !Path::new(name_or_path).exists() {
            return Err(PresetError::UnknownName(name_or_path.to_string()));
        }
        let text = std::fs::read_to_string(name_or_path).map_err(|source| PresetError::Io {
            file: name_or_path.to_string(),
            source,
        })?;
        Preset::from_toml_str(name_or_path, &text)
    }

    /// Parse a vehicle file's text (named `label` in errors), merge it over the common defaults, validate.
    pub fn from_toml_str(label: &str, text: &str) -> Result<Preset, PresetError> {
        let syntax = |file: &str, e: toml::de::Error| PresetError::Syntax {
            file: file.to_string(),
            message: e.to_string().trim_end().to_string(),
        };
        let mut merged: toml::Table =
            toml::from_str(COMMON_TOML).map_err(|e| syntax("built-in common.toml", e))?;
        let user: toml::Table = toml::from_str(text).map_err(|e| syntax(label, e))?;
        merge_tables(&mut merged, user);
        let preset: Preset =
            serde_path_to_error::deserialize(toml::Value::Table(merged)).map_err(|e| {
                PresetError::Field {
                    file: label.to_string(),
                    key: e.path().to_string(),
                    message: e.inner().to_string().trim_end().to_string(),
                }
            })?;
        preset.validate(label)?;
        Ok(preset)
    }

    /// The era named `name` (e.g. "2026", "2030", "2030+").
    pub fn era(&self, name: &str) -> Option<&Era> {
        self.prices.era.iter().find(|e| e.name == name)
    }

    /// The default era of the price table.
    pub fn default_era(&self) -> &Era {
        // validate() guarantees the default era exists and the list is non-empty.
        self.era(&self.prices.default_era)
            .unwrap_or(&self.prices.era[0])
    }

    /// Serialise back to TOML (for `hess presets show`).
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"))
    }

    /// The preset as TOML without the online-strategy sections `[mpc]` and `[rules]`: what a DP
    /// result depends on (the sizing sweep's fingerprint), so a change of those keys does not
    /// invalidate stored sweep results.
    pub fn to_toml_string_for_dp(&self) -> String {
        #[derive(Serialize)]
        struct DpView<'a> {
            name: &'a String,
            description: &'a String,
            default_cycle: &'a String,
            constants: &'a Constants,
            powertrain: &'a Powertrain,
            battery_cell: &'a BatteryCell,
            sc_cell: &'a ScCell,
            dcdc: &'a Dcdc,
            aging: &'a Aging,
            prices: &'a Prices,
            sizing: &'a Sizing,
            dp: &'a DpConfig,
            feasibility: &'a Feasibility,
            vehicle: &'a VehicleBody,
            motor: &'a Motor,
            battery: &'a BatteryPackCfg,
        }
        let v = DpView {
            name: &self.name,
            description: &self.description,
            default_cycle: &self.default_cycle,
            constants: &self.constants,
            powertrain: &self.powertrain,
            battery_cell: &self.battery_cell,
            sc_cell: &self.sc_cell,
            dcdc: &self.dcdc,
            aging: &self.aging,
            prices: &self.prices,
            sizing: &self.sizing,
            dp: &self.dp,
            feasibility: &self.feasibility,
            vehicle: &self.vehicle,
            motor: &self.motor,
            battery: &self.battery,
        };
        toml::to_string_pretty(&v).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"))
    }

    fn validate(&self, file: &str) -> Result<(), PresetError> {
        let mut v = Validator { file, err: None };
        let c = &self.constants;
        v.range("constants.g_ms2", c.g_ms2, 0.1, 100.0);
        v.range("constants.gas_constant", c.gas_constant, 1.0, 20.0);
        v.range("constants.ts_s", c.ts_s, 1.0, 1.0);
        let p = &self.powertrain;
        v.range("powertrain.eta_dcac", p.eta_dcac, 0.01, 1.0);
        v.range("powertrain.k_fw", p.k_fw, 1.0, 20.0);
        v.range("powertrain.eta_h", p.eta_h, 0.01, 0.9999);
        v.range("powertrain.k0", p.k0, 0.0, 10.0);
        v.range("powertrain.eta_min", p.eta_min, 0.01, 1.0);
        v.range("powertrain.eta_max", p.eta_max, p.eta_min, 1.0);
        v.range("powertrain.p_aux_w", p.p_aux_w, 0.0, 1e6);
        let b = &self.battery_cell;
        v.range("battery_cell.v_nom", b.v_nom, 0.1, 10.0);
        v.range("battery_cell.v_min", b.v_min, 0.1, b.v_nom);
        v.range("battery_cell.v_max", b.v_max, b.v_nom, 10.0);
        v.range("battery_cell.r_cell_ohm", b.r_cell_ohm, 1e-6, 1.0);
        v.range("battery_cell.soc0", b.soc0, 0.0, 1.0);
        v.range("battery_cell.k_vol", b.k_vol, 0.01, 1.0);
        v.table(
            "battery_cell.ocv_soc",
            "battery_cell.ocv_v",
            &b.ocv_soc,
            &b.ocv_v,
        );
        let s = &self.sc_cell;
        v.range("sc_cell.v_max", s.v_max, 0.1, 10.0);
        v.range("sc_cell.v_min", s.v_min, 0.0, s.v_max);
        v.range("sc_cell.capacitance_f", s.capacitance_f, 1e-3, 1e6);
        v.range("sc_cell.r_ohm", s.r_ohm, 0.0, 1.0);
        v.range("sc_cell.mass_kg", s.mass_kg, 1e-4, 100.0);
        v.range("sc_cell.volume_m3", s.volume_m3, 1e-8, 1.0);
        v.range("sc_cell.stored_energy_wh", s.stored_energy_wh, 0.0, 1e4);
        v.range("sc_cell.cost_basis_wh", s.cost_basis_wh, 0.0, 1e4);
        v.range("sc_cell.k_vol", s.k_vol, 1.0, 10.0);
        v.range("sc_cell.k_m", s.k_m, 1.0, 10.0);
        v.range("sc_cell.i_max_a", s.i_max_a, 1.0, 1e5);
        v.range("sc_cell.soc_min", s.soc_min, 0.01, 1.0);
        v.range("sc_cell.soc_max", s.soc_max, s.soc_min, 1.0);
        let d = &self.dcdc;
        v.range("dcdc.efficiency", d.efficiency, 0.01, 1.0);
        v.range("dcdc.k_max", d.k_max, 1.0, 100.0);
        v.range("dcdc.k_min", d.k_min, 0.01, d.k_max);
        v.range("dcdc.rating_w", d.rating_w, 1.0, 1e7);
        v.range("dcdc.module_kg", d.module_kg, 0.0, 1e4);
        v.range("dcdc.module_m3", d.module_m3, 0.0, 100.0);
        let a = &self.aging;
        v.range("aging.coeff", a.coeff, 0.0, 1.0);
        v.range("aging.activation_j_mol", a.activation_j_mol, 0.0, 1e6);
        v.range("aging.c_rate_j_mol", a.c_rate_j_mol, 0.0, 1e6);
        v.range("aging.z", a.z, 0.01, 1.0);
        v.range("aging.q_ref", a.q_ref, 1e-9, 1.0);
        v.range("aging.q_ref_exponent", a.q_ref_exponent, -10.0, 10.0);
        v.range("aging.temp_k", a.temp_k, 150.0, 500.0);
        v.range("aging.eol_loss", a.eol_loss, 1e-6, 1.0);
        v.range("aging.rate_multiplier", a.rate_multiplier, 0.0, 1e3);
        v.range("aging.q_loss0", a.q_loss0, 0.0, 1.0);
        v.range("aging.d_coeff", a.d_coeff, 0.0, 1.0);
        v.range("aging.closed_form_b", a.closed_form_b, 0.0, 1.0);
        v.range(
            "prices.electricity_cny_kwh",
            self.prices.electricity_cny_kwh,
            0.0,
            1e3,
        );
        if self.prices.era.is_empty() {
            v.fail("prices.era", "at least one era is required".into());
        }
        for (i, e) in self.prices.era.iter().enumerate() {
            v.range(
                &format!("prices.era[{i}].battery_cny_kwh"),
                e.battery_cny_kwh,
                0.0,
                1e6,
            );
            v.range(
                &format!("prices.era[{i}].sc_cny_kwh"),
                e.sc_cny_kwh,
                0.0,
                1e7,
            );
            v.range(
                &format!("prices.era[{i}].battery_capacity_factor"),
                e.battery_capacity_factor,
                0.01,
                100.0,
            );
        }
        if self.era(&self.prices.default_era).is_none() {
            v.fail(
                "prices.default_era",
                format!("era `{}` is not in prices.era", self.prices.default_era),
            );
        }
        v.range(
            "sizing.mass_ratio_max",
            self.sizing.mass_ratio_max,
            0.0,
            10.0,
        );
        v.range(
            "sizing.volume_ratio_max",
            self.sizing.volume_ratio_max,
            0.0,
            10.0,
        );
        v.range("sizing.bound_epsilon", self.sizing.bound_epsilon, 0.0, 1e-3);
        let dp = &self.dp;
        v.range("dp.soc_points", dp.soc_points as f64, 2.0, 100_000.0);
        v.range(
            "dp.control_points",
            dp.control_points as f64,
            2.0,
            100_000.0,
        );
        v.range("dp.soc_final", dp.soc_final, s.soc_min, s.soc_max);
        v.range("dp.soc_final_tol", dp.soc_final_tol, 0.0, 1.0);
        for (i, x) in dp.soc0.iter().enumerate() {
            v.range(&format!("dp.soc0[{i}]"), *x, s.soc_min, s.soc_max);
        }
        v.range("mpc.horizon_s", self.mpc.horizon_s, c.ts_s, 1e6);
        v.range("rules.p_d_bands", self.rules.p_d_bands as f64, 1.0, 1000.0);
        v.range("rules.soc_bands", self.rules.soc_bands as f64, 1.0, 1000.0);
        let f = &self.feasibility;
        for (key, pair) in [
            (
                "feasibility.degradation_reduction_pct",
                f.degradation_reduction_pct,
            ),
            ("feasibility.cost_reduction_pct", f.cost_reduction_pct),
            ("feasibility.sc_cost_ratio_pct", f.sc_cost_ratio_pct),
            ("feasibility.mass_ratio_pct", f.mass_ratio_pct),
            ("feasibility.volume_ratio_pct", f.volume_ratio_pct),
        ] {
            v.finite(key, pair[0]);
            v.finite(key, pair[1]);
            if pair[0] == pair[1] {
                v.fail(key, "the 0-point and 100-point values must differ".into());
            }
        }
        let vb = &self.vehicle;
        v.range("vehicle.m_veh_kg", vb.m_veh_kg, 1.0, 1e6);
        v.range("vehicle.m_load_kg", vb.m_load_kg, 0.0, 1e6);
        v.range("vehicle.cr", vb.cr, 0.0, 1.0);
        v.range("vehicle.cd", vb.cd, 0.0, 5.0);
        v.range("vehicle.rho_kg_m3", vb.rho_kg_m3, 0.0, 10.0);
        v.range("vehicle.af_m2", vb.af_m2, 0.0, 100.0);
        v.range("vehicle.r_w_m", vb.r_w_m, 0.01, 10.0);
        v.range("vehicle.i0", vb.i0, 0.01, 1000.0);
        for (i, r) in vb.amt_ratios.iter().enumerate() {
            v.range(&format!("vehicle.amt_ratios[{i}]"), *r, 0.01, 100.0);
        }
        v.range("vehicle.v_max_kmh", vb.v_max_kmh, 1.0, 1000.0);
        v.range("vehicle.cargo_m3[0]", vb.cargo_m3[0], 0.0, 1e4);
        v.range("vehicle.cargo_m3[1]", vb.cargo_m3[1], vb.cargo_m3[0], 1e4);
        v.range("motor.t_max_nm", self.motor.t_max_nm, 1.0, 1e6);
        v.range("motor.n_max_rpm", self.motor.n_max_rpm, 1.0, 1e6);
        let bp = &self.battery;
        v.range("battery.ns", bp.ns as f64, 1.0, 10_000.0);
        v.range("battery.np", bp.np as f64, 1.0, 10_000.0);
        v.range("battery.cell_ah", bp.cell_ah, 1e-3, 1e5);
        v.range("battery.cell_kg", bp.cell_kg, 1e-4, 1e4);
        v.range("battery.cell_m3", bp.cell_m3, 1e-9, 100.0);
        v.range("battery.k_m", bp.k_m, 1.0, 10.0);
        match v.err {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// Collects the first validation failure with its key path.
struct Validator<'a> {
    file: &'a str,
    err: Option<PresetError>,
}

impl Validator<'_> {
    fn fail(&mut self, key: &str, message: String) {
        if self.err.is_none() {
            self.err = Some(PresetError::Field {
                file: self.file.to_string(),
                key: key.to_string(),
                message,
            });
        }
    }
    fn finite(&mut self, key: &str, x: f64) {
        if !x.is_finite() {
            self.fail(key, format!("value {x} is not finite"));
        }
    }
    fn range(&mut self, key: &str, x: f64, lo: f64, hi: f64) {
        if !(x.is_finite() && x >= lo && x <= hi) {
            self.fail(key, format!("value {x} is out of range [{lo}, {hi}]"));
        }
    }
    /// A piecewise-linear table: equal lengths ≥ 2, strictly rising x, finite y.
    fn table(&mut self, kx: &str, ky: &str, xs: &[f64], ys: &[f64]) {
        if xs.len() < 2 || xs.len() != ys.len() {
            self.fail(
                kx,
                format!(
                    "needs ≥ 2 points and as many as `{ky}` ({} vs {})",
                    xs.len(),
                    ys.len()
                ),
            );
            return;
        }
        for (i, w) in xs.windows(2).enumerate() {
            if !(w[0].is_finite() && w[1].is_finite() && w[1] > w[0]) {
                self.fail(&format!("{kx}[{}]", i + 1), "must rise strictly".into());
            }
        }
        for (i, y) in ys.iter().enumerate() {
            self.finite(&format!("{ky}[{i}]"), *y);
        }
    }
}

/// Deep-merge `over` into `base`: tables merge key by key, everything else is replaced.
fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_builtins_load() {
        for n in builtin_names() {
            let p = Preset::load(n).unwrap();
            assert_eq!(p.name, n);
        }
    }

    #[test]
    fn unknown_key_is_named() {
        let text = builtin_text("sedan")
            .unwrap()
            .replace("[motor]", "[motor]\nfoo = 1");
        let e = Preset::from_toml_str("my.toml", &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("my.toml") && e.contains("foo"), "{e}");
    }

    #[test]
    fn out_of_range_is_named() {
        let text = builtin_text("sedan")
            .unwrap()
            .replace("cd = 0.26", "cd = -1.0");
        let e = Preset::from_toml_str("bad.toml", &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.toml") && e.contains("vehicle.cd"), "{e}");
    }

    #[test]
    fn override_of_common_key() {
        let text = format!(
            "{}\n[battery_cell]\nr_cell_ohm = 0.004\n",
            builtin_text("sedan").unwrap()
        );
        let p = Preset::from_toml_str("x.toml", &text).unwrap();
        assert_eq!(p.battery_cell.r_cell_ohm, 0.004);
        assert_eq!(p.battery_cell.v_nom, 3.2);
    }

    #[test]
    fn dp_view_is_the_preset_without_the_online_sections() {
        for n in builtin_names() {
            let p = Preset::load(n).unwrap();
            let mut full: toml::Table = toml::from_str(&p.to_toml_string()).unwrap();
            for online in ["mpc", "rules"] {
                full.remove(online);
            }
            let dp: toml::Table = toml::from_str(&p.to_toml_string_for_dp()).unwrap();
            assert_eq!(
                dp, full,
                "{n}: a preset section is missing from the DP view"
            );
        }
    }

    #[test]
    fn unknown_name() {
        let e = Preset::load("lorry").unwrap_err().to_string();
        assert!(e.contains("lorry") && e.contains("sedan"), "{e}");
    }
}
