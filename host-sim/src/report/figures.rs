//! SVG figures (plotters): paper Fig. 5 (the SC candidates of each vehicle on the Ns × Np grid
//! with the mass and volume limits), Fig. 6 (capacity
//! loss and SC cost against total cells for the three initial SoC), Fig. 8 (DP power split and
//! SoC trajectories), Fig. 9 (an online strategy's power split and SoC beside the DP's), Fig. 10
//! (capacity-loss trajectories per strategy) and Fig. 11 (stacked cost split per strategy). Each
//! figure is rendered into memory and written atomically.

use crate::config::Preset;
use crate::io::atomic::write_atomic;
use crate::sim::simulate::TraceRow;
use crate::sizing::sweep::ScenarioResult;
use crate::sizing::{candidate_configs, np_limits, ns_range, pack_physicals};
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

pub(super) fn pe<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plotting: {e:?}")
}

pub(super) const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// (min, max) padded by 5 % (and never empty).
pub(super) fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = vals
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(hi.abs() * 1e-3).max(1e-12);
    (lo - pad, hi + pad)
}

/// Paper Fig. 5: the feasible SC candidates of each vehicle, one panel per vehicle over the
/// Ns × Np grid, with the limits of MODEL.md §9 drawn — the series range [Ns,min, Ns,max] and the
/// mass and volume limits on Np ([`np_limits`]) — and the heaviest candidate marked in red.
pub fn fig5(vehicles: &[&str], path: &Path) -> Result<()> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 900)).into_drawing_area();
        let cols = vehicles.len().clamp(1, 2);
        let panels = titled_grid(
            &root,
            "Fig. 5: feasible SC candidates (Ns, Np) per vehicle, limits of MODEL.md §9; heaviest in red",
            vehicles.len().div_ceil(cols),
            cols,
        )?;
        for (v, area) in vehicles.iter().zip(&panels) {
            let p = Preset::load(v)?;
            let cands = candidate_configs(&p);
            let (ns_lo, ns_hi) = ns_range(&p);
            let heaviest = cands.iter().copied().max_by(|a, b| {
                let (ma, mb) = (
                    pack_physicals(&p, *a).mass_kg,
                    pack_physicals(&p, *b).mass_kg,
                );
                ma.total_cmp(&mb).then(a.cells().cmp(&b.cells()))
            });
            let pad = ((ns_hi - ns_lo) as f64 * 0.15).max(2.0);
            let (x0, x1) = (ns_lo as f64 - pad, ns_hi as f64 + pad);
            let np_top = cands.iter().map(|c| c.np).max().unwrap_or(1) as f64;
            let y1 = (np_top * 1.6).max(np_top + 1.5);
            let mut chart = ChartBuilder::on(area)
                .caption(
                    match heaviest {
                        Some(h) => format!(
                            "{v}: {} candidates, heaviest {h} ({:.0} kg)",
                            cands.len(),
                            pack_physicals(&p, h).mass_kg
                        ),
                        None => format!("{v}: no feasible candidate"),
                    },
                    ("sans-serif", 16),
                )
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(50)
                .build_cartesian_2d(x0..x1, 0.0..y1)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .x_desc("series cells Ns")
                .y_desc("parallel strings Np")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_label_formatter(&|v| format!("{v:.0}"))
                .draw()
                .map_err(pe)?;
            let curve = |which: usize| -> Vec<(f64, f64)> {
                (0..=200)
                    .map(|i| x0 + (x1 - x0) * i as f64 / 200.0)
                    .map(|ns| {
                        let (m, vol) = np_limits(&p, ns);
                        (ns, (if which == 0 { m } else { vol }).min(y1))
                    })
                    .collect()
            };
            for (which, colour, name) in [
                (0, PALETTE[0], "mass limit 0.3·m_bat"),
                (1, PALETTE[2], "volume limit Vol_bat"),
            ] {
                chart
                    .draw_series(LineSeries::new(curve(which), colour.stroke_width(2)))
                    .map_err(pe)?
                    .label(name)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                    });
            }
            let grey = RGBColor(120, 120, 120);
            chart
                .draw_series([ns_lo, ns_hi].map(|ns| {
                    PathElement::new(
                        vec![(ns as f64, 0.0), (ns as f64, y1)],
                        grey.stroke_width(1),
                    )
                }))
                .map_err(pe)?
                .label(format!("series range Ns {ns_lo}–{ns_hi} (converter ratio)"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], grey.stroke_width(1))
                });
            chart
                .draw_series(
                    cands
                        .iter()
                        .filter(|c| Some(**c) != heaviest)
                        .map(|c| Circle::new((c.ns as f64, c.np as f64), 2, BLACK.filled())),
                )
                .map_err(pe)?
                .label("feasible candidate")
                .legend(|(x, y)| Circle::new((x, y), 3, BLACK.filled()));
            if let Some(h) = heaviest {
                chart
                    .draw_series(std::iter::once(Circle::new(
                        (h.ns as f64, h.np as f64),
                        5,
                        RED.filled(),
                    )))
                    .map_err(pe)?
                    .label(format!("heaviest: {h}"))
                    .legend(|(x, y)| Circle::new((x, y), 4, RED.filled()));
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()
                .map_err(pe)?;
        }
        root.present().map_err(pe)?;
    }
    write_atomic(path, svg.as_bytes())
}

