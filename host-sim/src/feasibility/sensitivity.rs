//! Sensitivities of the feasibility analysis (MODEL.md §12, the paper's Figs. 15–17) —
//! `hess sensitivity`.
//!
//! A point is the scenario's preset with the parameter's keys overridden ([`point_preset`]: the
//! preset serialised, the keys set, loaded and validated again like any preset file), then the
//! battery-only reference and the DP re-solved in it, and the online EMS (a shipped policy through
//! SIL where one applies) run on it by [`super::evaluate`]. No result is ever rescaled.
//!
//! | `--param` | preset keys overridden | era | default grid |
//! |---|---|---|---|
//! | `temp` | `aging.temp_k` = T + 273.15 (the baseline's own value at the point within 0.5 K of it: 25 °C ↔ 298 K) | `--era` (default era) | `feasibility.sensitivity_temp_c` |
//! | `electricity` | `prices.electricity_cny_kwh` | `--era` | `feasibility.sensitivity_electricity_cny_kwh` |
//! | `degradation` | `aging.rate_multiplier` | `--era` | `feasibility.sensitivity_rate_multiplier` |
//! | `ssb-degradation` | `aging.rate_multiplier` | `feasibility.sensitivity_ssb_era` | `feasibility.sensitivity_ssb_rate_multiplier` |
//! | `sc-density` | `sc_cell.mass_kg`, `sc_cell.volume_m3` divided by the factor | `--era` | `feasibility.sensitivity_sc_density` |

use super::{evaluate_warned, EmsChoice, Row, Target};
use crate::config::Preset;
use crate::sim::scenario::resolve_era;
use anyhow::{anyhow, bail, Context, Result};
use rayon::prelude::*;
use serde::Serialize;
use std::str::FromStr;
use std::time::Instant;

/// Kelvin at 0 °C: the temperature grid is in °C, `aging.temp_k` in K.
const ZERO_CELSIUS_K: f64 = 273.15;
/// A grid temperature this close to the baseline's [K] is the baseline point.
const BASELINE_MATCH_K: f64 = 0.5;

/// `aging.temp_k` of the temperature grid's point `t_c` [°C] on `base`: T + 273.15, except the
/// point that is the baseline's temperature as the paper rounds it (25 °C for its 298 K: within
/// [`BASELINE_MATCH_K`]), which keeps the baseline's own value, so that point equals the
/// baseline tables (298.15 K gave 32.16 against the baseline's 32.09 CNY/100 km, issue 21).
pub fn temp_k(base: &Preset, t_c: f64) -> f64 {
    let k = t_c + ZERO_CELSIUS_K;
    if (k - base.aging.temp_k).abs() < BASELINE_MATCH_K {
        base.aging.temp_k
    } else {
        k
    }
}

/// One parameter of `hess sensitivity --param`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Param {
    Temp,
    Electricity,
    Degradation,
    SsbDegradation,
    ScDensity,
}

impl Param {
    pub const ALL: [Param; 5] = [
        Param::Temp,
        Param::Electricity,
        Param::Degradation,
        Param::SsbDegradation,
        Param::ScDensity,
    ];

