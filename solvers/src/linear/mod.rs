//! Back end `linear`: the conventional linearised calibration (thesis ch. 4, Fig. 4.1).
//!
//! The model is linearised, ΔX ≈ J Δg (Eq. 4.1), the correction is identified by
//! the pseudo-inverse, Δg = J⁺ΔX (Eq. 4.26/4.27, [`pseudo_inverse_solve`]), and the
//! model is compensated with it (Eq. 4.28–4.30); this repeats until the pose error is
//! small enough. The model — how ΔX is computed and how a correction is applied, the
//! four categories of Table 4.1 — is the problem's [`LinearModel`]; this module is
//! the generic iteration over it. For a problem that only has a Jacobian
//! ([`JacobianModel`]) the iteration is Gauss–Newton with an SVD pseudo-inverse.
//!
//! # The iteration ([`iterate`])
//! At each iteration k = 0, 1, … the model is linearised once (counted as one residual
//! and one Jacobian evaluation), RMSPE/RMSOE/RMSE of ΔX are computed (Eq. 4.31a–c,
//! [`pose_error_rms`]), Δg = J⁺ΔX is computed, the iteration is recorded, and then the
//! tests below are made in this order; the first that holds ends the run:
//! 1. ΔX or J is not finite, or RMSE is not finite → `Diverged`.
//! 2. RMSE ≤ `tolerance` (the thesis's RMSE ≤ |δ|, Fig. 4.1) → `Converged`.
//! 3. RMSE > [`DIVERGENCE_FACTOR`] × the RMSE at k = 0 → `Diverged`.
//! 4. the SVD failed to converge → `NumericalError`.
//! 5. ‖Δg‖ ≤ `step-tolerance`·(‖x‖ + `step-tolerance`), x the model's parameter
//!    vector → `Converged`: the model is at a stationary point of the least-squares
//!    fit (Δg = 0 exactly where Jᵀ ΔX = 0) within about ‖Δg‖ of it. This is how a
//!    problem with a non-zero residual at its solution (noisy data, NIST Misra1a)
//!    stops: its RMSE never reaches `tolerance`. (A relaxed iteration, λ < 1,
//!    converges only linearly and may also stop here on a zero-residual problem.)
//!    The test is on the whole vector's norm, not per parameter, so that parameters
//!    whose value is zero do not demand an impossible accuracy; parameters of very
//!    different magnitudes are therefore tested at the scale of the largest.
//! 6. k = `max-iterations` → `BudgetExhausted`.
//!
//! Otherwise the model is compensated with the step s = λΔg + μ·s_previous
//! (relaxation λ and forgetting μ, below), and k advances, unless
//! 7. the compensation left the model's parameter vector bit for bit unchanged →
//!    `Stalled`: the step is below the floating-point resolution of the parameters
//!    although the model is not stationary (this no-op compensation is not counted).
//!
//! The returned x is the model's parameter vector at the last linearisation: its
//! RMSE is the last one recorded (no step is applied after the last test).
//! `iterations` is the number of compensations applied, so every run that gets past
//! the first linearisation has
//! **residual evaluations = Jacobian evaluations = iterations + 1**, and a history of
//! iterations + 1 records (0 ..= iterations); only a model that fails to evaluate
//! mid-run (a `NumericalError`) has one record fewer than linearisations.
//!
//! # Relaxation and forgetting factors (Fig. 6.5)
//! The thesis's panel names a relaxation factor (default 1) and a forgetting factor
//! (default 0) without defining them. We read the relaxation factor λ ∈ (0, 2] as the
//! usual under/over-relaxation of the correction, s = λΔg, and the forgetting factor
//! μ ∈ [0, 1) as a memory of the previous step, s_k = λΔg_k + μ·s_{k−1} (a momentum
//! term; μ = 0 forgets the previous step entirely and gives the plain Fig. 4.1 loop).
//! This is our interpretation, not the thesis's definition.
//!
//! # History and diagnostics
//! Every record has the framework cost ½‖r(x)‖² at the model's parameter vector
//! ([`Evaluator::record_iteration`], uncounted) and the extras `rmse`, `rmspe` (when
//! ΔX has position rows), `rmsoe` (when it has orientation rows), and, when the
//! linearisation is finite, `rank`, `condition-number` (κ(JᵀJ), ∞ when J is
//! rank-deficient; see [`PseudoInverseSolution`]) and `correction-norm` (‖Δg‖); then
//! the model's own [`LinearModel::diagnostics`] (e.g. `orthogonality-loss`). The
//! outcome's diagnostics are the last record's extras; a note says when J was
//! rank-deficient at some iteration.

