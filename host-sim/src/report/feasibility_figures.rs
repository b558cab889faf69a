//! SVG figures of the feasibility analysis (MODEL.md §12–§13), in the style of `figures.rs`:
//! paper Fig. 12 (radar of the five scores per era, one polygon per vehicle), Fig. 13 (SC cost /
//! battery asset value against operation-cost reduction, bubble area ∝ battery asset value, the
//! commercial threshold, per era), Fig. 14 (f_c against degradation and cost reduction, the Truck's
//! cycles connected) and the break-even map of one vehicle (ours). Each is rendered into memory and
//! written atomically.

use super::figures::{pe, range, titled_grid, PALETTE};
use crate::feasibility::scores::Dimension;
use crate::feasibility::{BreakEvenMap, Row};
use crate::io::atomic::write_atomic;
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// The eras of `rows` in first-seen order.
fn eras(rows: &[Row]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in rows {
        if !out.contains(&r.era) {
            out.push(r.era.clone());
        }
    }
    out
}

/// The vehicles of `rows` in first-seen order (their palette index).
fn vehicles(rows: &[Row]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in rows {
        if !out.contains(&r.vehicle) {
            out.push(r.vehicle.clone());
        }
    }
    out
}

fn colour_of(vehicles: &[String], v: &str) -> RGBColor {
    let k = vehicles.iter().position(|x| x == v).unwrap_or(0);
    PALETTE[k % PALETTE.len()]
}

/// Draw `text` at pixel `(x, y)` of `root`, moved down in 15-pixel steps while it would overlap a
/// label already `placed` (labels of points that lie close together stay readable).
fn place_label<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    placed: &mut Vec<(i32, i32)>,
    (x, mut y): (i32, i32),
    text: String,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    while placed
        .iter()
        .any(|&(px, py)| (px - x).abs() < 170 && (py - y).abs() < 15)
    {
        y += 15;
    }
    placed.push((x, y));
    root.draw(&Text::new(
        text,
        (x, y),
        TextStyle::from(("sans-serif", 12).into_font()).pos(Pos::new(HPos::Left, VPos::Center)),
    ))
    .map_err(pe)
}

fn score(r: &Row, d: Dimension) -> f64 {
    match d {
        Dimension::Degradation => r.score_degradation,
        Dimension::Cost => r.score_cost,
        Dimension::ScCost => r.score_sc_cost,
        Dimension::Mass => r.score_mass,
        Dimension::Placement => r.score_placement,
    }
}