    /// The `--param` name.
    pub fn name(self) -> &'static str {
        match self {
            Param::Temp => "temp",
            Param::Electricity => "electricity",
            Param::Degradation => "degradation",
            Param::SsbDegradation => "ssb-degradation",
            Param::ScDensity => "sc-density",
        }
    }

    /// Axis label with unit.
    pub fn axis(self) -> &'static str {
        match self {
            Param::Temp => "battery temperature [°C]",
            Param::Electricity => "electricity price [CNY/kWh]",
            Param::Degradation => "degradation-rate multiplier [1]",
            Param::SsbDegradation => "solid-state degradation-rate multiplier [1]",
            Param::ScDensity => "SC energy-density factor [1]",
        }
    }

    /// The preset keys a point overrides.
    pub fn keys(self) -> &'static [&'static str] {
        match self {
            Param::Temp => &["aging.temp_k"],
            Param::Electricity => &["prices.electricity_cny_kwh"],
            Param::Degradation | Param::SsbDegradation => &["aging.rate_multiplier"],
            Param::ScDensity => &["sc_cell.mass_kg", "sc_cell.volume_m3"],
        }
    }

    /// The default grid of the preset (`feasibility.sensitivity_*`).
    pub fn default_values(self, p: &Preset) -> Vec<f64> {
        let f = &p.feasibility;
        match self {
            Param::Temp => f.sensitivity_temp_c.clone(),
            Param::Electricity => f.sensitivity_electricity_cny_kwh.clone(),
            Param::Degradation => f.sensitivity_rate_multiplier.clone(),
            Param::SsbDegradation => f.sensitivity_ssb_rate_multiplier.clone(),
            Param::ScDensity => f.sensitivity_sc_density.clone(),
        }
    }

    /// The (key, value) pairs of the point `v` on `base`.
    pub fn overrides(self, base: &Preset, v: f64) -> Vec<(&'static str, f64)> {
        match self {
            Param::Temp => vec![("aging.temp_k", temp_k(base, v))],
            Param::Electricity => vec![("prices.electricity_cny_kwh", v)],
            Param::Degradation | Param::SsbDegradation => vec![("aging.rate_multiplier", v)],
            Param::ScDensity => vec![
                ("sc_cell.mass_kg", base.sc_cell.mass_kg / v),
                ("sc_cell.volume_m3", base.sc_cell.volume_m3 / v),
            ],
        }
    }

    /// The era a point is evaluated in: the solid-state era for `ssb-degradation`, else `era`
    /// (None: the preset's default era).
    fn era_name(self, p: &Preset, era: Option<&str>) -> Option<String> {
        match self {
            Param::SsbDegradation => Some(p.feasibility.sensitivity_ssb_era.clone()),
            _ => era.map(str::to_string),
        }
    }
}

impl std::fmt::Display for Param {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Param {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Param> {
        Param::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Param::ALL.iter().map(|p| p.name()).collect();
                anyhow!(
                    "--param {s}: unknown parameter (one of: {})",
                    names.join(", ")
                )
            })
    }
}

/// `--values v1,v2,…`: finite numbers, at least one; an error names the bad entry.
pub fn parse_values(s: &str) -> Result<Vec<f64>> {
    let out = s
        .split(',')
        .map(|x| {
            let x = x.trim();
            x.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| anyhow!("--values {s}: `{x}` is not a finite number"))
        })
        .collect::<Result<Vec<_>>>()?;
    if out.is_empty() {
        bail!("--values: give at least one value");
    }
    Ok(out)
}

/// Set the dotted `key` of a serialised preset to `v`.
fn set_key(table: &mut toml::Table, key: &str, v: f64) -> Result<()> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().unwrap_or(key);
    let mut t = table;
    for p in parts {
        t = t
            .get_mut(p)
            .and_then(toml::Value::as_table_mut)
            .ok_or_else(|| anyhow!("preset has no table `{p}` (internal error)"))?;
    }
    match t.get_mut(last) {
        Some(x @ toml::Value::Float(_)) => *x = toml::Value::Float(v),
        _ => bail!("preset has no number `{key}` (internal error)"),
    }
    Ok(())
}

/// The preset of one point: `base` with the parameter's keys overridden, loaded and validated
/// like any preset file (an out-of-range point is an error naming the key and the point).
pub fn point_preset(base: &Preset, param: Param, v: f64) -> Result<Preset> {
    let mut value = toml::Value::try_from(base).context("serialising the preset")?;
    let table = value
        .as_table_mut()
        .ok_or_else(|| anyhow!("a preset serialises to a table (internal error)"))?;
    for (key, x) in param.overrides(base, v) {
        set_key(table, key, x)?;
    }
    let text = toml::to_string(&value).context("serialising the preset")?;
    Ok(Preset::from_toml_str(
        &format!("{} with --param {param} = {v}", base.name),
        &text,
    )?)
}

