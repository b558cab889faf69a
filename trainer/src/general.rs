//! General policies (issue 20): one actor per vehicle (and era), trained by behavioural cloning
//! of the DP with DAgger on a *pool* of drives — the class's training cycles of the held-out
//! split (`cycles/split.toml`, [`hess::cycle::split`]), from many initial SoC_sc — and selected
//! on *validation* runs only (the class's validation cycles from the target SoC and the training
//! cycles from other starts). Test cycles are never read here ([`Split::check_trainable`]);
//! their figures come from `hess policies`, which flies the shipped blob on them.
//!
//! Why BC + DAgger and not one scenario's TD3: every pool drive has its own exact DP, whose
//! feedback policy labels any state the actor reaches on that drive, so the actor learns the
//! split the DP would choose across drives rather than the one trajectory of one cycle.
//! P_d's normalisation (μ, σ, carried in the blob) and the learner's input scaling are pooled
//! over the training drives.

use crate::bc::{self, FitConfig, FitState, Sample};
use crate::dataset::{Labeller, Weighting};
use crate::eval::{self, Episode, Selection, Visit};
use crate::export::{self, Provenance};
use crate::log::{self, LogRow};
use crate::nets::Actor;
use crate::rng::SplitMix64;
use crate::scaling::InputScaling;
use crate::train::Progress;
use anyhow::{bail, ensure, Context, Result};
use burn::optim::{AdamConfig, ModuleOptimizer};
use hess::cycle::split::{Class, Role, Split};
use hess::cycle::Cycle;
use hess::dp::DpSetup;
use hess::ems::expert::DpExpert;
use hess::sim::env::{Env, Sensing};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Everything that defines a general run (recorded in its JSON).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GeneralConfig {
    pub vehicle: String,
    pub sc: String,
    /// Era of the prices and cells (None: the preset's default era).
    pub era: Option<String>,
    pub seed: u64,
    /// SoC_sc,0 of the DP expert's rollouts on every training drive.
    pub expert_starts: Vec<f64>,
    /// DAgger rounds after the first fit.
    pub dagger_rounds: u32,
    /// DAgger rollouts per training drive and round, from SoC_sc,0 drawn uniformly over
    /// `dagger_start_range` (seeded).
    pub dagger_rollouts: u32,
    pub dagger_start_range: (f64, f64),
    /// Share of DAgger rollouts flown with what a real controller sees ([`Sensing`]): the
    /// expected trip off by up to ±`trip_error` (uniform) or, with probability
    /// `unknown_trip_share`, unknown (τ̂ = 0), and sensor noise of `noise_frac`. The labels
    /// stay the DP's at the true state, so the actor learns to act well on what it measures.
    pub robust_share: f64,
    pub trip_error: f64,
    pub unknown_trip_share: f64,
    pub noise_frac: f64,
    pub updates_initial: u64,
    pub updates_per_round: u64,
    pub fit: FitConfig,
    /// How BC samples are weighted ([`Weighting`]).
    pub weighting: Weighting,
    /// Evaluate (a selection candidate) every this many updates.
    pub eval_every: u64,
    /// Synthetic drives (`hess cycle synth`, fitted to the class's `synth_like` training
    /// cycles) added to the training pool and to the validation runs, and their length \[s\].
    /// Seeds are drawn from the run's seed, so the pool is part of the configuration.
    pub synth_train: u32,
    pub synth_validation: u32,
    pub synth_duration_s: u32,
    /// Tempo factors of the synthetic drives' sources (`Cycle::tempo_scaled`, a faster driver
    /// on the same roads): synthetic drive i of each role is fitted to the `synth_like` cycles
    /// driven `synth_tempo[i % len]` times as fast. `[1.0]` fits the cycles as they are. Why:
    /// no training cycle goes faster than its fastest phase, so without this a policy never
    /// sees a faster motorway's demand.
    pub synth_tempo: Vec<f64>,
    /// SoC_sc,0 of the validation runs on the training cycles (not the target: the target-start
    /// runs on training cycles are training figures, not selection ones).
    pub validation_starts: Vec<f64>,
    /// The band around the target SoC_sc a general policy must end in (issue 20: ±0.02).
    pub band: f64,
    pub backend: String,
}

