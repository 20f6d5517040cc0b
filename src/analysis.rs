//! Identifiability of a calibration problem: the generic analysis of
//! [`mrrcal_solvers::identifiability`] on the calibration Jacobian at the nominal model
//! (x = 0), with the Cramér–Rao bound for the measurement noise and the validation
//! accuracy it predicts — `mrrcal analyze`, and a section of the `compare` report.
//!
//! # Noise model
//! The residual rows are weighted (`calibration.rs`): position rows w₁(p − p_m), rotation
//! rows w₂·log(R R_mᵀ). With measured coordinates of noise σ_pos and measured rotations
//! exp(ξ)·R with ξ ~ N(0, σ_rot² I) (as `simulate` makes them), the rows' noise is
//! σ_pos·w₁ and σ_rot·w₂. The Cramér–Rao covariance of the parameters is then
//! Cov = (Jᵀ W J)⁺, W = diag(1/σ_row²) ([`covariance_factor`]), independent of w₁, w₂ > 0.
//!
//! # Cost
//! J is factored once ([`Decomposition`]: QR of J, SVD of its n×n factor R); the
//! identifiability and, when every row has the same noise (position data, or pose data
//! with σ_rot·w₂ = σ_pos·w₁), the covariance come from that factorisation — otherwise
//! the weighted J is factored a second time. The covariance is kept as a factor G
//! (Cov = G Gᵀ, n×r), so each variance cᵀ Cov c = ‖Gᵀc‖² costs O(nr) and no n×n
//! matrix is formed: O(mn² + n³) in all, for 1200 parameters × 3000 rows a few seconds.
//!
//! # Predicted validation error
//! A calibrated model off by δ = x̂ − x_true, δ ~ N(0, Cov), is off at a validation
//! point by J_val,pos·δ (to first order), whose mean square is trace(J_val,pos Cov J_val,posᵀ).
//! The predicted RMS position error over the N validation points is
//!
//! RMS_pos = √( (1/N) Σₖ trace(Jₖ Cov Jₖᵀ) ),
//!
//! Jₖ the unweighted rows of point k (the 3 coordinates of a tip position or sphere
//! centre, or the 1 row of a distance), and likewise for the orientation with the 3
//! rotation rows of each pose. This is the error of the model; on validation data
//! measured with the same noise the observed mean square adds the noise's, d·σ² (d = 3
//! per point, 1 per distance, 3σ_rot² per rotation): `predicted_observed_*`. A point
//! whose rows are not all identifiable from the data (not in the row space of J: its
//! error depends on directions the data cannot see) has no prediction.

use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::measurement::{Dataset, MeasurementKind};
use mrrcal_solvers::identifiability::{analyze, covariance_factor, Identifiability, DEFAULT_RANK_TOLERANCE};
use mrrcal_solvers::linalg::Decomposition;
use mrrcal_solvers::problem::{Jacobian, Matrix, Residuals, Vector};
use serde::Serialize;
use std::fmt::Write;

/// A row c is identifiable (in the row space of J) when its component in the null
/// space is at most this fraction of it, in column-scaled coordinates.
pub const ESTIMABLE_TOLERANCE: f64 = 1e-6;

/// The identifiability of a calibration problem and what it predicts.
#[derive(Debug, Clone, Serialize)]
pub struct IdentifiabilityReport {
    /// Name of the identification dataset.
    pub dataset: String,
    /// Its kind (`position`, `pose`, …).
    pub kind: String,
    /// Its number of measurements.
    pub measurements: usize,
    /// Rank, singular values, κ, O1–O4, unidentifiable directions of the weighted
    /// Jacobian at x = 0.
    pub identifiability: Identifiability,
    /// Noise σ of measured coordinates assumed for the Cramér–Rao bound (m).
    pub noise_position: f64,
    /// Noise σ of measured rotations assumed for the Cramér–Rao bound (rad per axis).
    pub noise_rotation: f64,
    /// Cramér–Rao standard deviation of each identifiable singular direction vᵢᵀ(D x),
    /// i < r (units of the weighted residual: metres for w₁ = 1).
    pub direction_std: Vec<f64>,
    /// Cramér–Rao standard deviation of each parameter that the data identify on its
    /// own (m or rad); `None` where the parameter is tied to an unidentifiable direction.
    pub parameter_std: Vec<Option<f64>>,
    /// Name of the validation dataset, when given.
    pub validation: Option<String>,
    /// Predicted RMS position error of the calibrated model on the validation points (m).
    pub predicted_validation_rms_position: Option<f64>,
    /// Predicted RMS orientation error of the calibrated model on the validation poses (rad).
    pub predicted_validation_rms_orientation: Option<f64>,
    /// What the RMS position error observed on validation data with the same noise is
    /// predicted to be: √(RMS_pos² + dσ_pos²).
    pub predicted_observed_rms_position: Option<f64>,
    /// Likewise for the orientation: √(RMS_rot² + 3σ_rot²).
    pub predicted_observed_rms_orientation: Option<f64>,
    /// What could not be computed, and why.
    pub notes: Vec<String>,
}