mod pseudo_inverse;
mod rms;

pub use crate::problem::linear_model::{
    Compensation, ErrorCalculation, ErrorModel, JacobianModel, LinearConfig, LinearModel, LinearModelSource,
    Linearization, RowKind,
};
pub use pseudo_inverse::{pseudo_inverse_solve, PseudoInverseSolution};
pub use rms::{pose_error_rms, PoseErrorRms};

use crate::backend::{Backend, RunContext, Solve, SolverOutcome};
use crate::error::SolverError;
use crate::evaluation::{CountedLinearModel, Evaluator};
use crate::options::OptionReader;
use crate::problem::{Residuals, Vector};
use crate::record::{Termination, TerminationStatus};

/// Largest `max-iterations` (each compensation keeps a history record).
pub const MAX_ITERATIONS: usize = 1_000_000;

/// RMSE growth, relative to the first iteration's, beyond which the run is `Diverged`.
pub const DIVERGENCE_FACTOR: f64 = 1e6;

/// Option values of `error-model`, in listing order (the first is the default).
const ERROR_MODELS: [(&str, ErrorModel); 3] = [
    ("auto", ErrorModel::Auto),
    ("pose", ErrorModel::FullPose),
    ("position", ErrorModel::Position),
];

/// Options of the `linear` back end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Table 4.1 category, 1–4 (option `category`): 1 = skew update + differential
    /// error, 2 = skew update + PRY inversion, 3 = PRY update + differential error,
    /// 4 = PRY update + PRY inversion. Default 3, the combination the thesis
    /// recommends (Eq. 4.29 keeps rotations orthogonal, Eq. 4.20 has no quadrant
    /// sensitivity).
    pub category: u8,
    /// Position-only (Eq. 4.5) or full-pose (Eq. 4.2) rows (option `error-model`,
    /// `auto` | `pose` | `position`). Default `auto`: full pose where the data observe
    /// the tip orientation, position rows otherwise.
    pub error_model: ErrorModel,
    /// Stop when RMSE ≤ this (the thesis's |δ|, Fig. 4.1; option `tolerance`, ≥ 0, in
    /// the units of ΔX). Default 1e-12: the thesis's panel uses 1e-5, but our
    /// noise-free accuracy target is 1e-9 m, and Gauss–Newton reaches 1e-12 in one or
    /// two more iterations once it is near, so the stop is well below the target.
    pub tolerance: f64,
    /// Maximum number of compensations (option `max-iterations`). Default 50: the
    /// thesis's position calibration converges in ≤ 6 iterations (§6.1) and its panel
    /// allows 10; 50 leaves room for relaxation < 1 and still bounds the
    /// non-convergent full-pose runs (Fig. 6.7).
    pub max_iterations: usize,
    /// Relaxation factor λ ∈ (0, 2], step = λΔg (option `relaxation`; Fig. 6.5). Default 1.
    pub relaxation: f64,
    /// Forgetting factor μ ∈ [0, 1), step = λΔg + μ·previous step (option
    /// `forgetting`; Fig. 6.5, our interpretation: see the module docs). Default 0.
    pub forgetting: f64,
    /// Relative rank tolerance of the pseudo-inverse ∈ [0, 1): singular values below
    /// this × σ_max are dropped (option `rank-tolerance`). Default 1e-10.
    pub rank_tolerance: f64,
    /// Stationarity test ∈ [0, 1): stop when ‖Δg‖ ≤ this·(‖x‖ + this) (option
    /// `step-tolerance`; MINPACK's `xtol` form). Default 1e-10: about ten significant
    /// digits of the parameters where the residual cannot go to zero.
    pub step_tolerance: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            category: 3,
            error_model: ErrorModel::Auto,
            tolerance: 1e-12,
            max_iterations: 50,
            relaxation: 1.0,
            forgetting: 0.0,
            rank_tolerance: 1e-10,
            step_tolerance: 1e-10,
        }
    }
}

