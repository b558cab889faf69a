//! The `hess` command line: argument parsing and printing only; every command is a library call.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use hess::config::{self, Preset};
use hess::cycle::mine::{MineKind, MineParams};
use hess::cycle::Cycle;
use hess::io::atomic::{csv_string, write_atomic};
use hess::plant::supercap::ScConfig;
use hess::sim::scenario::Scenario;
use std::path::PathBuf;

// Weight-blob tools (`hess weights …`).
use hess::io::weights as weights_cli;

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
        #[arg(long)]
        json: bool,
    },
    /// Dynamic-programming optimum of one vehicle + SC pack on one cycle (MODEL.md §10).
    Dp(DpArgs),
    /// SC sizing sweep: DP for every candidate × initial SoC (MODEL.md §9).
    Size(SizeArgs),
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
    /// Reproduce the paper's tables on built-in defaults into a results directory.
    Reproduce {
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Skip the SC sizing sweep (3,700 DP passes, minutes); the DP table and Fig. 5/8 remain.
        #[arg(long)]
        skip_sizing: bool,
    },
}

#[derive(Subcommand)]
enum WeightsCmd {
    /// Validate a blob; print its header, provenance and integer-vs-f32 error.
    Inspect {
        file: PathBuf,
        #[arg(long)]
        json: bool,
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

fn weights(cmd: WeightsCmd) -> Result<()> {
    match cmd {
        WeightsCmd::Inspect { file, json } => {
            let s = weights_cli::inspect(&file)?;
            if json {
                return print_json(&s);
            }
            print!("{}", weights_cli::render(&s));
        }
        WeightsCmd::ToJson { file } => println!("{}", weights_cli::blob_to_json(&file)?),
        WeightsCmd::FromJson { json, out } => {
            let n = weights_cli::json_to_blob(&json, &out)?;
            println!("wrote {} ({n} bytes)", out.display());
        }
    }
    Ok(())
}

#[derive(Subcommand)]
enum PresetsCmd {
    /// List the built-in vehicle presets.
    List,
    /// Print a preset (built-in name or file) fully resolved, as TOML (or JSON).
    Show {
        name: String,
        #[arg(long)]
        json: bool,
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
        #[arg(long)]
        json: bool,
    },
    /// List the built-in cycles.
    List,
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
        #[arg(long)]
        vehicle: String,
        #[arg(long)]
        json: bool,
    },
    /// Physicals of one pack: voltages, capacitance, energy, mass, volume, cost per era, ratios.
    Pack {
        #[arg(long)]
        vehicle: String,
        #[arg(long)]
        sc: String,
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// Built-in vehicle (sedan, suv, bus, truck) or a TOML file.
    #[arg(long)]
    vehicle: String,
    /// Built-in cycle or a CSV file (default: the vehicle's default cycle).
    #[arg(long)]
    cycle: Option<String>,
    /// SC pack, e.g. 109s1p (default: none, battery-only vehicle).
    #[arg(long)]
    sc: Option<String>,
    /// battery-only | constant-split=FRACTION
    #[arg(long, default_value = "battery-only")]
    strategy: String,
    /// Initial SC state of charge.
    #[arg(long, default_value_t = 0.75)]
    soc_sc0: f64,
    /// Price era (2026, 2030, 2030+; default: the preset's default era).
    #[arg(long)]
    era: Option<String>,
    /// Write the per-step trace CSV here.
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct SilArgs {
    /// Built-in vehicle (sedan, suv, bus, truck) or a TOML file.
    #[arg(long)]
    vehicle: String,
    /// Built-in cycle or a CSV file (default: the vehicle's default cycle).
    #[arg(long)]
    cycle: Option<String>,
    /// Controller weights blob (e.g. firmware-example/weights/placeholder.bin).
    #[arg(long)]
    weights: PathBuf,
    /// SC pack, e.g. 109s1p (default: the paper's size for the vehicle).
    #[arg(long)]
    sc: Option<String>,
    /// Actor arithmetic: f32 or int.
    #[arg(long, default_value = "f32")]
    path: String,
    /// Initial SC state of charge.
    #[arg(long, default_value_t = 0.75)]
    soc_sc0: f64,
    /// Price era (default: the preset's default era).
    #[arg(long)]
    era: Option<String>,
    /// Write the per-step trace CSV here.
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

fn sil(a: SilArgs) -> Result<()> {
    let path = match a.path.as_str() {
        "f32" => controller::Path::F32,
        "int" => controller::Path::Int,
        other => bail!("--path {other}: expected f32 or int"),
    };
    let (r, stats) = hess::sim::strategy::sil::run(&hess::sim::strategy::sil::SilRun {
        vehicle: &a.vehicle,
        cycle: a.cycle.as_deref(),
        sc: a.sc.as_deref(),
        weights: &a.weights,
        soc_sc0: a.soc_sc0,
        era: a.era.as_deref(),
        path,
        record_trace: a.out.is_some(),
    })?;
    write_trace(a.out.as_deref(), &r)?;
    if a.json {
        return print_json(&r.summary);
    }
    let s = &r.summary;
    print_run_header(s);
    println!(
        "  operation cost       {:.3} CNY/100 km over {:.3} km",
        s.cost_per_100km, s.distance_km
    );
    println!(
        "  SoC_sc               {:.4} → {:.4} (min {:.4}, max {:.4}); plant had to project {} commands",
        s.soc_sc_initial.unwrap_or(f64::NAN),
        s.final_soc_sc.unwrap_or(f64::NAN),
        s.min_soc_sc.unwrap_or(f64::NAN),
        s.max_soc_sc.unwrap_or(f64::NAN),
        s.sc_limited_steps
    );
    println!(
        "  controller           {} steps: {} faults, limits active: rating {}, SC current {}, SoC window {}",
        stats.steps,
        stats.fault_steps,
        stats.rating_limited_steps,
        stats.current_limited_steps,
        stats.soc_window_limited_steps
    );
    Ok(())
}

#[derive(clap::Args)]
struct DpArgs {
    /// Built-in vehicle (sedan, suv, bus, truck) or a TOML file.
    #[arg(long)]
    vehicle: String,
    /// Built-in cycle or a CSV file (default: the vehicle's default cycle).
    #[arg(long)]
    cycle: Option<String>,
    /// SC pack, e.g. 166s1p.
    #[arg(long)]
    sc: String,
    /// Initial SC state of charge.
    #[arg(long, default_value_t = 0.75)]
    soc0: f64,
    /// Price era (default: the preset's default era).
    #[arg(long)]
    era: Option<String>,
    /// Write the re-simulated trajectory (trace CSV) here.
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct SizeArgs {
    /// Built-in vehicle or a TOML file (not with --paper).
    #[arg(long, required_unless_present = "paper", conflicts_with = "paper")]
    vehicle: Option<String>,
    /// Built-in cycle or a CSV file (default: the vehicle's default cycle).
    #[arg(long, conflicts_with = "paper")]
    cycle: Option<String>,
    /// All six scenarios of the paper.
    #[arg(long)]
    paper: bool,
    /// Results directory (one file per finished candidate; a rerun resumes).
    #[arg(long, default_value = "results/size")]
    out: PathBuf,
    /// Selection rule. min-loss: smallest battery capacity loss (mean over the initial SoC);
    /// min-cost: smallest operation cost (mean); fewest-cells-within=PCT: the fewest cells whose
    /// capacity-loss reduction is at least (100 − PCT) % of the best candidate's.
    #[arg(long, default_value = hess::sizing::sweep::DEFAULT_RULE)]
    rule: String,
    /// Price era (default: the preset's default era).
    #[arg(long)]
    era: Option<String>,
    /// Discard finished candidates and start over.
    #[arg(long)]
    fresh: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    #[arg(long)]
    json: bool,
}

fn print_json<T: serde::Serialize>(v: &T) -> Result<()> {
    println!("{}", serde_json::to_string_pretty(v)?);
    Ok(())
}

/// Write a run's trace CSV if asked (atomically).
fn write_trace(out: Option<&std::path::Path>, r: &hess::sim::simulate::RunResult) -> Result<()> {
    match out {
        Some(path) => write_atomic(path, csv_string(&r.trace)?.as_bytes()),
        None => Ok(()),
    }
}

/// The first line of a run's text summary.
fn print_run_header(s: &hess::sim::simulate::RunSummary) {
    println!(
        "{} on {} — {} (SC: {}, era {})",
        s.vehicle,
        s.cycle,
        s.strategy,
        s.sc.as_deref().unwrap_or("none"),
        s.era
    );
}

fn parse_sc(s: &str) -> Result<ScConfig> {
    Ok(s.parse::<ScConfig>()?)
}

fn simulate(a: SimulateArgs) -> Result<()> {
    let preset = Preset::load(&a.vehicle)?;
    let cycle = Cycle::load(a.cycle.as_deref().unwrap_or(&preset.default_cycle))?;
    let sc = a.sc.as_deref().map(parse_sc).transpose()?;
    let mut strategy = hess::sim::strategy::parse(&a.strategy).map_err(anyhow::Error::msg)?;
    if sc.is_none() && a.strategy != "battery-only" {
        bail!("--strategy {} needs an SC pack (--sc NsXp)", a.strategy);
    }
    if let Some(cfg) = sc {
        let lo = preset.sc_cell.soc_min;
        let hi = preset.sc_cell.soc_max;
        if !(lo..=hi).contains(&a.soc_sc0) {
            bail!(
                "--soc-sc0 {} is outside the SC window [{lo}, {hi}] ({cfg})",
                a.soc_sc0
            );
        }
    }
    let scen = Scenario::new(&preset, &cycle, sc, a.era.as_deref())?;
    let r = scen.run(strategy.as_mut(), a.soc_sc0, a.out.is_some());
    write_trace(a.out.as_deref(), &r)?;
    if a.json {
        return print_json(&r.summary);
    }
    let s = &r.summary;
    print_run_header(s);
    println!(
        "  distance             {:.3} km over {} s",
        s.distance_km, s.duration_s
    );
    println!("  energy demand        {:.4} kWh (traction {:.4}, regen {:.4}); drawn from storage {:.4} kWh", s.energy_demand_kwh, s.energy_traction_kwh, s.energy_regen_kwh, s.energy_internal_kwh);
    println!(
        "  losses               battery {:.4} kWh, SC {:.4} kWh, DC/DC {:.4} kWh",
        s.loss_battery_kwh, s.loss_sc_kwh, s.loss_dcdc_kwh
    );
    println!(
        "  peak demand          {:.2} kW (battery {:.2} kW)",
        s.peak_demand_kw, s.peak_battery_kw
    );
    println!(
        "  pack-limit steps     {} (shortfall {:.5} kWh)",
        s.over_limit_steps, s.shortfall_kwh
    );
    println!(
        "  motor trace miss     {} steps ({:.5} kWh); friction braking {:.4} kWh",
        s.trace_miss_steps, s.trace_miss_kwh, s.friction_brake_kwh
    );
    println!(
        "  cell terminal V      min {:.4} V, max {:.4} V ({} steps outside the window)",
        s.min_cell_terminal_v, s.max_cell_terminal_v, s.cell_voltage_violation_steps
    );
    if let (Some(a0), Some(a1)) = (s.soc_sc_initial, s.final_soc_sc) {
        println!(
            "  SoC_sc               {a0:.4} → {a1:.4} (min {:.4}, max {:.4}); SC limited {} steps",
            s.min_soc_sc.unwrap_or(f64::NAN),
            s.max_soc_sc.unwrap_or(f64::NAN),
            s.sc_limited_steps
        );
    }
    println!(
        "  SoC_bat              {:.4} → {:.4}",
        s.soc_bat_initial, s.soc_bat_final
    );
    println!("  capacity loss        {:.4e} %", s.capacity_loss_pct);
    println!(
        "  operation cost       {:.3} CNY/100 km = traction {:.3} + loss {:.3} + degradation {:.3}",
        s.cost_per_100km,
        s.cost_traction_per_100km,
        s.cost_loss_per_100km,
        s.cost_degradation_per_100km
    );
    if s.flagged {
        println!("  FLAGGED: the demand was not fully met (pack limit or motor envelope); see the counts above");
    }
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Presets {
            cmd: PresetsCmd::List,
        } => {
            for n in config::builtin_names() {
                let p = Preset::load(n)?;
                println!(
                    "{n:6} {} (default cycle {})",
                    p.description, p.default_cycle
                );
            }
        }
        Cmd::Presets {
            cmd: PresetsCmd::Show { name, json },
        } => {
            let p = Preset::load(&name)?;
            if json {
                print_json(&p)?;
            } else {
                print!("{}", p.to_toml_string());
            }
        }
        Cmd::Cycle {
            cmd: CycleCmd::List,
        } => {
            for n in Cycle::builtin_names() {
                println!("{n:15} {}", Cycle::builtin_description(n).unwrap_or(""));
            }
        }
        Cmd::Cycle {
            cmd:
                CycleCmd::Stats {
                    cycle,
                    vehicle,
                    json,
                },
        } => {
            let c = Cycle::load(&cycle)?;
            let v = vehicle.unwrap_or_else(|| {
                hess::sim::cycle_report::default_vehicle_for(&c.name).to_string()
            });
            let r = hess::sim::cycle_report::cycle_report(&c, &Preset::load(&v)?)?;
            if json {
                print_json(&r)?;
            } else {
                let s = &r.stats;
                println!("{}: {} s, {:.3} km, max {:.2} km/h, mean {:.2} km/h, stopped {} s, f_c {:.2} mHz ({} battery-only P_d)",
                    r.cycle, s.duration_s, s.distance_km, s.max_speed_kmh, s.mean_speed_kmh, s.stop_time_s, r.f_c_mhz, r.f_c_vehicle);
            }
        }
        Cmd::Cycle {
            cmd:
                CycleCmd::Mine {
                    kind,
                    grade_pct,
                    leg_km,
                    speed_kmh,
                    payload_kg,
                    out,
                },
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
                Some(path) => write_atomic(&path, csv.as_bytes())?,
                None => print!("{csv}"),
            }
        }
        Cmd::Simulate(a) => simulate(a)?,
        Cmd::Sil(a) => sil(a)?,
        Cmd::Weights { cmd } => weights(cmd)?,
        Cmd::LimiterConfig { vehicle, sc, out } => print!(
            "{}",
            hess::sim::strategy::sil::limiter_config_file(&vehicle, sc.as_deref(), out.as_deref())?
        ),
        Cmd::Sizing {
            cmd: SizingCmd::Candidates { vehicle, json },
        } => {
            let c = hess::sizing::candidates(&Preset::load(&vehicle)?);
            if json {
                print_json(&c)?;
            } else {
                println!(
                    "{}: Ns in [{}, {}], {} candidates",
                    c.vehicle, c.ns_min, c.ns_max, c.count
                );
                let listed: Vec<String> = c
                    .np_max
                    .iter()
                    .map(|(ns, np)| format!("{ns}s:{np}"))
                    .collect();
                println!("Np,max per Ns: {}", listed.join(" "));
            }
        }
        Cmd::Sizing {
            cmd: SizingCmd::Pack { vehicle, sc, json },
        } => {
            let ph = hess::sizing::pack_physicals(&Preset::load(&vehicle)?, parse_sc(&sc)?);
            if json {
                print_json(&ph)?;
            } else {
                println!(
                    "{} {} ({} cells){}",
                    ph.vehicle,
                    ph.sc,
                    ph.cells,
                    if ph.within_ns_range && ph.within_np_max {
                        ""
                    } else {
                        " — NOT a feasible candidate of MODEL.md §9"
                    }
                );
                println!("  voltage      {:.2} … {:.2} V", ph.v_min_v, ph.v_max_v);
                println!(
                    "  capacitance  {:.3} F, resistance {:.4} Ω",
                    ph.capacitance_f, ph.r_ohm
                );
                println!(
                    "  energy       {:.4} kWh (stored, 3.3 Wh/cell)",
                    ph.stored_energy_kwh
                );
                println!(
                    "  mass         {:.2} kg ({:.1} % of the battery's {:.1} kg)",
                    ph.mass_kg, ph.mass_ratio_pct, ph.battery_mass_kg
                );
                println!(
                    "  volume       {:.4} m³ ({:.1} % of the battery's {:.4} m³)",
                    ph.volume_m3, ph.volume_ratio_pct, ph.battery_volume_m3
                );
                for e in &ph.cost {
                    println!(
                        "  cost {:6}  {:.0} CNY ({:.2} % of the battery asset value)",
                        e.era, e.sc_cost_cny, e.sc_cost_ratio_pct
                    );
                }
            }
        }
        Cmd::Calibrate {
            target,
            paper,
            json,
        } => {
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
            let f = hess::sim::calibrate::fit_q_ref(&targets)?;
            if json {
                print_json(&f)?;
            } else {
                println!(
                    "Q_ref: default {} → fitted {:.6} (rms relative error {:.3} %)",
                    f.q_ref_default, f.q_ref_fit, f.rms_rel_error_pct
                );
                for r in &f.rows {
                    println!(
                        "  {:6} {:15} target {:8.3}  default {:8.3}  fitted {:8.3} ({:+.2} %)",
                        r.vehicle, r.cycle, r.target, r.at_default, r.at_fit, r.diff_pct_at_fit
                    );
                }
                println!("To use it: put `q_ref = {:.6}` under `[aging]` in a preset file (MODEL.md §15: not a default).", f.q_ref_fit);
            }
        }
        Cmd::Dp(a) => {
            let preset = Preset::load(&a.vehicle)?;
            let cycle = Cycle::load(a.cycle.as_deref().unwrap_or(&preset.default_cycle))?;
            let (r, run) = hess::dp::run_dp(
                &preset,
                &cycle,
                parse_sc(&a.sc)?,
                a.soc0,
                a.era.as_deref(),
                a.out.is_some(),
            )?;
            write_trace(a.out.as_deref(), &run)?;
            if a.json {
                print_json(&r)?;
            } else {
                print!("{}", hess::report::text::dp_text(&r));
            }
        }
        Cmd::Size(a) => {
            let opts = hess::sizing::sweep::SizeOptions {
                out_dir: a.out,
                rule: a.rule.parse()?,
                era: a.era,
                fresh: a.fresh,
                progress: !a.quiet,
            };
            let r = match (a.paper, a.vehicle) {
                (true, _) => hess::sizing::sweep::run_paper(&opts)?,
                (false, Some(v)) => vec![hess::sizing::sweep::run_vehicle(
                    &v,
                    a.cycle.as_deref(),
                    &opts,
                )?],
                (false, None) => bail!("give --vehicle V or --paper"),
            };
            if a.json {
                print_json(&r)?;
            } else {
                print!("{}", hess::report::text::size_text(&r));
            }
        }
        Cmd::Reproduce { out, skip_sizing } => {
            let r = hess::report::reproduce_with(&out, !skip_sizing)
                .with_context(|| format!("reproduce into {}", out.display()))?;
            for f in &r.files {
                println!("wrote {}/{f}", r.out_dir);
            }
        }
    }
    Ok(())
}

fn main() {
    // Behave like other command-line tools when the reader goes away (`hess … | head`): die
    // quietly on SIGPIPE instead of panicking inside println!.
    #[cfg(unix)]
    // SAFETY: called before any other thread exists; restores the default disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
