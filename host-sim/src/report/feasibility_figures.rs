//! SVG figures of the feasibility analysis (MODEL.md §12–§13), in the one style of
//! [`super::style`]: paper Fig. 12 (radar of the five scores per era, one polygon per vehicle),
//! Fig. 13 (SC cost / battery asset value against operation-cost reduction, bubble area ∝
//! battery asset value, the commercial threshold; the eras stacked on one shared x axis),
//! Fig. 14 (f_c against degradation and cost reduction, the Truck's cycles connected) and the
//! break-even map of one vehicle (ours). Labels are placed where they overlap no other label
//! and no mark ([`Placer`]).

use super::figures::{pe, render};
use super::style::{self, Axis, Legend, Swatch};
use crate::feasibility::scores::Dimension;
use crate::feasibility::{BreakEvenMap, Row};
use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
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

/// A pixel box (x0, y0, x1, y1).
type PxBox = (f64, f64, f64, f64);

fn intersects(a: PxBox, b: PxBox) -> bool {
    a.0 < b.2 && b.0 < a.2 && a.1 < b.3 && b.1 < a.3
}

/// Greedy label placement in pixels: each label tries positions around its mark (right, left,
/// above, below, then further out) and takes the first inside the plot that overlaps no label
/// placed before and no registered mark; a label set off from its mark gets a leader line.
struct Placer {
    bounds: PxBox,
    taken: Vec<PxBox>,
}

impl Placer {
    fn new(bounds: PxBox) -> Placer {
        Placer {
            bounds,
            taken: Vec::new(),
        }
    }

    /// A mark (a bubble or a dot) at `(x, y)` of radius `r` labels must keep clear of.
    fn mark(&mut self, (x, y): (f64, f64), r: f64) {
        self.taken.push((x - r, y - r, x + r, y + r));
    }

    /// Draw `text` for the mark at `(x, y)` (radius `r`) on `root`.
    fn label<DB: DrawingBackend>(
        &mut self,
        root: &DrawingArea<DB, Shift>,
        (x, y): (f64, f64),
        r: f64,
        text: &str,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let px = style::NOTE_PX;
        let (w, h) = (style::text_width(text, px), 1.3 * px);
        let gap = r + 4.0;
        // (box left, box top, how the text is anchored): right of, left of, above, below the
        // mark, then further up and down on either side
        #[derive(Clone, Copy, PartialEq)]
        enum Side {
            Right,
            Left,
            Centre,
        }
        let mut tries: Vec<(f64, f64, Side)> = vec![
            (x + gap, y - 0.5 * h, Side::Right),
            (x - gap - w, y - 0.5 * h, Side::Left),
            (x - 0.5 * w, y - gap - h, Side::Centre),
            (x - 0.5 * w, y + gap, Side::Centre),
        ];
        for step in 1..=8 {
            let d = step as f64 * (h + 2.0);
            tries.extend([
                (x + gap, y - 0.5 * h - d, Side::Right),
                (x + gap, y - 0.5 * h + d, Side::Right),
                (x - gap - w, y - 0.5 * h - d, Side::Left),
                (x - gap - w, y - 0.5 * h + d, Side::Left),
            ]);
        }
        let bounds = self.bounds;
        let fits =
            |b: PxBox| b.0 >= bounds.0 && b.2 <= bounds.2 && b.1 >= bounds.1 && b.3 <= bounds.3;
        let (chosen, side) = tries
            .iter()
            .map(|&(x0, y0, side)| ((x0, y0, x0 + w, y0 + h), side))
            .find(|(b, _)| fits(*b) && !self.taken.iter().any(|t| intersects(*t, *b)))
            .unwrap_or((
                (tries[0].0, tries[0].1, tries[0].0 + w, tries[0].1 + h),
                Side::Right,
            ));
        self.taken.push(chosen);
        let cy = 0.5 * (chosen.1 + chosen.3);
        // the text's anchor: a label left of its mark ends at the box's right edge (the width
        // estimate is generous), so a leader line meets the text
        let (tx, hpos) = match side {
            Side::Right => (chosen.0, HPos::Left),
            Side::Left => (chosen.2, HPos::Right),
            Side::Centre => (0.5 * (chosen.0 + chosen.2), HPos::Center),
        };
        if side != Side::Centre && (cy - y).abs() > h {
            let end_x = if side == Side::Right {
                tx - 2.0
            } else {
                tx + 2.0
            };
            root.draw(&PathElement::new(
                vec![(x as i32, y as i32), (end_x as i32, cy as i32)],
                style::GREY.stroke_width(1),
            ))
            .map_err(pe)?;
        }
        root.draw(&Text::new(
            text.to_string(),
            (tx as i32, cy as i32),
            style::font_at(px, hpos, VPos::Center),
        ))
        .map_err(pe)
    }

