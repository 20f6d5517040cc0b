//! SVG plots with plotters' SVG backend (no bitmap or font features: text is written
//! as SVG `<text>` elements in the viewer's sans-serif font, laid out by plotters'
//! built-in size estimate).
//!
//! - [`convergence`]: cost ½‖r‖² of the best point so far against effort (residual
//!   evaluations, a Jacobian counted as n: [`crate::compare::metrics::effort`]), log–log; per solver the median over runs (line) and the
//!   inter-quartile band; the median reference cost dashed.
//! - [`predicted_rms_against_k`]: `mrrcal design`'s predicted RMS position error
//!   against the number of postures K, designed and median random sets, log y.
//! - [`ecdf`]: the runtime ECDF over the relative gap targets (COCO), fraction of
//!   (run, target) pairs reached against effort, log x.

use crate::compare::aggregate::{log_grid, quantiles};
use crate::compare::metrics::Outcome;
use crate::compare::Comparison;
use crate::report::markdown::level_title;
use plotters::coord::combinators::IntoLogRange;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ops::Range;

pub mod calibration;

/// Plot size in pixels.
const SIZE: (u32, u32) = (1000, 560);
/// Width of the chart; the legend is drawn to its right, never over the data.
const CHART_WIDTH: u32 = 780;
/// Budgets sampled per convergence curve.
const GRID_POINTS: usize = 120;

/// Tableau 10 and two darker hues (indigo, olive), the solvers' colours in order
/// (cycled), so that a study of up to 12 solver entries gives each its own.
const PALETTE: [RGBColor; 12] = [
    RGBColor(0x4E, 0x79, 0xA7),
    RGBColor(0xF2, 0x8E, 0x2B),
    RGBColor(0xE1, 0x57, 0x59),
    RGBColor(0x76, 0xB7, 0xB2),
    RGBColor(0x59, 0xA1, 0x4F),
    RGBColor(0xB0, 0x7A, 0xA1),
    RGBColor(0x9C, 0x75, 0x5F),
    RGBColor(0xFF, 0x9D, 0xA7),
    RGBColor(0xED, 0xC9, 0x48),
    RGBColor(0xBA, 0xB0, 0xAC),
    RGBColor(0x4B, 0x3B, 0x8F),
    RGBColor(0x7A, 0x7A, 0x10),
];

fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Tick label of a log axis, the same form on every axis whatever its span: a power
/// of ten as `10⁻⁵`, `10⁰`, `10⁴`, another value as `2×10³` (one significant digit,
/// plotters' log ticks being 1, 2, 5 or 1 … 9 times a power of ten).
fn tick(v: f64) -> String {
    if !(v.is_finite() && v > 0.0) {
        return format!("{v}");
    }
    let text = format!("{v:.0e}");
    let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
    let power: String = exponent
        .chars()
        .map(|ch| match ch {
            '-' => '⁻',
            d => ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'][d.to_digit(10).unwrap_or(0) as usize],
        })
        .collect();
    if mantissa == "1" {
        format!("10{power}")
    } else {
        format!("{mantissa}×10{power}")
    }
}

/// How a legend entry is drawn.
enum Mark {
    Line(RGBColor),
    Dashed,
    /// Series s of a comparison plot, drawn as [`draw_series_styled`] draws it.
    Series(usize),
    /// The convergence plot's marker of the point a solver returned.
    Returned,
}

/// The dash patterns of the comparison plots' series in order (dash, gap in pixels;
/// `None` solid): with a marker shape each, so that curves lying on each other (`lm`,
/// `linear` and `qp` often reach the same costs at the same efforts) stay apart where
/// colour alone would hide all but the last drawn.
const DASHES: [Option<(u32, u32)>; 4] = [None, Some((10, 5)), Some((3, 4)), Some((16, 4))];

/// Marker shapes, cycled with the series index: eight, so that the eight default
/// solvers each have their own, and filled shapes alternate with open ones so that one
/// drawn over another at the same point leaves both visible.
#[derive(Debug, Clone, Copy)]
enum Marker {
    Circle,
    Triangle,
    Square,
    Cross,
    Diamond,
    Ring,
    OpenSquare,
    OpenDiamond,
}

const MARKERS: [Marker; 8] = [
    Marker::Circle,
    Marker::Triangle,
    Marker::Square,
    Marker::Cross,
    Marker::Diamond,
    Marker::Ring,
    Marker::OpenSquare,
    Marker::OpenDiamond,
];

