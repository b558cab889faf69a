//! SVG figures (plotters, in the one style of [`super::style`]): paper Fig. 5 (volume and mass
//! of every feasible SC candidate with the limits), Fig. 6 (capacity loss and SC cost against
//! total cells for the three initial SoC), Fig. 7 (the cycles, stand-ins labelled), Fig. 8 (DP
//! power split and SoC), Fig. 9 (DRL-BC's power split and SoC beside the DP's), Fig. 10
//! (capacity-loss trajectories per strategy) and Fig. 11 (stacked cost split per strategy). Each
//! figure is rendered into memory and written atomically.

use super::style::{self, Axis, Legend, Swatch};
use crate::config::Preset;
use crate::cycle::Cycle;
use crate::io::atomic::write_atomic;
use crate::paper;
use crate::sim::simulate::TraceRow;
use crate::sizing::sweep::ScenarioResult;
use crate::sizing::{candidate_configs, pack_physicals};
use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use std::path::Path;

pub(super) use style::pe;

/// Render a figure `height` px tall (and [`style::WIDTH_PX`] wide) with `draw`, which gets the
/// root area and the list of legend groups to append; written atomically to `path`.
pub(super) fn render(
    path: &Path,
    height: u32,
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>, &mut Vec<String>) -> Result<()>,
) -> Result<()> {
    let mut svg = String::new();
    let mut extras = Vec::new();
    {
        let root = SVGBackend::with_string(&mut svg, (style::WIDTH_PX, height)).into_drawing_area();
        draw(&root, &mut extras)?;
        root.present().map_err(pe)?;
    }
    write_atomic(path, style::finish(svg, &extras).as_bytes())
}

/// Split `area` into `rows` × `cols` equal panels, row by row.
pub(super) fn grid<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: usize,
    cols: usize,
) -> Vec<DrawingArea<DB, Shift>> {
    area.split_evenly((rows.max(1), cols.max(1)))
}

/// Paper Fig. 5: (a) volume and (b) mass of every feasible SC candidate of each vehicle
/// (MODEL.md §9), against its total cells, with the vehicle's limit (Vol_bat, 0.3·m_bat) dashed
/// where it falls within four times the largest candidate (else the caption gives it as off the
/// scale), the heaviest/biggest candidate in vermillion. One row per vehicle.
pub fn fig5(vehicles: &[&str], path: &Path) -> Result<()> {
    let rows = vehicles.len().max(1);
    render(
        path,
        style::TITLE_BAND_PX + 40 + 270 * rows as u32,
        |root, extras| {
            let body = style::titled(
                root,
                "Fig. 5 — volume and mass of the feasible SC candidates per vehicle",
            )?;
            let mut lg = Legend::new();
            lg.add(Swatch::Dot(style::GREY), "feasible candidate")
                .add(
                    Swatch::Dot(style::SERIES[1]),
                    "heaviest / biggest candidate",
                )
                .add(
                    Swatch::Line {
                        colour: style::SERIES[0],
                        width: 2,
                        dashed: true,
                    },
                    "limit: Vol_bat (volume), 0.3·m_bat (mass)",
                );
            let body = lg.above(&body, extras);
            let panels = grid(&body, rows, 2);
            for (vi, v) in vehicles.iter().enumerate() {
                let p = Preset::load(v)?;
                let phys: Vec<_> = candidate_configs(&p)
                    .into_iter()
                    .map(|c| pack_physicals(&p, c))
                    .collect();
                if phys.is_empty() {
                    return Err(anyhow!("fig5: {v} has no feasible candidate"));
                }
                let heaviest = phys
                    .iter()
                    .max_by(|a, b| a.mass_kg.total_cmp(&b.mass_kg).then(a.cells.cmp(&b.cells)))
                    .map(|h| h.sc.clone());
                let b = &phys[0];
                let limits = [
                    (
                        "volume",
                        "m³",
                        (|q: &crate::sizing::PackPhysicals| q.volume_m3) as fn(&_) -> f64,
                        p.sizing.volume_ratio_max * b.battery_volume_m3,
                    ),
                    (
                        "mass",
                        "kg",
                        |q: &crate::sizing::PackPhysicals| q.mass_kg,
                        p.sizing.mass_ratio_max * b.battery_mass_kg,
                    ),
                ];
                for (k, (what, unit, get, limit)) in limits.into_iter().enumerate() {
                    let area = &panels[2 * vi + k];
                    let top = phys.iter().map(get).fold(0.0, f64::max);
                    let shown = limit <= 4.0 * top;
                    let y_hi = if shown { top.max(limit) } else { top } * 1.05;
                    let (c0, c1) = (
                        phys.iter().map(|q| q.cells).min().unwrap_or(0) as f64,
                        phys.iter().map(|q| q.cells).max().unwrap_or(1) as f64,
                    );
                    let pad = ((c1 - c0) * 0.05).max(1.0);
                    let x = Axis::linear("total cells Ns·Np", "", c0 - pad, c1 + pad, 6, true);
                    let y = Axis::linear(&format!("SC {what}"), unit, 0.0, y_hi, 5, false);
                    let caption = if shown {
                        format!("{}: {what}", style::capitalised(v))
                    } else {
                        format!(
                            "{}: {what} (limit {:.3} {unit} off scale)",
                            style::capitalised(v),
                            limit
                        )
                    };
                    let mut chart =
                        style::chart(area, &style::panel(2 * vi + k, &caption), &x, &y)?;
                    if shown {
                        chart
                            .draw_series(DashedLineSeries::new(
                                vec![(x.lo, limit), (x.hi, limit)],
                                8,
                                5,
                                style::SERIES[0].stroke_width(2),
                            ))
                            .map_err(pe)?;
                    }
                    chart
                        .draw_series(
                            phys.iter()
                                .filter(|q| Some(&q.sc) != heaviest.as_ref())
                                .map(|q| {
                                    Circle::new((q.cells as f64, get(q)), 3, style::GREY.filled())
                                }),
                        )
                        .map_err(pe)?;
                    if let Some(h) = phys.iter().find(|q| Some(&q.sc) == heaviest.as_ref()) {
                        chart
                            .draw_series(std::iter::once(Circle::new(
                                (h.cells as f64, get(h)),
                                6,
                                style::SERIES[1].filled(),
                            )))
                            .map_err(pe)?;
                    }
                }
            }
            Ok(())
        },
    )
}

