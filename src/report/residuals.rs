//! Residuals per measurement (`calibrate --residuals res.csv`): which postures fit
//! badly, which look like outliers, which the fit leans on.
//!
//! For measurement i with weighted residual block r_i (the problem's rows, Eq. 5.4's
//! w₁, w₂): the normalised residual is ‖r_i‖ / (σ̂ √kᵢ), kᵢ its rows and
//! σ̂² = ‖r‖² / (m − p) over the fit; the leverage is hᵢ = Σ over its rows of the
//! hat-matrix diagonal of J (H = J (JᵀJ)⁺ Jᵀ = U Uᵀ, U the left singular vectors of
//! the retained singular values), whose mean over measurements is p / M. Flags:
//! `outlier` when the robust z-score 0.6745 (‖r_i‖ − median) / MAD of the fit's
//! residual norms exceeds 3.5 (Iglewicz & Hoaglin, 1993); `high-leverage` when
//! hᵢ > 3 p / M; `out-of-range` for a validation pose outside the joint ranges of
//! the fit.

use mrrcal_problems::accuracy::{errors_under, MeasurementError};
use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::measurement::Dataset;
use mrrcal_problems::robot::Robot;
use mrrcal_solvers::problem::{Jacobian, Vector};
use std::collections::BTreeSet;

/// The robust z-score above which a residual is flagged `outlier`.
pub const OUTLIER_Z: f64 = 3.5;
/// How many times the mean leverage p / M flags `high-leverage`.
pub const HIGH_LEVERAGE: f64 = 3.0;

/// One measurement's row of the residuals file.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualRow {
    /// `fit` or `validation`.
    pub set: &'static str,
    /// Line in its file (1-based, the header is line 1).
    pub line: usize,
    /// The error of the calibrated model.
    pub error: MeasurementError,
    /// ‖r_i‖ / (σ̂ √kᵢ).
    pub normalised: f64,
    /// Robust z-score of ‖r_i‖ against the fit's residual norms.
    pub z: f64,
    /// Leverage hᵢ (fit rows only).
    pub leverage: Option<f64>,
    /// `outlier`, `high-leverage`, `out-of-range`.
    pub flags: Vec<&'static str>,
}