/// Paper Fig. 12: one radar per era of the five §12 scores, one polygon per vehicle (its first
/// scenario, as the paper shows the Truck on CHTC-D only).
pub fn fig12(rows: &[Row], path: &Path) -> Result<()> {
    let eras = eras(rows);
    if eras.is_empty() {
        return Err(anyhow!("fig12: no rows"));
    }
    let vehicles = vehicles(rows);
    let n = Dimension::ALL.len();
    // axis k points at angle 90° − k·72° (the first axis up)
    let dir = |k: usize| {
        let a = std::f64::consts::FRAC_PI_2 - 2.0 * std::f64::consts::PI * k as f64 / n as f64;
        (a.cos(), a.sin())
    };
    let at = |k: usize, s: f64| {
        let (x, y) = dir(k);
        (x * s / 100.0, y * s / 100.0)
    };
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (600 * eras.len() as u32, 660)).into_drawing_area();
        let areas = titled_grid(
            &root,
            "Fig. 12: feasibility scores per era (MODEL.md §12; 100 = most favourable)",
            1,
            eras.len(),
        )?;
        let grey = RGBColor(190, 190, 190);
        let font = |px: u32, h: HPos, v: VPos| {
            TextStyle::from(("sans-serif", px).into_font()).pos(Pos::new(h, v))
        };
        for (era, area) in eras.iter().zip(areas.iter()) {
            let (top, bottom) = area.split_vertically(470);
            // equal units per pixel on both axes, so the pentagon is regular
            let (w, h) = top.dim_in_pixel();
            let (margin, caption) = (20.0, 28.0);
            let half_x = 1.75;
            let upp = 2.0 * half_x / (w as f64 - 2.0 * margin);
            let half_y = 0.5 * upp * (h as f64 - 2.0 * margin - caption);
            let mut chart = ChartBuilder::on(&top)
                .caption(format!("era {era}"), ("sans-serif", 18))
                .margin(margin as u32)
                .build_cartesian_2d(-half_x..half_x, (0.1 - half_y)..(0.1 + half_y))
                .map_err(pe)?;
            for ring in [20.0, 40.0, 60.0, 80.0, 100.0] {
                let mut pts: Vec<(f64, f64)> = (0..n).map(|k| at(k, ring)).collect();
                pts.push(pts[0]);
                chart
                    .draw_series(std::iter::once(PathElement::new(pts, grey)))
                    .map_err(pe)?;
            }
            for (k, d) in Dimension::ALL.iter().enumerate() {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(0.0, 0.0), at(k, 100.0)],
                        grey,
                    )))
                    .map_err(pe)?;
                let (x, y) = dir(k);
                let hpos = if x > 0.2 {
                    HPos::Left
                } else if x < -0.2 {
                    HPos::Right
                } else {
                    HPos::Center
                };
                // two lines: the label's first word(s), then its last word
                let label = d.label();
                let (a, b) = label.rsplit_once(' ').unwrap_or((label, ""));
                let (x, y) = (x * 1.07, y * 1.07 + if y > 0.5 { 0.1 } else { 0.0 });
                for (line, dy) in [(a, 0.05), (b, -0.05)] {
                    chart
                        .draw_series(std::iter::once(Text::new(
                            line.to_string(),
                            (x, y + dy),
                            font(13, hpos, VPos::Center),
                        )))
                        .map_err(pe)?;
                }
            }
            let mut seen: Vec<&str> = Vec::new();
            let mut legend: Vec<(String, RGBColor)> = Vec::new();
            for r in rows.iter().filter(|r| &r.era == era) {
                if seen.contains(&r.vehicle.as_str()) {
                    continue;
                }
                seen.push(&r.vehicle);
                let c = colour_of(&vehicles, &r.vehicle);
                let pts: Vec<(f64, f64)> = Dimension::ALL
                    .iter()
                    .enumerate()
                    .map(|(k, &d)| at(k, score(r, d)))
                    .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(pts.clone(), c.mix(0.15))))
                    .map_err(pe)?;
                let mut ring = pts;
                ring.push(ring[0]);
                chart
                    .draw_series(std::iter::once(PathElement::new(ring, c.stroke_width(2))))
                    .map_err(pe)?;
                legend.push((
                    format!(
                        "{} ({}): {}, mean {:.0}",
                        r.label,
                        r.sc,
                        r.verdict.label(),
                        r.score_mean
                    ),
                    c,
                ));
            }
            for (i, (text, c)) in legend.iter().enumerate() {
                let y = 12 + 22 * i as i32;
                bottom
                    .draw(&PathElement::new(vec![(40, y), (70, y)], c.stroke_width(3)))
                    .map_err(pe)?;
                bottom
                    .draw(&Text::new(
                        text.clone(),
                        (80, y),
                        font(14, HPos::Left, VPos::Center),
                    ))
                    .map_err(pe)?;
            }
        }
        root.present().map_err(pe)?;
    }
    write_atomic(path, svg.as_bytes())
}

/// Paper Fig. 13: per era, SC initial cost / battery asset value against the operation-cost
/// reduction of every scenario, bubble area ∝ battery asset value, the commercial threshold dashed.
pub fn fig13(rows: &[Row], threshold_pct: f64, path: &Path) -> Result<()> {
    let eras = eras(rows);
    if eras.is_empty() {
        return Err(anyhow!("fig13: no rows"));
    }
    let vehicles = vehicles(rows);
    let max_asset = rows.iter().map(|r| r.battery_asset_cny).fold(0.0, f64::max);
    // the largest battery value of all eras gets a 34-pixel radius, so areas compare across panels
    let radius = |asset: f64| (34.0 * (asset / max_asset).sqrt()).max(3.0) as i32;
    let (_, y_hi) = range(
        rows.iter()
            .map(|r| r.cost_reduction_pct)
            .chain(std::iter::once(threshold_pct)),
    );
    let y_lo = rows
        .iter()
        .map(|r| r.cost_reduction_pct)
        .fold(0.0, f64::min)
        .min(0.0)
        - 2.0;
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (560 * eras.len() as u32, 560)).into_drawing_area();
        let areas = titled_grid(
            &root,
            &format!("Fig. 13: SC cost against the operation-cost reduction; bubble area ∝ battery asset value; dashed: the {threshold_pct:.0} % threshold"),
            1,
            eras.len(),
        )?;
        for (era, area) in eras.iter().zip(areas.iter()) {
            let here: Vec<&Row> = rows.iter().filter(|r| &r.era == era).collect();
            let (_, x_hi) = range(here.iter().map(|r| r.sc_cost_ratio_pct));
            let x_hi = x_hi * 1.45;
            let mut chart = ChartBuilder::on(area)
                .caption(format!("era {era}"), ("sans-serif", 18))
                .margin(14)
                .x_label_area_size(40)
                .y_label_area_size(55)
                .build_cartesian_2d(0.0..x_hi, y_lo..y_hi + 5.0)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .x_desc("SC initial cost / battery asset value [%]")
                .y_desc("operation-cost reduction [%]")
                .draw()
                .map_err(pe)?;
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(0.0, threshold_pct), (x_hi, threshold_pct)],
                    8,
                    5,
                    RED.stroke_width(2),
                ))
                .map_err(pe)?;
            // labels right of their bubble, moved down where they would overlap another
            let mut placed: Vec<(i32, i32)> = Vec::new();
            let mut order = here.clone();
            order.sort_by(|a, b| b.cost_reduction_pct.total_cmp(&a.cost_reduction_pct));
            for r in order {
                let c = colour_of(&vehicles, &r.vehicle);
                let at = (r.sc_cost_ratio_pct, r.cost_reduction_pct);
                let rad = radius(r.battery_asset_cny);
                chart
                    .draw_series(std::iter::once(Circle::new(at, rad, c.mix(0.35).filled())))
                    .map_err(pe)?;
                chart
                    .draw_series(std::iter::once(Circle::new(at, rad, c.stroke_width(1))))
                    .map_err(pe)?;
                let (px, py) = chart.backend_coord(&at);
                place_label(
                    &root,
                    &mut placed,
                    (px + rad + 4, py),
                    format!("{} ({:.0}k CNY)", r.label, r.battery_asset_cny / 1e3),
                )?;
            }
        }
        root.present().map_err(pe)?;
    }
    write_atomic(path, svg.as_bytes())
}

