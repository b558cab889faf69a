//! `hess reproduce`: the paper's tables recomputed, with the paper's value beside ours.

pub mod feasibility;
pub mod feasibility_figures;
pub mod figures;
pub mod html;
pub mod policies;
pub mod readme;
pub mod sensitivity;
pub mod study;
pub mod style;
pub mod tables;
pub mod text;

use crate::config::Preset;
use crate::cycle::Cycle;
use crate::io::atomic::{csv_string, write_atomic};
use crate::io::policies::PolicySet;
use crate::paper;
use crate::sim::scenario::Scenario;
use crate::sim::strategy::BatteryOnly;

use crate::sizing::pack_physicals;
use crate::sizing::sweep::process_cpu_s;
use anyhow::Result;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// One row of the Table 4 comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Table4Row {
    pub vehicle: String,
    pub sc: String,
    pub quantity: String,
    pub ours: f64,
    pub paper: f64,
    pub diff_pct: f64,
}

/// Paper Table 4 pack physicals for the paper's chosen sizes, recomputed from MODEL.md §5, §9.
pub fn table4() -> Result<Vec<Table4Row>> {
    let mut rows = Vec::new();
    for (veh, sc, vmax, vmin, c, e, m, vol, mr, vr) in paper::TABLE4 {
        let p = Preset::load(veh)?;
        let ph = pack_physicals(&p, sc.parse()?);
        for (q, ours, paper) in [
            ("V_sc,max [V]", ph.v_max_v, vmax),
            ("V_sc,min [V]", ph.v_min_v, vmin),
            ("C_sc [F]", ph.capacitance_f, c),
            ("E_sc [kWh]", ph.stored_energy_kwh, e),
            ("m_sc [kg]", ph.mass_kg, m),
            ("Vol_sc [m3]", ph.volume_m3, vol),
            ("m_sc/m_bat [%]", ph.mass_ratio_pct, mr),
            ("Vol_sc/Vol_bat [%]", ph.volume_ratio_pct, vr),
        ] {
            rows.push(Table4Row {
                vehicle: veh.into(),
                sc: sc.into(),
                quantity: q.into(),
                ours,
                paper,
                diff_pct: paper::diff_pct(ours, paper),
            });
        }
    }
    Ok(rows)
}

/// One row of the battery-only table of the six scenarios.
#[derive(Debug, Clone, Serialize)]
pub struct BatteryOnlyRow {
    pub scenario: String,
    pub vehicle: String,
    pub cycle: String,
    pub paper_cycle: String,
    pub stand_in: bool,
    pub distance_km: f64,
    pub energy_demand_kwh: f64,
    pub peak_demand_kw: f64,
    pub over_limit_steps: usize,
    pub trace_miss_steps: usize,
    pub capacity_loss_pct: f64,
    pub cost_traction_per_100km: f64,
    pub cost_loss_per_100km: f64,
    pub cost_degradation_per_100km: f64,
    pub cost_per_100km: f64,
    pub paper_cost_per_100km: f64,
    pub diff_pct: f64,
}

/// Battery-only runs of the paper's six scenarios (paper Table tab_comp, first row).
pub fn battery_only_table() -> Result<Vec<BatteryOnlyRow>> {
    paper::SCENARIOS
        .iter()
        .map(|sc| {
            let p = Preset::load(sc.vehicle)?;
            let c = Cycle::builtin(sc.cycle)?;
            let s = Scenario::new(&p, &c, None, None)?
                .run(&mut BatteryOnly, 0.0, false)
                .summary;
            Ok(BatteryOnlyRow {
                scenario: sc.label.into(),
                vehicle: sc.vehicle.into(),
                cycle: sc.cycle.into(),
                paper_cycle: sc.paper_cycle.into(),
                stand_in: sc.stand_in,
                distance_km: s.distance_km,
                energy_demand_kwh: s.energy_demand_kwh,
                peak_demand_kw: s.peak_demand_kw,
                over_limit_steps: s.over_limit_steps,
                trace_miss_steps: s.trace_miss_steps,
                capacity_loss_pct: s.capacity_loss_pct,
                cost_traction_per_100km: s.cost_traction_per_100km,
                cost_loss_per_100km: s.cost_loss_per_100km,
                cost_degradation_per_100km: s.cost_degradation_per_100km,
                cost_per_100km: s.cost_per_100km,
                paper_cost_per_100km: sc.battery_only_cost_per_100km,
                diff_pct: paper::diff_pct(s.cost_per_100km, sc.battery_only_cost_per_100km),
            })
        })
        .collect()
}

