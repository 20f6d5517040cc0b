//! The one wrapper through which every back end evaluates the problem.
//!
//! It counts residual and Jacobian evaluations (argmin's `Problem<O>` counting), so
//! that the counts are fair across back ends: no back end counts for itself. A
//! scalar-cost or merit evaluation evaluates the whole model on all data and counts
//! as one residual evaluation. It also keeps the per-iteration history, with the cost
//! computed by the framework (½‖r‖²) whatever the back end minimises.

use crate::problem::linear_model::{LinearModel, Linearization};
use crate::problem::{half_squared_norm, Jacobian, Matrix, Merit, ProblemError, Residuals, Vector};
use crate::record::IterationRecord;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Evaluation counters, shared by every [`Evaluator`] of one run (a back end may
/// evaluate restricted sub-problems, e.g. the GA's Monte Carlo loop 3).
///
/// They also hold the run's time budget (`max-seconds`): once it is spent, every
/// counted evaluation is refused with a [`ProblemError`] (a back end treats it as a
/// failed evaluation and stops soon), and the framework reports the run as
/// `budget-exhausted`. Back ends with their own loop also stop at the next iteration
/// ([`Evaluator::out_of_time`]).
#[derive(Debug, Default)]
pub struct Counters {
    residual: AtomicUsize,
    jacobian: AtomicUsize,
    deadline: Option<(Instant, f64)>,
    timed_out: AtomicBool,
}

impl Counters {
    /// Counters of a run with a wall-time budget of `seconds` from now (0: none).
    pub fn with_time_limit(seconds: f64) -> Self {
        let deadline = Duration::try_from_secs_f64(seconds)
            .ok()
            .filter(|limit| !limit.is_zero())
            .and_then(|limit| Instant::now().checked_add(limit))
            .map(|at| (at, seconds));
        Counters {
            deadline,
            ..Counters::default()
        }
    }

    /// Whether the time budget is spent (remembered once seen).
    pub fn out_of_time(&self) -> bool {
        if self.timed_out.load(Ordering::Relaxed) {
            return true;
        }
        let spent = self.deadline.is_some_and(|(at, _)| Instant::now() >= at);
        if spent {
            self.timed_out.store(true, Ordering::Relaxed);
        }
        spent
    }

    /// Time left of the budget (`None`: no budget).
    pub fn remaining(&self) -> Option<Duration> {
        self.deadline
            .map(|(at, _)| at.saturating_duration_since(Instant::now()))
    }

    /// Whether the time budget was found spent during the run.
    pub fn timed_out(&self) -> bool {
        self.timed_out.load(Ordering::Relaxed)
    }

    /// Count one evaluation in `counter`, or refuse it when the time budget is spent.
    fn count(&self, counter: &AtomicUsize) -> Result<(), ProblemError> {
        if self.out_of_time() {
            let seconds = self.deadline.map_or(0.0, |(_, s)| s);
            return Err(ProblemError::Evaluation(format!(
                "time limit {seconds} s reached: evaluation refused"
            )));
        }
        counter.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    /// Residual (and cost, and merit) evaluations so far.
    pub fn residual_evaluations(&self) -> usize {
        self.residual.load(Ordering::Relaxed)
    }
    /// Jacobian evaluations so far.
    pub fn jacobian_evaluations(&self) -> usize {
        self.jacobian.load(Ordering::Relaxed)
    }
}

/// Which scalar function a scalar back end (Nelder–Mead, GA) minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CostKind {
    /// ½‖r(x)‖², the framework's cost.
    SumOfSquares,
    /// The problem's own [`Merit`] function (the thesis's fitness, Eq. 5.3–5.4).
    Merit,
}

impl CostKind {
    /// The option value naming this kind.
    pub fn as_str(self) -> &'static str {
        match self {
            CostKind::SumOfSquares => "sum-of-squares",
            CostKind::Merit => "fitness",
        }
    }
}

/// Counting, history-keeping access to a problem.
pub struct Evaluator<'a, P> {
    problem: &'a P,
    counters: &'a Counters,
    history: Mutex<Vec<IterationRecord>>,
}

impl<'a, P: Residuals> Evaluator<'a, P> {
    /// Wrap `problem`, counting into `counters`.
    pub fn new(problem: &'a P, counters: &'a Counters) -> Self {
        Evaluator {
            problem,
            counters,
            history: Mutex::new(Vec::new()),
        }
    }

