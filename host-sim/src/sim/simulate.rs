//! The simulation loop (written once for every strategy) and its summary and trace.

use crate::plant::{BatteryWindow, Plant, PlantState, StepOutcome};
use crate::sim::strategy::{Observation, Strategy};
use crate::vehicle::demand::Demand;
use serde::Serialize;

/// Run options.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    pub soc_sc0: f64,
    pub record_trace: bool,
}

/// One row of the trace CSV: every plant quantity of one step.
#[derive(Debug, Clone, Serialize)]
pub struct TraceRow {
    pub k: usize,
    pub time_s: f64,
    pub v_mean_kmh: f64,
    pub gear: u8,
    pub motor_torque_nm: f64,
    pub motor_rpm: f64,
    pub p_d_w: f64,
    pub u_w: f64,
    pub p_sc_w: f64,
    pub i_sc_a: f64,
    pub p_bat_w: f64,
    pub i_bat_a: f64,
    pub p_bat_int_w: f64,
    pub voc_v: f64,
    pub v_cell_terminal_v: f64,
    pub soc_bat: f64,
    pub soc_sc: f64,
    pub dq_loss: f64,
    pub cost_deg_cny: f64,
    pub cost_ele_cny: f64,
    pub loss_bat_w: f64,
    pub loss_sc_w: f64,
    pub loss_dcdc_w: f64,
    pub shortfall_w: f64,
    /// > 0: not given by an empty battery, < 0: not taken by a full one (MODEL.md §4).
    pub battery_window_w: f64,
    pub trace_miss_w: f64,
    pub friction_w: f64,
    pub flag_over_limit: bool,
    pub flag_trace_miss: bool,
    pub flag_sc_limited: String,
    /// "Empty", "Full" or "" (MODEL.md §4).
    pub flag_battery_window: String,
}

/// The summary of one run; the JSON of `hess simulate --json`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RunSummary {
    pub vehicle: String,
    pub cycle: String,
    pub strategy: String,
    pub sc: Option<String>,
    pub era: String,
    pub steps: usize,
    pub duration_s: f64,
    pub distance_km: f64,
    /// Σ (P_d − shortfall)·Ts: the demand delivered, net of regeneration \[kWh\].
    pub energy_demand_kwh: f64,
    /// Σ max(P_d − shortfall, 0)·Ts \[kWh\].
    pub energy_traction_kwh: f64,
    /// Σ max(−P_d, 0)·Ts \[kWh\].
    pub energy_regen_kwh: f64,
    /// Σ (P_bat,int + u)·Ts: energy drawn from both storages' internals \[kWh\].
    pub energy_internal_kwh: f64,
    pub energy_sc_out_kwh: f64,
    pub loss_battery_kwh: f64,
    pub loss_sc_kwh: f64,
    pub loss_dcdc_kwh: f64,
    pub peak_demand_kw: f64,
    pub peak_battery_kw: f64,
    /// Steps where the battery was asked for more than V_oc²/(4R) (MODEL.md §6).
    pub over_limit_steps: usize,
    pub shortfall_kwh: f64,
    /// Steps where SoC_bat reached `battery_cell.soc_min` and the battery could not give what
    /// was asked (MODEL.md §4, §6), and the energy it could not give \[kWh\].
    pub battery_empty_steps: usize,
    pub battery_empty_kwh: f64,
    /// Steps where SoC_bat reached `battery_cell.soc_max` and the battery could not take the
    /// regeneration offered, and the energy it could not take (to the friction brakes) \[kWh\].
    pub battery_full_steps: usize,
    pub battery_full_kwh: f64,
    pub trace_miss_steps: usize,
    pub trace_miss_kwh: f64,
    pub friction_brake_kwh: f64,
    /// Steps where the strategy's command had to be projected into the SC's feasible range.
    pub sc_limited_steps: usize,
    pub min_cell_terminal_v: f64,
    pub max_cell_terminal_v: f64,
    pub cell_voltage_violation_steps: usize,
    pub soc_bat_initial: f64,
    pub soc_bat_final: f64,
    pub min_soc_bat: f64,
    pub max_soc_bat: f64,
    pub soc_sc_initial: Option<f64>,
    pub final_soc_sc: Option<f64>,
    pub min_soc_sc: Option<f64>,
    pub max_soc_sc: Option<f64>,
    pub capacity_loss_pct: f64,
    pub cost_cny: f64,
    pub cost_per_100km: f64,
    pub cost_traction_per_100km: f64,
    pub cost_loss_per_100km: f64,
    pub cost_degradation_per_100km: f64,
    /// price_ele·(E_sc,N − E_sc,0) \[CNY\] (MODEL.md §10), reported beside the cost.
    pub sc_energy_change_cny: f64,
    pub battery_asset_cny: f64,
    /// The run did not go as the model asks: demand not met (pack limit, motor envelope, empty
    /// battery), regeneration refused (full battery) or a cell outside [v_min, v_max]
    /// (MODEL.md §4, §6); see the counts.
    pub flagged: bool,
    /// What the reader must know before trusting the run: a policy trained for another
    /// vehicle, pack or converter that was allowed to fly (`crate::sim::strategy::foreign`). Absent from
    /// the JSON when empty, so every other run's keys stay as they were.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

