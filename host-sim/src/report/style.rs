//! The one visual style of every report figure (issue 21): type sizes in CSS pixels chosen for
//! the width a figure is shown at (every figure is drawn [`WIDTH_PX`] wide and shown at that
//! size on a wide screen, so no text is under 10 px), the Okabe–Ito colour-blind-safe palette,
//! "nice" axes (1-2-5 steps, one precision per axis, integer ticks on count axes, a unit factor
//! such as "[10⁻³ %]" in the label instead of exponent ticks, no minor grid, room for the last
//! tick), legends outside the plot area, panel letters and display names.
//!
//! Legends are not drawn by plotters: [`Legend`] writes an SVG group `<g class="legend">` that
//! [`finish`] appends to the figure, so the browser test can find every legend box.

use crate::paper;
use anyhow::{anyhow, Result};
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The width every figure is drawn at [px]; the HTML shows it at this width (or narrower on a
/// narrow screen), so the sizes below are the sizes the reader sees on a wide screen.
pub const WIDTH_PX: u32 = 1000;
/// Type sizes [CSS px].
pub const TITLE_PX: f64 = 18.0;
pub const PANEL_PX: f64 = 16.0;
pub const LABEL_PX: f64 = 15.0;
pub const TICK_PX: f64 = 14.0;
pub const LEGEND_PX: f64 = 14.0;
pub const NOTE_PX: f64 = 13.0;
/// Height of a panel caption's band over its plot [px].
const CAPTION_BAND_PX: u32 = 22;
/// Height of a figure's title band [px].
pub const TITLE_BAND_PX: u32 = 38;

/// Okabe & Ito (2008), "Color Universal Design": distinguishable with every common colour
/// vision deficiency. Series order: blue, vermillion, bluish green, orange, reddish purple, sky
/// blue, black (yellow left out: too light on white).
pub const SERIES: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(230, 159, 0),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];
/// Axes, reference lines and neutral marks.
pub const GREY: RGBColor = RGBColor(110, 110, 110);
pub const LIGHT_GREY: RGBColor = RGBColor(225, 225, 225);
pub const INK: RGBColor = RGBColor(25, 25, 25);

/// The series colour `k` (cycling).
pub fn colour(k: usize) -> RGBColor {
    SERIES[k % SERIES.len()]
}

/// One colour per vehicle in every figure: Sedan blue, SUV orange, Bus green, Truck vermillion.
pub fn vehicle_colour(vehicle: &str) -> RGBColor {
    match vehicle {
        "sedan" => SERIES[0],
        "suv" => SERIES[3],
        "bus" => SERIES[2],
        "truck" => SERIES[1],
        _ => SERIES[4],
    }
}

/// A text style of `px` CSS pixels (plotters writes `font-size = size / 1.24`).
pub fn font(px: f64) -> TextStyle<'static> {
    TextStyle::from(("sans-serif", px * 1.24).into_font()).color(&INK)
}

/// `font(px)` anchored at `h`, `v`.
pub fn font_at(px: f64, h: HPos, v: VPos) -> TextStyle<'static> {
    font(px).pos(Pos::new(h, v))
}

/// A conservative estimate of the rendered width of `text` at `px` [px] (sans-serif averages
/// 0.5–0.55 em per character; 0.6 leaves room), for layout before the browser measures.
pub fn text_width(text: &str, px: f64) -> f64 {
    0.6 * px * text.chars().count() as f64
}

/// The display name of a scenario ("Sedan CLTC-P", "Truck Uphill"): the paper scenario's label,
/// else the vehicle's name capitalised with the cycle id.
pub fn display_name(vehicle: &str, cycle: &str) -> String {
    paper::SCENARIOS
        .iter()
        .find(|s| s.vehicle == vehicle && s.cycle == cycle)
        .map(|s| s.label.to_string())
        .unwrap_or_else(|| format!("{} {cycle}", capitalised(vehicle)))
}

