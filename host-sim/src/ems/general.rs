//! General policies flown on every drive of their class (issue 20, docs/TRAINING.md): each
//! `policies/general/<vehicle>[-<era>].bin` through the controller crate (f32 and integer
//! paths) on its class's training, validation and **test** cycles of the held-out split
//! ([`crate::cycle::split`]), from several initial SoC_sc, and on the test cycles with what a
//! real controller sees — the expected trip distance off by ±20 % or unknown, 1 % sensor noise
//! ([`Sensing`]). Every run has the DP of the same vehicle, pack, cycle and start as its
//! reference, and the battery-only vehicle without m_sc beside it. This is where test figures
//! are made: the trainer never reads a test cycle.
//!
//! The paper's specialists fly through the same code ([`specialist_rows`]): their own cycle from
//! several starts, every other cycle of their class frozen, so their figures sit beside the
//! general policies' in one format.

use crate::config::Preset;
use crate::cycle::split::{Role, Split};
use crate::cycle::Cycle;
use crate::dp::{self, DpSetup, KernelMode};
use crate::ems::ForeignPolicy;
use crate::io::policies::{PolicyKey, PolicyRef, PolicySet};
use crate::sim::env::{Env, Sensing};
use crate::sim::scenario::ScenarioInputs;
use anyhow::{bail, Context, Result};
use controller::QuantActor;
use serde::Serialize;
use std::path::Path;

/// The folder of the general policies under a policies directory.
pub const GENERAL_DIR: &str = crate::io::policies::GENERAL;