/// Markers per curve (spread along it, shifted by the series index so that coincident
/// curves do not put theirs on the same spot: [`marker_points`]).
const MARKERS_PER_CURVE: usize = 7;

/// Where series `s`'s markers go on the polyline `points` (x ascending, positive: the
/// plots' x axes are logarithmic): [`MARKERS_PER_CURVE`] x positions evenly spaced in
/// log x over the curve's span, shifted by the fractional part of s·φ⁻¹ (φ the golden
/// ratio) of a spacing, so that any two series of a plot put theirs at different x even
/// where the curves coincide; y is the curve's value at x (that of the last point at or
/// before x, exact on the ECDFs' steps and on the convergence curves' fine grid).
fn marker_points(points: &[(f64, f64)], s: usize) -> Vec<(f64, f64)> {
    let (Some(first), Some(last)) = (points.first(), points.last()) else {
        return Vec::new();
    };
    let (a, b) = (first.0.ln(), last.0.ln());
    if b.partial_cmp(&a) != Some(std::cmp::Ordering::Greater) {
        return vec![*first];
    }
    let shift = (s as f64 * 0.618_033_988_749_895).fract();
    (0..MARKERS_PER_CURVE)
        .map(|k| {
            let x = (a + (b - a) * (k as f64 + shift) / MARKERS_PER_CURVE as f64).exp();
            let i = points.partition_point(|p| p.0 <= x).saturating_sub(1);
            (x, points[i].1)
        })
        .collect()
}

/// Size of a marker in pixels.
const MARKER_SIZE: i32 = 4;

/// Draw the markers of series `s` at `points` on a chart (`draw_series`) or a
/// drawing area (`draw`), one arm per shape so that the element types stay concrete.
macro_rules! draw_markers {
    ($target:expr, $s:expr, $points:expr, $method:ident) => {{
        let col = colour($s);
        let size = MARKER_SIZE;
        let points = $points;
        match MARKERS[$s % MARKERS.len()] {
            Marker::Circle => draw_markers!(@each $target, $method, points.map(|p| Circle::new(p, size, col.filled()))),
            Marker::Triangle => {
                draw_markers!(@each $target, $method, points.map(|p| TriangleMarker::new(p, size + 1, col.filled())))
            }
            Marker::Square => draw_markers!(@each $target, $method, points.map(|p| {
                EmptyElement::at(p) + Rectangle::new([(-size, -size), (size, size)], col.filled())
            })),
            Marker::Cross => {
                draw_markers!(@each $target, $method, points.map(|p| Cross::new(p, size + 1, col.stroke_width(2))))
            }
            Marker::Diamond => draw_markers!(@each $target, $method, points.map(|p| {
                let r = size + 1;
                EmptyElement::at(p) + Polygon::new(vec![(0, -r), (r, 0), (0, r), (-r, 0)], col.filled())
            })),
            Marker::Ring => {
                draw_markers!(@each $target, $method, points.map(|p| Circle::new(p, size + 2, col.stroke_width(2))))
            }
            Marker::OpenSquare => draw_markers!(@each $target, $method, points.map(|p| {
                EmptyElement::at(p) + Rectangle::new([(-size - 1, -size - 1), (size + 1, size + 1)], col.stroke_width(2))
            })),
            Marker::OpenDiamond => draw_markers!(@each $target, $method, points.map(|p| {
                let r = size + 2;
                EmptyElement::at(p)
                    + PathElement::new(vec![(0, -r), (r, 0), (0, r), (-r, 0), (0, -r)], col.stroke_width(2))
            })),
        }
    }};
    (@each $target:expr, draw_series, $elements:expr) => {
        $target.draw_series($elements).map(|_| ()).map_err(err)
    };
    (@each $target:expr, draw, $elements:expr) => {
        $elements.into_iter().try_for_each(|e| $target.draw(&e)).map_err(err)
    };
}

/// Draw series `s` through `points` on `chart`: its colour, its dash pattern
/// ([`DASHES`]) and [`MARKERS_PER_CURVE`] markers along it.
fn draw_series_styled<'a, CT>(
    chart: &mut ChartContext<'_, SVGBackend<'a>, CT>,
    s: usize,
    points: &[(f64, f64)],
) -> Result<(), String>
where
    CT: CoordTranslate<From = (f64, f64)>,
{
    let style = colour(s).stroke_width(2);
    match DASHES[s % DASHES.len()] {
        None => chart
            .draw_series(LineSeries::new(points.iter().copied(), style))
            .map(|_| ()),
        Some((dash, gap)) => chart
            .draw_series(DashedLineSeries::new(points.iter().copied(), dash, gap, style))
            .map(|_| ()),
    }
    .map_err(err)?;
    draw_markers!(chart, s, marker_points(points, s).into_iter(), draw_series)?;
    Ok(())
}