fn invalid(option: &str, value: impl ToString, reason: &str) -> SolverError {
    SolverError::InvalidOption {
        solver: Linear::NAME.into(),
        option: option.into(),
        value: value.to_string(),
        reason: reason.into(),
    }
}

impl Options {
    /// Read the options `category`, `error-model`, `tolerance`, `max-iterations`,
    /// `relaxation`, `forgetting`, `rank-tolerance`, `step-tolerance`, and validate
    /// them (ranges documented on the fields; the only check of them).
    pub fn read(reader: &mut OptionReader) -> Result<Options, SolverError> {
        let d = Options::default();
        let category = reader.parse(
            "category",
            d.category,
            "Table 4.1 category: 1 skew update + differential error, 2 skew update + PRY \
             inversion, 3 PRY update + differential error, 4 PRY update + PRY inversion",
        )?;
        let names: Vec<&str> = ERROR_MODELS.iter().map(|(name, _)| *name).collect();
        let default_name = ERROR_MODELS
            .iter()
            .find(|(_, model)| *model == d.error_model)
            .map_or(names[0], |(name, _)| *name);
        let error_model = ERROR_MODELS[reader.choice(
            "error-model",
            default_name,
            &names,
            "rows of ΔX: full pose (Eq. 4.2) or position only (Eq. 4.5)",
        )?]
        .1;
        let tolerance = reader.parse(
            "tolerance",
            d.tolerance,
            "stop when the RMS pose error (Eq. 4.31c) is at most this",
        )?;
        let max_iterations = reader.usize_in(
            "max-iterations",
            d.max_iterations,
            0,
            MAX_ITERATIONS,
            "maximum compensations",
        )?;
        let relaxation = reader.parse(
            "relaxation",
            d.relaxation,
            "relaxation factor in (0, 2]: step = λΔg",
        )?;
        let forgetting = reader.parse(
            "forgetting",
            d.forgetting,
            "forgetting factor in [0, 1): step = λΔg + μ·previous step",
        )?;
        let rank_tolerance = reader.parse(
            "rank-tolerance",
            d.rank_tolerance,
            "pseudo-inverse drops singular values below this × the largest, in [0, 1)",
        )?;
        let step_tolerance = reader.parse(
            "step-tolerance",
            d.step_tolerance,
            "converged when ‖Δg‖ <= this·(‖x‖ + this), in [0, 1)",
        )?;
        let options = Options {
            category,
            error_model,
            tolerance,
            max_iterations,
            relaxation,
            forgetting,
            rank_tolerance,
            step_tolerance,
        };
        // Through the reader, so that the error names the option as the user gave it
        // (with any prefix a composite back end reads it under).
        match options.first_violation() {
            Some((name, value, reason)) => Err(reader.invalid(name, value, reason)),
            None => Ok(options),
        }
    }

    /// The model variant of [`Options::category`] and [`Options::error_model`]
    /// (Table 4.1); an `InvalidOption` error for a category outside 1–4.
    pub fn config(&self) -> Result<LinearConfig, SolverError> {
        LinearConfig::category(self.error_model, self.category).ok_or_else(|| {
            let (name, value, reason) = category_violation(self.category);
            invalid(name, value, reason)
        })
    }

    /// The first option out of range: its name, value and what is wrong.
    fn first_violation(&self) -> Option<(&'static str, String, &'static str)> {
        if LinearConfig::category(self.error_model, self.category).is_none() {
            return Some(category_violation(self.category));
        }
        let unit = |v: f64| (0.0..1.0).contains(&v);
        let ranges = [
            (
                "tolerance",
                self.tolerance,
                self.tolerance >= 0.0,
                "must be a finite number >= 0",
            ),
            (
                "relaxation",
                self.relaxation,
                self.relaxation > 0.0 && self.relaxation <= 2.0,
                "must be in (0, 2]",
            ),
            (
                "forgetting",
                self.forgetting,
                unit(self.forgetting),
                "must be in [0, 1)",
            ),
            (
                "rank-tolerance",
                self.rank_tolerance,
                unit(self.rank_tolerance),
                "must be in [0, 1)",
            ),
            (
                "step-tolerance",
                self.step_tolerance,
                unit(self.step_tolerance),
                "must be in [0, 1)",
            ),
        ];
        ranges
            .into_iter()
            .find(|(_, value, in_range, _)| !(value.is_finite() && *in_range))
            .map(|(name, value, _, reason)| (name, value.to_string(), reason))
    }
}

