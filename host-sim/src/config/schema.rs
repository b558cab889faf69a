//! The preset schema: every key a preset file may hold, with its unit, its MODEL.md section and its
//! allowed range, and the reason for that range.
//!
//! How the ranges are chosen: a range is the domain where the model's equations hold and give
//! finite results (a divisor stays positive, an efficiency stays in (0, 1], a share in [0, 1]),
//! narrowed where needed so that the usual slips are refused: a value in the wrong unit
//! (mV for V, g for kg, L for m³, kW for W, °C for K, % for a fraction) lands outside it. Ranges
//! that depend on another key name it (`(battery_cell.v_nom)`). Checks across tables (the OCV
//! table's shape, the SoC windows of `dp`, duplicates) are in `validate.rs`.
//!
//! Keys the model does not read yet are listed in [`RESERVED_KEYS`]; a test fails if any other
//! key is read by nothing.

use super::check::{Entry, Unranged};
use serde::{Deserialize, Serialize};

/// Keys parsed and validated but read by no code yet, each with who will read it. Every other key
/// is read by the model (checked by a test that scans the sources). Empty today: the feasibility
/// analysis (MODEL.md §12) reads the last ones that were reserved.
pub const RESERVED_KEYS: &[(&str, &str)] = &[];

section! {
    /// Physical constants (MODEL.md preamble).
    pub struct Constants |constants| {
        /// Gravitational acceleration g (MODEL.md preamble, §2 road load).
        pub g_ms2: f64 ["m/s²"] 9.7 <= _ <= 10.0,
            "Earth's surface gravity is 9.78–9.83 m/s², the model uses 9.8 and 10 is the usual rounding",
        /// Molar gas constant R of the Arrhenius ageing term (MODEL.md preamble, §7).
        pub gas_constant: f64 ["J/(mol·K)"] 8.31 <= _ <= 8.32,
            "R is 8.314 462 618 J/(mol·K) exactly (SI 2019); the key exists so that the paper's rounding is visible",
        /// Time step Ts (MODEL.md §1).
        pub ts_s: f64 ["s"] 1.0 <= _ <= 1.0,
            "cycles are 1 Hz tables and the cycle loader requires 1 s steps (MODEL.md §1)",
    }
}

section! {
    /// Inverter and motor loss-model constants (MODEL.md §2).
    pub struct Powertrain |powertrain| {
        /// Inverter efficiency η_dcac (MODEL.md §2: P_d = P_m·η_dcac^tag).
        pub eta_dcac: f64 ["1"] 0.0 < _ <= 1.0,
            "an efficiency; the traction demand divides by it",
        /// Field-weakening ratio k_fw: n_base = n_max / k_fw (MODEL.md §2 torque envelope).
        pub k_fw: f64 ["1"] 1.0 <= _ <= 10.0,
            "n_base ≤ n_max, so ≥ 1 (1: no field weakening); traction motors reach 2–5",
        /// Motor peak efficiency η_h at (ω_max/2, T_max/2) (MODEL.md §2 loss model).
        pub eta_h: f64 ["1"] 0.0 < _ < 1.0,
            "the loss constants C0–C3 divide by η_h and scale with 1 − η_h, so a lossless 1 is excluded",
        /// Constant-loss share k0 of the McDonald loss model (MODEL.md §2: C0 = k0·ω_h·T_h/6·(1−η_h)/η_h).
        pub k0: f64 ["1"] 0.0 <= _ <= 1.0,
            "k0 ≤ 1 keeps C1 ≥ 0, so the loss is positive at every speed; 0 means no standby loss",
        /// Lower clamp of the motor efficiency (MODEL.md §2).
        pub eta_min: f64 ["1"] 0.0 < _ <= (powertrain.eta_max),
            "an efficiency; traction divides the shaft power by it",
        /// Upper clamp of the motor efficiency (MODEL.md §2).
        pub eta_max: f64 ["1"] (powertrain.eta_min) <= _ <= 1.0,
            "an efficiency, at least the lower clamp",
        /// Auxiliary load added to P_d (MODEL.md §2).
        pub p_aux_w: f64 ["W"] 0.0 <= _ <= 1e5,
            "a load, so ≥ 0; a city bus' air conditioning draws 20–40 kW, 100 kW is beyond any vehicle's auxiliaries",
    }
}

/// How the battery current follows from its power (MODEL.md §4, §15).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CurrentLaw {
    /// Exact Rint solution, smaller root (MODEL.md §4).
    Exact,
    /// I = P / V_oc, the paper's possible simplification (MODEL.md §15).
    POverVoc,
}

