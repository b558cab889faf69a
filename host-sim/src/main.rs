//! The `hess` command line: argument parsing and printing only; every command is a library call.

use anyhow::{anyhow, bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use hess::config::{self, Preset};
use hess::cycle::mine::{MineKind, MineParams};
use hess::cycle::Cycle;
use hess::io::atomic::{csv_string, write_atomic};
use hess::io::policies::PolicySet;
use hess::io::weights as weights_cli;
use hess::report::text;
use hess::sim::scenario::{ScenarioInputs, ScenarioSpec};
use std::io::Write as _;
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(
    name = "hess",
    version,
    about = "When is a supercapacitor pack worth adding to an EV battery? Simulate, size and report."
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Built-in vehicle presets.
    Presets {
        #[command(subcommand)]
        cmd: PresetsCmd,
    },
    /// Driving cycles: statistics and the mine-cycle generator.
    Cycle {
        #[command(subcommand)]
        cmd: CycleCmd,
    },
    /// Simulate one vehicle on one cycle with a strategy (battery-only by default).
    Simulate(SimulateArgs),
    /// Software-in-the-loop: the on-board controller crate against the plant (summary as `simulate`).
    Sil(SilArgs),
    /// SC sizing arithmetic (MODEL.md §9).
    Sizing {
        #[command(subcommand)]
        cmd: SizingCmd,
    },
    /// Fit the frozen reference loss Q_ref to battery-only cost targets (printed, never applied).
    Calibrate {
        /// VEHICLE:CYCLE:COST_PER_100KM, repeatable.
        #[arg(long)]
        target: Vec<String>,
        /// Use the paper's like-for-like battery-only costs (Sedan and SUV on CLTC-P) as targets.
        #[arg(long)]
        paper: bool,
        #[command(flatten)]
        json: JsonArg,
    },
    /// Dynamic-programming optimum of one vehicle + SC pack on one cycle (MODEL.md §10).
    Dp(DpArgs),
    /// SC sizing sweep: DP for every candidate × initial SoC (MODEL.md §9).
    Size(SizeArgs),
    /// Studies: many sweeps in one file, run as deterministic shards (e.g. a Slurm job array)
    /// and merged into one report.
    Study {
        #[command(subcommand)]
        cmd: StudyCmd,
    },
    /// Controller weight blobs: inspect, convert to and from JSON.
    Weights {
        #[command(subcommand)]
        cmd: WeightsCmd,
    },
    /// The controller's limits (rating, SC pack, SoC window) for the firmware build, as TOML.
    LimiterConfig {
        #[arg(long)]
        vehicle: String,
        /// SC pack, e.g. 109s1p (default: the paper's size for the vehicle).
        #[arg(long)]
        sc: Option<String>,
        /// Write the file here (atomically) instead of printing it.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Compare strategies on one vehicle + SC pack + cycle: cost split, SoC, capacity loss, gap to DP.
    Compare(CompareArgs),
    /// The shipped policies (BC, TD3, DRL-BC) through SIL on the paper's scenarios and, frozen, on
    /// unseen cycles: gap to the DP of each cycle, final SoC_sc, both actor paths (MODEL.md §11).
    Policies {
        /// A policies directory laid out like `policies/`
        /// (`<DIR>/<method>/<vehicle>-<cycle>-<NsXpY>.bin`; default: the policies built into hess).
        #[arg(long)]
        dir: Option<PathBuf>,
        /// Only the training cycles (skip the unseen ones).
        #[arg(long)]
        training_only: bool,
        /// The general policies (`<DIR>/general/<vehicle>[-<era>].bin`) on every training,
        /// validation and test cycle of their class (docs/TRAINING.md), with robustness runs.
        #[arg(long, conflicts_with = "training_only")]
        general: bool,
        /// The paper's specialists flown as the general policies are: their own cycle from five
        /// starts (0.65–0.85) and every other cycle of their class (cycles/split.toml).
        #[arg(long, conflicts_with_all = ["training_only", "general"])]
        specialists: bool,
        #[command(flatten)]
        foreign: ForeignArg,
        #[command(flatten)]
        json: JsonArg,
    },
    /// Rule-based strategy: extract a rules file from a scenario's DP, or show one (MODEL.md §11).
    Rules {
        #[command(subcommand)]
        cmd: RulesCmd,
    },
    /// Feasibility analysis (MODEL.md §12): the five scores per scenario and era (each re-solved),
    /// payback, break-even maps, verdicts and the paper's conclusions checked.
    Feasibility(FeasibilityArgs),
    /// Sensitivities (MODEL.md §12, Figs. 15–17): one parameter's preset keys overridden per
    /// value, the battery-only reference, the DP and the online EMS re-solved at every point.
    Sensitivity(SensitivityArgs),
    /// Shell completions, generated from these definitions, on standard output
    /// (`hess completions bash > ~/.local/share/bash-completion/completions/hess`).
    Completions {
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// The man page (roff) on standard output (`hess man | man -l -`), or with --dir one page
    /// per command (hess.1, hess-feasibility.1, …) written there.
    Man {
        /// Write every page into this directory (e.g. ~/.local/share/man/man1).
        #[arg(long)]
        dir: Option<PathBuf>,
    },
    /// Reproduce the paper's tables on built-in defaults into a results directory.
    Reproduce {
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Skip the SC sizing sweep (3,700 DP passes, minutes); the DP table and Fig. 5/8 remain.
        #[arg(long)]
        skip_sizing: bool,
        /// Also rewrite the generated result blocks of this README, and of the Markdown pages it
        /// links (docs/RESULTS.md, …), from the fresh results; the key figures go to docs/img/
        /// beside it.
        #[arg(long)]
        readme: Option<PathBuf>,
        /// Discard the sweep's finished candidates under OUT/size and start over.
        #[arg(long)]
        fresh: bool,
        /// A policies directory laid out like `policies/`
        /// (`<DIR>/<method>/<vehicle>-<cycle>-<NsXpY>.bin`) for the BC, TD3 and DRL-BC rows of
        /// tab_comp, the general policies and the feasibility EMS (default: the built-in ones).
        #[arg(long)]
        policies: Option<PathBuf>,
    },
}

// ---- Argument groups, each declared once and flattened into the commands that take it ----

/// `--vehicle`: a built-in name or a TOML file.
#[derive(clap::Args)]
struct VehicleArg {
    /// Built-in vehicle (sedan, suv, bus, truck) or a TOML file.
    #[arg(long)]
    vehicle: String,
}

/// `--vehicle --cycle --sc --era`: what [`ScenarioSpec`] loads and validates.
#[derive(clap::Args)]
struct ScenarioArgs {
    #[command(flatten)]
    vehicle: VehicleArg,
    #[command(flatten)]
    cycle: CycleArg,
    #[command(flatten)]
    sc: ScArg,
    #[command(flatten)]
    era: EraArg,
}

impl ScenarioArgs {
    fn spec(&self, soc_sc0: Option<f64>) -> ScenarioSpec<'_> {
        ScenarioSpec {
            vehicle: &self.vehicle.vehicle,
            cycle: self.cycle.cycle.as_deref(),
            sc: self.sc.sc.as_deref(),
            era: self.era.era.as_deref(),
            soc_sc0,
        }
    }
}

/// `--cycle`.
#[derive(clap::Args)]
struct CycleArg {
    /// Built-in cycle or a CSV file (default: the vehicle's default cycle).
    #[arg(long)]
    cycle: Option<String>,
}

/// `--sc`.
#[derive(clap::Args)]
struct ScArg {
    /// SC pack as NsXpY, e.g. 109s1p (simulate: none = battery-only; sil: the paper's size; dp: required).
    #[arg(long)]
    sc: Option<String>,
}

/// `--era`.
#[derive(clap::Args)]
struct EraArg {
    /// Price era (2026, 2030, 2030+; default: the preset's default era).
    #[arg(long)]
    era: Option<String>,
}

/// `--json`.
#[derive(clap::Args)]
struct JsonArg {
    /// Print one JSON object on standard output instead of text.
    #[arg(long)]
    json: bool,
}

/// `--allow-foreign-policy`, on every command that flies a weights blob.
#[derive(clap::Args)]
struct ForeignArg {
    /// Fly a policy trained for another vehicle, SC pack or DC/DC rating (its provenance and
    /// action scale are checked against the scenario; by default a mismatch is an error). The
    /// output then carries a warning naming the mismatch.
    #[arg(long)]
    allow_foreign_policy: bool,
}

impl ForeignArg {
    fn policy(&self) -> hess::ems::ForeignPolicy {
        hess::ems::ForeignPolicy::from_flag(self.allow_foreign_policy)
    }
}

/// `--out` (a per-step trace CSV) and `--json`.
#[derive(clap::Args)]
struct OutputArgs {
    /// Write the per-step trace CSV here (atomically).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    json: JsonArg,
}

/// `--soc-sc0`, on every command that starts a run (`--soc0`: the old spelling of dp and
/// compare, a hidden alias for one release; `main` prints the deprecation note).
#[derive(clap::Args)]
struct SocArg {
    /// Initial SC state of charge (checked against the preset's SC window).
    #[arg(long = "soc-sc0", alias = "soc0", default_value_t = 0.75)]
    soc_sc0: f64,
}

#[derive(Subcommand)]
enum WeightsCmd {
    /// Validate a blob; print its header, provenance and integer-vs-f32 error.
    Inspect {
        /// A blob file, or a built-in policy (`builtin:drl-bc/sedan-cltc_p-109s1p`).
        file: PathBuf,
        #[command(flatten)]
        json: JsonArg,
    },
    /// Print a blob's weights as JSON.
    ToJson { file: PathBuf },
    /// Encode a JSON weights file into a blob (validated, atomic write).
    FromJson {
        json: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
enum PresetsCmd {
    /// List the built-in vehicle presets.
    List {
        #[command(flatten)]
        json: JsonArg,
    },
    /// Print a preset (built-in name or file) fully resolved, as TOML (or JSON).
    Show {
        name: String,
        #[command(flatten)]
        json: JsonArg,
    },
}

#[derive(Subcommand)]
enum CycleCmd {
    /// Duration, distance, speeds, stop time and load spectral centroid f_c.
    Stats {
        /// Built-in cycle name or CSV path.
        cycle: String,
        /// Vehicle whose battery-only P_d gives f_c (default: the cycle's usual vehicle).
        #[arg(long)]
        vehicle: Option<String>,
        #[command(flatten)]
        json: JsonArg,
    },
    /// List the built-in cycles.
    List {
        #[command(flatten)]
        json: JsonArg,
    },
    /// Synthesize a cycle statistically like others: a Markov chain on speed × acceleration
    /// fitted to them (MODEL.md §14). Same sources and seed: same cycle, byte for byte.
    Synth {
        /// Source cycles: a comma list of built-in names or CSV paths.
        #[arg(long)]
        like: String,
        /// Seed of the random stream.
        #[arg(long)]
        seed: u64,
        /// Length of the cycle in seconds (1 to 999999; rows at t = 0..duration).
        #[arg(long)]
        duration: u64,
        /// Output CSV, written atomically (default: standard output); with it, the cycle's
        /// statistics beside the sources' are printed (--json: one object with the path, name,
        /// seed, duration, sources and both statistics).
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        json: JsonArg,
    },
    /// Generate a synthetic mine cycle (MODEL.md §14).
    Mine {
        #[arg(long, value_enum)]
        kind: Kind,
        #[arg(long)]
        grade_pct: Option<f64>,
        #[arg(long)]
        leg_km: Option<f64>,
        #[arg(long)]
        speed_kmh: Option<f64>,
        #[arg(long)]
        payload_kg: Option<f64>,
        /// Output CSV (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum Kind {
    Uphill,
    Downhill,
}

#[derive(Subcommand)]
enum SizingCmd {
    /// The Ns range, Np,max per Ns and the candidate count.
    Candidates {
        #[command(flatten)]
        vehicle: VehicleArg,
        #[command(flatten)]
        json: JsonArg,
    },
    /// Physicals of one pack: voltages, capacitance, energy, mass, volume, cost per era, ratios.
    Pack {
        #[command(flatten)]
        vehicle: VehicleArg,
        /// SC pack as NsXpY, e.g. 109s1p.
        #[arg(long)]
        sc: String,
        #[command(flatten)]
        json: JsonArg,
    },
}

#[derive(clap::Args)]
struct SimulateArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// battery-only | constant-split=F | rules=FILE | mpc[=HORIZON_S] | policy=BLOB[:f32|:int] | dp
    #[arg(long, default_value = "battery-only")]
    strategy: String,
    #[command(flatten)]
    soc: SocArg,
    #[command(flatten)]
    foreign: ForeignArg,
    #[command(flatten)]
    output: OutputArgs,
}

/// The controller's actor arithmetic.
#[derive(Clone, Copy, ValueEnum)]
enum ActorPath {
    /// The f32 network (the STM32's FPU).
    F32,
    /// The quantised integer network.
    Int,
}

#[derive(clap::Args)]
struct SilArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Controller weights blob (e.g. firmware-example/weights/placeholder.bin).
    #[arg(long)]
    weights: PathBuf,
    /// Actor arithmetic.
    #[arg(long, value_enum, default_value = "f32")]
    path: ActorPath,
    #[command(flatten)]
    soc: SocArg,
    #[command(flatten)]
    foreign: ForeignArg,
    #[command(flatten)]
    output: OutputArgs,
}

#[derive(clap::Args)]
struct DpArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    soc: SocArg,
    /// Where the power limits cannot be met on some steps, minimise the unserved energy
    /// (priced at dp.unserved_penalty_cny_per_kwh) and report it instead of refusing (MODEL.md
    /// §10): auto = only when the ordinary DP is infeasible, off = refuse, on = always.
    #[arg(long, default_value = "auto")]
    shortfall: hess::dp::Shortfall,
    #[command(flatten)]
    output: OutputArgs,
}

/// What `hess size` sweeps: one vehicle (with its cycle) or the paper's six scenarios.
#[derive(clap::Args)]
#[group(required = true, multiple = false)]
struct SizeTarget {
    /// Built-in vehicle or a TOML file.
    #[arg(long)]
    vehicle: Option<String>,
    /// All six scenarios of the paper.
    #[arg(long)]
    paper: bool,
}

#[derive(clap::Args)]
struct SizeArgs {
    #[command(flatten)]
    target: SizeTarget,
    #[command(flatten)]
    cycle: CycleArg,
    /// Results directory (one file per finished candidate; a rerun resumes) [default:
    /// results/size under the working directory, said on stderr].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Selection rule. min-loss: smallest battery capacity loss (mean over the initial SoC);
    /// min-cost: smallest operation cost (mean); fewest-cells-within=PCT: the fewest cells whose
    /// capacity-loss reduction is at least (100 − PCT) % of the best candidate's.
    #[arg(long, default_value = hess::sizing::sweep::DEFAULT_RULE)]
    rule: String,
    #[command(flatten)]
    era: EraArg,
    /// Discard finished candidates and start over.
    #[arg(long)]
    fresh: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    #[command(flatten)]
    json: JsonArg,
}

/// What `hess feasibility` evaluates: one scenario or the paper's six.
#[derive(clap::Args)]
#[group(required = true, multiple = false)]
struct FeasibilityTarget {
    /// Built-in vehicle or a TOML file (one scenario).
    #[arg(long)]
    vehicle: Option<String>,
    /// The paper's six scenarios.
    #[arg(long)]
    paper: bool,
}

/// Which SC sizes the analysis evaluates.
#[derive(Clone, Copy, ValueEnum)]
enum SizesArg {
    /// The paper's Table 4 sizes (or --sc).
    Paper,
    /// The sizes the sizing sweep selects (its store under --size-dir; computed there if missing).
    Selected,
}

#[derive(clap::Args)]
struct FeasibilityArgs {
    #[command(flatten)]
    target: FeasibilityTarget,
    #[command(flatten)]
    cycle: CycleArg,
    /// SC pack as NsXpY (default: the paper's size for the vehicle).
    #[arg(long)]
    sc: Option<String>,
    /// An era of the preset, or `all`.
    #[arg(long, default_value = "all")]
    era: String,
    /// The online EMS the scores use: `dp` or `policy=BLOB[:f32|:int]` (default: the shipped
    /// DRL-BC policy of each scenario under --policies where it exists, the DP otherwise).
    #[arg(long, conflicts_with = "policies")]
    ems: Option<String>,
    /// A policies directory laid out like `policies/`, whose
    /// `drl-bc/<vehicle>-<cycle>-<NsXpY>.bin` replace the policies built into hess.
    #[arg(long)]
    policies: Option<PathBuf>,
    /// SC sizes: the paper's Table 4, or the sweep's selection.
    #[arg(long, value_enum, default_value = "paper")]
    sizes: SizesArg,
    /// The sizing sweep's store for --sizes selected [default: results/size under the working
    /// directory, said on stderr].
    #[arg(long)]
    size_dir: Option<PathBuf>,
    /// Write the tables (Markdown, CSV, JSON) and the figures (Figs. 12–14, break-even maps) here.
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    foreign: ForeignArg,
    #[command(flatten)]
    json: JsonArg,
}

#[derive(Subcommand)]
enum StudyCmd {
    /// Validate a study file; print its units, the estimated CPU time and memory per shard and
    /// the shard sizes, and sbatch options for the array.
    Plan {
        file: PathBuf,
        /// How many shards to plan for.
        #[arg(long, default_value_t = 1)]
        shards: usize,
        /// Threads of one shard's run (sbatch --cpus-per-task).
        #[arg(long, default_value_t = 1)]
        cpus_per_task: usize,
        /// Print only the sbatch options of the array (--array, --cpus-per-task, --time, --mem).
        #[arg(long, conflicts_with = "json")]
        sbatch: bool,
        #[command(flatten)]
        json: JsonArg,
    },
    /// Compute one shard's units into DIR (one file per unit; a rerun skips finished ones). The
    /// whole study (no shard) also writes the merged report to DIR/report.
    Run {
        file: PathBuf,
        /// The study directory (shared by every shard of the study).
        #[arg(long)]
        out: PathBuf,
        /// This run's shard K/N. Default: a Slurm array task's (SLURM_ARRAY_TASK_ID −
        /// SLURM_ARRAY_TASK_MIN of SLURM_ARRAY_TASK_COUNT), else JOB_COMPLETION_INDEX of
        /// --shards (a Kubernetes Indexed Job), else the whole study.
        #[arg(long)]
        shard: Option<String>,
        /// The shard count (needed with JOB_COMPLETION_INDEX; checked against the others).
        #[arg(long)]
        shards: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        #[command(flatten)]
        json: JsonArg,
    },
    /// Check that every unit of a study directory is present once with the right fingerprint
    /// (naming the missing ones), then write the study's tables, CSVs and figures.
    Merge {
        dir: PathBuf,
        /// The report directory (default DIR/report).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Name the shard (of this many) of each missing unit.
        #[arg(long)]
        shards: Option<usize>,
        #[command(flatten)]
        json: JsonArg,
    },
}

#[derive(clap::Args)]
struct CompareArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Comma-separated strategies: battery-only, constant-split=F, rules=FILE, mpc[=HORIZON_S],
    /// policy=BLOB[:f32|:int], dp (battery-only = the vehicle without SC, the reference).
    #[arg(long, default_value = hess::ems::compare::DEFAULT_STRATEGIES)]
    strategies: String,
    #[command(flatten)]
    soc: SocArg,
    /// Write compare.json, compare.csv, compare.md and one trace CSV per strategy here.
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    foreign: ForeignArg,
    #[command(flatten)]
    json: JsonArg,
}

#[derive(Subcommand)]
enum RulesCmd {
    /// Fit the rule table to the DP optimum of a scenario from every `dp.soc0` and write it (TOML).
    Extract {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// The rules file to write (atomically).
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        json: JsonArg,
    },
    /// Validate a rules file and print its table.
    Show {
        file: PathBuf,
        #[command(flatten)]
        json: JsonArg,
    },
}

// ---- Output: every byte to stdout goes through `emit`, so a failed write is an error ----

/// Write `text` to standard output. A closed stdout (fd 1 not open) or a failed write (ENOSPC on
/// `/dev/full`, EIO) is an error, not a panic and not a silent exit 0; a reader that goes away
/// (EPIPE) still ends the process quietly through the default SIGPIPE disposition set in `main`.
fn emit(text: &str) -> Result<()> {
    if STDOUT_CLOSED_AT_START.load(std::sync::atomic::Ordering::Relaxed) {
        bail!("cannot write to standard output: it was closed when hess started");
    }
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| anyhow!("cannot write to standard output: {e}"))
}

