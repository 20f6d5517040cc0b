//! `--model auto`: the model the data support, chosen by cross-validation over
//! postures (docs/statistics.md, "Choosing the model").
//!
//! Every candidate preset — `registration`, `joint-offsets`, `full`, simplest first,
//! and with `--compliance` each of them also with the joints' compliances, right after
//! its rigid form — is set up and fitted ([`super::prepare_problem`], then `lm`) on all folds but one and
//! scored on the held-out fold. The score of a measurement is its squared position
//! error e = ‖Δp‖² (m²; for three-point data the mean over the centres, for distance
//! data Δd²) — the error every accuracy verdict is judged on, whatever the weights of
//! the fit; the orientation error of pose data is reported beside it, not scored.
//! Pooled over the folds: CV = mean e, with standard error SE = sd(e)/√n. The choice is the simplest preset
//! whose CV is within one standard error of the best (the one-standard-error rule,
//! Hastie, Tibshirani & Friedman, *Elements of Statistical Learning*, §7.10).
//!
//! Folds: leave-one-out below [`LEAVE_ONE_OUT_BELOW`] measurements, else
//! [`FOLDS`]-fold with measurement i in fold i mod k (interleaved, so a file recorded
//! in joint-space order gives every fold postures from all over the workspace; no
//! seed is needed, and the choice is the same on every run).

use super::{nonnegative, prepare_problem, ModelPreset, ModelSpec};
use crate::error::CliError;
use mrrcal_problems::accuracy::errors_under;
use mrrcal_problems::measurement::{Dataset, Measurement};
use mrrcal_problems::robot::Robot;
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::Vector;
use serde::Serialize;

/// Fewer measurements than this: leave-one-out cross-validation.
pub const LEAVE_ONE_OUT_BELOW: usize = 40;
/// The number of folds from [`LEAVE_ONE_OUT_BELOW`] measurements on.
pub const FOLDS: usize = 10;
/// The candidate presets, simplest first.
pub const CANDIDATES: [ModelPreset; 3] = [
    ModelPreset::Registration,
    ModelPreset::JointOffsets,
    ModelPreset::Full,
];

/// One candidate's cross-validated error.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidateScore {
    /// The preset.
    pub model: ModelPreset,
    /// Whether the joints' compliances were candidates too.
    pub compliance: bool,
    /// Free parameters of the preset on all the data (after the unseen are fixed).
    pub parameters: usize,
    /// CV: the mean held-out squared position error per measurement (m²).
    pub criterion: f64,
    /// Its standard error, sd/√n.
    pub standard_error: f64,
    /// RMS held-out position error (m).
    pub rms_position: f64,
    /// RMS held-out orientation error (rad), pose data.
    pub rms_orientation: Option<f64>,
    /// Whether this is the model chosen.
    pub chosen: bool,
}

/// The cross-validation behind a `--model auto` choice.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CrossValidation {
    /// Number of folds (= measurements for leave-one-out).
    pub folds: usize,
    /// `leave-one-out` or `10-fold, interleaved (measurement i in fold i mod 10)`.
    pub scheme: String,
    /// The candidates that could be set up, simplest first.
    pub candidates: Vec<CandidateScore>,
    /// Candidates that could not be fitted (named as [`CandidateScore::name`]), with the
    /// reason (e.g. no free parameter).
    pub skipped: Vec<(String, String)>,
}

impl CandidateScore {
    /// The candidate as tables show it: `joint-offsets`, `joint-offsets + compliance`.
    pub fn name(&self) -> String {
        candidate_name(self.model, self.compliance)
    }
}

fn candidate_name(model: ModelPreset, compliance: bool) -> String {
    if compliance {
        format!("{} + compliance", model.as_str())
    } else {
        model.as_str().to_string()
    }
}

impl CrossValidation {
    /// The chosen candidate.
    pub fn chosen(&self) -> &CandidateScore {
        self.candidates
            .iter()
            .find(|c| c.chosen)
            .expect("a cross-validation has a chosen candidate")
    }

    /// The table as the console and reports print it.
    pub fn table(&self) -> String {
        let pose = self.candidates.iter().any(|c| c.rms_orientation.is_some());
        let mut out = format!(
            "cross-validation ({}), held-out squared position error per model:\n  {:<14} {:>6} {:>18} {:>12}{}\n",
            self.scheme,
            "model",
            "params",
            "CV ± SE (mm²)",
            "RMS pos mm",
            if pose { "  RMS rot deg" } else { "" }
        );
        for c in &self.candidates {
            out.push_str(&format!(
                "  {:<27} {:>6} {:>18} {:>12.4}{}{}\n",
                c.name(),
                c.parameters,
                format!("{:.4} ± {:.4}", c.criterion * 1e6, c.standard_error * 1e6),
                c.rms_position * 1e3,
                c.rms_orientation
                    .map(|r| format!("  {:>11.4}", r.to_degrees()))
                    .unwrap_or_default(),
                if c.chosen { "  ← chosen" } else { "" }
            ));
        }
        for (name, why) in &self.skipped {
            out.push_str(&format!("  {name:<27} skipped: {why}\n"));
        }
        out.push_str("  rule: the simplest model within one standard error of the lowest CV");
        out
    }
}

