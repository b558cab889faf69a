//! The rule-based strategy (MODEL.md §11): rules extracted automatically from DP results, no
//! hand-tuned numbers.
//!
//! Method, in the words a power-electronics engineer would use. Run the DP of a scenario from
//! every initial SoC_sc of the sizing sweep (`dp.soc0`: 0.50, 0.75, 0.95) and collect, for every
//! step of every feasible trajectory, the demand P_d, the SC state of charge SoC_sc at the start of
//! the step and the DP's optimal command u. Split the (P_d, SoC_sc) plane into cells:
//!
//! - `rules.p_d_bands` bands of P_d whose edges are equal quantiles of the collected P_d, plus an
//!   edge at 0 so traction and regeneration never share a band (a band left without samples is
//!   merged into its neighbour);
//! - `rules.soc_bands` equal bands of SoC_sc over the SC window.
//!
//! In each cell fit `u = a + b·P_d` by least squares over the cell's samples (`b = 0`, `a` = the
//! mean, when the cell's P_d does not vary), and remember the P_d range the cell was fitted on: the
//! rule clamps P_d into it, so it never extrapolates the line. A cell without samples takes the
//! line of the nearest SoC band of the same P_d band (ties to the lower band). Online the rule
//! looks up the cell of the observed (P_d, SoC_sc) and sends `a + b·P_d`; the simulator projects it
//! into the SC's feasible range like any command. The table is a rules file ([`super::rules_file`]).

use crate::config::RulesConfig;
use crate::dp::{self, DpSetup, KernelMode};
use crate::ems::rules_file::{RuleTable, RulesFile, RulesSource, FORMAT};
use crate::plant::Plant;
use crate::sim::scenario::ScenarioInputs;
use crate::sim::strategy::{Observation, Strategy};
use anyhow::{bail, Result};

/// How the table is fitted (written into every rules file).
pub const METHOD: &str = "least squares u = a + b*P_d per cell of (P_d band, SoC_sc band) over the DP-optimal \
    (P_d, SoC_sc, u) of the trajectories from soc_sc0; P_d band edges at equal quantiles plus 0 (empty bands merged), equal SoC_sc \
    bands; P_d clamped to the cell's fitted range; empty cells copy the nearest SoC band";

/// One DP decision: demand, SC state at the start of the step, optimal command.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub p_d_w: f64,
    pub soc_sc: f64,
    pub u_w: f64,
}

/// The rule table behind the [`Strategy`] trait.
#[derive(Debug, Clone)]
pub struct Rules {
    pub table: RuleTable,
    /// How the strategy is named in reports (e.g. `rules=truck_chtc_ht.toml`).
    pub label: String,
}

impl Rules {
    /// Read and validate a rules file.
    pub fn from_file(path: &std::path::Path) -> Result<Rules> {
        let f = RulesFile::load(path)?;
        Ok(Rules {
            table: f.table,
            label: format!("rules={}", path.display()),
        })
    }
}

impl Strategy for Rules {
    fn name(&self) -> String {
        self.label.clone()
    }
    fn command(&mut self, obs: &Observation, plant: &Plant) -> f64 {
        if plant.sc.is_none() {
            return 0.0;
        }
        self.table.command_w(obs.p_d_w, obs.soc_sc)
    }
}

/// P_d band edges [kW]: data minimum, the interior quantiles i/n (nearest rank) and 0 where they
/// fall strictly inside the data's range, data maximum.
fn p_d_edges_kw(p_kw: &[f64], bands: usize) -> Result<Vec<f64>> {
    let mut s: Vec<f64> = p_kw.to_vec();
    s.sort_by(f64::total_cmp);
    let (lo, hi) = (s[0], s[s.len() - 1]);
    // the samples are finite (checked by `fit`), so `hi <= lo` means a constant demand
    if hi <= lo {
        bail!("cannot extract rules: the demand P_d is constant ({lo} kW) over the cycle");
    }
    let mut e = vec![lo];
    let n = s.len() - 1;
    let mut interior: Vec<f64> = (1..bands).map(|i| s[(i * n + bands / 2) / bands]).collect();
    interior.push(0.0);
    interior.sort_by(f64::total_cmp);
    for x in interior {
        if x > lo && x < hi && x > e[e.len() - 1] {
            e.push(x);
        }
    }
    e.push(hi);
    Ok(e)
}