fn table4_markdown(rows: &[Table4Row]) -> String {
    let mut md = String::from(
        "## Paper Table 4: SC pack physicals of the paper's chosen sizes\n\n\
         Recomputed from MODEL.md §5 and §9 (the paper's sizes are its DP results; the physicals follow from them).\n\n\
         | vehicle | size | quantity | ours | paper | diff % |\n|---|---|---|---:|---:|---:|\n",
    );
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.4} | {} | {:+.2} |",
            r.vehicle, r.sc, r.quantity, r.ours, r.paper, r.diff_pct
        );
    }
    md
}

fn battery_only_markdown(rows: &[BatteryOnlyRow]) -> String {
    let mut md = String::from(
        "## Battery-only operation cost of the six scenarios (paper Table tab_comp, row Bat-only)\n\n\
         Costs in CNY/100 km, 2026 prices. *Stand-in* marks cycles that replace a trace the paper used but \
         which is not available (MODEL.md §14): its paper value is for a different cycle.\n\n\
         | scenario | our cycle | paper cycle | km | E_d kWh | peak kW | over-limit steps | trace-miss steps | Q_loss % | traction | loss | degradation | **ours** | paper | diff % |\n\
         |---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {}{} | {} | {:.3} | {:.3} | {:.1} | {} | {} | {:.3e} | {:.2} | {:.2} | {:.2} | **{:.2}** | {:.2} | {:+.1} |",
            r.scenario,
            r.cycle,
            if r.stand_in { " (stand-in)" } else { "" },
            r.paper_cycle,
            r.distance_km,
            r.energy_demand_kwh,
            r.peak_demand_kw,
            r.over_limit_steps,
            r.trace_miss_steps,
            r.capacity_loss_pct,
            r.cost_traction_per_100km,
            r.cost_loss_per_100km,
            r.cost_degradation_per_100km,
            r.cost_per_100km,
            r.paper_cost_per_100km,
            r.diff_pct
        );
    }
    md
}

/// Tables to write (name, text), and files already written.
type StrategyFiles = (Vec<(String, String)>, Vec<String>);

