//! One calibration: a solver on a calibration problem, the calibrated robot, and its
//! accuracy before and after — shared by `calibrate` and `compare`.

use crate::setup::SetupRecord;
use mrrcal_problems::accuracy::{accuracy_under, Accuracy};
use mrrcal_problems::calibration::CalibrationProblem;
use mrrcal_problems::measurement::Dataset;
use mrrcal_problems::robot::{Base, CalibrationInfo, FrameTransform, Robot};
use mrrcal_problems::rotation::{pry_from_matrix, pry_matrix, PryInverse};
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::identifiability::DEFAULT_RANK_TOLERANCE;
use mrrcal_solvers::linalg::Decomposition;
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::{ScaledLoss, Vector};
use mrrcal_solvers::record::RunRecord;
use serde::Serialize;

/// mrrcal's version, stated in every record and report.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Accuracy before and after calibration on one dataset.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BeforeAfter {
    /// With the model before calibration.
    pub before: Accuracy,
    /// With the calibrated model.
    pub after: Accuracy,
}

/// How sure the identified parameters are: the Cramér–Rao covariance
/// Cov = σ̂² (JᵀJ)⁺ of the weighted residual at the result, on the directions the
/// column-scaled J sees (rank tolerance 1e-8·σ₁, [`Decomposition::covariance`], the
/// factorisation every other consumer of a Jacobian uses), σ̂² = ‖r‖² / (m − p) unless
/// σ was given (then the weights already make σ = 1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Uncertainty {
    /// Whether σ was estimated from the residuals (else given by --sigma-pos/--sigma-rot).
    pub sigma_estimated: bool,
    /// σ̂ in the residual's weighted units.
    pub sigma: f64,
    /// The standard error of each identified parameter (m, rad), by label.
    pub standard_errors: Vec<(String, f64)>,
    /// Pairs of parameters whose estimates correlate with |ρ| > 0.9, most correlated first.
    pub correlated: Vec<(String, String, f64)>,
}

/// The [`Uncertainty`] of the parameters at x; None when the Jacobian cannot be
/// evaluated or no degree of freedom is left.
pub fn uncertainty(problem: &CalibrationProblem, x: &Vector, sigma_given: bool) -> Option<Uncertainty> {
    use mrrcal_solvers::problem::{Jacobian, Residuals};
    let r = problem.residuals(x).ok()?;
    let j = problem.jacobian(x).ok()?;
    let (m, p) = (j.nrows(), j.ncols());
    let sigma = if sigma_given {
        1.0
    } else {
        if m <= p {
            return None;
        }
        (r.norm_squared() / (m - p) as f64).sqrt()
    };
    let cov = Decomposition::of(&j, DEFAULT_RANK_TOLERANCE)?.covariance() * (sigma * sigma);
    let labels: Vec<String> = (0..p).map(|k| problem.layout().label(k)).collect();
    let se: Vec<f64> = (0..p).map(|k| cov[(k, k)].max(0.0).sqrt()).collect();
    let mut correlated = Vec::new();
    for a in 0..p {
        for b in a + 1..p {
            let rho = cov[(a, b)] / (se[a] * se[b]);
            if rho.abs() > 0.9 {
                correlated.push((labels[a].clone(), labels[b].clone(), rho));
            }
        }
    }
    correlated.sort_by(|x, y| y.2.abs().total_cmp(&x.2.abs()));
    Some(Uncertainty {
        sigma_estimated: !sigma_given,
        sigma,
        standard_errors: labels.into_iter().zip(se).collect(),
        correlated,
    })
}

/// A finished calibration.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationRun {
    /// What the setup did (model, decisions, notes), when the run was set up from
    /// files by [`crate::setup::prepare`]; beside the solver's own record.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub setup: Option<SetupRecord>,
    /// The solver's run record.
    pub record: RunRecord,
    /// Accuracy on the identification data.
    pub data: BeforeAfter,
    /// Accuracy on the validation data, when given.
    pub validation: Option<BeforeAfter>,
    /// Accuracy on the validation poses whose joint values lie within the ranges of the
    /// identification data, when some do not (extrapolation).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub validation_in_range: Option<BeforeAfter>,
    /// How sure the identified parameters are, when computed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<Uncertainty>,
    /// Whether the solver failed (diverged, numerical error, or a worse cost than at the start).
    pub failed: bool,
}

/// Run solver `solver` on `problem` from x0 and measure the result.
pub fn calibrate(
    problem: &CalibrationProblem,
    solver: &str,
    options: &OptionMap,
    x0: &Vector,
    seed: u64,
    validation: Option<&Dataset>,
) -> Result<CalibrationRun, SolverError> {
    calibrate_measured(
        problem,
        solver,
        options,
        x0,
        seed,
        problem.dataset(),
        validation,
        None,
    )
}