/// Whether fd 1 was closed when the process started. Rust's runtime reopens a closed fd 1 on
/// `/dev/null` before `main`, which would lose the output silently with exit 0; a constructor in
/// `.init_array` runs before that and records the truth.
static STDOUT_CLOSED_AT_START: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);

#[cfg(target_os = "linux")]
#[used]
#[link_section = ".init_array"]
static RECORD_STDOUT_STATE: extern "C" fn() = {
    extern "C" fn record() {
        // SAFETY: F_GETFD only queries the descriptor flags of fd 1; no Rust state is touched
        // except an atomic, which needs no initialisation.
        let closed = unsafe { libc::fcntl(1, libc::F_GETFD) } == -1;
        STDOUT_CLOSED_AT_START.store(closed, std::sync::atomic::Ordering::Relaxed);
    }
    record
};

fn emit_json<T: serde::Serialize>(v: &T) -> Result<()> {
    emit(&format!("{}\n", serde_json::to_string_pretty(v)?))
}

/// JSON when asked for, else the text renderer's output.
fn emit_either<T: serde::Serialize>(
    json: &JsonArg,
    v: &T,
    text: impl FnOnce(&T) -> String,
) -> Result<()> {
    if json.json {
        emit_json(v)
    } else {
        emit(&text(v))
    }
}