/// Choose the preset of `spec` (whose own preset is ignored) by cross-validation on
/// `data`; errors only when no candidate can be set up at all.
pub fn cross_validate(robot: &Robot, data: &Dataset, spec: &ModelSpec) -> Result<CrossValidation, CliError> {
    let n = data.measurements.len();
    if n < 3 {
        return Err(CliError::Usage(format!(
            "--model auto: {} has {n} measurements; cross-validation needs at least 3",
            data.name
        )));
    }
    let (folds, scheme) = if n < LEAVE_ONE_OUT_BELOW {
        (n, "leave-one-out".to_string())
    } else {
        (
            FOLDS,
            format!("{FOLDS}-fold, interleaved (measurement i in fold i mod {FOLDS})"),
        )
    };
    let mut candidates = Vec::new();
    let mut skipped = Vec::new();
    let compliance_forms: &[bool] = if spec.compliance { &[false, true] } else { &[false] };
    for model in CANDIDATES {
        for &compliance in compliance_forms {
            let spec = ModelSpec {
                preset: model,
                compliance,
                ..spec.clone()
            };
            match score(robot, data, &spec, folds) {
                Ok(c) => candidates.push(c),
                Err(why) => skipped.push((candidate_name(model, compliance), why)),
            }
        }
    }
    let best = candidates
        .iter()
        .map(|c| (c.criterion, c.standard_error))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .ok_or_else(|| {
            CliError::Usage(format!(
                "--model auto: no model could be fitted: {}",
                skipped
                    .iter()
                    .map(|(name, why)| format!("{name}: {why}"))
                    .collect::<Vec<_>>()
                    .join("; ")
            ))
        })?;
    if let Some(c) = candidates.iter_mut().find(|c| c.criterion <= best.0 + best.1) {
        c.chosen = true;
    }
    Ok(CrossValidation {
        folds,
        scheme,
        candidates,
        skipped,
    })
}

/// The cross-validated score of one preset; `Err` says why it cannot be fitted.
fn score(robot: &Robot, data: &Dataset, spec: &ModelSpec, folds: usize) -> Result<CandidateScore, String> {
    let (whole, _) = prepare_problem(robot.clone(), data, spec).map_err(|e| e.to_string())?;
    let mut scores = Vec::with_capacity(data.measurements.len());
    let mut position = Vec::new();
    let mut orientation = Vec::new();
    for fold in 0..folds {
        let (train, held) = split(data, fold, folds);
        let (problem, setup) = prepare_problem(robot.clone(), &train, spec).map_err(|e| e.to_string())?;
        let x0 = Vector::zeros(problem.layout().len());
        let record = nonnegative::solve(&problem, setup.loss, "lm", &OptionMap::new(), &x0, 1)
            .map_err(|e| format!("fold {}: {e}", fold + 1))?;
        if !record.is_usable() {
            return Err(format!("fold {}: lm {}", fold + 1, record.brief()));
        }
        let fitted = problem.corrected_robot(&Vector::from_column_slice(&record.parameters));
        for e in errors_under(&fitted, &held, problem.gravity()) {
            scores.push(e.position.iter().map(|p| p * p).sum::<f64>() / e.position.len() as f64);
            position.extend(e.position);
            orientation.extend(e.orientation);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let criterion = mean(&scores);
    let variance = scores.iter().map(|s| (s - criterion).powi(2)).sum::<f64>() / (scores.len() - 1) as f64;
    let rms = |v: &[f64]| mean(&v.iter().map(|e| e * e).collect::<Vec<_>>()).sqrt();
    Ok(CandidateScore {
        model: spec.preset,
        compliance: spec.compliance,
        parameters: whole.layout().len(),
        criterion,
        standard_error: (variance / scores.len() as f64).sqrt(),
        rms_position: rms(&position),
        rms_orientation: (!orientation.is_empty()).then(|| rms(&orientation)),
        chosen: false,
    })
}

/// The training and held-out measurements of fold `fold` of `folds` (i mod folds).
fn split(data: &Dataset, fold: usize, folds: usize) -> (Dataset, Dataset) {
    let (held, train): (Vec<_>, Vec<_>) = data
        .measurements
        .iter()
        .enumerate()
        .partition(|(i, _)| i % folds == fold);
    let subset = |part: Vec<(usize, &Measurement)>| Dataset {
        kind: data.kind,
        name: data.name.clone(),
        measurements: part.into_iter().map(|(_, m)| m.clone()).collect(),
    };
    (subset(train), subset(held))
}
