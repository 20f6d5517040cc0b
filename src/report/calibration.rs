//! The report of one calibration (`calibrate --report cal.md`, issue 12 §6): Markdown
//! with three SVG plots beside it (`cal-errors.svg`, `cal-joints.svg`,
//! `cal-parameters.svg`), rendered from the run record and the residual rows only.
//!
//! Sections: the run card ([`super::markdown::run_card`], as the comparison's), the
//! accuracy table of the console ([`super::console::accuracy_rows`] and its verdict),
//! the error per posture before and after, the error against each joint value, the
//! identified parameters with their standard errors (Cov = σ̂² (JᵀJ)⁺,
//! [`crate::calibration_run::uncertainty`]), the most correlated pairs, the flagged
//! rows of [`super::residuals`], the cross-validation table of `--model auto` when
//! there is one ([`cross_validation_section`]), and the setup's decisions and notes.

use super::console::{self, NoiseFloor};
use super::markdown::sci;
use super::markdown::{header, row, run_card};
use super::plots::calibration::{self as plots, JointPanel, ParameterPanel, PosturePanel};
use super::residuals::{self, ResidualRow};
use super::RunCard;
use crate::calibration_run::CalibrationRun;
use crate::setup::select::CrossValidation;
use mrrcal_problems::accuracy::{errors, MeasurementError};
use mrrcal_problems::calibration::CalibrationProblem;
use mrrcal_problems::joint::VariableKind;
use mrrcal_problems::measurement::Dataset;
use mrrcal_solvers::problem::{Residuals, Vector};
use std::fmt::Write;

/// How many of the most correlated pairs the report lists.
const CORRELATED_SHOWN: usize = 10;

/// The `## Model selection` section of `--model auto` ([`crate::setup::select`]): per
/// candidate preset its parameters, the cross-validated criterion with its standard
/// error, the held-out RMS errors, the chosen one in bold; the skipped candidates.
pub fn cross_validation_section(out: &mut String, cv: &CrossValidation) {
    let pose = cv.candidates.iter().any(|c| c.rms_orientation.is_some());
    let _ = writeln!(
        out,
        "\n## Model selection (cross-validation)\n\n`--model auto`, {}: each candidate fitted without the \
         held-out postures of a fold and scored on them. CV is the mean held-out squared position error per \
         measurement (mm²), ± its standard error; the chosen model is the simplest whose CV is \
         within one standard error of the lowest.\n",
        cv.scheme
    );
    let mut head = vec!["model", "parameters", "CV ± SE (mm²)", "held-out RMS pos. (mm)"];
    if pose {
        head.push("held-out RMS rot. (deg)");
    }
    head.push("chosen");
    header(out, &head);
    for c in &cv.candidates {
        let bold = |s: String| if c.chosen { format!("**{s}**") } else { s };
        let mut cells = vec![
            bold(format!("`{}`", c.name())),
            c.parameters.to_string(),
            bold(format!(
                "{} ± {}",
                sci(c.criterion * 1e6),
                sci(c.standard_error * 1e6)
            )),
            format!("{:.4}", c.rms_position * 1e3),
        ];
        if pose {
            cells.push(
                c.rms_orientation
                    .map_or("–".into(), |r| format!("{:.4}", r.to_degrees())),
            );
        }
        cells.push(if c.chosen { "yes" } else { "" }.to_string());
        row(out, &cells);
    }
    for (name, why) in &cv.skipped {
        let _ = writeln!(out, "\n`{name}` skipped: {why}");
    }
}

/// One posture's error before and after, with its joint values.
#[derive(Debug, Clone, PartialEq)]
pub struct Posture {
    /// `fit` or `validation`.
    pub set: &'static str,
    /// Line in its file.
    pub line: usize,
    /// Joint values q (rad, m).
    pub q: Vec<f64>,
    /// Position error before calibration (m): the RMS over the posture's points
    /// (one point, or the three sphere centres of three-point data).
    pub before: f64,
    /// The same after calibration (m).
    pub after: f64,
}