/// `sedan` → `Sedan`, `suv` → `SUV`.
pub fn capitalised(vehicle: &str) -> String {
    if vehicle == "suv" {
        return "SUV".into();
    }
    let mut c = vehicle.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

/// Panel `i`'s caption: "(a) text".
pub fn panel(i: usize, text: &str) -> String {
    let letter = (b'a' + (i % 26) as u8) as char;
    format!("({letter}) {text}")
}

/// A linear axis: its range, tick values and how to print them.
#[derive(Debug, Clone)]
pub struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub ticks: Vec<f64>,
    /// Decimals of every tick label (one precision per axis).
    decimals: usize,
    /// Tick labels are value / 10^factor_exp (0: none).
    factor_exp: i32,
    /// The axis description with the unit factor in it.
    pub label: String,
    log: bool,
    /// Category names (a bar chart's x axis): tick i at i + 0.5 prints `names[i]`.
    names: Vec<String>,
}

/// `10⁻³`-style superscript of an exponent.
fn superscript(e: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::from(if e < 0 { "⁻" } else { "" });
    for d in e.unsigned_abs().to_string().chars() {
        s.push(DIGITS[d.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

impl Axis {
    /// A linear axis over at least `[lo, hi]` with about `max_ticks` ticks at 1-2-5 steps, its
    /// ends on ticks; `integer` (a count) keeps steps ≥ 1 and integral. `name` and `unit` make
    /// the label "name [unit]", with the unit factor in it where the values need one
    /// ("capacity loss [10⁻³ %]").
    pub fn linear(
        name: &str,
        unit: &str,
        lo: f64,
        hi: f64,
        max_ticks: usize,
        integer: bool,
    ) -> Axis {
        let (mut lo, mut hi) = if lo.is_finite() && hi.is_finite() {
            (lo.min(hi), lo.max(hi))
        } else {
            (0.0, 1.0)
        };
        if hi - lo < 1e-12 * hi.abs().max(1e-300) {
            let pad = if hi == 0.0 { 1.0 } else { 0.05 * hi.abs() };
            lo -= pad;
            hi += pad;
        }
        let raw = (hi - lo) / (max_ticks.max(2) - 1) as f64;
        let mag = 10f64.powf(raw.log10().floor());
        let mut step = [1.0, 2.0, 5.0, 10.0]
            .iter()
            .map(|m| m * mag)
            .find(|s| *s >= raw * (1.0 - 1e-9))
            .unwrap_or(10.0 * mag);
        if integer {
            step = step.max(1.0).round();
        }
        let a = (lo / step + 1e-9).floor();
        let b = (hi / step - 1e-9).ceil();
        let ticks: Vec<f64> = (0..=((b - a) as i64))
            .map(|i| (a + i as f64) * step)
            .map(|v| if v.abs() < step * 1e-9 { 0.0 } else { v })
            .collect();
        let (lo, hi) = (a * step, b * step);
        let top = lo.abs().max(hi.abs());
        let factor_exp = if integer || (1e-2..1e5).contains(&top) {
            0
        } else {
            3 * (top.log10() / 3.0).floor() as i32
        };
        let scaled_step = step / 10f64.powi(factor_exp);
        let decimals = if integer {
            0
        } else {
            (-(scaled_step.log10() + 1e-9).floor()).max(0.0) as usize
        };
        let label = Self::describe(name, unit, factor_exp);
        Axis {
            lo,
            hi,
            ticks,
            decimals,
            factor_exp,
            label,
            log: false,
            names: Vec::new(),
        }
    }

    /// A category axis over [0, n]: category i centred at i + 0.5, labelled `names[i]`.
    pub fn categories(names: &[String]) -> Axis {
        Axis {
            lo: 0.0,
            hi: names.len().max(1) as f64,
            ticks: (0..names.len()).map(|i| i as f64 + 0.5).collect(),
            decimals: 0,
            factor_exp: 0,
            label: String::new(),
            log: false,
            names: names.to_vec(),
        }
    }

    /// A log axis over `[lo, hi]` (both > 0) with ticks at 1, 2, 5 × 10^k inside it (only the
    /// decades where more than seven would fit).
    pub fn log(name: &str, unit: &str, lo: f64, hi: f64) -> Axis {
        let (lo, hi) = (lo.max(1e-300), hi.max(lo * 1.0001));
        let (d0, d1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        let mut ticks = Vec::new();
        for mults in [&[1.0, 2.0, 5.0][..], &[1.0][..]] {
            ticks = (d0..=d1)
                .flat_map(|d| mults.iter().map(move |m| m * 10f64.powi(d)))
                .filter(|v| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9))
                .collect();
            if ticks.len() <= 8 {
                break;
            }
        }
        let decimals = ticks
            .iter()
            .map(|t| (-(t.log10() + 1e-9).floor()).max(0.0) as usize)
            .max()
            .unwrap_or(0);
        Axis {
            lo,
            hi,
            ticks,
            decimals,
            factor_exp: 0,
            label: Self::describe(name, unit, 0),
            log: true,
            names: Vec::new(),
        }
    }

    fn describe(name: &str, unit: &str, factor_exp: i32) -> String {
        match (unit.is_empty(), factor_exp) {
            (true, 0) => name.to_string(),
            (true, e) => format!("{name} [×10{}]", superscript(e)),
            (false, 0) => format!("{name} [{unit}]"),
            (false, e) => format!("{name} [10{} {unit}]", superscript(e)),
        }
    }

    /// A tick's label.
    pub fn format(&self, v: f64) -> String {
        if !self.names.is_empty() {
            return self
                .names
                .get(v.floor().max(0.0) as usize)
                .cloned()
                .unwrap_or_default();
        }
        if self.log {
            let d = (-(v.log10() + 1e-9).floor()).max(0.0) as usize;
            return format!("{v:.d$}");
        }
        let s = format!("{:.*}", self.decimals, v / 10f64.powi(self.factor_exp));
        if s.starts_with('-') && s.trim_start_matches(['-', '0', '.']).is_empty() {
            s[1..].to_string()
        } else {
            s
        }
    }

    /// The widest tick label [px].
    pub fn label_width(&self) -> f64 {
        self.ticks
            .iter()
            .map(|t| text_width(&self.format(*t), TICK_PX))
            .fold(0.0, f64::max)
    }

    /// Whether `log`.
    pub fn is_log(&self) -> bool {
        self.log
    }

    /// Decimals of the linear labels (the log axis's smallest tick's).
    pub fn decimals(&self) -> usize {
        self.decimals
    }
}

/// `v` with `n` significant digits, never in exponent form ("0.00412").
pub fn sig(v: f64, n: usize) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let d = (n as i32 - 1 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.d$}")
}

/// `v` rounded to an integer with thin-space thousands separators ("1 200 000").
pub fn thousands(v: f64) -> String {
    let digits = format!("{:.0}", v.abs());
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push('\u{2009}');
        }
        out.push(c);
    }
    if v < 0.0 && digits != "0" {
        out.insert(0, '−');
    }
    out
}

/// The padded range of finite values (3 % each side, not below 0 for non-negative data;
/// never empty).
pub fn extent(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = vals
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.03).max(hi.abs() * 1e-3).max(1e-12);
    // non-negative data keep 0 as their floor (no axis below zero for nothing)
    let lo_padded = if lo >= 0.0 && lo - pad < 0.0 {
        0.0
    } else {
        lo - pad
    };
    (lo_padded, hi + pad)
}