section! {
    /// One battery cell (LiFePO4 by default) and its OCV curve (MODEL.md §4).
    pub struct BatteryCell |battery_cell| {
        /// Nominal cell voltage: V_nom = v_nom·Ns, the voltage of the asset value (MODEL.md §4, §8).
        pub v_nom: f64 ["V"] 1.0 <= _ <= 5.0,
            "cell chemistries in use are 1.2 V (NiMH) to 3.8 V (NMC); a value in mV (3200) is refused",
        /// Lower end of the cell voltage window (MODEL.md §4, §9: V_bat,pack,min = v_min·Ns).
        pub v_min: f64 ["V"] 0.5 <= _ < (battery_cell.v_nom),
            "below the nominal voltage; 0.5 V is below every chemistry's discharge cut-off",
        /// Upper end of the cell voltage window (MODEL.md §4, §9: V_bat,pack,max = v_max·Ns).
        pub v_max: f64 ["V"] (battery_cell.v_nom) < _ <= 5.0,
            "above the nominal voltage; no Li-ion cell charges above 4.5 V",
        /// Cell resistance of the Rint model, R_bat = r_cell·Ns/Np (MODEL.md §4, open point of §10).
        pub r_cell_ohm: f64 ["Ω"] 1e-6 <= _ <= 1.0,
            "≥ 1 µΩ: below, the exact law's V − √(V² − 4RP) cancels to a few digits; large-format cells have milliohms, so 8.2 (mΩ typed as Ω) is refused",
        /// Initial battery state of charge SoC_bat (MODEL.md §4).
        pub soc0: f64 ["1"] (battery_cell.soc_min) < _ < (battery_cell.soc_max),
            "strictly inside the SoC window (MODEL.md §4): at its lower edge the first traction step finds the battery empty, at its upper edge the first regeneration finds it full",
        /// Lower end of the battery SoC window (MODEL.md §4): the plant step never takes SoC_bat
        /// below it; an empty battery delivers nothing more, the shortfall is recorded and the
        /// run flagged (MODEL.md §6).
        pub soc_min: f64 ["1"] 0.0 <= _ < (battery_cell.soc_max),
            "a state of charge; a reserve above 0 models a pack kept from deep discharge",
        /// Upper end of the battery SoC window (MODEL.md §4): a full battery absorbs nothing
        /// more; refused regeneration goes to the friction brakes and the run is flagged.
        pub soc_max: f64 ["1"] (battery_cell.soc_min) < _ <= 1.0,
            "a state of charge; below 1 models a pack kept from full charge",
        /// Volume packaging coefficient: Vol_bat = Ns·Np·Vol_cell / k_vol (MODEL.md §4).
        pub k_vol: f64 ["1"] 0.0 < _ <= 1.0,
            "the share of the pack volume the cells fill",
        /// Battery current law (MODEL.md §4, §15).
        pub current_law: CurrentLaw,
        /// SoC points of the per-cell OCV table (MODEL.md §4), strictly rising from 0 to 1.
        pub ocv_soc: Vec<f64> ["1"] 0.0 <= _ <= 1.0,
            "states of charge; the table must span the window [0, 1] because it is held flat beyond its ends",
        /// Open-circuit cell voltage at each `ocv_soc` point (MODEL.md §4), non-decreasing.
        pub ocv_v: Vec<f64> ["V"] (battery_cell.v_min) <= _ <= (battery_cell.v_max),
            "a cell at rest lies inside its voltage window: the curve runs from the discharge cut-off to at most the charge limit",
    }
}

section! {
    /// One supercapacitor cell (Maxwell BCAP3000 by default) and the SC SoC window (MODEL.md §5).
    pub struct ScCell |sc_cell| {
        /// Rated cell voltage: V_sc,max = v_max·Ns, SoC_sc = V/V_sc,max (MODEL.md §5).
        pub v_max: f64 ["V"] 0.5 <= _ <= 5.0,
            "aqueous cells are rated about 1 V, organic ones 2.3–3.0 V; a value in mV is refused",
        /// Minimum cell voltage, the §9 lower series bound ceil(V_bat,max/(k_DCDC,max·v_min)) (MODEL.md §5, §9).
        pub v_min: f64 ["V"] 0.0 < _ < (sc_cell.v_max),
            "the series bound divides by it; below the rated voltage",
        /// Cell capacitance C (MODEL.md §5: C_sc = C·Np/Ns).
        pub capacitance_f: f64 ["F"] 0.0 < _ <= 1e5,
            "the SoC update divides by C; the largest cells are about 12 000 F, a value in mF is refused",
        /// Cell equivalent series resistance (MODEL.md §5: R_sc = r·Ns/Np).
        pub r_ohm: f64 ["Ω"] 0.0 <= _ <= 0.1,
            "0 is an ideal capacitor (no division by R); the highest-ESR cells have tens of mΩ, so 0.15 (mΩ typed as Ω) is refused",
        /// Cell mass: m_sc = Ns·Np·mass·k_m (MODEL.md §5, §9).
        pub mass_kg: f64 ["kg"] 0.0 < _ <= 10.0,
            "the §9 parallel bound divides by it; the largest cells weigh about 1.5 kg, a value in g is refused",
        /// Cell volume: Vol_sc = Ns·Np·volume·k_vol (MODEL.md §5, §9).
        pub volume_m3: f64 ["m³"] 0.0 < _ <= 0.01,
            "the §9 parallel bound divides by it; a cell is at most a few litres, a value in L is refused",
        /// Reported stored energy per cell, Table 2's E_sc (MODEL.md §5).
        pub stored_energy_wh: f64 ["Wh"] 0.0 < _ <= 100.0,
            "a cell stores energy: 0 would report an empty pack; the largest cells store about 10 Wh",
        /// Energy per cell the SC price applies to: SC cost = cells × cost_basis × price (MODEL.md §5, §8).
        pub cost_basis_wh: f64 ["Wh"] 0.0 < _ <= 100.0,
            "an energy basis: 0 would make every SC pack free; the largest cells store about 10 Wh",
        /// Volume packaging coefficient, multiplies the cell volume (MODEL.md §5).
        pub k_vol: f64 ["1"] 1.0 <= _ <= 10.0,
            "packaging only adds volume; a tenfold pack is no longer a packaging factor (12.5 for 1.25 is refused)",
        /// Mass packaging coefficient, multiplies the cell mass (MODEL.md §5).
        pub k_m: f64 ["1"] 1.0 <= _ <= 10.0,
            "packaging only adds mass; a tenfold pack is no longer a packaging factor (11.5 for 1.15 is refused)",
        /// Current limit per parallel string (MODEL.md §5: |I_sc| ≤ i_max·Np).
        pub i_max_a: f64 ["A"] 0.0 < _ <= 1e5,
            "a limit must admit some current; the largest cells allow a few kA",
        /// Lower end of the SC SoC window (MODEL.md §5, §10: the DP grid's first node).
        pub soc_min: f64 ["1"] (sc_cell.v_min / sc_cell.v_max) <= _ < (sc_cell.soc_max),
            "SoC_sc = V/V_sc,max (MODEL.md §5): below v_min/v_max the pack falls under the voltage the §9 series bound sized the DC/DC for; I_sc = u/V needs V > 0",
        /// Upper end of the SC SoC window (MODEL.md §5, §10).
        pub soc_max: f64 ["1"] (sc_cell.soc_min) < _ <= 1.0,
            "1 is the rated voltage; the window must have a width for the DP grid",
    }
}