/// Write a run's trace CSV if asked (atomically).
fn write_trace(out: Option<&Path>, r: &hess::sim::simulate::RunResult) -> Result<()> {
    match out {
        Some(path) => write_atomic(path, csv_string(&r.trace)?.as_bytes()),
        None => Ok(()),
    }
}

// ---- Commands ----

fn weights(cmd: WeightsCmd) -> Result<()> {
    match cmd {
        WeightsCmd::Inspect { file, json } => {
            let blob = match file.to_str() {
                Some(name) => hess::io::policies::PolicyRef::parse(name)?,
                None => hess::io::policies::PolicyRef::File(file),
            };
            emit_either(
                &json,
                &weights_cli::inspect_ref(&blob)?,
                weights_cli::render,
            )
        }
        WeightsCmd::ToJson { file } => emit(&format!("{}\n", weights_cli::blob_to_json(&file)?)),
        WeightsCmd::FromJson { json, out } => {
            let n = weights_cli::json_to_blob(&json, &out)?;
            emit(&format!("wrote {} ({n} bytes)\n", out.display()))
        }
    }
}

fn simulate(a: SimulateArgs) -> Result<()> {
    let inputs = a.scenario.spec(None).load()?;
    let r = hess::api::simulate(
        &inputs,
        &a.strategy,
        a.soc.soc_sc0,
        a.output.out.is_some(),
        a.foreign.policy(),
    )?;
    write_trace(a.output.out.as_deref(), &r)?;
    emit_either(&a.output.json, &r.summary, text::run_text)
}

