//! The feasibility analysis (MODEL.md §12): the five scores per scenario and era with the raw
//! ratios beside them, the payback of the SC pack, the break-even map over battery and SC prices,
//! the verdicts and the check of the paper's conclusions — `hess feasibility`.
//!
//! Every era is **re-solved**: the era's prices enter the DP's stage cost (§8) and the 2030+
//! battery (`prices.era[].battery_capacity_factor`: twice Q_bat in the same mass and volume, so
//! half the C-rate) changes the aging (§7, §12), so the DP is solved again for each era, never a
//! 2026 result rescaled. The online-EMS column is the shipped DRL-BC policy of the scenario where
//! one exists (`policies/drl-bc/<vehicle>-<cycle>-<NsXpY>.bin`, embedded in the build or from a
//! `--policies` directory, through SIL), a `--ems` blob, or the DP, and each row names it with
//! the blob's fingerprint.
//!
//! | file | holds |
//! |---|---|
//! | `scores.rs` | the five dimensions and the linear, clamped score |
//! | `payback.rs` | payback distance and years, the net cost reduction and its break-even contour |
//! | `recommend.rs` | feasible / marginal / infeasible with the deciding dimension; the paper's conclusions checked |
//! | `sensitivity.rs` | `hess sensitivity`: one parameter's preset keys overridden per point, each point re-solved (Figs. 15–17) |
//!
//! Hooks for what comes next (sensitivities, the HTML report): [`analyse`] takes any list of
//! [`Target`]s and eras, [`evaluate`] one scenario in one (possibly modified) era, and
//! [`solve_dp`] is the one DP solve every row uses.

pub mod payback;
pub mod recommend;
pub mod scores;
pub mod sensitivity;

use crate::config::{Era, Preset};
use crate::cycle::Cycle;
use crate::dp::{self, reduction_pct, DpSetup, DpTrajectory, KernelMode};
use crate::ems::{ForeignPolicy, StrategySpec};
use crate::io::policies::{PolicyKey, PolicyRef, PolicySet};
use crate::paper;
use crate::plant::cost::sc_initial_cost_cny;
use crate::plant::supercap::{ScConfig, ScPack};
use crate::sim::cycle_report::cycle_report;
use crate::sim::scenario::{resolve_era, Scenario, ScenarioInputs, ScenarioSpec};
use crate::sim::simulate::RunSummary;
use crate::sim::strategy::BatteryOnly;
use crate::sizing::pack_physicals;
use crate::sizing::sweep::{self, ScenarioResult};
use anyhow::{anyhow, bail, Context, Result};
use payback::{log_space, net_reduction_pct, payback, threshold_sc_price, LifeFit};
use rayon::prelude::*;
use recommend::{ClaimCheck, Verdict};
use scores::{linear_score, Dimension, Ratios, Scores};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One scenario of the analysis: a vehicle with an SC size on a cycle.
#[derive(Debug, Clone)]
pub struct Target {
    pub label: String,
    pub preset: Preset,
    pub cycle: Cycle,
    pub sc: ScConfig,
    /// Where the size comes from ("paper Table 4", "selected by the sweep (RULE)", "--sc").
    pub sizes: String,
    /// The paper scenario it corresponds to (index into [`paper::SCENARIOS`]).
    pub paper: Option<usize>,
}

/// Which SC sizes `--paper` evaluates.
#[derive(Debug, Clone)]
pub enum Sizes {
    /// The paper's Table 4 sizes.
    Paper,
    /// The sizes the sizing sweep selects (default rule), from its resumable store under `store`
    /// (computed there first if missing).
    Selected { store: PathBuf, progress: bool },
}

/// The paper scenario of `vehicle` (preset name) on `cycle`, if any.
fn paper_index(vehicle: &str, cycle: &str) -> Option<usize> {
    paper::SCENARIOS
        .iter()
        .position(|s| s.vehicle == vehicle && s.cycle == cycle)
}