    /// A horizontal line at pixel row `y` (a threshold) labels must not cross.
    fn line(&mut self, y: f64) {
        self.taken
            .push((self.bounds.0, y - 2.0, self.bounds.2, y + 2.0));
    }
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

/// Paper Fig. 12: one radar per era of the five §12 scores (rings every 20 points, labelled),
/// one outline per vehicle (its first scenario, as the paper shows the Truck on CHTC-D only),
/// each era's radar beside its list of verdicts; eras stacked.
pub fn fig12(rows: &[Row], path: &Path) -> Result<()> {
    let eras = eras(rows);
    if eras.is_empty() {
        return Err(anyhow!("fig12: no rows"));
    }
    let n = Dimension::ALL.len();
    let row_px = 430;
    render(
        path,
        style::TITLE_BAND_PX + row_px * eras.len() as u32,
        |root, extras| {
            let body = style::titled(
                root,
                "Fig. 12 — feasibility scores per era (100 = most favourable)",
            )?;
            let panels = body.split_evenly((eras.len(), 1));
            for (ei, (era, area)) in eras.iter().zip(&panels).enumerate() {
                let (radar, list) = area.split_horizontally(560);
                let (bx, by) = radar.get_base_pixel();
                let (cx, cy, rad) = (f64::from(bx) + 280.0, f64::from(by) + 220.0, 140.0);
                // screen direction of axis k (the first up, clockwise)
                let dir = |k: usize| {
                    let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                    (a.sin(), -a.cos())
                };
                let at = |k: usize, s: f64| {
                    let (dx, dy) = dir(k);
                    (
                        (cx + dx * rad * s / 100.0) as i32,
                        (cy + dy * rad * s / 100.0) as i32,
                    )
                };
                root.draw(&Text::new(
                    style::panel(ei, &format!("era {era}")),
                    (f64::from(bx) as i32 + 12, f64::from(by) as i32 + 14),
                    style::font_at(style::PANEL_PX, HPos::Left, VPos::Center),
                ))
                .map_err(pe)?;
                for ring in [20.0, 40.0, 60.0, 80.0, 100.0] {
                    let mut pts: Vec<(i32, i32)> = (0..n).map(|k| at(k, ring)).collect();
                    pts.push(pts[0]);
                    root.draw(&PathElement::new(pts, style::LIGHT_GREY.stroke_width(1)))
                        .map_err(pe)?;
                    let (x, y) = at(0, ring);
                    root.draw(&Text::new(
                        format!("{ring:.0}"),
                        (x + 4, y),
                        style::font_at(12.0, HPos::Left, VPos::Center),
                    ))
                    .map_err(pe)?;
                }
                for (k, d) in Dimension::ALL.iter().enumerate() {
                    root.draw(&PathElement::new(
                        vec![at(k, 0.0), at(k, 100.0)],
                        style::LIGHT_GREY.stroke_width(1),
                    ))
                    .map_err(pe)?;
                    let (dx, dy) = dir(k);
                    let (ax, ay) = (cx + dx * (rad + 14.0), cy + dy * (rad + 14.0));
                    let h = if dx > 0.2 {
                        HPos::Left
                    } else if dx < -0.2 {
                        HPos::Right
                    } else {
                        HPos::Center
                    };
                    let label = d.label();
                    let (a, b) = label.rsplit_once(' ').unwrap_or((label, ""));
                    let lines = if b.is_empty() { vec![a] } else { vec![a, b] };
                    let lh = 17.0;
                    let y0 = if dy < -0.5 {
                        ay - lh * (lines.len() as f64 - 0.5)
                    } else if dy > 0.5 {
                        ay + 0.5 * lh
                    } else {
                        ay - 0.5 * lh * (lines.len() as f64 - 1.0)
                    };
                    for (i, line) in lines.iter().enumerate() {
                        root.draw(&Text::new(
                            line.to_string(),
                            (ax as i32, (y0 + lh * i as f64) as i32),
                            style::font_at(style::TICK_PX, h, VPos::Center),
                        ))
                        .map_err(pe)?;
                    }
                }
                let mut seen: Vec<&str> = Vec::new();
                let mut lg = Legend::new();
                for r in rows.iter().filter(|r| &r.era == era) {
                    if seen.contains(&r.vehicle.as_str()) {
                        continue;
                    }
                    seen.push(&r.vehicle);
                    let c = style::vehicle_colour(&r.vehicle);
                    let pts: Vec<(i32, i32)> = Dimension::ALL
                        .iter()
                        .enumerate()
                        .map(|(k, &d)| at(k, score(r, d).clamp(0.0, 100.0)))
                        .collect();
                    root.draw(&Polygon::new(pts.clone(), c.mix(0.06)))
                        .map_err(pe)?;
                    let mut ring = pts.clone();
                    ring.push(ring[0]);
                    root.draw(&PathElement::new(ring, c.stroke_width(2)))
                        .map_err(pe)?;
                    for p in pts {
                        root.draw(&Circle::new(p, 3, c.filled())).map_err(pe)?;
                    }
                    lg.add(
                        Swatch::Line {
                            colour: c,
                            width: 3,
                            dashed: false,
                        },
                        format!(
                            "{} ({}): {}, mean {:.0}",
                            r.label,
                            r.sc,
                            r.verdict.label(),
                            r.score_mean
                        ),
                    );
                }
                let (lx, ly) = list.get_base_pixel();
                let (lw, _) = list.dim_in_pixel();
                extras.push(lg.svg((lx, ly + 60), lw));
            }
            Ok(())
        },
    )
}

/// Paper Fig. 13: per era (stacked, one shared log x axis so the eras' shift shows), SC initial
/// cost / battery asset value against the operation-cost reduction of every scenario, bubble area
/// ∝ battery asset value (one scale for all eras), the commercial threshold dashed; scenarios
/// whose bubbles coincide are named in the panel caption.
pub fn fig13(rows: &[Row], threshold_pct: f64, path: &Path) -> Result<()> {
    let eras = eras(rows);
    if eras.is_empty() {
        return Err(anyhow!("fig13: no rows"));
    }
    let max_asset = rows.iter().map(|r| r.battery_asset_cny).fold(0.0, f64::max);
    let radius = |asset: f64| 5.0 + 25.0 * (asset / max_asset.max(1e-300)).sqrt();
    let panel_px = 330u32;
    // the plot's size in pixels, to keep every bubble inside the axes
    let (plot_w, plot_h) = (
        f64::from(style::WIDTH_PX) - 110.0,
        f64::from(panel_px) - 90.0,
    );
    let xs: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r.sc_cost_ratio_pct.max(1e-6), radius(r.battery_asset_cny)))
        .collect();
    let (mut lx0, mut lx1) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (x, _)| {
            (a.min(x.log10()), b.max(x.log10()))
        });
    for _ in 0..3 {
        let dpp = (lx1 - lx0).max(0.1) / plot_w;
        lx0 = xs
            .iter()
            .map(|(x, r)| x.log10() - r * dpp)
            .fold(lx0, f64::min);
        // room on the right for the labels
        lx1 = xs
            .iter()
            .map(|(x, r)| x.log10() + (r + 150.0) * dpp)
            .fold(lx1, f64::max);
    }
    let x = Axis::log(
        "SC initial cost / battery asset value",
        "%",
        10f64.powf(lx0),
        10f64.powf(lx1),
    );
    let ys: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r.cost_reduction_pct, radius(r.battery_asset_cny)))
        .collect();
    let (mut y0, mut y1) = (
        ys.iter().map(|q| q.0).fold(0.0, f64::min),
        ys.iter().map(|q| q.0).fold(threshold_pct, f64::max),
    );
    let mut y = Axis::linear("operation-cost reduction", "%", y0, y1, 6, false);
    for _ in 0..3 {
        let upp = (y.hi - y.lo) / plot_h;
        y0 = ys
            .iter()
            .map(|(v, r)| v - (r + 2.0) * upp)
            .fold(y0, f64::min);
        y1 = ys
            .iter()
            .map(|(v, r)| v + (r + 2.0) * upp)
            .fold(y1, f64::max);
        y = Axis::linear("operation-cost reduction", "%", y0, y1, 6, false);
    }
    render(
        path,
        style::TITLE_BAND_PX + 34 + panel_px * eras.len() as u32,
        |root, extras| {
            let body = style::titled(
                root,
                "Fig. 13 — SC cost share against operation-cost reduction per era",
            )?;
            let mut lg = Legend::new();
            lg.vehicles(|v| rows.iter().any(|r| r.vehicle == v));
            lg.add(
                Swatch::Line {
                    colour: style::SERIES[1],
                    width: 2,
                    dashed: true,
                },
                format!("{threshold_pct:.0} % commercial threshold"),
            );
            lg.add(
                Swatch::Dot(style::LIGHT_GREY),
                "bubble area ∝ battery asset value",
            );
            let body = lg.above(&body, extras);
            let panels = body.split_evenly((eras.len(), 1));
            for (ei, (era, area)) in eras.iter().zip(&panels).enumerate() {
                let here: Vec<&Row> = rows.iter().filter(|r| &r.era == era).collect();
                let mut same = Vec::new();
                for (i, a) in here.iter().enumerate() {
                    for b in &here[i + 1..] {
                        let close = (a.sc_cost_ratio_pct / b.sc_cost_ratio_pct).ln().abs() < 0.02
                            && (a.cost_reduction_pct - b.cost_reduction_pct).abs()
                                < 0.03 * (y.hi - y.lo);
                        if close {
                            same.push(format!("{} ≈ {}", a.label, b.label));
                        }
                    }
                }
                let caption = if same.is_empty() {
                    format!("era {era}")
                } else {
                    format!("era {era} (bubbles coincide: {})", same.join(", "))
                };
                let mut chart = style::chart_logx(area, &style::panel(ei, &caption), &x, &y)?;
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(x.lo, threshold_pct), (x.hi, threshold_pct)],
                        8,
                        5,
                        style::SERIES[1].stroke_width(2),
                    ))
                    .map_err(pe)?;
                let (xr, yr) = chart.plotting_area().get_pixel_range();
                let mut placer = Placer::new((
                    f64::from(xr.start),
                    f64::from(yr.start),
                    f64::from(xr.end),
                    f64::from(yr.end),
                ));
                placer.line(f64::from(chart.backend_coord(&(x.lo, threshold_pct)).1));
                let mut order = here.clone();
                order.sort_by(|a, b| b.battery_asset_cny.total_cmp(&a.battery_asset_cny));
                let mut placed = Vec::new();
                for r in &order {
                    let c = style::vehicle_colour(&r.vehicle);
                    let at = (r.sc_cost_ratio_pct.max(1e-6), r.cost_reduction_pct);
                    let rad = radius(r.battery_asset_cny);
                    chart
                        .draw_series(std::iter::once(Circle::new(
                            at,
                            rad as i32,
                            c.mix(0.3).filled(),
                        )))
                        .map_err(pe)?;
                    chart
                        .draw_series(std::iter::once(Circle::new(
                            at,
                            rad as i32,
                            c.stroke_width(2),
                        )))
                        .map_err(pe)?;
                    let (px, py) = chart.backend_coord(&at);
                    placer.mark((f64::from(px), f64::from(py)), rad);
                    placed.push(((f64::from(px), f64::from(py)), rad, r));
                }
                // labels of the small bubbles first (they have the least room)
                placed.sort_by(|a, b| a.1.total_cmp(&b.1));
                for (at, rad, r) in placed {
                    placer.label(
                        root,
                        at,
                        rad,
                        &format!("{} ({:.0}k CNY)", r.label, r.battery_asset_cny / 1e3),
                    )?;
                }
            }
            Ok(())
        },
    )
}

