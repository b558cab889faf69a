//! One training run: a method (BC, TD3, DRL-BC) on one scenario, from its configuration to the
//! shipped blob, with periodic checkpoints and automatic resume.
//!
//! - **BC**: the DP feedback expert's closed-loop rollouts from several initial SoC_sc, then
//!   DAgger rounds (the current actor rolled out, every visited state labelled by the DP,
//!   aggregated, refitted) — [`crate::dataset`]. After each round the actor is evaluated.
//! - **TD3** (from scratch): uniform random actions for a warm-up, then TD3 with Gaussian
//!   exploration noise.
//! - **DRL-BC**: the BC stage above, then TD3 started from the BC actor: a prefill of the replay
//!   buffer with the BC actor plus exploration noise, an optional pre-training of the critics on
//!   the DP's action values, a critic warm-up with the actor frozen, and TD3 with the actor loss
//!   −Q₁/mean|Q₁| + λ_BC·L_BC (paper Eq. drlbc_actor_loss), λ_BC decaying exponentially from
//!   λ₀ with a half-life to a floor: λ(t) = max(λ_min, λ₀·2^(−t/t½)).
//!
//! **Checkpoint selection** (all methods): every evaluation runs the deterministic actor
//! closed loop from SoC_sc 0.75 on the training cycle (never another cycle) through both of the
//! controller's arithmetic paths (f32 and integer); actors meeting the success criterion
//! |SoC_sc,T − 0.75| ≤ 0.001 on the f32 path rank first, then the lower of the two paths' worse
//! cost corrected for the SC energy not returned ([`eval::better`]). The
//! best actor is shipped. Every episode of training and selection starts from the listed initial
//! SoC_sc (configuration), cycling through them.

use crate::bc::{self, FitState, Sample};
use crate::checkpoint;
use crate::dataset::{Labeller, Weighting};
use crate::eval::{self, Episode};
use crate::export::{self, Provenance};
use crate::log::{self, LogRow};
use crate::nets::{tensor2, Actor};
use crate::replay::{Batch, Replay, Transition};
use crate::rng::SplitMix64;
use crate::scaling::InputScaling;
use crate::shaping::Potential;
use crate::td3::{Td3, Td3Config, UpdateStats};
use anyhow::{bail, ensure, Context, Result};
use burn::optim::{AdamConfig, ModuleOptimizer};
use controller::N_IN;
use hess::ems::expert::DpExpert;
use hess::sim::env::{Env, RewardConfig};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Updates between evaluations (selection candidates). The final SoC_sc of successive actors
/// scatters by ±0.01–0.03 around the target (measured: SUV CLTC-P, `*.log.csv`) against a
/// success band of ±0.001, so whether some actor lands in the band is largely a matter of how
/// many are looked at; an evaluation costs two closed-loop episodes (~10 ms), an update ~1 ms.
pub const EVAL_EVERY: u64 = 500;

/// The training method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Behavioural cloning of the DP (with DAgger).
    Bc,
    /// TD3 from scratch.
    Td3,
    /// TD3 from the BC actor with a decaying BC term.
    DrlBc,
}

impl Method {
    /// Folder and provenance name (`bc`, `td3`, `drl-bc`).
    pub fn name(self) -> &'static str {
        match self {
            Method::Bc => "bc",
            Method::Td3 => "td3",
            Method::DrlBc => "drl-bc",
        }
    }

    pub const ALL: [Method; 3] = [Method::Bc, Method::Td3, Method::DrlBc];
}

/// The BC stage.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BcSettings {
    /// SoC_sc,0 of the expert's closed-loop rollouts.
    pub expert_starts: Vec<f64>,
    /// DAgger rounds after the first fit.
    pub dagger_rounds: u32,
    /// SoC_sc,0 of each round's actor rollouts.
    pub dagger_starts: Vec<f64>,
    /// Updates of the first fit and of each DAgger round.
    pub updates_initial: u64,
    pub updates_per_round: u64,
    pub fit: bc::FitConfig,
    pub weighting: Weighting,
    /// Evaluate (a selection candidate, and a log row) every this many updates.
    pub eval_every: u64,
}

impl Default for BcSettings {
    fn default() -> Self {
        Self {
            expert_starts: (0..9).map(|i| 0.55 + 0.05 * f64::from(i)).collect(),
            dagger_rounds: 4,
            dagger_starts: vec![0.75, 0.6, 0.9],
            updates_initial: 16_000,
            updates_per_round: 8_000,
            fit: bc::FitConfig::default(),
            weighting: Weighting::Uniform,
            eval_every: EVAL_EVERY,
        }
    }
}

impl BcSettings {
    pub fn total_updates(&self) -> u64 {
        self.updates_initial + u64::from(self.dagger_rounds) * self.updates_per_round
    }
}

/// The reinforcement-learning stage (TD3, DRL-BC).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RlSettings {
    pub td3: Td3Config,
    /// TD3 updates of the main phase (one environment step each).
    pub updates: u64,
    /// TD3 from scratch: environment steps of uniform random actions before the first update.
    pub random_steps: u64,
    /// DRL-BC: environment steps of the BC actor plus exploration noise before any update.
    pub prefill_steps: u64,
    /// DRL-BC: critic regression on the DP's action values (needs `shaping`); 0 = off.
    pub critic_pretrain_updates: u64,
    /// DRL-BC: TD3 critic updates with the actor frozen.
    pub critic_warmup_updates: u64,
    /// σ of the Gaussian exploration noise on the unit action.
    pub expl_noise: f64,
    /// λ_BC(t) = max(lambda_min, lambda0 · 2^(−t / lambda_half_life)), t = actor-phase updates.
    pub lambda0: f64,
    pub lambda_min: f64,
    pub lambda_half_life: f64,
    /// Add the DP-potential shaping term to the reward ([`crate::shaping`]).
    pub shaping: bool,
    /// SoC_sc,0 of the training episodes, cycled.
    pub episode_starts: Vec<f64>,
    /// Evaluate (and log) every this many updates.
    pub eval_every: u64,
    pub buffer: usize,
    /// The environment's terminal-term weight and cap ([`RewardConfig`]).
    pub terminal_weight: f64,
    pub terminal_cap: f64,
    /// Credit surplus SC energy in the terminal reward ([`RewardConfig::surplus_credit`];
    /// default true, as the shipped policies were trained).
    #[serde(default = "yes")]
    pub terminal_surplus_credit: bool,
    /// Which command the replay stores ([`ReplayCommand`]; default the raw actor command, as
    /// the shipped policies were trained).
    #[serde(default)]
    pub replay_command: ReplayCommand,
}