impl Target {
    /// The paper's six scenarios at `sizes`.
    pub fn paper_all(sizes: &Sizes) -> Result<Vec<Target>> {
        match sizes {
            Sizes::Paper => paper::SCENARIOS
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    Ok(Target {
                        label: s.label.to_string(),
                        preset: Preset::load(s.vehicle)?,
                        cycle: Cycle::builtin(s.cycle)?,
                        sc: s.paper_sc.parse()?,
                        sizes: "paper Table 4".into(),
                        paper: Some(i),
                    })
                })
                .collect(),
            Sizes::Selected { store, progress } => Target::from_sweep(&crate::study::size_paper(
                &selected_options(store, *progress)?,
            )?),
        }
    }

    /// One scenario as the user names it; `sc` None: the paper's size for the vehicle, or with
    /// [`Sizes::Selected`] the size the sweep selects on this cycle.
    pub fn single(
        vehicle: &str,
        cycle: Option<&str>,
        sc: Option<&str>,
        sizes: &Sizes,
    ) -> Result<Target> {
        let inputs = ScenarioSpec {
            vehicle,
            cycle,
            sc,
            ..Default::default()
        }
        .load()?;
        Target::from_inputs(inputs, sizes, &sweep::Hook::default())
    }

    /// [`Target::single`] on loaded inputs (the Python API's objects); `hook` hears the sweep
    /// of [`Sizes::Selected`].
    pub fn from_inputs(
        inputs: ScenarioInputs,
        sizes: &Sizes,
        hook: &sweep::Hook,
    ) -> Result<Target> {
        let (preset, cycle) = (inputs.preset.clone(), inputs.cycle.clone());
        let paper = paper_index(&preset.name, &cycle.name);
        let (sc, source) = match (inputs.sc, sizes) {
            (Some(_), Sizes::Selected { .. }) => {
                bail!("--sc and --sizes selected exclude each other: give one")
            }
            (Some(sc), Sizes::Paper) => (sc, "--sc".to_string()),
            (None, Sizes::Paper) => {
                let s = paper::SCENARIOS
                    .iter()
                    .find(|s| s.vehicle == preset.name)
                    .ok_or_else(|| {
                        anyhow!(
                            "vehicle `{}` has no paper size: give --sc NsXpY or --sizes selected",
                            preset.name
                        )
                    })?;
                (s.paper_sc.parse()?, "paper Table 4".to_string())
            }
            (None, Sizes::Selected { store, progress }) => {
                // the loaded preset and cycle, not their names: a user file has no built-in name
                let r = sweep::run_inputs(inputs, &selected_options(store, *progress)?, hook)?;
                let sc = r.selected.as_ref().ok_or_else(|| {
                    anyhow!(
                        "{}: the sweep found no feasible SC size to evaluate",
                        r.label
                    )
                })?;
                (sc.parse()?, format!("selected by the sweep ({})", r.rule))
            }
        };
        Ok(Target {
            // the paper's label where the scenario is one of the paper's
            label: paper.map_or_else(
                || format!("{} {}", preset.name, cycle.name),
                |i| paper::SCENARIOS[i].label.to_string(),
            ),
            preset,
            cycle,
            sc,
            sizes: source,
            paper,
        })
    }

    /// The sizes a finished sweep of built-in vehicles and cycles selected (the paper sweep, e.g.
    /// the one `hess reproduce` ran); an error for a scenario without a feasible candidate.
    pub fn from_sweep(results: &[ScenarioResult]) -> Result<Vec<Target>> {
        results
            .iter()
            .map(|r| {
                let sc = r.selected.as_ref().ok_or_else(|| {
                    anyhow!(
                        "{}: the sweep found no feasible SC size to evaluate",
                        r.label
                    )
                })?;
                let preset = Preset::load(&r.vehicle)?;
                let cycle = Cycle::load(&r.cycle)?;
                Ok(Target {
                    label: r.label.clone(),
                    paper: paper_index(&preset.name, &cycle.name),
                    preset,
                    cycle,
                    sc: sc.parse()?,
                    sizes: format!("selected by the sweep ({})", r.rule),
                })
            })
            .collect()
    }
}

fn selected_options(store: &Path, progress: bool) -> Result<sweep::SizeOptions> {
    Ok(sweep::SizeOptions {
        out_dir: store.to_path_buf(),
        rule: sweep::DEFAULT_RULE.parse()?,
        era: None,
        fresh: false,
        progress,
    })
}

/// The online EMS of the analysis (`--ems`).
#[derive(Debug, Clone, PartialEq)]
pub enum EmsChoice {
    /// The DP optimum (`--ems dp`).
    Dp,
    /// A weights blob through SIL (`--ems policy=BLOB[:f32|:int]`), for every scenario.
    Policy(StrategySpec),
    /// The shipped policies of this set (the embedded copy unless a directory is given; the
    /// default): in the preset's default era the scenario's DRL-BC specialist (the paper's), in
    /// any other era the vehicle's general policy of that era (`general/<vehicle>-<era>`, same
    /// pack), else the specialist with a note; the DP where neither exists.
    Shipped(PolicySet),
}

impl EmsChoice {
    /// `dp` or `policy=BLOB[:f32|:int]`; the blob is read and validated here (errors name it).
    pub fn parse(s: &str) -> Result<EmsChoice> {
        let spec: StrategySpec = s.parse().map_err(|e: String| anyhow!("--ems {s}: {e}"))?;
        match spec {
            StrategySpec::Dp => Ok(EmsChoice::Dp),
            StrategySpec::Policy { .. } => {
                spec.build_standalone()
                    .with_context(|| format!("--ems {s}"))?;
                Ok(EmsChoice::Policy(spec))
            }
            _ => {
                bail!("--ems {s}: the feasibility analysis takes `dp` or `policy=BLOB[:f32|:int]`")
            }
        }
    }
}