/// The strategy table tab_comp (DP, Rule and MPC ours beside the paper's) and Figs. 9–11. Returns
/// the tables to write (name, text) and the files already written under `out`: the rules files
/// the Rule rows run from, then the figures.
fn strategies(out: &Path, set: &PolicySet) -> Result<StrategyFiles> {
    let runs = tables::strategy_runs(out, set)?;
    let mut written: Vec<String> = Vec::new();
    for r in &runs {
        if !written.contains(&r.rules_file) {
            written.push(r.rules_file.clone());
        }
    }
    let rows = tables::tab_comp_rows(&runs);
    let mut texts = vec![
        ("strategies_tab_comp.csv".to_string(), csv_string(&rows)?),
        (
            "strategies_tab_comp.md".to_string(),
            tables::tab_comp_markdown(&rows),
        ),
    ];
    // the shipped specialists from other starts and frozen on the other cycles of their class
    // (their rows from 0.75 on their own cycle are tab_comp's)
    let specialists = crate::ems::general::specialist_rows(
        set,
        &crate::ems::general::GeneralOptions::specialists(),
    )?;
    if !specialists.is_empty() {
        texts.push((
            "policies_specialists.csv".to_string(),
            csv_string(&specialists)?,
        ));
        texts.push((
            "policies_specialists.md".to_string(),
            crate::ems::general::specialist_markdown(&specialists),
        ));
        texts.push((
            "policies_specialists_summary.md".to_string(),
            crate::ems::general::specialist_summary_markdown(&specialists),
        ));
    }
    // the general policies on their class's training, validation and test cycles
    let general = crate::ems::general::rows(set, &crate::ems::general::GeneralOptions::default())?;
    if !general.is_empty() {
        texts.push(("policies_general.csv".to_string(), csv_string(&general)?));
        texts.push((
            "policies_general.md".to_string(),
            crate::ems::general::markdown(&general),
        ));
        texts.push((
            "policies_general_summary.md".to_string(),
            crate::ems::general::summary_markdown(&general),
        ));
    }
    // Figs. 9–11 as the paper: battery-only, DRL-BC (the shipped policy's f32 row, flown by
    // tables::strategy_runs) and DP; Rule and MPC as lighter context lines. Where no DRL-BC
    // policy is shipped, MPC takes its place as the online strategy of Fig. 9.
    let mut fig10 = Vec::new();
    let mut fig11 = Vec::new();
    for r in &runs {
        let (s, c) = (r.scenario, &r.comparison);
        let drl = r
            .policies
            .iter()
            .find(|p| p.method == "DRL-BC")
            .map(|p| p.f32_row);
        // (label, comparison row, light)
        let mut shown: Vec<(&str, usize, bool)> = vec![("battery-only", 0, false)];
        if let Some(row) = drl {
            shown.push(("DRL-BC", row, false));
        }
        shown.extend([("DP", 1, false), ("Rule", 2, true), ("MPC", 3, true)]);
        let labelled = |&(label, row, light): &(&'static str, usize, bool)| figures::Labelled {
            label,
            trace: &c.runs[row].trace,
            light,
        };
        let title = format!("{} (SC {})", s.label, s.paper_sc);
        let name = format!("fig9_{}_{}.svg", s.vehicle, s.cycle);
        let online = match drl {
            Some(row) => ("DRL-BC", row, false),
            None => ("MPC", 3, false),
        };
        let soc_of: Vec<figures::Labelled> = shown
            .iter()
            .filter(|(l, _, _)| *l != "battery-only" && *l != "DP")
            .map(labelled)
            .collect();
        figures::fig9(
            &labelled(&online),
            &c.runs[1].trace,
            &soc_of,
            &title,
            &out.join(&name),
        )?;
        written.push(name);
        fig10.push((
            title.clone(),
            shown.iter().map(labelled).collect::<Vec<_>>(),
        ));
        fig11.push((
            title,
            shown
                .iter()
                .map(|&(label, row, _)| {
                    let q = &c.rows[row];
                    figures::CostBar {
                        label: if label == "battery-only" {
                            "Bat-only".into()
                        } else {
                            label.into()
                        },
                        traction: q.cost_traction_per_100km,
                        loss: q.cost_loss_per_100km,
                        degradation: q.cost_degradation_per_100km,
                    }
                })
                .collect(),
        ));
    }
    figures::fig10(&fig10, &out.join("fig10_capacity_loss.svg"))?;
    written.push("fig10_capacity_loss.svg".into());
    figures::fig11(&fig11, &out.join("fig11_cost_split.svg"))?;
    written.push("fig11_cost_split.svg".into());
    Ok((texts, written))
}

/// The feasibility analysis of `reproduce`: every era, the shipped DRL-BC policies where they
/// exist (else the DP), break-even maps only for the paper's sizes.
fn feasibility_options(breakeven: bool, policies: &PolicySet) -> crate::feasibility::Options {
    crate::feasibility::Options {
        era: None,
        ems: crate::feasibility::EmsChoice::Shipped(policies.clone()),
        // the shipped policies fly their own scenarios; one that does not is an error here
        foreign: crate::ems::ForeignPolicy::Refuse,
        breakeven,
    }
}

/// Files written by [`reproduce`].
#[derive(Debug, Clone, Serialize)]
pub struct ReproduceReport {
    pub out_dir: String,
    pub files: Vec<String>,
    /// Wall and CPU time per stage (also written to `timings.json`).
    pub timings: Timings,
}

/// One stage of [`reproduce`]: wall time and the CPU time of the whole process (every thread)
/// over the stage [s].
#[derive(Debug, Clone, Serialize)]
pub struct StageTime {
    pub stage: String,
    pub wall_s: f64,
    pub cpu_s: f64,
}

/// The stage times of one [`reproduce`] run, with the machine's load average around it (the
/// figures mean little without it on a shared machine). Written to `timings.json`; the only
/// output that differs between two runs on the same inputs besides the run times quoted in
/// `report.md`.
#[derive(Debug, Clone, Serialize)]
pub struct Timings {
    pub stages: Vec<StageTime>,
    pub total_wall_s: f64,
    pub total_cpu_s: f64,
    /// `/proc/loadavg` (1, 5 and 15 min) at the start and at the end; empty where unavailable.
    pub load_avg_start: Vec<f64>,
    pub load_avg_end: Vec<f64>,
    pub threads: usize,
    /// DP forward passes reused instead of solved again ([`crate::dp::solve_shared`]).
    pub dp_forward_passes_reused: u64,
}

