//! The report of a study (`hess study merge`, or the end of an unsharded `hess study run`): one
//! table of the cases, their candidates, the Fig. 6 of each swept case, and the text of
//! `hess study plan|run|merge`. Everything here comes from the merged results alone, so a merge
//! of shards and an unsharded run write the same bytes.

use crate::io::atomic::{csv_string, write_atomic};
use crate::sizing::sweep::{self, CandidateResult, Reference};
use crate::study::{PlanSummary, RunReport, StudyResult};
use anyhow::Result;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// One row of `cases.csv` / `study.md`.
#[derive(Debug, Clone, Serialize)]
pub struct CaseRow {
    pub case: String,
    pub label: String,
    pub vehicle: String,
    pub cycle: String,
    pub era: String,
    pub variant: String,
    pub candidates: usize,
    pub feasible: usize,
    pub pareto: usize,
    pub battery_only_capacity_loss_pct: f64,
    pub battery_only_cost_per_100km: f64,
    pub selected: String,
    pub selected_cells: Option<u32>,
    pub selected_mass_kg: Option<f64>,
    pub selected_loss_reduction_pct: Option<f64>,
    pub selected_cost_reduction_pct: Option<f64>,
    pub paper_sc: String,
    pub paper_loss_reduction_pct: Option<f64>,
    pub paper_cost_reduction_pct: Option<f64>,
}

fn mean(c: &CandidateResult, f: fn(&sweep::SocResult) -> f64) -> f64 {
    c.per_soc0.iter().map(f).sum::<f64>() / c.per_soc0.len().max(1) as f64
}

/// The rows of the cases table.
pub fn case_rows(r: &StudyResult) -> Vec<CaseRow> {
    r.cases
        .iter()
        .zip(&r.manifest.cases)
        .map(|(s, m)| {
            let sel = s.selected_candidate.as_ref();
            let pap = s.paper_candidate.as_ref();
            CaseRow {
                case: m.dir.clone(),
                label: s.label.clone(),
                vehicle: s.vehicle.clone(),
                cycle: s.cycle.clone(),
                era: s.era.clone(),
                variant: m.variant.clone().unwrap_or_default(),
                candidates: s.candidates_total,
                feasible: s.candidates.iter().filter(|c| c.feasible).count(),
                pareto: s.pareto.len(),
                battery_only_capacity_loss_pct: s.battery_only.capacity_loss_pct,
                battery_only_cost_per_100km: s.battery_only.cost_per_100km,
                selected: s.selected.clone().unwrap_or_default(),
                selected_cells: sel.map(|c| c.cells),
                selected_mass_kg: sel.map(|c| c.mass_kg),
                selected_loss_reduction_pct: sel
                    .map(|c| mean(c, |x| x.capacity_loss_reduction_pct)),
                selected_cost_reduction_pct: sel.map(|c| mean(c, |x| x.cost_reduction_pct)),
                paper_sc: s.paper_sc.clone().unwrap_or_default(),
                paper_loss_reduction_pct: pap.map(|c| mean(c, |x| x.capacity_loss_reduction_pct)),
                paper_cost_reduction_pct: pap.map(|c| mean(c, |x| x.cost_reduction_pct)),
            }
        })
        .collect()
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map_or("–".into(), |v| format!("{v:.digits$}"))
}