/// The EMS of one scenario: the strategy (None = the DP), its label, where it comes from and the
/// policy it runs (name and fingerprint, None for the DP).
#[derive(Debug, Clone)]
struct EmsPlan {
    spec: Option<StrategySpec>,
    label: String,
    note: String,
    policy: Option<(String, String)>,
    /// A policy trained for another scenario that `--allow-foreign-policy` let fly.
    warning: Option<String>,
}

/// The paper's specialist of `t`: the scenario's DRL-BC policy (trained in the preset's
/// default era).
fn specialist_key<'a>(t: &'a Target, sc: &'a str) -> PolicyKey<'a> {
    PolicyKey {
        method: "drl-bc",
        vehicle: &t.preset.name,
        scenario: Some((&t.cycle.name, sc)),
        era: None,
    }
}

/// The general policy trained in `era` for `t`'s vehicle (issue 20, docs/TRAINING.md), if `set`
/// has one for `t`'s pack: the online EMS of the rows of an era other than the preset's default
/// (the specialists are trained in the default era's prices and battery only). Err(reason) when
/// there is none to use, said in the row's note.
fn era_policy(
    set: &PolicySet,
    t: &Target,
    sc: &str,
    era: &Era,
) -> Result<std::result::Result<PolicyRef, String>> {
    let key = PolicyKey {
        method: crate::io::policies::GENERAL,
        vehicle: &t.preset.name,
        scenario: None,
        era: Some(&era.name),
    };
    let Some(blob) = set.find(&key)? else {
        return Ok(Err(format!(
            "no general {} policy {}/{}-{} in {set}",
            era.name, key.method, t.preset.name, era.name
        )));
    };
    let text = blob.summary_json()?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{blob}: the summary is not JSON"))?;
    match v["config"]["sc"].as_str() {
        Some(trained) if trained == sc => Ok(Ok(blob)),
        trained => Ok(Err(format!(
            "the general {} policy {blob} is trained for the {} pack, not {sc}",
            era.name,
            trained.unwrap_or("(unnamed)")
        ))),
    }
}

/// The EMS of `t` in `era`, its policy checked against `t`'s vehicle, pack and converter here,
/// before any work ([`crate::sim::strategy::foreign`]; a mismatch is refused unless `foreign` allows it,
/// then the row's note and the report's warnings carry it).
fn plan_ems(choice: &EmsChoice, t: &Target, era: &Era, foreign: ForeignPolicy) -> Result<EmsPlan> {
    let mut plan = plan_ems_unchecked(choice, t, era)?;
    if let Some(StrategySpec::Policy { blob, .. }) = &plan.spec {
        let flight = crate::sim::strategy::foreign::Flight::on(&t.preset, Some(t.sc));
        plan.warning = crate::sim::strategy::foreign::check(blob, &flight, foreign)
            .with_context(|| format!("{} ({})", t.label, plan.note))?;
        if let Some(w) = &plan.warning {
            plan.note.push_str(&format!("; WARNING: {w}"));
        }
    }
    Ok(plan)
}

fn plan_ems_unchecked(choice: &EmsChoice, t: &Target, era: &Era) -> Result<EmsPlan> {
    let named = |spec: &StrategySpec| -> Result<Option<(String, String)>> {
        Ok(match spec {
            StrategySpec::Policy { blob, .. } => Some((blob.to_string(), blob.fingerprint()?)),
            _ => None,
        })
    };
    Ok(match choice {
        EmsChoice::Dp => EmsPlan {
            spec: None,
            label: "dp".into(),
            note: "DP (--ems dp)".into(),
            policy: None,
            warning: None,
        },
        EmsChoice::Policy(spec) => EmsPlan {
            spec: Some(spec.clone()),
            label: spec.to_string(),
            note: "policy given by --ems".into(),
            policy: named(spec)?,
            warning: None,
        },
        EmsChoice::Shipped(set) => {
            let sc = t.sc.to_string();
            let default_era = era.name == t.preset.prices.default_era;
            let mut why_not_era = String::new();
            if !default_era {
                match era_policy(set, t, &sc, era)? {
                    Ok(blob) => return shipped_plan(blob, "general", "general"),
                    Err(why) => why_not_era = format!("; {why}"),
                }
            }
            let key = specialist_key(t, &sc);
            match set.find(&key)? {
                Some(blob) if default_era => shipped_plan(blob, "drl-bc", "DRL-BC")?,
                Some(blob) => {
                    let mut plan = shipped_plan(blob, "drl-bc", "DRL-BC")?;
                    plan.note.push_str(&format!(
                        ", trained in era {}{why_not_era}",
                        t.preset.prices.default_era
                    ));
                    plan
                }
                None => EmsPlan {
                    spec: None,
                    label: "dp".into(),
                    note: format!(
                        "DP (no shipped policy {}/{}-{}-{sc} in {set}{why_not_era})",
                        key.method, t.preset.name, t.cycle.name
                    ),
                    policy: None,
                    warning: None,
                },
            }
        }
    })
}

