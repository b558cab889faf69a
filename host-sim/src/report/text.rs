//! Text renderers of the command results: what `hess` prints without `--json`. They live in the
//! library (not the CLI) so `reproduce`, tests and bindings print the same text.

use crate::dp;
use crate::sizing::sweep::{CandidateResult, ScenarioResult};
use std::fmt::Write as _;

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
    if !r.dp_feasible {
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
