//! The feasibility analysis' tables (Markdown + CSV + JSON) and figures (MODEL.md §12), written by
//! `hess feasibility --out DIR` and by `hess reproduce`.

use super::feasibility_figures as figs;
use crate::feasibility::recommend::ClaimCheck;
use crate::feasibility::{FeasibilityReport, Row};
use crate::io::atomic::{csv_string, write_atomic};
use anyhow::Result;
use std::fmt::Write as _;
use std::path::Path;

fn opt(x: Option<f64>, prec: usize) -> String {
    x.map_or("–".to_string(), |v| format!("{v:.prec$}"))
}

fn stand_in(r: &Row) -> &'static str {
    if r.stand_in {
        " (stand-in)"
    } else {
        ""
    }
}

/// The scores with their raw ratios, one row per scenario and era.
pub fn scores_markdown(rep: &FeasibilityReport) -> String {
    let th = &rep.thresholds;
    let mut md = format!(
        "## Feasibility scores per scenario and era (MODEL.md §12)\n\n\
         Each era re-solved by the DP; scores 0–100 with the raw ratio in brackets. Reductions \
         against the battery-only vehicle without SC mass, SoC_sc,0 = `dp.soc_final`. Verdict: \
         operation-cost reduction against {:.0} ± {:.0} %, the SC cost, mass and placement scores \
         against veto {:.0} / marginal {:.0} points (`feasibility.*`). *Stand-in* marks a cycle \
         that replaces the paper's trace (MODEL.md §14).\n\n\
         | scenario | era | SC | EMS | degradation | cost | SC cost | mass | placement | mean | verdict (deciding) |\n\
         |---|---|---|---|---:|---:|---:|---:|---:|---:|---|\n",
        th.commercial_threshold_pct, th.marginal_band_pct, th.veto_score, th.marginal_score
    );
    for r in &rep.rows {
        let _ = writeln!(
            md,
            "| {}{} | {} | {} | {} | {:.0} ({:.1} %) | {:.0} ({:.1} %) | {:.0} ({:.2} %) | {:.0} ({:.1} %) | {:.0} ({:.1} %) | {:.0} | {} ({}) |",
            r.label,
            stand_in(r),
            r.era,
            r.sc,
            r.ems,
            r.score_degradation,
            r.degradation_reduction_pct,
            r.score_cost,
            r.cost_reduction_pct,
            r.score_sc_cost,
            r.sc_cost_ratio_pct,
            r.score_mass,
            r.mass_ratio_pct,
            r.score_placement,
            r.volume_ratio_pct,
            r.score_mean,
            r.verdict.label(),
            r.deciding_dimension
        );
    }
    let mut notes: Vec<String> = Vec::new();
    for r in &rep.rows {
        let n = format!("{}: {}", r.label, r.ems_note);
        if !notes.contains(&n) {
            notes.push(n);
        }
    }
    let _ = write!(md, "\nEMS per scenario: {}.\n", notes.join("; "));
    md
}

/// Payback and placement: the saving, when it repays the SC pack, and the installed SC + DC/DC
/// against the cargo space.
pub fn payback_markdown(rep: &FeasibilityReport) -> String {
    let life = rep.thresholds.vehicle_life_years;
    let mut md = format!(
        "## Payback of the SC pack and its placement (MODEL.md §12, ours)\n\n\
         The SC initial cost over the operation-cost saving (battery-only − HESS), at the vehicle's \
         annual mileage (`vehicle.annual_km`), judged against a {:.0}–{:.0}-year life \
         (`feasibility.vehicle_life_years`). Installed = SC pack + DC/DC module (`dcdc.module_kg`, \
         `dcdc.module_m3`); cargo share = installed volume / the smallest and largest cargo space \
         (`vehicle.cargo_m3`).\n\n\
         | scenario | era | SC cost CNY | saving CNY/100 km | payback km | km/a | payback years | in life | installed kg | installed m³ | cargo share % |\n\
         |---|---|---:|---:|---:|---:|---:|---|---:|---:|---:|\n",
        life[0], life[1]
    );
    for r in &rep.rows {
        let share = match (r.cargo_share_pct, r.cargo_share_best_pct) {
            (Some(a), Some(b)) if (a - b).abs() > 0.05 => format!("{b:.0}–{a:.0}"),
            (Some(a), _) => format!("{a:.0}"),
            _ => "–".into(),
        };
        let _ = writeln!(
            md,
            "| {}{} | {} | {:.0} | {:.2} | {} | {:.0} | {} | {} | {:.0} | {:.3} | {} |",
            r.label,
            stand_in(r),
            r.era,
            r.sc_cost_cny,
            r.saving_cny_per_100km,
            opt(r.payback_km, 0),
            r.annual_km,
            opt(r.payback_years, 1),
            r.payback_life_fit.label(),
            r.installed_mass_kg,
            r.installed_volume_m3,
            share
        );
    }
    md
}

