//! The sensitivity studies' tables (Markdown + CSV + JSON) and figures (MODEL.md §12; the paper's
//! Fig. 15 temperature, Fig. 16 prices and degradation rates, Fig. 17 SC energy density), written
//! by `hess sensitivity --out DIR` and by `hess reproduce`. Figures in the style of
//! `feasibility_figures.rs`: one line per scenario over the parameter, battery-only dashed.

use super::figures::{pe, range, titled_grid, PALETTE};
use crate::feasibility::sensitivity::{Param, Point, SensitivityReport, Study};
use crate::io::atomic::{csv_string, write_atomic};
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

/// The scenarios of a study in first-seen order.
fn labels(s: &Study) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for p in &s.points {
        if !out.contains(&p.label) {
            out.push(p.label.clone());
        }
    }
    out
}

/// One study as a Markdown table.
pub fn markdown(s: &Study) -> String {
    let eras: Vec<&str> = {
        let mut e: Vec<&str> = Vec::new();
        for p in &s.points {
            if !e.contains(&p.era.as_str()) {
                e.push(&p.era);
            }
        }
        e
    };
    let mut md = format!(
        "## Sensitivity: {} (MODEL.md §12)\n\n\
         Each point is the preset with `{}` overridden (validated like any preset), the battery-only \
         reference and the DP re-solved; era {}. Reductions against the battery-only vehicle; EMS as \
         in the feasibility analysis.\n\n\
         | scenario | value | EMS | battery-only loss % | HESS loss % | degradation red. % | battery-only CNY/100 km | HESS CNY/100 km | cost red. % | DP cost red. % | m_sc/m_bat % | Vol_sc/Vol_bat % |\n\
         |---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        s.axis,
        s.keys.join("`, `"),
        eras.join(", ")
    );
    for p in &s.points {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.3e} | {:.3e} | {:.1} | {:.2} | {:.2} | {:.1} | {:.1} | {:.2} | {:.1} |",
            p.label,
            p.value,
            p.ems,
            p.battery_only_capacity_loss_pct,
            p.ems_capacity_loss_pct,
            p.degradation_reduction_pct,
            p.battery_only_cost_per_100km,
            p.ems_cost_per_100km,
            p.cost_reduction_pct,
            p.dp_cost_reduction_pct,
            p.mass_ratio_pct,
            p.volume_ratio_pct
        );
    }
    md
}

/// The figure file of a study: `fig15_temp.svg`, `fig16_electricity.svg`, … `fig17_sc-density.svg`.
pub fn figure_name(p: Param) -> String {
    let n = match p {
        Param::Temp => 15,
        Param::Electricity | Param::Degradation | Param::SsbDegradation => 16,
        Param::ScDensity => 17,
    };
    format!("fig{n}_{}.svg", p.name())
}

type Get = fn(&Point) -> f64;

/// A panel: caption, the HESS quantity, the battery-only quantity drawn dashed (if any).
struct Panel {
    caption: &'static str,
    hess: Get,
    reference: Option<Get>,
}

fn panels(p: Param) -> Vec<Panel> {
    let loss = Panel {
        caption: "capacity loss [%] (battery-only dashed)",
        hess: |p| p.ems_capacity_loss_pct,
        reference: Some(|p| p.battery_only_capacity_loss_pct),
    };
    let deg = Panel {
        caption: "degradation reduction [%]",
        hess: |p| p.degradation_reduction_pct,
        reference: None,
    };
    let cost = Panel {
        caption: "operation cost [CNY/100 km] (battery-only dashed)",
        hess: |p| p.ems_cost_per_100km,
        reference: Some(|p| p.battery_only_cost_per_100km),
    };
    let red = Panel {
        caption: "operation-cost reduction [%]",
        hess: |p| p.cost_reduction_pct,
        reference: None,
    };
    match p {
        Param::Temp => vec![loss, deg, cost, red],
        Param::Electricity | Param::Degradation | Param::SsbDegradation => vec![deg, red],
        Param::ScDensity => vec![
            Panel {
                caption: "m_sc / m_bat [%]",
                hess: |p| p.mass_ratio_pct,
                reference: None,
            },
            Panel {
                caption: "Vol_sc / Vol_bat [%]",
                hess: |p| p.volume_ratio_pct,
                reference: None,
            },
            red,
        ],
    }
}

