//! The convergence log of a training run: one row per evaluation (the deterministic actor's
//! closed-loop episode from SoC_sc 0.75 on the training cycle) with the critic loss and the BC
//! term at that point, written as CSV and drawn as an SVG (episode cost, final SoC_sc, critic
//! loss over the updates). Both files are written atomically.

use anyhow::{anyhow, Result};
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One evaluation point.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct LogRow {
    /// `bc`, `dagger`, `critic-pretrain`, `critic-warmup`, `td3`, … (what produced the actor).
    pub phase: String,
    /// Gradient updates so far (actor for BC, critic for TD3).
    pub step: u64,
    /// Environment steps so far (TD3 / DRL-BC; 0 for BC).
    pub env_steps: u64,
    #[serde(with = "crate::serde_nan")]
    pub episode_cost_cny: f64,
    #[serde(with = "crate::serde_nan")]
    pub corrected_cost_cny: f64,
    /// (corrected cost − DP corrected cost) / DP \[%\].
    #[serde(with = "crate::serde_nan")]
    pub gap_pct: f64,
    /// The same for the integer path.
    #[serde(with = "crate::serde_nan")]
    pub gap_int_pct: f64,
    #[serde(with = "crate::serde_nan")]
    pub final_soc_sc: f64,
    /// The success criterion on the f32 and on the integer path.
    pub success: bool,
    pub success_int: bool,
    /// Mean critic loss since the previous row (NaN: no critic).
    #[serde(with = "crate::serde_nan")]
    pub critic_loss: f64,
    /// BC loss (NaN: none) and its weight λ_BC at this point.
    #[serde(with = "crate::serde_nan")]
    pub bc_loss: f64,
    #[serde(with = "crate::serde_nan")]
    pub lambda_bc: f64,
    /// Wall time since the run started \[s\] (summed over resumed sessions).
    pub wall_s: f64,
}

/// `<stem>.<ext>` (appended, so a stem containing dots keeps them).
pub fn with_suffix(stem: &Path, ext: &str) -> std::path::PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    s.into()
}

/// The terminal band the log's SoC panel draws: the run's own (a specialist's preset
/// `dp.soc_final` ± `dp.soc_final_tol`, a general policy's ± `band`), never a literal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Band {
    pub target: f64,
    pub tol: f64,
}

/// Write `rows` as CSV and SVG next to each other (`<stem>.csv`, `<stem>.svg`).
pub fn write(stem: &Path, title: &str, rows: &[LogRow], band: Band) -> Result<()> {
    let csv = hess::io::atomic::csv_string(rows)?;
    hess::io::atomic::write_atomic(&with_suffix(stem, "csv"), csv.as_bytes())?;
    let svg = svg(title, rows, band)?;
    hess::io::atomic::write_atomic(&with_suffix(stem, "svg"), svg.as_bytes())?;
    Ok(())
}

fn pe<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("drawing the convergence log: {e:?}")
}

/// (lo, hi) of finite values, widened when flat; (0, 1) when there are none.
fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9 * hi.abs().max(1.0));
    (lo - pad, hi + pad)
}

/// One panel of the log plot: title, y label, the curves and their legends.
type Panel<'a> = (&'a str, &'a str, Vec<Vec<(f64, f64)>>, Vec<&'a str>);