/// The plan flying the shipped `blob` (f32 path), labelled `label`; `what` names it in the note.
fn shipped_plan(blob: PolicyRef, label: &str, what: &str) -> Result<EmsPlan> {
    let spec = StrategySpec::Policy {
        blob: blob.clone(),
        int: false,
    };
    // a shipped file that is broken is an error, never a silent fall-back to the DP
    spec.build_standalone()
        .with_context(|| format!("shipped policy {blob}"))?;
    let fingerprint = blob.fingerprint()?;
    Ok(EmsPlan {
        spec: Some(spec),
        label: label.into(),
        note: format!("shipped {what} policy {blob} ({fingerprint})"),
        policy: Some((blob.to_string(), fingerprint)),
        warning: None,
    })
}

/// What `hess feasibility` evaluates besides the targets.
#[derive(Debug, Clone)]
pub struct Options {
    /// One era by name, or None for every era of each preset (`--era all`).
    pub era: Option<String>,
    pub ems: EmsChoice,
    /// Whether a policy trained for another vehicle, pack or converter may fly.
    pub foreign: ForeignPolicy,
    /// Compute the break-even maps (one per vehicle; a DP solve per battery price).
    pub breakeven: bool,
}

/// One scenario in one era: the five scores with their raw ratios, the costs they come from, the
/// placement figures, the payback and the verdict (flat, so it is also a CSV row).
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub label: String,
    pub vehicle: String,
    pub cycle: String,
    /// The paper's cycle for this scenario ("" if none).
    pub paper_cycle: String,
    /// Our cycle replaces a trace the paper used (MODEL.md §14).
    pub stand_in: bool,
    pub sc: String,
    pub sizes: String,
    pub era: String,
    pub battery_capacity_factor: f64,
    /// The EMS the scores come from ("dp", "drl-bc", "policy=…") and why that one.
    pub ems: String,
    pub ems_note: String,
    /// The policy the EMS runs (`builtin:<method>/<stem>` or its path; None for the DP) and its
    /// fingerprint (the blob's CRC-32).
    pub policy: Option<String>,
    pub policy_fingerprint: Option<String>,
    /// The EMS run was flagged (MODEL.md §6).
    pub ems_flagged: bool,
    pub soc_sc0: f64,
    pub battery_only_cost_per_100km: f64,
    pub battery_only_capacity_loss_pct: f64,
    pub ems_cost_per_100km: f64,
    pub ems_capacity_loss_pct: f64,
    /// The DP of this era (re-solved), whichever EMS the scores use.
    pub dp_cost_per_100km: f64,
    pub dp_degradation_reduction_pct: f64,
    pub dp_cost_reduction_pct: f64,
    pub degradation_reduction_pct: f64,
    pub cost_reduction_pct: f64,
    pub sc_cost_ratio_pct: f64,
    pub mass_ratio_pct: f64,
    pub volume_ratio_pct: f64,
    pub score_degradation: f64,
    pub score_cost: f64,
    pub score_sc_cost: f64,
    pub score_mass: f64,
    pub score_placement: f64,
    pub score_mean: f64,
    pub sc_cost_cny: f64,
    pub battery_asset_cny: f64,
    pub sc_mass_kg: f64,
    pub sc_volume_m3: f64,
    /// SC pack + DC/DC module (`dcdc.module_kg`, `dcdc.module_m3`).
    pub installed_mass_kg: f64,
    pub installed_volume_m3: f64,
    /// Installed volume / the smallest and the largest cargo space (`vehicle.cargo_m3`) [%];
    /// None for a vehicle without cargo space.
    pub cargo_share_pct: Option<f64>,
    pub cargo_share_best_pct: Option<f64>,
    /// Load spectral centroid of the battery-only P_d (MODEL.md §13) [mHz].
    pub f_c_mhz: f64,
    pub annual_km: f64,
    pub saving_cny_per_100km: f64,
    pub payback_km: Option<f64>,
    pub payback_years: Option<f64>,
    pub payback_life_fit: LifeFit,
    pub verdict: Verdict,
    pub deciding_dimension: Dimension,
    /// Every dimension at the verdict's level, joined by `+` ("" when feasible).
    pub limiting_dimensions: String,
    pub decision_reason: String,
    #[serde(skip)]
    pub limiting: Vec<Dimension>,
}

/// The DP optimum of `scen` from `soc_sc0` (one backward pass, re-simulated); an error if it has
/// no feasible trajectory. The one DP solve of the analysis.
pub fn solve_dp(scen: &Scenario, soc_sc0: f64) -> Result<DpTrajectory> {
    let setup = DpSetup::from_scenario(scen.clone());
    let mut t = dp::solve_shared(&setup, &[soc_sc0], KernelMode::Pruned, false)?;
    let t = t.remove(0);
    if !t.feasible {
        bail!(
            "{} {} ({}, era {}): no feasible DP trajectory from SoC_sc {soc_sc0}",
            scen.preset.name,
            scen.cycle.name,
            scen.plant
                .sc
                .as_ref()
                .map_or("-".into(), |s| s.config.to_string()),
            scen.plant.era.name
        );
    }
    Ok(t)
}