/// Draw the legend entries down the area `area`.
fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    entries: &[(String, Mark)],
) -> Result<(), String> {
    let x = 10;
    for (i, (label, mark)) in entries.iter().enumerate() {
        let y = 60 + 24 * i as i32;
        match mark {
            Mark::Line(col) => area
                .draw(&PathElement::new(vec![(x, y), (x + 24, y)], col.stroke_width(3)))
                .map_err(err)?,
            Mark::Dashed => {
                for dx in [0, 10, 20] {
                    area.draw(&PathElement::new(
                        vec![(x + dx, y), (x + dx + 5, y)],
                        BLACK.stroke_width(1),
                    ))
                    .map_err(err)?;
                }
            }
            Mark::Series(s) => {
                let style = colour(*s).stroke_width(2);
                match DASHES[s % DASHES.len()] {
                    None => area
                        .draw(&PathElement::new(vec![(x, y), (x + 24, y)], style))
                        .map_err(err)?,
                    Some((dash, gap)) => {
                        let mut at = 0;
                        while at < 24 {
                            let end = (at + dash as i32).min(24);
                            area.draw(&PathElement::new(vec![(x + at, y), (x + end, y)], style))
                                .map_err(err)?;
                            at = end + gap as i32;
                        }
                    }
                }
                draw_markers!(area, *s, std::iter::once((x + 12, y)), draw)?;
            }
            Mark::Returned => {
                area.draw(&Circle::new(
                    (x + 12, y),
                    RETURNED_RADIUS + 1,
                    BLACK.stroke_width(1),
                ))
                .map_err(err)?;
                area.draw(&Circle::new(
                    (x + 12, y),
                    RETURNED_RADIUS - 1,
                    BLACK.mix(0.5).stroke_width(3),
                ))
                .map_err(err)?;
            }
        }
        area.draw(&Text::new(
            label.clone(),
            (x + 32, y),
            TextStyle::from(("sans-serif", 16).into_font()).pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(err)?;
    }
    Ok(())
}

fn err(e: impl std::fmt::Display) -> String {
    format!("plot: {e}")
}

/// The decades enclosing the positive finite values of `values` (a default when none).
fn decade_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        return (1e-12, 1.0);
    }
    let lo = 10f64.powf(lo.log10().floor());
    let hi = 10f64.powf(hi.log10().ceil());
    if hi > lo {
        (lo, hi)
    } else {
        (lo / 10.0, lo * 10.0)
    }
}

/// Most series drawn in one panel of a comparison plot; more are faceted ([`facets`]).
pub const MAX_SERIES: usize = 6;

/// The panels of `n` series: ⌈n / [`MAX_SERIES`]⌉ consecutive ranges of the series
/// indices (one, empty, for none), their sizes differing by at most one, every series
/// in exactly one.
pub fn facets(n: usize) -> Vec<Range<usize>> {
    let panels = n.div_ceil(MAX_SERIES).max(1);
    let (base, extra) = (n / panels, n % panels);
    let mut start = 0;
    (0..panels)
        .map(|k| {
            let len = base + usize::from(k < extra);
            start += len;
            start - len..start
        })
        .collect()
}