/// A coordinate with its ticks chosen by an [`Axis`] (plotters' own key-point combinator has
/// no label formatter, so the mesh could not print our labels).
#[derive(Clone)]
pub struct Ticked<R> {
    inner: R,
    ticks: Vec<f64>,
}

impl<R: Ranged<ValueType = f64>> Ranged for Ticked<R> {
    type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
    type ValueType = f64;
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(v, limit)
    }
    fn key_points<H: plotters::coord::ranged1d::KeyPointHint>(&self, hint: H) -> Vec<f64> {
        // ticks only: no light (minor) grid lines
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }
    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
    fn axis_pixel_range(&self, limit: (i32, i32)) -> std::ops::Range<i32> {
        self.inner.axis_pixel_range(limit)
    }
}

pub type Coord = Ticked<RangedCoordf64>;
pub type LogCoord = Ticked<plotters::coord::combinators::LogCoord<f64>>;

fn coord_of(a: &Axis) -> Coord {
    Ticked {
        inner: (a.lo..a.hi).into(),
        ticks: a.ticks.clone(),
    }
}

fn log_coord_of(a: &Axis) -> LogCoord {
    use plotters::coord::combinators::IntoLogRange;
    Ticked {
        inner: (a.lo..a.hi).log_scale().into(),
        ticks: a.ticks.clone(),
    }
}