/// Paper Fig. 6 for one scenario: capacity loss (each initial SoC) and SC cost against total cells,
/// with the selected size and the paper's choice marked.
pub fn fig6(r: &ScenarioResult, path: &Path) -> Result<()> {
    let cands: Vec<_> = r.candidates.iter().filter(|c| c.feasible).collect();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 800)).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let (top, bottom) = root.split_vertically(430);
        let (x0, x1) = range(cands.iter().map(|c| c.cells as f64));
        let (y0, y1) = range(
            cands
                .iter()
                .flat_map(|c| c.per_soc0.iter().map(|s| s.capacity_loss_pct)),
        );
        let mut chart = ChartBuilder::on(&top)
            .caption(
                format!(
                    "Fig. 6: {} — DP capacity loss vs SC size (battery-only {:.3e} %)",
                    r.label, r.battery_only.capacity_loss_pct
                ),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(pe)?;
        chart
            .configure_mesh()
            .x_desc("total cells Ns·Np")
            .y_desc("capacity loss over the cycle [%]")
            .y_label_formatter(&|v| format!("{v:.2e}"))
            .draw()
            .map_err(pe)?;
        let n_soc = cands.first().map_or(0, |c| c.per_soc0.len());
        for q in 0..n_soc {
            let c = PALETTE[q % PALETTE.len()];
            let soc0 = cands[0].per_soc0[q].soc_sc0;
            chart
                .draw_series(cands.iter().map(|cd| {
                    Circle::new(
                        (cd.cells as f64, cd.per_soc0[q].capacity_loss_pct),
                        2,
                        c.filled(),
                    )
                }))
                .map_err(pe)?
                .label(format!("SoC_sc,0 = {soc0:.2}"))
                .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
        }
        for (which, colour, name) in [
            (&r.selected_candidate, BLACK, "selected"),
            (&r.paper_candidate, RED, "paper Table 4"),
        ] {
            if let Some(c) = which {
                chart
                    .draw_series(std::iter::once(Cross::new(
                        (c.cells as f64, c.mean_capacity_loss_pct),
                        8,
                        colour.stroke_width(2),
                    )))
                    .map_err(pe)?
                    .label(format!("{name}: {} (mean over SoC_sc,0)", c.sc))
                    .legend(move |(x, y)| Cross::new((x, y), 5, colour.stroke_width(2)));
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(pe)?;
        let (c0, c1) = range(cands.iter().map(|c| c.sc_cost_cny));
        let mut chart = ChartBuilder::on(&bottom)
            .caption(
                format!("SC initial cost, era {}", r.era),
                ("sans-serif", 16),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, c0..c1)
            .map_err(pe)?;
        chart
            .configure_mesh()
            .x_desc("total cells Ns·Np")
            .y_desc("SC cost [CNY]")
            .draw()
            .map_err(pe)?;
        chart
            .draw_series(
                cands
                    .iter()
                    .map(|c| Circle::new((c.cells as f64, c.sc_cost_cny), 2, PALETTE[3].filled())),
            )
            .map_err(pe)?;
        root.present().map_err(pe)?;
    }
    write_atomic(path, svg.as_bytes())
}

/// Paper Fig. 8: the DP's power split (P_d, battery and SC bus-side power) and the SoC
/// trajectories of one re-simulated run.
pub fn fig8(trace: &[TraceRow], title: &str, path: &Path) -> Result<()> {
    if trace.is_empty() {
        return Err(anyhow!("fig8: empty trace"));
    }
    let t1 = trace.last().map_or(1.0, |r| r.time_s + 1.0);
    let kw = |w: f64| w / 1000.0;
    let series: [(&str, Vec<(f64, f64)>); 3] = [
        (
            "P_d",
            trace.iter().map(|r| (r.time_s, kw(r.p_d_w))).collect(),
        ),
        (
            "P_bat",
            trace.iter().map(|r| (r.time_s, kw(r.p_bat_w))).collect(),
        ),
        (
            "SC to bus (P_d − P_bat)",
            trace
                .iter()
                .map(|r| (r.time_s, kw(r.p_d_w - r.shortfall_w - r.p_bat_w)))
                .collect(),
        ),
    ];
    let soc: [(&str, Vec<(f64, f64)>); 2] = [
        (
            "SoC_sc",
            trace.iter().map(|r| (r.time_s, r.soc_sc)).collect(),
        ),
        (
            "SoC_bat",
            trace.iter().map(|r| (r.time_s, r.soc_bat)).collect(),
        ),
    ];
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1200, 800)).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let (top, bottom) = root.split_vertically(460);
        let power = Panel {
            caption: format!("Fig. 8: {title} — DP power split"),
            caption_px: 18,
            y_desc: "power [kW]",
            palette_offset: 0,
            stroke: 1,
            legend: SeriesLabelPosition::UpperRight,
        };
        time_panel(&top, power, t1, &series)?;
        let state = Panel {
            caption: "state of charge".into(),
            caption_px: 16,
            y_desc: "SoC",
            palette_offset: 3,
            stroke: 2,
            legend: SeriesLabelPosition::LowerRight,
        };
        time_panel(&bottom, state, t1, &soc)?;
        root.present().map_err(pe)?;
    }
    write_atomic(path, svg.as_bytes())
}