/// RMS of a measurement's point errors (m).
fn point_rms(e: &MeasurementError) -> f64 {
    (e.position.iter().map(|p| p * p).sum::<f64>() / e.position.len().max(1) as f64).sqrt()
}

/// The postures of the fit (`measured`) and of `validation`, in file order, with the
/// errors of the model at x0 (before) and at x (after).
pub fn postures(
    problem: &CalibrationProblem,
    x0: &Vector,
    x: &Vector,
    measured: &Dataset,
    validation: Option<&Dataset>,
) -> Vec<Posture> {
    let (before, after) = (problem.corrected_robot(x0), problem.corrected_robot(x));
    let mut out = Vec::new();
    for (set, d) in std::iter::once(("fit", measured)).chain(validation.map(|v| ("validation", v))) {
        for ((m, b), a) in d
            .measurements
            .iter()
            .zip(errors(&before, d))
            .zip(errors(&after, d))
        {
            out.push(Posture {
                set,
                line: m.line,
                q: m.q.clone(),
                before: point_rms(&b),
                after: point_rms(&a),
            });
        }
    }
    out
}

/// An identified parameter, for the table and the plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Identified {
    /// Its name (`m2.dx`).
    pub name: String,
    /// Whether it is an angle (shown in mdeg) or a length (shown in mm).
    pub angle: bool,
    /// The identified value (m, rad).
    pub value: f64,
    /// Its standard error (m, rad), when computed.
    pub standard_error: Option<f64>,
}

/// The identified parameters of `run` on `problem`, with their standard errors.
pub fn identified(problem: &CalibrationProblem, run: &CalibrationRun) -> Vec<Identified> {
    let errors: Vec<Option<f64>> = match &run.uncertainty {
        Some(u) => u.standard_errors.iter().map(|(_, s)| Some(*s)).collect(),
        None => vec![None; run.record.parameters.len()],
    };
    problem
        .parameters()
        .into_iter()
        .zip(&run.record.parameters)
        .zip(errors)
        .map(|((p, v), se)| Identified {
            angle: p.group == "angle",
            name: p.name,
            value: *v,
            standard_error: se,
        })
        .collect()
}

/// A value in the report's unit of its group: mm or mdeg.
fn shown(angle: bool, v: f64) -> f64 {
    if angle {
        v.to_degrees() * 1e3
    } else {
        v * 1e3
    }
}

/// A calibration report to render.
#[derive(Debug, Clone, Copy)]
pub struct CalibrationReport<'a> {
    /// The run card (seed, solver and options, version, …).
    pub card: &'a RunCard,
    /// The run.
    pub run: &'a CalibrationRun,
    /// The noise floor of the verdict, when known.
    pub noise: Option<&'a NoiseFloor>,
    /// The residual rows (`--residuals`' rows).
    pub residuals: &'a [ResidualRow],
    /// Every posture before and after.
    pub postures: &'a [Posture],
    /// The kind of each joint variable (sets the unit of its axis).
    pub joints: &'a [VariableKind],
    /// The identified parameters.
    pub parameters: &'a [Identified],
    /// File-name stem of the files beside the report (`cal` for `cal.md`).
    pub stem: &'a str,
}

/// The names of the plots beside the report.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CalibrationFiles {
    /// Error per posture, before and after.
    pub errors: String,
    /// Error against each joint value.
    pub joints: String,
    /// Identified parameters with standard errors.
    pub parameters: String,
}