/// Merge bands of `edges` that hold no sample of `p_kw` into a neighbour (the band above, or for
/// the last band the one below), so that every band is fitted from data.
fn merge_empty_bands(edges: &mut Vec<f64>, p_kw: &[f64]) {
    loop {
        let mut counts = vec![0usize; edges.len() - 1];
        for &p in p_kw {
            counts[band_of(edges, p)] += 1;
        }
        let Some(i) = counts.iter().position(|&c| c == 0) else {
            return;
        };
        if i + 1 < counts.len() {
            edges.remove(i + 1);
        } else {
            edges.remove(i);
        }
    }
}

/// The band of `x` among `edges` (outer bands open-ended), as [`RuleTable::command_w`] finds it.
fn band_of(edges: &[f64], x: f64) -> usize {
    edges[1..edges.len() - 1].partition_point(|&e| e <= x)
}

/// Fit the rule table to `samples` (see the module doc). `soc_window` = the SC window.
pub fn fit(samples: &[Sample], cfg: &RulesConfig, soc_window: (f64, f64)) -> Result<RuleTable> {
    if samples.is_empty() {
        bail!("cannot extract rules: no DP samples");
    }
    if let Some(s) = samples
        .iter()
        .find(|s| !(s.p_d_w.is_finite() && s.soc_sc.is_finite() && s.u_w.is_finite()))
    {
        bail!("cannot extract rules: non-finite DP sample {s:?}");
    }
    let p_kw: Vec<f64> = samples.iter().map(|s| s.p_d_w / 1000.0).collect();
    let mut p_edges = p_d_edges_kw(&p_kw, cfg.p_d_bands)?;
    merge_empty_bands(&mut p_edges, &p_kw);
    let (s0, s1) = soc_window;
    let ns = cfg.soc_bands;
    let soc_edges: Vec<f64> = (0..=ns)
        .map(|j| {
            if j == ns {
                s1
            } else {
                s0 + (s1 - s0) * j as f64 / ns as f64
            }
        })
        .collect();
    let np = p_edges.len() - 1;
    // (P_d kW, u kW) of every cell
    let mut cells: Vec<Vec<(f64, f64)>> = vec![Vec::new(); np * ns];
    for (s, &p) in samples.iter().zip(&p_kw) {
        let (i, j) = (band_of(&p_edges, p), band_of(&soc_edges, s.soc_sc));
        cells[i * ns + j].push((p, s.u_w / 1000.0));
    }
    let mut t = RuleTable {
        p_d_edges_kw: p_edges,
        soc_edges,
        offset_kw: vec![vec![0.0; ns]; np],
        slope: vec![vec![0.0; ns]; np],
        p_d_min_kw: vec![vec![0.0; ns]; np],
        p_d_max_kw: vec![vec![0.0; ns]; np],
        samples: vec![vec![0; ns]; np],
    };
    for i in 0..np {
        for j in 0..ns {
            let c = &cells[i * ns + j];
            if c.is_empty() {
                continue;
            }
            let n = c.len() as f64;
            let pm = c.iter().map(|q| q.0).sum::<f64>() / n;
            let um = c.iter().map(|q| q.1).sum::<f64>() / n;
            let spp: f64 = c.iter().map(|q| (q.0 - pm) * (q.0 - pm)).sum();
            let spu: f64 = c.iter().map(|q| (q.0 - pm) * (q.1 - um)).sum();
            // a P_d spread below rounding of the mean is no spread: fit the mean only
            let b = if spp > 1e-18 * n * (1.0 + pm * pm) {
                spu / spp
            } else {
                0.0
            };
            t.slope[i][j] = b;
            t.offset_kw[i][j] = um - b * pm;
            t.p_d_min_kw[i][j] = c.iter().map(|q| q.0).fold(f64::INFINITY, f64::min);
            t.p_d_max_kw[i][j] = c.iter().map(|q| q.0).fold(f64::NEG_INFINITY, f64::max);
            t.samples[i][j] = c.len() as u64;
        }
        // empty cells: the line of the nearest fitted SoC band of this P_d band (every band holds
        // samples after `merge_empty_bands`)
        for j in 0..ns {
            if t.samples[i][j] > 0 {
                continue;
            }
            let Some(q) = (0..ns)
                .filter(|&q| t.samples[i][q] > 0)
                .min_by_key(|&q| (q.abs_diff(j), q))
            else {
                continue;
            };
            t.offset_kw[i][j] = t.offset_kw[i][q];
            t.slope[i][j] = t.slope[i][q];
            t.p_d_min_kw[i][j] = t.p_d_min_kw[i][q];
            t.p_d_max_kw[i][j] = t.p_d_max_kw[i][q];
        }
    }
    Ok(t)
}