fn sil(a: SilArgs) -> Result<()> {
    let path = match a.path {
        ActorPath::F32 => controller::Path::F32,
        ActorPath::Int => controller::Path::Int,
    };
    let (r, stats) = hess::sim::strategy::sil::run(&hess::sim::strategy::sil::SilRun {
        vehicle: &a.scenario.vehicle.vehicle,
        cycle: a.scenario.cycle.cycle.as_deref(),
        sc: a.scenario.sc.sc.as_deref(),
        weights: &a.weights,
        soc_sc0: a.soc.soc_sc0,
        era: a.scenario.era.era.as_deref(),
        path,
        record_trace: a.output.out.is_some(),
        foreign: a.foreign.policy(),
    })?;
    write_trace(a.output.out.as_deref(), &r)?;
    if a.output.json.json {
        return emit_json(&r.summary);
    }
    emit(&text::sil_text(&r.summary, &stats))
}

fn dp(a: DpArgs) -> Result<()> {
    let inputs: ScenarioInputs = a.scenario.spec(None).load()?;
    let (r, run) = hess::api::dp_with(&inputs, a.soc.soc_sc0, a.shortfall, a.output.out.is_some())?;
    write_trace(a.output.out.as_deref(), &run)?;
    emit_either(&a.output.json, &r, text::dp_text)
}

