//! Back end `nelder-mead`: argmin's Nelder–Mead simplex search (Nelder & Mead 1965,
//! "A simplex method for function minimization") on a scalar objective, a
//! direct-search method for the nonlinear formulation (Lin 2008, §1, Eq. 1.7): either
//! the framework's ½‖r‖² or the problem's own merit, the thesis's fitness (Eq. 5.3–5.4).
//!
//! The start simplex is x₀ and x₀ + `initial-step`·eᵢ for every axis i, an absolute
//! step: the calibration errors Δg are of order 1e-3 (m, rad) and start at zero, so
//! the default 0.002 spans them. Iterations are argmin's; the history has one entry
//! per iteration at the best vertex (see `argmin_observer.rs`). argmin stops on the spread of
//! the vertex values, so a simplex straddling a minimiser with equal values at its
//! vertices (possible in one dimension) stops early.
//!
//! A failed or non-finite objective value is given to argmin as +∞ (an infeasible
//! point the simplex moves away from; argmin would otherwise panic on an error at
//! its start simplex); the run is `Diverged` when no vertex has a finite value.

use crate::argmin_observer::{Cost, Tracker};
use crate::backend::{Backend, RunContext, Solve, SolverOutcome};
use crate::error::SolverError;
use crate::evaluation::{CostKind, Evaluator, Objective};
use crate::options::OptionReader;
use crate::problem::{Merit, Residuals, Vector};
use crate::record::{Termination, TerminationStatus};
use argmin::core::observers::ObserverMode;
use argmin::core::{Executor, TerminationReason};
use argmin::solver::neldermead::NelderMead as ArgminNelderMead;

/// Options of `nelder-mead`.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// What the back end minimises (`cost`: `sum-of-squares` or `fitness`); used by
    /// [`NelderMead`] to build the objective, not by [`minimize`].
    pub cost: CostKind,
    /// Iteration budget.
    pub max_iterations: usize,
    /// Stop when the sample standard deviation of the objective over the simplex's
    /// vertices is below this (argmin's `sd_tolerance`; absolute, in objective units).
    pub sd_tolerance: f64,
    /// Absolute step along each axis from x₀ to the other start vertices.
    pub initial_step: f64,
}

impl Default for Options {
    /// Sum of squares, 5000 iterations, sd-tolerance 1e-15, step 0.002.
    fn default() -> Self {
        Options {
            cost: CostKind::SumOfSquares,
            max_iterations: 5000,
            sd_tolerance: 1e-15,
            initial_step: 0.002,
        }
    }
}

impl Options {
    /// Read and validate `cost`, `max-iterations`, `sd-tolerance`, `initial-step`.
    pub fn read(reader: &mut OptionReader) -> Result<Options, SolverError> {
        let d = Options::default();
        let kinds = [CostKind::SumOfSquares, CostKind::Merit];
        let cost = kinds[reader.choice(
            "cost",
            d.cost.as_str(),
            &kinds.map(CostKind::as_str),
            "objective: 1/2 |r|^2 or the problem's fitness (thesis Eq. 5.3-5.4)",
        )?];
        let max_iterations = reader.usize_in(
            "max-iterations",
            d.max_iterations,
            1,
            1_000_000_000,
            "iteration budget",
        )?;
        let sd_tolerance = reader.f64_in(
            "sd-tolerance",
            d.sd_tolerance,
            0.0,
            f64::MAX,
            "stop when the standard deviation of the objective over the simplex is below this",
        )?;
        let initial_step = reader.f64_in(
            "initial-step",
            d.initial_step,
            0.0,
            f64::MAX,
            "absolute step from x0 along each axis to the other start vertices; > 0",
        )?;
        if initial_step <= 0.0 {
            return Err(reader.invalid("initial-step", initial_step, "must be > 0"));
        }
        Ok(Options {
            cost,
            max_iterations,
            sd_tolerance,
            initial_step,
        })
    }
}

/// Minimise `objective` from `x0` with argmin's Nelder–Mead.
///
/// `objective` must evaluate through `evaluator` (e.g. `|x| evaluator.scalar(kind, x)`),
/// which also records the history (framework cost ½‖r‖² at the best vertex).
/// `options.cost` is not used here: the objective is given.
pub fn minimize<P: Residuals>(
    evaluator: &Evaluator<P>,
    objective: &Objective,
    x0: &Vector,
    options: &Options,
) -> Result<SolverOutcome, SolverError> {
    let n = evaluator.num_params();
    if x0.len() != n || n == 0 {
        return Err(SolverError::Setup {
            solver: NelderMead::NAME.into(),
            reason: format!(
                "start point has {} entries, the problem has {n} parameters (at least one needed)",
                x0.len()
            ),
        });
    }
    let simplex: Vec<Vector> = std::iter::once(x0.clone())
        .chain((0..n).map(|i| {
            let mut vertex = x0.clone();
            vertex[i] += options.initial_step;
            vertex
        }))
        .collect();
    let solver = ArgminNelderMead::new(simplex)
        .with_sd_tolerance(options.sd_tolerance)
        .map_err(|error| SolverError::InvalidOption {
            solver: NelderMead::NAME.into(),
            option: "sd-tolerance".into(),
            value: options.sd_tolerance.to_string(),
            reason: error.to_string(),
        })?;
    let tracker = Tracker::new(evaluator, objective);
    let max_iterations = options.max_iterations as u64;
    let mut executor = Executor::new(Cost(&tracker), solver)
        .configure(|state| state.max_iters(max_iterations))
        .add_observer(tracker.observer(), ObserverMode::Always);
    // The run's time budget (max-seconds), as argmin's timeout.
    if let Some(remaining) = evaluator.counters().remaining() {
        executor = executor.timeout(remaining);
    }
    let outcome = tracker.outcome(
        executor.run(),
        x0,
        "no vertex of the simplex has a finite objective value",
        |reason, iterations| termination(reason, options, iterations),
    );
    Ok(outcome)
}

/// Our status and message for argmin's termination reason, if it is one this back end stops on.
fn termination(reason: &TerminationReason, options: &Options, iterations: usize) -> Option<Termination> {
    Some(match reason {
        TerminationReason::SolverConverged => Termination::new(
            TerminationStatus::Converged,
            format!(
                "standard deviation of the objective over the simplex < sd-tolerance = {:e} \
                 after {iterations} iterations",
                options.sd_tolerance
            ),
        ),
        TerminationReason::MaxItersReached => Termination::new(
            TerminationStatus::BudgetExhausted,
            format!("max-iterations = {} reached", options.max_iterations),
        ),
        TerminationReason::Timeout => Termination::new(
            TerminationStatus::BudgetExhausted,
            format!("time limit reached after {iterations} iterations"),
        ),
        _ => return None,
    })
}

/// Back end `nelder-mead`.
pub struct NelderMead;

impl Backend for NelderMead {
    const NAME: &'static str = "nelder-mead";
    const SUMMARY: &'static str =
        "Nelder-Mead simplex (argmin) on 1/2 |r|^2 or the problem's fitness; no derivatives";
    type Options = Options;

    fn read_options(reader: &mut OptionReader) -> Result<Options, SolverError> {
        Options::read(reader)
    }
}

impl<P: Merit> Solve<P> for NelderMead {
    fn solve(context: &RunContext<P>, options: &Options) -> Result<SolverOutcome, SolverError> {
        let kind = options.cost;
        let objective = |x: &Vector| context.evaluator.scalar(kind, x);
        minimize(&context.evaluator, &objective, &context.x0, options)
    }
}