fn category_violation(category: u8) -> (&'static str, String, &'static str) {
    (
        "category",
        category.to_string(),
        "must be 1, 2, 3 or 4 (Table 4.1)",
    )
}

/// Run the linear method on `evaluator`'s problem from `x0`: build its linearised
/// model in the variant of `options` (Table 4.1), wrap it for counting, and
/// [`iterate`]. A problem that cannot build that variant (e.g. full pose on
/// position-only data) is a `Setup` error.
pub fn identify<P: Residuals + LinearModelSource>(
    evaluator: &Evaluator<P>,
    x0: &Vector,
    options: &Options,
) -> Result<SolverOutcome, SolverError> {
    let config = options.config()?;
    let model = evaluator
        .problem()
        .linear_model(x0, config)
        .map_err(|e| SolverError::Setup {
            solver: Linear::NAME.into(),
            reason: format!(
                "cannot build the linearised model (category {}, {:?} error model): {e}",
                options.category, options.error_model
            ),
        })?;
    let mut counted = CountedLinearModel::new(model, evaluator.counters());
    iterate(evaluator, &mut counted, options)
}

/// The iteration of Fig. 4.1 on an already built model (stopping rules, counts and
/// history: see the module docs). The category and error model of `options` are not
/// used here (the model was built with them); the options are valid (checked when read).
/// `Err` only for invalid options, a model whose first linearisation fails, or a
/// linearisation whose shapes do not agree; every numerical outcome is a
/// termination status.
pub fn iterate<M: LinearModel, P: Residuals>(
    evaluator: &Evaluator<P>,
    counted: &mut CountedLinearModel<M>,
    options: &Options,
) -> Result<SolverOutcome, SolverError> {
    let n = counted.model().num_params();
    let mut previous_step = Vector::zeros(n);
    let mut initial_rmse = f64::NAN;
    let mut lowest_rank = n;
    let mut extras: Vec<(String, f64)> = Vec::new();
    let mut k = 0;
    let termination = loop {
        let linearization = match counted.linearize() {
            Ok(linearization) => linearization,
            Err(source) if k == 0 && !evaluator.out_of_time() => {
                return Err(SolverError::Problem {
                    solver: Linear::NAME.into(),
                    source,
                })
            }
            Err(e) => {
                break Termination::new(
                    TerminationStatus::NumericalError,
                    format!("linearisation failed after {k} compensations: {e}"),
                )
            }
        };
        check_shapes(&linearization, n)?;
        let error = &linearization.error;
        let jacobian = &linearization.jacobian;
        let rms = pose_error_rms(error, &linearization.row_kinds);
        let finite = error.iter().chain(jacobian.iter()).all(|v| v.is_finite()) && rms.rmse.is_finite();
        let solution = finite.then(|| pseudo_inverse_solve(jacobian, error, options.rank_tolerance));
        let x = counted.model().parameters();

        extras.clear();
        extras.push(("rmse".into(), rms.rmse));
        extras.extend(rms.rmspe.map(|v| ("rmspe".into(), v)));
        extras.extend(rms.rmsoe.map(|v| ("rmsoe".into(), v)));
        if let Some(s) = solution
            .as_ref()
            .filter(|s| s.delta.iter().all(|v| v.is_finite()))
        {
            lowest_rank = lowest_rank.min(s.rank);
            extras.push(("rank".into(), s.rank as f64));
            extras.push(("condition-number".into(), s.condition_number_jtj));
            extras.push(("correction-norm".into(), s.delta.norm()));
        }
        extras.extend(counted.model().diagnostics());
        let named: Vec<(&str, f64)> = extras.iter().map(|(name, v)| (name.as_str(), *v)).collect();
        evaluator.record_iteration(k, &x, &named);

        let rmse = rms.rmse;
        if k == 0 {
            initial_rmse = rmse;
        }
        let Some(solution) = solution else {
            break Termination::new(
                TerminationStatus::Diverged,
                format!("linearisation after {k} compensations is not finite (RMSE {rmse:e})"),
            );
        };
        if rmse <= options.tolerance {
            break Termination::new(
                TerminationStatus::Converged,
                format!("RMSE {rmse:e} <= tolerance {:e}", options.tolerance),
            );
        }
        if rmse > DIVERGENCE_FACTOR * initial_rmse {
            break Termination::new(
                TerminationStatus::Diverged,
                format!(
                    "RMSE grew from {initial_rmse:e} to {rmse:e} in {k} compensations \
                     (more than {DIVERGENCE_FACTOR:e} times)"
                ),
            );
        }
        let correction = solution.delta.norm();
        if !correction.is_finite() {
            break Termination::new(
                TerminationStatus::NumericalError,
                format!("the SVD of J did not converge after {k} compensations"),
            );
        }
        let threshold = options.step_tolerance * (x.norm() + options.step_tolerance);
        if correction <= threshold {
            break Termination::new(
                TerminationStatus::Converged,
                format!(
                    "correction ‖Δg‖ {correction:e} <= step-tolerance·(‖x‖ + step-tolerance) \
                     {threshold:e}: stationary to within the step tolerance \
                     (RMSE {rmse:e} > tolerance {:e})",
                    options.tolerance
                ),
            );
        }
        if k == options.max_iterations {
            break Termination::new(
                TerminationStatus::BudgetExhausted,
                format!(
                    "{k} compensations done; RMSE {rmse:e} > tolerance {:e}, ‖Δg‖ {correction:e}",
                    options.tolerance
                ),
            );
        }
        let step = solution.delta * options.relaxation + &previous_step * options.forgetting;
        if let Err(e) = counted.model_mut().compensate(&step) {
            break Termination::new(
                TerminationStatus::NumericalError,
                format!("compensation {} failed: {e}", k + 1),
            );
        }
        if counted.model().parameters() == x {
            break Termination::new(
                TerminationStatus::Stalled,
                format!(
                    "the step (‖λΔg + μ·previous step‖ {:e}) changed no parameter although \
                     ‖Δg‖ {correction:e} > {threshold:e} (RMSE {rmse:e})",
                    step.norm()
                ),
            );
        }
        previous_step = step;
        k += 1;
    };
    let mut outcome = SolverOutcome::new(counted.model().parameters(), termination, k);
    outcome.diagnostics = extras.into_iter().collect();
    if lowest_rank < n {
        outcome.notes.push(format!(
            "J was rank-deficient (rank down to {lowest_rank} of {n} parameters): Δg is the \
             minimum-norm least-squares correction, directions in J's null space were not changed"
        ));
    }
    Ok(outcome)
}