/// Paper Fig. 6 for one scenario: (a) capacity loss (each initial SoC) and (b) SC cost against
/// total cells, with the selected size and the paper's choice marked.
pub fn fig6(r: &ScenarioResult, path: &Path) -> Result<()> {
    let cands: Vec<_> = r.candidates.iter().filter(|c| c.feasible).collect();
    if cands.is_empty() {
        return Err(anyhow!("fig6 {}: no feasible candidate", r.label));
    }
    render(path, 760, |root, extras| {
        let body = style::titled(
            root,
            &format!(
                "Fig. 6 — {}: capacity loss and SC cost against SC size",
                r.label
            ),
        )?;
        let n_soc = cands[0].per_soc0.len();
        let mut lg = Legend::new();
        for q in 0..n_soc {
            lg.add(
                Swatch::Dot(style::colour(q)),
                format!("SoC_sc,0 = {:.2}", cands[0].per_soc0[q].soc_sc0),
            );
        }
        let marks = [
            (&r.selected_candidate, style::INK, "selected"),
            (&r.paper_candidate, style::SERIES[4], "paper Table 4"),
        ];
        for (c, colour, name) in &marks {
            if let Some(c) = c {
                lg.add(Swatch::Dot(*colour), format!("{name}: {} (mean)", c.sc));
            }
        }
        let body = lg.above(&body, extras);
        let (top, bottom) = body.split_vertically(body.dim_in_pixel().1 * 55 / 100);
        let (x0, x1) = style::extent(cands.iter().map(|c| c.cells as f64));
        let x = Axis::linear("total cells Ns·Np", "", x0, x1, 8, true);
        let (y0, y1) = style::extent(
            cands
                .iter()
                .flat_map(|c| c.per_soc0.iter().map(|s| s.capacity_loss_pct)),
        );
        let y = Axis::linear("capacity loss over the cycle", "%", y0, y1, 6, false);
        let caption = format!(
            "DP capacity loss (battery-only: {} %)",
            style::sig(r.battery_only.capacity_loss_pct, 3)
        );
        let mut chart = style::chart(&top, &style::panel(0, &caption), &x, &y)?;
        for q in 0..n_soc {
            let c = style::colour(q);
            chart
                .draw_series(cands.iter().map(|cd| {
                    Circle::new(
                        (cd.cells as f64, cd.per_soc0[q].capacity_loss_pct),
                        3,
                        c.filled(),
                    )
                }))
                .map_err(pe)?;
        }
        for (c, colour, _) in &marks {
            if let Some(c) = c {
                chart
                    .draw_series(std::iter::once(Circle::new(
                        (c.cells as f64, c.mean_capacity_loss_pct),
                        7,
                        colour.stroke_width(3),
                    )))
                    .map_err(pe)?;
            }
        }
        let (c0, c1) = style::extent(cands.iter().map(|c| c.sc_cost_cny));
        let y = Axis::linear("SC cost", "CNY", c0.min(0.0), c1, 5, false);
        let mut chart = style::chart(
            &bottom,
            &style::panel(1, &format!("SC initial cost, era {}", r.era)),
            &x,
            &y,
        )?;
        chart
            .draw_series(
                cands
                    .iter()
                    .map(|c| Circle::new((c.cells as f64, c.sc_cost_cny), 3, style::GREY.filled())),
            )
            .map_err(pe)?;
        Ok(())
    })
}

