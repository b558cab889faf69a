//! The sensitivity studies' tables (Markdown + CSV + JSON) and figures (MODEL.md §12; the paper's
//! Fig. 15 temperature, Fig. 16 prices and degradation rates, Fig. 17 SC energy density), written
//! by `hess sensitivity --out DIR` and by `hess reproduce`. Figures in the style of
//! `feasibility_figures.rs`: one line per scenario over the parameter, battery-only dashed.

use super::figures::{pe, render};
use super::style::{self, Axis, Legend, Swatch};
use crate::feasibility::sensitivity::{Param, Point, SensitivityReport, Study};
use crate::io::atomic::{csv_string, write_atomic};
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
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

/// A panel: caption, the HESS quantity, the battery-only quantity drawn dashed (if any), and
/// the reference line the paper reasons with on it (if any).
struct Panel {
    caption: &'static str,
    name: &'static str,
    unit: &'static str,
    hess: Get,
    reference: Option<Get>,
    line: Option<Reference>,
}

/// A reference line of a panel: the commercial threshold, the mass or the volume limit.
#[derive(Clone, Copy)]
enum Reference {
    Threshold,
    MassLimit,
    VolumeLimit,
}

impl Reference {
    /// Its value [%] and its name, from the preset of the study's first vehicle.
    fn value(self, p: &crate::config::Preset) -> (f64, String) {
        match self {
            Reference::Threshold => {
                let t = p.feasibility.commercial_threshold_pct;
                (t, format!("{t:.0} % commercial threshold"))
            }
            Reference::MassLimit => {
                let m = 100.0 * p.sizing.mass_ratio_max;
                (m, format!("{m:.0} % mass limit"))
            }
            Reference::VolumeLimit => {
                let v = 100.0 * p.sizing.volume_ratio_max;
                (v, format!("{v:.0} % volume limit"))
            }
        }
    }
}

fn panels(p: Param) -> Vec<Panel> {
    let loss = Panel {
        caption: "battery capacity loss (battery-only dashed)",
        name: "capacity loss",
        unit: "%",
        hess: |p| p.ems_capacity_loss_pct,
        reference: Some(|p| p.battery_only_capacity_loss_pct),
        line: None,
    };
    let deg = Panel {
        caption: "battery degradation reduction",
        name: "degradation reduction",
        unit: "%",
        hess: |p| p.degradation_reduction_pct,
        reference: None,
        line: None,
    };
    let cost = Panel {
        caption: "operation cost (battery-only dashed)",
        name: "operation cost",
        unit: "CNY/100 km",
        hess: |p| p.ems_cost_per_100km,
        reference: Some(|p| p.battery_only_cost_per_100km),
        line: None,
    };
    let red = Panel {
        caption: "operation-cost reduction",
        name: "cost reduction",
        unit: "%",
        hess: |p| p.cost_reduction_pct,
        reference: None,
        line: Some(Reference::Threshold),
    };
    match p {
        Param::Temp => vec![loss, deg, cost, red],
        Param::Electricity | Param::Degradation | Param::SsbDegradation => vec![deg, red],
        Param::ScDensity => vec![
            Panel {
                caption: "SC mass / battery mass",
                name: "m_sc / m_bat",
                unit: "%",
                hess: |p| p.mass_ratio_pct,
                reference: None,
                line: Some(Reference::MassLimit),
            },
            Panel {
                caption: "SC volume / battery volume",
                name: "Vol_sc / Vol_bat",
                unit: "%",
                hess: |p| p.volume_ratio_pct,
                reference: None,
                line: Some(Reference::VolumeLimit),
            },
            red,
        ],
    }
}

/// The colour of a scenario: its vehicle's, the Truck's three cycles told apart by shade.
fn scenario_colour(label: &str, vehicle: &str) -> RGBColor {
    match label {
        "Truck Uphill" => style::SERIES[4],
        "Truck Downhill" => style::SERIES[5],
        _ => style::vehicle_colour(vehicle),
    }
}

