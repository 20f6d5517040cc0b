//! The setup layer: the one place where a robot, measurements and model options
//! become a calibration problem, for every command (`calibrate`, `analyze`,
//! `compare`, `evaluate`, `simulate`).
//!
//! - [`RobotSource`]: a built-in robot, a robot TOML or a URDF chain.
//! - [`ModelSpec`]: the model (preset, measurement frame, tool, fixed and freed
//!   parameters, weights, unseen parameters, three-point method), clap-free; the
//!   command line's structs (`crate::args`) only convert into it.
//! - [`prepare_problem`]: robot + dataset + spec → problem and [`SetupRecord`]
//!   (what was decided, and why). Simulated studies call it per trial.
//! - [`prepare`]: the same from files ([`Inputs`]), with the validation data.
//!
//! The run record stays the back end's own testimony; the setup record lives beside
//! it (`CalibrationRun::setup`), and both are in the JSON.

pub mod model;
pub mod nonnegative;
pub mod reassemble;
pub mod register;
pub mod robot_source;
pub mod select;
pub mod unseen;
pub mod validation;

pub use model::{free_parameters, Knowledge, LossSpec, ModelPreset, ModelSpec, Unseen, WeightSpec};
pub use robot_source::RobotSource;

use crate::error::CliError;
use crate::inputs::load_dataset;
use mrrcal_problems::accuracy::accuracy_under;
use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::io::measurements_csv::ReadOptions;
use mrrcal_problems::measurement::{Dataset, MeasurementKind};
use mrrcal_problems::robot::Robot;
use mrrcal_problems::three_point::{to_pose_dataset, RotationFit, ThreePointMethod};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::robust::{inlier_scale, mad_scale, robust_sigma};
use mrrcal_solvers::problem::{Blocks, Loss, Residuals, ScaledLoss, Vector};
use reassemble::reassemble;
use serde::Serialize;
use std::collections::BTreeMap;

/// One decision of the setup: a setting, the value used, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Decision {
    /// The setting (`frame`, `tool`, `unseen`, …).
    pub setting: String,
    /// The value used.
    pub value: String,
    /// Why: given on the command line, a default, or found from the data.
    pub reason: String,
}

/// What the setup did: the record of a problem's making, beside the solver's run
/// record in every output.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SetupRecord {
    /// The robot source.
    pub robot: String,
    /// The identification data (file name).
    pub data: String,
    /// The validation data, when given.
    pub validation: Option<String>,
    /// The settings used, with their reasons.
    pub decisions: Vec<Decision>,
    /// The free parameters, as outputs name them (`m4.ds (arm_3_joint.ds)`).
    pub free_parameters: Vec<String>,
    /// Parameters held fixed because the data cannot see them.
    pub fixed_unseen: Vec<String>,
    /// Notes for the user (also printed).
    pub notes: Vec<String>,
    /// What is probably wrong although the run went on (a unit given explicitly that
    /// the data contradict, validation data in another frame): printed on stderr as
    /// `warning:` lines.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// Numbers the setup measured (e.g. the loss of orthogonality of a three-point conversion).
    pub diagnostics: BTreeMap<String, f64>,
    /// The robust loss the fit minimises, with its scale; `None`: least squares.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub loss: Option<ScaledLoss>,
    /// The residual's weights as used: w₁, w₂, the per-axis factors, and σ when given.
    pub weights: WeightSpec,
    /// The cross-validation that chose the model (`--model auto`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cross_validation: Option<select::CrossValidation>,
}

impl SetupRecord {
    fn decide(&mut self, setting: &str, value: impl Into<String>, reason: impl Into<String>) {
        self.decisions.push(Decision {
            setting: setting.into(),
            value: value.into(),
            reason: reason.into(),
        });
    }
}

/// A problem ready for any back end, with the data as measured.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The robot as given (before `--from` reassembly).
    pub nominal: Robot,
    /// The problem (its robot is the model the calibration starts from).
    pub problem: CalibrationProblem,
    /// The identification data as measured (the problem's may be converted, e.g.
    /// three-point centres to poses).
    pub measured: Dataset,
    /// Validation data, when given (or held out by `--holdout`).
    pub validation: Option<Dataset>,
    /// The validation poses within the joint ranges of the identification data, when
    /// some validation poses lie outside them.
    pub validation_in_range: Option<Dataset>,
    /// What the setup did.
    pub setup: SetupRecord,
}