/// Noise σ of each residual row of `problem` (σ_pos·w₁ for position rows, σ_rot·w₂ for
/// rotation rows), in the row order of its residual.
pub fn row_noise(problem: &CalibrationProblem, noise_position: f64, noise_rotation: f64) -> Vec<f64> {
    let w = problem.weights();
    let rows = problem.rows_per_measurement();
    let pattern: Vec<f64> = (0..rows)
        .map(|k| {
            if problem.dataset().kind.has_orientation() && k >= 3 {
                noise_rotation * w.orientation
            } else {
                noise_position * w.position
            }
        })
        .collect();
    pattern
        .iter()
        .copied()
        .cycle()
        .take(problem.num_residuals())
        .collect()
}

/// The null-space coordinates N = [vᵣ₊₁ … vₙ] (n×(n − r)) of the column-scaled J.
fn null_space(identifiability: &Identifiability) -> Matrix {
    let n = identifiability.num_params;
    let null =
        &identifiability.singular_vectors[identifiability.rank.min(identifiability.singular_vectors.len())..];
    Matrix::from_fn(n, null.len(), |j, i| null[i][j])
}

/// Whether each row cᵀ of `rows` is identifiable: c/D (column-scaled) has no component
/// in the null space beyond [`ESTIMABLE_TOLERANCE`] of its norm (one product with N).
fn estimable_rows(identifiability: &Identifiability, rows: &Matrix) -> Vec<bool> {
    let mut scaled = rows.clone();
    for (mut column, d) in scaled.column_iter_mut().zip(&identifiability.column_scales) {
        column /= *d;
    }
    let in_null = &scaled * null_space(identifiability);
    (0..rows.nrows())
        .map(|k| in_null.row(k).norm() <= ESTIMABLE_TOLERANCE * scaled.row(k).norm())
        .collect()
}

/// Mean over groups of rows of `jacobian` (each group a point or a rotation) of the
/// trace of Jₖ Cov Jₖᵀ = ‖Jₖ G‖²_F, or `None` if a row is not identifiable.
fn mean_group_variance(
    identifiability: &Identifiability,
    g: &Matrix,
    jacobian: &Matrix,
    groups: &[Vec<usize>],
) -> Option<f64> {
    let rows: Vec<usize> = groups.iter().flatten().copied().collect();
    let selected = jacobian.select_rows(&rows);
    if estimable_rows(identifiability, &selected).contains(&false) {
        return None;
    }
    let total = (&selected * g).norm_squared();
    Some(total / groups.len().max(1) as f64)
}

/// The one noise σ of every row, if they all have the same.
fn uniform(row_sigma: &[f64]) -> Option<f64> {
    let first = *row_sigma.first()?;
    row_sigma.iter().all(|s| *s == first).then_some(first)
}

