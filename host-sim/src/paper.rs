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
