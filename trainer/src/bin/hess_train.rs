//! `hess-train`: train the HESS actor (BC, TD3 or DRL-BC) on one scenario, or the three methods
//! on the paper's six scenarios (`--paper`), writing `DIR/<method>/<vehicle>-<cycle>-<NsXpY>.bin`
//! (the controller's weights blob), a summary JSON beside it, a convergence log (`.log.csv`,
//! `.log.svg`) and, while running, a checkpoint (`.ckpt`) from which an interrupted run resumes
//! automatically. Run from the repository root:
//!
//! ```text
//! cargo run --release -p trainer --bin hess-train -- --vehicle sedan --cycle cltc_p --sc 109s1p --method drl-bc --out policies
//! cargo run --release -p trainer --bin hess-train -- --paper --out policies
//! ```

use anyhow::{bail, Context, Result};
use clap::Parser;
use hess::sim::scenario::ScenarioSpec;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use trainer::train::{self, Method, Outcome, Outputs, RunOptions, TrainConfig};

#[derive(Parser)]
#[command(
    name = "hess-train",
    version,
    about = "Train the HESS controller's actor (BC, TD3, DRL-BC) against the DP and export its weights blob."
)]
struct Args {
    /// Built-in vehicle or preset TOML file.
    #[arg(long, required_unless_present = "paper")]
    vehicle: Option<String>,
    /// Built-in cycle or CSV file (default: the vehicle's default cycle).
    #[arg(long)]
    cycle: Option<String>,
    /// SC pack as NsXpY (default: the paper's Table 4 size of the vehicle).
    #[arg(long)]
    sc: Option<String>,
    /// Training method.
    #[arg(long, value_enum, required_unless_present_any = ["paper", "general"])]
    method: Option<Method>,
    /// A general policy of the vehicle (BC + DAgger on its class's training cycles, selected on
    /// its validation runs; docs/TRAINING.md), written to DIR/general/<vehicle>[-<era>].bin.
    #[arg(long, conflicts_with_all = ["paper", "cycle", "method", "steps"], requires = "vehicle")]
    general: bool,
    /// Era of prices and cells (general policies; default: the preset's).
    #[arg(long, requires = "general")]
    era: Option<String>,
    /// The three methods on the paper's six scenarios at the Table 4 sizes.
    #[arg(long, conflicts_with_all = ["vehicle", "cycle", "sc", "method"])]
    paper: bool,
    /// Output directory (blobs go to DIR/<method>/).
    #[arg(long)]
    out: PathBuf,
    /// Updates (BC: all BC updates; TD3, DRL-BC: the main TD3 phase). Default: the method's.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    steps: Option<u64>,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 42)]
    seed: u64,
    /// Write a checkpoint at most every this many seconds.
    #[arg(long, default_value_t = 30.0)]
    checkpoint_every: f64,
    /// Stop (after a checkpoint) after this many seconds; a rerun resumes.
    #[arg(long)]
    stop_after: Option<f64>,
    /// Override training settings with a JSON object merged into the defaults, e.g.
    /// '{"bc": {"dagger_rounds": 6}}' (unknown keys are errors; part of the run's fingerprint).
    #[arg(long)]
    set: Option<String>,
    /// Print each finished run's summary as JSON.
    #[arg(long)]
    json: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

struct Bar(ProgressBar);

impl train::Progress for Bar {
    fn set_stage(&self, stage: &str, total: u64) {
        self.0.set_length(total);
        self.0.set_position(0);
        self.0.set_prefix(stage.to_owned());
    }
    fn set_position(&self, pos: u64, msg: &str) {
        self.0.set_position(pos);
        self.0.set_message(msg.to_owned());
    }
}

/// One run to do: its configuration and where it writes.
struct Job {
    label: String,
    cfg: TrainConfig,
    out: Outputs,
}

fn job(
    a: &Args,
    method: Method,
    vehicle: &str,
    cycle: Option<&str>,
    sc: Option<&str>,
) -> Result<Job> {
    let sc = paper_sc(vehicle, sc)?;
    let inputs = ScenarioSpec {
        vehicle,
        cycle,
        sc: Some(&sc),
        ..Default::default()
    }
    .load()?;
    let sc_cfg = inputs.require_sc("training")?;
    let cycle_spec = cycle.map_or_else(|| inputs.cycle.name.clone(), str::to_owned);
    let mut cfg = TrainConfig::new(
        method,
        vehicle,
        &cycle_spec,
        &sc_cfg.to_string(),
        a.seed,
        a.steps,
    );
    if let Some(patch) = &a.set {
        let v: serde_json::Value = serde_json::from_str(patch).context("--set: not JSON")?;
        cfg = cfg.merged(&v)?;
    }
    let out = Outputs::new(
        &a.out,
        method,
        &inputs.preset.name,
        &inputs.cycle.name,
        &sc_cfg.to_string(),
    );
    Ok(Job {
        label: format!(
            "{} {} {} {}",
            method.name(),
            inputs.preset.name,
            inputs.cycle.name,
            sc_cfg
        ),
        cfg,
        out,
    })
}

/// A progress bar whose line starts with `head` (hidden with `--quiet`).
fn progress_bar(quiet: bool, head: &str) -> Result<ProgressBar> {
    if quiet {
        return Ok(ProgressBar::hidden());
    }
    let b = ProgressBar::new(0);
    b.set_style(
        ProgressStyle::with_template(&format!(
            "{head} {{bar:30}} {{pos}}/{{len}} {{elapsed_precise}} eta {{eta}} {{msg}}"
        ))
        .context("progress bar template")?,
    );
    Ok(b)
}

/// The paper's Table 4 size of `vehicle`, or `--sc`.
fn paper_sc(vehicle: &str, sc: Option<&str>) -> Result<String> {
    match sc {
        Some(s) => Ok(s.to_owned()),
        None => hess::paper::TABLE4
            .iter()
            .find(|t| t.0 == vehicle)
            .map(|t| t.1.to_owned())
            .with_context(|| {
                format!("--sc: vehicle `{vehicle}` has no paper size; give --sc NsXpY")
            }),
    }
}

/// `--general`: one general policy.
fn general(a: &Args) -> Result<()> {
    let vehicle = a.vehicle.as_deref().context("--general needs --vehicle")?;
    let sc = paper_sc(vehicle, a.sc.as_deref())?;
    let mut cfg = trainer::general::GeneralConfig::new(vehicle, &sc, a.era.as_deref(), a.seed);
    if let Some(patch) = &a.set {
        let v: serde_json::Value = serde_json::from_str(patch).context("--set: not JSON")?;
        cfg = cfg.merged(&v)?;
    }
    let bar = progress_bar(
        a.quiet,
        &format!("general {} {sc} {{prefix:>12}}", cfg.stem()),
    )?;
    let s = trainer::general::run(&cfg, &a.out, &Bar(bar.clone()))?;
    bar.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        println!(
            "general {}: wrote {} ({} bytes), {:.0} s",
            cfg.stem(),
            s.blob,
            s.blob_bytes,
            s.wall_s
        );
        for r in &s.runs {
            println!(
                "  {:<16} {:<10} from {:.2}: gap {:+7.3}% (int {:+7.3}%), final SoC_sc {:.4} (int {:.4}){}",
                r.cycle,
                format!("{:?}", r.role).to_lowercase(),
                r.soc_sc0,
                r.gap_pct,
                r.gap_int_pct,
                r.f32.final_soc_sc,
                r.int.final_soc_sc,
                if r.in_band && r.in_band_int { "" } else { "  (outside the band)" }
            );
        }
    }
    Ok(())
}