/// The files and robot a problem is made from.
#[derive(Debug, Clone)]
pub struct Inputs {
    /// The robot.
    pub robot: RobotSource,
    /// Start from the module corrections of this calibrated robot (modules matched by
    /// listed index, e.g. after reassembly with a new path matrix; thesis ch. 7).
    pub from: Option<RobotSource>,
    /// Identification measurements (CSV).
    pub data: String,
    /// Validation measurements (CSV), when given.
    pub validation: Option<String>,
    /// Without a validation file: hold out this share of the data (seeded split).
    pub holdout: Option<Holdout>,
    /// How the measurement files are read (columns, units, rotation format).
    pub columns: ReadOptions,
}

/// A seeded hold-out split of the identification data (`--holdout 25%`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Holdout {
    /// The share held out, in (0, 1).
    pub fraction: f64,
    /// The seed of the split.
    pub seed: u64,
}

/// Load the inputs and make the problem of `spec` ([`prepare_problem`]).
pub fn prepare(inputs: &Inputs, spec: &ModelSpec) -> Result<Prepared, CliError> {
    let (nominal, robot_notes) = inputs.robot.load_with_notes()?;
    let robot = match &inputs.from {
        None => nominal.clone(),
        Some(from) => reassemble(&nominal, &from.load()?)
            .map_err(|m| CliError::Usage(format!("--from {}: {m}", from.describe())))?,
    };
    let mut read_notes = robot_notes;
    let mut read_warnings = Vec::new();
    let mut assumed = Vec::new();
    // Weights matter to the fit only: validation files are read without the weight column.
    let unweighted = ReadOptions {
        weight_column: None,
        weight_unit: None,
        ..inputs.columns.clone()
    };
    let mut read = |path: &str, options: &ReadOptions| -> Result<Dataset, CliError> {
        let result = load_dataset(path, &robot, options)?;
        read_notes.extend(result.notes.into_iter().map(|n| format!("{path}: {n}")));
        read_warnings.extend(result.warnings.into_iter().map(|w| format!("{path}: {w}")));
        if assumed.is_empty() {
            assumed = result.assumed;
        }
        Ok(result.dataset)
    };
    let data = read(&inputs.data, &inputs.columns)?;
    let validation = inputs
        .validation
        .as_deref()
        .map(|v| read(v, &unweighted))
        .transpose()?;
    let (data, validation) = match (inputs.holdout, validation) {
        (Some(_), Some(_)) => {
            return Err(CliError::Usage(
                "--holdout splits --data when there is no validation file; --validation is given".into(),
            ))
        }
        (Some(h), None) => {
            let (fit, held) = validation::holdout(&data, h.fraction, h.seed).map_err(CliError::Usage)?;
            (fit, Some(held))
        }
        (None, v) => (data, v),
    };
    if let Some(v) = &validation {
        if v.kind != data.kind {
            return Err(CliError::Usage(format!(
                "--validation {} holds {} measurements, --data holds {}",
                v.name,
                v.kind.as_str(),
                data.kind.as_str()
            )));
        }
    }
    let (problem, mut setup) = prepare_problem(robot, &data, spec)?;
    setup.notes.splice(0..0, read_notes);
    setup.warnings.splice(0..0, read_warnings);
    for a in assumed {
        setup.decide("columns", a, "default: see docs/measurements.md");
    }
    setup.robot = inputs.robot.describe();
    setup.validation = validation.as_ref().map(|v| v.name.clone());
    let validation_in_range = validation.as_ref().and_then(|v| {
        let (inside, note) = validation::within_ranges(problem.robot(), &data, v)?;
        setup.notes.push(note);
        Some(inside)
    });
    if let Some(from) = &inputs.from {
        setup.notes.push(from_note(
            &from.describe(),
            &inputs.robot.describe(),
            &nominal,
            &problem,
            &data,
            validation.as_ref(),
            &mut setup.diagnostics,
        ));
    }
    Ok(Prepared {
        nominal,
        problem,
        measured: data,
        validation,
        validation_in_range,
        setup,
    })
}