fn compare(a: CompareArgs) -> Result<()> {
    let specs = hess::api::parse_strategies(&a.strategies)?;
    if let Some(dir) = &a.out {
        // before the work: a study's or a store's directory is refused, not written into
        hess::io::outdir::refuse_foreign(dir, "hess compare", hess::io::outdir::RunKind::Compare)?;
    }
    let inputs = a.scenario.spec(Some(a.soc.soc_sc0)).load()?;
    let c = hess::api::compare(
        &inputs,
        &specs,
        a.soc.soc_sc0,
        a.out.is_some(),
        a.foreign.policy(),
    )?;
    if let Some(dir) = &a.out {
        let mut traces = Vec::new();
        write_atomic(
            &dir.join("compare.json"),
            serde_json::to_string_pretty(&c)?.as_bytes(),
        )?;
        write_atomic(&dir.join("compare.csv"), csv_string(&c.rows)?.as_bytes())?;
        write_atomic(
            &dir.join("compare.md"),
            hess::report::tables::compare_markdown(&c).as_bytes(),
        )?;
        for (i, (row, run)) in c.rows.iter().zip(&c.runs).enumerate() {
            let name = format!(
                "trace_{i}_{}.csv",
                hess::ems::compare::file_stem(&row.strategy)
            );
            write_atomic(&dir.join(&name), csv_string(&run.trace)?.as_bytes())?;
            traces.push(name);
        }
        // a previous run's rows that this one does not have
        hess::io::outdir::remove_stale(dir, "trace_", ".csv", &traces)?;
    }
    emit_either(&a.json, &c, text::compare_text)
}

fn policies(
    set: &PolicySet,
    unseen: bool,
    foreign: hess::ems::ForeignPolicy,
    json: &JsonArg,
) -> Result<()> {
    set.check()?;
    let rows = hess::report::policies::rows(set, true, unseen, foreign)?;
    if rows.is_empty() {
        bail!("no shipped policy in {set} (expected <method>/<vehicle>-<cycle>-<NsXpY>.bin)");
    }
    #[derive(serde::Serialize)]
    struct Out<'a> {
        rows: &'a [hess::report::policies::PolicyRow],
    }
    emit_either(json, &Out { rows: &rows }, |o| {
        hess::report::policies::markdown(o.rows)
    })
}

fn general_policies(
    set: &PolicySet,
    foreign: hess::ems::ForeignPolicy,
    json: &JsonArg,
) -> Result<()> {
    use hess::ems::general;
    set.check()?;
    let opts = general::GeneralOptions {
        foreign,
        ..Default::default()
    };
    let rows = general::rows(set, &opts)?;
    if rows.is_empty() {
        bail!("no general policy in {set} (expected general/<vehicle>[-<era>].bin with its .json)");
    }
    #[derive(serde::Serialize)]
    struct Out<'a> {
        rows: &'a [general::GeneralRow],
    }
    emit_either(json, &Out { rows: &rows }, |o| general::markdown(o.rows))
}

fn specialist_policies(
    set: &PolicySet,
    foreign: hess::ems::ForeignPolicy,
    json: &JsonArg,
) -> Result<()> {
    use hess::ems::general;
    set.check()?;
    let opts = general::GeneralOptions {
        foreign,
        ..general::GeneralOptions::specialists()
    };
    let rows = general::specialist_rows(set, &opts)?;
    if rows.is_empty() {
        bail!("no shipped specialist in {set} (expected <method>/<vehicle>-<cycle>-<NsXpY>.bin)");
    }
    #[derive(serde::Serialize)]
    struct Out<'a> {
        rows: &'a [general::GeneralRow],
    }
    emit_either(json, &Out { rows: &rows }, |o| {
        general::specialist_markdown(o.rows)
    })
}

fn rules(cmd: RulesCmd) -> Result<()> {
    use hess::ems::{rule, rules_file::RulesFile};
    match cmd {
        RulesCmd::Extract {
            scenario,
            out,
            json,
        } => {
            let r = rule::extract(&scenario.spec(None).load()?)?;
            r.write(&out)?;
            emit_either(&json, &r, |r| {
                format!("wrote {}\n{}", out.display(), text::rules_text(r))
            })
        }
        RulesCmd::Show { file, json } => {
            emit_either(&json, &RulesFile::load(&file)?, text::rules_text)
        }
    }
}

/// Where the sizing sweep stores its results without `--out` / `--size-dir`: `results/size`
/// under the working directory. A default that writes files says so (stderr, full path).
fn default_size_dir() -> PathBuf {
    let d = PathBuf::from("results/size");
    let shown = std::path::absolute(&d).unwrap_or_else(|_| d.clone());
    let _ = writeln!(
        std::io::stderr(),
        "hess: storing the sizing sweep's results under {} (no --out / --size-dir given)",
        shown.display()
    );
    d
}

fn size(a: SizeArgs) -> Result<()> {
    let out_dir = a.out.unwrap_or_else(default_size_dir);
    let opts = hess::sizing::sweep::SizeOptions {
        out_dir,
        rule: a.rule.parse()?,
        era: a.era.era,
        fresh: a.fresh,
        progress: !a.quiet,
    };
    let r = match (a.target.paper, a.target.vehicle) {
        (true, _) => {
            if a.cycle.cycle.is_some() {
                bail!("--cycle cannot be used with --paper (each scenario has its own cycle)");
            }
            hess::study::size_paper(&opts)?
        }
        (false, Some(v)) => {
            // the one entry point validates the vehicle, the cycle and the era
            let inputs = ScenarioSpec {
                vehicle: &v,
                cycle: a.cycle.cycle.as_deref(),
                era: opts.era.as_deref(),
                ..Default::default()
            }
            .load()?;
            vec![hess::api::size(
                inputs,
                &opts,
                &hess::sizing::sweep::Hook::default(),
            )?]
        }
        (false, None) => bail!("give --vehicle V or --paper"),
    };
    // one object, as every --json prints
    #[derive(serde::Serialize)]
    struct Out<'a> {
        scenarios: &'a [hess::sizing::sweep::ScenarioResult],
    }
    emit_either(&a.json, &Out { scenarios: &r }, |o| {
        let mut t = text::size_text(o.scenarios);
        for s in o.scenarios {
            let d = Path::new(&s.dir);
            let shown = std::path::absolute(d).unwrap_or_else(|_| d.to_path_buf());
            t.push_str(&format!("wrote {}\n", shown.display()));
        }
        t
    })
}

#[derive(clap::Args)]
struct SensitivityArgs {
    /// temp | electricity | degradation | ssb-degradation | sc-density.
    #[arg(long)]
    param: String,
    /// Comma-separated values (default: the preset grid `feasibility.sensitivity_*`): °C for
    /// temp, CNY/kWh for electricity, a multiplier for degradation and ssb-degradation, an
    /// energy-density factor for sc-density.
    #[arg(long)]
    values: Option<String>,
    #[command(flatten)]
    target: FeasibilityTarget,
    #[command(flatten)]
    cycle: CycleArg,
    /// SC pack as NsXpY (default: the paper's size for the vehicle).
    #[arg(long)]
    sc: Option<String>,
    /// An era of the preset (default: its default era); ssb-degradation always uses
    /// `feasibility.sensitivity_ssb_era`.
    #[arg(long)]
    era: Option<String>,
    /// The online EMS: `dp` or `policy=BLOB[:f32|:int]` (default: the shipped DRL-BC policy of
    /// each scenario under --policies where it exists, the DP otherwise).
    #[arg(long, conflicts_with = "policies")]
    ems: Option<String>,
    /// A policies directory laid out like `policies/`, whose
    /// `drl-bc/<vehicle>-<cycle>-<NsXpY>.bin` replace the policies built into hess.
    #[arg(long)]
    policies: Option<PathBuf>,
    /// Write the table (Markdown, CSV, JSON) and the figure here.
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    foreign: ForeignArg,
    #[command(flatten)]
    json: JsonArg,
}