/// `study.md`: the cases table and what was run.
pub fn study_markdown(r: &StudyResult, rows: &[CaseRow], figures: &[String]) -> String {
    let m = &r.manifest;
    let mut md = format!(
        "# Study `{}`\n\n{}{}Fingerprint `{}` (model version {}), {} units in {} cases; selection rule `{}`. \
         Every unit is one DP solve of one SC candidate with each initial SoC_sc of the preset's `dp.soc0`, \
         re-simulated; reductions are means over the initial SoC against the battery-only vehicle without SC.\n\n\
         | scenario | era | variant | candidates | feasible | Pareto | battery-only loss % | battery-only CNY/100 km | **selected** | cells | kg | loss red. % | cost red. % | paper size | loss red. % | cost red. % |\n\
         |---|---|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---|---:|---:|\n",
        m.study,
        m.description,
        if m.description.is_empty() { "" } else { "\n\n" },
        m.fingerprint,
        m.model_version,
        m.units,
        m.cases.len(),
        m.rule
    );
    for row in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {:.4e} | {:.3} | **{}** | {} | {} | {} | {} | {} | {} | {} |",
            row.label,
            row.era,
            if row.variant.is_empty() { "–" } else { &row.variant },
            row.candidates,
            row.feasible,
            row.pareto,
            row.battery_only_capacity_loss_pct,
            row.battery_only_cost_per_100km,
            if row.selected.is_empty() { "none" } else { &row.selected },
            row.selected_cells.map_or("–".into(), |c| c.to_string()),
            opt(row.selected_mass_kg, 1),
            opt(row.selected_loss_reduction_pct, 1),
            opt(row.selected_cost_reduction_pct, 1),
            if row.paper_sc.is_empty() { "–" } else { &row.paper_sc },
            opt(row.paper_loss_reduction_pct, 1),
            opt(row.paper_cost_reduction_pct, 1),
        );
    }
    md.push_str("\nFiles: `cases.csv` (this table), `results.json` (every case with every candidate), `candidates/<case>.csv` (one row per candidate and initial SoC)");
    if !figures.is_empty() {
        md.push_str(", and Fig. 6 of each swept case:");
        for f in figures {
            let _ = write!(md, " `{f}`");
        }
    }
    md.push_str(".\n");
    md
}

/// `results.json`: the merged results without anything of the runs that made them.
#[derive(Serialize)]
struct ResultsJson<'a> {
    study: &'a str,
    description: &'a str,
    fingerprint: &'a str,
    model_version: u32,
    rule: &'a str,
    cases: Vec<CaseJson<'a>>,
}

#[derive(Serialize)]
struct CaseJson<'a> {
    case: &'a str,
    label: &'a str,
    vehicle: &'a str,
    cycle: &'a str,
    era: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    variant: Option<&'a str>,
    battery_only: &'a Reference,
    pareto: &'a [String],
    selected: Option<&'a str>,
    paper_sc: Option<&'a str>,
    selected_candidate: Option<&'a CandidateResult>,
    paper_candidate: Option<&'a CandidateResult>,
    candidates: &'a [CandidateResult],
}

/// Write the report of `r` into `out`; returns the files written (relative to `out`).
pub fn write(r: &StudyResult, out: &Path) -> Result<Vec<String>> {
    let rows = case_rows(r);
    let mut files = Vec::new();
    let mut figures = Vec::new();
    for (s, m) in r.cases.iter().zip(&r.manifest.cases) {
        if s.candidates.len() >= 2 {
            let name = format!("fig6_{}.svg", m.dir);
            super::figures::fig6(s, &out.join(&name))?;
            figures.push(name);
        }
        let name = format!("candidates/{}.csv", m.dir);
        write_atomic(
            &out.join(&name),
            sweep::candidates_csv(&s.candidates)?.as_bytes(),
        )?;
        files.push(name);
    }
    let json = ResultsJson {
        study: &r.manifest.study,
        description: &r.manifest.description,
        fingerprint: &r.manifest.fingerprint,
        model_version: r.manifest.model_version,
        rule: &r.manifest.rule,
        cases: r
            .cases
            .iter()
            .zip(&r.manifest.cases)
            .map(|(s, m)| CaseJson {
                case: &m.dir,
                label: &s.label,
                vehicle: &s.vehicle,
                cycle: &s.cycle,
                era: &s.era,
                variant: m.variant.as_deref(),
                battery_only: &s.battery_only,
                pareto: &s.pareto,
                selected: s.selected.as_deref(),
                paper_sc: s.paper_sc.as_deref(),
                selected_candidate: s.selected_candidate.as_ref(),
                paper_candidate: s.paper_candidate.as_ref(),
                candidates: &s.candidates,
            })
            .collect(),
    };
    let mut put = |name: &str, text: String| -> Result<()> {
        write_atomic(&out.join(name), text.as_bytes())?;
        files.push(name.to_string());
        Ok(())
    };
    put("cases.csv", csv_string(&rows)?)?;
    put("results.json", serde_json::to_string_pretty(&json)? + "\n")?;
    put("study.md", study_markdown(r, &rows, &figures))?;
    files.extend(figures);
    files.sort();
    Ok(files)
}