/// The chart area of one panel: plotters' SVG drawing area.
type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// A plot of `n` series faceted into the panels of [`facets`], stacked vertically, each
/// of [`SIZE`] with its legend to the right. `panel` draws the series of a range on the
/// chart area under a caption (the plot's `caption`, with "panel k of m" when there
/// are several) and returns its legend entries. Callers give every panel the same axis
/// ranges, and a series keeps its index (colour, dash, marker) in whichever panel.
fn faceted(
    n: usize,
    caption: &str,
    mut panel: impl FnMut(&Area, Range<usize>, String) -> Result<Vec<(String, Mark)>, String>,
) -> Result<String, String> {
    let parts = facets(n);
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (SIZE.0, SIZE.1 * parts.len() as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        for (k, (area, range)) in root.split_evenly((parts.len(), 1)).iter().zip(&parts).enumerate() {
            let (left, right) = area.split_horizontally(CHART_WIDTH);
            let title = if parts.len() == 1 {
                caption.to_string()
            } else {
                format!("{caption} (panel {} of {})", k + 1, parts.len())
            };
            let entries = panel(&left, range.clone(), title)?;
            legend(&right, &entries)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// Radius in pixels of the "returned" marker of the convergence plot: larger than any
/// series marker, so that it rings the curve's end when the two coincide.
const RETURNED_RADIUS: i32 = 10;

/// The median, over the runs that started, of solver entry `solver`'s effort and final
/// cost at `level`: where the solver returned, whatever its best point so far. A
/// non-finite final cost counts as +∞. `None` when no run started.
fn returned_point(c: &Comparison, level: usize, solver: usize) -> Option<(f64, f64)> {
    let started: Vec<_> = c
        .runs_of(level, solver)
        .into_iter()
        .filter_map(|r| {
            r.run
                .as_ref()
                .map(|run| (r.effort() as f64, run.record.final_cost))
        })
        .collect();
    let effort = quantiles(started.iter().map(|(e, _)| *e))?.median;
    let cost = quantiles(
        started
            .iter()
            .map(|(_, c)| if c.is_finite() { *c } else { f64::INFINITY }),
    )?
    .median;
    Some((effort, cost))
}

/// The caption of a comparison plot of level `level`.
fn caption(c: &Comparison, level: usize, title: &str) -> String {
    format!("{title}: {}", level_title(c.levels[level]))
}

/// The convergence plot of start level `level`, titled by `title`: per solver the
/// median and quartile band over runs of the best cost so far, and a hollow ring
/// where the solver returned (`returned_point`), faceted by [`facets`].
pub fn convergence(c: &Comparison, level: usize, title: &str) -> Result<String, String> {
    let max = c.max_effort(level).max(10);
    let budgets = log_grid(max, GRID_POINTS);
    let bands: Vec<_> = (0..c.solvers.len()).map(|s| c.band(level, s, &budgets)).collect();
    let returned: Vec<_> = (0..c.solvers.len())
        .map(|s| returned_point(c, level, s))
        .collect();
    let reference = quantiles(c.references.iter().map(|r| r.cost)).map(|q| q.median);
    let (lo, hi) = decade_range(
        bands
            .iter()
            .flat_map(|b| b.lower.iter().chain(&b.upper).copied())
            .chain(returned.iter().flatten().map(|p| p.1))
            .chain(reference),
    );
    let clamp = |v: f64| if v.is_finite() { v.clamp(lo, hi) } else { hi };
    faceted(
        c.solvers.len(),
        &caption(c, level, title),
        |area, series, caption| {
            let mut entries: Vec<(String, Mark)> = Vec::new();
            let mut chart = ChartBuilder::on(area)
                .caption(caption, ("sans-serif", 22))
                .margin(15)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d((1f64..max as f64).log_scale(), (lo..hi).log_scale())
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("effort: residual evaluations, a Jacobian as n")
                .y_desc("cost ½‖r‖², best so far")
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .label_style(("sans-serif", 16))
                .axis_desc_style(("sans-serif", 16))
                .draw()
                .map_err(err)?;
            for s in series.clone() {
                let band = &bands[s];
                if band.budgets.is_empty() {
                    continue;
                }
                let x = |b: usize| b as f64;
                let outline: Vec<(f64, f64)> = band
                    .budgets
                    .iter()
                    .zip(&band.upper)
                    .map(|(b, v)| (x(*b), clamp(*v)))
                    .chain(
                        band.budgets
                            .iter()
                            .zip(&band.lower)
                            .rev()
                            .map(|(b, v)| (x(*b), clamp(*v))),
                    )
                    .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        outline,
                        colour(s).mix(0.15).filled(),
                    )))
                    .map_err(err)?;
            }
            for s in series.clone() {
                let band = &bands[s];
                if band.budgets.is_empty() {
                    continue;
                }
                let median: Vec<(f64, f64)> = band
                    .budgets
                    .iter()
                    .zip(&band.median)
                    .map(|(b, v)| (*b as f64, clamp(*v)))
                    .collect();
                draw_series_styled(&mut chart, s, &median)?;
                entries.push((c.solvers[s].label.clone(), Mark::Series(s)));
            }
            for s in series.clone() {
                if let Some((effort, cost)) = returned[s] {
                    let at = (effort.clamp(1.0, max as f64), clamp(cost));
                    chart
                        .draw_series([
                            Circle::new(at, RETURNED_RADIUS + 1, BLACK.stroke_width(1)),
                            Circle::new(at, RETURNED_RADIUS - 1, colour(s).stroke_width(3)),
                        ])
                        .map_err(err)?;
                }
            }
            if returned[series].iter().any(Option::is_some) {
                entries.push(("returned (median)".into(), Mark::Returned));
            }
            if let Some(r) = reference.filter(|r| r.is_finite() && *r > 0.0) {
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(1.0, clamp(r)), (max as f64, clamp(r))],
                        6,
                        4,
                        BLACK.stroke_width(1),
                    ))
                    .map_err(err)?;
                entries.push(("reference cost (median)".into(), Mark::Dashed));
            }
            Ok(entries)
        },
    )
}