/// The identifiability of `problem` at x = 0, the Cramér–Rao bound for measurement
/// noise σ_pos = `noise_pos` (m) and σ_rot = `noise_rot` (rad), and, with `validation`,
/// the validation accuracy it predicts (see the module doc). Zero noise is allowed
/// (exact measurements: the bound is 0).
pub fn identifiability_of(
    problem: &CalibrationProblem,
    noise_pos: f64,
    noise_rot: f64,
    validation: Option<&Dataset>,
) -> IdentifiabilityReport {
    let n = problem.num_params();
    let names: Vec<String> = problem.parameters().into_iter().map(|p| p.name).collect();
    let x0 = Vector::zeros(n);
    let mut notes = Vec::new();
    let jacobian = problem.jacobian(&x0).unwrap_or_else(|e| {
        notes.push(format!("the Jacobian could not be evaluated: {e}"));
        Matrix::from_element(problem.num_residuals(), n, f64::NAN)
    });
    let decomposition = Decomposition::of(&jacobian, DEFAULT_RANK_TOLERANCE);
    let identifiability = match &decomposition {
        Some(d) => Identifiability::of(d, &names),
        None => analyze(&jacobian, &names, DEFAULT_RANK_TOLERANCE),
    };
    let row_sigma = row_noise(problem, noise_pos, noise_rot);
    // Cov = G Gᵀ. One σ for every row: σ²(JᵀJ)⁺ from the same factorisation (the rank
    // decided on the column-scaled J is that of the column-scaled J/σ).
    let g = match (&decomposition, uniform(&row_sigma)) {
        (Some(_), Some(0.0)) => Some(Matrix::zeros(n, 0)),
        (Some(d), Some(sigma)) if sigma > 0.0 && sigma.is_finite() => Some(d.covariance_factor() * sigma),
        _ => covariance_factor(&jacobian, &row_sigma, DEFAULT_RANK_TOLERANCE),
    }
    .unwrap_or_else(|| Matrix::from_element(n, 1, f64::NAN));
    let direction_std = identifiability.singular_direction_std(&g);
    // Var xⱼ = ‖row j of G‖², where eⱼ is identifiable.
    // eⱼ/Dⱼ has the null-space share ‖row j of N‖.
    let null = null_space(&identifiability);
    let parameter_std = (0..n)
        .map(|j| (null.row(j).norm() <= ESTIMABLE_TOLERANCE).then(|| g.row(j).norm()))
        .collect();
    let mut report = IdentifiabilityReport {
        dataset: problem.dataset().name.clone(),
        kind: problem.dataset().kind.as_str().to_string(),
        measurements: problem.dataset().measurements.len(),
        identifiability,
        noise_position: noise_pos,
        noise_rotation: noise_rot,
        direction_std,
        parameter_std,
        validation: validation.map(|v| v.name.clone()),
        predicted_validation_rms_position: None,
        predicted_validation_rms_orientation: None,
        predicted_observed_rms_position: None,
        predicted_observed_rms_orientation: None,
        notes,
    };
    if let Some(v) = validation {
        predict_validation(problem, v, &g, &mut report);
    }
    report
}

