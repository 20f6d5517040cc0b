//! Back end `lm`: Levenberg–Marquardt on the nonlinear formulation ΔX(Δg) → 0
//! (Lin 2008, Eq. 1.7), through the `levenberg-marquardt` crate, a port of MINPACK's
//! `lmder` (Moré 1978, "The Levenberg–Marquardt algorithm: implementation and theory").
//!
//! The crate is handed an orthogonally equivalent problem of r + 1 rows instead of the
//! m-row one (r its parameters; `adapter.rs`, docs/performance.md): its pivoted QR is
//! then O(r³) per Jacobian, the O(mr²) work done once by faer's blocked QR.
//!
//! Iterations are Jacobian evaluations: MINPACK computes one Jacobian per accepted
//! step, and may try several trust-region steps (residual evaluations) per Jacobian.
//! The history has one entry per Jacobian evaluation, at the iterate where it is
//! taken, plus one for the final iterate when the last accepted step was not followed
//! by a Jacobian (see `adapter.rs`).
//!
//! Residuals that fail or are not finite at a trial point make a rejected step (as in
//! Ceres); the run is `Diverged` when it stops right after such a trial, or when the
//! residuals at the start or a Jacobian are not finite.
//!
//! # Rank-deficient problems (`subspace=identifiable`, the default)
//! A modular robot's 6n error parameters are not all visible from tip measurements
//! (MRR-1 from poses: rank 12 of 18). MINPACK takes the rank of J from exact zeros on
//! the diagonal of its QR factor, so the round-off there makes the Gauss–Newton step
//! huge along the invisible directions; the trust region then cuts every step, LM
//! converges only linearly, and its parameters wander along those directions. So the
//! steps are held to the directions the Jacobian can see: the crate searches z in
//! x = x₀ + B z, B = D⁻¹[v₁ … vᵣ] from the SVD of the column-scaled J(x₀)
//! ([`Decomposition::identifiable_basis`]: one QR of J, the SVD of its n×n factor),
//! and sees the Jacobian J B. This is the truncated-SVD
//! Gauss–Newton step (least scaled norm among steps of equal effect) with the subspace
//! fixed at the start. Where the crate converges, the Jacobian is analysed again: the
//! directions it sees there may differ from those at the start, in number (a start
//! where some parameter had no effect, as b₂ at b₁ = 0 in b₁(1 − e^{−b₂x})) or, far
//! from the start, in orientation. If the Gauss–Newton step over all of them predicts
//! a reduction of ½‖r‖² above `ftol`·cost and above ε·(cost at the start) — below
//! that it is round-off of a zero-residual fit — LM goes on from there in the new
//! subspace, for at most [`MAX_ROUNDS`] rounds (then `budget-exhausted`). The budget
//! (`patience`) is per round.

mod adapter;

use crate::backend::{Backend, RunContext, Solve, SolverOutcome};
use crate::error::SolverError;
use crate::evaluation::Evaluator;
use crate::identifiability::DEFAULT_RANK_TOLERANCE;
use crate::linalg::Decomposition;
use crate::options::OptionReader;
use crate::problem::{Jacobian, Matrix, ProblemError, Vector};
use crate::record::{Termination, TerminationStatus};
use adapter::{Adapter, Observed, Subspace};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, MinimizationReport, TerminationReason};

/// Options of `lm`; MINPACK's names and meanings. Made only by [`Options::read`], which
/// validates them once, or [`Options::default`]: a value of this type always meets the
/// crate's preconditions (which it `assert!`s), so [`minimize`] does not check again.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Stop when the actual and predicted relative reductions of the cost are both ≤
    /// `ftol`, or on m residuals ≤ √m·ε if that is larger ([`Options::ftol_for`]).
    ftol: f64,
    /// Stop when the trust-region radius is ≤ `xtol`·‖D·x‖ (relative change of x).
    xtol: f64,
    /// Stop when every |cos| of the angle between r and a column of J is ≤ `gtol`.
    gtol: f64,
    /// Initial trust-region radius: `stepbound`·‖D·x₀‖, or `stepbound` if that is zero.
    stepbound: f64,
    /// Budget of residual evaluations: `patience`·(n + 1).
    patience: usize,
    /// Scale the variables by the Jacobian's column norms (MINPACK `mode = 1`).
    scale_diag: bool,
    /// Which directions the steps may take.
    step_space: StepSpace,
    /// Rank tolerance of [`StepSpace::Identifiable`], relative to σ₁ of the column-scaled J.
    rank_tolerance: f64,
}