/// [`calibrate`], with the identification accuracy measured on `measured` instead of
/// the problem's own dataset: the measurements as taken, when the problem was given
/// a converted form of them (three-point centres converted to poses), and the fit
/// under robust loss `loss` when given (one block per measurement; the accuracy and
/// the calibrated robot are of the plain model).
#[allow(clippy::too_many_arguments)]
pub fn calibrate_measured(
    problem: &CalibrationProblem,
    solver: &str,
    options: &OptionMap,
    x0: &Vector,
    seed: u64,
    measured: &Dataset,
    validation: Option<&Dataset>,
    loss: Option<ScaledLoss>,
) -> Result<CalibrationRun, SolverError> {
    let record = crate::setup::nonnegative::solve(problem, loss, solver, options, x0, seed)?;
    Ok(measured_run(problem, record, x0, measured, validation))
}

/// The calibration run of `record` on `problem` from `x0`: the accuracy before and
/// after on the identification data `measured` and on `validation`.
pub fn measured_run(
    problem: &CalibrationProblem,
    record: RunRecord,
    x0: &Vector,
    measured: &Dataset,
    validation: Option<&Dataset>,
) -> CalibrationRun {
    let x = Vector::from_column_slice(&record.parameters);
    let before_robot = problem.corrected_robot(x0);
    let after_robot = problem.corrected_robot(&x);
    let measure = |d: &Dataset| BeforeAfter {
        before: accuracy_under(&before_robot, d, problem.gravity()),
        after: accuracy_under(&after_robot, d, problem.gravity()),
    };
    let failed = !record.is_usable();
    CalibrationRun {
        setup: None,
        data: measure(measured),
        validation: validation.map(measure),
        validation_in_range: None,
        uncertainty: None,
        record,
        failed,
    }
}

/// The calibrated robot of a run: corrections applied to body/pry (and the base, when
/// the measurement frame was known), and a `[calibration]` table (docs/robot-toml.md).
///
/// With an unknown measurement frame (`robot_base` is the robot file's base) the
/// identified base pose is no part of the robot: the robot keeps `robot_base`, and
/// `[calibration] frame` holds the measured transform X from the robot's base frame
/// to the measurement frame, R₀' = R_X R₀ and p₀' = R_X p₀ + t_X, so
/// R_X = R₀' R₀ᵀ, t_X = p₀' − R_X p₀.
pub fn calibrated_robot(
    problem: &CalibrationProblem,
    run: &CalibrationRun,
    date: String,
    robot_base: Option<&Base>,
) -> Robot {
    let x = Vector::from_column_slice(&run.record.parameters);
    let mut robot = problem.corrected_robot(&x);
    let frame = robot_base.map(|nominal| {
        let measured = pry_matrix(&robot.base.orientation);
        let r = measured * pry_matrix(&nominal.orientation).transpose();
        let transform = FrameTransform {
            position: robot.base.position - r * nominal.position,
            orientation: pry_from_matrix(&r, PryInverse::Atan2PositiveRoot),
        };
        robot.base = nominal.clone();
        transform
    });
    let mut statistics = std::collections::BTreeMap::new();
    let mut put = |name: &str, v: Option<f64>| {
        if let Some(v) = v {
            statistics.insert(name.to_string(), v);
        }
    };
    put("data_rms_position_before", Some(run.data.before.rms_position));
    put("data_rms_position_after", Some(run.data.after.rms_position));
    put("data_rms_orientation_before", run.data.before.rms_orientation);
    put("data_rms_orientation_after", run.data.after.rms_orientation);
    if let Some(v) = &run.validation {
        put("validation_rms_position_before", Some(v.before.rms_position));
        put("validation_rms_position_after", Some(v.after.rms_position));
        put("validation_rms_orientation_before", v.before.rms_orientation);
        put("validation_rms_orientation_after", v.after.rms_orientation);
    }
    put("initial_cost", Some(run.record.initial_cost));
    put("final_cost", Some(run.record.final_cost));
    for (name, se) in run.record.parameter_names.iter().zip(
        run.uncertainty
            .iter()
            .flat_map(|u| u.standard_errors.iter().map(|(_, s)| *s)),
    ) {
        put(&format!("standard_error.{name}"), Some(se));
    }
    robot.calibration = Some(CalibrationInfo {
        solver: run.record.solver.clone(),
        identified: run
            .record
            .parameter_names
            .iter()
            .cloned()
            .zip(run.record.parameters.iter().copied())
            .collect(),
        statistics,
        date,
        dataset: problem.dataset().name.clone(),
        version: VERSION.to_string(),
        frame,
    });
    robot
}