/// The battery-only vehicle without SC mass in `era`: the reference of every reduction (§10).
fn battery_only(t: &Target, era: &Era) -> Result<RunSummary> {
    Ok(Scenario::with_era(&t.preset, &t.cycle, None, era)?
        .run(&mut BatteryOnly, 0.0, false)
        .summary)
}

/// One scenario in one era (the DP re-solved in it); `f_c_mhz` of the scenario's battery-only
/// P_d. `era` may be any era, e.g. one a sensitivity study modified.
fn evaluate_with(t: &Target, era: &Era, ems: &EmsPlan, f_c_mhz: f64) -> Result<Row> {
    let p = &t.preset;
    let f = &p.feasibility;
    let soc0 = p.dp.soc_final;
    let base = battery_only(t, era)?;
    let scen = Scenario::with_era(p, &t.cycle, Some(t.sc), era)?;
    let dp_run = solve_dp(&scen, soc0)?;
    let dp_s = &dp_run.run.summary;
    let ems_s = match &ems.spec {
        None => dp_s.clone(),
        Some(spec) => {
            // checked (and allowed or refused) by `plan_ems`, against this very preset and pack
            let (mut s, _) = spec.build_with(&scen, soc0, ForeignPolicy::Allow)?;
            scen.run(s.as_mut(), soc0, false).summary
        }
    };
    let pack = scen
        .plant
        .sc
        .as_ref()
        .ok_or_else(|| anyhow!("{}: no SC pack (internal error)", t.label))?;
    let sc_cost = sc_initial_cost_cny(pack.cost_basis_kwh, era.sc_cny_kwh);
    let asset = scen.plant.cost.battery_asset_cny;
    let ph = pack_physicals(p, t.sc);
    let ratios = Ratios {
        degradation_reduction_pct: reduction_pct(ems_s.capacity_loss_pct, base.capacity_loss_pct),
        cost_reduction_pct: reduction_pct(ems_s.cost_per_100km, base.cost_per_100km),
        sc_cost_ratio_pct: 100.0 * sc_cost / asset,
        mass_ratio_pct: ph.mass_ratio_pct,
        volume_ratio_pct: ph.volume_ratio_pct,
    };
    let s = Scores::new(&ratios, f);
    let decision = recommend::decide(&ratios, &s, f);
    let installed_volume = pack.volume_m3 + p.dcdc.module_m3;
    let share = |cargo: f64| (cargo > 0.0).then(|| 100.0 * installed_volume / cargo);
    let pb = payback(
        sc_cost,
        base.cost_per_100km,
        ems_s.cost_per_100km,
        p.vehicle.annual_km,
        f.vehicle_life_years,
    );
    let paper_s = t.paper.map(|i| &paper::SCENARIOS[i]);
    Ok(Row {
        label: t.label.clone(),
        vehicle: p.name.clone(),
        cycle: t.cycle.name.clone(),
        paper_cycle: paper_s.map_or(String::new(), |s| s.paper_cycle.to_string()),
        stand_in: paper_s.is_some_and(|s| s.stand_in),
        sc: t.sc.to_string(),
        sizes: t.sizes.clone(),
        era: era.name.clone(),
        battery_capacity_factor: era.battery_capacity_factor,
        ems: ems.label.clone(),
        ems_note: ems.note.clone(),
        policy: ems.policy.as_ref().map(|p| p.0.clone()),
        policy_fingerprint: ems.policy.as_ref().map(|p| p.1.clone()),
        ems_flagged: ems_s.flagged,
        soc_sc0: soc0,
        battery_only_cost_per_100km: base.cost_per_100km,
        battery_only_capacity_loss_pct: base.capacity_loss_pct,
        ems_cost_per_100km: ems_s.cost_per_100km,
        ems_capacity_loss_pct: ems_s.capacity_loss_pct,
        dp_cost_per_100km: dp_s.cost_per_100km,
        dp_degradation_reduction_pct: reduction_pct(dp_s.capacity_loss_pct, base.capacity_loss_pct),
        dp_cost_reduction_pct: reduction_pct(dp_s.cost_per_100km, base.cost_per_100km),
        degradation_reduction_pct: ratios.degradation_reduction_pct,
        cost_reduction_pct: ratios.cost_reduction_pct,
        sc_cost_ratio_pct: ratios.sc_cost_ratio_pct,
        mass_ratio_pct: ratios.mass_ratio_pct,
        volume_ratio_pct: ratios.volume_ratio_pct,
        score_degradation: s.degradation,
        score_cost: s.cost,
        score_sc_cost: s.sc_cost,
        score_mass: s.mass,
        score_placement: s.placement,
        score_mean: s.mean(),
        sc_cost_cny: sc_cost,
        battery_asset_cny: asset,
        sc_mass_kg: pack.mass_kg,
        sc_volume_m3: pack.volume_m3,
        installed_mass_kg: pack.mass_kg + p.dcdc.module_kg,
        installed_volume_m3: installed_volume,
        cargo_share_pct: share(p.vehicle.cargo_m3[0]),
        cargo_share_best_pct: share(p.vehicle.cargo_m3[1]),
        f_c_mhz,
        annual_km: p.vehicle.annual_km,
        saving_cny_per_100km: pb.saving_cny_per_100km,
        payback_km: pb.payback_km,
        payback_years: pb.payback_years,
        payback_life_fit: pb.life_fit,
        verdict: decision.verdict,
        deciding_dimension: decision.deciding,
        limiting_dimensions: decision
            .limiting
            .iter()
            .map(serde_plain)
            .collect::<Vec<_>>()
            .join("+"),
        decision_reason: decision.reason,
        limiting: decision.limiting,
    })
}