fn yes() -> bool {
    true
}

/// The command a transition of the replay buffer records.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReplayCommand {
    /// The actor's command plus exploration noise, before the limiter. Where the limiter clips
    /// (at the SoC bounds), every command maps to the same applied one, so Q(s, ·) is flat there
    /// and the actor gets no gradient back into the window (issue 20 (a)).
    #[default]
    Raw,
    /// The command the limiter let through (what the plant applied), as a unit command: the
    /// critic learns the value of what happened, so clipped commands look like the applied one.
    Applied,
}

impl RlSettings {
    fn defaults(method: Method) -> Self {
        let r = RewardConfig::default();
        let drl = method == Method::DrlBc;
        Self {
            td3: Td3Config {
                critic_hidden: if drl {
                    crate::nets::DRL_BC_CRITIC_HIDDEN
                } else {
                    crate::nets::CRITIC_HIDDEN
                },
                ..Td3Config::default()
            },
            updates: if drl { 60_000 } else { 150_000 },
            random_steps: if drl { 0 } else { 10_000 },
            prefill_steps: if drl { 5_000 } else { 0 },
            critic_pretrain_updates: 0,
            critic_warmup_updates: if drl { 5_000 } else { 0 },
            expl_noise: 0.1,
            lambda0: if drl { 1.0 } else { 0.0 },
            lambda_min: if drl { 0.1 } else { 0.0 },
            lambda_half_life: 10_000.0,
            shaping: drl,
            episode_starts: vec![0.75, 0.65, 0.85],
            eval_every: EVAL_EVERY,
            buffer: 1_000_000,
            terminal_weight: r.terminal_weight,
            terminal_cap: r.terminal_cap,
            terminal_surplus_credit: r.surplus_credit,
            replay_command: ReplayCommand::Raw,
        }
    }

    fn reward(&self) -> RewardConfig {
        RewardConfig {
            cost_scale_cny: None,
            terminal_weight: self.terminal_weight,
            terminal_cap: self.terminal_cap,
            surplus_credit: self.terminal_surplus_credit,
        }
    }

    /// λ_BC after `t` actor-phase updates.
    pub fn lambda(&self, t: u64) -> f64 {
        (self.lambda0 * (-(t as f64) / self.lambda_half_life).exp2()).max(self.lambda_min)
    }
}

/// Everything that defines a run (its fingerprint: a checkpoint of another configuration is
/// refused).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    pub method: Method,
    pub vehicle: String,
    pub cycle: String,
    pub sc: String,
    pub seed: u64,
    pub bc: Option<BcSettings>,
    pub rl: Option<RlSettings>,
    /// burn backend (a run resumes only on the backend it started on).
    pub backend: String,
}

impl TrainConfig {
    /// The defaults of `method` on a scenario; `steps` overrides the number of updates (BC: all
    /// BC updates, spread 2:1 over the first fit and the DAgger rounds; TD3, DRL-BC: the main
    /// TD3 phase).
    pub fn new(
        method: Method,
        vehicle: &str,
        cycle: &str,
        sc: &str,
        seed: u64,
        steps: Option<u64>,
    ) -> Self {
        let mut bc = (method != Method::Td3).then(BcSettings::default);
        let mut rl = (method != Method::Bc).then(|| RlSettings::defaults(method));
        if let Some(n) = steps {
            match (method, bc.as_mut(), rl.as_mut()) {
                (Method::Bc, Some(b), _) => {
                    let r = u64::from(b.dagger_rounds);
                    b.updates_per_round = n / (2 + r).max(1);
                    b.updates_initial = n - r * b.updates_per_round;
                }
                (_, _, Some(r)) => r.updates = n,
                _ => {}
            }
        }
        Self {
            method,
            vehicle: vehicle.into(),
            cycle: cycle.into(),
            sc: sc.into(),
            seed,
            bc,
            rl,
            backend: crate::backend::BACKEND.into(),
        }
    }

    /// Override settings from a JSON object merged into this configuration (`--set`), e.g.
    /// `{"bc": {"dagger_rounds": 6}}`; unknown keys are errors.
    pub fn merged(&self, patch: &serde_json::Value) -> Result<Self> {
        let mut v = serde_json::to_value(self)?;
        merge_json(&mut v, patch);
        crate::settings::check(
            patch,
            &v,
            &crate::settings::specialist(),
            crate::settings::FIXED_SPECIALIST,
        )?;
        let c: Self = serde_json::from_value(v).context("--set")?;
        c.check()?;
        Ok(c)
    }

    fn check(&self) -> Result<()> {
        if let Some(b) = &self.bc {
            ensure!(
                !b.expert_starts.is_empty(),
                "BC needs at least one expert start"
            );
            ensure!(
                b.fit.batch > 0 && b.eval_every > 0,
                "BC batch and eval_every must be > 0"
            );
        }
        if let Some(r) = &self.rl {
            ensure!(
                !r.episode_starts.is_empty(),
                "RL needs at least one episode start"
            );
            ensure!(
                r.td3.batch > 0 && r.eval_every > 0,
                "batch and eval_every must be > 0"
            );
            ensure!(
                r.critic_pretrain_updates == 0 || r.shaping,
                "critic pre-training on DP action values needs the DP-potential shaping"
            );
        }
        Ok(())
    }
}

/// Deep-merge the JSON object `b` into `a` (objects key by key, anything else replaced): the
/// `--set` overrides of [`TrainConfig::merged`] and [`crate::general::GeneralConfig::merged`].
pub fn merge_json(a: &mut serde_json::Value, b: &serde_json::Value) {
    match (a, b) {
        (serde_json::Value::Object(a), serde_json::Value::Object(b)) => {
            for (k, v) in b {
                merge_json(a.entry(k.clone()).or_insert(serde_json::Value::Null), v);
            }
        }
        (a, b) => *a = b.clone(),
    }
}