/// Paper Fig. 14: f_c of every scenario against (a) its degradation reduction and (b) its
/// operation-cost reduction, in one era; the Truck's scenarios connected in order of f_c.
pub fn fig14(rows: &[Row], era: &str, path: &Path) -> Result<()> {
    let here: Vec<&Row> = rows.iter().filter(|r| r.era == era).collect();
    if here.is_empty() {
        return Err(anyhow!("fig14: no rows in era {era}"));
    }
    let (f_lo, f_hi) = here
        .iter()
        .map(|r| r.f_c_mhz)
        .fold((f64::INFINITY, 0.0_f64), |(a, b), v| (a.min(v), b.max(v)));
    // room on the right for the labels
    let x = Axis::log(
        "load spectral centroid f_c",
        "mHz (log)",
        f_lo / 1.4,
        f_hi * 4.0,
    );
    render(path, style::TITLE_BAND_PX + 34 + 2 * 330, |root, extras| {
        let body = style::titled(
            root,
            &format!("Fig. 14 — load spectral centroid f_c and HESS benefit, era {era}"),
        )?;
        let mut lg = Legend::new();
        lg.vehicles(|v| here.iter().any(|r| r.vehicle == v));
        lg.add(
            Swatch::Line {
                colour: style::vehicle_colour("truck"),
                width: 2,
                dashed: false,
            },
            "the Truck's cycles connected",
        );
        let body = lg.above(&body, extras);
        let panels = body.split_evenly((2, 1));
        for (i, (area, (name, get))) in panels
            .iter()
            .zip([
                (
                    "battery degradation reduction",
                    (|r: &Row| r.degradation_reduction_pct) as fn(&Row) -> f64,
                ),
                ("operation-cost reduction", |r: &Row| r.cost_reduction_pct),
            ])
            .enumerate()
        {
            let (y0, y1) = style::extent(here.iter().map(|r| get(r)).chain([0.0]));
            let y = Axis::linear(name, "%", y0, y1, 5, false);
            let mut chart = style::chart_logx(area, &style::panel(i, name), &x, &y)?;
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
                        style::vehicle_colour("truck").stroke_width(2),
                    ))
                    .map_err(pe)?;
            }
            let (xr, yr) = chart.plotting_area().get_pixel_range();
            let mut placer = Placer::new((
                f64::from(xr.start),
                f64::from(yr.start),
                f64::from(xr.end),
                f64::from(yr.end),
            ));
            let mut pts = Vec::new();
            for r in &here {
                let at = (r.f_c_mhz, get(r));
                chart
                    .draw_series(std::iter::once(Circle::new(
                        at,
                        6,
                        style::vehicle_colour(&r.vehicle).filled(),
                    )))
                    .map_err(pe)?;
                let (px, py) = chart.backend_coord(&at);
                placer.mark((f64::from(px), f64::from(py)), 6.0);
                pts.push(((f64::from(px), f64::from(py)), r));
            }
            for (at, r) in pts {
                placer.label(
                    root,
                    at,
                    6.0,
                    &format!("{} ({:.1} mHz)", r.label, r.f_c_mhz),
                )?;
            }
        }
        Ok(())
    })
}

