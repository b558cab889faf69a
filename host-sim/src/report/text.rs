//! Text renderers of the command results: what `hess` prints without `--json`. They live in the
//! library (not the CLI) so `reproduce`, tests and bindings print the same text.

use crate::config::Preset;
use crate::cycle::synth::SynthReport;
use crate::dp;
use crate::ems::compare::Comparison;
use crate::ems::rules_file::RulesFile;
use crate::sim::calibrate::Fit;
use crate::sim::cycle_report::CycleReport;
use crate::sim::simulate::RunSummary;
use crate::sim::strategy::sil::SilStats;
use crate::sizing::sweep::{CandidateResult, ScenarioResult};
use crate::sizing::{Candidates, PackPhysicals};
use std::fmt::Write as _;

/// The first line of a run's text summary.
fn run_header(t: &mut String, s: &RunSummary) {
    let _ = writeln!(
        t,
        "{} on {} — {} (SC: {}, era {})",
        s.vehicle,
        s.cycle,
        s.strategy,
        s.sc.as_deref().unwrap_or("none"),
        s.era
    );
}

/// `hess simulate`: energies, losses, limits, SoC, capacity loss and the cost split.
pub fn run_text(s: &RunSummary) -> String {
    let mut t = String::new();
    run_header(&mut t, s);
    let _ = writeln!(
        t,
        "  distance             {:.3} km over {} s",
        s.distance_km, s.duration_s
    );
    let _ = writeln!(
        t,
        "  energy demand        {:.4} kWh (traction {:.4}, regen {:.4}); drawn from storage {:.4} kWh",
        s.energy_demand_kwh, s.energy_traction_kwh, s.energy_regen_kwh, s.energy_internal_kwh
    );
    let _ = writeln!(
        t,
        "  losses               battery {:.4} kWh, SC {:.4} kWh, DC/DC {:.4} kWh",
        s.loss_battery_kwh, s.loss_sc_kwh, s.loss_dcdc_kwh
    );
    let _ = writeln!(
        t,
        "  peak demand          {:.2} kW (battery {:.2} kW)",
        s.peak_demand_kw, s.peak_battery_kw
    );
    let _ = writeln!(
        t,
        "  pack-limit steps     {} (shortfall {:.5} kWh)",
        s.over_limit_steps, s.shortfall_kwh
    );
    let _ = writeln!(
        t,
        "  motor trace miss     {} steps ({:.5} kWh); friction braking {:.4} kWh",
        s.trace_miss_steps, s.trace_miss_kwh, s.friction_brake_kwh
    );
    let _ = writeln!(
        t,
        "  cell terminal V      min {:.4} V, max {:.4} V ({} steps outside the window)",
        s.min_cell_terminal_v, s.max_cell_terminal_v, s.cell_voltage_violation_steps
    );
    if let (Some(a0), Some(a1)) = (s.soc_sc_initial, s.final_soc_sc) {
        let _ = writeln!(
            t,
            "  SoC_sc               {a0:.4} → {a1:.4} (min {:.4}, max {:.4}); SC limited {} steps",
            s.min_soc_sc.unwrap_or(f64::NAN),
            s.max_soc_sc.unwrap_or(f64::NAN),
            s.sc_limited_steps
        );
    }
    let _ = writeln!(
        t,
        "  SoC_bat              {:.4} → {:.4} (min {:.4}, max {:.4})",
        s.soc_bat_initial, s.soc_bat_final, s.min_soc_bat, s.max_soc_bat
    );
    if s.battery_empty_steps + s.battery_full_steps > 0 {
        let _ = writeln!(
            t,
            "  battery SoC window   empty on {} steps ({:.5} kWh not delivered), full on {} steps ({:.5} kWh of regeneration refused)",
            s.battery_empty_steps, s.battery_empty_kwh, s.battery_full_steps, s.battery_full_kwh
        );
    }
    let _ = writeln!(t, "  capacity loss        {:.4e} %", s.capacity_loss_pct);
    let _ = writeln!(
        t,
        "  operation cost       {:.3} CNY/100 km = traction {:.3} + loss {:.3} + degradation {:.3}",
        s.cost_per_100km,
        s.cost_traction_per_100km,
        s.cost_loss_per_100km,
        s.cost_degradation_per_100km
    );
    if s.flagged {
        let _ = writeln!(
            t,
            "  FLAGGED: the demand was not fully met (pack limit, motor envelope, battery empty or full) or the cell voltage left its window; see the counts above"
        );
    }
    warning_lines(&mut t, &s.warnings);
    t
}