/// The 1, 5 and 15 min load averages (empty where `/proc/loadavg` is unavailable).
fn load_avg() -> Vec<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| {
            s.split_whitespace()
                .take(3)
                .filter_map(|x| x.parse().ok())
                .collect()
        })
        .unwrap_or_default()
}

/// What the summary at the top of `report.md` is made of.
struct Summary<'a> {
    dp: &'a [tables::DpRow],
    claims: &'a [crate::feasibility::recommend::ClaimCheck],
    /// Sweep candidates (0: the sweep was skipped).
    candidates: usize,
    sensitivity_points: usize,
    eras: &'a [String],
}

/// The one-screen summary (issue 21, item 3): what was run on which inputs and stand-ins, the
/// headline numbers beside the paper's, and the paper's conclusions as the rules of
/// `feasibility::recommend` classify them from our rows.
fn summary_markdown(s: &Summary) -> String {
    use crate::feasibility::recommend::Agreement;
    let mut md = String::from(
        "## Summary

",
    );
    let sweep = if s.candidates > 0 {
        format!(
            "the SC sizing sweep ({} candidates, a DP each)",
            s.candidates
        )
    } else {
        "no sizing sweep (`--skip-sizing`)".into()
    };
    let _ = writeln!(
        md,
        "**What was run.** The paper's six scenarios on the built-in presets (MODEL.md defaults): Table 4's pack physicals, battery-only and DP operation costs, {sweep}, the strategies (battery-only, DP, Rule, MPC and the shipped BC, TD3 and DRL-BC policies), the feasibility analysis in the eras {} and {} sensitivity points, each re-solved by the DP.
",
        s.eras.join(", "),
        s.sensitivity_points
    );
    let stand_ins: Vec<String> = paper::SCENARIOS
        .iter()
        .filter(|x| x.stand_in || x.cycle.starts_with("mine"))
        .map(|x| {
            let kind = if x.cycle.starts_with("mine") {
                "a synthetic cycle"
            } else {
                "a stand-in"
            };
            format!(
                "{} runs on `{}`, {kind} for the paper's {}",
                x.label, x.cycle, x.paper_cycle
            )
        })
        .collect();
    if !stand_ins.is_empty() {
        let _ = writeln!(
            md,
            "**Inputs that are not the paper's.** {} (MODEL.md §14, Fig. 7); every row on them says so.
",
            stand_ins.join("; ")
        );
    }
    if !s.dp.is_empty() {
        md.push_str(
            "**Headline numbers** (DP, the paper's SC sizes): operation-cost reduction against battery-only, ours (paper):
",
        );
        let cells: Vec<String> =
            s.dp.iter()
                .map(|r| {
                    format!(
                        "{} {:.1} % ({:.1} %)",
                        style::display_name(&r.vehicle, &r.cycle),
                        r.cost_reduction_pct,
                        r.paper_cost_reduction_pct
                    )
                })
                .collect();
        let _ = writeln!(
            md,
            "{}.
",
            cells.join(" · ")
        );
        // the ranking the paper reasons with: which scenario's reduction is the highest
        let top = |v: &dyn Fn(&tables::DpRow) -> f64| {
            s.dp.iter()
                .max_by(|a, b| v(a).total_cmp(&v(b)))
                .map(|r| style::display_name(&r.vehicle, &r.cycle))
                .unwrap_or_default()
        };
        let (ours, theirs) = (
            top(&|r: &tables::DpRow| r.cost_reduction_pct),
            top(&|r: &tables::DpRow| r.paper_cost_reduction_pct),
        );
        if ours != theirs {
            let _ = writeln!(
                md,
                "The highest reduction is {ours}'s in our run and {theirs}'s in the paper's: the ranking differs (see the DP table and the conclusions below).
"
            );
        }
    }
    if !s.claims.is_empty() {
        let count = |a: Agreement| s.claims.iter().filter(|c| c.agreement == Some(a)).count();
        let _ = writeln!(
            md,
            "**The paper's conclusions against ours** ({} agree, {} partly, {} disagree; classified from the numbers by the rules in `feasibility/recommend.rs`, details under *Our conclusions against the paper's*):
",
            count(Agreement::Agrees),
            count(Agreement::Partly),
            count(Agreement::Disagrees)
        );
        for c in s.claims {
            let label = c.agreement.map_or("not evaluated", |a| a.label());
            let why = if c.reason.is_empty() {
                String::new()
            } else {
                format!(" — {}", c.reason)
            };
            let _ = writeln!(md, "- **{label}**: {}{why}", c.paper_says);
        }
        md.push('\n');
    }
    md
}