/// The colour of a net reduction on the break-even map: vermillion below 0, then a sequential
/// blue scale (light: below the threshold, dark: four times it and more) — readable with every
/// common colour vision deficiency.
fn net_colour(net: f64, threshold: f64) -> RGBColor {
    if net < 0.0 {
        RGBColor(230, 140, 100)
    } else if net < threshold {
        RGBColor(222, 235, 247)
    } else if net < 2.0 * threshold {
        RGBColor(158, 202, 225)
    } else if net < 4.0 * threshold {
        RGBColor(66, 146, 198)
    } else {
        RGBColor(8, 81, 156)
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
    render(path, 760, |root, extras| {
        let body = style::titled(
            root,
            &format!(
                "Break-even map (ours) — {} (SC {}): net operation-cost reduction over {} km",
                m.label,
                m.sc,
                style::thousands(m.life_km)
            ),
        )?;
        let mut lg = Legend::new();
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
            lg.add(Swatch::Block(c), name);
        }
        lg.add(
            Swatch::Line {
                colour: style::INK,
                width: 3,
                dashed: false,
            },
            format!("net reduction = {t:.0} % (above: less)"),
        );
        lg.add(Swatch::Dot(style::INK), "the eras' prices");
        let body = lg.above(&body, extras);
        let x = Axis::log(
            "battery price (DP re-solved at each)",
            "CNY/kWh",
            eb[0],
            eb[nb],
        );
        let y = Axis::log("SC price", "CNY/kWh", es[0], es[ns]);
        let mut chart = style::chart_loglog(&body, "", &x, &y)?;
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
        for run in runs.into_iter().filter(|r| r.len() > 1) {
            chart
                .draw_series(LineSeries::new(run, style::INK.stroke_width(3)))
                .map_err(pe)?;
        }
        let (xr, yr) = chart.plotting_area().get_pixel_range();
        let mut placer = Placer::new((
            f64::from(xr.start),
            f64::from(yr.start),
            f64::from(xr.end),
            f64::from(yr.end),
        ));
        let mut pts = Vec::new();
        for e in &m.eras {
            let at = (e.battery_cny_kwh, e.sc_cny_kwh);
            chart
                .draw_series(std::iter::once(Circle::new(at, 6, style::INK.filled())))
                .map_err(pe)?;
            let (px, py) = chart.backend_coord(&at);
            placer.mark((f64::from(px), f64::from(py)), 6.0);
            pts.push(((f64::from(px), f64::from(py)), e));
        }
        for (at, e) in pts {
            placer.label(
                root,
                at,
                6.0,
                &format!("{} ({:+.1} %)", e.era, e.net_reduction_pct),
            )?;
        }
        Ok(())
    })
}