fn sensitivity(a: SensitivityArgs) -> Result<()> {
    use hess::feasibility::sensitivity::{self as sens, Param};
    use hess::feasibility::{Sizes, Target};
    use std::io::IsTerminal;
    let param: Param = a.param.parse()?;
    let values = a.values.as_deref().map(sens::parse_values).transpose()?;
    let ems = hess::api::ems_choice(a.ems.as_deref(), a.policies.as_deref())?;
    let targets = match (a.target.paper, &a.target.vehicle) {
        (true, _) => {
            if a.cycle.cycle.is_some() || a.sc.is_some() {
                bail!("--cycle and --sc cannot be used with --paper (each scenario has its own cycle and size)");
            }
            Target::paper_all(&Sizes::Paper)?
        }
        (false, Some(v)) => vec![Target::single(
            v,
            a.cycle.cycle.as_deref(),
            a.sc.as_deref(),
            &Sizes::Paper,
        )?],
        (false, None) => bail!("give --vehicle V or --paper"),
    };
    let rep = sens::run(
        &targets,
        &sens::Options {
            params: vec![(param, values)],
            era: a.era.clone(),
            ems,
            foreign: a.foreign.policy(),
            progress: !a.json.json && std::io::stderr().is_terminal(),
        },
    )?;
    let mut text = String::new();
    if let Some(dir) = &a.out {
        for f in hess::report::sensitivity::write(&rep, dir)? {
            text.push_str(&format!("wrote {}\n", dir.join(f).display()));
        }
    }
    emit_either(&a.json, &rep, |r| {
        let mut s: String = r
            .studies
            .iter()
            .map(hess::report::sensitivity::markdown)
            .collect();
        s.push_str(&format!(
            "\n{} points in {:.1} s\n{text}",
            r.point_count, r.run_time_s
        ));
        for w in &r.warnings {
            s.push_str(&format!(
                "warning: {}\n",
                hess::io::weights::terminal_safe(w)
            ));
        }
        s
    })
}

fn feasibility(a: FeasibilityArgs) -> Result<()> {
    use hess::feasibility::{self as feas, Sizes, Target};
    let sizes = match a.sizes {
        SizesArg::Paper => Sizes::Paper,
        SizesArg::Selected => Sizes::Selected {
            store: a.size_dir.clone().unwrap_or_else(default_size_dir),
            progress: !a.json.json,
        },
    };
    let ems = hess::api::ems_choice(a.ems.as_deref(), a.policies.as_deref())?;
    let opts = feas::Options {
        era: Some(a.era.clone()),
        ems,
        foreign: a.foreign.policy(),
        breakeven: true,
    };
    let rep = match (a.target.paper, &a.target.vehicle) {
        (true, _) => {
            if a.cycle.cycle.is_some() || a.sc.is_some() {
                bail!("--cycle and --sc cannot be used with --paper (each scenario has its own cycle and size)");
            }
            feas::analyse(&Target::paper_all(&sizes)?, &opts)?
        }
        (false, Some(v)) => {
            let inputs = ScenarioSpec {
                vehicle: v,
                cycle: a.cycle.cycle.as_deref(),
                sc: a.sc.as_deref(),
                ..Default::default()
            }
            .load()?;
            hess::api::feasibility(inputs, &sizes, &opts, &hess::sizing::sweep::Hook::default())?
        }
        (false, None) => bail!("give --vehicle V or --paper"),
    };
    let mut text = String::new();
    if let Some(dir) = &a.out {
        for f in hess::report::feasibility::write(&rep, dir)? {
            text.push_str(&format!("wrote {}\n", dir.join(f).display()));
        }
    }
    emit_either(&a.json, &rep, |r| {
        format!("{}{text}", text::feasibility_text(r))
    })
}

fn study(cmd: StudyCmd) -> Result<()> {
    use hess::study::{self, Plan, Study};
    let load = |file: &Path| -> Result<Plan> { Plan::new(Study::load(file)?) };
    match cmd {
        StudyCmd::Plan {
            file,
            shards,
            cpus_per_task,
            sbatch,
            json,
        } => {
            if shards == 0 || shards > study::shard::MAX_SHARDS {
                bail!(
                    "--shards {shards}: must lie in [1, {}]",
                    study::shard::MAX_SHARDS
                );
            }
            let s = load(&file)?.summary(shards, cpus_per_task)?;
            if sbatch {
                let b = &s.sbatch;
                return emit(&format!(
                    "--array={} --cpus-per-task={} --time={} --mem={}\n",
                    b.array, b.cpus_per_task, b.time, b.mem
                ));
            }
            emit_either(&json, &s, hess::report::study::plan_text)
        }
        StudyCmd::Run {
            file,
            out,
            shard,
            shards,
            quiet,
            json,
        } => {
            let r = hess::api::study_run(
                &file,
                &out,
                shard.as_deref(),
                shards,
                &|k| std::env::var(k).ok(),
                !quiet,
                &hess::sizing::sweep::Hook::default(),
            )?;
            emit_either(&json, &r, hess::report::study::run_text)
        }
        StudyCmd::Merge {
            dir,
            out,
            shards,
            json,
        } => {
            let o = hess::api::study_merge(&dir, out.as_deref(), shards)?;
            emit_either(&json, &o, |o| {
                let mut t = format!(
                    "study {}: all {} units present, fingerprint {}\n",
                    o.study, o.units, o.fingerprint
                );
                for f in &o.files {
                    t.push_str(&format!("wrote {f}\n"));
                }
                t
            })
        }
    }
}