/// Fill in the predicted validation accuracy of `report`, for Cov = G Gᵀ.
fn predict_validation(
    problem: &CalibrationProblem,
    v: &Dataset,
    g: &Matrix,
    report: &mut IdentifiabilityReport,
) {
    // Unweighted rows: the errors in metres and radians.
    let checked = CalibrationProblem::new(
        problem.robot().clone(),
        problem.layout().clone(),
        v.clone(),
        Weights::default(),
    )
    .map(|p| p.with_gravity(*problem.gravity()))
    .map_err(|e| e.to_string())
    .and_then(|p| {
        p.jacobian(&Vector::zeros(p.num_params()))
            .map(|j| (p, j))
            .map_err(|e| e.to_string())
    });
    let (validation, jacobian) = match checked {
        Ok(x) => x,
        Err(e) => {
            report.notes.push(format!("no validation prediction: {e}"));
            return;
        }
    };
    let rows = validation.rows_per_measurement();
    let count = v.measurements.len();
    let (point_rows, points_per_measurement): (Vec<Vec<usize>>, usize) = match v.kind {
        MeasurementKind::Distance => (vec![vec![0]], 1),
        MeasurementKind::ThreePoint => ((0..3).map(|k| (3 * k..3 * k + 3).collect()).collect(), 3),
        MeasurementKind::Position | MeasurementKind::Pose | MeasurementKind::RelativePose => {
            (vec![(0..3).collect()], 1)
        }
    };
    let groups = |pattern: &[Vec<usize>]| -> Vec<Vec<usize>> {
        (0..count)
            .flat_map(|i| {
                pattern
                    .iter()
                    .map(move |g| g.iter().map(|r| i * rows + r).collect())
            })
            .collect()
    };
    let coordinates = if v.kind == MeasurementKind::Distance {
        1.0
    } else {
        3.0
    };
    let id = &report.identifiability;
    match mean_group_variance(id, g, &jacobian, &groups(&point_rows)) {
        Some(mean) => {
            report.predicted_validation_rms_position = Some(mean.sqrt());
            report.predicted_observed_rms_position =
                Some((mean + coordinates * report.noise_position.powi(2)).sqrt());
        }
        None => report.notes.push(format!(
            "no validation position prediction: the position error at some of the {} validation points \
             depends on parameter directions the data cannot see",
            count * points_per_measurement
        )),
    }
    if v.kind.has_orientation() {
        match mean_group_variance(id, g, &jacobian, &groups(&[(3..6).collect()])) {
            Some(mean) => {
                report.predicted_validation_rms_orientation = Some(mean.sqrt());
                report.predicted_observed_rms_orientation =
                    Some((mean + 3.0 * report.noise_rotation.powi(2)).sqrt());
            }
            None => report.notes.push(
                "no validation orientation prediction: the orientation error depends on parameter \
                 directions the data cannot see"
                    .into(),
            ),
        }
    }
}

/// A number for reports: 4 significant digits, exponent form.
fn num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.is_finite() {
        format!("{x:.3e}")
    } else {
        format!("{x}")
    }
}

impl IdentifiabilityReport {
    /// Dominant parameters of singular direction i, as text.
    fn dominant(&self, i: usize) -> String {
        self.identifiability
            .dominant_parameters(i, 0.3)
            .iter()
            .map(|(name, v)| format!("{name} {v:+.2}"))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// One line each: rank, κ, O1–O4.
    fn summary_rows(&self) -> Vec<(String, String)> {
        let id = &self.identifiability;
        let o = &id.observability;
        vec![
            (
                "numerical rank r".into(),
                format!(
                    "{} of {} (tolerance {:e} σ₁, column-scaled J)",
                    id.rank, id.num_params, id.rank_tolerance
                ),
            ),
            ("condition number κ = σ₁/σᵣ".into(), num(id.condition_number)),
            ("O1 = (σ₁⋯σᵣ)^(1/r)/√m (Borm & Menq 1991)".into(), num(o.o1)),
            ("O2 = σᵣ/σ₁ (Driels & Pathre 1990)".into(), num(o.o2)),
            ("O3 = σᵣ (Nahvi et al. 1994)".into(), num(o.o3)),
            ("O4 = σᵣ²/σ₁ (Nahvi & Hollerbach 1996)".into(), num(o.o4)),
        ]
    }

    fn predictions(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(name) = &self.validation {
            if let Some(p) = self.predicted_validation_rms_position {
                out.push(format!(
                    "predicted RMS position error of the calibrated model on {name}: {} m (observed with the same noise: {} m)",
                    num(p),
                    num(self.predicted_observed_rms_position.unwrap_or(f64::NAN))
                ));
            }
            if let Some(p) = self.predicted_validation_rms_orientation {
                out.push(format!(
                    "predicted RMS orientation error of the calibrated model on {name}: {} rad (observed with the same noise: {} rad)",
                    num(p),
                    num(self.predicted_observed_rms_orientation.unwrap_or(f64::NAN))
                ));
            }
        }
        out.extend(self.notes.iter().map(|n| format!("note: {n}")));
        out
    }

    /// A plain-text report for the terminal.
    pub fn to_text(&self) -> String {
        let id = &self.identifiability;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "identifiability of {} ({} {} measurements, {} residual rows, {} free parameters), Jacobian at the nominal model",
            self.dataset, self.measurements, self.kind, id.num_rows, id.num_params
        );
        for (k, v) in self.summary_rows() {
            let _ = writeln!(out, "  {k:<44}{v}");
        }
        let _ = writeln!(out, "\nunidentifiable directions ({}):", id.unidentifiable.len());
        if id.unidentifiable.is_empty() {
            let _ = writeln!(out, "  none");
        }
        for c in &id.unidentifiable {
            let _ = writeln!(out, "  {c}");
        }
        let _ = writeln!(
            out,
            "\nsingular values of the column-scaled J, Cramér–Rao std of each direction v_i'(D x) for σ_pos = {} m, σ_rot = {} rad:",
            num(self.noise_position),
            num(self.noise_rotation)
        );
        let _ = writeln!(
            out,
            "  {:>3} {:>11} {:>11}  dominant parameters (scaled coefficients)",
            "i", "σ_i", "CRB std"
        );
        for (i, s) in id.singular_values.iter().enumerate() {
            let std = self
                .direction_std
                .get(i)
                .map(|v| num(*v))
                .unwrap_or_else(|| "-".into());
            let _ = writeln!(
                out,
                "  {:>3} {:>11} {:>11}  {}",
                i + 1,
                num(*s),
                std,
                self.dominant(i)
            );
        }
        let _ = writeln!(out, "\nCramér–Rao std of the parameters identified on their own:");
        let mut any = false;
        for (name, std) in id.names.iter().zip(&self.parameter_std) {
            if let Some(std) = std {
                any = true;
                let _ = writeln!(out, "  {name:<12}{}", num(*std));
            }
        }
        if !any {
            let _ = writeln!(
                out,
                "  none (every parameter is tied to an unidentifiable direction)"
            );
        }
        let predictions = self.predictions();
        if !predictions.is_empty() {
            out.push('\n');
        }
        for line in predictions {
            let _ = writeln!(out, "{line}");
        }
        out
    }