impl GeneralConfig {
    /// The defaults for `vehicle` with pack `sc`.
    pub fn new(vehicle: &str, sc: &str, era: Option<&str>, seed: u64) -> Self {
        Self {
            vehicle: vehicle.into(),
            sc: sc.into(),
            era: era.map(str::to_owned),
            seed,
            expert_starts: (0..9).map(|i| 0.55 + 0.05 * f64::from(i)).collect(),
            dagger_rounds: 8,
            dagger_rollouts: 4,
            dagger_start_range: (0.6, 0.9),
            robust_share: 0.5,
            trip_error: 0.2,
            unknown_trip_share: 0.25,
            noise_frac: 0.01,
            updates_initial: 20_000,
            updates_per_round: 8_000,
            fit: FitConfig::default(),
            weighting: Weighting::Uniform,
            eval_every: crate::train::EVAL_EVERY,
            synth_train: 6,
            synth_validation: 2,
            synth_duration_s: 1800,
            synth_tempo: vec![1.0],
            validation_starts: vec![0.65, 0.85],
            band: 0.02,
            backend: crate::backend::BACKEND.into(),
        }
    }

    fn total_updates(&self) -> u64 {
        self.updates_initial + u64::from(self.dagger_rounds) * self.updates_per_round
    }

    fn check(&self) -> Result<()> {
        ensure!(
            !self.expert_starts.is_empty(),
            "general: at least one expert start"
        );
        ensure!(
            !self.synth_tempo.is_empty(),
            "general: synth_tempo needs at least one factor ([1.0]: the sources as they are)"
        );
        ensure!(
            self.fit.batch > 0 && self.eval_every > 0,
            "general: batch and eval_every must be > 0"
        );
        let (a, b) = self.dagger_start_range;
        ensure!(
            a.is_finite() && b.is_finite() && a <= b,
            "general: dagger_start_range must be finite with lo ≤ hi"
        );
        ensure!(
            self.band.is_finite() && self.band > 0.0,
            "general: band must be > 0"
        );
        for (k, v, hi) in [
            ("robust_share", self.robust_share, 1.0),
            ("trip_error", self.trip_error, 0.9),
            ("unknown_trip_share", self.unknown_trip_share, 1.0),
            ("noise_frac", self.noise_frac, 0.5),
        ] {
            ensure!(
                v.is_finite() && (0.0..=hi).contains(&v),
                "general: {k} must lie in [0, {hi}]"
            );
        }
        Ok(())
    }

    /// Override settings from a JSON object merged into this configuration (`--set`).
    pub fn merged(&self, patch: &serde_json::Value) -> Result<Self> {
        let mut v = serde_json::to_value(self)?;
        crate::train::merge_json(&mut v, patch);
        crate::settings::check(
            patch,
            &v,
            &crate::settings::general(),
            crate::settings::FIXED_GENERAL,
        )?;
        let c: Self = serde_json::from_value(v).context("--set")?;
        c.check()?;
        Ok(c)
    }

    /// The blob's stem: `<vehicle>` or `<vehicle>-<era>`.
    pub fn stem(&self) -> String {
        match &self.era {
            Some(e) => format!("{}-{e}", self.vehicle),
            None => self.vehicle.clone(),
        }
    }
}

/// Where a general run writes: `DIR/general/<stem>.{bin,json,log.csv,log.svg}`.
pub fn outputs(dir: &Path, cfg: &GeneralConfig) -> (PathBuf, PathBuf, PathBuf) {
    let base = dir.join("general").join(cfg.stem());
    (
        base.with_extension("bin"),
        base.with_extension("json"),
        log::with_suffix(&base, "log"),
    )
}

/// One drive of the pool: a cycle of the split in one role.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct DriveInfo {
    pub cycle: String,
    pub role: Role,
    /// For a synthetic drive: the cycles it was fitted to and its seed.
    pub synth_like: Option<Vec<String>>,
    pub synth_seed: Option<u64>,
    /// For a synthetic drive fitted to tempo-scaled sources: the factor (absent: 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub synth_tempo: Option<f64>,
    pub steps: usize,
    pub distance_km: f64,
}

