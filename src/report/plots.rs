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
use crate::compare::Comparison;
use crate::report::markdown::level_title;
use plotters::coord::combinators::IntoLogRange;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

pub mod calibration;

/// Plot size in pixels.
const SIZE: (u32, u32) = (1000, 560);
/// Width of the chart; the legend is drawn to its right, never over the data.
const CHART_WIDTH: u32 = 780;
/// Budgets sampled per convergence curve.
const GRID_POINTS: usize = 120;

/// Tableau 10, the solvers' colours in order (cycled).
const PALETTE: [RGBColor; 10] = [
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
];

fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Tick label of a log axis: `1e-5`, `100`, `1e4`.
fn tick(v: f64) -> String {
    if (1.0..1e4).contains(&v) && v.fract() == 0.0 {
        format!("{v:.0}")
    } else {
        let e = format!("{v:.0e}");
        e.replace("e0", "").trim_end_matches('e').to_string()
    }
}

/// How a legend entry is drawn.
enum Mark {
    Line(RGBColor),
    Dashed,
    /// Series s of a comparison plot, drawn as [`draw_series_styled`] draws it.
    Series(usize),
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
/// curves do not put theirs on the same spot).
const MARKERS_PER_CURVE: usize = 7;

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
    if points.len() > 1 {
        let step = (points.len() / MARKERS_PER_CURVE).max(1);
        let offset = (s * step / 3) % step;
        draw_markers!(
            chart,
            s,
            points.iter().copied().skip(offset).step_by(step),
            draw_series
        )?;
    }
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

/// The convergence plot of start level `level`, titled by `title`.
pub fn convergence(c: &Comparison, level: usize, title: &str) -> Result<String, String> {
    let max = c.max_effort(level).max(10);
    let budgets = log_grid(max, GRID_POINTS);
    let bands: Vec<_> = (0..c.solvers.len()).map(|s| c.band(level, s, &budgets)).collect();
    let reference = quantiles(c.references.iter().map(|r| r.cost)).map(|q| q.median);
    let (lo, hi) = decade_range(
        bands
            .iter()
            .flat_map(|b| b.lower.iter().chain(&b.upper).copied())
            .chain(reference),
    );
    let clamp = |v: f64| if v.is_finite() { v.clamp(lo, hi) } else { hi };
    let mut svg = String::new();
    let mut entries: Vec<(String, Mark)> = Vec::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (left, right) = root.split_horizontally(CHART_WIDTH);
        let mut chart = ChartBuilder::on(&left)
            .caption(
                format!("{title}: {}", level_title(c.levels[level])),
                ("sans-serif", 22),
            )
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
        for (s, band) in bands.iter().enumerate() {
            if band.budgets.is_empty() {
                continue;
            }
            let col = colour(s);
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
                .draw_series(std::iter::once(Polygon::new(outline, col.mix(0.15).filled())))
                .map_err(err)?;
            let median: Vec<(f64, f64)> = band
                .budgets
                .iter()
                .zip(&band.median)
                .map(|(b, v)| (x(*b), clamp(*v)))
                .collect();
            draw_series_styled(&mut chart, s, &median)?;
            entries.push((c.solvers[s].label.clone(), Mark::Series(s)));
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
        legend(&right, &entries)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// The runtime ECDF plot of start level `level`, titled by `title`.
pub fn ecdf(c: &Comparison, level: usize, title: &str) -> Result<String, String> {
    let max = c.max_effort(level).max(10);
    let mut svg = String::new();
    let mut entries: Vec<(String, Mark)> = Vec::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (left, right) = root.split_horizontally(CHART_WIDTH);
        let mut chart = ChartBuilder::on(&left)
            .caption(
                format!("{title}: {}", level_title(c.levels[level])),
                ("sans-serif", 22),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d((1f64..max as f64).log_scale(), 0f64..1.0)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("effort: residual evaluations, a Jacobian as n")
            .y_desc("fraction of (run, target) pairs reached")
            .x_label_formatter(&|v| tick(*v))
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(err)?;
        for s in 0..c.solvers.len() {
            let e = c.ecdf(level, s);
            let mut points = vec![(1.0, e.fraction_at(1))];
            let mut last = points[0].1;
            for (at, fraction) in e.steps() {
                if at <= 1 {
                    continue;
                }
                points.push((at as f64, last));
                points.push((at as f64, fraction));
                last = fraction;
            }
            points.push((max as f64, last));
            draw_series_styled(&mut chart, s, &points)?;
            entries.push((c.solvers[s].label.clone(), Mark::Series(s)));
        }
        legend(&right, &entries)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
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
        assert_eq!(tick(100.0), "100");
        assert_eq!(tick(1e-5), "1e-5");
        assert_eq!(tick(1e5), "1e5");
        assert_eq!(decade_range([3e-9, 0.0, f64::NAN, 4e-3]), (1e-9, 1e-2));
        assert_eq!(decade_range([f64::NAN]), (1e-12, 1.0));
    }
}