fn calibrate(target: &[String], paper: bool, json: &JsonArg) -> Result<()> {
    let mut targets = target
        .iter()
        .map(|t| t.parse())
        .collect::<Result<Vec<hess::sim::calibrate::Target>>>()?;
    if paper {
        for sc in hess::paper::SCENARIOS
            .iter()
            .filter(|s| !s.stand_in && s.vehicle != "truck")
        {
            targets.push(
                format!(
                    "{}:{}:{}",
                    sc.vehicle, sc.cycle, sc.battery_only_cost_per_100km
                )
                .parse()?,
            );
        }
    }
    emit_either(
        json,
        &hess::sim::calibrate::fit_q_ref(&targets)?,
        text::calibrate_text,
    )
}

fn cycle(cmd: CycleCmd) -> Result<()> {
    match cmd {
        CycleCmd::List { json } => {
            let list: Vec<(&str, &str)> = Cycle::builtin_names()
                .iter()
                .map(|n| (*n, Cycle::builtin_description(n).unwrap_or("")))
                .collect();
            // one object, as every --json prints: {"cycles": [{name, description}, …]}
            let obj = serde_json::json!({
                "cycles": list
                    .iter()
                    .map(|(n, d)| serde_json::json!({"name": n, "description": d}))
                    .collect::<Vec<_>>()
            });
            emit_either(&json, &obj, |_| text::cycle_list_text(&list))
        }
        CycleCmd::Stats {
            cycle,
            vehicle,
            json,
        } => {
            let c = Cycle::load(&cycle)?;
            let v = vehicle.unwrap_or_else(|| {
                hess::sim::cycle_report::default_vehicle_for(&c.name).to_string()
            });
            let r = hess::sim::cycle_report::cycle_report(&c, &Preset::load(&v)?)?;
            emit_either(&json, &r, text::cycle_stats_text)
        }
        CycleCmd::Synth {
            like,
            seed,
            duration,
            out,
            json,
        } => cycle_synth(&like, seed, duration, out.as_deref(), &json),
        CycleCmd::Mine {
            kind,
            grade_pct,
            leg_km,
            speed_kmh,
            payload_kg,
            out,
        } => {
            let mut p = MineParams::defaults(match kind {
                Kind::Uphill => MineKind::Uphill,
                Kind::Downhill => MineKind::Downhill,
            });
            if let Some(x) = grade_pct {
                p.grade_pct = x;
            }
            if let Some(x) = leg_km {
                p.leg_km = x;
            }
            if let Some(x) = speed_kmh {
                p.speed_kmh = x;
            }
            if let Some(x) = payload_kg {
                p.payload_kg = x;
            }
            let csv = hess::cycle::mine::to_csv(&hess::cycle::mine::generate(&p)?);
            match out {
                Some(path) => write_atomic(&path, csv.as_bytes()),
                None => emit(&csv),
            }
        }
    }
}

/// `hess cycle synth`: load the `--like` list, synthesize, write or print.
fn cycle_synth(
    like: &str,
    seed: u64,
    duration: u64,
    out: Option<&Path>,
    json: &JsonArg,
) -> Result<()> {
    use hess::cycle::synth::{self, SynthOptions, SynthReport, MAX_DURATION_S};
    if json.json && out.is_none() {
        bail!("--json prints the statistics on standard output, so the cycle needs --out FILE.csv");
    }
    let names: Vec<&str> = like.split(',').map(str::trim).collect();
    if names.iter().all(|n| n.is_empty()) {
        bail!(
            "--like: no source cycle given; expected a comma list of built-in names or CSV files"
        );
    }
    if names.iter().any(|n| n.is_empty()) {
        bail!("--like {like}: the list has an empty name");
    }
    let duration_s = u32::try_from(duration)
        .ok()
        .filter(|d| (1..=MAX_DURATION_S).contains(d))
        .ok_or_else(|| {
            anyhow!(
                "--duration: {duration} s is not in 1 to {MAX_DURATION_S} s (the cycle row limit)"
            )
        })?;
    let sources = names
        .iter()
        .map(|n| Cycle::load(n).with_context(|| format!("--like {n}")))
        .collect::<Result<Vec<_>>>()?;
    let refs: Vec<&Cycle> = sources.iter().collect();
    let opts = SynthOptions { seed, duration_s };
    let c = synth::synthesize(&refs, &opts)?;
    let csv = c.to_csv_string();
    let Some(path) = out else {
        return emit(&csv);
    };
    write_atomic(path, csv.as_bytes())?;
    let report = SynthReport {
        out: Some(path.display().to_string()),
        name: c.name.clone(),
        seed,
        duration_s,
        sources: names.iter().map(|n| n.to_string()).collect(),
        stats: synth::pooled_stats(&[&c]),
        source_stats: synth::pooled_stats(&refs),
    };
    emit_either(json, &report, text::synth_text)
}

/// `hess completions SHELL`: the script clap_complete generates from [`Cli`].
fn completions(shell: clap_complete::Shell) -> Result<()> {
    use clap::CommandFactory as _;
    let mut buf = Vec::new();
    clap_complete::generate(shell, &mut Cli::command(), "hess", &mut buf);
    emit(&String::from_utf8(buf).context("completion script is not UTF-8")?)
}

