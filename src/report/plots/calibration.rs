//! The plots of the calibration report (`calibrate --report`, [`crate::report::calibration`]),
//! in the comparison plots' style: the same palette, fonts and legend column.
//!
//! - [`posture_errors`]: the position error of every posture before and after the
//!   calibration, as bars, one panel per dataset (fit, validation).
//! - [`joint_errors`]: the error after calibration against each joint value, one
//!   panel per joint variable: a trend or a period in a panel shows a model term the
//!   calibration lacks (a missing joint offset, a gear error, compliance).
//! - [`parameters`]: the identified parameters with ±1 standard-error bars, one panel
//!   per unit group (lengths in mm, angles in mdeg).

use super::{colour, decade_range, err, legend, tick, Mark, CHART_WIDTH, PALETTE};
use plotters::coord::combinators::IntoLogRange;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Width of every calibration plot (the comparison's).
const WIDTH: u32 = super::SIZE.0;
/// The colour of "before" (the palette's grey).
const BEFORE: RGBColor = PALETTE[9];

/// One panel of [`posture_errors`]: the errors of one dataset's postures, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct PosturePanel {
    /// The panel's title (`fit, 40 poses`).
    pub title: String,
    /// Error of each posture before calibration (mm).
    pub before: Vec<f64>,
    /// Error of each posture after calibration (mm).
    pub after: Vec<f64>,
}

/// One panel of [`joint_errors`]: (joint value, error after) of every posture.
#[derive(Debug, Clone, PartialEq)]
pub struct JointPanel {
    /// The axis description (`q2 (deg)`).
    pub axis: String,
    /// Fit postures: (joint value, error in mm).
    pub fit: Vec<(f64, f64)>,
    /// Validation postures: (joint value, error in mm).
    pub validation: Vec<(f64, f64)>,
}

/// One panel of [`parameters`]: the parameters of one unit.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterPanel {
    /// The panel's title (`lengths (mm)`).
    pub title: String,
    /// Parameter names, top to bottom.
    pub names: Vec<String>,
    /// Identified values, in the panel's unit.
    pub values: Vec<f64>,
    /// Standard errors, in the panel's unit, when known.
    pub errors: Vec<Option<f64>>,
}

/// Upper end of a linear axis from 0 holding `values` (1 when there are none).
fn upper(values: impl IntoIterator<Item = f64>) -> f64 {
    let hi = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    if hi > 0.0 {
        1.05 * hi
    } else {
        1.0
    }
}

/// The caption's font, as the comparison's.
fn caption() -> (&'static str, u32) {
    ("sans-serif", 20)
}

/// Bars of the error per posture before (grey) and after (colour 0) on a log scale
/// (the decades enclosing the errors), one panel per dataset stacked vertically.
pub fn posture_errors(panels: &[PosturePanel]) -> Result<String, String> {
    let height = 60 + 300 * panels.len().max(1) as u32;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (left, right) = root.split_horizontally(CHART_WIDTH);
        let areas = left.split_evenly((panels.len().max(1), 1));
        for (panel, area) in panels.iter().zip(&areas) {
            let n = panel.after.len();
            // Log scale: the errors after are often a hundredth of those before.
            let (lo, hi) = decade_range(panel.before.iter().chain(&panel.after).copied());
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, caption())
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(0.5f64..n as f64 + 0.5, (lo..hi).log_scale())
                .map_err(err)?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_desc("posture (file order)")
                .y_desc("position error (mm)")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_label_formatter(&|v| tick(*v))
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 15))
                .draw()
                .map_err(err)?;
            let bar = |k: usize, v: f64, from: f64, to: f64, col: RGBColor| {
                let x = k as f64 + 1.0;
                let v = if v.is_finite() { v.clamp(lo, hi) } else { lo };
                Rectangle::new([(x + from, lo), (x + to, v)], col.filled())
            };
            chart
                .draw_series(
                    panel
                        .before
                        .iter()
                        .enumerate()
                        .map(|(k, v)| bar(k, *v, -0.4, 0.0, BEFORE)),
                )
                .map_err(err)?;
            chart
                .draw_series(
                    panel
                        .after
                        .iter()
                        .enumerate()
                        .map(|(k, v)| bar(k, *v, 0.0, 0.4, colour(0))),
                )
                .map_err(err)?;
        }
        legend(
            &right,
            &[
                ("before calibration".into(), Mark::Line(BEFORE)),
                ("after calibration".into(), Mark::Line(colour(0))),
            ],
        )?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// Scatter of the error after calibration against each joint value, three panels a