/// Paper Fig. 14: f_c of every scenario against (a) its degradation reduction and (b) its
/// operation-cost reduction, in one era; the Truck's scenarios connected in order of f_c.
pub fn fig14(rows: &[Row], era: &str, path: &Path) -> Result<()> {
    let here: Vec<&Row> = rows.iter().filter(|r| r.era == era).collect();
    if here.is_empty() {
        return Err(anyhow!("fig14: no rows in era {era}"));
    }
    let vehicles = vehicles(rows);
    let (f_lo, f_hi) = here
        .iter()
        .map(|r| r.f_c_mhz)
        .fold((f64::INFINITY, 0.0_f64), |(a, b), v| (a.min(v), b.max(v)));
    // room on the right for the labels
    let (f_lo, f_hi) = (f_lo / 1.5, f_hi * 3.0);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1200, 560)).into_drawing_area();
        let areas = titled_grid(
            &root,
            &format!("Fig. 14: load spectral centroid f_c (MODEL.md §13) and HESS benefit, era {era}; the Truck's cycles connected"),
            1,
            2,
        )?;
        for (area, (name, get)) in areas.iter().zip([
            (
                "(a) battery degradation reduction [%]",
                (|r: &Row| r.degradation_reduction_pct) as fn(&Row) -> f64,
            ),
            ("(b) operation-cost reduction [%]", |r: &Row| {
                r.cost_reduction_pct
            }),
        ]) {
            let (y0, y1) = range(here.iter().map(|r| get(r)).chain([0.0]));
            let mut chart = ChartBuilder::on(area)
                .caption(name, ("sans-serif", 16))
                .margin(14)
                .x_label_area_size(40)
                .y_label_area_size(55)
                .build_cartesian_2d((f_lo..f_hi).log_scale(), y0..y1 + 5.0)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .max_light_lines(1)
                .x_labels(8)
                .x_label_formatter(&|v| format!("{v:.0}"))
                .x_desc("f_c [mHz] (log)")
                .y_desc(name)
                .draw()
                .map_err(pe)?;
            let mut truck: Vec<(f64, f64)> = here
                .iter()
                .filter(|r| r.vehicle == "truck")
                .map(|r| (r.f_c_mhz, get(r)))
                .collect();
            truck.sort_by(|a, b| a.0.total_cmp(&b.0));
            if truck.len() > 1 {
                chart
                    .draw_series(LineSeries::new(
                        truck,
                        colour_of(&vehicles, "truck").stroke_width(2),
                    ))
                    .map_err(pe)?;
            }
            let mut placed = Vec::new();
            let mut order = here.clone();
            order.sort_by(|a, b| get(b).total_cmp(&get(a)));
            for r in order {
                let c = colour_of(&vehicles, &r.vehicle);
                let at = (r.f_c_mhz, get(r));
                chart
                    .draw_series(std::iter::once(Circle::new(at, 6, c.filled())))
                    .map_err(pe)?;
                let (px, py) = chart.backend_coord(&at);
                place_label(
                    &root,
                    &mut placed,
                    (px + 9, py),
                    format!("{} ({:.1} mHz)", r.label, r.f_c_mhz),
                )?;
            }
        }
        root.present().map_err(pe)?;
    }
    write_atomic(path, svg.as_bytes())
}

