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
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Evaluation counters, shared by every [`Evaluator`] of one run (a back end may
/// evaluate restricted sub-problems, e.g. the GA's Monte Carlo loop 3).
#[derive(Debug, Default)]
pub struct Counters {
    residual: AtomicUsize,
    jacobian: AtomicUsize,
}

impl Counters {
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
        self.counters.residual.fetch_add(1, Ordering::Relaxed);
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
        self.counters.jacobian.fetch_add(1, Ordering::Relaxed);
        self.problem.jacobian(x)
    }
}

impl<P: Merit> Evaluator<'_, P> {
    /// The problem's merit function, counted as one residual evaluation.
    pub fn merit(&self, x: &Vector) -> Result<f64, ProblemError> {
        self.counters.residual.fetch_add(1, Ordering::Relaxed);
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
        self.counters.residual.fetch_add(1, Ordering::Relaxed);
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