fn main() -> Result<()> {
    let a = Args::parse();
    if !(a.checkpoint_every.is_finite() && a.checkpoint_every >= 0.0) {
        bail!("--checkpoint-every must be a number of seconds ≥ 0");
    }
    if a.stop_after.is_some_and(|s| !(s.is_finite() && s >= 0.0)) {
        bail!("--stop-after must be a number of seconds ≥ 0");
    }
    if a.general {
        return general(&a);
    }
    let jobs: Vec<Job> = if a.paper {
        let mut v = Vec::new();
        for method in Method::ALL {
            for s in &hess::paper::SCENARIOS {
                v.push(job(&a, method, s.vehicle, Some(s.cycle), Some(s.paper_sc))?);
            }
        }
        v
    } else {
        let (Some(vehicle), Some(method)) = (a.vehicle.as_deref(), a.method) else {
            bail!("--vehicle and --method are required (or --paper)");
        };
        vec![job(
            &a,
            method,
            vehicle,
            a.cycle.as_deref(),
            a.sc.as_deref(),
        )?]
    };
    let opts = RunOptions {
        checkpoint_every_s: a.checkpoint_every,
        stop_after_s: a.stop_after,
    };
    let n = jobs.len();
    for (i, j) in jobs.iter().enumerate() {
        let bar = progress_bar(
            a.quiet,
            &format!("[{}/{n}] {} {{prefix:>15}}", i + 1, j.label),
        )?;
        let outcome = train::run(&j.cfg, &j.out, &opts, &Bar(bar.clone()))
            .with_context(|| j.label.clone())?;
        bar.finish_and_clear();
        match outcome {
            Outcome::Finished(s) => {
                if a.json {
                    println!("{}", serde_json::to_string_pretty(&*s)?);
                } else {
                    println!(
                        "{}: wrote {} ({} bytes) — gap to DP {:+.3}% (int {:+.3}%), final SoC_sc {:.4}{}, {:.0} s",
                        j.label,
                        j.out.blob.display(),
                        s.blob_bytes,
                        s.gap_pct,
                        s.gap_int_pct,
                        s.shipped_f32.final_soc_sc,
                        if s.shipped_f32.success { " (success)" } else { " (terminal SoC missed)" },
                        s.wall_s
                    );
                }
            }
            Outcome::Stopped => {
                println!(
                    "{}: stopped; checkpoint {} (run again to resume)",
                    j.label,
                    j.out.checkpoint.display()
                );
                return Ok(());
            }
            Outcome::AlreadyDone(p) => {
                println!(
                    "{}: {} is up to date (same configuration), skipped",
                    j.label,
                    p.display()
                );
            }
        }
    }
    Ok(())
}