/// Paper Fig. 7: the speed trace of every cycle the paper's scenarios run, one panel each,
/// captioned with the paper's cycle and, where ours replaces it, "stand-in" or "synthetic"
/// (provenance: `cycles/SOURCES.md`).
pub fn fig7(path: &Path) -> Result<()> {
    let mut cycles: Vec<&paper::PaperScenario> = Vec::new();
    for s in &paper::SCENARIOS {
        if !cycles.iter().any(|c| c.cycle == s.cycle) {
            cycles.push(s);
        }
    }
    let rows = cycles.len().div_ceil(2);
    render(path, style::TITLE_BAND_PX + 250 * rows as u32, |root, _| {
        let body = style::titled(root, "Fig. 7 — the driving cycles of the six scenarios")?;
        let panels = grid(&body, rows, 2);
        for (i, (s, area)) in cycles.iter().zip(&panels).enumerate() {
            let c = Cycle::builtin(s.cycle)?;
            let mut users: Vec<String> = Vec::new();
            for x in paper::SCENARIOS.iter().filter(|x| x.cycle == s.cycle) {
                let u = style::capitalised(x.vehicle);
                if !users.contains(&u) {
                    users.push(u);
                }
            }
            // our cycle's display name; where it is not the paper's, what it replaces
            let ours = match s.cycle {
                "china_city_bus" => "China city-bus cycle",
                "chtc_ht" => "CHTC-HT",
                "mine_uphill" => "mine uphill",
                "mine_downhill" => "mine downhill",
                _ => s.paper_cycle,
            };
            let caption = if s.cycle.starts_with("mine") {
                format!(
                    "{}: {ours} (synthetic; paper: {})",
                    users.join(", "),
                    s.paper_cycle
                )
            } else if s.stand_in {
                format!(
                    "{}: {ours} (stand-in for {})",
                    users.join(", "),
                    s.paper_cycle
                )
            } else {
                format!("{}: {ours}", users.join(", "))
            };
            let t1 = c.time_s.last().copied().unwrap_or(1.0);
            let x = Axis::linear("time", "s", 0.0, t1, 6, false);
            let y = Axis::linear(
                "speed",
                "km/h",
                0.0,
                // 5 % headroom: a cycle's top speed is not drawn on the frame
                1.05 * c.speed_kmh.iter().copied().fold(1.0, f64::max),
                5,
                false,
            );
            let mut chart = style::chart(area, &style::panel(i, &caption), &x, &y)?;
            chart
                .draw_series(LineSeries::new(
                    c.time_s.iter().copied().zip(c.speed_kmh.iter().copied()),
                    style::vehicle_colour(s.vehicle).stroke_width(2),
                ))
                .map_err(pe)?;
        }
        Ok(())
    })
}

/// (t, kW) of P_d, P_bat and the SC's bus-side power of a trace, with their names.
fn power_split(trace: &[TraceRow]) -> [(&'static str, Vec<(f64, f64)>); 3] {
    let kw = |w: f64| w / 1000.0;
    [
        (
            "P_d (demand)",
            trace.iter().map(|r| (r.time_s, kw(r.p_d_w))).collect(),
        ),
        (
            "P_bat",
            trace.iter().map(|r| (r.time_s, kw(r.p_bat_w))).collect(),
        ),
        (
            "P_sc to bus (P_d − P_bat)",
            trace
                .iter()
                .map(|r| (r.time_s, kw(r.p_d_w - r.shortfall_w - r.p_bat_w)))
                .collect(),
        ),
    ]
}

/// The colour, width of the power-split lines (demand black and thin, under the others).
fn power_style(k: usize) -> (RGBColor, u32) {
    match k {
        0 => (style::GREY, 1),
        1 => (style::SERIES[0], 1),
        _ => (style::SERIES[1], 1),
    }
}

/// A line: its colour, stroke width and (t, y) points.
type Series = (RGBColor, u32, Vec<(f64, f64)>);

/// A time-series panel: the named series over [0, t1] on the time axis `x`.
fn time_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x: &Axis,
    y_name: (&str, &str),
    series: &[Series],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (y0, y1) = style::extent(series.iter().flat_map(|(_, _, s)| s.iter().map(|q| q.1)));
    let y = Axis::linear(y_name.0, y_name.1, y0, y1, 6, false);
    let mut chart = style::chart(area, caption, x, &y)?;
    for (c, w, s) in series {
        chart
            .draw_series(LineSeries::new(s.iter().copied(), c.stroke_width(*w)))
            .map_err(pe)?;
    }
    Ok(())
}