section! {
    /// The DC/DC converter between the SC pack and the bus (MODEL.md §6, §9).
    pub struct Dcdc |dcdc| {
        /// Converter efficiency η_dcdc (MODEL.md §6 power balance).
        pub efficiency: f64 ["1"] 0.0 < _ <= 1.0,
            "an efficiency; charging the SC divides by it",
        /// Maximum boost ratio k_DCDC,max, the §9 lower series bound (MODEL.md §9).
        pub k_max: f64 ["1"] (dcdc.k_min) <= _ <= 20.0,
            "at least k_min; non-isolated converters do not exceed about 20 (40 for 4.0 is refused)",
        /// Minimum boost ratio k_DCDC,min, the §9 upper series bound (MODEL.md §9).
        pub k_min: f64 ["1"] 0.0 < _ <= (dcdc.k_max),
            "the §9 upper series bound divides by it",
        /// Power rating: |u| ≤ rating, the DP control range (MODEL.md §5, §10).
        pub rating_w: f64 ["W"] 1e3 <= _ <= 1e7,
            "from 1 kW (a rating in kW, 50 for 50 000, is refused) to 10 MW, above any road vehicle's traction power",
        /// Mass of the DC/DC module installation, reported beside the SC pack (MODEL.md §3 Table 3; placement, §12).
        pub module_kg: f64 ["kg"] 0.0 < _ <= 1e3,
            "a converter has mass; the Truck's three modules weigh 141 kg, a value in g is refused",
        /// Volume of the DC/DC module installation, counted with the SC pack against the cargo space (MODEL.md §3 Table 3; placement, §12).
        pub module_m3: f64 ["m³"] 0.0 < _ <= 10.0,
            "a converter has volume; the Truck's three modules take 0.14 m³, a value in L is refused",
    }
}

/// How the capacity loss accumulates (MODEL.md §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgingMode {
    /// Increment with Q_loss frozen at Q_ref: Markov, identical in DP, EMS and reporting.
    Frozen,
    /// Integrate the exact state D = Q^(1/z) from `q_loss0`.
    Exact,
}

