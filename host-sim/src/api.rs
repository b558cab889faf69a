//! The commands as library calls: each of `hess simulate | dp | compare | sil | size |
//! feasibility | study run | study merge` is one function here that checks its inputs, computes
//! and returns the value whose JSON `--json` prints. The CLI (`main.rs`) and the Python package
//! (`python/`) both call these functions, so the two cannot drift apart: same checks, same
//! messages, same keys, same numbers.
//!
//! Errors carry the CLI's message; [`error_kind`] sorts them into bad input, an infeasible
//! scenario, an interrupted run or anything else, for callers (Python) that raise typed
//! exceptions.

use crate::config::Preset;
use crate::cycle::Cycle;
use crate::dp::DpReport;
use crate::ems::compare::Comparison;
use crate::ems::{ForeignPolicy, StrategySpec};
use crate::feasibility::{self as feas, FeasibilityReport, Target};
use crate::io::policies::PolicySet;
use crate::sim::scenario::ScenarioInputs;
use crate::sim::simulate::RunResult;
use crate::sim::strategy::sil;
use crate::sizing::sweep::{self, Hook, ScenarioResult, SizeOptions};
use crate::study::{self, Plan, RunReport, Shard};
use anyhow::{anyhow, Context, Result};
use serde::Serialize;
use std::path::Path;

/// An error in what the caller gave (a flag, a name, a file, a value out of range), wrapping
/// the message unchanged. Typed errors of the loaders (presets, cycles, SC sizes, study and
/// rules files, capped reads) are recognised by [`error_kind`] without it.
#[derive(Debug, thiserror::Error)]
#[error("{0:#}")]
pub struct BadInput(pub anyhow::Error);

/// Mark `e` as bad input (see [`BadInput`]).
pub fn bad_input(e: anyhow::Error) -> anyhow::Error {
    BadInput(e).into()
}

/// What kind of failure an error is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// Bad input: fix the arguments or files.
    Input,
    /// The scenario cannot be driven or solved within the limits (no DP trajectory into the
    /// terminal set, a cycle the motor cannot follow in any gear).
    Infeasible,
    /// Stopped by its progress hook (Ctrl-C in Python).
    Interrupted,
    /// Anything else (an output that cannot be written, an internal error).
    Other,
}