/// A unit enum's serde name ("sc_cost").
fn serde_plain<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|x| x.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// The load spectral centroid of the target's battery-only P_d (MODEL.md §13) [mHz].
fn f_c_of(t: &Target) -> Result<f64> {
    Ok(cycle_report(&t.cycle, &t.preset)
        .with_context(|| format!("{}: f_c", t.label))?
        .f_c_mhz)
}

/// One scenario in one era with an EMS choice (a hook for the sensitivities: `era` may be a
/// modified copy of a preset era).
pub fn evaluate(t: &Target, era: &Era, ems: &EmsChoice, foreign: ForeignPolicy) -> Result<Row> {
    Ok(evaluate_warned(t, era, ems, foreign)?.0)
}

/// [`evaluate`] and the warning of a foreign policy that `foreign` let fly (also in the row's
/// `ems_note`), for a caller that reports warnings apart (`hess sensitivity`).
pub fn evaluate_warned(
    t: &Target,
    era: &Era,
    ems: &EmsChoice,
    foreign: ForeignPolicy,
) -> Result<(Row, Option<String>)> {
    let plan = plan_ems(ems, t, era, foreign)?;
    let row = evaluate_with(t, era, &plan, f_c_of(t)?)?;
    Ok((row, plan.warning))
}

/// The eras of `preset` that `era` names (None: all of them), or an error listing its eras.
pub fn eras_of(preset: &Preset, era: Option<&str>) -> Result<Vec<Era>> {
    match era {
        None | Some("all") => Ok(preset.prices.era.clone()),
        Some(e) => Ok(vec![resolve_era(preset, Some(e))?]),
    }
}

/// The paper's value beside ours for one quantity of one scenario (2026 prices).
#[derive(Debug, Clone, Serialize)]
pub struct PaperComparison {
    pub scenario: String,
    pub quantity: String,
    pub ours: f64,
    pub paper: f64,
    /// ours − paper, in the quantity's unit (percentage points, mHz or score points).
    pub diff: f64,
    /// Where the paper's value comes from, and which EMS ours is.
    pub note: String,
}

/// Ours beside the paper's for every row in era "2026" with a paper scenario: the reductions, the
/// ratios of Table 4, f_c, and the scores the §12 formula gives for the paper's own numbers.
pub fn paper_comparison(rows: &[Row], targets: &[Target]) -> Vec<PaperComparison> {
    let mut out = Vec::new();
    for r in rows.iter().filter(|r| r.era == "2026") {
        let Some(t) = targets.iter().find(|t| t.label == r.label) else {
            continue;
        };
        let Some(i) = t.paper else { continue };
        let f = &t.preset.feasibility;
        let pf = &paper::FEASIBILITY[i];
        let ps = &paper::SCENARIOS[i];
        let ems = format!("ours: {}", r.ems);
        let size = if r.sc == ps.paper_sc {
            String::new()
        } else {
            format!("; ours at {} vs the paper's {}", r.sc, ps.paper_sc)
        };
        let t4 = paper::TABLE4.iter().find(|e| e.0 == ps.vehicle);
        let paper_cost = paper::drl_bc_cost_reduction_pct(i);
        let mut put = |quantity: &str, ours: f64, paper: f64, note: String| {
            out.push(PaperComparison {
                scenario: r.label.clone(),
                quantity: quantity.into(),
                ours,
                paper,
                diff: ours - paper,
                note,
            })
        };
        put(
            "degradation reduction [%]",
            r.degradation_reduction_pct,
            pf.degradation_reduction_pct,
            format!("paper: DRL-BC, §4.1 text; {ems}{size}"),
        );
        put(
            "operation-cost reduction [%]",
            r.cost_reduction_pct,
            paper_cost,
            format!("paper: tab_comp DRL-BC vs battery-only; {ems}{size}"),
        );
        if let Some(e) = t4 {
            put(
                "m_sc/m_bat [%]",
                r.mass_ratio_pct,
                e.8,
                format!("paper: Table 4 text{size}"),
            );
            put(
                "Vol_sc/Vol_bat [%]",
                r.volume_ratio_pct,
                e.9,
                format!("paper: Table 4 text{size}"),
            );
        }
        if let Some(fc) = pf.f_c_mhz {
            put("f_c [mHz]", r.f_c_mhz, fc, "paper: Fig. 14 text".into());
        }
        let derived = "paper-derived: the §12 formula on the paper's value";
        put(
            "score: degradation reduction",
            r.score_degradation,
            linear_score(pf.degradation_reduction_pct, f.degradation_reduction_pct),
            derived.into(),
        );
        put(
            "score: operation-cost reduction",
            r.score_cost,
            linear_score(paper_cost, f.cost_reduction_pct),
            derived.into(),
        );
        if let Some(e) = t4 {
            put(
                "score: mass efficiency",
                r.score_mass,
                linear_score(e.8, f.mass_ratio_pct),
                derived.into(),
            );
            put(
                "score: placement feasibility",
                r.score_placement,
                linear_score(e.9, f.volume_ratio_pct),
                derived.into(),
            );
        }
    }
    out
}