section! {
    /// Battery capacity-loss model (MODEL.md §7). Four constants follow from the closed-form law
    /// Q = b·exp(−(Ea − k·C)/(R·T))·Ah^z: with D = Q^(1/z), ΔD = b^(1/z)·exp(…/(z·R·T))·ΔAh, and
    /// ΔQ = z·Q^(1−1/z)·ΔD; the checks hold the literals to that derivation within their rounding.
    pub struct Aging |aging| {
        /// Frozen-increment prefactor, ΔQ = coeff·ΔAh·exp(…)·Q_ref^exponent (MODEL.md §7), = z·d_coeff.
        pub coeff: f64 ["1/Ah"] (aging.z * aging.d_coeff * 0.999) <= _ <= (aging.z * aging.d_coeff * 1.001),
            "ΔQ = z·Q^(1−1/z)·ΔD makes it z·d_coeff; the literals carry 4 digits (9.78e-4 vs 0.849·1.1519e-3), so 0.1 % tolerance",
        /// Activation energy Ea of the Arrhenius term (MODEL.md §7).
        pub activation_j_mol: f64 ["J/mol"] 0.0 <= _ <= 2e5,
            "published Li-ion capacity-fade activation energies lie in 10–100 kJ/mol; 0 removes the temperature dependence",
        /// C-rate coefficient k of the Arrhenius term, exp((−Ea + k·C_rate)/(z·R·T)) (MODEL.md §7).
        pub c_rate_j_mol: f64 ["J/mol"] 0.0 <= _ <= 1e5,
            "a faster discharge ages faster, so ≥ 0; 0 makes the loss rate-independent",
        /// Throughput exponent z of the power law (MODEL.md §7).
        pub z: f64 ["1"] 0.0 < _ <= 1.0,
            "fade decelerates or is linear in Ah (z ≤ 1); the exact mode integrates Q^(1/z), which needs z > 0",
        /// Frozen reference loss Q_ref of the Markov increment (MODEL.md §7, §15; `hess calibrate`).
        pub q_ref: f64 ["1"] 0.0 < _ < (aging.eol_loss),
            "a loss fraction raised to a negative power, so > 0; a reference beyond end of life has no life left to average over",
        /// Exponent of Q_ref in the frozen increment (MODEL.md §7), = 1 − 1/z.
        pub q_ref_exponent: f64 ["1"] (1.0 - 1.0 / aging.z - 1e-3) <= _ <= (1.0 - 1.0 / aging.z + 1e-3),
            "ΔQ = z·Q^(1−1/z)·ΔD gives 1 − 1/z; −0.1779 is 1 − 1/0.849 to 4 digits",
        /// Battery temperature T_bat (MODEL.md §7).
        pub temp_k: f64 ["K"] 233.15 <= _ <= 353.15,
            "−40 °C to +80 °C, where cells are operated; a value in °C (25) is refused",
        /// Capacity loss at end of life (MODEL.md §7, §8: C_deg divides by it).
        pub eol_loss: f64 ["1"] 0.0 < _ <= 1.0,
            "a fraction of the capacity; the degradation cost divides by it",
        /// Degradation-rate sensitivity multiplier (MODEL.md §7).
        pub rate_multiplier: f64 ["1"] 0.0 <= _ <= 100.0,
            "0 switches ageing off on purpose; a hundredfold rate is beyond any published cell",
        /// Frozen (Markov) or exact ageing (MODEL.md §7).
        pub mode: AgingMode,
        /// Initial capacity loss for mode = "exact" (MODEL.md §7).
        pub q_loss0: f64 ["1"] 0.0 <= _ < (aging.eol_loss),
            "a loss fraction; a battery already at end of life has no life left to cost",
        /// Exact-state prefactor, ΔD = d_coeff·exp(…)·ΔAh (MODEL.md §7), = b^(1/z).
        pub d_coeff: f64 ["1/Ah"] (aging.closed_form_b.powf(1.0 / aging.z) * 0.999) <= _ <= (aging.closed_form_b.powf(1.0 / aging.z) * 1.001),
            "D = Q^(1/z) makes it b^(1/z); 1.1519e-3 is 0.0032^(1/0.849) to 5 digits, so 0.1 % tolerance",
        /// Prefactor b of the closed-form law Q = b·exp(−(Ea − k·C)/(R·T))·Ah^z (MODEL.md §7).
        pub closed_form_b: f64 ["1/Ah^z"] 0.0 < _ <= 1.0,
            "positive (a cell ages); 1 would end a cell's life within about 200 Ah, one or two full cycles, at 25 °C",
    }
}

section! {
    /// One price era (MODEL.md §8 Table 5, §12).
    pub struct Era |era| {
        /// Era name, e.g. "2026" (`--era`, MODEL.md §8); letters, digits and `_ - . +`, unique within `prices.era`.
        pub name: String,
        /// Battery price, the asset value Q·V_nom·price/1000 (MODEL.md §8).
        pub battery_cny_kwh: f64 ["CNY/kWh"] 0.0 < _ <= 1e5,
            "the asset value prices the degradation and divides §12's SC cost ratio; 10^5 is 30 × the dearest cell",
        /// SC price per kWh of cost basis (MODEL.md §8).
        pub sc_cny_kwh: f64 ["CNY/kWh"] 0.0 <= _ <= 1e6,
            "0 is a free SC (isolates the operating benefit); 10^6 is 35 × the 2026 price",
        /// Battery energy-density factor: Q_bat multiplied, mass and volume unchanged (MODEL.md §12: 2 for 2030+).
        pub battery_capacity_factor: f64 ["1"] 0.0 < _ <= 10.0,
            "a capacity multiplier; a tenfold density gain is beyond any announced chemistry",
    }
}

section! {
    /// Electricity and storage prices (MODEL.md §8).
    pub struct Prices |prices| {
        /// Electricity price of the electricity cost C_ele (MODEL.md §8).
        pub electricity_cny_kwh: f64 ["CNY/kWh"] 0.0 <= _ <= 10.0,
            "0 isolates the degradation cost (the DP bounds need ≥ 0); 10 is beyond the dearest retail tariffs, a value in fen (60) is refused",
        /// Era used when none is given; must name one of `prices.era` (MODEL.md §8).
        pub default_era: String,
        /// The price eras, at least one (MODEL.md §8 Table 5).
        pub era: Vec<Era>,
    }
}

section! {
    /// Candidate generation of the SC sizing (MODEL.md §9).
    pub struct Sizing |sizing| {
        /// Largest SC/battery mass ratio of a candidate, Np,max (MODEL.md §9: 0.3).
        pub mass_ratio_max: f64 ["1"] 0.0 < _ <= 1.0,
            "0 leaves no candidate; §12 scores a 20 % mass ratio zero, so an SC pack outweighing the battery is outside any study (and each candidate costs a DP run)",
        /// Largest SC/battery volume ratio of a candidate, Np,max (MODEL.md §9: 1.0).
        pub volume_ratio_max: f64 ["1"] 0.0 < _ <= 1.0,
            "0 leaves no candidate; §12 scores a 45 % volume ratio zero, so an SC pack larger than the battery is outside any study",
        /// ε of the robust bounds ceil(x − ε), floor(x + ε) (MODEL.md §9).
        pub bound_epsilon: f64 ["1"] 1e-12 <= _ <= 1e-6,
            "three §9 bounds are exact integers, so ε must exceed the rounding error of the bound arithmetic (a few ulps of ~200, 1e-13) and stay far below the resolution of the inputs",
    }
}

