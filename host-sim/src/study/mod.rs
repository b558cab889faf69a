//! Studies: many sweeps described in one file, cut into deterministic shards that run anywhere an
//! index can be handed out (a Slurm job array, a Kubernetes Indexed Job, GNU parallel), and merged
//! into one report that is byte-identical to the unsharded run's.
//!
//! | file | holds |
//! |---|---|
//! | [`file.rs`](file) | the study file (TOML): parsing, validation with key paths, expansion into cases (scenario × era × grid point) |
//! | [`plan.rs`](plan) | work units with stable ids, the study fingerprint, CPU and memory estimates, `hess study plan` |
//! | [`shard.rs`](shard) | `K/N`, its environment fallbacks (Slurm, Kubernetes), the cost-balanced partition |
//! | [`run.rs`](run) | the study directory (`study.json`, its lock) and `hess study run` of one shard |
//! | [`merge.rs`](merge) | `hess study merge`: every unit present once with the right fingerprint, then the cases' results |
//!
//! Every sweep runs on one engine, [`crate::sizing::sweep`]: a unit is one candidate of one
//! case, solved and stored exactly as `hess size` does. `hess size --paper` is the built-in study
//! [`PAPER_SIZING`] (the file `studies/paper-sizing.toml`) run through it, and a sensitivity is a
//! study whose scenarios carry a `[scenario.grid]`.

pub mod file;
pub mod merge;
pub mod plan;
pub mod run;
pub mod shard;

pub use file::{Study, StudyError};
pub use merge::{merge, StudyResult};
pub use plan::{Plan, PlanSummary};
pub use run::{RunReport, StudyManifest};
pub use shard::Shard;

use crate::sizing::sweep::{self, ScenarioResult, SizeOptions};
use anyhow::Result;
use std::path::Path;

/// The whole study into `out` (every unit not yet there), then its merge: what an unsharded
/// `hess study run` does before writing the report, for callers that want the results (a
/// sensitivity, a feasibility table).
pub fn run_whole(plan: &Plan, out: &Path, progress: bool) -> Result<(RunReport, StudyResult)> {
    let report = run::run(
        plan,
        out,
        Shard::ALL,
        "the whole study (library call)",
        progress,
    )?;
    Ok((report, merge(out, None)?))
}

/// The paper's six-scenario sizing sweep (`studies/paper-sizing.toml`, embedded): what
/// `hess size --paper` and `hess reproduce` run.
pub const PAPER_SIZING: &str = include_str!("../../../studies/paper-sizing.toml");

/// The built-in paper study, parsed.
pub fn paper_sizing() -> Result<Study> {
    Ok(Study::from_toml_str(
        "built-in study `paper-sizing` (studies/paper-sizing.toml)",
        PAPER_SIZING,
        None,
    )?)
}

/// `hess size --paper`: the paper study with `opts`' era (every scenario in that era) and rule,
/// run into `opts.out_dir` as `hess size` runs (one store per scenario, `summary.json` and
/// `candidates.csv` beside it, no study manifest).
pub fn size_paper(opts: &SizeOptions) -> Result<Vec<ScenarioResult>> {
    let study = paper_sizing()?;
    let cases = study
        .cases
        .into_iter()
        .map(|c| {
            let era = opts.era.as_deref();
            let mut case =
                sweep::SweepCase::all_candidates(&c.label, c.preset, c.cycle, era, c.paper_sc)?;
            case.candidates = c.candidates;
            Ok(case)
        })
        .collect::<Result<Vec<_>>>()?;
    sweep::run_cases(cases, opts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_study_is_the_papers_six_scenarios_with_every_candidate() {
        let s = paper_sizing().unwrap();
        assert_eq!(s.cases.len(), crate::paper::SCENARIOS.len());
        for (c, p) in s.cases.iter().zip(crate::paper::SCENARIOS.iter()) {
            assert_eq!(
                (
                    c.label.as_str(),
                    c.preset.name.as_str(),
                    c.cycle.name.as_str(),
                    c.paper_sc.as_deref()
                ),
                (p.label, p.vehicle, p.cycle, Some(p.paper_sc))
            );
            assert_eq!(c.candidates, crate::sizing::candidate_configs(&c.preset));
            assert_eq!(c.era_name(), c.preset.default_era().name);
            assert!(c.variant.is_none());
        }
        assert_eq!(s.rule.to_string(), sweep::DEFAULT_RULE);
        assert_eq!(Plan::new(s).unwrap().units.len(), 3708);
    }
}