fn block_norm(e: &MeasurementError, w: Weights) -> f64 {
    let position: f64 = e.position.iter().map(|p| (w.position * p).powi(2)).sum();
    let orientation = e.orientation.map_or(0.0, |a| (w.orientation * a).powi(2));
    (position + orientation).sqrt()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The rows of the fit (`measured`, in the problem's order) and of `validation` for
/// the model at x; `in_range` holds the validation poses within the fit's ranges.
pub fn residual_rows(
    problem: &CalibrationProblem,
    x: &Vector,
    measured: &Dataset,
    validation: Option<&Dataset>,
    in_range: Option<&Dataset>,
) -> Vec<ResidualRow> {
    let robot: Robot = problem.corrected_robot(x);
    let w = problem.weights();
    let fit_errors = errors_under(&robot, measured, problem.gravity());
    let norms: Vec<f64> = fit_errors.iter().map(|e| block_norm(e, w)).collect();
    let rows_per = problem.rows_per_measurement();
    let m = norms.len() * rows_per;
    let p = problem.layout().len();
    let sigma = (norms.iter().map(|n| n * n).sum::<f64>() / (m.saturating_sub(p)).max(1) as f64).sqrt();
    let med = median(&mut norms.clone());
    let mad = median(&mut norms.iter().map(|n| (n - med).abs()).collect::<Vec<_>>());
    let z = |n: f64| if mad > 0.0 { 0.6745 * (n - med) / mad } else { 0.0 };
    let leverages = leverages(problem, x, norms.len());
    let mean_leverage = p as f64 / norms.len().max(1) as f64;
    let row = |set, line, error: MeasurementError, leverage: Option<f64>, out_of_range: bool| {
        let k = rows_per;
        let norm = block_norm(&error, w);
        let zi = z(norm);
        let mut flags = Vec::new();
        if zi > OUTLIER_Z {
            flags.push("outlier");
        }
        if leverage.is_some_and(|h| h > HIGH_LEVERAGE * mean_leverage) {
            flags.push("high-leverage");
        }
        if out_of_range {
            flags.push("out-of-range");
        }
        ResidualRow {
            set,
            line,
            normalised: norm / (sigma * (k.max(1) as f64).sqrt()),
            z: zi,
            leverage,
            error,
            flags,
        }
    };
    let mut out: Vec<ResidualRow> = fit_errors
        .into_iter()
        .zip(&measured.measurements)
        .enumerate()
        .map(|(i, (e, m))| row("fit", m.line, e, leverages.as_ref().map(|h| h[i]), false))
        .collect();
    if let Some(v) = validation {
        let inside: Option<BTreeSet<usize>> =
            in_range.map(|d| d.measurements.iter().map(|m| m.line).collect());
        for (e, m) in errors_under(&robot, v, problem.gravity())
            .into_iter()
            .zip(&v.measurements)
        {
            let outside = inside.as_ref().is_some_and(|s| !s.contains(&m.line));
            out.push(row("validation", m.line, e, None, outside));
        }
    }
    out
}

/// hᵢ per measurement from the thin SVD of J(x); None when J cannot be evaluated.
fn leverages(problem: &CalibrationProblem, x: &Vector, measurements: usize) -> Option<Vec<f64>> {
    let j = problem.jacobian(x).ok()?;
    let svd = j.svd(true, false);
    let u = svd.u?;
    let largest = svd.singular_values.max();
    let rows_per = problem.rows_per_measurement();
    let kept: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&k| svd.singular_values[k] > 1e-8 * largest)
        .collect();
    Some(
        (0..measurements)
            .map(|i| {
                (i * rows_per..(i + 1) * rows_per)
                    .map(|r| kept.iter().map(|&k| u[(r, k)].powi(2)).sum::<f64>())
                    .sum()
            })
            .collect(),
    )
}

/// The residuals file: one row per measurement (per sphere centre of three-point data).
pub fn to_csv(rows: &[ResidualRow]) -> String {
    let mut out = String::from(
        "set,line,point,position_error_m,position_error_mm,rotation_error_rad,rotation_error_deg,normalised,robust_z,leverage,flags\n",
    );
    for r in rows {
        for (k, p) in r.error.position.iter().enumerate() {
            out.push_str(&format!(
                "{},{},{},{:e},{:.6},{},{},{:.4},{:.4},{},{}\n",
                r.set,
                r.line,
                k + 1,
                p,
                p * 1e3,
                r.error.orientation.map(|a| format!("{a:e}")).unwrap_or_default(),
                r.error
                    .orientation
                    .map(|a| format!("{:.6}", a.to_degrees()))
                    .unwrap_or_default(),
                r.normalised,
                r.z,
                r.leverage.map(|h| format!("{h:.4}")).unwrap_or_default(),
                r.flags.join(" ")
            ));
        }
    }
    out
}

/// The console lines: the worst fit rows and the counts of flagged rows.
pub fn summary(rows: &[ResidualRow]) -> String {
    let mut fit: Vec<&ResidualRow> = rows.iter().filter(|r| r.set == "fit").collect();
    fit.sort_by(|a, b| b.z.total_cmp(&a.z));
    let worst: Vec<String> = fit
        .iter()
        .take(3)
        .map(|r| {
            let worst = r.error.position.iter().copied().fold(0.0, f64::max);
            format!("line {} ({:.3} mm, z {:.1})", r.line, worst * 1e3, r.z)
        })
        .collect();
    let count = |flag: &str| rows.iter().filter(|r| r.flags.contains(&flag)).count();
    format!(
        "residuals: worst fitted rows {}; flagged: {} outlier (robust z > {OUTLIER_Z}), {} high-leverage, {} out-of-range\n",
        worst.join(", "),
        count("outlier"),
        count("high-leverage"),
        count("out-of-range")
    )
}