/// The steps of an ECDF from `x0` to `x1` as a polyline: (x0, `start`), then at each
/// (x, fraction) of `steps` (ascending x > x0) a vertical step, then on to x1.
fn step_line(x0: f64, x1: f64, start: f64, steps: impl IntoIterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let mut points = vec![(x0, start)];
    let mut last = start;
    for (at, fraction) in steps {
        if at <= x0 {
            continue;
        }
        points.push((at, last));
        points.push((at, fraction));
        last = fraction;
    }
    points.push((x1, last));
    points
}

/// The axes of an ECDF plot: a log x axis over `range` described by `x`, y the
/// fraction described by `y`.
struct EcdfAxes<'a> {
    range: (f64, f64),
    x: &'a str,
    y: &'a str,
}

/// An ECDF plot of start level `level`, titled by `title`, faceted by [`facets`]:
/// `line(s)` is series s's polyline, every panel on the same `axes`.
fn ecdf_plot(
    c: &Comparison,
    level: usize,
    title: &str,
    axes: &EcdfAxes,
    line: &dyn Fn(usize) -> Vec<(f64, f64)>,
) -> Result<String, String> {
    faceted(
        c.solvers.len(),
        &caption(c, level, title),
        |area, series, caption| ecdf_panel(c, area, series, caption, axes, line),
    )
}

/// One panel of [`ecdf_plot`]: `series` on `axes`.
fn ecdf_panel(
    c: &Comparison,
    area: &Area,
    series: Range<usize>,
    caption: String,
    axes: &EcdfAxes,
    line: &dyn Fn(usize) -> Vec<(f64, f64)>,
) -> Result<Vec<(String, Mark)>, String> {
    let (x0, x1) = axes.range;
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((x0..x1).log_scale(), 0f64..1.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(axes.x)
        .y_desc(axes.y)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| format!("{v:.1}"))
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    let mut entries = Vec::new();
    for s in series {
        draw_series_styled(&mut chart, s, &line(s))?;
        entries.push((c.solvers[s].label.clone(), Mark::Series(s)));
    }
    Ok(entries)
}

/// The runtime ECDF plot of start level `level`, titled by `title`, faceted by [`facets`].
pub fn ecdf(c: &Comparison, level: usize, title: &str) -> Result<String, String> {
    let max = c.max_effort(level).max(10) as f64;
    let ecdfs: Vec<_> = (0..c.solvers.len()).map(|s| c.ecdf(level, s)).collect();
    let line = |s: usize| {
        let e = &ecdfs[s];
        step_line(
            1.0,
            max,
            e.fraction_at(1),
            e.steps().into_iter().map(|(at, f)| (at as f64, f)),
        )
    };
    let axes = EcdfAxes {
        range: (1.0, max),
        x: "effort: residual evaluations, a Jacobian as n",
        y: "fraction of (run, target) pairs reached",
    };
    ecdf_plot(c, level, title, &axes, &line)
}

/// The wall times (s) of solver entry `solver`'s successful runs at `level`, ascending:
/// success is judged on the returned result, so a successful run reached it at its
/// whole solve time.
pub fn success_times(c: &Comparison, level: usize, solver: usize) -> Vec<f64> {
    let mut times: Vec<f64> = c
        .runs_of(level, solver)
        .into_iter()
        .filter(|r| r.outcome == Outcome::Success)
        .filter_map(|r| r.run.as_ref().map(|run| run.record.solve_seconds))
        .collect();
    times.sort_by(f64::total_cmp);
    times
}