section! {
    /// Dynamic programming grid and terminal rule (MODEL.md §10).
    pub struct DpConfig |dp| {
        /// SoC_sc grid nodes over [soc_min, soc_max] (MODEL.md §10: 101).
        pub soc_points: usize ["1"] 2 <= _ <= 10001,
            "the grid needs both ends; 10 001 (100 × the paper's resolution) bounds the memory, which grows with nodes × steps",
        /// Control points over [−rating, rating] (MODEL.md §10: 251); odd, so u = 0 is one of them.
        pub control_points: usize ["1"] 3 <= _ <= 10001,
            "an odd count puts u = 0 (SC idle) on the grid (checked); 10 001 bounds the backward pass' time, which grows with controls × nodes × steps",
        /// Terminal target of SoC_sc (MODEL.md §9, §10: 0.75); inside the SC window (checked).
        pub soc_final: f64 ["1"] 0.0 < _ <= 1.0,
            "a SoC_sc; it must also lie in [sc_cell.soc_min, sc_cell.soc_max]",
        /// Terminal tolerance: |SoC_sc,N − soc_final| ≤ tol (MODEL.md §10: 0.001).
        pub soc_final_tol: f64 ["1"] 0.0 < _ <= 0.5,
            "0 is met only by floating-point coincidence; a band wider than the SC window is no rule",
        /// Initial SoC_sc of the sizing runs (MODEL.md §9: 0.50, 0.75, 0.95); non-empty, distinct, inside the SC window (checked).
        pub soc0: Vec<f64> ["1"] 0.0 < _ <= 1.0,
            "states of charge; the §9 averages run over them, so the list must not be empty or repeat a value",
        /// Price of unserved energy in the DP's shortfall mode (MODEL.md §10, ours: 60 = 100 × the 0.6 CNY/kWh electricity price): where the power limits cannot be met, the DP minimises Σ J_k + price·(energy the limits leave unserved), so a trajectory that serves more wins unless serving the extra kWh costs more than this.
        pub unserved_penalty_cny_per_kwh: f64 ["CNY/kWh"] 10.0 <= _ <= 1e6,
            "at least the highest electricity price the schema accepts (10 CNY/kWh), so leaving energy unserved never costs less than buying it; a price in CNY/Wh (0.06) is refused; 1e6 keeps a cycle's penalty (≲ 1e9 CNY) far from the DP's infeasibility threshold 1e280 with its rounding below 1e-6 CNY",
    }
}

section! {
    /// The online MPC (MODEL.md §11).
    pub struct MpcConfig |mpc| {
        /// Prediction horizon with perfect P_d preview (MODEL.md §11, the paper's footnote 2: 10 s).
        pub horizon_s: f64 ["s"] 1.0 <= _ <= 1e6,
            "at least one 1 s step; 1e6 s is longer than any cycle the parser accepts (the window is clipped at the cycle's end)",
    }
}

section! {
    /// Rule extraction from DP results (MODEL.md §11): the resolution of the rule table.
    pub struct RulesConfig |rules| {
        /// Bands of P_d: edges at equal quantiles of the DP trajectories' demand, plus 0 (MODEL.md §11).
        pub p_d_bands: usize ["1"] 1 <= _ <= 1000,
            "at least one band; a cell needs samples to fit, and 1,000 bands exceed the steps of most cycles",
        /// Equal bands of SoC_sc over the SC window (MODEL.md §11).
        pub soc_bands: usize ["1"] 1 <= _ <= 1000,
            "at least one band; more bands than the DP grid's 101 nodes resolve nothing new",
    }
}