/// `hess sil`: the cost, the SC trajectory and the controller's own counters.
pub fn sil_text(s: &RunSummary, stats: &SilStats) -> String {
    let mut t = String::new();
    run_header(&mut t, s);
    let _ = writeln!(
        t,
        "  operation cost       {:.3} CNY/100 km over {:.3} km",
        s.cost_per_100km, s.distance_km
    );
    let _ = writeln!(
        t,
        "  SoC_sc               {:.4} → {:.4} (min {:.4}, max {:.4}); plant had to project {} commands",
        s.soc_sc_initial.unwrap_or(f64::NAN),
        s.final_soc_sc.unwrap_or(f64::NAN),
        s.min_soc_sc.unwrap_or(f64::NAN),
        s.max_soc_sc.unwrap_or(f64::NAN),
        s.sc_limited_steps
    );
    let _ = writeln!(
        t,
        "  controller           {} steps: {} faults, limits active: rating {}, SC current {}, SoC window {}",
        stats.steps,
        stats.fault_steps,
        stats.rating_limited_steps,
        stats.current_limited_steps,
        stats.soc_window_limited_steps
    );
    warning_lines(&mut t, &s.warnings);
    t
}

/// `hess presets list`: one line per built-in preset.
pub fn presets_list_text(presets: &[Preset]) -> String {
    let mut t = String::new();
    for p in presets {
        let _ = writeln!(
            t,
            "{:6} {} (default cycle {})",
            p.name, p.description, p.default_cycle
        );
    }
    t
}

/// `hess cycle list`: name and description of each built-in cycle.
pub fn cycle_list_text(cycles: &[(&str, &str)]) -> String {
    let mut t = String::new();
    for (n, d) in cycles {
        let _ = writeln!(t, "{n:15} {d}");
    }
    t
}

/// `hess cycle stats`.
pub fn cycle_stats_text(r: &CycleReport) -> String {
    let s = &r.stats;
    format!(
        "{}: {} s, {:.3} km, max {:.2} km/h, mean {:.2} km/h, stopped {} s, f_c {:.2} mHz ({} battery-only P_d)\n",
        r.cycle, s.duration_s, s.distance_km, s.max_speed_kmh, s.mean_speed_kmh, s.stop_time_s, r.f_c_mhz, r.f_c_vehicle
    )
}

/// `hess cycle synth --out FILE`: where the cycle went and its statistics beside the sources'.
pub fn synth_text(r: &SynthReport) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "wrote {} ({}, like {})",
        r.out.as_deref().unwrap_or("standard output"),
        r.name,
        r.sources.join(",")
    );
    let _ = writeln!(t, "{:<24} {:>12} {:>12}", "", "synthesized", "sources");
    let (a, b) = (&r.stats, &r.source_stats);
    let rows: [(&str, f64, f64, usize); 8] = [
        ("duration s", a.duration_s, b.duration_s, 0),
        ("distance km", a.distance_km, b.distance_km, 3),
        ("mean speed km/h", a.mean_speed_kmh, b.mean_speed_kmh, 2),
        ("max speed km/h", a.max_speed_kmh, b.max_speed_kmh, 2),
        (
            "stop time %",
            100.0 * a.stop_fraction,
            100.0 * b.stop_fraction,
            2,
        ),
        ("longest stop s", a.longest_stop_s, b.longest_stop_s, 0),
        ("RMS accel m/s²", a.rms_accel_ms2, b.rms_accel_ms2, 3),
        ("max accel/decel m/s²", a.max_accel_ms2, b.max_accel_ms2, 3),
    ];
    for (label, x, y, p) in rows {
        let _ = writeln!(t, "{label:<24} {x:>12.p$} {y:>12.p$}");
    }
    let _ = writeln!(
        t,
        "{:<24} {:>12.3} {:>12.3}",
        "", -a.max_decel_ms2, -b.max_decel_ms2
    );
    t
}

/// `hess sizing candidates`.
pub fn candidates_text(c: &Candidates) -> String {
    let listed: Vec<String> = c
        .np_max
        .iter()
        .map(|(ns, np)| format!("{ns}s:{np}"))
        .collect();
    format!(
        "{}: Ns in [{}, {}], {} candidates\nNp,max per Ns: {}\n",
        c.vehicle,
        c.ns_min,
        c.ns_max,
        c.count,
        listed.join(" ")
    )
}