impl RunSummary {
    /// The cost corrected to end where it started, cost − `sc_energy_change_cny` \[CNY\]
    /// (MODEL.md §10): what gaps to the DP are measured on.
    pub fn corrected_cost_cny(&self) -> f64 {
        self.cost_cny - self.sc_energy_change_cny
    }
}

/// Result of one run.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub summary: RunSummary,
    pub trace: Vec<TraceRow>,
    pub outcomes: Vec<StepOutcome>,
}

/// Step `strategy` through `demand` on `plant` from SoC_sc,0 = `opts.soc_sc0` (unused without an
/// SC pack); the per-step `trace` and `outcomes` are filled only with `opts.record_trace`.
pub fn run(
    plant: &Plant,
    demand: &Demand,
    strategy: &mut dyn Strategy,
    opts: RunOptions,
) -> RunResult {
    run_observed(plant, demand, strategy, opts, |_| {})
}

/// [`run`], handing every step's outcome to `observe` (e.g. to keep one quantity per step
/// without the whole trace).
pub fn run_observed(
    plant: &Plant,
    demand: &Demand,
    strategy: &mut dyn Strategy,
    opts: RunOptions,
    mut observe: impl FnMut(&StepOutcome),
) -> RunResult {
    strategy.reset(plant);
    let ts = plant.ts_s;
    let mut state: PlantState = plant.initial_state(if plant.sc.is_some() {
        opts.soc_sc0
    } else {
        0.0
    });
    let trip_m = demand.distance_km() * 1000.0;
    let mut s = RunSummary {
        strategy: strategy.name(),
        sc: plant.sc.as_ref().map(|p| p.config.to_string()),
        era: plant.era.name.clone(),
        steps: demand.steps.len(),
        duration_s: demand.steps.len() as f64 * ts,
        distance_km: trip_m / 1000.0,
        min_cell_terminal_v: f64::INFINITY,
        max_cell_terminal_v: f64::NEG_INFINITY,
        peak_demand_kw: f64::NEG_INFINITY,
        peak_battery_kw: f64::NEG_INFINITY,
        soc_bat_initial: state.soc_bat,
        soc_sc_initial: plant.sc.as_ref().map(|_| state.soc_sc),
        battery_asset_cny: plant.cost.battery_asset_cny,
        ..Default::default()
    };
    let (mut min_sc, mut max_sc) = (state.soc_sc, state.soc_sc);
    let (mut min_bat, mut max_bat) = (state.soc_bat, state.soc_bat);
    let (mut empty, mut full) = (0.0, 0.0);
    // sized once: growing by doubling would copy the rows ~11 times on a long cycle
    let rows = if opts.record_trace {
        demand.steps.len()
    } else {
        0
    };
    let mut trace = Vec::with_capacity(rows);
    let mut outcomes = Vec::with_capacity(rows);
    let (mut e_dem, mut e_tr, mut e_rg, mut e_int, mut e_sc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut l_b, mut l_s, mut l_d, mut short, mut miss, mut fric) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut c_deg, mut c_ele, mut c_trac) = (0.0, 0.0, 0.0);
    let (v_lo, v_hi) = (plant.battery.v_cell_min, plant.battery.v_cell_max);
    let mut distance_m = 0.0;
    for (k, d) in demand.steps.iter().enumerate() {
        let obs = Observation {
            k,
            time_s: k as f64 * ts,
            p_d_w: d.p_d_w,
            soc_bat: state.soc_bat,
            soc_sc: state.soc_sc,
            v_sc_v: plant.sc.as_ref().map_or(0.0, |p| state.soc_sc * p.v_max),
            distance_m,
            trip_distance_m: trip_m,
        };
        let u = strategy.command(&obs, plant);
        let (o, limited) = plant.step_saturating(&state, u, d.p_d_w);
        observe(&o);
        let delivered = o.delivered_w();
        e_dem += delivered;
        e_tr += delivered.max(0.0);
        e_rg += (-delivered).max(0.0);
        e_int += o.p_bat_int_w + o.u_w;
        e_sc += o.u_w;
        l_b += o.loss_bat_w;
        l_s += o.loss_sc_w;
        l_d += o.loss_dcdc_w;
        short += o.shortfall_w;
        match o.window {
            BatteryWindow::Inside => {}
            BatteryWindow::Empty => {
                s.battery_empty_steps += 1;
                empty += o.window_w;
            }
            BatteryWindow::Full => {
                s.battery_full_steps += 1;
                full -= o.window_w;
            }
        }
        miss += d.trace_miss_w;
        fric += d.friction_w;
        c_deg += o.cost_deg_cny;
        c_ele += o.cost_ele_cny;
        c_trac += plant.cost.electricity_cny(delivered, ts);
        s.peak_demand_kw = s.peak_demand_kw.max(d.p_d_w / 1000.0);
        s.peak_battery_kw = s.peak_battery_kw.max(o.p_bat_w / 1000.0);
        s.over_limit_steps += usize::from(o.shortfall_w > 0.0);
        s.trace_miss_steps += usize::from(d.trace_miss_w > 0.0);
        s.sc_limited_steps += usize::from(limited.is_some());
        s.min_cell_terminal_v = s.min_cell_terminal_v.min(o.v_cell_terminal_v);
        s.max_cell_terminal_v = s.max_cell_terminal_v.max(o.v_cell_terminal_v);
        s.cell_voltage_violation_steps +=
            usize::from(o.v_cell_terminal_v < v_lo || o.v_cell_terminal_v > v_hi);
        if opts.record_trace {
            trace.push(TraceRow {
                k,
                time_s: obs.time_s,
                v_mean_kmh: d.v_mean_ms * 3.6,
                gear: d.gear,
                motor_torque_nm: d.torque_nm,
                motor_rpm: d.n_rpm,
                p_d_w: d.p_d_w,
                u_w: o.u_w,
                p_sc_w: o.p_sc_w,
                i_sc_a: o.i_sc_a,
                p_bat_w: o.p_bat_w,
                i_bat_a: o.i_bat_a,
                p_bat_int_w: o.p_bat_int_w,
                voc_v: o.voc_v,
                v_cell_terminal_v: o.v_cell_terminal_v,
                soc_bat: state.soc_bat,
                soc_sc: state.soc_sc,
                dq_loss: o.dq_loss,
                cost_deg_cny: o.cost_deg_cny,
                cost_ele_cny: o.cost_ele_cny,
                loss_bat_w: o.loss_bat_w,
                loss_sc_w: o.loss_sc_w,
                loss_dcdc_w: o.loss_dcdc_w,
                shortfall_w: o.shortfall_w,
                battery_window_w: o.window_w,
                trace_miss_w: d.trace_miss_w,
                friction_w: d.friction_w,
                flag_over_limit: o.shortfall_w > 0.0,
                flag_trace_miss: d.trace_miss_w > 0.0,
                flag_sc_limited: limited.map_or(String::new(), |l| format!("{l:?}")),
                flag_battery_window: match o.window {
                    BatteryWindow::Inside => String::new(),
                    w => format!("{w:?}"),
                },
            });
            outcomes.push(o);
        }
        state = plant.advance(&state, &o);
        min_sc = min_sc.min(state.soc_sc);
        max_sc = max_sc.max(state.soc_sc);
        min_bat = min_bat.min(state.soc_bat);
        max_bat = max_bat.max(state.soc_bat);
        distance_m += d.v_mean_ms * ts;
    }
    let kwh = |x: f64| x * ts / 3.6e6;
    s.energy_demand_kwh = kwh(e_dem);
    s.energy_traction_kwh = kwh(e_tr);
    s.energy_regen_kwh = kwh(e_rg);
    s.energy_internal_kwh = kwh(e_int);
    s.energy_sc_out_kwh = kwh(e_sc);
    s.loss_battery_kwh = kwh(l_b);
    s.loss_sc_kwh = kwh(l_s);
    s.loss_dcdc_kwh = kwh(l_d);
    s.shortfall_kwh = kwh(short);
    s.battery_empty_kwh = kwh(empty);
    s.battery_full_kwh = kwh(full);
    s.trace_miss_kwh = kwh(miss);
    s.friction_brake_kwh = kwh(fric);
    s.soc_bat_final = state.soc_bat;
    (s.min_soc_bat, s.max_soc_bat) = (min_bat, max_bat);
    if plant.sc.is_some() {
        s.final_soc_sc = Some(state.soc_sc);
        s.min_soc_sc = Some(min_sc);
        s.max_soc_sc = Some(max_sc);
    }
    s.sc_energy_change_cny = plant.sc_energy_change_cny(opts.soc_sc0, state.soc_sc);
    s.capacity_loss_pct = (state.q_loss - plant.aging.p.q_loss0) * 100.0;
    s.cost_cny = c_deg + c_ele;
    let per100 = |x: f64| {
        if s.distance_km > 0.0 {
            x / s.distance_km * 100.0
        } else {
            0.0
        }
    };
    s.cost_per_100km = per100(c_deg + c_ele);
    s.cost_traction_per_100km = per100(c_trac);
    s.cost_loss_per_100km = per100(c_ele - c_trac);
    s.cost_degradation_per_100km = per100(c_deg);
    s.flagged = s.over_limit_steps > 0
        || s.trace_miss_steps > 0
        || s.battery_empty_steps > 0
        || s.battery_full_steps > 0
        || s.cell_voltage_violation_steps > 0;
    if demand.steps.is_empty() {
        s.min_cell_terminal_v = f64::NAN;
        s.max_cell_terminal_v = f64::NAN;
    }
    RunResult {
        summary: s,
        trace,
        outcomes,
    }
}