/// An era's price point on a break-even map.
#[derive(Debug, Clone, Serialize)]
pub struct EraPoint {
    pub era: String,
    pub battery_cny_kwh: f64,
    pub sc_cny_kwh: f64,
    /// The net reduction at the era's prices (its own DP) [%].
    pub net_reduction_pct: f64,
}

/// MODEL.md §12 break-even map of one vehicle: the operation-cost reduction net of the SC
/// investment over battery price × SC price, and the SC price at which it meets the threshold.
#[derive(Debug, Clone, Serialize)]
pub struct BreakEvenMap {
    pub label: String,
    pub vehicle: String,
    pub cycle: String,
    pub sc: String,
    /// The battery technology of the map (the default era's capacity factor).
    pub battery_capacity_factor: f64,
    /// The distance the SC investment is spread over: annual_km × the shorter vehicle life [km].
    pub life_km: f64,
    pub threshold_pct: f64,
    pub battery_cny_kwh: Vec<f64>,
    pub sc_cny_kwh: Vec<f64>,
    pub battery_only_cost_per_100km: Vec<f64>,
    /// The DP re-solved at each battery price.
    pub dp_cost_per_100km: Vec<f64>,
    pub gross_reduction_pct: Vec<f64>,
    /// [battery price][SC price] [%].
    pub net_reduction_pct: Vec<Vec<f64>>,
    /// Per battery price: the SC price at which the net reduction meets the threshold (None: not
    /// even with a free SC) [CNY/kWh].
    pub threshold_sc_cny_kwh: Vec<Option<f64>>,
    /// The eras of the same battery technology, at their prices.
    pub eras: Vec<EraPoint>,
}

/// The life distance of MODEL.md §12's break-even map [km].
fn life_km(p: &Preset) -> f64 {
    p.vehicle.annual_km * p.feasibility.vehicle_life_years[0]
}

/// The break-even map of `t` (one DP solve per battery price of the preset's grid; `rows`: the
/// era rows of the same target, for the era points).
pub fn breakeven_map(t: &Target, rows: &[Row]) -> Result<BreakEvenMap> {
    let p = &t.preset;
    let f = &p.feasibility;
    let base_era = p.default_era().clone();
    let batteries = log_space(
        f.breakeven_battery_cny_kwh[0],
        f.breakeven_battery_cny_kwh[1],
        f.breakeven_battery_points,
    );
    let scs = log_space(
        f.breakeven_sc_cny_kwh[0],
        f.breakeven_sc_cny_kwh[1],
        f.breakeven_sc_points,
    );
    let soc0 = p.dp.soc_final;
    let costs: Vec<(f64, f64)> = batteries
        .par_iter()
        .map(|&b| -> Result<(f64, f64)> {
            let era = Era {
                name: format!("battery {b:.0} CNY/kWh"),
                battery_cny_kwh: b,
                ..base_era.clone()
            };
            let bo = battery_only(t, &era)?.cost_per_100km;
            let scen = Scenario::with_era(p, &t.cycle, Some(t.sc), &era)?;
            Ok((bo, solve_dp(&scen, soc0)?.run.summary.cost_per_100km))
        })
        .collect::<Result<_>>()?;
    let basis = ScPack::new(&p.sc_cell, t.sc).cost_basis_kwh;
    let life = life_km(p);
    let threshold = f.commercial_threshold_pct;
    let net = costs
        .iter()
        .map(|&(bo, dp)| {
            scs.iter()
                .map(|&s| net_reduction_pct(bo, dp, sc_initial_cost_cny(basis, s), life))
                .collect()
        })
        .collect();
    let eras = rows
        .iter()
        .filter(|r| {
            r.label == t.label && r.battery_capacity_factor == base_era.battery_capacity_factor
        })
        .filter_map(|r| {
            let e = p.era(&r.era)?;
            Some(EraPoint {
                era: r.era.clone(),
                battery_cny_kwh: e.battery_cny_kwh,
                sc_cny_kwh: e.sc_cny_kwh,
                net_reduction_pct: net_reduction_pct(
                    r.battery_only_cost_per_100km,
                    r.dp_cost_per_100km,
                    r.sc_cost_cny,
                    life,
                ),
            })
        })
        .collect();
    Ok(BreakEvenMap {
        label: t.label.clone(),
        vehicle: p.name.clone(),
        cycle: t.cycle.name.clone(),
        sc: t.sc.to_string(),
        battery_capacity_factor: base_era.battery_capacity_factor,
        life_km: life,
        threshold_pct: threshold,
        threshold_sc_cny_kwh: costs
            .iter()
            .map(|&(bo, dp)| threshold_sc_price(bo, dp, basis, life, threshold))
            .collect(),
        gross_reduction_pct: costs
            .iter()
            .map(|&(bo, dp)| reduction_pct(dp, bo))
            .collect(),
        battery_only_cost_per_100km: costs.iter().map(|c| c.0).collect(),
        dp_cost_per_100km: costs.iter().map(|c| c.1).collect(),
        battery_cny_kwh: batteries,
        sc_cny_kwh: scs,
        net_reduction_pct: net,
        eras,
    })
}