/// row; fit postures in colour 0, validation postures in colour 1.
pub fn joint_errors(panels: &[JointPanel]) -> Result<String, String> {
    let columns = panels.len().clamp(1, 3);
    let rows = panels.len().div_ceil(columns).max(1);
    let height = 40 + 280 * rows as u32;
    let hi = upper(
        panels
            .iter()
            .flat_map(|p| p.fit.iter().chain(&p.validation).map(|(_, e)| *e)),
    );
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (left, right) = root.split_horizontally(CHART_WIDTH);
        let areas = left.split_evenly((rows, columns));
        for (panel, area) in panels.iter().zip(&areas) {
            let (lo, top) = panel
                .fit
                .iter()
                .chain(&panel.validation)
                .map(|(q, _)| *q)
                .filter(|q| q.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
                    (a.min(q), b.max(q))
                });
            let (lo, top) = if lo < top {
                let pad = 0.03 * (top - lo);
                (lo - pad, top + pad)
            } else if lo.is_finite() {
                (lo - 1.0, lo + 1.0)
            } else {
                (0.0, 1.0)
            };
            let mut chart = ChartBuilder::on(area)
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(55)
                .build_cartesian_2d(lo..top, 0f64..hi)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc(panel.axis.as_str())
                .y_desc("error after (mm)")
                .x_labels(5)
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 14))
                .draw()
                .map_err(err)?;
            for (points, col) in [(&panel.fit, colour(0)), (&panel.validation, colour(1))] {
                chart
                    .draw_series(
                        points
                            .iter()
                            .filter(|(q, e)| q.is_finite() && e.is_finite())
                            .map(|(q, e)| Circle::new((*q, e.clamp(0.0, hi)), 3, col.mix(0.7).filled())),
                    )
                    .map_err(err)?;
            }
        }
        let mut entries = vec![("fit postures".to_string(), Mark::Line(colour(0)))];
        if panels.iter().any(|p| !p.validation.is_empty()) {
            entries.push(("validation postures".into(), Mark::Line(colour(1))));
        }
        legend(&right, &entries)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// Horizontal bars of the identified parameters with ±1 standard-error whiskers, one
/// panel per unit group stacked vertically, names at the left.
pub fn parameters(panels: &[ParameterPanel]) -> Result<String, String> {
    const ROW: u32 = 22;
    const NAMES: u32 = 230;
    let heights: Vec<u32> = panels.iter().map(|p| 110 + ROW * p.names.len() as u32).collect();
    let height = heights.iter().sum::<u32>().max(100);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut rest = root.clone();
        for (panel, h) in panels.iter().zip(&heights) {
            let (area, below) = rest.split_vertically(*h);
            rest = below;
            let n = panel.names.len();
            let reach = panel
                .values
                .iter()
                .zip(&panel.errors)
                .map(|(v, e)| v.abs() + e.unwrap_or(0.0))
                .filter(|r| r.is_finite())
                .fold(0.0f64, f64::max);
            let reach = if reach > 0.0 { 1.1 * reach } else { 1.0 };
            let (labels, chart_area) = area.split_horizontally(NAMES);
            let mut chart = ChartBuilder::on(&chart_area)
                .caption(&panel.title, caption())
                .margin(12)
                .x_label_area_size(40)
                .build_cartesian_2d(-reach..reach, -0.5f64..n as f64 - 0.5)
                .map_err(err)?;
            chart
                .configure_mesh()
                .disable_y_mesh()
                .y_labels(0)
                .x_desc("identified value ± 1 standard error")
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 15))
                .draw()
                .map_err(err)?;
            // Row i from the top.
            let y = |i: usize| (n - 1 - i) as f64;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(0.0, -0.5), (0.0, n as f64 - 0.5)],
                    BLACK.stroke_width(1),
                )))
                .map_err(err)?;
            chart
                .draw_series(panel.values.iter().enumerate().map(|(i, v)| {
                    Rectangle::new(
                        [(0.0, y(i) - 0.3), (v.clamp(-reach, reach), y(i) + 0.3)],
                        colour(0).mix(0.6).filled(),
                    )
                }))
                .map_err(err)?;
            for (i, (v, e)) in panel.values.iter().zip(&panel.errors).enumerate() {
                let Some(e) = e.filter(|e| e.is_finite()) else {
                    continue;
                };
                let (a, b) = ((v - e).max(-reach), (v + e).min(reach));
                for segment in [
                    vec![(a, y(i)), (b, y(i))],
                    vec![(a, y(i) - 0.2), (a, y(i) + 0.2)],
                    vec![(b, y(i) - 0.2), (b, y(i) + 0.2)],
                ] {
                    chart
                        .draw_series(std::iter::once(PathElement::new(segment, BLACK.stroke_width(1))))
                        .map_err(err)?;
                }
            }
            let (x0, _) = labels.get_base_pixel();
            for (i, name) in panel.names.iter().enumerate() {
                let (_, py) = chart.backend_coord(&(0.0, y(i)));
                root.draw(&Text::new(
                    name.clone(),
                    (x0 + NAMES as i32 - 8, py),
                    TextStyle::from(("sans-serif", 14).into_font()).pos(Pos::new(HPos::Right, VPos::Center)),
                ))
                .map_err(err)?;
            }
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bar_and_name_is_drawn() {
        let svg = parameters(&[ParameterPanel {
            title: "lengths (mm)".into(),
            names: vec!["m1.dx".into(), "m2.dy".into()],
            values: vec![0.5, -0.25],
            errors: vec![Some(0.1), None],
        }])
        .unwrap();
        for name in ["m1.dx", "m2.dy"] {
            assert!(svg.contains(&format!(">\n{name}\n</text>")), "{svg}");
        }
        let bars = posture_errors(&[PosturePanel {
            title: "fit".into(),
            before: vec![1.0, 2.0, 3.0],
            after: vec![0.1, 0.2, f64::NAN],
        }])
        .unwrap();
        // The background and six bars (the legend's marks are lines); a NaN bar is
        // drawn at the axis, not dropped.
        assert_eq!(bars.matches("<rect").count(), 1 + 6, "{bars}");
        assert_eq!(upper([f64::NAN]), 1.0);
        assert_eq!(upper([2.0, 1.0]), 2.1);
    }
}