/// One study's figure: a panel per quantity (two columns), one line per scenario over the
/// parameter, battery-only dashed, the paper's reference lines (commercial threshold, mass and
/// volume limits) dotted; scenarios whose lines coincide are named in the panel caption.
pub fn figure(s: &Study, path: &Path) -> Result<()> {
    let Some(first) = s.points.first() else {
        return Err(anyhow!("sensitivity figure {}: no points", s.param));
    };
    let preset = crate::config::Preset::load(&first.vehicle)?;
    let labels = labels(s);
    let ps = panels(s.param);
    let rows = ps.len().div_ceil(2);
    // the parameter's own range: its grid's ends are the axis's ends
    let (x0, x1) = s
        .points
        .iter()
        .map(|p| p.value)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let (name, unit) = match s.axis.rsplit_once(" [") {
        Some((n, u)) => (n.to_string(), u.trim_end_matches(']').to_string()),
        None => (s.axis.clone(), String::new()),
    };
    let x = Axis::linear(&name, &unit, x0, x1, 5, false);
    let title = match s.param {
        Param::Temp => "Fig. 15",
        Param::ScDensity => "Fig. 17",
        _ => "Fig. 16",
    };
    render(
        path,
        style::TITLE_BAND_PX + 104 + 330 * rows as u32,
        |root, extras| {
            let body = style::titled(
                root,
                &format!("{title} — sensitivity to the {name} (each point re-solved)"),
            )?;
            let mut lg = Legend::new();
            for l in &labels {
                let v = s
                    .points
                    .iter()
                    .find(|p| &p.label == l)
                    .map_or("", |p| p.vehicle.as_str());
                lg.add(
                    Swatch::Line {
                        colour: scenario_colour(l, v),
                        width: 2,
                        dashed: false,
                    },
                    l.clone(),
                );
            }
            if ps.iter().any(|p| p.reference.is_some()) {
                lg.add(
                    Swatch::Line {
                        colour: style::GREY,
                        width: 1,
                        dashed: true,
                    },
                    "battery-only",
                );
            }
            if ps.iter().any(|p| p.line.is_some()) {
                lg.add(
                    Swatch::Line {
                        colour: style::INK,
                        width: 1,
                        dashed: true,
                    },
                    "reference line (named on it)",
                );
            }
            let body = lg.above(&body, extras);
            // notes where lines coincide (one hides the other), in a band under the panels
            let mut notes: Vec<(usize, String)> = Vec::new();
            let (body, foot) = body.split_vertically(body.dim_in_pixel().1 - 44);
            let areas = body.split_evenly((rows, 2));
            for (pi, (area, panel)) in areas.iter().zip(&ps).enumerate() {
                let line = panel.line.map(|r| r.value(&preset));
                let ys = s
                    .points
                    .iter()
                    .map(panel.hess)
                    .chain(
                        s.points
                            .iter()
                            .filter_map(|p| panel.reference.map(|r| r(p))),
                    )
                    .chain(line.iter().map(|l| l.0));
                let (y0, y1) = style::extent(ys);
                let y = Axis::linear(panel.name, panel.unit, y0, y1, 5, false);
                let lines: Vec<(&String, Vec<(f64, f64)>)> = labels
                    .iter()
                    .map(|l| {
                        let pts = s
                            .points
                            .iter()
                            .filter(|p| &p.label == l)
                            .map(|p| (p.value, (panel.hess)(p)))
                            .collect();
                        (l, pts)
                    })
                    .collect();
                let mut pairs = Vec::new();
                for (i, (_, pa)) in lines.iter().enumerate() {
                    for (j, (_, pb)) in lines.iter().enumerate().skip(i + 1) {
                        let ya: Vec<f64> = pa.iter().map(|q| q.1).collect();
                        let yb: Vec<f64> = pb.iter().map(|q| q.1).collect();
                        if style::coincide(&ya, &yb, 0.005) {
                            pairs.push((i, j));
                        }
                    }
                }
                let names: Vec<String> = lines.iter().map(|(l, _)| (*l).clone()).collect();
                for g in style::coincident_groups(&names, &pairs) {
                    notes.push((pi, g));
                }
                let caption = panel.caption.to_string();
                let mut chart = style::chart(area, &style::panel(pi, &caption), &x, &y)?;
                if let Some((v, text)) = &line {
                    chart
                        .draw_series(DashedLineSeries::new(
                            vec![(x.lo, *v), (x.hi, *v)],
                            3,
                            4,
                            style::INK.stroke_width(1),
                        ))
                        .map_err(pe)?;
                    chart
                        .draw_series(std::iter::once(Text::new(
                            text.clone(),
                            (x.lo, *v),
                            style::font_at(style::NOTE_PX, HPos::Left, VPos::Bottom),
                        )))
                        .map_err(pe)?;
                }
                for (l, pts) in &lines {
                    let v = s
                        .points
                        .iter()
                        .find(|p| &p.label == *l)
                        .map_or("", |p| p.vehicle.as_str());
                    let c = scenario_colour(l, v);
                    chart
                        .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                        .map_err(pe)?;
                    chart
                        .draw_series(pts.iter().map(|&at| Circle::new(at, 4, c.filled())))
                        .map_err(pe)?;
                    if let Some(r) = panel.reference {
                        let refl: Vec<(f64, f64)> = s
                            .points
                            .iter()
                            .filter(|p| &p.label == *l)
                            .map(|p| (p.value, r(p)))
                            .collect();
                        chart
                            .draw_series(DashedLineSeries::new(refl, 6, 4, c.stroke_width(1)))
                            .map_err(pe)?;
                    }
                }
            }
            let lines = style::notes(&notes);
            let foot = foot.split_evenly((2, 1));
            for (line, area) in lines.iter().take(2).zip(&foot) {
                style::note(area, &format!("{line} (one line hides the other)"))?;
            }
            Ok(())
        },
    )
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