/// The wall-time ECDF of start level `level`, titled by `title`: per solver, the
/// fraction of its runs that succeeded within wall time t ([`success_times`]), log t,
/// faceted by [`facets`].
pub fn time_ecdf(c: &Comparison, level: usize, title: &str) -> Result<String, String> {
    let (x0, x1) = decade_range(
        c.runs
            .iter()
            .filter(|r| r.level == level)
            .filter_map(|r| r.run.as_ref().map(|run| run.record.solve_seconds)),
    );
    let line = |s: usize| {
        let runs = c.runs_of(level, s).len().max(1) as f64;
        let times = success_times(c, level, s);
        let below = times.iter().filter(|t| **t <= x0).count() as f64 / runs;
        step_line(
            x0,
            x1,
            below,
            times.iter().enumerate().map(|(i, t)| (*t, (i + 1) as f64 / runs)),
        )
    };
    let axes = EcdfAxes {
        range: (x0, x1),
        x: "wall time of the solve (s)",
        y: "fraction of runs succeeded",
    };
    ecdf_plot(c, level, title, &axes, &line)
}

/// `mrrcal design`'s plot: the predicted RMS position error (m, log scale) against K
/// for the designed set and the median random set; `points` are (K, designed, random),
/// a missing value (singular information) left out of its curve.
pub fn predicted_rms_against_k(points: &[(usize, Option<f64>, Option<f64>)]) -> Result<String, String> {
    let positive = |v: &Option<f64>| v.filter(|v| v.is_finite() && *v > 0.0);
    let (lo, hi) = decade_range(
        points
            .iter()
            .flat_map(|(_, d, r)| [positive(d), positive(r)])
            .flatten(),
    );
    let k0 = points.iter().map(|p| p.0).min().unwrap_or(0) as f64;
    let k1 = (points.iter().map(|p| p.0).max().unwrap_or(1) as f64).max(k0 + 1.0);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (left, right) = root.split_horizontally(CHART_WIDTH);
        let mut chart = ChartBuilder::on(&left)
            .caption(
                "Predicted RMS position error against the number of postures",
                ("sans-serif", 22),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(k0..k1, (lo..hi).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("postures K")
            .y_desc("predicted RMS position error (m)")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| tick(*v))
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(err)?;
        let mut entries = Vec::new();
        for (i, label) in ["designed", "random (median of 20)"].into_iter().enumerate() {
            let col = colour(i);
            let curve: Vec<(f64, f64)> = points
                .iter()
                .filter_map(|(k, d, r)| positive(if i == 0 { d } else { r }).map(|v| (*k as f64, v)))
                .collect();
            chart
                .draw_series(LineSeries::new(curve.clone(), col.stroke_width(2)))
                .map_err(err)?;
            chart
                .draw_series(curve.into_iter().map(|p| Circle::new(p, 3, col.filled())))
                .map_err(err)?;
            entries.push((label.to_string(), Mark::Line(col)));
        }
        legend(&right, &entries)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_and_decades() {
        assert_eq!(tick(100.0), "10²");
        assert_eq!(tick(1.0), "10⁰");
        assert_eq!(tick(1e-5), "10⁻⁵");
        assert_eq!(tick(1e15), "10¹⁵");
        assert_eq!(tick(2e3), "2×10³");
        assert_eq!(tick(5e-7), "5×10⁻⁷");
        assert_eq!(decade_range([3e-9, 0.0, f64::NAN, 4e-3]), (1e-9, 1e-2));
        assert_eq!(decade_range([f64::NAN]), (1e-12, 1.0));
    }

    /// On one step curve, every series of a 12-series study puts its markers at x
    /// positions no other series uses, each on the curve.
    #[test]
    fn coincident_curves_get_markers_apart() {
        let curve = [(1.0, 0.0), (10.0, 0.0), (10.0, 0.5), (1000.0, 0.5)];
        let mut xs: Vec<f64> = Vec::new();
        for s in 0..12 {
            let marks = marker_points(&curve, s);
            assert_eq!(marks.len(), MARKERS_PER_CURVE);
            for (x, y) in marks {
                assert!((1.0..=1000.0).contains(&x));
                assert_eq!(y, if x < 10.0 { 0.0 } else { 0.5 }, "{x}");
                xs.push(x);
            }
        }
        xs.sort_by(f64::total_cmp);
        assert!(xs.windows(2).all(|w| w[1] > w[0] * 1.001), "{xs:?}");
    }
}
