//! The paper's published figures, for comparison columns only (labelled "paper" wherever shown).
//! Nothing in the model reads these; they are the targets our numbers are compared against.

/// One of the paper's six scenarios (Table tab_comp columns).
#[derive(Debug, Clone, Copy)]
pub struct PaperScenario {
    pub label: &'static str,
    pub vehicle: &'static str,
    /// Our cycle for it (a stand-in where the paper's trace is unavailable, MODEL.md §14).
    pub cycle: &'static str,
    pub paper_cycle: &'static str,
    pub stand_in: bool,
    /// The paper's Table 4 size for this vehicle.
    pub paper_sc: &'static str,
    /// Table tab_comp, battery-only operation cost [CNY/100 km].
    pub battery_only_cost_per_100km: f64,
    /// Table tab_comp, DP operation cost [CNY/100 km].
    pub dp_cost_per_100km: f64,
}

pub const SCENARIOS: [PaperScenario; 6] = [
    PaperScenario {
        label: "Sedan CLTC-P",
        vehicle: "sedan",
        cycle: "cltc_p",
        paper_cycle: "CLTC-P",
        stand_in: false,
        paper_sc: "109s1p",
        battery_only_cost_per_100km: 31.87,
        dp_cost_per_100km: 19.15,
    },
    PaperScenario {
        label: "SUV CLTC-P",
        vehicle: "suv",
        cycle: "cltc_p",
        paper_cycle: "CLTC-P",
        stand_in: false,
        paper_sc: "244s1p",
        battery_only_cost_per_100km: 37.18,
        dp_cost_per_100km: 23.38,
    },
    PaperScenario {
        label: "Bus city-bus",
        vehicle: "bus",
        cycle: "china_city_bus",
        paper_cycle: "CHTC-B",
        stand_in: true,
        paper_sc: "166s1p",
        battery_only_cost_per_100km: 150.85,
        dp_cost_per_100km: 65.27,
    },
    PaperScenario {
        label: "Truck CHTC",
        vehicle: "truck",
        cycle: "chtc_ht",
        paper_cycle: "CHTC-D",
        stand_in: true,
        paper_sc: "200s5p",
        battery_only_cost_per_100km: 357.61,
        dp_cost_per_100km: 286.33,
    },
    PaperScenario {
        label: "Truck Downhill",
        vehicle: "truck",
        cycle: "mine_downhill",
        paper_cycle: "Downhill",
        stand_in: false,
        paper_sc: "200s5p",
        battery_only_cost_per_100km: 288.46,
        dp_cost_per_100km: 264.78,
    },
    PaperScenario {
        label: "Truck Uphill",
        vehicle: "truck",
        cycle: "mine_uphill",
        paper_cycle: "Uphill",
        stand_in: false,
        paper_sc: "200s5p",
        battery_only_cost_per_100km: 445.48,
        dp_cost_per_100km: 442.84,
    },
];

/// Paper Table 4 row: (vehicle, size, V_max V, V_min V, C F, E kWh, mass kg, volume m³), and the
/// text's mass and volume ratios to the battery pack [%].
pub type Table4Entry = (
    &'static str,
    &'static str,
    f64,
    f64,
    f64,
    f64,
    f64,
    f64,
    f64,
    f64,
);

pub const TABLE4: [Table4Entry; 4] = [
    (
        "sedan", "109s1p", 294.3, 147.2, 27.52, 0.3597, 59.54, 0.072, 14.4, 32.7,
    ),
    (
        "suv", "244s1p", 658.8, 329.4, 12.30, 0.8052, 133.28, 0.162, 18.0, 41.5,
    ),
    (
        "bus", "166s1p", 448.2, 224.1, 18.07, 0.5478, 90.68, 0.110, 3.6, 9.4,
    ),
    (
        "truck", "200s5p", 540.0, 270.0, 75.00, 3.3, 546.25, 0.665, 9.3, 26.5,
    ),
];

/// Relative difference of our figure from the paper's, in %.
pub fn diff_pct(ours: f64, paper: f64) -> f64 {
    100.0 * (ours - paper) / paper
}

/// One online-strategy row of the paper's Table tab_comp: the paper's operation cost
/// [CNY/100 km] and final SoC_sc for each of [`SCENARIOS`], in that order.
#[derive(Debug, Clone, Copy)]
pub struct PaperMethod {
    pub method: &'static str,
    /// The paper's footnote for the row ("" if none).
    pub note: &'static str,
    pub per_scenario: [(f64, f64); 6],
}

/// Table tab_comp: every DP entry ends at SoC_sc 0.75 (the battery-only row has none).
pub const DP_FINAL_SOC_SC: f64 = 0.75;