section! {
    /// Feasibility scores, verdicts, payback and the break-even map (MODEL.md §12): each score
    /// pair is (value at 0 points, value at 100 points).
    pub struct Feasibility |feasibility| {
        /// Battery degradation reduction vs battery-only (MODEL.md §12: 0 %, 80 %); rising.
        pub degradation_reduction_pct: [f64; 2] ["%"] 0.0 <= _ <= 100.0,
            "a reduction is at most 100 %; more reduction must score more (checked)",
        /// Operation cost reduction (MODEL.md §12: 0 %, 70 %); rising.
        pub cost_reduction_pct: [f64; 2] ["%"] 0.0 <= _ <= 100.0,
            "a reduction is at most 100 %; more reduction must score more (checked)",
        /// SC cost / battery asset value (MODEL.md §12: 40 %, 0 %); falling.
        pub sc_cost_ratio_pct: [f64; 2] ["%"] 0.0 <= _ <= 100.0,
            "§12's thresholds are shares below the battery's value; a cheaper SC must score more (checked)",
        /// SC mass / battery mass (MODEL.md §12: 20 %, 0 %); falling.
        pub mass_ratio_pct: [f64; 2] ["%"] 0.0 <= _ <= 100.0,
            "sizing.mass_ratio_max caps the ratio at 100 %; a lighter SC must score more (checked)",
        /// SC volume / battery volume, placement (MODEL.md §12: 45 %, 0 %); falling.
        pub volume_ratio_pct: [f64; 2] ["%"] 0.0 <= _ <= 100.0,
            "sizing.volume_ratio_max caps the ratio at 100 %; a smaller SC must score more (checked)",
        /// Commercial threshold: operation-cost reduction that makes a HESS commercial (MODEL.md §12: 15 %).
        pub commercial_threshold_pct: f64 ["%"] 0.0 < _ < 100.0,
            "a cost reduction strictly between none and all",
        /// Half-width of the marginal band around the commercial threshold: a cost reduction within
        /// ± this many points of it is "marginal" (MODEL.md §12, ours: 5).
        pub marginal_band_pct: f64 ["%"] 0.0 <= _ < (feasibility.commercial_threshold_pct),
            "the paper reads cases close to its 15 % threshold as marginally feasible (§4.2) without a width; 5 points is a third of the threshold, and a band reaching 0 % would call no saving marginal",
        /// A packaging or SC-cost score below this vetoes the HESS: verdict "infeasible" (MODEL.md §12, ours: 30).
        pub veto_score: f64 ["points"] 0.0 <= _ <= (feasibility.marginal_score),
            "the bottom 30 % of a scale: the paper calls the Sedan's and SUV's placement (27 and 8 points from Table 4) a severe penalty and the Truck's (41) adequate; at most the marginal score",
        /// A packaging or SC-cost score below this (and not below the veto) makes the verdict at
        /// best "marginal" (MODEL.md §12, ours: 50).
        pub marginal_score: f64 ["points"] (feasibility.veto_score) <= _ <= 100.0,
            "the lower half of a scale is a penalty to weigh, not a veto; at least the veto score",
        /// Vehicle service life (min, max) the payback is judged against (MODEL.md §12: 12–15 years); min first (checked).
        pub vehicle_life_years: [f64; 2] ["a"] 1.0 <= _ <= 50.0,
            "the paper's 12–15 years (Burnham et al. 2021, cited in §4.2); one year is no vehicle life, 50 years none of a road vehicle",
        /// Battery price range of the break-even map, log-spaced (MODEL.md §12); min first (checked).
        pub breakeven_battery_cny_kwh: [f64; 2] ["CNY/kWh"] 1.0 <= _ <= 1e5,
            "spans the eras' 560–3500 CNY/kWh with room on both sides; a price of 0 has no logarithm",
        /// SC price range of the break-even map, log-spaced (MODEL.md §12); min first (checked).
        pub breakeven_sc_cny_kwh: [f64; 2] ["CNY/kWh"] 1.0 <= _ <= 1e6,
            "spans the eras' 1400–28000 CNY/kWh with room on both sides (the passenger cars break even near 10× the 2026 price); a price of 0 has no logarithm",
        /// Battery prices of the break-even map: each is one DP solve per vehicle (MODEL.md §12).
        pub breakeven_battery_points: usize ["1"] 2 <= _ <= 101,
            "a map needs two columns; each point re-solves the DP, so 101 bounds the run time",
        /// SC prices of the break-even map (MODEL.md §12): only arithmetic, the SC price does not enter the DP.
        pub breakeven_sc_points: usize ["1"] 2 <= _ <= 1001,
            "a map needs two rows; beyond 1001 an SVG gets large without showing more",
        /// Default grid of `hess sensitivity --param temp`: battery temperature, overrides
        /// `aging.temp_k` (MODEL.md §12 sensitivities; the paper's Fig. 15: 5–45 °C).
        pub sensitivity_temp_c: Vec<f64> ["°C"] (-40.0) <= _ <= 80.0,
            "a traction battery's operating range; each point re-solves the DP per scenario",
        /// Default grid of `--param electricity`, overrides `prices.electricity_cny_kwh` (MODEL.md §12: 0.4–1.0).
        pub sensitivity_electricity_cny_kwh: Vec<f64> ["CNY/kWh"] 0.0 <= _ <= 10.0,
            "the range of `prices.electricity_cny_kwh`",
        /// Default grid of `--param degradation`, overrides `aging.rate_multiplier` (MODEL.md §12: 0.8–1.2).
        pub sensitivity_rate_multiplier: Vec<f64> ["1"] 0.0 < _ <= 10.0,
            "the range of `aging.rate_multiplier`",
        /// Default grid of `--param ssb-degradation`: `aging.rate_multiplier` in the solid-state
        /// era `sensitivity_ssb_era` (MODEL.md §12, the paper's Fig. 16: 0.5–2).
        pub sensitivity_ssb_rate_multiplier: Vec<f64> ["1"] 0.0 < _ <= 10.0,
            "the range of `aging.rate_multiplier`",
        /// The era of the solid-state battery that `--param ssb-degradation` evaluates (MODEL.md §12: "2030+").
        pub sensitivity_ssb_era: String,
        /// Default grid of `--param sc-density`: SC energy-density factor, divides `sc_cell.mass_kg`
        /// and `sc_cell.volume_m3` (MODEL.md §12, the paper's Fig. 17: 0.8–1.2).
        pub sensitivity_sc_density: Vec<f64> ["1"] 0.1 <= _ <= 10.0,
            "a tenfold change of the SC cell's energy density either way is beyond any announced cell",
    }
}