/// A `Setup` error unless ΔX, J and the row kinds of `linearization` agree with
/// each other and with the model's `n` parameters.
fn check_shapes(linearization: &Linearization, n: usize) -> Result<(), SolverError> {
    let (rows, columns) = linearization.jacobian.shape();
    let (errors, kinds) = (linearization.error.len(), linearization.row_kinds.len());
    if rows == errors && kinds == errors && columns == n {
        Ok(())
    } else {
        Err(SolverError::Setup {
            solver: Linear::NAME.into(),
            reason: format!(
                "the linearised model is inconsistent: ΔX has {errors} rows, {kinds} row kinds, \
                 J is {rows}×{columns}, the model has {n} parameters"
            ),
        })
    }
}

/// Back end `linear`: the conventional linearised calibration of thesis ch. 4.
pub struct Linear;

impl Backend for Linear {
    const NAME: &'static str = "linear";
    const SUMMARY: &'static str = "conventional linearised calibration (Lin 2008, ch. 4, Fig. 4.1): \
                                   iterated pseudo-inverse identification and model compensation, \
                                   Table 4.1 categories";
    type Options = Options;
    fn read_options(reader: &mut OptionReader) -> Result<Options, SolverError> {
        Options::read(reader)
    }
}

impl<P: Residuals + LinearModelSource> Solve<P> for Linear {
    fn solve(context: &RunContext<P>, options: &Options) -> Result<SolverOutcome, SolverError> {
        identify(&context.evaluator, &context.x0, options)
    }
}