/// The sensing variants of the robustness runs (label, sensing).
pub fn sensing_variants() -> [(&'static str, Sensing); 5] {
    let s = Sensing::default();
    [
        ("exact", s),
        (
            "trip +20 %",
            Sensing {
                trip_factor: Some(1.2),
                ..s
            },
        ),
        (
            "trip −20 %",
            Sensing {
                trip_factor: Some(0.8),
                ..s
            },
        ),
        (
            "trip unknown",
            Sensing {
                trip_factor: None,
                ..s
            },
        ),
        (
            "noise 1 %",
            Sensing {
                noise_frac: 0.01,
                seed: 42,
                ..s
            },
        ),
    ]
}

/// One general policy on one drive, from one start, with one sensing variant, on one path.
#[derive(Debug, Clone, Serialize)]
pub struct GeneralRow {
    /// `<vehicle>` or `<vehicle>-<era>`.
    pub policy: String,
    /// `builtin:general/<stem>` or the file's path.
    pub policy_blob: String,
    /// The blob's CRC-32 (as `hess weights inspect` prints it).
    pub policy_fingerprint: String,
    pub vehicle: String,
    pub era: Option<String>,
    pub sc: String,
    pub seed: Option<u64>,
    pub cycle: String,
    pub role: Role,
    /// A synthetic drive of the policy's pool (regenerated from its JSON's seed).
    pub synthetic: bool,
    pub soc_sc0: f64,
    pub sensing: String,
    /// `f32` or `int`.
    pub path: String,
    pub cost_cny: f64,
    pub corrected_cost_cny: f64,
    pub final_soc_sc: f64,
    /// |SoC_sc,T − target| ≤ [`band`](Self::band).
    pub in_band: bool,
    /// The policy's terminal band: a general policy's JSON `config.band` (else 0.02), a
    /// specialist's preset tolerance.
    pub band: f64,
    pub dp_corrected_cost_cny: f64,
    /// (corrected − DP corrected) / DP corrected \[%\].
    pub gap_to_dp_corrected_pct: f64,
    /// Raw cost against the DP's raw cost \[%\].
    pub gap_to_dp_pct: f64,
    /// The battery-only vehicle without m_sc on the same cycle \[CNY\].
    pub battery_only_cost_cny: f64,
    /// The corrected cost exceeds the battery-only cost.
    pub costlier_than_battery_only: bool,
    pub limited_steps: usize,
    /// The blob was trained for another vehicle, pack or converter than the one flown here (its
    /// summary or file name says otherwise) and `--allow-foreign-policy` let it fly: what differs.
    pub warning: Option<String>,
}

/// What to fly.
#[derive(Debug, Clone)]
pub struct GeneralOptions {
    /// Initial SoC_sc of every drive (the target first).
    pub starts: Vec<f64>,
    /// Also the robustness variants on the test cycles (from the target).
    pub robustness: bool,
    /// Whether a blob trained for another vehicle, pack or converter than the one its summary
    /// (general) or file name (specialist) says may fly ([`crate::sim::strategy::foreign`]).
    pub foreign: ForeignPolicy,
}

impl Default for GeneralOptions {
    fn default() -> Self {
        Self {
            starts: vec![0.75, 0.65, 0.85],
            robustness: true,
            foreign: ForeignPolicy::Refuse,
        }
    }
}

impl GeneralOptions {
    /// The specialists' runs: [`SPECIALIST_STARTS`], no robustness variants.
    pub fn specialists() -> Self {
        Self {
            starts: SPECIALIST_STARTS.to_vec(),
            robustness: false,
            foreign: ForeignPolicy::Refuse,
        }
    }
}

/// The general policies of `set` (`general/*.bin`, each with its `.json`), sorted.
pub fn blobs(set: &PolicySet) -> Result<Vec<PolicyRef>> {
    set.list(GENERAL_DIR)
}

/// What a general policy's JSON says of it (the trainer's summary; only what is needed here).
struct Meta {
    vehicle: String,
    sc: String,
    era: Option<String>,
    seed: Option<u64>,
    band: f64,
    /// The synthetic drives of its pool.
    synth: Vec<SynthDrive>,
}

/// A synthetic drive of a general policy's pool, as its JSON lists it.
struct SynthDrive {
    role: Role,
    /// The cycles it was fitted to.
    like: Vec<String>,
    /// The sources' tempo factor (`synth_tempo`; absent in the JSON: 1).
    tempo: f64,
    seed: u64,
    duration_s: u32,
}

fn meta(blob: &PolicyRef) -> Result<Meta> {
    let text = blob.summary_json()?;
    // errors name the summary (`….json` beside the blob)
    let path = std::path::PathBuf::from(blob.to_string()).with_extension("json");
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let c = &v["config"];
    let field = |k: &str| {
        c[k].as_str()
            .map(str::to_owned)
            .with_context(|| format!("{}: config.{k} missing", path.display()))
    };
    Ok(Meta {
        vehicle: field("vehicle")?,
        sc: field("sc")?,
        era: c["era"].as_str().map(str::to_owned),
        seed: c["seed"].as_u64(),
        band: c["band"].as_f64().unwrap_or(0.02),
        synth: synth_drives(&v, &path)?,
    })
}

/// The synthetic drives a general policy's JSON lists (`drives[]` with a `synth_seed`).
fn synth_drives(v: &serde_json::Value, path: &Path) -> Result<Vec<SynthDrive>> {
    let duration = v["config"]["synth_duration_s"].as_u64().unwrap_or(0);
    let mut out = Vec::new();
    for d in v["drives"].as_array().map_or(&[][..], Vec::as_slice) {
        let Some(seed) = d["synth_seed"].as_u64() else {
            continue;
        };
        let role: Role = serde_json::from_value(d["role"].clone())
            .with_context(|| format!("{}: drives[].role", path.display()))?;
        let like: Vec<String> = serde_json::from_value(d["synth_like"].clone())
            .with_context(|| format!("{}: drives[].synth_like", path.display()))?;
        let duration = u32::try_from(duration)
            .with_context(|| format!("{}: config.synth_duration_s", path.display()))?;
        out.push(SynthDrive {
            role,
            like,
            tempo: d["synth_tempo"].as_f64().unwrap_or(1.0),
            seed,
            duration_s: duration,
        });
    }
    Ok(out)
}

/// Every general policy of `set` on every drive of its class.
pub fn rows(set: &PolicySet, opts: &GeneralOptions) -> Result<Vec<GeneralRow>> {
    let split = Split::builtin()?;
    let mut out = Vec::new();
    for blob in blobs(set)? {
        out.extend(policy_rows(&blob, &split, opts)?);
    }
    Ok(out)
}

/// A policy and the drives it flies on: what [`subject_rows`] needs of a general policy (from
/// its JSON) or of a paper specialist (from its scenario).
struct Subject {
    /// Row label: `<vehicle>[-<era>]` or `<method>/<vehicle>-<cycle>-<NsXpY>`.
    label: String,
    blob: PolicyRef,
    vehicle: String,
    sc: String,
    era: Option<String>,
    seed: Option<u64>,
    band: f64,
    drives: Vec<Drive>,
}

/// One drive of a [`Subject`].
struct Drive {
    cycle: Cycle,
    role: Role,
    synthetic: bool,
    /// Flown from every start of [`GeneralOptions::starts`], else from the first only.
    all_starts: bool,
}

/// One general policy's rows.
pub fn policy_rows(
    blob: &PolicyRef,
    split: &Split,
    opts: &GeneralOptions,
) -> Result<Vec<GeneralRow>> {
    let m = meta(blob)?;
    let Some(class) = split.class_of(&m.vehicle) else {
        bail!(
            "{blob}: vehicle `{}` has no class in cycles/split.toml",
            m.vehicle
        );
    };
    let mut drives: Vec<Drive> = class
        .drives()
        .map(|(n, role)| {
            Ok(Drive {
                cycle: Cycle::builtin(n)?,
                role,
                synthetic: false,
                all_starts: true,
            })
        })
        .collect::<Result<_>>()?;
    // The pool's synthetic drives, regenerated from their seeds (from the target only).
    for d in &m.synth {
        let opts = crate::cycle::synth::SynthOptions {
            seed: d.seed,
            duration_s: d.duration_s,
        };
        drives.push(Drive {
            cycle: crate::cycle::synth::synthesize_builtin(&d.like, d.tempo, &opts)?,
            role: d.role,
            synthetic: true,
            all_starts: false,
        });
    }
    subject_rows(
        &Subject {
            label: blob.stem(),
            blob: blob.clone(),
            vehicle: m.vehicle,
            sc: m.sc,
            era: m.era,
            seed: m.seed,
            band: m.band,
            drives,
        },
        opts,
    )
}

/// The initial SoC_sc the specialists fly from on their own cycle: the paper's start first,
/// then the other starts of issue 20's measurement.
pub const SPECIALIST_STARTS: [f64; 5] = [0.75, 0.65, 0.70, 0.80, 0.85];

/// Every shipped specialist (`<dir>/<method>/<vehicle>-<cycle>-<NsXpY>.bin` of a paper
/// scenario) on its own cycle from every start of `opts` (role `train`: the cycle it was
/// trained **and selected** on, the paper's protocol) and, frozen, on every other cycle of its
/// vehicle's class from the first start (role `test`: never read in its training or selection,
/// whatever that cycle's role for the general policies). Band: the preset's terminal tolerance
/// (MODEL.md §11's ±0.001), the specialists' success criterion.
pub fn specialist_rows(set: &PolicySet, opts: &GeneralOptions) -> Result<Vec<GeneralRow>> {
    let split = Split::builtin()?;
    let mut out = Vec::new();
    for s in &crate::paper::SCENARIOS {
        let Some(class) = split.class_of(s.vehicle) else {
            bail!("vehicle `{}` has no class in cycles/split.toml", s.vehicle);
        };
        for &(_, folder) in &super::POLICY_METHODS {
            let key = PolicyKey {
                method: folder,
                vehicle: s.vehicle,
                scenario: Some((s.cycle, s.paper_sc)),
                era: None,
            };
            let Some(blob) = set.find(&key)? else {
                continue;
            };
            let preset = Preset::load(s.vehicle)?;
            let seed = specialist_seed(&blob)?;
            let mut drives = vec![Drive {
                cycle: Cycle::builtin(s.cycle)?,
                role: Role::Train,
                synthetic: false,
                all_starts: true,
            }];
            for (n, _) in class.drives().filter(|(n, _)| *n != s.cycle) {
                drives.push(Drive {
                    cycle: Cycle::builtin(n)?,
                    role: Role::Test,
                    synthetic: false,
                    all_starts: false,
                });
            }
            out.extend(subject_rows(
                &Subject {
                    label: format!("{folder}/{}-{}-{}", s.vehicle, s.cycle, s.paper_sc),
                    blob,
                    vehicle: s.vehicle.into(),
                    sc: s.paper_sc.into(),
                    era: None,
                    seed,
                    band: preset.dp.soc_final_tol,
                    drives,
                },
                opts,
            )?);
        }
    }
    Ok(out)
}

/// The training seed a specialist's JSON summary records (`config.seed`), if it has one.
fn specialist_seed(blob: &PolicyRef) -> Result<Option<u64>> {
    Ok(blob.summary()?.and_then(|v| v["config"]["seed"].as_u64()))
}

/// A subject's rows: every drive from its starts, each with the DP of the same drive and start
/// and the battery-only vehicle; the robustness variants on test drives from the first start.
fn subject_rows(sub: &Subject, opts: &GeneralOptions) -> Result<Vec<GeneralRow>> {
    let policy = sub.blob.read()?;
    let fingerprint = sub.blob.fingerprint()?;
    let mut q = Box::new(QuantActor::ZERO);
    q.quantise_from(&policy.net)
        .map_err(|e| anyhow::anyhow!("{}: cannot quantise the actor: {e}", sub.blob))?;
    let preset = Preset::load(&sub.vehicle)?;
    // before the DP solves: the header against the vehicle and pack it is flown on
    let sc = sub
        .sc
        .parse()
        .with_context(|| format!("{}: SC pack", sub.blob))?;
    let flight = crate::sim::strategy::foreign::Flight::on(&preset, Some(sc));
    let warning = crate::sim::strategy::foreign::check(&sub.blob, &flight, opts.foreign)?;
    let mut rows = Vec::new();
    for d in &sub.drives {
        let (cycle, role) = (&d.cycle, d.role);
        let name = &cycle.name;
        let starts: &[f64] = if d.all_starts {
            &opts.starts
        } else {
            &opts.starts[..1]
        };
        let inputs = ScenarioInputs::new(
            preset.clone(),
            cycle.clone(),
            Some(&sub.sc),
            sub.era.as_deref(),
            None,
        )?;
        let setup = DpSetup::from_scenario(inputs.scenario()?);
        let (_, trajs) = dp::solve(&setup, starts, KernelMode::Pruned, false)
            .with_context(|| format!("the DP of {} {name}", sub.vehicle))?;
        let bo = dp::battery_only_reference(&preset, cycle, sub.era.as_deref())?.cost_cny;
        let scen = &setup.scenario;
        let mut env = Env::new(scen, policy.meta.norm)?;
        let (target, _) = env.soc_target();
        let scale = env.rating_w() as f32;
        for (&x, t) in starts.iter().zip(&trajs) {
            let variants: Vec<(&str, Sensing)> =
                if role == Role::Test && x == opts.starts[0] && opts.robustness {
                    sensing_variants().to_vec()
                } else {
                    vec![sensing_variants()[0]]
                };
            let dp_raw = t.run.summary.cost_cny;
            let dp_corr = if t.feasible {
                t.run.summary.corrected_cost_cny()
            } else {
                f64::NAN
            };
            for (label, sensing) in variants {
                for int in [false, true] {
                    env.set_sensing(sensing)?;
                    let limited = if int {
                        env.fly(x, |_, _, s| q.forward(s, scale))
                    } else {
                        env.fly(x, |_, _, s| policy.net.forward(s, scale))
                    };
                    let cost = env.episode_cost_cny();
                    let fin = env.soc_sc();
                    let corr = env.corrected_cost_cny();
                    rows.push(GeneralRow {
                        policy: sub.label.clone(),
                        policy_blob: sub.blob.to_string(),
                        policy_fingerprint: fingerprint.clone(),
                        vehicle: sub.vehicle.clone(),
                        era: sub.era.clone(),
                        sc: sub.sc.clone(),
                        seed: sub.seed,
                        cycle: name.clone(),
                        synthetic: d.synthetic,
                        role,
                        soc_sc0: x,
                        sensing: label.into(),
                        path: if int { "int" } else { "f32" }.into(),
                        cost_cny: cost,
                        corrected_cost_cny: corr,
                        final_soc_sc: fin,
                        in_band: (fin - target).abs() <= sub.band,
                        band: sub.band,
                        dp_corrected_cost_cny: dp_corr,
                        gap_to_dp_corrected_pct: 100.0 * (corr - dp_corr) / dp_corr,
                        gap_to_dp_pct: 100.0 * (cost - dp_raw) / dp_raw,
                        battery_only_cost_cny: bo,
                        costlier_than_battery_only: corr > bo,
                        limited_steps: limited,
                        warning: warning.clone(),
                    });
                }
            }
        }
    }
    Ok(rows)
}

/// The shared cells of a row pair (f32, int): role, gaps, final SoC, band, battery-only.
fn pair_cells(f: &GeneralRow, i: &GeneralRow) -> String {
    format!(
        "{} | {:+.2} | {:+.2} | {:.4} / {:.4} | {} | {}",
        role_name(f.role),
        f.gap_to_dp_corrected_pct,
        i.gap_to_dp_corrected_pct,
        f.final_soc_sc,
        i.final_soc_sc,
        if f.in_band && i.in_band { "yes" } else { "no" },
        cheaper(&[f, i])
    )
}

/// The general policies' rows as Markdown: one table per policy, the exact-sensing runs by
/// role, then the robustness runs.
pub fn markdown(rows: &[GeneralRow]) -> String {
    let mut md = String::from(
        "## General policies: training, validation and test cycles (held-out split)\n\n\
         Each `policies/general/<vehicle>.bin` flies unchanged on every cycle of its class \
         (`cycles/split.toml`); test cycles were never read in training or selection. Gap: \
         corrected cost against the DP of the same cycle and start (both corrected to end at the \
         start's SoC_sc). Band: final SoC_sc within ±0.02 of 0.75.\n",
    );
    policy_tables(&mut md, rows);
    md
}

/// The specialists' rows ([`specialist_rows`]) as Markdown, one table per policy.
pub fn specialist_markdown(rows: &[GeneralRow]) -> String {
    let mut md = String::from(
        "## Specialists: their own cycle from other starts, and every other cycle of their class\n\n\
         Each paper specialist (`policies/<method>/<vehicle>-<cycle>-<NsXpY>.bin`) was trained \
         and selected on its own cycle from SoC_sc 0.75 (role `train`, the paper's protocol); \
         every other cycle of its class was never read in its training or selection (role \
         `test`). Gap: corrected cost against the DP of the same cycle and start. Band: final \
         SoC_sc within ±0.001 of 0.75.\n",
    );
    policy_tables(&mut md, rows);
    md
}

/// One table per policy of `rows`, appended to `md`.
fn policy_tables(md: &mut String, rows: &[GeneralRow]) {
    use std::fmt::Write as _;
    let mut policies: Vec<&str> = rows.iter().map(|r| r.policy.as_str()).collect();
    policies.dedup();
    for p in policies {
        let _ = write!(
            md,
            "\n### {p}\n\n| cycle | start | sensing | role | gap f32 % | gap int % | final SoC f32 / int | band | vs battery-only |\n|---|---:|---|---|---:|---:|---|---|---|\n"
        );
        let sel: Vec<&GeneralRow> = rows.iter().filter(|r| r.policy == p).collect();
        if let Some(w) = sel.first().and_then(|r| r.warning.as_deref()) {
            let _ = write!(
                md,
                "**Warning:** {}\n\n",
                crate::io::weights::terminal_safe(w)
            );
        }
        for pair in sel.chunks(2) {
            let [f, i] = pair else { continue };
            let _ = writeln!(
                md,
                "| {} | {:.2} | {} | {} |",
                f.cycle,
                f.soc_sc0,
                f.sensing,
                pair_cells(f, i)
            );
        }
    }
}

/// The compact table of docs/RESULTS.md and the report: per policy, its training cycles (the
/// worst from SoC_sc 0.75), then each validation and test cycle from 0.75 on both paths, with the
/// worst of the robustness variants on the test cycles. Synthetic drives are left to the full
/// table ([`markdown`]).
pub fn summary_markdown(rows: &[GeneralRow]) -> String {
    use std::fmt::Write as _;
    let mut md = String::from(
        "| policy | cycle | role | gap f32 % | gap int % | final SoC_sc f32 / int | in ±0.02 | vs battery-only | worst robustness run: gap % |\n\
         |---|---|---|---:|---:|---|---|---|---|\n",
    );
    let mut policies: Vec<&str> = rows.iter().map(|r| r.policy.as_str()).collect();
    policies.dedup();
    let pair = |p: &str, c: &str, sensing: &str| -> Option<(&GeneralRow, &GeneralRow)> {
        let f = rows.iter().find(|r| {
            r.policy == p
                && r.cycle == c
                && r.soc_sc0 == 0.75
                && r.sensing == sensing
                && r.path == "f32"
        })?;
        let i = rows.iter().find(|r| {
            r.policy == p
                && r.cycle == c
                && r.soc_sc0 == 0.75
                && r.sensing == sensing
                && r.path == "int"
        })?;
        Some((f, i))
    };
    for p in policies {
        let mut cycles: Vec<(&str, Role)> = Vec::new();
        for r in rows.iter().filter(|r| r.policy == p && !r.synthetic) {
            if !cycles.iter().any(|(c, _)| *c == r.cycle) {
                cycles.push((&r.cycle, r.role));
            }
        }
        for (c, _) in cycles {
            let Some((f, i)) = pair(p, c, "exact") else {
                continue;
            };
            let worst = rows
                .iter()
                .filter(|r| r.policy == p && r.cycle == c && r.sensing != "exact")
                .max_by(|a, b| {
                    a.gap_to_dp_corrected_pct
                        .total_cmp(&b.gap_to_dp_corrected_pct)
                })
                .map_or("–".to_string(), |r| {
                    format!(
                        "{:+.2} ({}, {})",
                        r.gap_to_dp_corrected_pct, r.sensing, r.path
                    )
                });
            let _ = writeln!(md, "| {p} | {c} | {} | {worst} |", pair_cells(f, i));
        }
    }
    md
}

/// The specialists' compact table (docs/RESULTS.md and the report): per DRL-BC specialist, its
/// own cycle from the paper's start, the worst of its other starts, and every other cycle of its
/// class from the paper's start, on both paths. BC and TD3 rows are in the full table ([`markdown`]).
pub fn specialist_summary_markdown(rows: &[GeneralRow]) -> String {
    use std::fmt::Write as _;
    let mut md = String::from(
        "| DRL-BC specialist | cycle | role | from SoC_sc | gap f32 % | gap int % | final SoC_sc f32 / int | in band f32 / int | vs battery-only |\n\
         |---|---|---|---|---:|---:|---|---|---|\n",
    );
    let drl: Vec<&GeneralRow> = rows
        .iter()
        .filter(|r| r.policy.starts_with("drl-bc/") && r.sensing == "exact")
        .collect();
    let mut policies: Vec<&str> = drl.iter().map(|r| r.policy.as_str()).collect();
    policies.dedup();
    let band = |b: bool| if b { "yes" } else { "no" };
    for p in policies {
        let sel: Vec<&GeneralRow> = drl.iter().copied().filter(|r| r.policy == p).collect();
        let Some(first) = sel.first() else { continue };
        let start0 = first.soc_sc0;
        let name = p.trim_start_matches("drl-bc/");
        let mut cycles: Vec<&str> = sel.iter().map(|r| r.cycle.as_str()).collect();
        cycles.dedup();
        for c in cycles {
            let on = |path: &str, first_start: bool| -> Vec<&GeneralRow> {
                sel.iter()
                    .copied()
                    .filter(|r| {
                        r.cycle == c && r.path == path && ((r.soc_sc0 == start0) == first_start)
                    })
                    .collect()
            };
            let (f0, i0) = (on("f32", true), on("int", true));
            if let (Some(f), Some(i)) = (f0.first(), i0.first()) {
                let _ = writeln!(
                    md,
                    "| {name} | {c} | {} | {:.2} | {:+.2} | {:+.2} | {:.4} / {:.4} | {} / {} | {} |",
                    role_name(f.role),
                    f.soc_sc0,
                    f.gap_to_dp_corrected_pct,
                    i.gap_to_dp_corrected_pct,
                    f.final_soc_sc,
                    i.final_soc_sc,
                    band(f.in_band),
                    band(i.in_band),
                    cheaper(&[f, i]),
                );
            }
            let (fs, is) = (on("f32", false), on("int", false));
            if fs.is_empty() || is.is_empty() {
                continue;
            }
            let worst = |v: &[&GeneralRow]| {
                v.iter()
                    .map(|r| r.gap_to_dp_corrected_pct)
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            let range = |v: &[&GeneralRow]| {
                let (lo, hi) = v
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), r| {
                        (l.min(r.final_soc_sc), h.max(r.final_soc_sc))
                    });
                format!("{lo:.4}–{hi:.4}")
            };
            let starts: Vec<String> = fs.iter().map(|r| format!("{:.2}", r.soc_sc0)).collect();
            let n_in = |v: &[&GeneralRow]| v.iter().filter(|r| r.in_band).count();
            let all: Vec<&GeneralRow> = fs.iter().chain(&is).copied().collect();
            let _ = writeln!(
                md,
                "| {name} | {c} | {}, other starts | {} (worst) | {:+.2} | {:+.2} | {} / {} | {} of {n} / {} of {n} | {} |",
                role_name(fs[0].role),
                starts.join(", "),
                worst(&fs),
                worst(&is),
                range(&fs),
                range(&is),
                n_in(&fs),
                n_in(&is),
                cheaper(&all),
                n = fs.len(),
            );
        }
    }
    md
}

fn role_name(r: Role) -> String {
    format!("{r:?}").to_lowercase()
}

/// "costlier" if any of the runs costs more than the battery-only vehicle, else "cheaper".
fn cheaper(runs: &[&GeneralRow]) -> &'static str {
    if runs.iter().any(|r| r.costlier_than_battery_only) {
        "costlier"
    } else {
        "cheaper"
    }
}