/// `hess sizing pack`.
pub fn pack_text(ph: &PackPhysicals) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{} {} ({} cells){}",
        ph.vehicle,
        ph.sc,
        ph.cells,
        if ph.within_ns_range && ph.within_np_max {
            ""
        } else {
            " — NOT a feasible candidate of MODEL.md §9"
        }
    );
    let _ = writeln!(t, "  voltage      {:.2} … {:.2} V", ph.v_min_v, ph.v_max_v);
    let _ = writeln!(
        t,
        "  capacitance  {:.3} F, resistance {:.4} Ω",
        ph.capacitance_f, ph.r_ohm
    );
    let _ = writeln!(
        t,
        "  energy       {:.4} kWh (stored, 3.3 Wh/cell)",
        ph.stored_energy_kwh
    );
    let _ = writeln!(
        t,
        "  mass         {:.2} kg ({:.1} % of the battery's {:.1} kg)",
        ph.mass_kg, ph.mass_ratio_pct, ph.battery_mass_kg
    );
    let _ = writeln!(
        t,
        "  volume       {:.4} m³ ({:.1} % of the battery's {:.4} m³)",
        ph.volume_m3, ph.volume_ratio_pct, ph.battery_volume_m3
    );
    for e in &ph.cost {
        let _ = writeln!(
            t,
            "  cost {:6}  {:.0} CNY ({:.2} % of the battery asset value)",
            e.era, e.sc_cost_cny, e.sc_cost_ratio_pct
        );
    }
    t
}

/// `hess calibrate`.
pub fn calibrate_text(f: &Fit) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "Q_ref: default {} → fitted {:.6} (rms relative error {:.3} %)",
        f.q_ref_default, f.q_ref_fit, f.rms_rel_error_pct
    );
    for r in &f.rows {
        let _ = writeln!(
            t,
            "  {:6} {:15} target {:8.3}  default {:8.3}  fitted {:8.3} ({:+.2} %)",
            r.vehicle, r.cycle, r.target, r.at_default, r.at_fit, r.diff_pct_at_fit
        );
    }
    let _ = writeln!(
        t,
        "To use it: put `q_ref = {:.6}` under `[aging]` in a preset file (MODEL.md §15: not a default).",
        f.q_ref_fit
    );
    t
}

/// Human-readable summary of sweeps (`hess size`).
pub fn size_text(results: &[ScenarioResult]) -> String {
    let mut t = String::new();
    for r in results {
        let _ = writeln!(
            t,
            "{} ({} on {}, era {}): {} candidates ({} computed now, {} resumed) in {}",
            r.label,
            r.vehicle,
            r.cycle,
            r.era,
            r.candidates_total,
            r.computed_now,
            r.resumed,
            r.dir
        );
        let _ = writeln!(
            t,
            "  battery-only (no SC): capacity loss {:.4e} %, cost {:.3} CNY/100 km",
            r.battery_only.capacity_loss_pct, r.battery_only.cost_per_100km
        );
        let line = |t: &mut String, what: &str, c: &CandidateResult| {
            let per: Vec<String> = c
                .per_soc0
                .iter()
                .map(|s| {
                    format!(
                        "{:.2}: loss {:.4e} % ({:+.1} %), {:.3} CNY/100km ({:+.1} %)",
                        s.soc_sc0,
                        s.capacity_loss_pct,
                        -s.capacity_loss_reduction_pct,
                        s.cost_per_100km,
                        -s.cost_reduction_pct
                    )
                })
                .collect();
            let _ = writeln!(
                t,
                "  {what:9} {} ({} cells, {:.1} kg, {:.3} m³, SC {:.0} CNY): {}",
                c.sc,
                c.cells,
                c.mass_kg,
                c.volume_m3,
                c.sc_cost_cny,
                per.join("; ")
            );
        };
        match &r.selected_candidate {
            Some(c) => line(&mut t, "selected", c),
            None => {
                let _ = writeln!(t, "  selected  none (no feasible candidate)");
            }
        }
        if let Some(c) = &r.paper_candidate {
            line(&mut t, "paper", c);
        }
        let _ = writeln!(
            t,
            "  rule {}; Pareto front: {} candidates",
            r.rule,
            r.pareto.len()
        );
    }
    t
}