/// The problem of `spec` on `robot` and `data`: the data converted as the spec says,
/// the free parameters of the model (for `--model auto` those of the preset
/// cross-validation chose, [`select`]), the weights, and the unseen parameters fixed
/// or noted.
pub fn prepare_problem(
    robot: Robot,
    data: &Dataset,
    spec: &ModelSpec,
) -> Result<(CalibrationProblem, SetupRecord), CliError> {
    if spec.preset == ModelPreset::Auto {
        let cv = select::cross_validate(&robot, data, spec)?;
        let chosen = ModelSpec {
            preset: cv.chosen().model,
            compliance: cv.chosen().compliance,
            ..spec.clone()
        };
        let (problem, mut setup) = prepare_problem(robot, data, &chosen)?;
        if let Some(d) = setup.decisions.iter_mut().find(|d| d.setting == "model") {
            d.value = cv.chosen().name();
            d.reason = format!(
                "given (--model auto): {} cross-validation, the simplest model within one standard error of the \
                 lowest held-out error",
                cv.scheme
            );
        }
        setup.notes.push(cv.table());
        setup.cross_validation = Some(cv);
        return Ok((problem, setup));
    }
    let mut setup = SetupRecord {
        robot: robot.name.clone(),
        data: data.name.clone(),
        ..SetupRecord::default()
    };
    let weights = checked_weights(&spec.weights)?;
    setup.weights = weights;
    let converted = converted_data(data, &robot, spec.three_point, &mut setup)?;
    let free = free_parameters(&robot, spec).map_err(CliError::Usage)?;
    setup.notes.extend(free.notes.iter().cloned());
    let reason = |setting: &str| {
        if spec.given.contains(setting) {
            format!("given (--{setting})")
        } else {
            "default".to_string()
        }
    };
    setup.decide("model", spec.preset.as_str(), reason("model"));
    setup.decide("frame", spec.frame.as_str(), reason("frame"));
    setup.decide(
        "tool",
        free.tool.as_str(),
        match spec.tool {
            Some(_) => reason("tool"),
            None if free.tool == Knowledge::Unknown => {
                "default: the robot ends with a fixed tool module".into()
            }
            None => "default: the robot has no fixed tool module".into(),
        },
    );
    let robot = register::registered(
        robot,
        data,
        register::Unknowns {
            frame: spec.frame,
            tool: free.tool,
        },
        &mut setup,
    )?;
    let problem = CalibrationProblem::new(
        robot,
        free.layout,
        converted,
        Weights {
            position_axes: weights.position_axes.into(),
            orientation_axes: weights.orientation_axes.into(),
            ..Weights::new(weights.position, weights.orientation)
        },
    )
    .map_err(CliError::Usage)?
    .with_gravity(spec.gravity);
    let unseen = if data.kind.is_paired() {
        setup.decide(
            "unseen",
            "fix",
            format!(
                "{} data: the Jacobian is rank deficient by construction (the base is invisible)",
                data.kind.as_str()
            ),
        );
        Unseen::Fix
    } else {
        setup.decide("unseen", spec.unseen_name(), reason("unseen"));
        spec.unseen
    };
    let problem = match unseen {
        Unseen::Fix => {
            let unseen = unseen::unseen_parameters(&problem).map_err(CliError::Usage)?;
            let positions: Vec<usize> = unseen.iter().map(|u| u.position).collect();
            let labels: Vec<String> = unseen.into_iter().map(|u| u.label).collect();
            if !labels.is_empty() {
                setup.notes.push(unseen::fixed_note(&labels));
            }
            setup.fixed_unseen = labels;
            unseen::without(&problem, &positions).map_err(CliError::Usage)?
        }
        Unseen::Free => {
            // Only a warning here: a failed analysis (non-finite Jacobian) is the solver's to report.
            if let Ok(unseen) = unseen::unseen_parameters(&problem) {
                let labels: Vec<String> = unseen.into_iter().map(|u| u.label).collect();
                if !labels.is_empty() {
                    setup.notes.push(unseen::free_note(&labels));
                }
            }
            problem
        }
    };
    setup.free_parameters = (0..problem.layout().len())
        .map(|k| problem.layout().label(k))
        .collect();
    setup.loss = robust_loss(&problem, spec.loss, &mut setup)?;
    Ok((problem, setup))
}