/// The plot area's insets around a chart of `x`, `y` [px]: (left label area, bottom label
/// area, right margin): the y tick labels and description on the left, the x ticks and
/// description below, and half the widest x tick label on the right (the last tick is not
/// clipped).
fn insets(x: &Axis, y: &Axis) -> (u32, u32, u32) {
    let left = (y.label_width() + 14.0 + LABEL_PX + 14.0).ceil() as u32;
    let bottom = (TICK_PX + LABEL_PX + 26.0).ceil() as u32;
    let right = (0.5 * x.label_width() + 10.0).ceil() as u32;
    (left, bottom, right)
}

/// A chart on `area` with `caption` over it (a panel caption: "(a) Sedan CLTC-P"; empty for
/// none) and the axes' mesh drawn: ticks at the axes' values, bold grid lines only, no minor grid.
pub fn chart<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: &Axis,
    y: &Axis,
) -> Result<ChartContext<'a, DB, Cartesian2d<Coord, Coord>>>
where
    DB::ErrorType: 'static,
{
    let mut c = builder(area, caption, x, y)
        .build_cartesian_2d(coord_of(x), coord_of(y))
        .map_err(pe)?;
    mesh(&mut c, x, y)?;
    Ok(c)
}

/// [`chart`] with a log x axis.
pub fn chart_logx<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: &Axis,
    y: &Axis,
) -> Result<ChartContext<'a, DB, Cartesian2d<LogCoord, Coord>>>
where
    DB::ErrorType: 'static,
{
    let mut c = builder(area, caption, x, y)
        .build_cartesian_2d(log_coord_of(x), coord_of(y))
        .map_err(pe)?;
    mesh(&mut c, x, y)?;
    Ok(c)
}

/// [`chart`] with both axes log.
pub fn chart_loglog<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: &Axis,
    y: &Axis,
) -> Result<ChartContext<'a, DB, Cartesian2d<LogCoord, LogCoord>>>
where
    DB::ErrorType: 'static,
{
    let mut c = builder(area, caption, x, y)
        .build_cartesian_2d(log_coord_of(x), log_coord_of(y))
        .map_err(pe)?;
    mesh(&mut c, x, y)?;
    Ok(c)
}

fn builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: &Axis,
    y: &Axis,
) -> ChartBuilder<'a, 'b, DB> {
    let (left, bottom, right) = insets(x, y);
    let mut b = ChartBuilder::on(area);
    let mut top = 8;
    if !caption.is_empty() {
        // the panel caption in its own band, starting over the plot area's left edge (not
        // centred over the whole panel, where a long one ran into the y tick labels), or at
        // the panel's left where it is too long for that
        let (w, _) = area.dim_in_pixel();
        let from_plot = f64::from(left + 6);
        let x0 = if from_plot + text_width(caption, PANEL_PX) <= f64::from(w) {
            from_plot
        } else {
            6.0
        };
        // a caption that does not fit is a layout error the figure test reports (clipped)
        let _ = area.draw(&Text::new(
            caption.to_string(),
            (x0 as i32, 4),
            font_at(PANEL_PX, HPos::Left, VPos::Top),
        ));
        top += CAPTION_BAND_PX;
    }
    b.margin_top(top)
        .margin_right(right)
        .margin_left(6)
        .margin_bottom(4)
        .x_label_area_size(bottom)
        .y_label_area_size(left);
    b
}