/// Sorted step indices as ranges, e.g. `3–5, 9, 12–13` ("none" if empty).
pub fn step_ranges(steps: &[usize]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < steps.len() {
        let mut j = i;
        while j + 1 < steps.len() && steps[j + 1] == steps[j] + 1 {
            j += 1;
        }
        parts.push(if j == i {
            steps[i].to_string()
        } else {
            format!("{}–{}", steps[i], steps[j])
        });
        i = j + 1;
    }
    if parts.is_empty() {
        "none".into()
    } else {
        parts.join(", ")
    }
}

/// Human-readable `hess dp` summary.
pub fn dp_text(r: &dp::DpReport) -> String {
    let s = &r.summary;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{} on {} — DP (SC {}, era {}, kernel {})",
        s.vehicle,
        s.cycle,
        s.sc.as_deref().unwrap_or("none"),
        s.era,
        r.kernel
    );
    let _ = writeln!(
        t,
        "  SoC_sc               {:.4} → {:.6} (min {:.4}, max {:.4})",
        s.soc_sc_initial.unwrap_or(f64::NAN),
        s.final_soc_sc.unwrap_or(f64::NAN),
        s.min_soc_sc.unwrap_or(f64::NAN),
        s.max_soc_sc.unwrap_or(f64::NAN)
    );
    let _ = writeln!(
        t,
        "  capacity loss        {:.4e} % (battery-only {:.4e} %, reduction {:.2} %)",
        s.capacity_loss_pct, r.battery_only_capacity_loss_pct, r.capacity_loss_reduction_pct
    );
    let _ = writeln!(
        t,
        "  operation cost       {:.3} CNY/100 km (battery-only {:.3}, reduction {:.2} %) = traction {:.3} + loss {:.3} + degradation {:.3}",
        s.cost_per_100km,
        r.battery_only_cost_per_100km,
        r.cost_reduction_pct,
        s.cost_traction_per_100km,
        s.cost_loss_per_100km,
        s.cost_degradation_per_100km
    );
    let _ = writeln!(
        t,
        "  DP model cost        {:.6} CNY (cost-to-go at SoC_sc0 {:.6}); re-simulated {:.6} CNY ({:+.2e} relative)",
        r.dp_model_cost_cny, r.dp_value_cny, s.cost_cny, r.resim_vs_model_rel
    );
    let _ = writeln!(
        t,
        "  SC energy change     {:+.5} CNY (price_ele·(E_sc,N − E_sc,0))",
        s.sc_energy_change_cny
    );
    if r.shortfall_mode && r.unserved_steps.is_empty() {
        let _ = writeln!(
            t,
            "  shortfall mode       every step served (solved with unserved power allowed and priced, MODEL.md §10)"
        );
    } else if r.shortfall_mode {
        let _ = writeln!(
            t,
            "  SHORTFALL            the power limits cannot be met: the DP leaves {:.5} kWh unserved on {} steps (k = {}), penalty {:.5} CNY in the cost-to-go; re-simulated {:.5} kWh on {} steps (k = {})",
            r.unserved_energy_kwh,
            r.unserved_steps.len(),
            step_ranges(&r.unserved_steps),
            r.unserved_penalty_cny,
            s.shortfall_kwh,
            r.resim_unserved_steps.len(),
            step_ranges(&r.resim_unserved_steps)
        );
    }
    let window_left = s.battery_empty_steps + s.battery_full_steps + r.reference_window_steps > 0;
    if !r.dp_feasible && (window_left || !r.shortfall_mode) {
        let _ = writeln!(
            t,
            "  INFEASIBLE: SoC_bat leaves its window (MODEL.md §4): battery empty on {} steps ({:.5} kWh not given), full on {} steps ({:.5} kWh not taken) in the re-simulation; {} steps in the battery-only run that gives the DP its V_oc(k)",
            s.battery_empty_steps,
            s.battery_empty_kwh,
            s.battery_full_steps,
            s.battery_full_kwh,
            r.reference_window_steps
        );
    }
    if s.flagged {
        let _ = writeln!(
            t,
            "  FLAGGED: pack-limit steps {}, trace-miss steps {}, battery empty/full steps {}/{}, cell voltage outside the window on {} steps",
            s.over_limit_steps,
            s.trace_miss_steps,
            s.battery_empty_steps,
            s.battery_full_steps,
            s.cell_voltage_violation_steps
        );
    }
    t
}