/// The loss of `spec` with its scale: given, or [`default_scale`]
/// (docs/statistics.md, "Robust loss").
fn robust_loss(
    problem: &CalibrationProblem,
    spec: LossSpec,
    setup: &mut SetupRecord,
) -> Result<Option<ScaledLoss>, CliError> {
    if spec.loss == Loss::Linear {
        return Ok(None);
    }
    let (scale, reason) = match spec.scale {
        Some(s) => (s, "given (--loss, --loss-scale)".to_string()),
        None => default_scale(problem, spec.loss)?,
    };
    let loss =
        ScaledLoss::new(spec.loss, scale).map_err(|e| CliError::Usage(format!("--loss-scale: {e}")))?;
    setup.decide("loss", format!("{}, scale {scale:.4e}", spec.loss), reason);
    setup.notes.push(format!(
        "robust loss {} at scale {scale:.4e} (residual units): the fit minimises ½ Σ ρ(‖rᵢ‖²) over the measurements; \
         the accuracy and the calibrated robot are of the plain model",
        spec.loss
    ));
    Ok(Some(loss))
}

/// The default scale of `loss` on `problem`, from a robust estimate of the noise: an
/// `lm` fit from x = 0 under `loss` at the start's scale S₀ (1.4826·MAD of the
/// measurements' residual norms ‖rᵢ‖/√k at x = 0, of the size of the nominal model's
/// error), then σ̂ = √(median ‖rᵢ‖² / median χ²ₖ · m/(m − p)) of the fit's residual
/// blocks ([`robust_sigma`], with the degrees-of-freedom factor of m rows and p
/// parameters) and S = σ̂ √χ²ₖ,₀.₉₉ ([`inlier_scale`]), the bound below which
/// 99 % of inlier blocks stay; refitted at S until S settles. When the first fit fails,
/// S₀ is kept and the reason says so. Returns the scale and the reason recorded in the setup.
fn default_scale(problem: &CalibrationProblem, loss: Loss) -> Result<(f64, String), CliError> {
    let rows = problem.rows_per_measurement();
    let blocks = problem.num_blocks();
    let zero = Vector::zeros(problem.layout().len());
    let start = problem
        .residuals(&zero)
        .map_err(|e| CliError::Usage(format!("--loss {loss}: {e}")))?;
    let start_scale = mad_scale(&start, rows).ok_or_else(|| {
        CliError::Usage(format!(
            "--loss {loss}: the residuals at the start have no spread to take a scale from; give --loss-scale"
        ))
    })?;
    let at_start =
        format!("1.4826·MAD of the {blocks} measurements' residual norms ‖rᵢ‖/√{rows} at the start");
    // σ̂ of a fit under the loss at `scale`, None when the fit fails.
    let sigma_at = |scale: f64| {
        let preliminary = ScaledLoss::new(loss, scale).ok()?;
        let record =
            nonnegative::solve(problem, Some(preliminary), "lm", &OptionMap::default(), &zero, 1).ok()?;
        let r = record.is_usable().then(|| {
            problem
                .residuals(&Vector::from_column_slice(&record.parameters))
                .ok()
        })??;
        // A fit of p parameters to m rows leaves residuals smaller than the noise by
        // √((m − p)/m) on average: undo that shrinkage, as σ̂² = ‖r‖²/(m − p) does.
        let (m, p) = (problem.num_residuals() as f64, problem.num_params() as f64);
        (m > p).then(|| robust_sigma(&r, rows).map(|s| s * (m / (m - p)).sqrt()))?
    };
    // A fit at a scale far above the noise still feels the bad rows (huber and soft-l1
    // pull with a constant force), which inflates σ̂: refit at the new scale until it
    // settles (within 10 %), at most `ROUNDS` fits.
    const ROUNDS: usize = 4;
    let mut fitted: Option<(f64, f64, usize)> = None;
    let mut scale = start_scale;
    for round in 1..=ROUNDS {
        let Some(sigma) = sigma_at(scale) else { break };
        let next = inlier_scale(sigma, rows);
        fitted = Some((sigma, next, round));
        let settled = (next / scale - 1.0).abs() < 0.1;
        scale = next;
        if settled {
            break;
        }
    }
    Ok(match fitted {
        Some((sigma, scale, rounds)) => (
            scale,
            format!(
                "given (--loss); scale σ̂·√χ²({rows}, 0.99) with σ̂ = {sigma:.4e} = √(median ‖rᵢ‖² / median χ²({rows})) \
                 of lm fits under {loss} ({rounds} rounds, the first at {at_start}, {start_scale:.4e})"
            ),
        ),
        None => (
            start_scale,
            format!("given (--loss); scale {at_start} (the preliminary fit for σ̂ failed)"),
        ),
    })
}