fn mesh<DB, X, Y>(c: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>, x: &Axis, y: &Axis) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    X: plotters::coord::ranged1d::Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let fx = |v: &f64| x.format(*v);
    let fy = |v: &f64| y.format(*v);
    c.configure_mesh()
        .bold_line_style(LIGHT_GREY)
        .light_line_style(TRANSPARENT)
        .axis_style(GREY)
        .x_labels(x.ticks.len().max(2))
        .y_labels(y.ticks.len().max(2))
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(font(TICK_PX))
        .axis_desc_style(font(LABEL_PX))
        .x_desc(x.label.as_str())
        .y_desc(y.label.as_str())
        .draw()
        .map_err(pe)?;
    Ok(())
}

/// plotters' errors as anyhow's.
pub fn pe<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plotting: {e:?}")
}

/// Fill `root` white, write `title` into a band at the top; the rest of the figure.
pub fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(pe)?;
    let (head, body) = root.split_vertically(TITLE_BAND_PX);
    head.draw(&Text::new(
        title.to_string(),
        (12, (TITLE_BAND_PX / 2) as i32),
        font_at(TITLE_PX, HPos::Left, VPos::Center),
    ))
    .map_err(pe)?;
    Ok(body)
}

/// How a legend entry is drawn.
#[derive(Debug, Clone, Copy)]
pub enum Swatch {
    Line {
        colour: RGBColor,
        width: u32,
        dashed: bool,
    },
    Dot(RGBColor),
    Block(RGBColor),
}

/// A legend: entries laid out in rows across its band, in an SVG group of class `legend`.
#[derive(Debug, Clone, Default)]
pub struct Legend {
    pub entries: Vec<(Swatch, String)>,
}

const SWATCH_PX: f64 = 24.0;
const ROW_PX: f64 = 22.0;

impl Legend {
    pub fn new() -> Legend {
        Legend::default()
    }

    pub fn add(&mut self, swatch: Swatch, label: impl Into<String>) -> &mut Self {
        self.entries.push((swatch, label.into()));
        self
    }

    /// A dot in each vehicle's colour for every vehicle `plotted` says is in the figure, in the
    /// paper's order (Sedan, SUV, Bus, Truck).
    pub fn vehicles(&mut self, plotted: impl Fn(&str) -> bool) -> &mut Self {
        for v in ["sedan", "suv", "bus", "truck"]
            .into_iter()
            .filter(|v| plotted(v))
        {
            self.add(Swatch::Dot(vehicle_colour(v)), capitalised(v));
        }
        self
    }

    /// Entry positions (x, row) in a band `width` px wide.
    fn layout(&self, width: f64) -> Vec<(f64, usize)> {
        let (mut x, mut row, mut out) = (10.0, 0, Vec::new());
        for (_, label) in &self.entries {
            let w = SWATCH_PX + 6.0 + text_width(label, LEGEND_PX) + 18.0;
            if x > 10.0 && x + w > width - 10.0 {
                x = 10.0;
                row += 1;
            }
            out.push((x, row));
            x += w;
        }
        out
    }

    /// The band height the legend needs when `width` px wide [px] (0 for no entries).
    pub fn height(&self, width: u32) -> u32 {
        match self.layout(f64::from(width)).last() {
            Some((_, rows)) => ((*rows + 1) as f64 * ROW_PX + 10.0).ceil() as u32,
            None => 0,
        }
    }