/// The recommendations: scenario × era verdicts with the deciding dimension, then the paper's
/// conclusions checked (all generated from the rows).
pub fn recommendations_markdown(rep: &FeasibilityReport) -> String {
    let mut eras: Vec<&str> = Vec::new();
    let mut labels: Vec<&str> = Vec::new();
    for r in &rep.rows {
        if !eras.contains(&r.era.as_str()) {
            eras.push(&r.era);
        }
        if !labels.contains(&r.label.as_str()) {
            labels.push(&r.label);
        }
    }
    let mut md = String::from(
        "## Recommendations (generated from the scores and thresholds, MODEL.md §12)\n\n\
         Verdict per scenario and era with the deciding dimension (for *feasible*: the weakest \
         one); the reason of each is the `decision_reason` column of the CSV.\n\n| scenario |",
    );
    for e in &eras {
        let _ = write!(md, " {e} |");
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(eras.len()));
    md.push('\n');
    for l in &labels {
        let _ = write!(md, "| {l} |");
        for e in &eras {
            let cell = rep
                .rows
                .iter()
                .find(|r| r.label == *l && r.era == *e)
                .map_or("–".to_string(), |r| {
                    format!("**{}** ({})", r.verdict.label(), r.deciding_dimension)
                });
            let _ = write!(md, " {cell} |");
        }
        md.push('\n');
    }
    md.push_str("\n### Our conclusions against the paper's\n\n");
    for c in &rep.claims {
        md.push_str(&claim_markdown(c));
    }
    md
}

fn claim_markdown(c: &ClaimCheck) -> String {
    let verdict = match c.agreement {
        Some(a) => format!("**{}**", a.label()),
        None => "**not evaluated**".into(),
    };
    let mut s = format!(
        "- {verdict} — paper: {}.\n  Ours: {}.\n",
        c.paper_says, c.ours
    );
    if !c.reason.is_empty() {
        let why = if c.agrees == Some(true) {
            "Note"
        } else {
            "Why"
        };
        let _ = writeln!(s, "  {why}: {}", c.reason);
    }
    s
}

/// Ours beside the paper's published numbers (2026).
pub fn paper_markdown(rep: &FeasibilityReport) -> String {
    let mut md = String::from(
        "## Feasibility inputs and scores beside the paper's (2026 prices)\n\n\
         The paper prints no score values (Figs. 12–13 are drawings); its reductions, ratios and \
         f_c are in the text and Tables 4 and tab_comp, and the paper-derived scores apply the \
         §12 formula to those numbers. Diff = ours − paper.\n\n\
         | scenario | quantity | ours | paper | diff | source |\n|---|---|---:|---:|---:|---|\n",
    );
    for p in &rep.paper_comparison {
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} | {:.2} | {:+.2} | {} |",
            p.scenario, p.quantity, p.ours, p.paper, p.diff, p.note
        );
    }
    md
}

/// Write every table and figure of `rep` under `out`; returns the file names written.
pub fn write(rep: &FeasibilityReport, out: &Path) -> Result<Vec<String>> {
    let mut files = Vec::new();
    let mut put = |name: &str, text: String| -> Result<()> {
        write_atomic(&out.join(name), text.as_bytes())?;
        files.push(name.to_string());
        Ok(())
    };
    put("feasibility.json", serde_json::to_string_pretty(rep)?)?;
    put("feasibility.csv", csv_string(&rep.rows)?)?;
    put("feasibility_scores.md", scores_markdown(rep))?;
    put("feasibility_payback.md", payback_markdown(rep))?;
    put(
        "feasibility_recommendations.md",
        recommendations_markdown(rep),
    )?;
    put("feasibility_claims.csv", csv_string(&rep.claims)?)?;
    put("feasibility_paper.md", paper_markdown(rep))?;
    put("feasibility_paper.csv", csv_string(&rep.paper_comparison)?)?;
    let th = rep.thresholds.commercial_threshold_pct;
    figs::fig12(&rep.rows, &out.join("fig12_radar.svg"))?;
    files.push("fig12_radar.svg".into());
    figs::fig13(&rep.rows, th, &out.join("fig13_bubble.svg"))?;
    files.push("fig13_bubble.svg".into());
    if let Some(first) = rep.rows.first() {
        figs::fig14(&rep.rows, &first.era, &out.join("fig14_fc.svg"))?;
        files.push("fig14_fc.svg".into());
    }
    for m in &rep.breakeven {
        let name = format!("breakeven_{}.svg", m.vehicle);
        figs::breakeven(m, &out.join(&name))?;
        files.push(name);
    }
    Ok(files)
}

/// The tables of the analysis at the sweep's selected sizes (no figures: those are of the
/// paper's sizes); returns the file names written.
pub fn write_selected(rep: &FeasibilityReport, out: &Path) -> Result<Vec<String>> {
    let mut files = Vec::new();
    for (name, text) in [
        ("feasibility_selected.csv", csv_string(&rep.rows)?),
        (
            "feasibility_selected_scores.md",
            scores_markdown(rep).replacen(
                "## Feasibility scores per scenario and era (MODEL.md §12)",
                "## Feasibility scores at the sizes the sweep selected (MODEL.md §12)",
                1,
            ),
        ),
        (
            "feasibility_selected_recommendations.md",
            recommendations_markdown(rep).replacen(
                "## Recommendations (generated",
                "## Recommendations at the sizes the sweep selected (generated",
                1,
            ),
        ),
    ] {
        write_atomic(&out.join(name), text.as_bytes())?;
        files.push(name.to_string());
    }
    Ok(files)
}