/// Table tab_comp, rows Rule, MPC, BC, TD3 and DRL-BC ("operation cost / final SC SoC").
pub const TAB_COMP: [PaperMethod; 5] = [
    PaperMethod {
        method: "Rule",
        note: "Rules are extracted from the DP results of Sedan/SUV/Bus/Truck (CHTC-D). Results for Truck (Downhill/Uphill) are executed from the CHTC-D rules for simplicity, thus perform worse than battery-only in terms of operation cost and SoC.",
        per_scenario: [
            (27.94, 0.85),
            (27.23, 0.73),
            (67.02, 0.77),
            (313.02, 0.74),
            (289.59, 1.00),
            (453.64, 0.91),
        ],
    },
    PaperMethod {
        method: "MPC",
        note: "MPC has a prediction horizon of 10(s) and perfect DC-side power demand P_d prediction.",
        per_scenario: [
            (27.25, 0.75),
            (30.87, 0.75),
            (96.98, 0.75),
            (331.99, 0.75),
            (294.86, 0.75),
            (466.34, 0.75),
        ],
    },
    PaperMethod {
        method: "BC",
        note: "",
        per_scenario: [
            (19.25, 0.77),
            (23.47, 0.75),
            (65.58, 0.75),
            (286.77, 0.75),
            (264.92, 0.76),
            (442.94, 0.74),
        ],
    },
    PaperMethod {
        method: "TD3",
        note: "",
        per_scenario: [
            (23.52, 0.75),
            (28.46, 0.75),
            (80.93, 0.75),
            (310.91, 0.75),
            (269.05, 0.75),
            (458.66, 0.75),
        ],
    },
    PaperMethod {
        method: "DRL-BC",
        note: "",
        per_scenario: [
            (19.24, 0.75),
            (23.40, 0.75),
            (65.43, 0.75),
            (286.44, 0.75),
            (264.88, 0.75),
            (442.97, 0.75),
        ],
    },
];

/// The paper's feasibility figures (§4.1–§4.2) for each of [`SCENARIOS`], in that order: what the
/// text gives in numbers (Figs. 12 and 13 themselves are not printed with values).
#[derive(Debug, Clone, Copy)]
pub struct PaperFeasibility {
    /// Battery capacity-loss reduction of DRL-BC against battery-only [%] (§4.1, Fig. 10 text;
    /// the Truck's three also in the Fig. 14 text).
    pub degradation_reduction_pct: f64,
    /// Load spectral centroid f_c [mHz] where the Fig. 14 text gives it (the Truck's three).
    pub f_c_mhz: Option<f64>,
}

/// §4.1–§4.2 in numbers, in the order of [`SCENARIOS`] (2026 prices).
pub const FEASIBILITY: [PaperFeasibility; 6] = [
    PaperFeasibility {
        degradation_reduction_pct: 50.4,
        f_c_mhz: None,
    },
    PaperFeasibility {
        degradation_reduction_pct: 51.0,
        f_c_mhz: None,
    },
    PaperFeasibility {
        degradation_reduction_pct: 71.5,
        f_c_mhz: None,
    },
    PaperFeasibility {
        degradation_reduction_pct: 31.8,
        f_c_mhz: Some(132.4),
    },
    PaperFeasibility {
        degradation_reduction_pct: 16.1,
        f_c_mhz: Some(10.0),
    },
    PaperFeasibility {
        degradation_reduction_pct: 2.6,
        f_c_mhz: Some(8.6),
    },
];

/// The paper's operation-cost reduction of DRL-BC against battery-only for scenario `i` of
/// [`SCENARIOS`] [%], from Table tab_comp (the Fig. 13/14 text's 19.9, 8.2 and 0.6 % for the
/// Truck are these rounded).
pub fn drl_bc_cost_reduction_pct(i: usize) -> f64 {
    let bo = SCENARIOS[i].battery_only_cost_per_100km;
    let drl = TAB_COMP[TAB_COMP.len() - 1].per_scenario[i].0;
    100.0 * (bo - drl) / bo
}

/// §4.2, Fig. 13 text: the Truck (CHTC-D) cost reduction in 2030+ is "over 20 %" [%].
pub const TRUCK_CHTC_2030PLUS_COST_REDUCTION_MIN_PCT: f64 = 20.0;

/// One of the paper's conclusions (§4.2 and §5) that the feasibility analysis checks.
#[derive(Debug, Clone, Copy)]
pub struct PaperClaim {
    /// A short name the analysis refers to it by.
    pub id: &'static str,
    /// What the paper says (paraphrased, with where).
    pub says: &'static str,
}

/// The conclusions of §4.2 the feasibility analysis checks against its own results.
pub const CLAIMS: [PaperClaim; 4] = [
    PaperClaim {
        id: "bus-most-favourable",
        says: "in 2026 the Bus is the only highly feasible candidate, and city buses are the most favourable application (§4.2, Fig. 12a; §5)",
    },
    PaperClaim {
        id: "cars-packaging-limited",
        says: "the Sedan and SUV are held back by placement (and, in 2026, SC cost) in every era: \"still firmly constrained by their packaging\" (§4.2, Fig. 12)",
    },
    PaperClaim {
        id: "mine-below-threshold",
        says: "the Truck's Uphill and Downhill mine cycles stay below the 15 % cost-reduction threshold in 2026 and 2030, and marginal or infeasible in 2030+ (§4.2, Fig. 13)",
    },
    PaperClaim {
        id: "truck-chtc-crosses-2030plus",
        says: "the Truck (CHTC-D) cost reduction improves to over 20 % in 2030+, crossing the threshold entirely (§4.2, Fig. 13c)",
    },
];