/// The thresholds the verdicts and the claims used (of the first target's preset).
#[derive(Debug, Clone, Serialize)]
pub struct Thresholds {
    pub commercial_threshold_pct: f64,
    pub marginal_band_pct: f64,
    pub veto_score: f64,
    pub marginal_score: f64,
    pub vehicle_life_years: [f64; 2],
}

/// The result of `hess feasibility`.
#[derive(Debug, Clone, Serialize)]
pub struct FeasibilityReport {
    pub thresholds: Thresholds,
    /// One row per scenario and era, scenarios in order, eras in preset order.
    pub rows: Vec<Row>,
    /// The paper's conclusions checked against the rows.
    pub claims: Vec<ClaimCheck>,
    pub paper_comparison: Vec<PaperComparison>,
    /// One per vehicle (its first scenario), if asked for.
    pub breakeven: Vec<BreakEvenMap>,
    /// What the reader must know before trusting a row: a policy trained for another vehicle,
    /// pack or converter that `--allow-foreign-policy` let fly (also in that row's `ems_note`).
    pub warnings: Vec<String>,
    /// Wall time of the analysis [s].
    pub run_time_s: f64,
}

/// `hess feasibility`: every target in every era of `opts` (in parallel), the claims, the paper
/// comparison and the break-even maps.
pub fn analyse(targets: &[Target], opts: &Options) -> Result<FeasibilityReport> {
    let t0 = Instant::now();
    let first = targets
        .first()
        .ok_or_else(|| anyhow!("the feasibility analysis needs a scenario"))?;
    let mut jobs = Vec::new();
    let mut warnings: Vec<String> = Vec::new();
    for t in targets {
        let fc = f_c_of(t)?;
        for era in eras_of(&t.preset, opts.era.as_deref()).with_context(|| t.label.clone())? {
            let plan = plan_ems(&opts.ems, t, &era, opts.foreign)?;
            crate::sim::strategy::foreign::note_once(&mut warnings, plan.warning.clone());
            jobs.push((t, era, plan, fc));
        }
    }
    let rows: Vec<Row> = jobs
        .par_iter()
        .map(|(t, era, plan, fc)| {
            evaluate_with(t, era, plan, *fc)
                .with_context(|| format!("{} in era {}", t.label, era.name))
        })
        .collect::<Result<_>>()?;
    let f = &first.preset.feasibility;
    let claims = recommend::check_claims(&rows, f);
    let paper_comparison = paper_comparison(&rows, targets);
    let mut breakeven = Vec::new();
    if opts.breakeven {
        let mut seen: Vec<&str> = Vec::new();
        for t in targets {
            if seen.contains(&t.preset.name.as_str()) {
                continue;
            }
            seen.push(&t.preset.name);
            breakeven.push(
                breakeven_map(t, &rows).with_context(|| format!("{}: break-even map", t.label))?,
            );
        }
    }
    Ok(FeasibilityReport {
        thresholds: Thresholds {
            commercial_threshold_pct: f.commercial_threshold_pct,
            marginal_band_pct: f.marginal_band_pct,
            veto_score: f.veto_score,
            marginal_score: f.marginal_score,
            vehicle_life_years: f.vehicle_life_years,
        },
        rows,
        claims,
        paper_comparison,
        breakeven,
        warnings,
        run_time_s: t0.elapsed().as_secs_f64(),
    })
}
