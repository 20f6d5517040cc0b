//! The objective as argmin's [`CostFunction`], and the per-iteration history.
//!
//! argmin's observers must be `'static`, so one cannot hold the [`Evaluator`]. The
//! observer therefore only leaves the iteration number and best vertex in a shared
//! slot; the [`Tracker`] writes it to the history just before the next evaluation
//! (and once after the run). No evaluation happens in between, so the entry carries
//! exactly the evaluation counts at the end of its iteration.

use crate::evaluation::{Evaluator, Objective};
use crate::problem::{Residuals, Vector};
use argmin::core::observers::Observe;
use argmin::core::{CostFunction, Error, IterState, State, KV};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

/// Iteration number and best vertex waiting to be recorded.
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
pub(super) struct Tracker<'t, P> {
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
    pub fn observer(&self) -> BestVertexObserver {
        BestVertexObserver {
            pending: Arc::clone(&self.pending),
        }
    }

    /// Record the iteration the observer left, if any.
    pub fn flush(&self) {
        if let Some((iteration, x)) = lock(&self.pending).take() {
            self.evaluator.record_iteration(iteration, &x, &[]);
        }
    }

    /// A note for the run record if some objective values were bad.
    pub fn bad_values_note(&self) -> Option<String> {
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
pub(super) struct Cost<'t, P>(pub &'t Tracker<'t, P>);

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

/// Leaves (iteration, best vertex) for the [`Tracker`]: iteration 0 is the start simplex.
pub(super) struct BestVertexObserver {
    pending: Slot,
}

impl BestVertexObserver {
    fn leave(&self, iteration: usize, state: &IterState<Vector, (), (), (), (), f64>) {
        if let Some(best) = state.get_best_param() {
            *lock(&self.pending) = Some((iteration, best.clone()));
        }
    }
}

impl Observe<IterState<Vector, (), (), (), (), f64>> for BestVertexObserver {
    fn observe_init(
        &mut self,
        _name: &str,
        state: &IterState<Vector, (), (), (), (), f64>,
        _kv: &KV,
    ) -> Result<(), Error> {
        self.leave(0, state);
        Ok(())
    }

    /// Called before argmin increments its counter: `get_iter()` iterations were done before this one.
    fn observe_iter(
        &mut self,
        state: &IterState<Vector, (), (), (), (), f64>,
        _kv: &KV,
    ) -> Result<(), Error> {
        self.leave(state.get_iter() as usize + 1, state);
        Ok(())
    }
}