/// `hess man`: the top page on stdout, or every command's page into `dir` (each atomically).
fn man(dir: Option<&Path>) -> Result<()> {
    use clap::CommandFactory as _;
    fn render(cmd: &clap::Command) -> Result<Vec<u8>> {
        let mut buf = Vec::new();
        clap_mangen::Man::new(cmd.clone())
            .render(&mut buf)
            .context("rendering the man page")?;
        Ok(buf)
    }
    /// `cmd` as `name`, then its subcommands as `name-sub` (as git names its pages).
    fn pages(cmd: &clap::Command, name: String, out: &mut Vec<(String, Vec<u8>)>) -> Result<()> {
        let cmd = cmd.clone().name(name.clone());
        out.push((format!("{name}.1"), render(&cmd)?));
        for sub in cmd.get_subcommands().filter(|s| s.get_name() != "help") {
            pages(sub, format!("{name}-{}", sub.get_name()), out)?;
        }
        Ok(())
    }
    let mut cmd = Cli::command();
    cmd.build();
    let Some(dir) = dir else {
        return emit(&String::from_utf8(render(&cmd)?).context("man page is not UTF-8")?);
    };
    let mut out = Vec::new();
    pages(&cmd, "hess".into(), &mut out)?;
    let mut listed = String::new();
    for (file, bytes) in &out {
        write_atomic(&dir.join(file), bytes)?;
        listed.push_str(&format!("wrote {}\n", dir.join(file).display()));
    }
    emit(&listed)
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Completions { shell } => completions(shell),
        Cmd::Man { dir } => man(dir.as_deref()),
        Cmd::Presets {
            cmd: PresetsCmd::List { json },
        } => {
            let presets = config::builtin_names()
                .map(Preset::load)
                .collect::<Result<Vec<_>, _>>()?;
            // one object: {"presets": [{name, description, default_cycle}, …]}
            let obj = serde_json::json!({
                "presets": presets
                    .iter()
                    .map(|p| serde_json::json!({
                        "name": p.name,
                        "description": p.description,
                        "default_cycle": p.default_cycle,
                    }))
                    .collect::<Vec<_>>()
            });
            emit_either(&json, &obj, |_| text::presets_list_text(&presets))
        }
        Cmd::Presets {
            cmd: PresetsCmd::Show { name, json },
        } => emit_either(&json, &Preset::load(&name)?, Preset::to_toml_string),
        Cmd::Cycle { cmd } => cycle(cmd),
        Cmd::Simulate(a) => simulate(a),
        Cmd::Sil(a) => sil(a),
        Cmd::Weights { cmd } => weights(cmd),
        Cmd::LimiterConfig { vehicle, sc, out } => {
            emit(&hess::sim::strategy::sil::limiter_config_file(
                &vehicle,
                sc.as_deref(),
                out.as_deref(),
            )?)
        }
        Cmd::Sizing {
            cmd: SizingCmd::Candidates { vehicle, json },
        } => emit_either(
            &json,
            &hess::sizing::candidates(&Preset::load(&vehicle.vehicle)?),
            text::candidates_text,
        ),
        Cmd::Sizing {
            cmd: SizingCmd::Pack { vehicle, sc, json },
        } => {
            let sc = sc.parse().with_context(|| format!("--sc {sc}"))?;
            emit_either(
                &json,
                &hess::sizing::pack_physicals(&Preset::load(&vehicle.vehicle)?, sc),
                text::pack_text,
            )
        }
        Cmd::Calibrate {
            target,
            paper,
            json,
        } => calibrate(&target, paper, &json),
        Cmd::Dp(a) => dp(a),
        Cmd::Size(a) => size(a),
        Cmd::Study { cmd } => study(cmd),
        Cmd::Compare(a) => compare(a),
        Cmd::Feasibility(a) => feasibility(a),
        Cmd::Sensitivity(a) => sensitivity(a),
        Cmd::Rules { cmd } => rules(cmd),
        Cmd::Policies {
            dir,
            training_only,
            general,
            specialists,
            foreign,
            json,
        } => {
            let set = PolicySet::new(dir.as_deref());
            if specialists {
                specialist_policies(&set, foreign.policy(), &json)
            } else if general {
                general_policies(&set, foreign.policy(), &json)
            } else {
                policies(&set, !training_only, foreign.policy(), &json)
            }
        }
        Cmd::Reproduce {
            out,
            skip_sizing,
            readme,
            fresh,
            policies,
        } => {
            let set = PolicySet::new(policies.as_deref());
            set.check()?;
            let r = hess::report::reproduce_with(&out, !skip_sizing, fresh, &set)
                .with_context(|| format!("reproduce into {}", out.display()))?;
            let mut listed: String = r
                .files
                .iter()
                .map(|f| format!("wrote {}/{f}\n", r.out_dir))
                .collect();
            // the stage times on stderr (stdout lists the files); also in OUT/timings.json
            let t = &r.timings;
            let mut times = format!("{:<34} {:>8} {:>8}\n", "stage", "wall s", "CPU s");
            for s in &t.stages {
                times.push_str(&format!(
                    "{:<34} {:>8.1} {:>8.1}\n",
                    s.stage, s.wall_s, s.cpu_s
                ));
            }
            let load = |l: &[f64]| {
                l.iter()
                    .map(|x| format!("{x:.2}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            };
            times.push_str(&format!(
                "{:<34} {:>8.1} {:>8.1}\n{} threads; {} DP forward passes reused; load average {} at the start, {} at the end\n",
                "total",
                t.total_wall_s,
                t.total_cpu_s,
                t.threads,
                t.dp_forward_passes_reused,
                load(&t.load_avg_start),
                load(&t.load_avg_end)
            ));
            let _ = std::io::stderr().write_all(times.as_bytes());
            if let Some(path) = readme {
                // the README's blocks and those of the docs pages it links (docs/RESULTS.md, …)
                for page in hess::report::readme::update(&path, &out)? {
                    listed.push_str(&format!("updated {}\n", page.display()));
                }
                // the README's key figures, beside it under docs/img/
                let dir = path.parent().unwrap_or(Path::new("."));
                for f in hess::report::readme::copy_figures(&out, dir)? {
                    listed.push_str(&format!("updated {}\n", f.display()));
                }
            }
            emit(&listed)
        }
    }
}

fn main() {
    // Behave like other command-line tools when the reader goes away (`hess … | head`): die
    // quietly on SIGPIPE instead of reporting EPIPE.
    #[cfg(unix)]
    // SAFETY: called before any other thread exists; restores the default disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // an error quotes a long argument clipped (a 100 KB `--sc` is not echoed whole)
    let args: Vec<String> = std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind as K;
            let text = e.render().to_string();
            let help = matches!(
                e.kind(),
                K::DisplayHelp | K::DisplayVersion | K::DisplayHelpOnMissingArgumentOrSubcommand
            );
            let long = args
                .iter()
                .any(|a| a.chars().count() > hess::io::text::MAX_QUOTED_CHARS);
            if help || !long {
                e.exit(); // clap's own output (coloured): help, version, a usage error
            }
            let _ = write!(
                std::io::stderr(),
                "{}",
                hess::io::text::clip_message(&text, &args)
            );
            std::process::exit(e.exit_code());
        }
    };
    // one name per concept (issue 23): `--soc-sc0` everywhere; `--soc0` still parses (dp,
    // compare) for one release, with this note
    if args
        .iter()
        .skip(1)
        .any(|a| a == "--soc0" || a.starts_with("--soc0="))
    {
        let _ = writeln!(
            std::io::stderr(),
            "note: --soc0 is deprecated and will be removed; use --soc-sc0 (the same value)"
        );
    }
    if let Err(e) = run(cli) {
        // stderr may be gone too: the exit code still tells.
        let msg = hess::io::text::clip_message(&format!("{e:#}"), &args);
        let _ = writeln!(std::io::stderr(), "error: {msg}");
        std::process::exit(1);
    }
}