/// The stopwatch of [`reproduce`]: one lap per stage.
struct Stopwatch {
    start: (Instant, f64),
    lap: (Instant, f64),
    stages: Vec<StageTime>,
    load_avg_start: Vec<f64>,
    hits_start: u64,
}

impl Stopwatch {
    fn new() -> Stopwatch {
        let now = (Instant::now(), process_cpu_s());
        Stopwatch {
            start: now,
            lap: now,
            stages: Vec::new(),
            load_avg_start: load_avg(),
            hits_start: crate::dp::shared_hits(),
        }
    }

    fn lap(&mut self, stage: &str) {
        let now = (Instant::now(), process_cpu_s());
        self.stages.push(StageTime {
            stage: stage.into(),
            wall_s: (now.0 - self.lap.0).as_secs_f64(),
            cpu_s: now.1 - self.lap.1,
        });
        self.lap = now;
    }

    fn finish(self) -> Timings {
        Timings {
            stages: self.stages,
            total_wall_s: self.start.0.elapsed().as_secs_f64(),
            total_cpu_s: process_cpu_s() - self.start.1,
            load_avg_start: self.load_avg_start,
            load_avg_end: load_avg(),
            threads: rayon::current_num_threads(),
            dp_forward_passes_reused: crate::dp::shared_hits() - self.hits_start,
        }
    }
}

/// Write every reproduced table under `out` (Markdown + CSV, each file atomically), with an index
/// `report.md`.
pub fn reproduce(out: &Path) -> Result<ReproduceReport> {
    reproduce_with(out, true, false, &PolicySet::Builtin)
}