    /// Split `area` into the legend's band (on top) and the rest; the legend's SVG goes into
    /// `extras` (appended by [`finish`]).
    pub fn above<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        extras: &mut Vec<String>,
    ) -> DrawingArea<DB, Shift> {
        let (w, _) = area.dim_in_pixel();
        let h = self.height(w);
        if h == 0 {
            return area.clone();
        }
        let (band, rest) = area.split_vertically(h);
        extras.push(self.svg(band.get_base_pixel(), w));
        rest
    }

    /// The legend as an SVG group at pixel `origin` of the figure, `width` px wide.
    pub fn svg(&self, origin: (i32, i32), width: u32) -> String {
        let pos = self.layout(f64::from(width));
        let (ox, oy) = (f64::from(origin.0), f64::from(origin.1));
        let right = pos
            .iter()
            .zip(&self.entries)
            .map(|((x, _), (_, l))| x + SWATCH_PX + 6.0 + text_width(l, LEGEND_PX))
            .fold(0.0, f64::max);
        let rows = pos.last().map_or(0, |p| p.1) + 1;
        let mut s = format!(
            "<g class=\"legend\"><rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#FFFFFF\" stroke=\"none\"/>",
            ox + 4.0,
            oy + 2.0,
            right + 2.0,
            rows as f64 * ROW_PX + 4.0
        );
        for ((x, row), (sw, label)) in pos.iter().zip(&self.entries) {
            let (x, y) = (ox + x, oy + 4.0 + (*row as f64 + 0.5) * ROW_PX);
            match sw {
                Swatch::Line {
                    colour,
                    width,
                    dashed,
                } => s.push_str(&format!(
                    "<line x1=\"{x:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"{}\" stroke-width=\"{}\"{}/>",
                    x + SWATCH_PX,
                    hex(*colour),
                    width.max(&2),
                    if *dashed { " stroke-dasharray=\"6 4\"" } else { "" }
                )),
                Swatch::Dot(c) => s.push_str(&format!(
                    "<circle cx=\"{:.1}\" cy=\"{y:.1}\" r=\"5\" fill=\"{}\"/>",
                    x + 0.5 * SWATCH_PX,
                    hex(*c)
                )),
                Swatch::Block(c) => s.push_str(&format!(
                    "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"12\" fill=\"{}\"/>",
                    x + 4.0,
                    y - 6.0,
                    SWATCH_PX - 8.0,
                    hex(*c)
                )),
            }
            s.push_str(&format!(
                "<text x=\"{:.1}\" y=\"{y:.1}\" dy=\"0.35em\" font-family=\"sans-serif\" font-size=\"{LEGEND_PX}\" fill=\"{}\">{}</text>",
                x + SWATCH_PX + 6.0,
                hex(INK),
                escape(label)
            ));
        }
        s.push_str("</g>");
        s
    }
}

/// `#RRGGBB`.
pub fn hex(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// XML text escaping.
pub fn escape(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The figure's SVG with the legends (and any other `extras`) appended before `</svg>`.
pub fn finish(svg: String, extras: &[String]) -> String {
    match svg.rfind("</svg>") {
        Some(i) => {
            let mut out =
                String::with_capacity(svg.len() + extras.iter().map(String::len).sum::<usize>());
            out.push_str(&svg[..i]);
            for e in extras {
                out.push_str(e);
                out.push('\n');
            }
            out.push_str(&svg[i..]);
            out
        }
        None => svg,
    }
}

/// A one-line note under a figure's plots (e.g. where series coincide), in `area` at its left.
pub fn note<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, text: &str) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (_, h) = area.dim_in_pixel();
    area.draw(&Text::new(
        text.to_string(),
        (12, (h / 2) as i32),
        font_at(NOTE_PX, HPos::Left, VPos::Center),
    ))
    .map_err(pe)
}

/// Aggregate per-panel notes into lines "(a), (c): note" (one per distinct note).
pub fn notes(per_panel: &[(usize, String)]) -> Vec<String> {
    let mut out: Vec<(Vec<String>, &str)> = Vec::new();
    for (i, n) in per_panel {
        let letter = format!("({})", (b'a' + (*i % 26) as u8) as char);
        match out.iter_mut().find(|(_, t)| t == n) {
            Some((ls, _)) => ls.push(letter),
            None => out.push((vec![letter], n.as_str())),
        }
    }
    out.into_iter()
        .map(|(ls, t)| format!("{}: {t}", ls.join(", ")))
        .collect()
}

/// Groups of names whose series coincide, as "A, B and C coincide" (`pairs` of indices into
/// `names` that coincide).
pub fn coincident_groups(names: &[String], pairs: &[(usize, usize)]) -> Vec<String> {
    let mut group: Vec<usize> = (0..names.len()).collect();
    fn root(g: &mut [usize], i: usize) -> usize {
        let mut r = i;
        while g[r] != r {
            r = g[r];
        }
        g[i] = r;
        r
    }
    for &(a, b) in pairs {
        let (ra, rb) = (root(&mut group, a), root(&mut group, b));
        group[ra.max(rb)] = ra.min(rb);
    }
    let mut out = Vec::new();
    for r in 0..names.len() {
        let members: Vec<&str> = (0..names.len())
            .filter(|&i| root(&mut group, i) == r)
            .map(|i| names[i].as_str())
            .collect();
        if members.len() > 1 {
            let (last, rest) = members.split_last().unwrap_or((&"", &[]));
            out.push(format!("{} and {last} coincide", rest.join(", ")));
        }
    }
    out
}