/// Where a run's files go: `DIR/<method>/<vehicle>-<cycle>-<NsXpY>.{bin,json,log.csv,log.svg,ckpt}`.
#[derive(Clone, Debug)]
pub struct Outputs {
    pub blob: PathBuf,
    pub summary: PathBuf,
    pub log_stem: PathBuf,
    pub checkpoint: PathBuf,
}

impl Outputs {
    /// The files of `method` on vehicle/cycle names `vehicle`, `cycle` and pack `sc` in `dir`.
    pub fn new(dir: &Path, method: Method, vehicle: &str, cycle: &str, sc: &str) -> Self {
        let blob = hess::ems::policy_file(dir, method.name(), vehicle, cycle, sc);
        let stem = blob.with_extension("");
        Self {
            summary: blob.with_extension("json"),
            log_stem: log::with_suffix(&stem, "log"),
            checkpoint: blob.with_extension("ckpt"),
            blob,
        }
    }
}

/// The DP optimum of the scenario from SoC_sc 0.75 (the gap's reference).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct DpReference {
    pub cost_cny: f64,
    pub corrected_cost_cny: f64,
    pub final_soc_sc: f64,
}

/// What a finished run reports (written beside the blob).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    pub config: TrainConfig,
    pub provenance: String,
    pub source_revision: String,
    pub blob: String,
    pub blob_bytes: usize,
    pub dp: DpReference,
    /// The shipped actor from SoC_sc 0.75 on the training cycle, f32 and integer paths.
    pub shipped_f32: Episode,
    pub shipped_int: Episode,
    pub gap_pct: f64,
    pub gap_int_pct: f64,
    /// Which phase and update count the shipped actor came from.
    pub shipped_phase: String,
    pub shipped_step: u64,
    /// Updates and environment steps of the whole run.
    pub updates: u64,
    pub env_steps: u64,
    /// Wall time of the run \[s\] (summed over resumed sessions) and per phase.
    pub wall_s: f64,
    pub phase_wall_s: Vec<(String, f64)>,
    pub bc_samples: usize,
    pub resumed: u32,
}

/// Stages of a run, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
enum Stage {
    Bc,
    Prefill,
    Pretrain,
    Warmup,
    Td3,
    Done,
}

/// The best actor so far.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Best {
    /// Both paths' episodes (what selection ranks; the f32 one is what the progress bar shows).
    selection: eval::Selection,
    phase: String,
    step: u64,
}

/// Everything of a run that is not a tensor (the checkpoint header).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct State {
    stage: Stage,
    /// BC: round and updates done in it, and in all.
    round: u32,
    round_t: u64,
    bc_t: u64,
    fit: FitState,
    rng_bc: SplitMix64,
    rng_env: SplitMix64,
    rng_replay: SplitMix64,
    rng_td3: SplitMix64,
    /// Updates of the current RL stage and of TD3 in all, env steps, episodes started.
    stage_t: u64,
    td3_updates: u64,
    actor_t: u64,
    env_steps: u64,
    episodes: u64,
    best: Option<Best>,
    log: Vec<LogRow>,
    wall_s: f64,
    phase_wall_s: Vec<(String, f64)>,
    resumed: u32,
    /// Median curvature of the expert data (fixes the BC weights of later labels).
    curvature_median: Option<f64>,
    /// Running critic loss since the last log row.
    #[serde(with = "crate::serde_nan")]
    critic_loss_acc: f64,
    critic_loss_n: u64,
    #[serde(with = "crate::serde_nan")]
    bc_loss_last: f64,
}

/// Progress reporting (an indicatif bar in the CLI, nothing in tests).
pub trait Progress {
    fn set_stage(&self, stage: &str, total: u64);
    fn set_position(&self, pos: u64, msg: &str);
}

/// No progress output.
pub struct Quiet;
impl Progress for Quiet {
    fn set_stage(&self, _: &str, _: u64) {}
    fn set_position(&self, _: u64, _: &str) {}
}

/// Options of a run that are not part of its fingerprint.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Write a checkpoint at most this often \[s\] (at BC chunk and episode boundaries).
    pub checkpoint_every_s: f64,
    /// Stop (after writing a checkpoint) once this much wall time has passed in this session
    /// \[s\]; None = run to the end. (For tests of resume, and for splitting long runs.)
    pub stop_after_s: Option<f64>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            checkpoint_every_s: 30.0,
            stop_after_s: None,
        }
    }
}

/// How a call ended.
#[derive(Debug)]
pub enum Outcome {
    Finished(Box<Summary>),
    /// Stopped by `stop_after_s`; the checkpoint holds the run.
    Stopped,
    /// The blob and summary of this configuration already exist.
    AlreadyDone(PathBuf),
}

/// The scenario, its DP expert and the reference; built once per run.
struct World {
    setup: hess::dp::DpSetup,
    dp: DpReference,
}

fn world(cfg: &TrainConfig) -> Result<World> {
    // The held-out protocol: a test cycle of the vehicle's class is never trained on.
    hess::cycle::split::Split::builtin()?.check_trainable(&cfg.vehicle, &cfg.cycle, "training")?;
    let inputs = hess::sim::scenario::ScenarioSpec {
        vehicle: &cfg.vehicle,
        cycle: Some(&cfg.cycle),
        sc: Some(&cfg.sc),
        ..Default::default()
    }
    .load()?;
    let setup = hess::dp::DpSetup::from_scenario(inputs.scenario()?);
    let soc0 = setup.scenario.preset.dp.soc_final;
    let (_, trajs) = hess::dp::solve(&setup, &[soc0], hess::dp::KernelMode::Pruned, false)?;
    let t = trajs.first().context("the DP returned no trajectory")?;
    if !t.feasible {
        bail!(
            "the DP of {} {} {} has no feasible trajectory from SoC_sc {soc0}: nothing to train against",
            cfg.vehicle,
            cfg.cycle,
            cfg.sc
        );
    }
    let s = &t.run.summary;
    let dp = DpReference {
        cost_cny: s.cost_cny,
        corrected_cost_cny: s.corrected_cost_cny(),
        final_soc_sc: s.final_soc_sc.unwrap_or(f64::NAN),
    };
    Ok(World { setup, dp })
}