/// The directions Levenberg–Marquardt steps along.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepSpace {
    /// Only those the Jacobian can see (module doc): x = x₀ + B z. On MRR-1 from 50
    /// poses 4 iterations instead of MINPACK's 18, which drift to corrections of
    /// 0.25 m for millimetre errors. When J has full rank this is [`StepSpace::Full`].
    Identifiable,
    /// Every parameter, as MINPACK does.
    Full,
}

impl StepSpace {
    const WORDS: [&'static str; 2] = ["identifiable", "full"];
}

impl Default for Options {
    /// Tolerances 1e-14 (about 45 ε, near the crate's default 30 ε), MINPACK's
    /// `factor = 100` and patience 100, scaled variables.
    fn default() -> Self {
        Options {
            ftol: 1e-14,
            xtol: 1e-14,
            gtol: 1e-14,
            stepbound: 100.0,
            patience: 100,
            scale_diag: true,
            step_space: StepSpace::Identifiable,
            rank_tolerance: DEFAULT_RANK_TOLERANCE,
        }
    }
}

impl Options {
    /// The relative-reduction tolerance used on `residuals` residuals: max(`ftol`, √m·ε).
    /// A sum of m rounded squares carries a relative round-off of about √m·ε (the
    /// statistical estimate of recursive summation's error; Higham 2002, §4.2), so a
    /// smaller reduction cannot be told from round-off: asking for it only makes the
    /// trust region shrink step after step until `xtol` stops it (18 parameters × 30 000
    /// rows: 7 Jacobians instead of 4, each step lowering the cost by ~1e-14). Below
    /// 2 066 residuals the floor is under the default 1e-14 and changes nothing.
    pub fn ftol_for(&self, residuals: usize) -> f64 {
        self.ftol.max((residuals as f64).sqrt() * f64::EPSILON)
    }

    /// Read and validate `ftol`, `xtol`, `gtol`, `stepbound`, `patience`, `scale-diag`.
    pub fn read(reader: &mut OptionReader) -> Result<Options, SolverError> {
        let d = Options::default();
        let options = Options {
            ftol: reader.f64_in(
                "ftol",
                d.ftol,
                0.0,
                1.0,
                "stop when actual and predicted relative cost reductions are both <= ftol (at least sqrt(m) * eps on m residuals)",
            )?,
            xtol: reader.f64_in(
                "xtol",
                d.xtol,
                0.0,
                1.0,
                "stop when the trust-region radius is <= xtol * |D x|",
            )?,
            gtol: reader.f64_in(
                "gtol",
                d.gtol,
                0.0,
                1.0,
                "stop when |cos| between r and every Jacobian column is <= gtol",
            )?,
            stepbound: reader.f64_in(
                "stepbound",
                d.stepbound,
                0.0,
                1e12,
                "initial trust-region radius factor: stepbound * |D x0| (stepbound if x0 = 0); > 0",
            )?,
            patience: reader.usize_in(
                "patience",
                d.patience,
                1,
                1_000_000,
                "residual-evaluation budget: patience * (n + 1)",
            )?,
            scale_diag: reader.choice(
                "scale-diag",
                bool_word(d.scale_diag),
                &["true", "false"],
                "scale the variables by the Jacobian column norms",
            )? == 0,
            step_space: match reader.choice(
                "subspace",
                StepSpace::WORDS[d.step_space as usize],
                &StepSpace::WORDS,
                "step only along the directions the Jacobian at the start can see, or along all",
            )? {
                0 => StepSpace::Identifiable,
                _ => StepSpace::Full,
            },
            rank_tolerance: reader.f64_in(
                "rank-tolerance",
                d.rank_tolerance,
                0.0,
                1.0,
                "subspace=identifiable: singular values <= rank-tolerance * largest (column-scaled J) are invisible",
            )?,
        };
        if let Some((option, value, reason)) = options.violation() {
            return Err(reader.invalid(option, value, reason));
        }
        Ok(options)
    }

