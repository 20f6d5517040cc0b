//! A scalar objective as argmin's [`CostFunction`], and the per-iteration history, for
//! the back ends built on argmin's solvers (`nelder-mead`, `pso`).
//!
//! argmin's observers must be `'static`, so one cannot hold the [`Evaluator`]. The
//! observer therefore only leaves the iteration number and best point in a shared
//! slot; the [`Tracker`] writes it to the history just before the next evaluation
//! (and once after the run). No evaluation happens in between, so the entry carries
//! exactly the evaluation counts at the end of its iteration.
//!
//! A failed or non-finite objective value is handed to argmin as +∞ (a point to move
//! away from) and counted for a note.

use crate::evaluation::{Evaluator, Objective};
use crate::problem::{Residuals, Vector};
use crate::record::{SolverOutcome, Termination, TerminationStatus};
use argmin::core::observers::Observe;
use argmin::core::{
    CostFunction, Error, IterState, OptimizationResult, PopulationState, State, TerminationReason, KV,
};
use argmin::solver::particleswarm::Particle;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

/// Iteration number and best point waiting to be recorded.
type Slot = Arc<Mutex<Option<(usize, Vector)>>>;

fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Objective values that failed or were not finite.
#[derive(Default)]
struct BadValues {
    count: usize,
    first: Option<String>,
}

/// Evaluates the objective for argmin and keeps the history.
pub(crate) struct Tracker<'t, P> {
    evaluator: &'t Evaluator<'t, P>,
    objective: &'t Objective<'t>,
    pending: Slot,
    bad: Mutex<BadValues>,
}

impl<'t, P: Residuals> Tracker<'t, P> {
    /// A tracker minimising `objective`, recording into `evaluator`'s history.
    pub fn new(evaluator: &'t Evaluator<'t, P>, objective: &'t Objective<'t>) -> Self {
        Tracker {
            evaluator,
            objective,
            pending: Slot::default(),
            bad: Mutex::default(),
        }
    }

    /// The observer feeding this tracker's history.
    pub fn observer(&self) -> BestPointObserver {
        BestPointObserver {
            pending: Arc::clone(&self.pending),
        }
    }

    /// Record the iteration the observer left, if any.
    pub fn flush(&self) {
        if let Some((iteration, x)) = lock(&self.pending).take() {
            self.evaluator.record_iteration(iteration, &x, &[]);
        }
    }

    /// The outcome of the argmin run that used this tracker: the best point (`start`
    /// if argmin failed before it had one) with the status `termination` gives for
    /// argmin's reason and the iteration count (a reason it does not map is a
    /// numerical error), `Diverged` with `none_finite` when the best objective value
    /// is not finite, a numerical error when argmin failed; and the note on bad
    /// objective values.
    pub fn outcome<O, A, S: BestPoint>(
        &self,
        result: Result<OptimizationResult<O, A, S>, Error>,
        start: &Vector,
        none_finite: &str,
        termination: impl FnOnce(&TerminationReason, usize) -> Option<Termination>,
    ) -> SolverOutcome {
        self.flush();
        let mut outcome = match result {
            Ok(result) => {
                let state = result.state();
                let x = state.best_point().cloned().unwrap_or_else(|| start.clone());
                let iterations = state.get_iter() as usize;
                let reason = state.get_termination_reason();
                let termination = if state.best_value().is_finite() {
                    reason
                        .and_then(|reason| termination(reason, iterations))
                        .unwrap_or_else(|| {
                            Termination::new(
                                TerminationStatus::NumericalError,
                                format!("argmin stopped unexpectedly: {reason:?}"),
                            )
                        })
                } else {
                    Termination::new(TerminationStatus::Diverged, none_finite)
                };
                SolverOutcome::new(x, termination, iterations)
            }
            Err(error) => SolverOutcome::new(
                start.clone(),
                Termination::new(
                    TerminationStatus::NumericalError,
                    format!("argmin failed: {error}"),
                ),
                0,
            ),
        };
        outcome.notes.extend(self.bad_values_note());
        outcome
    }

    /// A note for the run record if some objective values were bad.
    fn bad_values_note(&self) -> Option<String> {
        let bad = lock(&self.bad);
        bad.first.as_ref().map(|first| {
            format!(
                "{} objective evaluation(s) failed or were not finite, taken as +inf (first: {first})",
                bad.count
            )
        })
    }
}

/// argmin's view of a [`Tracker`].
pub(crate) struct Cost<'t, P>(pub &'t Tracker<'t, P>);

impl<P: Residuals> CostFunction for Cost<'_, P> {
    type Param = Vector;
    type Output = f64;

    fn cost(&self, x: &Vector) -> Result<f64, Error> {
        let tracker = self.0;
        tracker.flush();
        let why = match (tracker.objective)(x) {
            Ok(value) if value.is_finite() => return Ok(value),
            Ok(value) => format!("value {value}"),
            Err(error) => error.to_string(),
        };
        let mut bad = lock(&tracker.bad);
        bad.count += 1;
        bad.first.get_or_insert(why);
        Ok(f64::INFINITY)
    }
}

/// The best point of an argmin state: the best vertex of a simplex, the position of
/// a swarm's best particle.
pub(crate) trait BestPoint: State {
    /// The best point so far, if any.
    fn best_point(&self) -> Option<&Vector>;
    /// The objective there (∞ if there is none).
    fn best_value(&self) -> f64;
}

impl BestPoint for IterState<Vector, (), (), (), (), f64> {
    fn best_point(&self) -> Option<&Vector> {
        self.get_best_param()
    }
    fn best_value(&self) -> f64 {
        self.get_best_cost()
    }
}

impl BestPoint for PopulationState<Particle<Vector, f64>, f64> {
    fn best_point(&self) -> Option<&Vector> {
        self.get_best_param().map(|particle| &particle.position)
    }
    fn best_value(&self) -> f64 {
        self.get_best_param()
            .map_or(f64::INFINITY, |particle| particle.cost)
    }
}

/// Leaves (iteration, best point) for the [`Tracker`]: iteration 0 is the start
/// (simplex, swarm).
pub(crate) struct BestPointObserver {
    pending: Slot,
}

impl BestPointObserver {
    fn leave<S: BestPoint>(&self, iteration: usize, state: &S) {
        if let Some(best) = state.best_point() {
            *lock(&self.pending) = Some((iteration, best.clone()));
        }
    }
}

impl<S: BestPoint> Observe<S> for BestPointObserver {
    fn observe_init(&mut self, _name: &str, state: &S, _kv: &KV) -> Result<(), Error> {
        self.leave(0, state);
        Ok(())
    }

    /// Called before argmin increments its counter: `get_iter()` iterations were done before this one.
    fn observe_iter(&mut self, state: &S, _kv: &KV) -> Result<(), Error> {
        self.leave(state.get_iter() as usize + 1, state);
        Ok(())
    }
}