/// One study's figure: a panel per quantity, one line per scenario over the parameter.
pub fn figure(s: &Study, path: &Path) -> Result<()> {
    if s.points.is_empty() {
        return Err(anyhow!("sensitivity figure {}: no points", s.param));
    }
    let labels = labels(s);
    let ps = panels(s.param);
    let (rows, cols) = if ps.len() == 4 { (2, 2) } else { (1, ps.len()) };
    let (x0, x1) = range(s.points.iter().map(|p| p.value));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (560 * cols as u32, 50 + 440 * rows as u32))
            .into_drawing_area();
        let title = match s.param {
            Param::Temp => "Fig. 15",
            Param::ScDensity => "Fig. 17",
            _ => "Fig. 16",
        };
        let areas = titled_grid(
            &root,
            &format!(
                "{title}: sensitivity to the {} (each point re-solved; MODEL.md §12)",
                s.axis
            ),
            rows,
            cols,
        )?;
        for (area, panel) in areas.iter().zip(&ps) {
            let ys = s.points.iter().map(panel.hess).chain(
                s.points
                    .iter()
                    .filter_map(|p| panel.reference.map(|r| r(p))),
            );
            let (y0, y1) = range(ys);
            let mut chart = ChartBuilder::on(area)
                .caption(panel.caption, ("sans-serif", 16))
                .margin(14)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .max_light_lines(1)
                .x_desc(s.axis.as_str())
                .draw()
                .map_err(pe)?;
            for (k, l) in labels.iter().enumerate() {
                let c = PALETTE[k % PALETTE.len()];
                let mine: Vec<&Point> = s.points.iter().filter(|p| &p.label == l).collect();
                let line: Vec<(f64, f64)> =
                    mine.iter().map(|p| (p.value, (panel.hess)(p))).collect();
                chart
                    .draw_series(LineSeries::new(line.clone(), c.stroke_width(2)))
                    .map_err(pe)?
                    .label(l.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                    });
                chart
                    .draw_series(line.iter().map(|&at| Circle::new(at, 4, c.filled())))
                    .map_err(pe)?;
                if let Some(r) = panel.reference {
                    let refl: Vec<(f64, f64)> = mine.iter().map(|p| (p.value, r(p))).collect();
                    chart
                        .draw_series(DashedLineSeries::new(refl, 6, 4, c.stroke_width(1)))
                        .map_err(pe)?;
                }
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 11))
                .draw()
                .map_err(pe)?;
        }
        root.present().map_err(pe)?;
    }
    write_atomic(path, svg.as_bytes())
}

/// Write every study's table, CSV and figure and the JSON of `rep` under `out`; returns the file
/// names written.
pub fn write(rep: &SensitivityReport, out: &Path) -> Result<Vec<String>> {
    let mut files = Vec::new();
    let mut put = |name: String, text: String| -> Result<()> {
        write_atomic(&out.join(&name), text.as_bytes())?;
        files.push(name);
        Ok(())
    };
    put(
        "sensitivity.json".into(),
        serde_json::to_string_pretty(rep)?,
    )?;
    for s in &rep.studies {
        put(
            format!("sensitivity_{}.csv", s.param.name()),
            csv_string(&s.points)?,
        )?;
        put(format!("sensitivity_{}.md", s.param.name()), markdown(s))?;
    }
    for s in &rep.studies {
        let name = figure_name(s.param);
        figure(s, &out.join(&name))?;
        files.push(name);
    }
    Ok(files)
}