/// Sort `e` by the types in its chain: interrupted before infeasible before input.
pub fn error_kind(e: &anyhow::Error) -> ErrorKind {
    let any = |f: &dyn Fn(&(dyn std::error::Error + 'static)) -> bool| e.chain().any(f);
    if any(&|c| c.is::<sweep::Interrupted>()) {
        ErrorKind::Interrupted
    } else if any(&|c| {
        c.is::<crate::dp::NoFeasibleTrajectory>() || c.is::<crate::vehicle::demand::DemandError>()
    }) {
        ErrorKind::Infeasible
    } else if any(&|c| {
        c.is::<BadInput>()
            || c.is::<crate::config::PresetError>()
            || c.is::<crate::cycle::CycleError>()
            || c.is::<crate::io::ReadError>()
            || c.is::<crate::plant::supercap::ScConfigError>()
            || c.is::<crate::study::StudyError>()
            || c.is::<crate::ems::rules_file::RulesError>()
            || c.is::<crate::io::UnsafeName>()
            || c.is::<crate::io::outdir::ForeignDir>()
            || c.is::<crate::sim::strategy::foreign::ForeignPolicyError>()
    }) {
        ErrorKind::Input
    } else {
        ErrorKind::Other
    }
}

/// [`ScenarioInputs::new`], every failure bad input.
pub fn inputs(
    preset: Preset,
    cycle: Cycle,
    sc: Option<&str>,
    era: Option<&str>,
) -> Result<ScenarioInputs> {
    ScenarioInputs::new(preset, cycle, sc, era, None).map_err(bad_input)
}

/// `hess simulate`: the run (its `summary` is the JSON; the trace only with `record_trace`). A
/// policy trained for another scenario is refused unless `foreign` allows it (then the summary's
/// `warnings` say so).
pub fn simulate(
    inputs: &ScenarioInputs,
    strategy: &str,
    soc_sc0: f64,
    record_trace: bool,
    foreign: ForeignPolicy,
) -> Result<RunResult> {
    inputs
        .check_soc_sc0(soc_sc0)
        .context("--soc-sc0")
        .map_err(bad_input)?;
    let spec: StrategySpec = strategy
        .parse()
        .map_err(|e: String| bad_input(anyhow!("--strategy {strategy}: {e}")))?;
    let scen = inputs.scenario()?;
    // also refuses an SC strategy without --sc
    let (mut s, warning) = spec
        .build_with(&scen, soc_sc0, foreign)
        .map_err(bad_input)?;
    let mut r = scen.run(s.as_mut(), soc_sc0, record_trace);
    r.summary.warnings.extend(warning);
    Ok(r)
}

/// `hess dp`: the report (the JSON) and the re-simulated run (the trace); [`dp_with`] with
/// [`crate::dp::Shortfall::Auto`].
pub fn dp(inputs: &ScenarioInputs, soc0: f64, record_trace: bool) -> Result<(DpReport, RunResult)> {
    dp_with(inputs, soc0, crate::dp::Shortfall::Auto, record_trace)
}

/// `hess dp --shortfall`: when to solve the DP's shortfall mode (MODEL.md §10).
pub fn dp_with(
    inputs: &ScenarioInputs,
    soc0: f64,
    shortfall: crate::dp::Shortfall,
    record_trace: bool,
) -> Result<(DpReport, RunResult)> {
    inputs
        .check_soc_sc0(soc0)
        .context("--soc-sc0")
        .map_err(bad_input)?;
    let sc = inputs.require_sc("hess dp").map_err(bad_input)?;
    crate::dp::run_dp_with(
        &inputs.preset,
        &inputs.cycle,
        sc,
        soc0,
        Some(&inputs.era.name),
        shortfall,
        record_trace,
    )
}

/// `--strategies` of `hess compare`.
pub fn parse_strategies(list: &str) -> Result<Vec<StrategySpec>> {
    crate::ems::parse_list(list).map_err(|e| bad_input(anyhow!("--strategies: {e}")))
}

/// `hess compare`: the comparison (its JSON; `runs` holds each row's run, traces if asked). A
/// policy trained for another scenario is refused unless `foreign` allows it (then the
/// comparison's `warnings` say so).
pub fn compare(
    inputs: &ScenarioInputs,
    strategies: &[StrategySpec],
    soc0: f64,
    record_trace: bool,
    foreign: ForeignPolicy,
) -> Result<Comparison> {
    inputs.require_sc("hess compare").map_err(bad_input)?;
    inputs.check_soc_sc0(soc0).map_err(bad_input)?;
    crate::ems::compare::compare(inputs, strategies, soc0, record_trace, foreign)
}

/// `hess sil` on a loaded preset and cycle: `vehicle` is the name as given (it picks the
/// paper's SC size when `sc` is None, and names the vehicle in errors).
#[allow(clippy::too_many_arguments)]
pub fn sil(
    preset: Preset,
    cycle: Cycle,
    vehicle: &str,
    sc: Option<&str>,
    era: Option<&str>,
    weights: &Path,
    path: controller::Path,
    soc_sc0: f64,
    record_trace: bool,
    foreign: ForeignPolicy,
) -> Result<(RunResult, sil::SilStats)> {
    let sc = sil::sc_or_paper(vehicle, sc).map_err(bad_input)?;
    let inputs =
        ScenarioInputs::new(preset, cycle, Some(sc), era, Some(soc_sc0)).map_err(bad_input)?;
    sil::run_inputs(
        &inputs,
        vehicle,
        weights,
        path,
        soc_sc0,
        record_trace,
        foreign,
    )
    .map_err(bad_input)
}

/// `hess size --vehicle`: the sweep of every candidate of one vehicle and cycle into
/// `opts.out_dir` (resumable), reporting each finished candidate to `hook`.
pub fn size(inputs: ScenarioInputs, opts: &SizeOptions, hook: &Hook) -> Result<ScenarioResult> {
    sweep::run_inputs(inputs, opts, hook)
}

/// `--rule` of `hess size`.
pub fn parse_rule(rule: &str) -> Result<sweep::Rule> {
    rule.parse::<sweep::Rule>().map_err(bad_input)
}

/// `hess feasibility --vehicle`: one scenario (`inputs.sc` None: the paper's size, or the
/// sweep's selection with [`feas::Sizes::Selected`], whose sweep reports to `hook`).
pub fn feasibility(
    inputs: ScenarioInputs,
    sizes: &feas::Sizes,
    opts: &feas::Options,
    hook: &Hook,
) -> Result<FeasibilityReport> {
    let target = Target::from_inputs(inputs, sizes, hook)?;
    feas::analyse(&[target], opts)
}

/// `--ems` of `hess feasibility` (None: the shipped policies, from the `policies` directory if
/// given, else the copy embedded in the build).
pub fn ems_choice(ems: Option<&str>, policies: Option<&Path>) -> Result<feas::EmsChoice> {
    match ems {
        Some(s) => feas::EmsChoice::parse(s).map_err(bad_input),
        None => {
            let set = PolicySet::new(policies);
            set.check().map_err(bad_input)?;
            // the layout of `policies/`; a directory of blobs (the old `policies/drl-bc`) would
            // otherwise fall back to the DP without a word
            if let Some(d) = policies.filter(|d| !d.join("drl-bc").is_dir()) {
                return Err(bad_input(anyhow!(
                    "--policies {}: no drl-bc/ folder (give a directory laid out like policies/: DIR/drl-bc/<vehicle>-<cycle>-<NsXpY>.bin)",
                    d.display()
                )));
            }
            Ok(feas::EmsChoice::Shipped(set))
        }
    }
}

/// `hess study run`: the shard `shard` (`K/N`; None: from the environment, see
/// [`study::shard::resolve`]) of the study `file` into `out`; the whole study also writes the
/// merged report to `out/report`. `env` reads an environment variable.
pub fn study_run(
    file: &Path,
    out: &Path,
    shard: Option<&str>,
    shards: Option<usize>,
    env: &dyn Fn(&str) -> Option<String>,
    progress: bool,
    hook: &Hook,
) -> Result<RunReport> {
    let plan = Plan::new(study::Study::load(file)?).map_err(bad_input)?;
    let flag = shard
        .map(|s| s.parse::<Shard>())
        .transpose()
        .context("--shard")
        .map_err(bad_input)?;
    let (shard, source) = study::shard::resolve(flag, shards, env).map_err(bad_input)?;
    let mut r = study::run::run_with(&plan, out, shard, &source, progress, hook)?;
    if shard == Shard::ALL {
        let report = out.join(study::run::REPORT_DIR);
        let files = crate::report::study::write(&study::merge(out, None)?, &report)?;
        r.report_files = files
            .iter()
            .map(|f| report.join(f).display().to_string())
            .collect();
    }
    Ok(r)
}

/// What `hess study merge --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct MergeReport {
    pub study: String,
    pub fingerprint: String,
    pub units: usize,
    pub files: Vec<String>,
}

/// `hess study merge`: check every unit of the study directory `dir`, write the report to `out`
/// (default `dir/report`).
pub fn study_merge(dir: &Path, out: Option<&Path>, shards: Option<usize>) -> Result<MergeReport> {
    let merged = study::merge(dir, shards)?;
    let report = out.map_or_else(|| dir.join(study::run::REPORT_DIR), Path::to_path_buf);
    let files: Vec<String> = crate::report::study::write(&merged, &report)?
        .iter()
        .map(|f| report.join(f).display().to_string())
        .collect();
    Ok(MergeReport {
        study: merged.manifest.study.clone(),
        fingerprint: merged.manifest.fingerprint.clone(),
        units: merged.manifest.units,
        files,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_kinds_follow_the_types_in_the_chain() {
        let preset = anyhow::Error::from(Preset::load("no-such-vehicle").unwrap_err());
        assert_eq!(error_kind(&preset), ErrorKind::Input);
        let marked = bad_input(anyhow!("--strategy warp: unknown"));
        assert_eq!(error_kind(&marked), ErrorKind::Input);
        // the mark does not change the message the CLI prints
        assert_eq!(format!("{marked:#}"), "--strategy warp: unknown");
        let dp = anyhow::Error::from(crate::dp::NoFeasibleTrajectory("none".into())).context("x");
        assert_eq!(error_kind(&dp), ErrorKind::Infeasible);
        assert_eq!(
            error_kind(&anyhow::Error::from(sweep::Interrupted)),
            ErrorKind::Interrupted
        );
        assert_eq!(error_kind(&anyhow!("disk full")), ErrorKind::Other);
    }

    #[test]
    fn simulate_checks_its_inputs_as_the_cli_does() {
        let p = Preset::load("sedan").unwrap();
        let c = Cycle::builtin(&p.default_cycle).unwrap();
        let i = inputs(p.clone(), c.clone(), Some("109s1p"), None).unwrap();
        let e = simulate(&i, "warp", 0.75, false, ForeignPolicy::Refuse).unwrap_err();
        assert_eq!(error_kind(&e), ErrorKind::Input);
        let e = simulate(&i, "battery-only", 0.1, false, ForeignPolicy::Refuse).unwrap_err();
        assert!(
            format!("{e:#}").starts_with("--soc-sc0: initial SoC_sc 0.1"),
            "{e:#}"
        );
        let e = inputs(p, c, None, Some("1999")).unwrap_err();
        assert_eq!(error_kind(&e), ErrorKind::Input);
    }
}