section! {
    /// Vehicle body and driveline (MODEL.md §2–§3). Table 3's v_max is not a key: the motor's
    /// n_max bounds the speed (MODEL.md §2), which matches it within 0.1 % for the Sedan and SUV.
    pub struct VehicleBody |vehicle| {
        /// Vehicle mass m_veh without load (MODEL.md §2, §3).
        pub m_veh_kg: f64 ["kg"] 100.0 <= _ <= 1e6,
            "lighter than any car is a value in t (1.8) and is refused; 1000 t is above the largest haul trucks",
        /// Default load m_load; a cycle's payload_kg column overrides it (MODEL.md §1, §2).
        pub m_load_kg: f64 ["kg"] 0.0 <= _ <= 1e6,
            "a mass carried, 0 allowed; 1000 t is above any vehicle",
        /// Rolling-resistance coefficient Cr (MODEL.md §2).
        pub cr: f64 ["1"] 0.0 <= _ <= 0.5,
            "tyres roll at 0.005–0.03 on roads, about 0.3 in sand; 1 (a value in %) is refused; 0 switches rolling off for checks",
        /// Drag coefficient Cd (MODEL.md §2).
        pub cd: f64 ["1"] 0.0 <= _ <= 2.0,
            "road vehicles have 0.2–1, a flat plate 1.2; 0 switches drag off for checks",
        /// Air density ρ (MODEL.md §2).
        pub rho_kg_m3: f64 ["kg/m³"] 0.0 <= _ <= 2.0,
            "air is 0.7 (5 000 m) to 1.5 (−40 °C); a value in g/m³ is refused; 0 switches drag off",
        /// Frontal area Af (MODEL.md §2).
        pub af_m2: f64 ["m²"] 0.0 <= _ <= 30.0,
            "road vehicles have 1.5–10 m², haul trucks about 30; 0 switches drag off",
        /// Wheel radius r_w (MODEL.md §2: n_m = 60·i0·i1·v̄/(2π·r_w)).
        pub r_w_m: f64 ["m"] 0.1 <= _ <= 2.0,
            "the motor speed divides by it; 0.1 m is a scooter, 2 m a haul truck; a value in mm is refused",
        /// Final-drive ratio i0 (MODEL.md §2: T_m = T_w/(i0·i1)).
        pub i0: f64 ["1"] 0.0 < _ <= 50.0,
            "the motor torque divides by it; road vehicles have 1–20",
        /// AMT ratios i1, gear 1 (the largest) first and strictly falling; empty for a single-speed vehicle (MODEL.md §2).
        pub amt_ratios: Vec<f64> ["1"] 0.0 < _ <= 20.0,
            "the motor torque divides by them; truck gearboxes span 0.7–15, gear 1 first (ties go to the lower gear, MODEL.md §2)",
        /// Cargo space (min, max): the share of it the SC pack and the DC/DC module take (MODEL.md §3 Table 3, §12); min first (checked).
        pub cargo_m3: [f64; 2] ["m³"] 0.0 <= _ <= 200.0,
            "a volume, min first; a semitrailer holds about 90 m³, a value in L is refused",
        /// Annual mileage of the vehicle type: the payback's years (MODEL.md §12). Each built-in
        /// preset gives the source of its figure.
        pub annual_km: f64 ["km"] 100.0 <= _ <= 1e6,
            "a vehicle in service drives more than 100 km a year; 10^6 km is 2,700 km a day, beyond any road vehicle (a value in m is refused)",
    }
}

section! {
    /// Traction motor envelope (MODEL.md §2).
    pub struct Motor |motor| {
        /// Peak torque T_max (MODEL.md §2: T_h = T_max/2 of the loss model).
        pub t_max_nm: f64 ["N·m"] 0.0 < _ <= 1e5,
            "the loss model divides by T_h = T_max/2; 100 kN·m is beyond any traction motor",
        /// Top speed n_max (MODEL.md §2: n_base = n_max/k_fw, ω_h = ω_max/2).
        pub n_max_rpm: f64 ["rpm"] 0.0 < _ <= 1e5,
            "the loss model divides by ω_h; traction motors reach about 20 000 rpm",
    }
}

section! {
    /// Battery pack (MODEL.md §3–§4).
    pub struct BatteryPackCfg |battery| {
        /// Cells in series Ns (MODEL.md §4).
        pub ns: u32 ["1"] 1 <= _ <= 1000,
            "at least one cell; 1000 LFP cells in series are 3.6 kV, above any vehicle's bus",
        /// Parallel strings Np (MODEL.md §4).
        pub np: u32 ["1"] 1 <= _ <= 1000,
            "at least one string; packs of small cylindrical cells use about 100",
        /// Cell capacity Q_cell: Q_bat = Q_cell·Np (MODEL.md §4).
        pub cell_ah: f64 ["Ah"] 0.0 < _ <= 2000.0,
            "SoC and C-rate divide by it; the largest cells hold about 1000 Ah, a value in mAh is refused",
        /// Cell mass: m_bat = Ns·Np·m_cell·k_m (MODEL.md §4, §9).
        pub cell_kg: f64 ["kg"] 0.0 < _ <= 50.0,
            "the §9 parallel bound scales with it; the largest cells weigh about 20 kg, a value in g is refused",
        /// Cell volume: Vol_bat = Ns·Np·Vol_cell/k_vol (MODEL.md §4, §9).
        pub cell_m3: f64 ["m³"] 0.0 < _ <= 0.05,
            "the §9 parallel bound scales with it; a cell is at most about 10 L, a value in L is refused",
        /// Mass packaging coefficient k_m,bat (MODEL.md §3–§4).
        pub k_m: f64 ["1"] 1.0 <= _ <= 10.0,
            "packaging only adds mass; a tenfold pack is no longer a packaging factor",
    }
}