/// One point of one scenario (flat, so it is also a CSV row).
#[derive(Debug, Clone, Serialize)]
pub struct Point {
    pub param: Param,
    pub value: f64,
    /// The keys overridden, `key=value` joined by `;`.
    pub overrides: String,
    pub label: String,
    pub vehicle: String,
    pub cycle: String,
    pub sc: String,
    pub era: String,
    pub ems: String,
    /// The policy the EMS ran (None for the DP) and its fingerprint, as in [`Row`].
    pub policy: Option<String>,
    pub policy_fingerprint: Option<String>,
    pub battery_only_capacity_loss_pct: f64,
    pub ems_capacity_loss_pct: f64,
    pub degradation_reduction_pct: f64,
    pub battery_only_cost_per_100km: f64,
    pub ems_cost_per_100km: f64,
    pub cost_reduction_pct: f64,
    pub dp_cost_per_100km: f64,
    pub dp_degradation_reduction_pct: f64,
    pub dp_cost_reduction_pct: f64,
    pub sc_mass_kg: f64,
    pub sc_volume_m3: f64,
    pub mass_ratio_pct: f64,
    pub volume_ratio_pct: f64,
    pub score_mean: f64,
}

impl Point {
    fn new(param: Param, value: f64, overrides: String, r: Row) -> Point {
        Point {
            param,
            value,
            overrides,
            label: r.label,
            vehicle: r.vehicle,
            cycle: r.cycle,
            sc: r.sc,
            era: r.era,
            ems: r.ems,
            policy: r.policy,
            policy_fingerprint: r.policy_fingerprint,
            battery_only_capacity_loss_pct: r.battery_only_capacity_loss_pct,
            ems_capacity_loss_pct: r.ems_capacity_loss_pct,
            degradation_reduction_pct: r.degradation_reduction_pct,
            battery_only_cost_per_100km: r.battery_only_cost_per_100km,
            ems_cost_per_100km: r.ems_cost_per_100km,
            cost_reduction_pct: r.cost_reduction_pct,
            dp_cost_per_100km: r.dp_cost_per_100km,
            dp_degradation_reduction_pct: r.dp_degradation_reduction_pct,
            dp_cost_reduction_pct: r.dp_cost_reduction_pct,
            sc_mass_kg: r.sc_mass_kg,
            sc_volume_m3: r.sc_volume_m3,
            mass_ratio_pct: r.mass_ratio_pct,
            volume_ratio_pct: r.volume_ratio_pct,
            score_mean: r.score_mean,
        }
    }
}

/// One parameter over its values, for every scenario.
#[derive(Debug, Clone, Serialize)]
pub struct Study {
    pub param: Param,
    pub axis: String,
    pub keys: Vec<String>,
    pub values: Vec<f64>,
    /// Scenario by scenario, values in order.
    pub points: Vec<Point>,
}

/// The result of `hess sensitivity`.
#[derive(Debug, Clone, Serialize)]
pub struct SensitivityReport {
    pub studies: Vec<Study>,
    /// Every point computed (scenarios × values, summed over the studies).
    pub point_count: usize,
    /// What the reader must know before trusting a point: a policy trained for another vehicle,
    /// pack or converter that `--allow-foreign-policy` let fly.
    pub warnings: Vec<String>,
    /// Wall time [s].
    pub run_time_s: f64,
}

/// What one run studies.
#[derive(Debug, Clone)]
pub struct Options {
    /// (parameter, values; None: the first target's preset grid).
    pub params: Vec<(Param, Option<Vec<f64>>)>,
    /// `--era` (None: the preset's default era); `ssb-degradation` always uses its own era.
    pub era: Option<String>,
    pub ems: EmsChoice,
    /// Whether a policy trained for another vehicle, pack or converter may fly.
    pub foreign: crate::ems::ForeignPolicy,
    /// Show an indicatif bar on stderr.
    pub progress: bool,
}