    /// The first precondition of the crate (which it `assert!`s) that these options break.
    fn violation(&self) -> Option<(&'static str, f64, &'static str)> {
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        [
            (
                "ftol",
                self.ftol,
                non_negative(self.ftol),
                "must be finite and >= 0",
            ),
            (
                "xtol",
                self.xtol,
                non_negative(self.xtol),
                "must be finite and >= 0",
            ),
            (
                "gtol",
                self.gtol,
                non_negative(self.gtol),
                "must be finite and >= 0",
            ),
            (
                "stepbound",
                self.stepbound,
                self.stepbound.is_finite() && self.stepbound > 0.0,
                "must be finite and > 0",
            ),
            ("patience", self.patience as f64, self.patience > 0, "must be > 0"),
        ]
        .into_iter()
        .find(|(_, _, ok, _)| !ok)
        .map(|(option, value, _, reason)| (option, value, reason))
    }
}

fn bool_word(value: bool) -> &'static str {
    if value {
        "true"
    } else {
        "false"
    }
}

/// Minimise ½‖r(x)‖² from `x0` with MINPACK's Levenberg–Marquardt.
///
/// Evaluates only through `evaluator` (so the counts and the history are the
/// framework's). Set-up errors (wrong start length, no parameters or residuals) are
/// `Err` (the options were validated when read); every numerical outcome is
/// a termination status, with x the crate's last accepted iterate.
pub fn minimize<P: Jacobian>(
    evaluator: &Evaluator<P>,
    x0: &Vector,
    options: &Options,
) -> Result<SolverOutcome, SolverError> {
    let setup = |reason: String| SolverError::Setup {
        solver: Lm::NAME.into(),
        reason,
    };
    let n = evaluator.num_params();
    if x0.len() != n {
        return Err(setup(format!(
            "start point has {} entries, the problem has {n} parameters",
            x0.len()
        )));
    }
    if n == 0 {
        return Err(setup("the problem has no free parameters".into()));
    }
    if evaluator.num_residuals() == 0 {
        return Err(setup("the problem has no residuals".into()));
    }
    let ftol = options.ftol_for(evaluator.num_residuals());
    let solver = LevenbergMarquardt::new()
        .with_ftol(ftol)
        .with_xtol(options.xtol)
        .with_gtol(options.gtol)
        .with_stepbound(options.stepbound)
        .with_patience(options.patience)
        .with_scale_diag(options.scale_diag);
    let mut x = x0.clone();
    let mut observed = Observed::default();
    let mut notes = Vec::new();
    let analyse = |jacobian| Analysis::of(jacobian, options.rank_tolerance);
    // The analysis the next round starts from (StepSpace::Identifiable only).
    let mut analysis =
        (options.step_space == StepSpace::Identifiable).then(|| analyse(evaluator.jacobian(x0)));
    let mut rounds = 0;
    // A further reduction still predicted when the rounds ran out.
    let mut unfinished = None;
    let (report, crate_params) = loop {
        rounds += 1;
        let (subspace, start_jacobian) = match analysis.take() {
            None => (None, None),
            Some(Analysis {
                jacobian,
                decomposition,
            }) => {
                let basis = decomposition.as_ref().map(Decomposition::identifiable_basis);
                let rank = basis.as_ref().map_or(n, |b| b.ncols());
                if rounds == 1 && rank > 0 && rank < n {
                    notes.push(format!(
                        "steps held to the {rank} of {n} directions the Jacobian at the start can see \
                         (rank-tolerance {:e}); the {} it cannot see stay as at the start",
                        options.rank_tolerance,
                        n - rank
                    ));
                }
                let subspace = basis
                    .filter(|b| b.ncols() > 0 && b.ncols() < n)
                    .map(|basis| Subspace {
                        origin: x.clone(),
                        basis,
                    });
                (subspace, Some(jacobian))
            }
        };
        let in_subspace = subspace.is_some();
        let adapter = Adapter::new(evaluator, &x, subspace, start_jacobian, observed);
        let (adapter, report) = solver.minimize(adapter);
        x = adapter.x().clone();
        let crate_params = adapter.params().len();
        observed = adapter.into_observed();
        let converged = matches!(
            report.termination,
            TerminationReason::Converged { .. } | TerminationReason::Orthogonal
        );
        if !(in_subspace && converged) {
            break (report, crate_params);
        }
        // Converged in the subspace: the directions the Jacobian sees here may have
        // turned away from those at the round's start. Once more if a Gauss–Newton
        // step over all of them predicts a reduction worth a round.
        let recorded_here = observed.recorded_at.as_ref() == Some(&x);
        let (jacobian, residual) = match (
            observed.jacobian_at_record.take(),
            observed.residual_at_record.take(),
        ) {
            (Some(j), Some(r)) if recorded_here => (Ok(j), Ok(r)),
            _ => (evaluator.jacobian(&x), evaluator.residuals(&x)),
        };
        let here = analyse(jacobian);
        let predicted = match (&here.decomposition, &residual) {
            (Some(d), Ok(r)) => 0.5 * d.visible_components(r).norm_squared(),
            _ => 0.0,
        };
        let cost = report.objective_function;
        let start_cost = observed.start_cost.unwrap_or(cost);
        if !(predicted > ftol * cost && predicted > f64::EPSILON * start_cost) {
            break (report, crate_params);
        }
        if rounds == MAX_ROUNDS {
            unfinished = Some(predicted);
            break (report, crate_params);
        }
        notes.push(format!(
            "at iteration {} (cost {cost:e}) a Gauss-Newton step over the {} directions the Jacobian \
             sees there predicted a further reduction of {predicted:e}: continued along them",
            observed.jacobians,
            here.decomposition.as_ref().map_or(n, Decomposition::rank)
        ));
        analysis = Some(here);
    };
    if report.objective_function.is_finite() && observed.recorded_at.as_ref() != Some(&x) {
        evaluator.record_cost(observed.jacobians, report.objective_function, &[]);
    }
    let mut termination = termination(
        &report,
        &observed,
        options,
        evaluator.num_residuals(),
        crate_params,
    );
    if let Some(predicted) = unfinished {
        termination = Termination::new(
            TerminationStatus::BudgetExhausted,
            format!(
                "{MAX_ROUNDS} rounds of subspace steps, and a Gauss-Newton step over all the visible \
                 directions still predicts a reduction of {predicted:e} ({})",
                termination.message
            ),
        );
    }
    let mut outcome = SolverOutcome::new(x, termination, observed.jacobians);
    outcome.notes = notes;
    if let Some(first) = &observed.first_bad_residual {
        outcome.notes.push(format!(
            "{} residual evaluation(s) failed or were not finite and were rejected as steps (first {first})",
            observed.bad_residuals
        ));
    }
    Ok(outcome)
}