/// Whether two series coincide to within `rel` of their range (a note says so: one line hides
/// the other).
pub fn coincide(a: &[f64], b: &[f64], rel: f64) -> bool {
    if a.len() != b.len() || a.is_empty() {
        return false;
    }
    let (lo, hi) = extent(a.iter().chain(b).copied());
    let tol = rel * (hi - lo).abs().max(1e-300);
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_linear_ticks_have_one_precision_and_end_on_ticks() {
        let a = Axis::linear("time", "s", 0.0, 1800.0, 8, false);
        assert_eq!(a.lo, 0.0);
        assert_eq!(a.hi, 2000.0);
        let labels: Vec<String> = a.ticks.iter().map(|t| a.format(*t)).collect();
        assert_eq!(labels, ["0", "500", "1000", "1500", "2000"]);
        let b = Axis::linear("SoC", "", 0.43, 0.91, 6, false);
        let labels: Vec<String> = b.ticks.iter().map(|t| b.format(*t)).collect();
        assert_eq!(labels, ["0.4", "0.5", "0.6", "0.7", "0.8", "0.9", "1.0"]);
        assert!(b.lo <= 0.43 && b.hi >= 0.91);
    }

    #[test]
    fn counts_get_integer_ticks_and_small_values_a_unit_factor() {
        let a = Axis::linear("parallel strings", "", 0.0, 4.0, 8, true);
        let labels: Vec<String> = a.ticks.iter().map(|t| a.format(*t)).collect();
        assert_eq!(labels, ["0", "1", "2", "3", "4"]);
        let c = Axis::linear("cells", "", 0.0, 3.0, 12, true);
        assert!(c.ticks.windows(2).all(|w| w[1] - w[0] >= 1.0));
        let q = Axis::linear("capacity loss", "%", 0.0, 0.0042, 6, false);
        assert_eq!(q.label, "capacity loss [10⁻³ %]");
        let labels: Vec<String> = q.ticks.iter().map(|t| q.format(*t)).collect();
        assert_eq!(labels, ["0", "1", "2", "3", "4", "5"]);
        assert!(labels.iter().all(|l| !l.contains('e')));
        let dedup: std::collections::BTreeSet<_> = labels.iter().collect();
        assert_eq!(dedup.len(), labels.len());
    }

    #[test]
    fn log_ticks_and_names() {
        let a = Axis::log("f_c", "mHz", 3.0, 300.0);
        let labels: Vec<String> = a.ticks.iter().map(|t| a.format(*t)).collect();
        assert_eq!(labels, ["5", "10", "20", "50", "100", "200"]);
        assert_eq!(display_name("sedan", "cltc_p"), "Sedan CLTC-P");
        assert_eq!(panel(1, "x"), "(b) x");
        assert_eq!(capitalised("suv"), "SUV");
        assert_eq!(thousands(1_200_000.0), "1\u{2009}200\u{2009}000");
        assert_eq!(thousands(-950.4), "−950");
    }

    #[test]
    fn legends_are_groups_appended_to_the_svg() {
        let mut l = Legend::new();
        l.add(Swatch::Dot(SERIES[0]), "a & b");
        let s = finish("<svg><rect/></svg>".into(), &[l.svg((0, 0), 400)]);
        assert!(s.starts_with("<svg><rect/><g class=\"legend\">"));
        assert!(s.contains("a &amp; b") && s.ends_with("</svg>"));
        assert_eq!(l.height(400), 32);
        assert!(coincide(&[1.0, 2.0], &[1.0, 2.0000001], 1e-3));
        assert!(!coincide(&[1.0, 2.0], &[1.0, 2.5], 1e-3));
    }
}