/// How one time-series panel of Fig. 8 looks.
struct Panel {
    caption: String,
    caption_px: u32,
    y_desc: &'static str,
    palette_offset: usize,
    stroke: u32,
    legend: SeriesLabelPosition,
}

/// Fill `root` white, write `title` into a 50-pixel head and split the rest into a
/// `rows` × `cols` grid of panels (the multi-scenario figures 10 and 11).
pub(super) fn titled_grid<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    rows: usize,
    cols: usize,
) -> Result<Vec<DrawingArea<DB, plotters::coord::Shift>>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(pe)?;
    let (head, body) = root.split_vertically(50);
    head.draw(&Text::new(title, (20, 15), ("sans-serif", 20).into_font()))
        .map_err(pe)?;
    Ok(body.split_evenly((rows, cols)))
}

/// Draw named (t, y) series over [0, t1] into `area`, with a mesh and a legend.
fn time_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    p: Panel,
    t1: f64,
    series: &[(&str, Vec<(f64, f64)>)],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (y0, y1) = range(series.iter().flat_map(|(_, s)| s.iter().map(|q| q.1)));
    let mut chart = ChartBuilder::on(area)
        .caption(&p.caption, ("sans-serif", p.caption_px))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t1, y0..y1)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc(p.y_desc)
        .draw()
        .map_err(pe)?;
    for (k, (name, s)) in series.iter().enumerate() {
        let c = PALETTE[k + p.palette_offset];
        chart
            .draw_series(LineSeries::new(s.iter().copied(), c.stroke_width(p.stroke)))
            .map_err(pe)?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    chart
        .configure_series_labels()
        .position(p.legend)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(pe)?;
    Ok(())
}