/// Three panels over the updates: corrected episode cost (and raw), final SoC_sc, critic loss.
pub fn svg(title: &str, rows: &[LogRow], band: Band) -> Result<String> {
    let mut out = String::new();
    let (lo, hi) = (band.target - band.tol, band.target + band.tol);
    let soc_title = format!("final SoC_sc (target {} ± {})", band.target, band.tol);
    let cost_title = format!("episode cost from SoC_sc {}", band.target);
    let (lo_label, hi_label) = (format!("{lo:.3}"), format!("{hi:.3}"));
    {
        let root = SVGBackend::with_string(&mut out, (1000, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let root = root.titled(title, ("sans-serif", 20)).map_err(pe)?;
        let panels = root.split_evenly((3, 1));
        let x1 = rows.iter().map(|r| r.step as f64).fold(1.0, f64::max);
        let series: [Panel; 3] = [
            (
                &cost_title,
                "cost [CNY]",
                vec![
                    rows.iter()
                        .map(|r| (r.step as f64, r.corrected_cost_cny))
                        .collect(),
                    rows.iter()
                        .map(|r| (r.step as f64, r.episode_cost_cny))
                        .collect(),
                ],
                vec!["corrected", "raw"],
            ),
            (
                &soc_title,
                "SoC_sc",
                vec![
                    rows.iter()
                        .map(|r| (r.step as f64, r.final_soc_sc))
                        .collect(),
                    rows.iter().map(|r| (r.step as f64, hi)).collect(),
                    rows.iter().map(|r| (r.step as f64, lo)).collect(),
                ],
                vec!["final SoC_sc", &hi_label, &lo_label],
            ),
            (
                "losses",
                "loss",
                vec![
                    rows.iter()
                        .filter(|r| r.critic_loss.is_finite())
                        .map(|r| (r.step as f64, r.critic_loss))
                        .collect(),
                    rows.iter()
                        .filter(|r| r.bc_loss.is_finite())
                        .map(|r| (r.step as f64, r.bc_loss))
                        .collect(),
                ],
                vec!["critic loss", "BC loss"],
            ),
        ];
        for (area, (caption, ydesc, lines, names)) in panels.iter().zip(series.iter()) {
            let (y0, y1) = range(lines.iter().flatten().map(|p| p.1));
            let mut chart = ChartBuilder::on(area)
                .caption(*caption, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(80)
                .build_cartesian_2d(0.0..x1, y0..y1)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .x_desc("updates")
                .y_desc(*ydesc)
                .draw()
                .map_err(pe)?;
            for (k, (pts, name)) in lines.iter().zip(names).enumerate() {
                if pts.is_empty() {
                    continue;
                }
                let c = Palette99::pick(k).to_rgba();
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                    .map_err(pe)?
                    .label(*name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
                if pts.len() < 50 {
                    chart
                        .draw_series(pts.iter().map(|p| Circle::new(*p, 3, c.filled())))
                        .map_err(pe)?;
                }
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(pe)?;
        }
        root.present().map_err(pe)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_csv_and_svg() {
        let rows: Vec<LogRow> = (0..5)
            .map(|i| LogRow {
                phase: "bc".into(),
                step: i * 100,
                env_steps: 0,
                episode_cost_cny: 2.5 - 0.01 * i as f64,
                corrected_cost_cny: 2.51 - 0.01 * i as f64,
                gap_pct: 1.0 / (1.0 + i as f64),
                gap_int_pct: 1.1 / (1.0 + i as f64),
                final_soc_sc: 0.75 + 0.001 * i as f64,
                success: i < 2,
                success_int: i < 1,
                critic_loss: if i > 2 { 0.1 } else { f64::NAN },
                bc_loss: 1e-3,
                lambda_bc: 1.0,
                wall_s: i as f64,
            })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("a-b.log");
        let band = Band {
            target: 0.75,
            tol: 0.02,
        };
        write(&stem, "test", &rows, band).unwrap();
        let csv = std::fs::read_to_string(dir.path().join("a-b.log.csv")).unwrap();
        assert_eq!(csv.lines().count(), 6);
        assert!(csv.starts_with("phase,step,env_steps,episode_cost_cny"));
        let svg = std::fs::read_to_string(dir.path().join("a-b.log.svg")).unwrap();
        assert!(svg.contains("<svg") && svg.contains("critic loss"));
        // the band drawn is the run's, not the specialists' ±0.001
        assert!(svg.contains("0.75 ± 0.02") && svg.contains("0.770") && svg.contains("0.730"));
        assert!(!svg.contains("0.751"));
    }
}