fn mib(bytes: usize) -> f64 {
    bytes as f64 / (1u64 << 20) as f64
}

/// `hess study plan`.
pub fn plan_text(p: &PlanSummary) -> String {
    let mut t = format!(
        "study {} ({}), fingerprint {}\n{} units in {} cases (one DP solve each), estimated {:.1} s of CPU in all\n\n",
        p.study,
        p.source,
        p.fingerprint,
        p.units,
        p.cases.len(),
        p.cpu_s
    );
    let w = p
        .cases
        .iter()
        .map(|c| c.dir.len())
        .max()
        .unwrap_or(4)
        .max(4);
    let _ = writeln!(
        t,
        "  {:w$}  {:>6}  {:>6}  {:>10}  {:>12}",
        "case", "units", "steps", "est. CPU", "DP mem/solve"
    );
    for c in &p.cases {
        let _ = writeln!(
            t,
            "  {:w$}  {:>6}  {:>6}  {:>8.2} s  {:>8.0} MiB",
            c.dir,
            c.units,
            c.steps,
            c.cpu_s,
            mib(c.dp_memory_bytes)
        );
    }
    let _ = writeln!(
        t,
        "\n{} shard(s), {} CPU(s) each (balanced by estimated CPU):",
        p.shards.len(),
        p.cpus_per_task
    );
    let _ = writeln!(
        t,
        "  {:>9}  {:>6}  {:>10}  {:>10}  {:>10}",
        "shard", "units", "est. CPU", "est. wall", "est. mem"
    );
    for s in &p.shards {
        let _ = writeln!(
            t,
            "  {:>9}  {:>6}  {:>8.1} s  {:>8.1} s  {:>6.0} MiB",
            s.shard,
            s.units,
            s.cpu_s,
            s.wall_s,
            mib(s.memory_bytes)
        );
    }
    let _ = writeln!(
        t,
        "\nsbatch (with margins for a slower node): --array={} --cpus-per-task={} --time={} --mem={}",
        p.sbatch.array, p.sbatch.cpus_per_task, p.sbatch.time, p.sbatch.mem
    );
    t
}

/// `hess study run`.
pub fn run_text(r: &RunReport) -> String {
    let mut t = format!(
        "study {} shard {} ({}) in {}: {} of {} units in this shard, {} computed now, {} found finished\n",
        r.study, r.shard, r.shard_source, r.dir, r.units_in_shard, r.units_total, r.computed, r.reused
    );
    let _ = writeln!(
        t,
        "  solves: {:.2} s CPU (plan estimate {:.2} s), {:.2} s wall; around them {:.3} s writing the unit files = {:.2} % of the solves; run {:.2} s wall ({:.2} s setup, {:.2} s final flush) on {} thread(s), peak memory {:.0} MiB",
        r.compute_cpu_s,
        r.estimated_cpu_s,
        r.compute_wall_s,
        r.store_wall_s,
        r.unit_overhead_pct,
        r.wall_s,
        r.setup_s,
        r.flush_wait_s,
        r.threads,
        r.peak_rss_mib
    );
    if r.report_files.is_empty() {
        let _ = writeln!(t, "  when every shard is done: hess study merge {}", r.dir);
    } else {
        for f in &r.report_files {
            let _ = writeln!(t, "wrote {f}");
        }
    }
    t
}