/// A strategy's trace under its label, for the strategy figures.
pub struct Labelled<'a> {
    pub label: &'a str,
    pub trace: &'a [TraceRow],
}

/// (t, kW) of P_d, P_bat and the SC's bus-side power of a trace.
fn power_split(trace: &[TraceRow]) -> [(&'static str, Vec<(f64, f64)>); 3] {
    let kw = |w: f64| w / 1000.0;
    [
        (
            "P_d",
            trace.iter().map(|r| (r.time_s, kw(r.p_d_w))).collect(),
        ),
        (
            "P_bat",
            trace.iter().map(|r| (r.time_s, kw(r.p_bat_w))).collect(),
        ),
        (
            "SC to bus (P_d − P_bat)",
            trace
                .iter()
                .map(|r| (r.time_s, kw(r.p_d_w - r.shortfall_w - r.p_bat_w)))
                .collect(),
        ),
    ]
}

/// Paper Fig. 9 for one scenario: an online strategy's power split above the DP's, and SoC_sc of
/// the DP and every online strategy given.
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
    let t1 = dp.last().map_or(1.0, |r| r.time_s + 1.0);
    let soc: Vec<(&str, Vec<(f64, f64)>)> = std::iter::once(Labelled {
        label: "DP",
        trace: dp,
    })
    .chain(soc_of.iter().map(|l| Labelled {
        label: l.label,
        trace: l.trace,
    }))
    .map(|l| {
        (
            l.label,
            l.trace.iter().map(|r| (r.time_s, r.soc_sc)).collect(),
        )
    })
    .collect();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1200, 1100)).into_drawing_area();
        root.fill(&WHITE).map_err(pe)?;
        let (top, rest) = root.split_vertically(400);
        let (middle, bottom) = rest.split_vertically(380);
        for (area, label, trace) in [(&top, online.label, online.trace), (&middle, "DP", dp)] {
            let caption = if label == "DP" {
                "DP power split (offline optimum)".to_string()
            } else {
                format!("Fig. 9: {title} — {label} power split (online)")
            };
            let p = Panel {
                caption,
                caption_px: if label == "DP" { 16 } else { 18 },
                y_desc: "power [kW]",
                palette_offset: 0,
                stroke: 1,
                legend: SeriesLabelPosition::UpperRight,
            };
            time_panel(area, p, t1, &power_split(trace))?;
        }
        let p = Panel {
            caption: "SC state of charge".into(),
            caption_px: 16,
            y_desc: "SoC_sc",
            palette_offset: 3,
            stroke: 2,
            legend: SeriesLabelPosition::LowerRight,
        };
        if 3 + soc.len() > PALETTE.len() {
            return Err(anyhow!("fig9: at most {} SoC curves", PALETTE.len() - 3));
        }
        time_panel(&bottom, p, t1, &soc)?;
        root.present().map_err(pe)?;
    }
    write_atomic(path, svg.as_bytes())
}