impl CalibrationReport<'_> {
    /// `STEM-errors.svg`, `STEM-joints.svg`, `STEM-parameters.svg`.
    pub fn file_names(&self) -> CalibrationFiles {
        CalibrationFiles {
            errors: format!("{}-errors.svg", self.stem),
            joints: format!("{}-joints.svg", self.stem),
            parameters: format!("{}-parameters.svg", self.stem),
        }
    }

    fn posture_panels(&self) -> Vec<PosturePanel> {
        ["fit", "validation"]
            .into_iter()
            .filter_map(|set| {
                let of: Vec<&Posture> = self.postures.iter().filter(|p| p.set == set).collect();
                (!of.is_empty()).then(|| PosturePanel {
                    title: format!("{set}, {} postures", of.len()),
                    before: of.iter().map(|p| p.before * 1e3).collect(),
                    after: of.iter().map(|p| p.after * 1e3).collect(),
                })
            })
            .collect()
    }

    fn joint_panels(&self) -> Vec<JointPanel> {
        self.joints
            .iter()
            .enumerate()
            .map(|(k, kind)| {
                let (unit, scale) = match kind {
                    VariableKind::Angle => ("deg", 180.0 / std::f64::consts::PI),
                    VariableKind::Length => ("mm", 1e3),
                };
                let of = |set: &str| {
                    self.postures
                        .iter()
                        .filter(|p| p.set == set)
                        .filter_map(|p| p.q.get(k).map(|q| (q * scale, p.after * 1e3)))
                        .collect()
                };
                JointPanel {
                    axis: format!("q{} ({unit})", k + 1),
                    fit: of("fit"),
                    validation: of("validation"),
                }
            })
            .collect()
    }

    fn parameter_panels(&self) -> Vec<ParameterPanel> {
        [(false, "lengths (mm)"), (true, "angles (mdeg)")]
            .into_iter()
            .filter_map(|(angle, title)| {
                let of: Vec<&Identified> = self.parameters.iter().filter(|p| p.angle == angle).collect();
                (!of.is_empty()).then(|| ParameterPanel {
                    title: title.into(),
                    names: of.iter().map(|p| p.name.clone()).collect(),
                    values: of.iter().map(|p| shown(angle, p.value)).collect(),
                    errors: of
                        .iter()
                        .map(|p| p.standard_error.map(|s| shown(angle, s)))
                        .collect(),
                })
            })
            .collect()
    }

    /// The plots beside the report: (file name, SVG).
    pub fn side_files(&self) -> Result<Vec<(String, String)>, String> {
        let names = self.file_names();
        Ok(vec![
            (names.errors, plots::posture_errors(&self.posture_panels())?),
            (names.joints, plots::joint_errors(&self.joint_panels())?),
            (names.parameters, plots::parameters(&self.parameter_panels())?),
        ])
    }

    /// The Markdown report.
    pub fn markdown(&self) -> String {
        let files = self.file_names();
        let run = self.run;
        let r = &run.record;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# {}\n\n{}\n\nSolver `{}`: {} — {}. Iterations {}, residual evaluations {}, Jacobian evaluations {}, \
             cost ½‖r‖² {} → {}.\n",
            self.card.title,
            self.card.description,
            r.solver,
            r.termination.status.as_str(),
            r.termination.message,
            r.iterations,
            r.residual_evaluations,
            r.jacobian_evaluations,
            sci(r.initial_cost),
            sci(r.final_cost)
        );
        run_card(&mut out, self.card);
        self.accuracy(&mut out);
        let _ = writeln!(
            out,
            "\n## Error per posture\n\n![Position error per posture before and after]({})\n\n\
             The position error of every posture (the RMS over its points for three-point data) with the model \
             before calibration (grey) and the calibrated model, in file order, per dataset.",
            files.errors
        );
        let _ = writeln!(
            out,
            "\n## Error against each joint\n\n![Error after calibration against each joint value]({})\n\n\
             The position error after calibration against each joint variable. Noise alone scatters evenly \
             over a joint's range; a trend, a bow or a period in one panel points to a term the model lacks \
             there (an offset or a gear error of that joint, compliance under load).",
            files.joints
        );
        self.parameters_section(&mut out, &files.parameters);
        self.flagged(&mut out);
        if let Some(cv) = self.run.setup.as_ref().and_then(|s| s.cross_validation.as_ref()) {
            cross_validation_section(&mut out, cv);
        }
        self.setup(&mut out);
        out
    }

    fn accuracy(&self, out: &mut String) {
        out.push_str("\n## Accuracy\n\n");
        header(
            out,
            &[
                "dataset",
                "model",
                "RMS pos. (mm)",
                "max pos. (mm)",
                "RMS rot. (deg)",
                "max rot. (deg)",
            ],
        );
        let deg = |v: Option<f64>| v.map_or("–".into(), |v| format!("{:.4}", v.to_degrees()));
        for (label, ba) in console::accuracy_rows(self.run) {
            for (when, a) in [("before", &ba.before), ("after", &ba.after)] {
                row(
                    out,
                    &[
                        if when == "before" {
                            label.trim().to_string()
                        } else {
                            String::new()
                        },
                        when.to_string(),
                        format!("{:.4}", a.rms_position * 1e3),
                        format!("{:.4}", a.max_position * 1e3),
                        deg(a.rms_orientation),
                        deg(a.max_orientation),
                    ],
                );
            }
        }
        if let Some(line) = console::verdict(self.run, self.noise) {
            let _ = writeln!(out, "\n{line}.");
        }
    }

    fn parameters_section(&self, out: &mut String, plot: &str) {
        let _ = writeln!(
            out,
            "\n## Identified parameters\n\n![Identified parameters with ±1 standard error]({plot})\n"
        );
        match &self.run.uncertainty {
            Some(u) => {
                let _ = writeln!(
                    out,
                    "Standard errors from the Cramér–Rao covariance Cov = σ̂² (JᵀJ)⁺ of the weighted residual at \
                     the result, σ̂ = {} (weighted units) {}.\n",
                    sci(u.sigma),
                    if u.sigma_estimated {
                        "estimated from the residuals, σ̂² = ‖r‖² / (m − p)"
                    } else {
                        "given: the weights make σ = 1"
                    }
                );
            }
            None => out.push_str(
                "No standard errors: no degree of freedom is left, or J could not be evaluated.\n\n",
            ),
        }
        header(out, &["parameter", "value", "standard error", "unit"]);
        for p in self.parameters {
            row(
                out,
                &[
                    format!("`{}`", p.name),
                    format!("{:.4}", shown(p.angle, p.value)),
                    p.standard_error
                        .map_or("–".into(), |s| format!("{:.4}", shown(p.angle, s))),
                    if p.angle { "mdeg" } else { "mm" }.to_string(),
                ],
            );
        }
        out.push_str("\n### Most correlated pairs\n\n");
        match self.run.uncertainty.as_ref().filter(|u| !u.correlated.is_empty()) {
            None => out.push_str("No pair of identified parameters correlates with |ρ| > 0.9.\n"),
            Some(u) => {
                let _ = writeln!(
                    out,
                    "{} pairs correlate with |ρ| > 0.9: the data tell their sum better than their split{}.\n",
                    u.correlated.len(),
                    if u.correlated.len() > CORRELATED_SHOWN {
                        format!(" (the {CORRELATED_SHOWN} strongest here, all in the JSON run record)")
                    } else {
                        String::new()
                    }
                );
                header(out, &["parameter", "parameter", "ρ"]);
                for (a, b, rho) in u.correlated.iter().take(CORRELATED_SHOWN) {
                    row(out, &[format!("`{a}`"), format!("`{b}`"), format!("{rho:+.3}")]);
                }
            }
        }
    }

    fn flagged(&self, out: &mut String) {
        let _ = writeln!(
            out,
            "\n## Flagged rows\n\n{}\n\nFlags (docs/statistics.md): `outlier` robust z > {}, `high-leverage` \
             leverage > {} × its mean, `out-of-range` a validation pose outside the fit's joint ranges.\n",
            residuals::summary(self.residuals).trim_end(),
            residuals::OUTLIER_Z,
            residuals::HIGH_LEVERAGE
        );
        let flagged: Vec<&ResidualRow> = self.residuals.iter().filter(|r| !r.flags.is_empty()).collect();
        if flagged.is_empty() {
            out.push_str("No row is flagged.\n");
            return;
        }
        header(
            out,
            &[
                "set",
                "line",
                "error (mm)",
                "rotation (deg)",
                "normalised",
                "robust z",
                "leverage",
                "flags",
            ],
        );
        for r in flagged {
            let worst = r.error.position.iter().copied().fold(0.0, f64::max);
            row(
                out,
                &[
                    r.set.to_string(),
                    r.line.to_string(),
                    format!("{:.4}", worst * 1e3),
                    r.error
                        .orientation
                        .map_or("–".into(), |a| format!("{:.4}", a.to_degrees())),
                    format!("{:.2}", r.normalised),
                    format!("{:.2}", r.z),
                    r.leverage.map_or("–".into(), |h| format!("{h:.3}")),
                    r.flags.join(", "),
                ],
            );
        }
    }

    fn setup(&self, out: &mut String) {
        out.push_str("\n## Setup\n\n");
        let Some(s) = &self.run.setup else {
            out.push_str("No setup record.\n");
            return;
        };
        header(out, &["setting", "value", "why"]);
        for d in &s.decisions {
            row(
                out,
                &[format!("`{}`", d.setting), d.value.clone(), d.reason.clone()],
            );
        }
        let _ = writeln!(
            out,
            "\n{} free parameters; {} held fixed because the data cannot see them{}.",
            s.free_parameters.len(),
            s.fixed_unseen.len(),
            if s.fixed_unseen.is_empty() {
                String::new()
            } else {
                format!(" (`{}`)", s.fixed_unseen.join("`, `"))
            }
        );
        for w in &s.warnings {
            let _ = writeln!(out, "\n**warning:** {w}");
        }
        // The cross-validation table has its own section.
        let table = s.cross_validation.as_ref().map(|cv| cv.table());
        let notes: Vec<&String> = s
            .notes
            .iter()
            .chain(&self.run.record.notes)
            .filter(|n| Some(n.as_str()) != table.as_deref())
            .collect();
        if !notes.is_empty() {
            out.push_str("\n### Notes\n\n");
            for n in notes {
                // A note of several lines (the cross-validation table) is preformatted.
                match n.split_once('\n') {
                    None => {
                        let _ = writeln!(out, "- {n}");
                    }
                    Some((first, rest)) => {
                        let _ = writeln!(
                            out,
                            "- {first}\n\n  ```text\n  {}\n  ```",
                            rest.replace('\n', "\n  ")
                        );
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setup::select::CandidateScore;
    use crate::setup::ModelPreset;

    #[test]
    fn the_cross_validation_table_marks_the_chosen_model() {
        let score = |model, parameters, criterion, rms: f64, chosen| CandidateScore {
            model,
            compliance: false,
            parameters,
            criterion,
            standard_error: 0.1 * criterion,
            rms_position: rms,
            rms_orientation: None,
            chosen,
        };
        let cv = CrossValidation {
            folds: 12,
            scheme: "leave-one-out".into(),
            candidates: vec![
                score(ModelPreset::Registration, 6, 2.5e-6, 1.25e-3, false),
                score(ModelPreset::JointOffsets, 9, 1.0e-9, 5.12e-5, true),
            ],
            skipped: vec![("full".into(), "no degree of freedom left".into())],
        };
        let mut out = String::new();
        cross_validation_section(&mut out, &cv);
        assert!(
            out.contains("## Model selection (cross-validation)\n\n`--model auto`, leave-one-out"),
            "{out}"
        );
        assert!(
            out.contains("| `registration` | 6 | 2.50e0 ± 2.50e-1 | 1.2500 |  |"),
            "{out}"
        );
        assert!(
            out.contains("| **`joint-offsets`** | 9 | **1.00e-3 ± 1.00e-4** | 0.0512 | yes |"),
            "{out}"
        );
        assert!(out.contains("`full` skipped: no degree of freedom left"), "{out}");
        assert!(!out.contains("RMS rot."), "position data: {out}");
    }

    #[test]
    fn values_in_mm_and_mdeg() {
        assert!((shown(false, 2e-4) - 0.2).abs() < 1e-15);
        assert!((shown(true, 1e-3_f64.to_radians()) - 1.0).abs() < 1e-12);
        let e = MeasurementError {
            position: vec![3.0, 4.0, 0.0],
            orientation: None,
        };
        // √((9 + 16 + 0) / 3)
        assert!((point_rms(&e) - (25.0f64 / 3.0).sqrt()).abs() < 1e-15);
    }
}