/// `hess rules extract`: solve the DP of the scenario from every `dp.soc0` and fit the rule table
/// to the feasible trajectories' decisions.
pub fn extract(inputs: &ScenarioInputs) -> Result<RulesFile> {
    let sc = inputs.require_sc("hess rules extract")?;
    let setup = DpSetup::from_scenario(inputs.scenario()?);
    let soc0 = inputs.preset.dp.soc0.clone();
    let trajs = dp::solve_shared(&setup, &soc0, KernelMode::Pruned, true)?;
    let mut samples = Vec::new();
    let mut used = Vec::new();
    for t in trajs.iter().filter(|t| t.feasible) {
        used.push(t.soc_sc0);
        samples.extend(t.run.trace.iter().map(|r| Sample {
            p_d_w: r.p_d_w,
            soc_sc: r.soc_sc,
            u_w: r.u_w,
        }));
    }
    if used.is_empty() {
        bail!(
            "cannot extract rules: the DP of {sc} on {} has no feasible trajectory from SoC_sc,0 = {soc0:?}",
            inputs.cycle.name
        );
    }
    let window = (inputs.preset.sc_cell.soc_min, inputs.preset.sc_cell.soc_max);
    let table = fit(&samples, &inputs.preset.rules, window)?;
    Ok(RulesFile {
        format: FORMAT,
        source: RulesSource {
            vehicle: inputs.preset.name.clone(),
            cycle: inputs.cycle.name.clone(),
            sc: sc.to_string(),
            era: inputs.era.name.clone(),
            soc_sc0: used,
            samples: samples.len() as u64,
            method: METHOD.into(),
        },
        table,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_a_linear_rule_per_cell() {
        // u = 0.5·P_d − 2 kW at low SoC, u = 0.8·P_d at high SoC: the fit must recover both lines
        let mut samples = Vec::new();
        for k in 0..400 {
            let p_kw = -30.0 + 0.15 * k as f64;
            for soc in [0.55, 0.95] {
                let u_kw = if soc < 0.75 {
                    0.5 * p_kw - 2.0
                } else {
                    0.8 * p_kw
                };
                samples.push(Sample {
                    p_d_w: p_kw * 1000.0,
                    soc_sc: soc,
                    u_w: u_kw * 1000.0,
                });
            }
        }
        let cfg = RulesConfig {
            p_d_bands: 4,
            soc_bands: 2,
        };
        let t = fit(&samples, &cfg, (0.5, 1.0)).unwrap();
        assert!(t.p_d_edges_kw.contains(&0.0), "{:?}", t.p_d_edges_kw);
        for p_kw in [-25.0, -1.0, 3.0, 20.0] {
            let lo = t.command_w(p_kw * 1000.0, 0.6) / 1000.0;
            let hi = t.command_w(p_kw * 1000.0, 0.9) / 1000.0;
            assert!((lo - (0.5 * p_kw - 2.0)).abs() < 1e-9, "{p_kw}: {lo}");
            assert!((hi - 0.8 * p_kw).abs() < 1e-9, "{p_kw}: {hi}");
        }
        // beyond the data the rule holds the end value instead of extrapolating
        assert!((t.command_w(100e3, 0.9) / 1000.0 - 0.8 * 29.85).abs() < 1e-6);
        let n: u64 = t.samples.iter().flatten().sum();
        assert_eq!(n, samples.len() as u64);
    }

    #[test]
    fn empty_cells_copy_the_nearest_soc_band() {
        let samples: Vec<Sample> = (0..50)
            .map(|k| Sample {
                p_d_w: 1000.0 * k as f64,
                soc_sc: 0.9,
                u_w: 300.0,
            })
            .collect();
        let cfg = RulesConfig {
            p_d_bands: 1,
            soc_bands: 5,
        };
        let t = fit(&samples, &cfg, (0.5, 1.0)).unwrap();
        assert_eq!(t.samples[0], vec![0, 0, 0, 0, 50]);
        for soc in [0.5, 0.62, 0.99] {
            assert!((t.command_w(10e3, soc) - 300.0).abs() < 1e-9);
        }
    }

    #[test]
    fn constant_demand_is_a_clear_error() {
        let s = [Sample {
            p_d_w: 0.0,
            soc_sc: 0.75,
            u_w: 0.0,
        }; 3];
        let cfg = RulesConfig {
            p_d_bands: 4,
            soc_bands: 2,
        };
        let e = fit(&s, &cfg, (0.5, 1.0)).unwrap_err().to_string();
        assert!(e.contains("constant"), "{e}");
    }
}