/// One validation (or training-figure) run of the shipped actor: a drive from a start.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunFigure {
    pub cycle: String,
    pub role: Role,
    pub soc_sc0: f64,
    /// The DP's corrected cost of the same drive from the same start \[CNY\].
    pub dp_corrected_cost_cny: f64,
    pub f32: Episode,
    pub int: Episode,
    pub gap_pct: f64,
    pub gap_int_pct: f64,
    /// Final SoC_sc within ±band of the target, per path.
    pub in_band: bool,
    pub in_band_int: bool,
}

/// What a finished general run reports (written beside the blob).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GeneralSummary {
    pub config: GeneralConfig,
    pub provenance: String,
    pub source_revision: String,
    pub blob: String,
    pub blob_bytes: usize,
    /// The class of the held-out split, as it was when this policy was trained.
    pub split: Class,
    pub drives: Vec<DriveInfo>,
    /// The shipped actor's runs: validation (what selected it) and training (from the target).
    pub runs: Vec<RunFigure>,
    pub shipped_step: u64,
    pub updates: u64,
    pub bc_samples: usize,
    pub wall_s: f64,
}

/// A drive with its DP.
struct Drive<'s> {
    info: DriveInfo,
    setup: &'s DpSetup,
    expert: Option<DpExpert<'s>>,
}

/// What every drive's labeller shares.
#[derive(Clone, Copy)]
struct Lab {
    weighting: Weighting,
    scaling: InputScaling,
    rating: f64,
    soc_target: f64,
}

impl Lab {
    /// The labeller of a training drive (its DP expert).
    fn of<'e, 's>(&self, d: &'e Drive<'s>) -> Result<Labeller<'e, 's>> {
        let expert = d.expert.as_ref().context("training drive without its DP")?;
        Ok(Labeller {
            expert,
            scaling: self.scaling,
            rating_w: self.rating,
            soc_target: self.soc_target,
            weighting: self.weighting,
        })
    }
}

/// A run of the selection set: a drive, a start, the DP's corrected cost from it.
#[derive(Clone, Copy)]
struct RunSpec {
    drive: usize,
    soc_sc0: f64,
    dp_corrected_cny: f64,
}

/// The DP's corrected cost of `setup` from each of `starts` (NaN where infeasible).
fn dp_corrected(setup: &DpSetup, starts: &[f64]) -> Result<Vec<f64>> {
    let (_, trajs) = hess::dp::solve(setup, starts, hess::dp::KernelMode::Pruned, false)?;
    Ok(trajs
        .iter()
        .map(|t| {
            if t.feasible {
                t.run.summary.corrected_cost_cny()
            } else {
                f64::NAN
            }
        })
        .collect())
}

/// The selection score of a candidate: runs whose f32 episode ends in the band (more is
/// better), then the mean over runs of the worse path's gap (lower is better).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct Score {
    in_band: usize,
    mean_worst_gap_pct: f64,
    max_worst_gap_pct: f64,
}

impl Score {
    fn better(&self, o: &Score) -> bool {
        (self.in_band, -self.mean_worst_gap_pct) > (o.in_band, -o.mean_worst_gap_pct)
    }
}

