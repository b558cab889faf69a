//! `hess calibrate`: fit the frozen reference loss Q_ref (MODEL.md §7, §15) to chosen battery-only
//! cost targets. Never applied silently: it prints the fit; a user opts in by putting the value in a
//! preset (`[aging] q_ref = …`).
//!
//! In the frozen mode only the degradation term depends on Q_ref, and it scales exactly as
//! Q_ref^exponent, so each run is simulated once at the preset's Q_ref and the fit is a 1-D
//! minimisation of the summed squared relative cost error (golden-section search on log Q_ref).

use crate::config::{AgingMode, Preset};
use crate::cycle::Cycle;
use crate::sim::scenario::Scenario;
use crate::sim::strategy::BatteryOnly;
use anyhow::{bail, Context, Result};
use serde::Serialize;

/// One calibration target: a battery-only vehicle on a cycle, and the cost to match.
#[derive(Debug, Clone, Serialize)]
pub struct Target {
    pub vehicle: String,
    pub cycle: String,
    pub cost_per_100km: f64,
}

impl std::str::FromStr for Target {
    type Err = anyhow::Error;
    /// `VEHICLE:CYCLE:COST`, e.g. `sedan:cltc_p:31.87`.
    fn from_str(s: &str) -> Result<Self> {
        let parts: Vec<&str> = s.split(':').collect();
        let [v, c, x] = parts[..] else {
            bail!("target `{s}`: expected VEHICLE:CYCLE:COST_PER_100KM");
        };
        let cost: f64 = x
            .parse()
            .with_context(|| format!("target `{s}`: `{x}` is not a number"))?;
        if !(cost.is_finite() && cost > 0.0) {
            bail!("target `{s}`: the cost must be positive");
        }
        Ok(Target {
            vehicle: v.into(),
            cycle: c.into(),
            cost_per_100km: cost,
        })
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct FitRow {
    pub vehicle: String,
    pub cycle: String,
    pub target: f64,
    pub at_default: f64,
    pub at_fit: f64,
    pub diff_pct_at_fit: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Fit {
    pub q_ref_default: f64,
    pub q_ref_fit: f64,
    pub rms_rel_error_pct: f64,
    pub rows: Vec<FitRow>,
}

pub fn fit_q_ref(targets: &[Target]) -> Result<Fit> {
    if targets.is_empty() {
        bail!("calibrate: give at least one --target");
    }
    // (target, non-degradation cost, degradation cost at q0, exponent, q0)
    let mut parts = Vec::new();
    for t in targets {
        let p = Preset::load(&t.vehicle)?;
        if p.aging.mode != AgingMode::Frozen {
            bail!(
                "calibrate: preset `{}` uses aging.mode = exact; Q_ref applies to the frozen mode",
                t.vehicle
            );
        }
        let c = Cycle::load(&t.cycle)?;
        let s = Scenario::new(&p, &c, None, None)?
            .run(&mut BatteryOnly, 0.0, false)
            .summary;
        parts.push((
            t,
            s.cost_per_100km - s.cost_degradation_per_100km,
            s.cost_degradation_per_100km,
            p.aging.q_ref_exponent,
            p.aging.q_ref,
        ));
    }
    let q0 = parts[0].4;
    if parts.iter().any(|x| x.4 != q0) {
        bail!("calibrate: the targets' presets have different Q_ref defaults");
    }
    let cost_at = |x: &(&Target, f64, f64, f64, f64), q: f64| x.1 + x.2 * (q / q0).powf(x.3);
    let sse = |lq: f64| -> f64 {
        parts
            .iter()
            .map(|x| ((cost_at(x, lq.exp()) - x.0.cost_per_100km) / x.0.cost_per_100km).powi(2))
            .sum()
    };
    // golden-section search over Q_ref in [1e-6, 1]
    let (mut a, mut b) = (1e-6f64.ln(), 0.0f64);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..200 {
        let c = b - g * (b - a);
        let d = a + g * (b - a);
        if sse(c) < sse(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let q = ((a + b) / 2.0).exp();
    let rows = parts
        .iter()
        .map(|x| {
            let fit = cost_at(x, q);
            FitRow {
                vehicle: x.0.vehicle.clone(),
                cycle: x.0.cycle.clone(),
                target: x.0.cost_per_100km,
                at_default: cost_at(x, q0),
                at_fit: fit,
                diff_pct_at_fit: 100.0 * (fit - x.0.cost_per_100km) / x.0.cost_per_100km,
            }
        })
        .collect();
    Ok(Fit {
        q_ref_default: q0,
        q_ref_fit: q,
        rms_rel_error_pct: 100.0 * (sse(q.ln()) / parts.len() as f64).sqrt(),
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A target built from our own default cost is fitted back to the default Q_ref, and the fitted
    /// value reproduces the target when put in a preset and simulated for real.
    #[test]
    fn fit_recovers_and_reproduces() {
        let p = Preset::load("suv").unwrap();
        let c = Cycle::builtin("cltc_p").unwrap();
        let own = Scenario::new(&p, &c, None, None)
            .unwrap()
            .run(&mut BatteryOnly, 0.0, false)
            .summary
            .cost_per_100km;
        let f = fit_q_ref(&[format!("suv:cltc_p:{own}").parse().unwrap()]).unwrap();
        assert!(
            (f.q_ref_fit / p.aging.q_ref - 1.0).abs() < 1e-6,
            "{}",
            f.q_ref_fit
        );

        let f = fit_q_ref(&["suv:cltc_p:37.18".parse().unwrap()]).unwrap();
        let text = format!(
            "{}\n[aging]\nq_ref = {}\n",
            crate::config::builtin_text("suv").unwrap(),
            f.q_ref_fit
        );
        let p2 = Preset::from_toml_str("fit.toml", &text).unwrap();
        let cost = Scenario::new(&p2, &c, None, None)
            .unwrap()
            .run(&mut BatteryOnly, 0.0, false)
            .summary
            .cost_per_100km;
        assert!((cost - 37.18).abs() / 37.18 < 1e-6, "{cost}");
    }

    #[test]
    fn bad_targets() {
        assert!("sedan:cltc_p".parse::<Target>().is_err());
        assert!("sedan:cltc_p:x".parse::<Target>().is_err());
        assert!("sedan:cltc_p:-3".parse::<Target>().is_err());
    }
}