    /// A Markdown section: level-1 headings (a report embedding it demotes them), the
    /// summary table, the unidentifiable directions, the singular values with their
    /// Cramér–Rao std, the parameters' std and the predicted validation accuracy.
    pub fn to_markdown(&self) -> String {
        let id = &self.identifiability;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# Identifiability\n\nDataset `{}`: {} {} measurements, {} residual rows, {} free parameters. \
             Jacobian J at the nominal model (x = 0), columns scaled to unit norm (D = diag‖Jⱼ‖).\n",
            self.dataset, self.measurements, self.kind, id.num_rows, id.num_params
        );
        let _ = writeln!(out, "| quantity | value |\n|---|---|");
        for (k, v) in self.summary_rows() {
            let _ = writeln!(out, "| {k} | {v} |");
        }
        let _ = writeln!(
            out,
            "\n# Unidentifiable directions\n\n{} direction(s) x with J x = 0 (unscaled parameters, \
             m and rad): the data cannot see them.\n",
            id.unidentifiable.len()
        );
        for c in &id.unidentifiable {
            let _ = writeln!(out, "- `{c}`");
        }
        let _ = writeln!(
            out,
            "\n# Singular directions\n\nCramér–Rao std of vᵢᵀ(D x) for σ_pos = {} m, σ_rot = {} rad.\n\n\
             | i | σᵢ | CRB std | dominant parameters (scaled coefficients) |\n|---|---|---|---|",
            num(self.noise_position),
            num(self.noise_rotation)
        );
        for (i, s) in id.singular_values.iter().enumerate() {
            let std = self
                .direction_std
                .get(i)
                .map(|v| num(*v))
                .unwrap_or_else(|| "–".into());
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} |",
                i + 1,
                num(*s),
                std,
                self.dominant(i)
            );
        }
        let _ = writeln!(
            out,
            "\n# Parameter uncertainty\n\n| parameter | CRB std |\n|---|---|"
        );
        for (name, std) in id.names.iter().zip(&self.parameter_std) {
            let text = std.map(num).unwrap_or_else(|| "not identifiable alone".into());
            let _ = writeln!(out, "| {name} | {text} |");
        }
        let predictions = self.predictions();
        if !predictions.is_empty() {
            let _ = writeln!(out, "\n# Predicted validation accuracy\n");
            for line in predictions {
                let _ = writeln!(out, "- {line}");
            }
        }
        out
    }
}