/// The learner's networks and optimizers.
struct Nets {
    actor: Actor,
    opt_actor: ModuleOptimizer,
    td3: Option<Td3>,
}

fn adam() -> ModuleOptimizer {
    AdamConfig::new().with_epsilon(1e-8).init()
}

/// Train `cfg`, writing into `out`; resumes from `out.checkpoint` when it holds this
/// configuration.
pub fn run(
    cfg: &TrainConfig,
    out: &Outputs,
    opts: &RunOptions,
    progress: &dyn Progress,
) -> Result<Outcome> {
    cfg.check()?;
    let fingerprint = serde_json::to_value(cfg)?;
    if out.blob.is_file() && out.summary.is_file() {
        if let Ok(text) = std::fs::read_to_string(&out.summary) {
            if let Ok(s) = serde_json::from_str::<Summary>(&text) {
                if s.config == *cfg {
                    return Ok(Outcome::AlreadyDone(out.blob.clone()));
                }
            }
        }
    }
    let world = world(cfg)?;
    let expert = DpExpert::new(&world.setup)?;
    let scen = &world.setup.scenario;
    let norm = Env::training_normalisation(scen);
    let mut env = Env::new(scen, norm)?;
    let mut eval_env = Env::new(scen, norm)?;
    let scaling = InputScaling::from_env(&mut eval_env);
    let rating = env.rating_w();
    let (soc_target, _) = env.soc_target();
    let td = crate::backend::train_device();
    let pd = crate::backend::device();

    // Fresh state, or the checkpoint's.
    let mut st = State {
        stage: if cfg.bc.is_some() {
            Stage::Bc
        } else {
            Stage::Prefill
        },
        round: 0,
        round_t: 0,
        bc_t: 0,
        fit: FitState::default(),
        rng_bc: SplitMix64::stream(cfg.seed, "bc-shuffle"),
        rng_env: SplitMix64::stream(cfg.seed, "env"),
        rng_replay: SplitMix64::stream(cfg.seed, "replay"),
        rng_td3: SplitMix64::stream(cfg.seed, "td3-target-noise"),
        stage_t: 0,
        td3_updates: 0,
        actor_t: 0,
        env_steps: 0,
        episodes: 0,
        best: None,
        log: Vec::new(),
        wall_s: 0.0,
        phase_wall_s: Vec::new(),
        resumed: 0,
        curvature_median: None,
        critic_loss_acc: 0.0,
        critic_loss_n: 0,
        bc_loss_last: f64::NAN,
    };
    let mut nets = Nets {
        actor: Actor::new(cfg.seed, &td),
        opt_actor: adam(),
        td3: None,
    };
    let mut data: Vec<Sample> = Vec::new();
    let mut replay = Replay::new(cfg.rl.as_ref().map_or(1, |r| r.buffer));
    let mut best_actor: Option<Vec<u8>> = None;
    let mut visits = Vec::new();
    if out.checkpoint.is_file() {
        let c = checkpoint::read(&out.checkpoint)?;
        let their = c.header.get("config").cloned().unwrap_or_default();
        if their != fingerprint {
            bail!(
                "{} holds a checkpoint of another configuration (method, scenario, seed, steps or \
                 settings differ); delete it or choose another --out",
                out.checkpoint.display()
            );
        }
        st = serde_json::from_value(c.header.get("state").cloned().unwrap_or_default())
            .with_context(|| format!("{}: checkpoint state", out.checkpoint.display()))?;
        st.resumed += 1;
        nets.actor = checkpoint::load_module(nets.actor, c.section("actor")?, "actor")?;
        nets.opt_actor = checkpoint::load_optimizer(adam(), c.section("opt_actor")?, "opt_actor")?;
        if let Ok(b) = c.section("critics") {
            let rl = cfg
                .rl
                .as_ref()
                .context("checkpoint has critics but the run has no RL stage")?;
            let mut t = Td3::new(rl.td3.clone(), nets.actor.clone(), cfg.seed, &td, &pd);
            t.critics = checkpoint::load_module(t.critics, b, "critics")?;
            t.actor_target = checkpoint::load_module(
                t.actor_target,
                c.section("actor_target")?,
                "actor_target",
            )?;
            t.critics_target = checkpoint::load_module(
                t.critics_target,
                c.section("critics_target")?,
                "critics_target",
            )?;
            t.opt_critics =
                checkpoint::load_optimizer(adam(), c.section("opt_critics")?, "opt_critics")?;
            t.opt_actor = checkpoint::load_optimizer(adam(), c.section("opt_actor")?, "opt_actor")?;
            t.updates = st.td3_updates;
            t.rng = st.rng_td3.clone();
            nets.td3 = Some(t);
        }
        if let Ok(b) = c.section("replay") {
            replay = Replay::from_bytes(b)?;
        }
        if let Ok(b) = c.section("data") {
            data = samples_from_bytes(b)?;
        }
        best_actor = c.section("best_actor").ok().map(<[u8]>::to_vec);
        if let Ok(b) = c.section("visits") {
            visits = visits_from_bytes(b)?;
        }
    }

    let mut run = Runner {
        cfg,
        out,
        opts,
        progress,
        fingerprint,
        world: &world,
        expert: &expert,
        potential: None,
        env: &mut env,
        eval_env: &mut eval_env,
        rating,
        soc_target,
        scaling,
        td: td.clone(),
        pd: pd.clone(),
        st,
        nets,
        data,
        replay,
        visits,
        best_actor,
        session: Instant::now(),
        last_ckpt: Instant::now(),
        wall0: 0.0,
    };
    run.wall0 = run.st.wall_s;
    if let Some(rl) = &cfg.rl {
        if rl.shaping {
            run.potential = Some(Potential::new(&expert, run.env, &rl.reward()));
        }
    }
    run.go()
}

