//! General policies flown on every drive of their class (issue 20, docs/TRAINING.md): each
//! `policies/general/<vehicle>[-<era>].bin` through the controller crate (f32 and integer
//! paths) on its class's training, validation and **test** cycles of the held-out split
//! ([`crate::cycle::split`]), from several initial SoC_sc, and on the test cycles with what a
//! real controller sees — the expected trip distance off by ±20 % or unknown, 1 % sensor noise
//! ([`Sensing`]). Every run has the DP of the same vehicle, pack, cycle and start as its
//! reference, and the battery-only vehicle without m_sc beside it. This is where test figures
//! are made: the trainer never reads a test cycle.

use crate::config::Preset;
use crate::cycle::split::{Role, Split};
use crate::cycle::Cycle;
use crate::dp::{self, DpSetup, KernelMode};
use crate::io::policies::{PolicyRef, PolicySet};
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
    /// |SoC_sc,T − target| ≤ the policy's band (its JSON's `config.band`, else 0.02).
    pub in_band: bool,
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
}

/// What to fly.
#[derive(Debug, Clone)]
pub struct GeneralOptions {
    /// Initial SoC_sc of every drive (the target first).
    pub starts: Vec<f64>,
    /// Also the robustness variants on the test cycles (from the target).
    pub robustness: bool,
}

impl Default for GeneralOptions {
    fn default() -> Self {
        Self {
            starts: vec![0.75, 0.65, 0.85],
            robustness: true,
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

/// One policy's rows.
pub fn policy_rows(
    blob: &PolicyRef,
    split: &Split,
    opts: &GeneralOptions,
) -> Result<Vec<GeneralRow>> {
    let m = meta(blob)?;
    let policy = blob.read()?;
    let fingerprint = blob.fingerprint()?;
    let Some(class) = split.class_of(&m.vehicle) else {
        bail!(
            "{blob}: vehicle `{}` has no class in cycles/split.toml",
            m.vehicle
        );
    };
    let mut q = Box::new(QuantActor::ZERO);
    q.quantise_from(&policy.net)
        .map_err(|e| anyhow::anyhow!("{blob}: cannot quantise the actor: {e}"))?;
    let preset = Preset::load(&m.vehicle)?;
    let stem = blob.stem();
    let mut rows = Vec::new();
    let mut drives: Vec<(Cycle, Role)> = class
        .drives()
        .map(|(n, role)| Ok((Cycle::builtin(n)?, role)))
        .collect::<Result<_>>()?;
    // The pool's synthetic drives, regenerated from their seeds (from the target only).
    let n_builtin = drives.len();
    for d in &m.synth {
        let src: Vec<Cycle> = d
            .like
            .iter()
            .map(|n| Cycle::builtin(n))
            .collect::<Result<_, _>>()?;
        let refs: Vec<&Cycle> = src.iter().collect();
        let opts = crate::cycle::synth::SynthOptions {
            seed: d.seed,
            duration_s: d.duration_s,
        };
        drives.push((crate::cycle::synth::synthesize(&refs, &opts)?, d.role));
    }
    for (i, (cycle, role)) in drives.into_iter().enumerate() {
        let name = &cycle.name;
        let starts: &[f64] = if i < n_builtin {
            &opts.starts
        } else {
            &opts.starts[..1]
        };
        let inputs = ScenarioInputs::new(
            preset.clone(),
            cycle.clone(),
            Some(&m.sc),
            m.era.as_deref(),
            None,
        )?;
        let setup = DpSetup::from_scenario(inputs.scenario()?);
        let (_, trajs) = dp::solve(&setup, starts, KernelMode::Pruned, false)
            .with_context(|| format!("the DP of {} {name}", m.vehicle))?;
        let bo = dp::battery_only_reference(&preset, &cycle, m.era.as_deref())?.cost_cny;
        let scen = &setup.scenario;
        let mut env = Env::new(scen, policy.meta.norm)?;
        let (target, _) = env.soc_target();
        let scale = env.rating_w() as f32;
        for (&x, t) in starts.iter().zip(&trajs) {
            let variants: Vec<(&str, Sensing)> =
                if role == Role::Test && x == target && opts.robustness {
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
                        policy: stem.clone(),
                        policy_blob: blob.to_string(),
                        policy_fingerprint: fingerprint.clone(),
                        vehicle: m.vehicle.clone(),
                        era: m.era.clone(),
                        sc: m.sc.clone(),
                        seed: m.seed,
                        cycle: name.clone(),
                        synthetic: i >= n_builtin,
                        role,
                        soc_sc0: x,
                        sensing: label.into(),
                        path: if int { "int" } else { "f32" }.into(),
                        cost_cny: cost,
                        corrected_cost_cny: corr,
                        final_soc_sc: fin,
                        in_band: (fin - target).abs() <= m.band,
                        dp_corrected_cost_cny: dp_corr,
                        gap_to_dp_corrected_pct: 100.0 * (corr - dp_corr) / dp_corr,
                        gap_to_dp_pct: 100.0 * (cost - dp_raw) / dp_raw,
                        battery_only_cost_cny: bo,
                        costlier_than_battery_only: corr > bo,
                        limited_steps: limited,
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
        format!("{:?}", f.role).to_lowercase(),
        f.gap_to_dp_corrected_pct,
        i.gap_to_dp_corrected_pct,
        f.final_soc_sc,
        i.final_soc_sc,
        if f.in_band && i.in_band { "yes" } else { "no" },
        if f.costlier_than_battery_only || i.costlier_than_battery_only {
            "costlier"
        } else {
            "cheaper"
        }
    )
}

/// The rows as Markdown: one table per policy, the exact-sensing runs by role, then the
/// robustness runs.
pub fn markdown(rows: &[GeneralRow]) -> String {
    use std::fmt::Write as _;
    let mut md = String::from(
        "## General policies: training, validation and test cycles (held-out split)\n\n\
         Each `policies/general/<vehicle>.bin` flies unchanged on every cycle of its class \
         (`cycles/split.toml`); test cycles were never read in training or selection. Gap: \
         corrected cost against the DP of the same cycle and start (both corrected to end at the \
         start's SoC_sc). Band: final SoC_sc within ±0.02 of 0.75.\n",
    );
    let mut policies: Vec<&str> = rows.iter().map(|r| r.policy.as_str()).collect();
    policies.dedup();
    for p in policies {
        let _ = write!(
            md,
            "\n### {p}\n\n| cycle | start | sensing | role | gap f32 % | gap int % | final SoC f32 / int | band | vs battery-only |\n|---|---:|---|---|---:|---:|---|---|---|\n"
        );
        let sel: Vec<&GeneralRow> = rows.iter().filter(|r| r.policy == p).collect();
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
    md
}

/// The compact table of README and the report: per policy, its training cycles (the worst
/// from SoC_sc 0.75), then each validation and test cycle from 0.75 on both paths, with the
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