/// `hess compare`: one line per strategy, the battery-only reference and the DP gap.
pub fn compare_text(c: &Comparison) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{} on {} — SC {}, era {}, SoC_sc,0 {}, {:.3} km; CNY/100 km; reductions against the battery-only vehicle without SC",
        c.vehicle, c.cycle, c.sc, c.era, c.soc_sc0, c.distance_km
    );
    let w = c
        .rows
        .iter()
        .map(|r| r.strategy.chars().count())
        .max()
        .unwrap_or(0)
        .max(8);
    let _ = writeln!(
        t,
        "  {:w$} {:>9} {:>9} {:>8} {:>9} {:>8} {:>11} {:>8} {:>8} {:>8} {:>9} {:>8}",
        "strategy",
        "cost",
        "traction",
        "loss",
        "degrad.",
        "SoC_sc,N",
        "Q_loss %",
        "Q red.%",
        "cost r.%",
        "DP gap%",
        "projected",
        "time s"
    );
    let opt = |x: Option<f64>, prec: usize| x.map_or("-".to_string(), |v| format!("{v:.prec$}"));
    for r in &c.rows {
        let _ = writeln!(
            t,
            "  {:w$} {:>9.3} {:>9.3} {:>8.3} {:>9.3} {:>8} {:>11.4e} {:>8.1} {:>8.1} {:>8} {:>9} {:>8.3}",
            r.strategy,
            r.cost_per_100km,
            r.cost_traction_per_100km,
            r.cost_loss_per_100km,
            r.cost_degradation_per_100km,
            opt(r.final_soc_sc, 4),
            r.capacity_loss_pct,
            r.capacity_loss_reduction_pct,
            r.cost_reduction_pct,
            opt(r.gap_to_dp_pct, 1),
            r.projected_steps,
            r.run_time_s
        );
        if let (Some(f), Some(a), Some(b), Some(s), Some(sl)) = (
            r.controller_fault_steps,
            r.limiter_rating_steps,
            r.limiter_current_steps,
            r.limiter_soc_window_steps,
            r.limiter_slew_steps,
        ) {
            let _ = writeln!(
                t,
                "  {:w$} controller: {f} fault steps; limits active: rating {a}, SC current {b}, SoC window {s}, slew {sl}",
                ""
            );
        }
        if let (Some(e), Some(i), Some(m), Some(x)) = (
            r.mpc_extended_steps,
            r.mpc_infeasible_steps,
            r.mpc_solve_mean_ms,
            r.mpc_solve_max_ms,
        ) {
            let _ = writeln!(
                t,
                "  {:w$} MPC: solve {m:.3} ms per step (max {x:.3}); horizon extended on {e} steps, no feasible command on {i}",
                ""
            );
        }
    }
    if c.dp_cost_per_100km.is_none() {
        let _ = writeln!(
            t,
            "  (no feasible DP trajectory from this SoC_sc,0: no gap to DP)"
        );
    }
    warning_lines(&mut t, &c.warnings);
    t
}

/// One `warning:` line per warning of a run, made terminal-safe (a warning quotes a blob's
/// provenance, free text from whoever wrote the blob).
fn warning_lines(t: &mut String, warnings: &[String]) {
    for w in warnings {
        let _ = writeln!(t, "warning: {}", crate::io::weights::terminal_safe(w));
    }
}

/// `hess rules extract` / `hess rules show`: the rule table, one line per P_d band.
pub fn rules_text(r: &RulesFile) -> String {
    // the file's strings as inert text (a `\x1b[2J` in `source.vehicle` must not clear the screen)
    let esc = |x: &str| crate::io::clip(x, crate::io::text::MAX_QUOTED_CHARS);
    let (s, tb) = (&r.source, &r.table);
    let mut t = String::new();
    let _ = writeln!(
        t,
        "rules of {} on {} (SC {}, era {}): {} DP samples from SoC_sc,0 {:?}",
        esc(&s.vehicle),
        esc(&s.cycle),
        esc(&s.sc),
        esc(&s.era),
        s.samples,
        s.soc_sc0
    );
    let _ = writeln!(
        t,
        "  u [kW] = offset + slope·P_d per cell (P_d clamped to the cell's fitted range); columns: SoC_sc bands"
    );
    let _ = write!(t, "  {:>22}", "P_d band [kW]");
    for j in 0..tb.n_soc() {
        let _ = write!(
            t,
            " | {:^19}",
            format!("{:.2}–{:.2}", tb.soc_edges[j], tb.soc_edges[j + 1])
        );
    }
    let _ = writeln!(t);
    for i in 0..tb.n_p_d() {
        let _ = write!(
            t,
            "  {:>22}",
            format!("[{:.1}, {:.1})", tb.p_d_edges_kw[i], tb.p_d_edges_kw[i + 1])
        );
        for j in 0..tb.n_soc() {
            let _ = write!(
                t,
                " | {:>8.2} {:+.3}·P{}",
                tb.offset_kw[i][j],
                tb.slope[i][j],
                if tb.samples[i][j] == 0 { "*" } else { " " }
            );
        }
        let _ = writeln!(t);
    }
    let _ = writeln!(t, "  (* no samples: copied from the nearest SoC band)");
    t
}