fn samples_to_bytes(d: &[Sample]) -> Vec<u8> {
    let mut out = Vec::with_capacity(d.len() * 24);
    for s in d {
        for v in s.s.iter().chain([&s.u_unit, &s.w]) {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

fn samples_from_bytes(b: &[u8]) -> Result<Vec<Sample>> {
    ensure!(
        b.len().is_multiple_of(24),
        "checkpoint section `data`: {} bytes is no whole number of samples",
        b.len()
    );
    Ok(b.chunks_exact(24)
        .map(|c| {
            let f =
                |i: usize| f32::from_le_bytes([c[4 * i], c[4 * i + 1], c[4 * i + 2], c[4 * i + 3]]);
            Sample {
                s: [f(0), f(1), f(2), f(3)],
                u_unit: f(4),
                w: f(5),
            }
        })
        .collect())
}

fn visits_to_bytes(v: &[(u32, f64, [f32; N_IN])]) -> Vec<u8> {
    let mut out = Vec::with_capacity(v.len() * 28);
    for (k, x, s) in v {
        out.extend_from_slice(&k.to_le_bytes());
        out.extend_from_slice(&x.to_le_bytes());
        for f in s {
            out.extend_from_slice(&f.to_le_bytes());
        }
    }
    out
}

fn visits_from_bytes(b: &[u8]) -> Result<Vec<(u32, f64, [f32; N_IN])>> {
    ensure!(
        b.len().is_multiple_of(28),
        "checkpoint section `visits`: {} bytes is no whole number of visits",
        b.len()
    );
    Ok(b.chunks_exact(28)
        .map(|c| {
            let k = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
            let mut xb = [0u8; 8];
            xb.copy_from_slice(&c[4..12]);
            let f = |i: usize| {
                f32::from_le_bytes([c[12 + 4 * i], c[13 + 4 * i], c[14 + 4 * i], c[15 + 4 * i]])
            };
            (k, f64::from_le_bytes(xb), [f(0), f(1), f(2), f(3)])
        })
        .collect())
}

struct Runner<'a, 'e, 's> {
    cfg: &'a TrainConfig,
    out: &'a Outputs,
    opts: &'a RunOptions,
    progress: &'a dyn Progress,
    fingerprint: serde_json::Value,
    world: &'a World,
    expert: &'e DpExpert<'s>,
    potential: Option<Potential<'e, 's>>,
    env: &'a mut Env<'s>,
    eval_env: &'a mut Env<'s>,
    rating: f64,
    soc_target: f64,
    scaling: InputScaling,
    td: burn::tensor::Device,
    pd: burn::tensor::Device,
    st: State,
    nets: Nets,
    data: Vec<Sample>,
    replay: Replay,
    /// (k, SoC_sc, state) of the prefill, for the critic pre-training.
    visits: Vec<(u32, f64, [f32; N_IN])>,
    best_actor: Option<Vec<u8>>,
    session: Instant,
    last_ckpt: Instant,
    wall0: f64,
}

impl<'a, 'e, 's> Runner<'a, 'e, 's> {
    fn wall(&self) -> f64 {
        self.wall0 + self.session.elapsed().as_secs_f64()
    }

    /// The labeller (copies of references only, so it does not borrow `self`).
    fn labeller(&self) -> Labeller<'e, 's> {
        Labeller {
            expert: self.expert,
            scaling: self.scaling,
            rating_w: self.rating,
            soc_target: self.soc_target,
            weighting: self
                .cfg
                .bc
                .as_ref()
                .map_or(Weighting::Uniform, |b| b.weighting),
        }
    }

    fn stage_name(&self) -> &'static str {
        match self.st.stage {
            Stage::Bc if self.st.round == 0 => "bc",
            Stage::Bc => "dagger",
            Stage::Prefill => "prefill",
            Stage::Pretrain => "critic-pretrain",
            Stage::Warmup => "critic-warmup",
            Stage::Td3 => match self.cfg.method {
                Method::DrlBc => "drl-bc",
                _ => "td3",
            },
            Stage::Done => "done",
        }
    }

    /// Add the time since the last call to the current phase.
    fn account(&mut self, phase: &str, since: &mut f64) {
        let now = self.wall();
        let dt = now - *since;
        *since = now;
        match self.st.phase_wall_s.iter_mut().find(|(p, _)| p == phase) {
            Some((_, t)) => *t += dt,
            None => self.st.phase_wall_s.push((phase.to_owned(), dt)),
        }
    }

    fn go(&mut self) -> Result<Outcome> {
        let mut since = self.wall();
        loop {
            let phase = self.stage_name();
            let stop = match self.st.stage {
                Stage::Bc => self.bc_stage()?,
                Stage::Prefill | Stage::Pretrain | Stage::Warmup | Stage::Td3 => self.rl_stage()?,
                Stage::Done => break,
            };
            self.account(phase, &mut since);
            if stop {
                self.st.wall_s = self.wall();
                self.save()?;
                return Ok(Outcome::Stopped);
            }
        }
        self.st.wall_s = self.wall();
        let summary = self.finish()?;
        Ok(Outcome::Finished(Box::new(summary)))
    }

    /// Should the session stop now (after a checkpoint)?
    fn should_stop(&self) -> bool {
        self.opts
            .stop_after_s
            .is_some_and(|s| self.session.elapsed().as_secs_f64() >= s)
    }

    fn maybe_save(&mut self) -> Result<bool> {
        if self.should_stop() {
            return Ok(true);
        }
        if self.last_ckpt.elapsed().as_secs_f64() >= self.opts.checkpoint_every_s {
            self.st.wall_s = self.wall();
            self.save()?;
        }
        Ok(false)
    }

    fn save(&mut self) -> Result<()> {
        let header = serde_json::json!({
            "config": self.fingerprint,
            "state": serde_json::to_value(&self.st)?,
        });
        let mut owned: Vec<(&str, Vec<u8>)> = vec![
            ("actor", checkpoint::module_bytes(&self.nets.actor)?),
            (
                "opt_actor",
                checkpoint::optimizer_bytes(&self.nets.opt_actor)?,
            ),
            ("data", samples_to_bytes(&self.data)),
        ];
        if let Some(t) = &self.nets.td3 {
            owned.push(("critics", checkpoint::module_bytes(&t.critics)?));
            owned.push(("actor_target", checkpoint::module_bytes(&t.actor_target)?));
            owned.push((
                "critics_target",
                checkpoint::module_bytes(&t.critics_target)?,
            ));
            owned.push(("opt_critics", checkpoint::optimizer_bytes(&t.opt_critics)?));
            // In the RL stages the TD3 learner owns the actor and its optimizer.
            owned[0].1 = checkpoint::module_bytes(&t.actor)?;
            owned[1].1 = checkpoint::optimizer_bytes(&t.opt_actor)?;
        }
        if !self.replay.is_empty() {
            owned.push(("replay", self.replay.to_bytes()));
        }
        if let Some(b) = &self.best_actor {
            owned.push(("best_actor", b.clone()));
        }
        if !self.visits.is_empty() {
            owned.push(("visits", visits_to_bytes(&self.visits)));
        }
        let refs: Vec<(&str, &[u8])> = owned.iter().map(|(n, d)| (*n, d.as_slice())).collect();
        if let Some(dir) = self.out.checkpoint.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        checkpoint::write(&self.out.checkpoint, &header, &refs)?;
        self.last_ckpt = Instant::now();
        Ok(())
    }

    /// The current actor (the TD3 learner's in the RL stages).
    fn actor(&self) -> &Actor {
        self.nets
            .td3
            .as_ref()
            .map_or(&self.nets.actor, |t| &t.actor)
    }

    /// Evaluate the current actor from the target SoC, log it and keep it if it is the best.
    fn evaluate(&mut self, step: u64) -> Result<Episode> {
        let net = export::to_controller(self.actor(), &self.scaling)?;
        let selection = eval::both_paths(self.eval_env, &net, self.soc_target)?;
        let ep = selection.f32;
        let phase = self.stage_name().to_owned();
        let critic = if self.st.critic_loss_n > 0 {
            self.st.critic_loss_acc / self.st.critic_loss_n as f64
        } else {
            f64::NAN
        };
        self.st.critic_loss_acc = 0.0;
        self.st.critic_loss_n = 0;
        let lambda = match (&self.cfg.rl, self.st.stage) {
            (Some(r), Stage::Td3) if self.cfg.method == Method::DrlBc => r.lambda(self.st.actor_t),
            _ => f64::NAN,
        };
        self.st.log.push(LogRow {
            phase: phase.clone(),
            step,
            env_steps: self.st.env_steps,
            episode_cost_cny: ep.cost_cny,
            corrected_cost_cny: ep.corrected_cost_cny,
            gap_pct: eval::gap_pct(ep.corrected_cost_cny, self.world.dp.corrected_cost_cny),
            gap_int_pct: eval::gap_pct(
                selection.int.corrected_cost_cny,
                self.world.dp.corrected_cost_cny,
            ),
            final_soc_sc: ep.final_soc_sc,
            success: ep.success,
            success_int: selection.int.success,
            critic_loss: critic,
            bc_loss: self.st.bc_loss_last,
            lambda_bc: lambda,
            wall_s: self.wall(),
        });
        let improved = self
            .st
            .best
            .as_ref()
            .is_none_or(|b| eval::better(&selection, &b.selection));
        if improved {
            self.st.best = Some(Best {
                selection,
                phase,
                step,
            });
            self.best_actor = Some(checkpoint::module_bytes(self.actor())?);
        }
        Ok(ep)
    }

    fn msg(&self) -> String {
        match &self.st.best {
            Some(b) => format!(
                "best gap {:+.3}% final SoC {:.4}{}",
                eval::gap_pct(
                    b.selection.f32.corrected_cost_cny,
                    self.world.dp.corrected_cost_cny
                ),
                b.selection.f32.final_soc_sc,
                if b.selection.f32.success { " ok" } else { "" }
            ),
            None => String::new(),
        }
    }

    /// The BC stage (also DRL-BC's first stage). Returns true to stop the session.
    fn bc_stage(&mut self) -> Result<bool> {
        let b = self
            .cfg
            .bc
            .clone()
            .context("BC stage without BC settings")?;
        let total = b.total_updates();
        self.progress.set_stage("bc", total);
        if self.data.is_empty() {
            let lab = self.labeller();
            let mut visits = Vec::new();
            for &x in &b.expert_starts {
                let (v, _) = lab.expert_rollout(self.env, x);
                visits.extend(v);
            }
            let data = lab.label(&visits);
            self.data = data;
        }
        let chunk = b.eval_every;
        while self.st.round <= b.dagger_rounds {
            let n_round = if self.st.round == 0 {
                b.updates_initial
            } else {
                b.updates_per_round
            };
            while self.st.round_t < n_round {
                let n = chunk.min(n_round - self.st.round_t);
                let actor = self.nets.actor.clone();
                let (a, loss) = bc::fit(
                    actor,
                    &mut self.nets.opt_actor,
                    &self.data,
                    &b.fit,
                    &mut self.st.fit,
                    n,
                    self.st.bc_t,
                    total,
                    &mut self.st.rng_bc,
                    &self.td,
                )?;
                self.nets.actor = a;
                self.st.bc_loss_last = loss;
                self.st.round_t += n;
                self.st.bc_t += n;
                // Every chunk's actor is a candidate for the shipped one.
                self.evaluate(self.st.bc_t)?;
                self.progress.set_position(self.st.bc_t, &self.msg());
                if self.st.round_t < n_round && self.maybe_save()? {
                    return Ok(true);
                }
            }
            if self.st.round < b.dagger_rounds {
                // DAgger: label the current actor's visits and aggregate.
                let net = export::to_controller(&self.nets.actor, &self.scaling)?;
                let lab = self.labeller();
                let mut visits = Vec::new();
                for &x in &b.dagger_starts {
                    let (v, _) = lab.actor_rollout(self.env, &net, x);
                    visits.extend(v);
                }
                let new = lab.label(&visits);
                self.data.extend(new);
            }
            self.st.round += 1;
            self.st.round_t = 0;
            if self.maybe_save()? {
                return Ok(true);
            }
        }
        // The best BC actor goes on (DRL-BC) or is shipped (BC).
        if let Some(bytes) = &self.best_actor {
            self.nets.actor =
                checkpoint::load_module(self.nets.actor.clone(), bytes, "best_actor")?;
        }
        self.st.stage = if self.cfg.rl.is_some() {
            Stage::Prefill
        } else {
            Stage::Done
        };
        Ok(false)
    }

    /// Reward of a step (with the shaping term if configured).
    fn reward(&self, k: usize, x: f64, s: &hess::sim::env::EnvStep, rcfg: &RewardConfig) -> f64 {
        let mut r = self.env.reward(s, rcfg);
        if let Some(p) = &self.potential {
            r += p.shaping(k, x, s.soc_sc_next);
        }
        r
    }

    /// The DP's label at (k, x) as a unit command with its BC weight.
    fn label(&self, k: usize, x: f64) -> (f32, f32) {
        let lab = self.labeller();
        match lab.command_w(k, x) {
            Some((u, _)) => ((u / self.rating).clamp(-1.0, 1.0) as f32, 1.0),
            None => (f32::NAN, 0.0),
        }
    }

    /// The RL stages: environment episodes with updates. Returns true to stop the session.
    fn rl_stage(&mut self) -> Result<bool> {
        let rl = self
            .cfg
            .rl
            .clone()
            .context("RL stage without RL settings")?;
        let rcfg = rl.reward();
        if self.nets.td3.is_none() {
            let actor = self.nets.actor.clone();
            let mut t = Td3::new(rl.td3.clone(), actor, self.cfg.seed, &self.td, &self.pd);
            t.rng = self.st.rng_td3.clone();
            self.nets.td3 = Some(t);
            if self.cfg.method == Method::Td3 {
                // TD3 from scratch: the first evaluation is the untrained actor.
                self.evaluate(0)?;
            }
        }
        let total = match self.st.stage {
            Stage::Prefill => rl.prefill_steps.max(rl.random_steps),
            Stage::Pretrain => rl.critic_pretrain_updates,
            Stage::Warmup => rl.critic_warmup_updates,
            _ => rl.updates,
        };
        self.progress.set_stage(self.stage_name(), total);
        if self.st.stage == Stage::Pretrain {
            return self.pretrain(&rl, total);
        }
        // Episodes until the stage's count is reached; each ends at the cycle's end.
        while self.st.stage_t < total {
            let starts = &rl.episode_starts;
            let soc0 = starts[(self.st.episodes % starts.len() as u64) as usize];
            self.st.episodes += 1;
            let mut s = self.env.reset(soc0);
            let mut net = export::to_controller(self.actor(), &self.scaling)?;
            let mut net_at = self.st.actor_t;
            loop {
                let (k, x) = (self.env.k(), self.env.soc_sc());
                let a = if self.st.stage == Stage::Prefill && self.cfg.method == Method::Td3 {
                    self.st.rng_env.range(-1.0, 1.0) as f32
                } else {
                    if net_at != self.st.actor_t {
                        net = export::to_controller(self.actor(), &self.scaling)?;
                        net_at = self.st.actor_t;
                    }
                    let mu = f64::from(net.forward_unit(&s));
                    (mu + rl.expl_noise * self.st.rng_env.normal()).clamp(-1.0, 1.0) as f32
                };
                let step = self.env.step(a * self.rating as f32);
                let r = self.reward(k, x, &step, &rcfg);
                let (label, label_w) = self.label(k, x);
                if self.st.stage == Stage::Prefill && rl.critic_pretrain_updates > 0 {
                    self.visits.push((k as u32, x, self.scaling.apply(&s)));
                }
                let a_stored = match rl.replay_command {
                    ReplayCommand::Raw => a,
                    ReplayCommand::Applied => (step.u_w / self.rating as f32).clamp(-1.0, 1.0),
                };
                self.replay.push(&Transition {
                    s: self.scaling.apply(&s),
                    a: a_stored,
                    r: r as f32,
                    s2: self.scaling.apply(&step.next_state),
                    done: step.done,
                    label,
                    label_w,
                });
                self.st.env_steps += 1;
                s = step.next_state;
                if self.st.stage != Stage::Prefill {
                    self.update(&rl)?;
                }
                self.st.stage_t += 1;
                if self.st.stage != Stage::Prefill && self.st.stage_t.is_multiple_of(rl.eval_every)
                {
                    let step_no = self.st.td3_updates;
                    self.evaluate(step_no)?;
                }
                if self.st.stage_t.is_multiple_of(100) {
                    self.progress.set_position(self.st.stage_t, &self.msg());
                }
                if step.done || self.st.stage_t >= total {
                    break;
                }
            }
            if self.maybe_save()? {
                return Ok(true);
            }
        }
        self.st.stage_t = 0;
        self.st.stage = match self.st.stage {
            Stage::Prefill if rl.critic_pretrain_updates > 0 => Stage::Pretrain,
            Stage::Prefill | Stage::Pretrain if rl.critic_warmup_updates > 0 => Stage::Warmup,
            Stage::Prefill | Stage::Pretrain | Stage::Warmup => Stage::Td3,
            _ => Stage::Done,
        };
        if self.st.stage == Stage::Done {
            let step_no = self.st.td3_updates;
            self.evaluate(step_no)?;
        }
        Ok(false)
    }

    /// One TD3 update of the current stage.
    fn update(&mut self, rl: &RlSettings) -> Result<()> {
        let batch = self.replay.sample(rl.td3.batch, &mut self.st.rng_replay);
        let train_actor = self.st.stage == Stage::Td3;
        let lambda = (self.cfg.method == Method::DrlBc).then(|| rl.lambda(self.st.actor_t));
        let t = self.nets.td3.as_mut().context("TD3 learner missing")?;
        let stats: UpdateStats = t.update(&batch, lambda, train_actor);
        self.st.td3_updates = t.updates;
        self.st.rng_td3 = t.rng.clone();
        if train_actor && stats.actor_q.is_finite() {
            self.st.actor_t += 1;
        }
        if stats.actor_bc.is_finite() {
            self.st.bc_loss_last = stats.actor_bc;
        }
        self.st.critic_loss_acc += stats.critic_loss;
        self.st.critic_loss_n += 1;
        Ok(())
    }

    /// Critic pre-training on DP action values: at states the prefill visited, commands drawn
    /// half uniformly over [−1, 1] and half around the DP's label (σ = 0.1), targets the shaped
    /// action value of the DP's own continuation, −(Q_k(x, u) − V_k(x))/scale (the DP advantage;
    /// commands the DP finds infeasible are skipped). Then the targets are re-synchronised.
    fn pretrain(&mut self, rl: &RlSettings, total: u64) -> Result<bool> {
        let scale = self
            .potential
            .as_ref()
            .context("critic pre-training needs the shaping potential")?
            .scale_cny();
        ensure!(
            !self.visits.is_empty(),
            "critic pre-training: no visited states (prefill_steps = 0?)"
        );
        let n = rl.td3.batch;
        while self.st.stage_t < total {
            let mut b = Batch::default();
            let mut y = Vec::with_capacity(n);
            let mut tries = 0;
            while y.len() < n && tries < 20 * n {
                tries += 1;
                let (k, x, s) = self.visits[self.st.rng_replay.below(self.visits.len())];
                let a = if self.st.rng_replay.unit() < 0.5 {
                    self.st.rng_replay.range(-1.0, 1.0)
                } else {
                    let (l, _) = self.label(k as usize, x);
                    let l = if l.is_finite() { f64::from(l) } else { 0.0 };
                    (l + 0.1 * self.st.rng_replay.normal()).clamp(-1.0, 1.0)
                };
                let Some(q) = self.expert.action_value_cny(k as usize, x, a * self.rating) else {
                    continue;
                };
                b.s.extend_from_slice(&s);
                b.a.push(a as f32);
                let v = self
                    .potential
                    .as_ref()
                    .map_or(q, |p| p.value_cny(k as usize, x));
                y.push((-(q - v) / scale) as f32);
            }
            ensure!(
                !y.is_empty(),
                "critic pre-training: the DP finds no sampled command feasible"
            );
            let m = y.len();
            let t = self.nets.td3.as_mut().context("TD3 learner missing")?;
            let yt = tensor2(y, m, 1, &self.pd);
            let loss = t.critic_step(&b, yt, rl.td3.lr_critic);
            self.st.critic_loss_acc += loss;
            self.st.critic_loss_n += 1;
            self.st.stage_t += 1;
            if self.st.stage_t.is_multiple_of(100) {
                self.progress
                    .set_position(self.st.stage_t, &format!("critic loss {loss:.3e}"));
            }
            if self.st.stage_t.is_multiple_of(2_000) && self.maybe_save()? {
                return Ok(true);
            }
        }
        if let Some(t) = self.nets.td3.as_mut() {
            t.reset_targets();
        }
        self.st.stage_t = 0;
        self.st.stage = if rl.critic_warmup_updates > 0 {
            Stage::Warmup
        } else {
            Stage::Td3
        };
        Ok(false)
    }

    fn finish(&mut self) -> Result<Summary> {
        let bytes = self.best_actor.clone().context("no actor was evaluated")?;
        let actor = checkpoint::load_module(Actor::new(0, &self.pd), &bytes, "best_actor")?;
        let best = self.st.best.clone().context("no best actor")?;
        let prov = Provenance {
            method: self.cfg.method.name(),
            vehicle: &self.cfg.vehicle,
            cycle: &self.cfg.cycle,
            sc: &self.cfg.sc,
            seed: self.cfg.seed,
            steps: best.step,
        };
        let policy = export::policy(
            &actor,
            &self.scaling,
            self.env.normalisation(),
            self.rating,
            &prov,
        )?;
        let shipped = eval::both_paths(self.eval_env, &policy.net, self.soc_target)?;
        let (f32_ep, int_ep) = (shipped.f32, shipped.int);
        if let Some(dir) = self.out.blob.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let n = export::write(&self.out.blob, &policy)?;
        let title = format!(
            "{} {} {} {}: convergence (selection episode from SoC_sc 0.75)",
            self.cfg.method.name(),
            self.cfg.vehicle,
            self.cfg.cycle,
            self.cfg.sc
        );
        let dp_cfg = &self.world.setup.scenario.preset.dp;
        let band = log::Band {
            target: dp_cfg.soc_final,
            tol: dp_cfg.soc_final_tol,
        };
        log::write(&self.out.log_stem, &title, &self.st.log, band)?;
        let dp = self.world.dp.clone();
        let summary = Summary {
            config: self.cfg.clone(),
            provenance: policy.meta.provenance.as_str().to_owned(),
            source_revision: export::SOURCE_REVISION.into(),
            blob: self.out.blob.display().to_string(),
            blob_bytes: n,
            gap_pct: eval::gap_pct(f32_ep.corrected_cost_cny, dp.corrected_cost_cny),
            gap_int_pct: eval::gap_pct(int_ep.corrected_cost_cny, dp.corrected_cost_cny),
            dp,
            shipped_f32: f32_ep,
            shipped_int: int_ep,
            shipped_phase: best.phase,
            shipped_step: best.step,
            updates: self.st.bc_t + self.st.td3_updates,
            env_steps: self.st.env_steps,
            wall_s: self.st.wall_s,
            phase_wall_s: self.st.phase_wall_s.clone(),
            bc_samples: self.data.len(),
            resumed: self.st.resumed,
        };
        hess::io::atomic::write_atomic(
            &self.out.summary,
            (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
        )?;
        // The run is complete: its checkpoint is no longer needed.
        if self.out.checkpoint.is_file() {
            std::fs::remove_file(&self.out.checkpoint)
                .with_context(|| format!("removing {}", self.out.checkpoint.display()))?;
        }
        Ok(summary)
    }
}

/// A batch of states as a tensor (for tests and benches).
pub fn states_tensor(b: &Batch, device: &burn::tensor::Device) -> burn::tensor::Tensor<2> {
    tensor2(b.s.clone(), b.len(), N_IN, device)
}