/// The colour of a net reduction on the break-even map: red below 0, amber up to the threshold,
/// greens above (darker = more).
fn net_colour(net: f64, threshold: f64) -> RGBColor {
    if net < 0.0 {
        RGBColor(214, 96, 77)
    } else if net < threshold {
        RGBColor(253, 219, 120)
    } else if net < 2.0 * threshold {
        RGBColor(166, 217, 106)
    } else if net < 4.0 * threshold {
        RGBColor(102, 189, 99)
    } else {
        RGBColor(26, 152, 80)
    }
}

/// The break-even map of one vehicle (ours, MODEL.md §12): the net operation-cost reduction over
/// battery price × SC price (log axes), the threshold contour, and the eras' price points.
pub fn breakeven(m: &BreakEvenMap, path: &Path) -> Result<()> {
    let (nb, ns) = (m.battery_cny_kwh.len(), m.sc_cny_kwh.len());
    if nb < 2 || ns < 2 {
        return Err(anyhow!(
            "break-even map of {}: fewer than 2×2 points",
            m.label
        ));
    }
    // cell edges halfway (in log) between the grid points
    let edges = |v: &[f64]| -> Vec<f64> {
        let n = v.len();
        let mut e = Vec::with_capacity(n + 1);
        e.push(v[0] * (v[0] / v[1]).sqrt());
        for i in 0..n - 1 {
            e.push((v[i] * v[i + 1]).sqrt());
        }
        e.push(v[n - 1] * (v[n - 1] / v[n - 2]).sqrt());
        e
    };
    let (eb, es) = (edges(&m.battery_cny_kwh), edges(&m.sc_cny_kwh));
    let t = m.threshold_pct;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 760)).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "Break-even map: {} (SC {}), operation-cost reduction net of the SC over {:.0} km",
                    m.label, m.sc, m.life_km
                ),
                ("sans-serif", 18),
            )
            .margin(16)
            .x_label_area_size(45)
            .y_label_area_size(75)
            .build_cartesian_2d(
                (eb[0]..eb[nb]).log_scale(),
                (es[0]..es[ns]).log_scale(),
            )
            .map_err(pe)?;
        chart
            .configure_mesh()
            .x_desc("battery price [CNY/kWh] (DP re-solved at each)")
            .y_desc("SC price [CNY/kWh]")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(pe)?;
        for i in 0..nb {
            chart
                .draw_series((0..ns).map(|j| {
                    Rectangle::new(
                        [(eb[i], es[j]), (eb[i + 1], es[j + 1])],
                        net_colour(m.net_reduction_pct[i][j], t).filled(),
                    )
                }))
                .map_err(pe)?;
        }
        // the contour where it lies on the map, one polyline per run of such points
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for (&b, s) in m.battery_cny_kwh.iter().zip(&m.threshold_sc_cny_kwh) {
            match s {
                Some(s) if (es[0]..=es[ns]).contains(s) => {
                    if let Some(run) = runs.last_mut() {
                        run.push((b, *s));
                    }
                }
                _ => runs.push(Vec::new()),
            }
        }
        let mut labelled = false;
        for run in runs.into_iter().filter(|r| r.len() > 1) {
            let s = chart
                .draw_series(LineSeries::new(run, BLACK.stroke_width(3)))
                .map_err(pe)?;
            if !labelled {
                labelled = true;
                s.label(format!("net reduction = {t:.0} % (above: less)"))
                    .legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(3))
                    });
            }
        }
        for (name, c) in [
            ("net < 0 %".to_string(), net_colour(-1.0, t)),
            (format!("0–{t:.0} %"), net_colour(0.5 * t, t)),
            (format!("{t:.0}–{:.0} %", 2.0 * t), net_colour(1.5 * t, t)),
            (
                format!("{:.0}–{:.0} %", 2.0 * t, 4.0 * t),
                net_colour(3.0 * t, t),
            ),
            (format!("≥ {:.0} %", 4.0 * t), net_colour(5.0 * t, t)),
        ] {
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(pe)?
                .label(name)
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled()));
        }
        for e in &m.eras {
            let at = (e.battery_cny_kwh, e.sc_cny_kwh);
            chart
                .draw_series(std::iter::once(Cross::new(at, 8, BLACK.stroke_width(2))))
                .map_err(pe)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{} ({:+.1} %)", e.era, e.net_reduction_pct),
                    at,
                    TextStyle::from(("sans-serif", 14).into_font())
                        .pos(Pos::new(HPos::Left, VPos::Bottom)),
                )))
                .map_err(pe)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()
            .map_err(pe)?;
        root.present().map_err(pe)?;
    }
    write_atomic(path, svg.as_bytes())
}