/// Most rounds of subspace steps in one run (each starts where the last converged,
/// in the directions the Jacobian sees there).
pub const MAX_ROUNDS: usize = 10;

/// A Jacobian evaluation and, if it gave a finite J, its [`Decomposition`]: the
/// basis of the directions J sees, and the reduction of ½‖r‖² that the Gauss–Newton
/// step over all of them predicts, ½‖Uᵣᵀ Qᵀ r‖²
/// ([`Decomposition::visible_components`]).
struct Analysis {
    jacobian: Result<Matrix, ProblemError>,
    decomposition: Option<Decomposition>,
}

impl Analysis {
    fn of(jacobian: Result<Matrix, ProblemError>, rank_tolerance: f64) -> Self {
        let decomposition = jacobian
            .as_ref()
            .ok()
            .and_then(|j| Decomposition::of(j, rank_tolerance));
        Analysis {
            jacobian,
            decomposition,
        }
    }
}

/// Our status and message for the crate's termination reason.
fn termination(
    report: &MinimizationReport<f64>,
    observed: &Observed,
    options: &Options,
    residuals: usize,
    n: usize,
) -> Termination {
    let ftol_used = options.ftol_for(residuals);
    use TerminationStatus::*;
    let mapped = match &report.termination {
        TerminationReason::ResidualsZero => Termination::new(Converged, "residuals are zero"),
        TerminationReason::Orthogonal => Termination::new(
            Converged,
            format!(
                "gtol reached: |cos| between r and every Jacobian column <= {:e}",
                options.gtol
            ),
        ),
        TerminationReason::Converged { ftol, xtol } => {
            let mut reached = Vec::new();
            if *ftol {
                let bound = if ftol_used > options.ftol {
                    format!(
                        "{ftol_used:.2e} (the round-off floor sqrt(m) * eps on {residuals} residuals, \
                         above ftol = {:e})",
                        options.ftol
                    )
                } else {
                    format!("{:e}", options.ftol)
                };
                reached.push(format!(
                    "ftol reached: actual and predicted relative cost reductions <= {bound}"
                ));
            }
            if *xtol {
                reached.push(format!(
                    "xtol reached: trust-region radius <= {:e} * |D x|",
                    options.xtol
                ));
            }
            Termination::new(Converged, reached.join("; "))
        }
        TerminationReason::NoImprovementPossible(test) => Termination::new(
            Stalled,
            format!(
                "no further improvement possible: the {test} test holds at machine precision \
                 ({:e}) but not at the requested {test}; raise {test}",
                f64::EPSILON
            ),
        ),
        TerminationReason::LostPatience => Termination::new(
            BudgetExhausted,
            format!(
                "{} residual evaluations reached the budget patience * (n + 1) = {} * {}",
                report.number_of_evaluations,
                options.patience,
                n + 1
            ),
        ),
        TerminationReason::Numerical(what) => {
            Termination::new(Diverged, format!("non-finite value in the {what}"))
        }
        TerminationReason::User(what) => observed
            .jacobian_failure
            .clone()
            .unwrap_or_else(|| Termination::new(NumericalError, format!("the problem returned no {what}"))),
        other @ (TerminationReason::NoParameters
        | TerminationReason::NoResiduals
        | TerminationReason::WrongDimensions(_)) => Termination::new(
            NumericalError,
            format!("levenberg-marquardt refused the problem: {other:?}"),
        ),
    };
    if observed.last_finite || matches!(mapped.status, Diverged | NumericalError) {
        return mapped;
    }
    Termination::new(
        Diverged,
        format!(
            "the residuals at the last trial point were not finite; stopped at the last finite \
             iterate ({})",
            mapped.message
        ),
    )
}

/// Back end `lm`.
pub struct Lm;

impl Backend for Lm {
    const NAME: &'static str = "lm";
    const SUMMARY: &'static str =
        "Levenberg-Marquardt (MINPACK lmder port); iterations = Jacobian evaluations";
    type Options = Options;

    fn read_options(reader: &mut OptionReader) -> Result<Options, SolverError> {
        Options::read(reader)
    }
}

impl<P: Jacobian> Solve<P> for Lm {
    fn solve(context: &RunContext<P>, options: &Options) -> Result<SolverOutcome, SolverError> {
        minimize(&context.evaluator, &context.x0, options)
    }
}