/// Paper Fig. 10: battery capacity loss over the cycle [%] of each strategy, one panel per
/// scenario (`panels`: title and the strategies' traces).
pub fn fig10(panels: &[(String, Vec<Labelled<'_>>)], path: &Path) -> Result<()> {
    if panels.is_empty() {
        return Err(anyhow!("fig10: no scenario"));
    }
    let cols = 2;
    let rows = panels.len().div_ceil(cols);
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (1200, 60 + 360 * rows as u32)).into_drawing_area();
        let areas = titled_grid(
            &root,
            "Fig. 10: battery capacity loss over the cycle, SoC_sc,0 = 0.75",
            rows,
            cols,
        )?;
        for ((title, series), area) in panels.iter().zip(areas.iter()) {
            let lines: Vec<(&str, Vec<(f64, f64)>)> = series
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
                    (l.label, pts)
                })
                .collect();
            let t1 = lines
                .iter()
                .flat_map(|(_, p)| p.last().map(|q| q.0))
                .fold(1.0, f64::max);
            let (_, y1) = range(lines.iter().flat_map(|(_, p)| p.iter().map(|q| q.1)));
            let mut chart = ChartBuilder::on(area)
                .caption(title, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(80)
                .build_cartesian_2d(0.0..t1, 0.0..y1)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .x_desc("time [s]")
                .y_desc("capacity loss [%]")
                .y_label_formatter(&|v| format!("{v:.1e}"))
                .draw()
                .map_err(pe)?;
            for (k, (name, pts)) in lines.iter().enumerate() {
                let c = PALETTE[k % PALETTE.len()];
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                    .map_err(pe)?
                    .label(*name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(pe)?;
        }
        root.present().map_err(pe)?;
    }
    write_atomic(path, svg.as_bytes())
}

/// One stacked bar of Fig. 11: a strategy's operation cost split [CNY/100 km].
pub struct CostBar {
    pub label: String,
    pub traction: f64,
    pub loss: f64,
    pub degradation: f64,
}

/// Paper Fig. 11: the operation cost of each strategy stacked as traction + loss + degradation,
/// one panel per scenario.
pub fn fig11(panels: &[(String, Vec<CostBar>)], path: &Path) -> Result<()> {
    if panels.is_empty() || panels.iter().any(|(_, b)| b.is_empty()) {
        return Err(anyhow!("fig11: no bars"));
    }
    let cols = 3;
    let rows = panels.len().div_ceil(cols);
    let parts: [(&str, RGBColor); 3] = [
        ("traction", PALETTE[0]),
        ("loss", PALETTE[1]),
        ("degradation", PALETTE[3]),
    ];
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (1300, 60 + 420 * rows as u32)).into_drawing_area();
        let areas = titled_grid(
            &root,
            "Fig. 11: operation cost split per strategy [CNY/100 km], SoC_sc,0 = 0.75",
            rows,
            cols,
        )?;
        for ((title, bars), area) in panels.iter().zip(areas.iter()) {
            let top = bars
                .iter()
                .map(|b| b.traction.max(0.0) + b.loss.max(0.0) + b.degradation.max(0.0))
                .fold(0.0, f64::max)
                * 1.5;
            let n = bars.len();
            let names: Vec<String> = bars.iter().map(|b| b.label.clone()).collect();
            let mut chart = ChartBuilder::on(area)
                .caption(title, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(60)
                // an inclusive discrete range: 0..n−1 gives the n segments of the n bars
                .build_cartesian_2d((0..n - 1).into_segmented(), 0.0..top.max(1e-9))
                .map_err(pe)?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(n)
                .x_label_formatter(&|v| match v {
                    SegmentValue::CenterOf(i) => names.get(*i).cloned().unwrap_or_default(),
                    _ => String::new(),
                })
                .y_desc("CNY/100 km")
                .draw()
                .map_err(pe)?;
            for (k, (part, colour)) in parts.iter().enumerate() {
                let rects = bars.iter().enumerate().map(|(i, b)| {
                    let vals = [b.traction, b.loss, b.degradation];
                    let y0: f64 = vals[..k].iter().map(|v| v.max(0.0)).sum();
                    let y1 = y0 + vals[k].max(0.0);
                    let mut r = Rectangle::new(
                        [
                            (SegmentValue::Exact(i), y0),
                            (SegmentValue::Exact(i + 1), y1),
                        ],
                        colour.filled(),
                    );
                    r.set_margin(0, 0, 18, 18);
                    r
                });
                chart
                    .draw_series(rects)
                    .map_err(pe)?
                    .label(*part)
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled())
                    });
            }
            chart
                .draw_series(bars.iter().enumerate().map(|(i, b)| {
                    let total = b.traction + b.loss + b.degradation;
                    Text::new(
                        format!("{total:.2}"),
                        (SegmentValue::CenterOf(i), total.max(0.0) + top * 0.01),
                        TextStyle::from(("sans-serif", 13).into_font())
                            .pos(Pos::new(HPos::Center, VPos::Bottom)),
                    )
                }))
                .map_err(pe)?;
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(pe)?;
        }
        root.present().map_err(pe)?;
    }
    write_atomic(path, svg.as_bytes())
}