/// [`reproduce`], optionally without the sizing sweep (`sizing = false`: no Fig. 6 and no
/// selection table; everything else is written); `fresh` discards the sweep's finished
/// candidates (e.g. results of an older model version, which the sweep refuses to reuse);
/// `policies` are the shipped policies (BC, TD3, DRL-BC rows of tab_comp, the unseen and general
/// tables, the feasibility analysis's online EMS).
pub fn reproduce_with(
    out: &Path,
    sizing: bool,
    fresh: bool,
    policies: &PolicySet,
) -> Result<ReproduceReport> {
    let mut clock = Stopwatch::new();
    let t4 = table4()?;
    let bo = battery_only_table()?;
    clock.lap("table 4, battery-only");
    // DP and sizing (MODEL.md §9–§10): the resumable sweep lives under out/size.
    let sweep = if sizing {
        crate::study::size_paper(&crate::sizing::sweep::SizeOptions {
            out_dir: out.join("size"),
            rule: crate::sizing::sweep::DEFAULT_RULE.parse()?,
            era: None,
            fresh,
            progress: false,
        })?
    } else {
        Vec::new()
    };
    clock.lap("sizing sweep");
    let selection = tables::selection_rows(&sweep);
    let dp = tables::dp_table()?;
    let dp_rows: Vec<_> = dp.iter().map(|(r, _)| r.clone()).collect();
    let mut figs = vec![
        "fig5_mass_volume.svg".to_string(),
        "fig7_cycles.svg".to_string(),
    ];
    figures::fig5(&["sedan", "suv", "bus", "truck"], &out.join(&figs[0]))?;
    figures::fig7(&out.join(&figs[1]))?;
    for r in &sweep {
        let name = format!("fig6_{}_{}.svg", r.vehicle, r.cycle);
        figures::fig6(r, &out.join(&name))?;
        figs.push(name);
    }
    for (r, trace) in &dp {
        let name = format!("fig8_{}_{}.svg", r.vehicle, r.cycle);
        let title = format!(
            "{} (SC {}, SoC_sc,0 = 0.75)",
            style::display_name(&r.vehicle, &r.cycle),
            r.sc
        );
        figures::fig8(trace, &title, &out.join(&name))?;
        figs.push(name);
    }
    let mut files = figs;
    fn put(out: &Path, files: &mut Vec<String>, name: &str, text: String) -> Result<()> {
        write_atomic(&out.join(name), text.as_bytes())?;
        files.push(name.to_string());
        Ok(())
    }
    put(out, &mut files, "table4_physicals.csv", csv_string(&t4)?)?;
    put(out, &mut files, "table4_physicals.md", table4_markdown(&t4))?;
    put(out, &mut files, "battery_only.csv", csv_string(&bo)?)?;
    put(
        out,
        &mut files,
        "battery_only.md",
        battery_only_markdown(&bo),
    )?;
    put(out, &mut files, "dp_tab_comp.csv", csv_string(&dp_rows)?)?;
    put(
        out,
        &mut files,
        "dp_tab_comp.md",
        tables::dp_markdown(&dp_rows),
    )?;
    put(
        out,
        &mut files,
        "size_selection.csv",
        csv_string(&selection)?,
    )?;
    put(
        out,
        &mut files,
        "size_selection.md",
        tables::selection_markdown(&selection),
    )?;
    clock.lap("DP table, Figs. 5, 6, 8");
    // the strategy table and Figs. 9–11
    let (texts, written) = strategies(out, policies)?;
    for (name, text) in &texts {
        put(out, &mut files, name, text.clone())?;
    }
    files.extend(written);
    // the complete report: every table, each figure after its table
    fn figs_matching(files: &[String], prefix: &str) -> Vec<String> {
        files
            .iter()
            .filter(|f| f.starts_with(prefix) && f.ends_with(".svg"))
            .cloned()
            .collect()
    }
    let fig_md = |names: &[String], caption: &str| -> String {
        names
            .iter()
            .map(|n| format!("![{caption} ({n})]({n})\n\n"))
            .collect()
    };
    let text_of = |name: &str| {
        texts
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, t)| t.clone())
    };
    let mut report = String::from(
        "# hess reproduction report\n\nModel: MODEL.md defaults (built-in presets); every number below is computed \
         by this run (`hess reproduce`). Paper values are labelled \"paper\"; where our cycle replaces the paper's \
         it is labelled a stand-in (MODEL.md §14).\n\n",
    );
    report.push_str(&table4_markdown(&t4));
    report.push('\n');
    report.push_str(&fig_md(
        &figs_matching(&files, "fig5_"),
        "Fig. 5: the SC candidates of each vehicle",
    ));
    report.push_str(&fig_md(
        &figs_matching(&files, "fig7_"),
        "Fig. 7: the driving cycles (stand-ins and synthetic cycles labelled; provenance in cycles/SOURCES.md)",
    ));
    report.push_str(&battery_only_markdown(&bo));
    report.push('\n');
    report.push_str(&tables::dp_markdown(&dp_rows));
    report.push('\n');
    report.push_str(&fig_md(
        &figs_matching(&files, "fig8_"),
        "Fig. 8: DP power split and SoC",
    ));
    if sizing {
        report.push_str(&tables::selection_markdown(&selection));
        report.push('\n');
        report.push_str(&fig_md(
            &figs_matching(&files, "fig6_"),
            "Fig. 6: capacity loss and SC cost against SC size",
        ));
    }
    for name in [
        "strategies_tab_comp.md",
        "policies_specialists.md",
        "policies_general.md",
    ] {
        if let Some(t) = text_of(name) {
            report.push_str(&t);
            report.push('\n');
        }
    }
    for (prefix, caption) in [
        ("fig9_", "Fig. 9: DRL-BC beside the DP"),
        ("fig10_", "Fig. 10: capacity loss per strategy"),
        ("fig11_", "Fig. 11: cost split per strategy"),
    ] {
        report.push_str(&fig_md(&figs_matching(&files, prefix), caption));
    }
    clock.lap("strategies: tab_comp, Figs. 9-11");
    // the feasibility analysis (MODEL.md §12): at the paper's sizes with Figs. 12–14 and the
    // break-even maps, and at the sizes the sweep selected
    let feas_paper = crate::feasibility::analyse(
        &crate::feasibility::Target::paper_all(&crate::feasibility::Sizes::Paper)?,
        &feasibility_options(true, policies),
    )?;
    let feas_selected = if sweep.is_empty() {
        None
    } else {
        Some(crate::feasibility::analyse(
            &crate::feasibility::Target::from_sweep(&sweep)?,
            &feasibility_options(false, policies),
        )?)
    };
    let mut feas_files = feasibility::write(&feas_paper, out)?;
    if let Some(sel) = &feas_selected {
        feas_files.extend(feasibility::write_selected(sel, out)?);
    }
    for md in [
        feasibility::scores_markdown(&feas_paper),
        feasibility::recommendations_markdown(&feas_paper),
        feasibility::payback_markdown(&feas_paper),
        feasibility::paper_markdown(&feas_paper),
    ] {
        report.push('\n');
        report.push_str(&md);
    }
    if let Some(sel) = &feas_selected {
        report.push_str("\n### At the sizes the sweep selected\n\n");
        report.push_str(&feasibility::scores_markdown(sel).replacen(
            "## Feasibility scores per scenario and era (MODEL.md §12)\n\n",
            "",
            1,
        ));
    }
    report.push('\n');
    files.extend(feas_files);
    for (prefix, caption) in [
        ("fig12_", "Fig. 12: feasibility radar per era"),
        (
            "fig13_",
            "Fig. 13: SC cost share against operation-cost reduction",
        ),
        ("fig14_", "Fig. 14: load frequency against the reductions"),
        ("breakeven_", "Break-even map (ours)"),
    ] {
        report.push_str(&fig_md(&figs_matching(&files, prefix), caption));
    }
    clock.lap("feasibility");
    // the sensitivities (MODEL.md §12, Figs. 15–17): every parameter over its preset grid on the
    // paper's scenarios at the paper's sizes, each point re-solved
    let sens = crate::feasibility::sensitivity::run(
        &crate::feasibility::Target::paper_all(&crate::feasibility::Sizes::Paper)?,
        &crate::feasibility::sensitivity::Options {
            params: crate::feasibility::sensitivity::Param::ALL
                .iter()
                .map(|&p| (p, None))
                .collect(),
            era: None,
            ems: feasibility_options(false, policies).ems,
            foreign: crate::ems::ForeignPolicy::Refuse,
            progress: false,
        },
    )?;
    files.extend(sensitivity::write(&sens, out)?);
    clock.lap("sensitivity");
    let _ = write!(
        report,
        "\n## Sensitivities (MODEL.md §12)\n\n{} points, each re-solved by the DP, in {:.1} s.\n\n",
        sens.point_count, sens.run_time_s
    );
    for s in &sens.studies {
        report.push_str(&sensitivity::markdown(s).replacen("## ", "### ", 1));
        report.push('\n');
        report.push_str(&fig_md(
            &[sensitivity::figure_name(s.param)],
            &format!("Sensitivity to the {}", s.axis),
        ));
    }
    if sizing {
        report.push_str("Per-candidate sweep results are under `size/`.\n");
    }
    // the one-screen summary goes on top, under the model line (it needs the whole run)
    let summary = summary_markdown(&Summary {
        dp: &dp_rows,
        claims: &feas_paper.claims,
        candidates: sweep.iter().map(|r| r.candidates.len()).sum(),
        sensitivity_points: sens.point_count,
        eras: &feas_paper
            .rows
            .iter()
            .fold(Vec::new(), |mut v: Vec<String>, r| {
                if !v.contains(&r.era) {
                    v.push(r.era.clone());
                }
                v
            }),
    });
    let at = report.find("\n## ").map_or(report.len(), |i| i + 1);
    report.insert_str(at, &summary);
    let readme_figures = readme::figures_markdown(&files);
    put(out, &mut files, "readme_figures.md", readme_figures)?;
    let html = html::render("hess reproduction report", &report, out)?;
    put(out, &mut files, "report.md", report)?;
    put(out, &mut files, "report.html", html)?;
    clock.lap("report.md, report.html");
    let timings = clock.finish();
    put(
        out,
        &mut files,
        "timings.json",
        serde_json::to_string_pretty(&timings)? + "\n",
    )?;
    Ok(ReproduceReport {
        out_dir: out.display().to_string(),
        files,
        timings,
    })
}