    /// The wrapped problem, for uncounted bookkeeping by the framework only.
    pub fn problem(&self) -> &'a P {
        self.problem
    }

    /// The shared counters.
    pub fn counters(&self) -> &'a Counters {
        self.counters
    }

    /// Whether the run's time budget is spent: a back end's loop stops when it is.
    pub fn out_of_time(&self) -> bool {
        self.counters.out_of_time()
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.problem.num_params()
    }

    /// Number of residuals.
    pub fn num_residuals(&self) -> usize {
        self.problem.num_residuals()
    }

    /// r(x), counted.
    pub fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError> {
        self.counters.count(&self.counters.residual)?;
        self.problem.residuals(x)
    }

    /// ½‖r(x)‖², counted as one residual evaluation.
    pub fn cost(&self, x: &Vector) -> Result<f64, ProblemError> {
        self.residuals(x).map(|r| half_squared_norm(&r))
    }

    /// ½‖r(x)‖², not counted: for the framework's own reporting.
    pub fn uncounted_cost(&self, x: &Vector) -> Result<f64, ProblemError> {
        self.problem.residuals(x).map(|r| half_squared_norm(&r))
    }

    /// Record iteration `iteration` at iterate `x`; the cost is computed here,
    /// uncounted, so that every back end's history is on the same convention.
    pub fn record_iteration(&self, iteration: usize, x: &Vector, extra: &[(&str, f64)]) {
        let cost = self.uncounted_cost(x).unwrap_or(f64::NAN);
        self.record_cost(iteration, cost, extra);
    }

    /// Record iteration `iteration` whose framework cost the caller already has
    /// from a counted residual evaluation (½‖r‖² of that evaluation).
    pub fn record_cost(&self, iteration: usize, cost: f64, extra: &[(&str, f64)]) {
        let record = IterationRecord {
            iteration,
            residual_evaluations: self.counters.residual_evaluations(),
            jacobian_evaluations: self.counters.jacobian_evaluations(),
            cost,
            extra: extra.iter().map(|(k, v)| ((*k).to_string(), *v)).collect(),
        };
        self.history
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .push(record);
    }

    /// The history recorded so far, emptied from the evaluator.
    pub fn take_history(&self) -> Vec<IterationRecord> {
        std::mem::take(
            &mut *self
                .history
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner()),
        )
    }
}

impl<P: Jacobian> Evaluator<'_, P> {
    /// J(x), counted.
    pub fn jacobian(&self, x: &Vector) -> Result<Matrix, ProblemError> {
        self.counters.count(&self.counters.jacobian)?;
        self.problem.jacobian(x)
    }
}

impl<P: Merit> Evaluator<'_, P> {
    /// The problem's merit function, counted as one residual evaluation.
    pub fn merit(&self, x: &Vector) -> Result<f64, ProblemError> {
        self.counters.count(&self.counters.residual)?;
        self.problem.merit(x)
    }

    /// The scalar function of the given kind, counted.
    pub fn scalar(&self, kind: CostKind, x: &Vector) -> Result<f64, ProblemError> {
        match kind {
            CostKind::SumOfSquares => self.cost(x),
            CostKind::Merit => self.merit(x),
        }
    }
}

/// Counting access to a [`LinearModel`]: one linearisation is one residual and one
/// Jacobian evaluation.
pub struct CountedLinearModel<'a, M> {
    model: M,
    counters: &'a Counters,
}

impl<'a, M: LinearModel> CountedLinearModel<'a, M> {
    /// Wrap `model`, counting into `counters`.
    pub fn new(model: M, counters: &'a Counters) -> Self {
        CountedLinearModel { model, counters }
    }

    /// ΔX and J, counted.
    pub fn linearize(&mut self) -> Result<Linearization, ProblemError> {
        self.counters.count(&self.counters.residual)?;
        self.counters.jacobian.fetch_add(1, Ordering::Relaxed);
        self.model.linearize()
    }

    /// The wrapped model (compensation, parameters and diagnostics are not evaluations).
    pub fn model_mut(&mut self) -> &mut M {
        &mut self.model
    }

    /// The wrapped model.
    pub fn model(&self) -> &M {
        &self.model
    }
}

/// A counted scalar function of the parameters: what Nelder–Mead and the GA
/// minimise (built from an [`Evaluator`] and a [`CostKind`]).
pub type Objective<'a> = dyn Fn(&Vector) -> Result<f64, ProblemError> + Sync + 'a;