/// Train the general policy of `cfg`, writing into `dir/general/`.
pub fn run(cfg: &GeneralConfig, dir: &Path, progress: &dyn Progress) -> Result<GeneralSummary> {
    cfg.check()?;
    let t0 = Instant::now();
    let split = Split::builtin()?;
    let class = split
        .class_of(&cfg.vehicle)
        .with_context(|| {
            format!(
                "vehicle `{}` has no class in cycles/split.toml: a general policy needs the \
                 class's training and validation cycles",
                cfg.vehicle
            )
        })?
        .clone();
    let preset = hess::config::Preset::load(&cfg.vehicle)?;
    // The pool: training and validation cycles, each through the split's gate.
    let mut cycles: Vec<(Cycle, Role)> = Vec::new();
    for (name, role) in class.drives().filter(|&(_, r)| r != Role::Test) {
        split.check_trainable(&cfg.vehicle, name, "pool")?;
        cycles.push((Cycle::builtin(name)?, role));
    }
    // Synthetic drives, fitted to training cycles only.
    let mut synth_meta: Vec<Option<(u64, f64)>> = vec![None; cycles.len()];
    if cfg.synth_train + cfg.synth_validation > 0 {
        if class.synth_like.is_empty() {
            bail!(
                "class `{}` lists no synth_like cycles (cycles/split.toml); set synth_train and \
                 synth_validation to 0",
                class.name
            );
        }
        for n in &class.synth_like {
            split.check_trainable(&cfg.vehicle, n, "synthesis")?;
        }
        for (n, role, stream) in [
            (cfg.synth_train, Role::Train, "synth-train"),
            (cfg.synth_validation, Role::Validation, "synth-validation"),
        ] {
            let mut rng = SplitMix64::stream(cfg.seed, stream);
            for i in 0..n {
                let seed = rng.next_u64() % 1_000_000;
                let tempo = cfg.synth_tempo[i as usize % cfg.synth_tempo.len()];
                let opts = hess::cycle::synth::SynthOptions {
                    seed,
                    duration_s: cfg.synth_duration_s,
                };
                let c = hess::cycle::synth::synthesize_builtin(&class.synth_like, tempo, &opts)
                    .with_context(|| format!("synthetic drive (seed {seed})"))?;
                cycles.push((c, role));
                synth_meta.push(Some((seed, tempo)));
            }
        }
    }
    let setups: Vec<DpSetup> = cycles
        .iter()
        .map(|(c, _)| {
            let inputs = hess::sim::scenario::ScenarioInputs::new(
                preset.clone(),
                c.clone(),
                Some(&cfg.sc),
                cfg.era.as_deref(),
                None,
            )?;
            Ok(DpSetup::from_scenario(inputs.scenario()?))
        })
        .collect::<Result<_>>()?;
    let mut drives: Vec<Drive> = Vec::new();
    for (((c, role), setup), synth_seed) in cycles.iter().zip(&setups).zip(&synth_meta) {
        let expert = if *role == Role::Train {
            Some(DpExpert::new(setup).with_context(|| format!("DP expert of {}", c.name))?)
        } else {
            None
        };
        drives.push(Drive {
            info: DriveInfo {
                cycle: c.name.clone(),
                role: *role,
                synth_like: synth_seed.map(|_| class.synth_like.clone()),
                synth_seed: synth_seed.map(|(s, _)| s),
                synth_tempo: synth_seed.and_then(|(_, f)| (f != 1.0).then_some(f)),
                steps: c.steps(),
                distance_km: setup.scenario.demand.distance_km(),
            },
            setup,
            expert,
        });
    }
    let train_scens: Vec<&hess::sim::scenario::Scenario> = drives
        .iter()
        .filter(|d| d.info.role == Role::Train)
        .map(|d| &d.setup.scenario)
        .collect();
    let norm = Env::pooled_normalisation(&train_scens);
    let mut envs: Vec<Env> = drives
        .iter()
        .map(|d| Env::new(&d.setup.scenario, norm))
        .collect::<Result<_>>()?;
    let train_ix: Vec<usize> = (0..drives.len())
        .filter(|&i| drives[i].info.role == Role::Train)
        .collect();
    let scaling = {
        let mut v: Vec<&mut Env> = envs
            .iter_mut()
            .enumerate()
            .filter(|(i, _)| train_ix.contains(i))
            .map(|(_, e)| e)
            .collect();
        InputScaling::from_envs(&mut v)
    };
    let rating = envs[0].rating_w();
    let (soc_target, _) = envs[0].soc_target();

    // The selection set (validation runs) and the training-figure runs, with their DPs.
    let mut selection_runs = Vec::new();
    let mut training_runs = Vec::new();
    for (i, d) in drives.iter().enumerate() {
        let starts: Vec<f64> = match d.info.role {
            Role::Train => std::iter::once(soc_target)
                .chain(cfg.validation_starts.iter().copied())
                .collect(),
            _ => vec![soc_target],
        };
        let dp = dp_corrected(d.setup, &starts)?;
        for (&x, &c) in starts.iter().zip(&dp) {
            if !c.is_finite() {
                bail!(
                    "the DP of {} {} from SoC_sc {x} has no feasible trajectory",
                    cfg.vehicle,
                    d.info.cycle
                );
            }
            let r = RunSpec {
                drive: i,
                soc_sc0: x,
                dp_corrected_cny: c,
            };
            if d.info.role == Role::Train && x == soc_target {
                training_runs.push(r);
            } else {
                selection_runs.push(r);
            }
        }
    }
    ensure!(!selection_runs.is_empty(), "general: no validation runs");

    let td = crate::backend::train_device();
    let pd = crate::backend::device();
    let mut actor = Actor::new(cfg.seed, &td);
    let mut opt: ModuleOptimizer = AdamConfig::new().with_epsilon(1e-8).init();
    let mut fit_state = FitState::default();
    let mut rng_bc = SplitMix64::stream(cfg.seed, "bc-shuffle");
    let mut rng_starts = SplitMix64::stream(cfg.seed, "general-dagger-starts");
    let lab = Lab {
        weighting: cfg.weighting,
        scaling,
        rating,
        soc_target,
    };
    let mut data: Vec<Sample> = Vec::new();
    for &i in &train_ix {
        let lab = lab.of(&drives[i])?;
        let mut visits: Vec<Visit> = Vec::new();
        for &x in &cfg.expert_starts {
            let (v, _) = lab.expert_rollout(&mut envs[i], x);
            visits.extend(v);
        }
        data.extend(lab.label(&visits));
    }

    let total = cfg.total_updates();
    progress.set_stage("general-bc", total);
    let mut best: Option<(Score, Vec<u8>, u64)> = None;
    let mut log_rows: Vec<LogRow> = Vec::new();
    let mut t = 0_u64;
    for round in 0..=cfg.dagger_rounds {
        let n_round = if round == 0 {
            cfg.updates_initial
        } else {
            cfg.updates_per_round
        };
        let mut done = 0;
        while done < n_round {
            let n = cfg.eval_every.min(n_round - done);
            let (a, loss) = bc::fit(
                actor,
                &mut opt,
                &data,
                &cfg.fit,
                &mut fit_state,
                n,
                t,
                total,
                &mut rng_bc,
                &td,
            )?;
            actor = a;
            done += n;
            t += n;
            let net = export::to_controller(&actor, &scaling)?;
            let figs = fly(
                &mut envs,
                &drives,
                &net,
                &selection_runs,
                soc_target,
                cfg.band,
            )?;
            let score = score(&figs);
            let mean = |f: &dyn Fn(&RunFigure) -> f64| {
                figs.iter().map(f).sum::<f64>() / figs.len().max(1) as f64
            };
            log_rows.push(LogRow {
                phase: if round == 0 { "bc" } else { "dagger" }.into(),
                step: t,
                env_steps: 0,
                episode_cost_cny: mean(&|f| f.f32.cost_cny),
                corrected_cost_cny: mean(&|f| f.f32.corrected_cost_cny),
                gap_pct: mean(&|f| f.gap_pct),
                gap_int_pct: mean(&|f| f.gap_int_pct),
                final_soc_sc: mean(&|f| f.f32.final_soc_sc),
                success: figs.iter().all(|f| f.in_band),
                success_int: figs.iter().all(|f| f.in_band_int),
                critic_loss: f64::NAN,
                bc_loss: loss,
                lambda_bc: f64::NAN,
                wall_s: t0.elapsed().as_secs_f64(),
            });
            if best.as_ref().is_none_or(|(b, _, _)| score.better(b)) {
                best = Some((score, crate::checkpoint::module_bytes(&actor)?, t));
            }
            if let Some((b, _, _)) = &best {
                progress.set_position(
                    t,
                    &format!(
                        "best: {}/{} in band, mean gap {:+.2}% (max {:+.2}%)",
                        b.in_band,
                        selection_runs.len(),
                        b.mean_worst_gap_pct,
                        b.max_worst_gap_pct
                    ),
                );
            }
        }
        if round < cfg.dagger_rounds {
            let net = export::to_controller(&actor, &scaling)?;
            for &i in &train_ix {
                let lab = lab.of(&drives[i])?;
                let mut visits = Vec::new();
                for _ in 0..cfg.dagger_rollouts {
                    let (lo, hi) = cfg.dagger_start_range;
                    let x = rng_starts.range(lo, hi);
                    let sensing = robust_sensing(cfg, &mut rng_starts);
                    envs[i].set_sensing(sensing)?;
                    let (v, _) = lab.actor_rollout(&mut envs[i], &net, x);
                    envs[i].set_sensing(Sensing::default())?;
                    visits.extend(v);
                }
                data.extend(lab.label(&visits));
            }
        }
    }
    let (_, bytes, step) = best.context("no actor was evaluated")?;
    let actor = crate::checkpoint::load_module(Actor::new(0, &pd), &bytes, "best_actor")?;
    let method = format!(
        "bc-general{}",
        cfg.era
            .as_deref()
            .map_or(String::new(), |e| format!("-{e}"))
    );
    let prov = Provenance {
        method: &method,
        vehicle: &cfg.vehicle,
        cycle: "general",
        sc: &cfg.sc,
        seed: cfg.seed,
        steps: step,
    };
    let policy = export::policy(&actor, &scaling, norm, rating, &prov)?;
    let all_runs: Vec<RunSpec> = training_runs
        .iter()
        .chain(&selection_runs)
        .copied()
        .collect();
    let runs = fly(
        &mut envs,
        &drives,
        &policy.net,
        &all_runs,
        soc_target,
        cfg.band,
    )?;
    let (blob, summary_path, log_stem) = outputs(dir, cfg);
    if let Some(d) = blob.parent() {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let n = export::write(&blob, &policy)?;
    log::write(
        &log_stem,
        &format!(
            "general {} {}: mean over the validation runs",
            cfg.stem(),
            cfg.sc
        ),
        &log_rows,
        log::Band {
            target: soc_target,
            tol: cfg.band,
        },
    )?;
    let summary = GeneralSummary {
        config: cfg.clone(),
        provenance: policy.meta.provenance.as_str().to_owned(),
        source_revision: export::SOURCE_REVISION.into(),
        blob: blob.display().to_string(),
        blob_bytes: n,
        split: class,
        drives: drives.iter().map(|d| d.info.clone()).collect(),
        runs,
        shipped_step: step,
        updates: t,
        bc_samples: data.len(),
        wall_s: t0.elapsed().as_secs_f64(),
    };
    hess::io::atomic::write_atomic(
        &summary_path,
        (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
    )?;
    Ok(summary)
}

/// The sensing of one DAgger rollout (exact for a share 1 − `robust_share`).
fn robust_sensing(cfg: &GeneralConfig, rng: &mut SplitMix64) -> Sensing {
    if rng.unit() >= cfg.robust_share {
        return Sensing::default();
    }
    let trip_factor = if rng.unit() < cfg.unknown_trip_share {
        None
    } else {
        Some(rng.range(1.0 - cfg.trip_error, 1.0 + cfg.trip_error))
    };
    Sensing {
        trip_factor,
        noise_frac: cfg.noise_frac,
        seed: rng.next_u64(),
    }
}

/// Fly `net` on every run (both paths).
fn fly(
    envs: &mut [Env<'_>],
    drives: &[Drive<'_>],
    net: &controller::Actor,
    runs: &[RunSpec],
    soc_target: f64,
    band: f64,
) -> Result<Vec<RunFigure>> {
    runs.iter()
        .map(|r| {
            let Selection { f32, int } = eval::both_paths(&mut envs[r.drive], net, r.soc_sc0)?;
            let d = &drives[r.drive].info;
            Ok(RunFigure {
                cycle: d.cycle.clone(),
                role: d.role,
                soc_sc0: r.soc_sc0,
                dp_corrected_cost_cny: r.dp_corrected_cny,
                gap_pct: eval::gap_pct(f32.corrected_cost_cny, r.dp_corrected_cny),
                gap_int_pct: eval::gap_pct(int.corrected_cost_cny, r.dp_corrected_cny),
                in_band: (f32.final_soc_sc - soc_target).abs() <= band,
                in_band_int: (int.final_soc_sc - soc_target).abs() <= band,
                f32,
                int,
            })
        })
        .collect()
}

fn score(figs: &[RunFigure]) -> Score {
    let worst: Vec<f64> = figs.iter().map(|f| f.gap_pct.max(f.gap_int_pct)).collect();
    Score {
        in_band: figs.iter().filter(|f| f.in_band).count(),
        mean_worst_gap_pct: worst.iter().sum::<f64>() / worst.len().max(1) as f64,
        max_worst_gap_pct: worst.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The held-out split keeps every paper scenario's own cycle trainable (the specialists of
    /// Table tab_comp), and the trainer refuses a test cycle for both kinds of run.
    #[test]
    fn paper_cycles_train_and_test_cycles_are_refused() {
        let s = Split::builtin().unwrap();
        for p in &hess::paper::SCENARIOS {
            assert_eq!(s.role(p.vehicle, p.cycle), Role::Train, "{}", p.label);
        }
        let cfg = crate::train::TrainConfig::new(
            crate::train::Method::Bc,
            "sedan",
            "wltc_3b",
            "109s1p",
            42,
            Some(10),
        );
        let dir = std::env::temp_dir().join(format!("hess-split-{}", std::process::id()));
        let out = crate::train::Outputs::new(&dir, cfg.method, "sedan", "wltc_3b", "109s1p");
        let e = crate::train::run(
            &cfg,
            &out,
            &crate::train::RunOptions::default(),
            &crate::train::Quiet,
        )
        .unwrap_err();
        assert!(
            format!("{e:#}").contains("`wltc_3b` is a test cycle of the `car` class"),
            "{e:#}"
        );
        assert!(!dir.exists(), "a refused run wrote {}", dir.display());
    }

    /// A small general run end to end: the pool is the class's training drives plus synthetic
    /// ones, never a test cycle; blob, JSON and log are written; every reported run is a
    /// training or validation run with finite figures.
    #[test]
    fn small_general_run_writes_a_policy_from_training_and_validation_drives_only() {
        let mut cfg = GeneralConfig::new("bus", "166s1p", None, 7);
        cfg.expert_starts = vec![0.75];
        cfg.updates_initial = 500;
        cfg.updates_per_round = 500;
        cfg.dagger_rounds = 1;
        cfg.dagger_rollouts = 1;
        cfg.synth_train = 1;
        cfg.synth_validation = 1;
        cfg.synth_duration_s = 600;
        let dir = std::env::temp_dir().join(format!("hess-general-{}", std::process::id()));
        let s = run(&cfg, &dir, &crate::train::Quiet).unwrap();
        let (blob, json, log_stem) = outputs(&dir, &cfg);
        assert!(blob.is_file() && json.is_file());
        assert!(crate::log::with_suffix(&log_stem, "csv").is_file());
        let split = Split::builtin().unwrap();
        let test = &split.class_of("bus").unwrap().test;
        assert!(s.drives.iter().all(|d| !test.contains(&d.cycle)));
        assert_eq!(
            s.drives.iter().filter(|d| d.synth_seed.is_some()).count(),
            2
        );
        assert!(s
            .runs
            .iter()
            .all(|r| r.role != Role::Test && r.gap_pct.is_finite() && r.gap_int_pct.is_finite()));
        assert!(
            s.provenance.contains("bus/general/166s1p"),
            "{}",
            s.provenance
        );
        let back: GeneralSummary =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(back.config, cfg);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn general_config_rejects_bad_settings() {
        let c = GeneralConfig::new("sedan", "109s1p", None, 42);
        assert_eq!(c.stem(), "sedan");
        assert_eq!(
            GeneralConfig::new("sedan", "109s1p", Some("2030"), 42).stem(),
            "sedan-2030"
        );
        for patch in [
            serde_json::json!({"band": 0.0}),
            serde_json::json!({"expert_starts": []}),
            serde_json::json!({"dagger_start_range": [0.9, 0.6]}),
            serde_json::json!({"nope": 1}),
        ] {
            assert!(c.merged(&patch).is_err(), "{patch}");
        }
    }
}