fn time_axis(trace: &[TraceRow]) -> Axis {
    let t1 = trace.last().map_or(1.0, |r| r.time_s + 1.0);
    Axis::linear("time", "s", 0.0, t1, 8, false)
}

fn power_legend() -> Legend {
    let mut lg = Legend::new();
    for (k, name) in ["P_d (demand)", "P_bat", "P_sc to bus (P_d − P_bat)"]
        .iter()
        .enumerate()
    {
        let (colour, width) = power_style(k);
        lg.add(
            Swatch::Line {
                colour,
                width,
                dashed: false,
            },
            *name,
        );
    }
    lg
}

fn power_series(trace: &[TraceRow]) -> Vec<Series> {
    power_split(trace)
        .into_iter()
        .enumerate()
        .map(|(k, (_, s))| {
            let (c, w) = power_style(k);
            (c, w, s)
        })
        .collect()
}

/// Paper Fig. 8: the DP's (a) power split (P_d, battery and SC bus-side power) and (b) SoC
/// trajectories of one re-simulated run; `title` names the scenario ("SUV CLTC-P, SC 244s1p").
pub fn fig8(trace: &[TraceRow], title: &str, path: &Path) -> Result<()> {
    if trace.is_empty() {
        return Err(anyhow!("fig8: empty trace"));
    }
    render(path, 760, |root, extras| {
        let body = style::titled(root, &format!("Fig. 8 — DP power split and SoC: {title}"))?;
        let body = power_legend().above(&body, extras);
        let x = time_axis(trace);
        let (top, bottom) = body.split_vertically(body.dim_in_pixel().1 * 55 / 100);
        time_panel(
            &top,
            &style::panel(0, "power split"),
            &x,
            ("power", "kW"),
            &power_series(trace),
        )?;
        let mut lg = Legend::new();
        lg.add(
            Swatch::Line {
                colour: style::SERIES[2],
                width: 2,
                dashed: false,
            },
            "SoC_sc",
        )
        .add(
            Swatch::Line {
                colour: style::SERIES[4],
                width: 2,
                dashed: false,
            },
            "SoC_bat",
        );
        let bottom = lg.above(&bottom, extras);
        time_panel(
            &bottom,
            &style::panel(1, "state of charge"),
            &x,
            ("SoC", ""),
            &[
                (
                    style::SERIES[2],
                    2,
                    trace.iter().map(|r| (r.time_s, r.soc_sc)).collect(),
                ),
                (
                    style::SERIES[4],
                    2,
                    trace.iter().map(|r| (r.time_s, r.soc_bat)).collect(),
                ),
            ],
        )
    })
}

/// A strategy's trace under its label, for the strategy figures; `light` draws it as a thin
/// context line (the paper's figures show battery-only, DRL-BC and DP; Rule and MPC are extra).
pub struct Labelled<'a> {
    pub label: &'a str,
    pub trace: &'a [TraceRow],
    pub light: bool,
}

/// The colour of a strategy in Figs. 9–11: the paper's three first, then the extra ones.
pub fn strategy_colour(label: &str) -> RGBColor {
    match label {
        "battery-only" | "Bat-only" => style::GREY,
        "DP" => style::INK,
        "DRL-BC" => style::SERIES[1],
        "Rule" => style::SERIES[0],
        "MPC" => style::SERIES[2],
        _ => style::SERIES[4],
    }
}