impl ModelSpec {
    fn unseen_name(&self) -> &'static str {
        match self.unseen {
            Unseen::Fix => "fix",
            Unseen::Free => "free",
        }
    }
}

/// The weights, checked finite and non-negative, not both zero.
fn checked_weights(w: &WeightSpec) -> Result<WeightSpec, CliError> {
    for (name, v) in [("--w1", w.position), ("--w2", w.orientation)] {
        if !v.is_finite() || v < 0.0 {
            return Err(CliError::Usage(format!(
                "{name}: {v} must be a finite number >= 0"
            )));
        }
    }
    if w.position == 0.0 && w.orientation == 0.0 {
        return Err(CliError::Usage(
            "--w1 0 --w2 0: with both weights zero every residual is zero, and nothing can be calibrated"
                .into(),
        ));
    }
    Ok(*w)
}

/// The data the problem is built on: three-point data converted to poses when
/// `method` says so, with the notes and diagnostics of the conversion.
fn converted_data(
    data: &Dataset,
    robot: &Robot,
    method: ThreePointMethod,
    setup: &mut SetupRecord,
) -> Result<Dataset, CliError> {
    if data.kind != MeasurementKind::ThreePoint {
        if method != ThreePointMethod::DEFAULT {
            return Err(CliError::Usage(format!(
                "--three-point applies to three-point data; {} holds {} measurements",
                data.name,
                data.kind.as_str()
            )));
        }
        return Ok(data.clone());
    }
    let (fit, equation) = match method {
        ThreePointMethod::Points => {
            setup.notes.push(
                "three-point data: residual on the nine measured coordinates p + R t_k − m_k (--three-point points)"
                    .into(),
            );
            return Ok(data.clone());
        }
        ThreePointMethod::Pose(fit @ RotationFit::Kabsch) => {
            (fit, "least-squares rotation (Kabsch), orthonormal")
        }
        ThreePointMethod::Pose(fit @ RotationFit::LineVectors) => (
            fit,
            "R_m = D_f D_o⁻¹ (Eq. 3.50–3.53), projected onto the nearest rotation for the pose residual",
        ),
    };
    let target = robot.target.as_ref().ok_or_else(|| {
        CliError::Usage(format!(
            "{}: three-point measurements need a [target] in the robot file",
            data.name
        ))
    })?;
    let c = to_pose_dataset(data, target, fit).map_err(CliError::Usage)?;
    setup.notes.push(format!(
        "three-point data converted to {} poses by {} ({equation}); loss of orthogonality ‖R_mᵀR_m − I‖ \
         before projection: max {:.3e}, RMS {:.3e}",
        c.dataset.measurements.len(),
        method.as_str(),
        c.orthogonality_loss_max,
        c.orthogonality_loss_rms
    ));
    setup.diagnostics.insert(
        "three_point_orthogonality_loss_max".into(),
        c.orthogonality_loss_max,
    );
    setup.diagnostics.insert(
        "three_point_orthogonality_loss_rms".into(),
        c.orthogonality_loss_rms,
    );
    Ok(c.dataset)
}

/// The note of a start from another robot's module corrections (`--from`).
fn from_note(
    from: &str,
    robot: &str,
    nominal: &Robot,
    problem: &CalibrationProblem,
    data: &Dataset,
    validation: Option<&Dataset>,
    diagnostics: &mut BTreeMap<String, f64>,
) -> String {
    let rms = |d: &Dataset, r: &Robot| accuracy_under(r, d, problem.gravity()).rms_position;
    let mut note = format!(
        "started from the module corrections of {from} (modules matched by listed index; base from {robot}): \
         before re-identification, data RMS position {:.3e} m (nominal model {:.3e} m)",
        rms(data, problem.robot()),
        rms(data, nominal)
    );
    diagnostics.insert("from_nominal_data_rms_position".into(), rms(data, nominal));
    if let Some(v) = validation {
        note.push_str(&format!(
            ", validation RMS position {:.3e} m (nominal model {:.3e} m)",
            rms(v, problem.robot()),
            rms(v, nominal)
        ));
        diagnostics.insert("from_nominal_validation_rms_position".into(), rms(v, nominal));
    }
    note
}