section! {
    /// One complete preset: a vehicle with every model parameter it needs.
    pub struct Preset |preset| {
        /// Short name (MODEL.md §3); letters, digits and `_ - .`. It names output directories
        /// (`hess size`) and selects the paper's comparison values.
        pub name: String,
        /// One line for `hess presets list` (MODEL.md §3).
        pub description: String,
        /// Cycle used when none is given: a built-in name or a CSV path (MODEL.md §14).
        pub default_cycle: String,
        /// MODEL.md preamble.
        pub constants: Constants,
        /// MODEL.md §2.
        pub powertrain: Powertrain,
        /// MODEL.md §4.
        pub battery_cell: BatteryCell,
        /// MODEL.md §5.
        pub sc_cell: ScCell,
        /// MODEL.md §6, §9.
        pub dcdc: Dcdc,
        /// MODEL.md §7.
        pub aging: Aging,
        /// MODEL.md §8.
        pub prices: Prices,
        /// MODEL.md §9.
        pub sizing: Sizing,
        /// MODEL.md §10.
        pub dp: DpConfig,
        /// MODEL.md §11 (MPC).
        pub mpc: MpcConfig,
        /// MODEL.md §11 (rule extraction).
        pub rules: RulesConfig,
        /// MODEL.md §12.
        pub feasibility: Feasibility,
        /// MODEL.md §2–§3.
        pub vehicle: VehicleBody,
        /// MODEL.md §2.
        pub motor: Motor,
        /// MODEL.md §3–§4.
        pub battery: BatteryPackCfg,
    }
}

impl Entry for CurrentLaw {}
impl Unranged for CurrentLaw {}
impl Entry for AgingMode {}
impl Unranged for AgingMode {}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// The Rust sources of host-sim outside `config/`, concatenated.
    fn sources_outside_config() -> (usize, String) {
        fn walk(dir: &Path, files: &mut usize, out: &mut String) {
            for e in std::fs::read_dir(dir).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    if p.file_name().is_some_and(|n| n != "config") {
                        walk(&p, files, out);
                    }
                } else if p.extension().is_some_and(|x| x == "rs") {
                    *files += 1;
                    out.push_str(&std::fs::read_to_string(&p).unwrap());
                }
            }
        }
        let (mut files, mut out) = (0, String::new());
        walk(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("src"),
            &mut files,
            &mut out,
        );
        (files, out)
    }

    /// `.field` followed by something that cannot continue an identifier: a field access.
    fn reads(src: &str, field: &str) -> bool {
        let pat = format!(".{field}");
        src.match_indices(&pat).any(|(i, _)| {
            !src[i + pat.len()..]
                .chars()
                .next()
                .is_some_and(|c| c.is_alphanumeric() || c == '_')
        })
    }

    /// Every key is read by the code outside `config/`, or listed in [`RESERVED_KEYS`], and no
    /// reserved key is read yet (then it leaves the list). A scan of the sources for the field
    /// access `.name`: two tables' keys of the same name count once, so this catches a key no code
    /// reads under any table, the usual way a key goes stale.
    #[test]
    fn every_key_is_read_or_reserved() {
        let (files, src) = sources_outside_config();
        assert!(files > 30, "the scan found only {files} source files");
        let keys = Preset::reference();
        for (r, _) in RESERVED_KEYS {
            assert!(
                keys.iter().any(|k| k.key == *r),
                "reserved `{r}` is not a key"
            );
            let field = r.rsplit('.').next().unwrap();
            assert!(
                !reads(&src, field),
                "reserved key `{r}` is read now: remove it from RESERVED_KEYS"
            );
        }
        let reserved = |k: &str| {
            RESERVED_KEYS
                .iter()
                .any(|(r, _)| k == *r || k.starts_with(&format!("{r}.")))
        };
        let unread: Vec<&str> = keys
            .iter()
            .filter(|k| !k.table && !reserved(&k.key))
            .filter(|k| !reads(&src, k.key.rsplit('.').next().unwrap()))
            .map(|k| k.key.as_str())
            .collect();
        assert!(
            unread.is_empty(),
            "keys parsed but read by nothing: {unread:?} (use them, remove them, or reserve them)"
        );
    }

    /// Every key has a doc that cites MODEL.md; every numeric key a unit, a range and a reason.
    #[test]
    fn every_key_is_documented() {
        let keys = Preset::reference();
        assert!(keys.len() > 90, "{} keys", keys.len());
        for k in &keys {
            assert!(k.doc.contains("MODEL.md"), "`{}`: {:?}", k.key, k.doc);
            if !k.range.is_empty() {
                assert!(!k.unit.is_empty() && k.why.len() > 10, "`{}`", k.key);
            }
        }
        let ocv = keys.iter().find(|k| k.key == "battery_cell.ocv_v").unwrap();
        assert_eq!(
            (ocv.unit, ocv.range),
            ("V", "(battery_cell.v_min) <= _ <= (battery_cell.v_max)")
        );
        assert!(keys.iter().any(|k| k.key == "prices.era[].sc_cny_kwh"));
    }

    #[test]
    fn the_scan_sees_field_reads() {
        assert!(reads("x.soc0;", "soc0") && reads("p.dp.soc0\n", "soc0"));
        assert!(!reads("x.soc0_min", "soc0") && !reads("soc0", "soc0"));
    }
}