/// `hess feasibility`: one line per scenario and era (scores with raw ratios, payback, verdict),
/// the EMS of each scenario, and the paper's conclusions checked.
pub fn feasibility_text(rep: &crate::feasibility::FeasibilityReport) -> String {
    let th = &rep.thresholds;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "Feasibility (MODEL.md §12): score (raw %) per dimension; each era re-solved by the DP. Verdict: cost reduction against {:.0} ± {:.0} %, SC cost / mass / placement against veto {:.0} / marginal {:.0} points; payback against a {:.0}–{:.0}-year life.",
        th.commercial_threshold_pct,
        th.marginal_band_pct,
        th.veto_score,
        th.marginal_score,
        th.vehicle_life_years[0],
        th.vehicle_life_years[1]
    );
    let w = rep
        .rows
        .iter()
        .map(|r| r.label.chars().count())
        .max()
        .unwrap_or(0)
        .max(8);
    let _ = writeln!(
        t,
        "  {:w$} {:>5} {:>7} {:>6} {:>13} {:>13} {:>13} {:>13} {:>13} {:>11}  verdict (deciding)",
        "scenario",
        "era",
        "SC",
        "EMS",
        "degradation",
        "cost",
        "SC cost",
        "mass",
        "placement",
        "payback a"
    );
    let cell = |s: f64, x: f64| format!("{s:>3.0} ({x:>6.2})");
    for r in &rep.rows {
        let _ = writeln!(
            t,
            "  {:w$} {:>5} {:>7} {:>6} {:>13} {:>13} {:>13} {:>13} {:>13} {:>11}  {} ({})",
            r.label,
            r.era,
            r.sc,
            r.ems,
            cell(r.score_degradation, r.degradation_reduction_pct),
            cell(r.score_cost, r.cost_reduction_pct),
            cell(r.score_sc_cost, r.sc_cost_ratio_pct),
            cell(r.score_mass, r.mass_ratio_pct),
            cell(r.score_placement, r.volume_ratio_pct),
            r.payback_years.map_or("never".to_string(), |y| format!(
                "{y:.1} {}",
                match r.payback_life_fit {
                    crate::feasibility::payback::LifeFit::Inside => "in",
                    crate::feasibility::payback::LifeFit::WithinRange => "~",
                    _ => "out",
                }
            )),
            r.verdict.label(),
            r.deciding_dimension
        );
    }
    let mut notes: Vec<String> = Vec::new();
    for r in &rep.rows {
        let n = format!("  {}: {}", r.label, r.ems_note);
        if !notes.contains(&n) {
            notes.push(n);
        }
    }
    let _ = writeln!(t, "EMS:\n{}", notes.join("\n"));
    if !rep.claims.is_empty() {
        let _ = writeln!(t, "The paper's conclusions against ours:");
        for c in &rep.claims {
            let v = match c.agreement {
                Some(crate::feasibility::recommend::Agreement::Agrees) => "agrees".to_string(),
                Some(a) => a.label().to_uppercase(),
                None => "not evaluated".into(),
            };
            let _ = writeln!(
                t,
                "  [{v}] {}: {}\n    ours: {}",
                c.id, c.paper_says, c.ours
            );
            if !c.reason.is_empty() {
                let why = if c.agrees == Some(true) {
                    "note"
                } else {
                    "why"
                };
                let _ = writeln!(t, "    {why}: {}", c.reason);
            }
        }
    }
    for m in &rep.breakeven {
        let s = m
            .eras
            .iter()
            .map(|e| format!("{} {:+.1} %", e.era, e.net_reduction_pct))
            .collect::<Vec<_>>()
            .join(", ");
        let _ = writeln!(
            t,
            "Break-even {} (SC {}): net of the SC over {:.0} km: {s}",
            m.label, m.sc, m.life_km
        );
    }
    let _ = writeln!(t, "({:.1} s)", rep.run_time_s);
    warning_lines(&mut t, &rep.warnings);
    t
}