/// One point: the preset overridden, the target with it, the era resolved in it, evaluated.
fn run_point(t: &Target, param: Param, v: f64) -> Result<(Target, String)> {
    let preset = point_preset(&t.preset, param, v)?;
    let overrides = param
        .overrides(&t.preset, v)
        .iter()
        .map(|(k, x)| format!("{k}={x}"))
        .collect::<Vec<_>>()
        .join(";");
    Ok((
        Target {
            preset,
            ..t.clone()
        },
        overrides,
    ))
}

/// Every study of `opts` over every target, all points in parallel with a progress bar.
pub fn run(targets: &[Target], opts: &Options) -> Result<SensitivityReport> {
    let t0 = Instant::now();
    let first = targets
        .first()
        .ok_or_else(|| anyhow!("the sensitivity study needs a scenario"))?;
    let grids: Vec<(Param, Vec<f64>)> = opts
        .params
        .iter()
        .map(|(p, v)| {
            (
                *p,
                v.clone().unwrap_or_else(|| p.default_values(&first.preset)),
            )
        })
        .collect();
    let mut jobs = Vec::new();
    for (s, (param, values)) in grids.iter().enumerate() {
        if values.is_empty() {
            bail!("--param {param}: no values (feasibility.sensitivity_* is empty)");
        }
        for t in targets {
            for &v in values {
                jobs.push((s, t, *param, v));
            }
        }
    }
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(jobs.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} sensitivity points ({per_sec}, eta {eta}) {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let points: Vec<(usize, Point, Option<String>)> = jobs
        .par_iter()
        .map(
            |&(s, t, param, v)| -> Result<(usize, Point, Option<String>)> {
                let ctx = || format!("{}: --param {param} = {v}", t.label);
                let (pt, overrides) = run_point(t, param, v).with_context(ctx)?;
                let era_name = param.era_name(&pt.preset, opts.era.as_deref());
                let era = resolve_era(&pt.preset, era_name.as_deref()).with_context(ctx)?;
                let (row, warning) =
                    evaluate_warned(&pt, &era, &opts.ems, opts.foreign).with_context(ctx)?;
                bar.inc(1);
                Ok((s, Point::new(param, v, overrides, row), warning))
            },
        )
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let mut studies: Vec<Study> = grids
        .into_iter()
        .map(|(param, values)| Study {
            param,
            axis: param.axis().into(),
            keys: param.keys().iter().map(|k| k.to_string()).collect(),
            values,
            points: Vec::new(),
        })
        .collect();
    let mut warnings: Vec<String> = Vec::new();
    for (s, p, w) in points {
        studies[s].points.push(p);
        crate::sim::strategy::foreign::note_once(&mut warnings, w);
    }
    Ok(SensitivityReport {
        point_count: studies.iter().map(|s| s.points.len()).sum(),
        studies,
        warnings,
        run_time_s: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    /// Every leaf of a TOML value by its dotted path.
    fn leaves(v: &toml::Value, path: &str, out: &mut BTreeMap<String, toml::Value>) {
        match v {
            toml::Value::Table(t) => {
                for (k, x) in t {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    leaves(x, &p, out);
                }
            }
            toml::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    leaves(x, &format!("{path}[{i}]"), out);
                }
            }
            x => {
                out.insert(path.to_string(), x.clone());
            }
        }
    }

    fn changed(a: &Preset, b: &Preset) -> Vec<String> {
        let (mut la, mut lb) = (BTreeMap::new(), BTreeMap::new());
        leaves(&toml::Value::try_from(a).unwrap(), "", &mut la);
        leaves(&toml::Value::try_from(b).unwrap(), "", &mut lb);
        assert_eq!(la.keys().collect::<Vec<_>>(), lb.keys().collect::<Vec<_>>());
        la.iter()
            .filter(|(k, v)| lb[*k] != **v)
            .map(|(k, _)| k.clone())
            .collect()
    }

    #[test]
    fn a_point_changes_exactly_its_keys() {
        let base = Preset::load("bus").unwrap();
        for (param, v) in [
            (Param::Temp, 40.0),
            (Param::Electricity, 0.9),
            (Param::Degradation, 1.2),
            (Param::SsbDegradation, 0.5),
            (Param::ScDensity, 1.2),
        ] {
            let p = point_preset(&base, param, v).unwrap();
            let mut want: Vec<String> = param.keys().iter().map(|k| k.to_string()).collect();
            want.sort();
            assert_eq!(changed(&base, &p), want, "{param}");
        }
        let p = point_preset(&base, Param::Temp, 40.0).unwrap();
        assert!((p.aging.temp_k - 313.15).abs() < 1e-9);
        // the 25 °C point is the baseline's 298 K (the paper's rounding), not 298.15 K
        assert_eq!(base.aging.temp_k, 298.0);
        let p = point_preset(&base, Param::Temp, 25.0).unwrap();
        assert!(changed(&base, &p).is_empty(), "{:?}", changed(&base, &p));
        let p = point_preset(&base, Param::Temp, 26.0).unwrap();
        assert!((p.aging.temp_k - 299.15).abs() < 1e-9);
        let p = point_preset(&base, Param::ScDensity, 1.25).unwrap();
        assert!((p.sc_cell.mass_kg - base.sc_cell.mass_kg * 0.8).abs() < 1e-12);
        // the default point of a multiplier changes nothing
        let p = point_preset(&base, Param::Degradation, 1.0).unwrap();
        assert!(changed(&base, &p).is_empty());
    }

    #[test]
    fn an_out_of_range_point_names_its_key() {
        let base = Preset::load("sedan").unwrap();
        let e = format!(
            "{:#}",
            point_preset(&base, Param::Electricity, 60.0).unwrap_err()
        );
        assert!(
            e.contains("prices.electricity_cny_kwh") && e.contains("60"),
            "{e}"
        );
        let e = format!(
            "{:#}",
            point_preset(&base, Param::Temp, -300.0).unwrap_err()
        );
        assert!(e.contains("aging.temp_k"), "{e}");
    }

    #[test]
    fn bad_param_and_values_are_named() {
        let e = "humidity".parse::<Param>().unwrap_err().to_string();
        assert!(
            e.contains("humidity") && e.contains("ssb-degradation"),
            "{e}"
        );
        for p in Param::ALL {
            assert_eq!(p.name().parse::<Param>().unwrap(), p);
        }
        let e = parse_values("0.4,x,1").unwrap_err().to_string();
        assert!(e.contains("`x`"), "{e}");
        assert!(parse_values("0.4,inf").is_err());
        assert!(parse_values("").is_err());
        assert_eq!(parse_values("1, 2.5").unwrap(), vec![1.0, 2.5]);
    }

    #[test]
    fn every_default_grid_loads() {
        for n in crate::config::builtin_names() {
            let p = Preset::load(n).unwrap();
            for param in Param::ALL {
                let vs = param.default_values(&p);
                assert!(!vs.is_empty(), "{n} {param}");
                for v in vs {
                    point_preset(&p, param, v).unwrap();
                }
            }
        }
    }

    /// Arrhenius (MODEL.md §7): a warmer battery loses capacity faster, so the battery-only loss
    /// rises with the temperature at every step of the grid — each point a fresh run.
    #[test]
    fn battery_only_loss_rises_with_temperature() {
        let t = Target::single("bus", None, None, &super::super::Sizes::Paper).unwrap();
        let losses: Vec<f64> = [5.0, 25.0, 45.0]
            .iter()
            .map(|&v| {
                let (pt, _) = run_point(&t, Param::Temp, v).unwrap();
                let era = pt.preset.default_era().clone();
                super::super::battery_only(&pt, &era)
                    .unwrap()
                    .capacity_loss_pct
            })
            .collect();
        assert!(losses.windows(2).all(|w| w[1] > w[0] * 1.01), "{losses:?}");
    }
}