/// Paper Fig. 9 for one scenario: (a) the online strategy's (DRL-BC's) power split, (b) the
/// DP's, (c) SoC_sc of the DP, the online strategy and any other strategies given (lighter).
pub fn fig9(
    online: &Labelled<'_>,
    dp: &[TraceRow],
    soc_of: &[Labelled<'_>],
    title: &str,
    path: &Path,
) -> Result<()> {
    if online.trace.is_empty() || dp.is_empty() {
        return Err(anyhow!("fig9: empty trace"));
    }
    render(path, 1040, |root, extras| {
        let body = style::titled(
            root,
            &format!(
                "Fig. 9 — {} and DP power split and SoC_sc: {title}",
                online.label
            ),
        )?;
        let body = power_legend().above(&body, extras);
        let x = time_axis(dp);
        let h = body.dim_in_pixel().1;
        let (top, rest) = body.split_vertically(h * 32 / 100);
        let (middle, bottom) = rest.split_vertically(h * 32 / 100);
        time_panel(
            &top,
            &style::panel(0, &format!("{} power split (online)", online.label)),
            &x,
            ("power", "kW"),
            &power_series(online.trace),
        )?;
        time_panel(
            &middle,
            &style::panel(1, "DP power split (offline optimum)"),
            &x,
            ("power", "kW"),
            &power_series(dp),
        )?;
        let mut all = vec![Labelled {
            label: "DP",
            trace: dp,
            light: false,
        }];
        all.extend(soc_of.iter().map(|l| Labelled {
            label: l.label,
            trace: l.trace,
            light: l.light,
        }));
        let mut lg = Legend::new();
        let mut series = Vec::new();
        // light lines first, so the paper's strategies are drawn over them
        all.sort_by_key(|l| !l.light);
        for l in &all {
            let (c, w) = (strategy_colour(l.label), if l.light { 1 } else { 2 });
            lg.add(
                Swatch::Line {
                    colour: c,
                    width: w,
                    dashed: false,
                },
                l.label,
            );
            series.push((c, w, l.trace.iter().map(|r| (r.time_s, r.soc_sc)).collect()));
        }
        let bottom = lg.above(&bottom, extras);
        time_panel(
            &bottom,
            &style::panel(2, "SC state of charge"),
            &x,
            ("SoC_sc", ""),
            &series,
        )
    })
}

/// The legend of the strategies of Figs. 10 and 11 (paper's first, the extra ones thin).
fn strategy_legend(labels: &[(&str, bool)], line: bool) -> Legend {
    let mut lg = Legend::new();
    for (l, light) in labels {
        let c = strategy_colour(l);
        let sw = if line {
            Swatch::Line {
                colour: c,
                width: if *light { 1 } else { 2 },
                dashed: false,
            }
        } else {
            Swatch::Block(c)
        };
        lg.add(
            sw,
            format!(
                "{l}{}",
                if *light {
                    " (not in the paper's figure)"
                } else {
                    ""
                }
            ),
        );
    }
    lg
}

/// Paper Fig. 10: battery capacity loss over the cycle [%] of each strategy, one panel per
/// scenario (`panels`: title and the strategies' traces); where two of the paper's strategies'
/// curves coincide, the panel caption says so.
pub fn fig10(panels: &[(String, Vec<Labelled<'_>>)], path: &Path) -> Result<()> {
    let Some((_, first)) = panels.first() else {
        return Err(anyhow!("fig10: no scenario"));
    };
    let rows = panels.len().div_ceil(2);
    render(
        path,
        style::TITLE_BAND_PX + 40 + 300 * rows as u32,
        |root, extras| {
            let body = style::titled(
                root,
                "Fig. 10 — battery capacity loss over the cycle per strategy, SoC_sc,0 = 0.75",
            )?;
            let labels: Vec<(&str, bool)> = first.iter().map(|l| (l.label, l.light)).collect();
            let body = strategy_legend(&labels, true).above(&body, extras);
            let areas = grid(&body, rows, 2);
            for (i, ((title, series), area)) in panels.iter().zip(&areas).enumerate() {
                let lines: Vec<(&Labelled, Vec<(f64, f64)>)> = series
                    .iter()
                    .map(|l| {
                        let mut q = 0.0;
                        let pts = l
                            .trace
                            .iter()
                            .map(|r| {
                                q += r.dq_loss * 100.0;
                                (r.time_s + 1.0, q)
                            })
                            .collect();
                        (l, pts)
                    })
                    .collect();
                let t1 = lines
                    .iter()
                    .flat_map(|(_, p)| p.last().map(|q| q.0))
                    .fold(1.0, f64::max);
                let (_, y1) = style::extent(lines.iter().flat_map(|(_, p)| p.iter().map(|q| q.1)));
                let x = Axis::linear("time", "s", 0.0, t1, 5, false);
                let y = Axis::linear("capacity loss", "%", 0.0, y1, 5, false);
                // the paper's strategies whose curves coincide (one hides the other)
                let main: Vec<&(&Labelled, Vec<(f64, f64)>)> =
                    lines.iter().filter(|(l, _)| !l.light).collect();
                let mut same = Vec::new();
                for a in 0..main.len() {
                    for b in a + 1..main.len() {
                        let ya: Vec<f64> = main[a].1.iter().map(|q| q.1).collect();
                        let yb: Vec<f64> = main[b].1.iter().map(|q| q.1).collect();
                        if style::coincide(&ya, &yb, 0.01) {
                            same.push(format!("{} = {}", main[a].0.label, main[b].0.label));
                        }
                    }
                }
                let caption = if same.is_empty() {
                    title.clone()
                } else {
                    format!("{title} ({} coincide)", same.join(", "))
                };
                let mut chart = style::chart(area, &style::panel(i, &caption), &x, &y)?;
                let mut order: Vec<&(&Labelled, Vec<(f64, f64)>)> = lines.iter().collect();
                order.sort_by_key(|(l, _)| !l.light);
                for (l, pts) in order {
                    let c = strategy_colour(l.label);
                    chart
                        .draw_series(LineSeries::new(
                            pts.iter().copied(),
                            c.stroke_width(if l.light { 1 } else { 2 }),
                        ))
                        .map_err(pe)?;
                }
            }
            Ok(())
        },
    )
}

/// One stacked bar of Fig. 11: a strategy's operation cost split [CNY/100 km].
pub struct CostBar {
    pub label: String,
    pub traction: f64,
    pub loss: f64,
    pub degradation: f64,
}

/// Paper Fig. 11: the operation cost of each strategy stacked as traction + loss + degradation,
/// one panel per scenario, the total over each bar.
pub fn fig11(panels: &[(String, Vec<CostBar>)], path: &Path) -> Result<()> {
    if panels.is_empty() || panels.iter().any(|(_, b)| b.is_empty()) {
        return Err(anyhow!("fig11: no bars"));
    }
    let rows = panels.len().div_ceil(2);
    let parts: [(&str, RGBColor); 3] = [
        ("traction (electricity)", style::SERIES[0]),
        ("losses", style::SERIES[3]),
        ("battery degradation", style::SERIES[1]),
    ];
    render(
        path,
        style::TITLE_BAND_PX + 40 + 300 * rows as u32,
        |root, extras| {
            let body = style::titled(
                root,
                "Fig. 11 — operation cost split per strategy, SoC_sc,0 = 0.75",
            )?;
            let mut lg = Legend::new();
            for (name, c) in parts {
                lg.add(Swatch::Block(c), name);
            }
            let body = lg.above(&body, extras);
            let areas = grid(&body, rows, 2);
            for (pi, ((title, bars), area)) in panels.iter().zip(&areas).enumerate() {
                let top = bars
                    .iter()
                    .map(|b| b.traction.max(0.0) + b.loss.max(0.0) + b.degradation.max(0.0))
                    .fold(0.0, f64::max)
                    * 1.15;
                let names: Vec<String> = bars.iter().map(|b| b.label.clone()).collect();
                let x = Axis::categories(&names);
                let y = Axis::linear("operation cost", "CNY/100 km", 0.0, top.max(1e-9), 5, false);
                let mut chart = style::chart(area, &style::panel(pi, title), &x, &y)?;
                for (k, (_, colour)) in parts.iter().enumerate() {
                    let rects = bars.iter().enumerate().map(|(i, b)| {
                        let vals = [b.traction, b.loss, b.degradation];
                        let y0: f64 = vals[..k].iter().map(|v| v.max(0.0)).sum();
                        let y1 = y0 + vals[k].max(0.0);
                        Rectangle::new(
                            [(i as f64 + 0.2, y0), (i as f64 + 0.8, y1)],
                            colour.filled(),
                        )
                    });
                    chart.draw_series(rects).map_err(pe)?;
                }
                let total_decimals = 2;
                chart
                    .draw_series(bars.iter().enumerate().map(|(i, b)| {
                        let total = b.traction + b.loss + b.degradation;
                        Text::new(
                            format!("{total:.total_decimals$}"),
                            (i as f64 + 0.5, total.max(0.0)),
                            style::font_at(style::NOTE_PX, HPos::Center, VPos::Bottom),
                        )
                    }))
                    .map_err(pe)?;
            }
            Ok(())
        },
    )
}
