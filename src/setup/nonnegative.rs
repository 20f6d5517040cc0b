//! The fit of a calibration problem with every joint compliance c ≥ 0 (docs/model.md,
//! "c ≥ 0"): Lawson & Hanson's active-set method for non-negative least squares
//! (*Solving Least Squares Problems*, 1974, ch. 23, algorithm NNLS), with each of its
//! linear least-squares solves replaced by a fit of the non-linear problem.
//!
//! When the fit with every compliance free ends with none below 0, that is the answer
//! (it satisfies the constraints, so it is the constrained optimum too). Otherwise the
//! method starts from the feasible rigid fit (every compliance held at 0) and
//! repeats, in the book's steps:
//!
//! - (2–5) among the held compliances, free the one along which the cost falls
//!   fastest, `w_k = −J_kᵀr / (‖J_k‖‖r‖)` (the gradient of ½‖r‖², scaled so that
//!   compliances of different loads compare); stop when no `w_k` is positive (the
//!   Kuhn–Tucker conditions: no held compliance can lower the cost by growing);
//! - (6–11) fit with the free set; when a free compliance ends below 0, step from the
//!   last feasible point x toward the fit z only as far as the first compliance
//!   reaches 0, `α = min x_j / (x_j − z_j)`, hold it at 0, and fit again.
//!
//! Unlike holding every negative compliance at once, this keeps the compliances the
//! data support when a few others go negative (on a 13-posture TIAGo session the
//! all-at-once rule held all six, and the fit was the rigid one).

use super::unseen;
use mrrcal_problems::calibration::CalibrationProblem;
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::robust::Robust;
use mrrcal_solvers::problem::{half_squared_norm, Jacobian, ProblemError, Residuals, ScaledLoss, Vector};
use mrrcal_solvers::record::RunRecord;
use mrrcal_solvers::registry;

/// A held compliance is freed only when its scaled descent rate `w_k` exceeds this:
/// below it the gradient is round-off of a stationary point.
const DESCENT_TOLERANCE: f64 = 1e-8;

/// Fit `problem` with back end `solver` under the set-up's robust `loss` (one block per
/// measurement), or plain least squares when `None`, with every joint compliance ≥ 0
/// (the module documentation). The record counts the work of every fit and names the
/// compliances held at 0.
pub fn solve(
    problem: &CalibrationProblem,
    loss: Option<ScaledLoss>,
    solver: &str,
    options: &OptionMap,
    x0: &Vector,
    seed: u64,
) -> Result<RunRecord, SolverError> {
    let backend = Backend {
        loss,
        solver,
        options,
        seed,
    };
    let first = backend.fit(problem, x0)?;
    let layout = problem.layout();
    let compliances: Vec<usize> = (0..layout.len())
        .filter(|&k| layout.compliance_of(k).is_some())
        .collect();
    if !first.is_usable() || compliances.iter().all(|&k| first.parameters[k] >= 0.0) {
        return Ok(first);
    }
    let mut fits = Fits {
        problem,
        backend,
        work: first,
    };
    // Step 1: every compliance held at 0, from the start with its compliances at 0.
    let mut held = compliances.clone();
    let mut start = x0.clone();
    for &k in &compliances {
        start[k] = 0.0;
    }
    let mut feasible = fits.fit_holding(&held, &start)?;
    if !feasible.is_usable() {
        return Ok(fits.finish(feasible, &held));
    }
    // `held`: the compliances at 0 in `feasible`. Each round frees one compliance; its
    // inner loop holds at least one more per fit that ends below 0, so it ends. A
    // compliance held again at once is not tried again until another one has been
    // freed; the bound on the rounds is a guard.
    let mut bounced: Vec<usize> = Vec::new();
    'rounds: for _ in 0..4 * compliances.len() + 1 {
        let candidates: Vec<usize> = held.iter().copied().filter(|k| !bounced.contains(k)).collect();
        let Some(freed) = fits.steepest_descent(&feasible.parameters, &candidates)? else {
            break;
        };
        let mut trial_held: Vec<usize> = held.iter().copied().filter(|&k| k != freed).collect();
        let mut x = feasible.parameters.clone();
        loop {
            let trial = fits.fit_holding(&trial_held, &Vector::from_column_slice(&x))?;
            if !trial.is_usable() {
                break 'rounds;
            }
            let step = compliances
                .iter()
                .filter(|k| !trial_held.contains(k) && trial.parameters[**k] < 0.0)
                .map(|&j| (x[j] / (x[j] - trial.parameters[j]), j))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let Some((alpha, first_to_zero)) = step else {
                if !trial_held.contains(&freed) {
                    bounced.clear();
                }
                feasible = trial;
                held = trial_held;
                break;
            };
            if first_to_zero == freed && alpha == 0.0 {
                bounced.push(freed);
            }
            for (x, z) in x.iter_mut().zip(&trial.parameters) {
                *x += alpha * (z - *x);
            }
            trial_held.push(first_to_zero);
            let also_zero: Vec<usize> = compliances
                .iter()
                .copied()
                .filter(|&j| !trial_held.contains(&j) && x[j] <= 0.0)
                .collect();
            trial_held.extend(also_zero);
            trial_held.sort_unstable();
            for &j in &trial_held {
                x[j] = 0.0;
            }
        }
    }
    Ok(fits.finish(feasible, &held))
}

/// The fits of one active-set solve, and their work so far.
struct Fits<'a> {
    problem: &'a CalibrationProblem,
    backend: Backend<'a>,
    /// The counts and notes of every fit so far (the first, unconstrained, fit's record).
    work: RunRecord,
}

impl Fits<'_> {
    /// The fit with the parameters at positions `held` fixed at 0, from `start` (the
    /// others), as a record over every parameter (held ones 0).
    fn fit_holding(&mut self, held: &[usize], start: &Vector) -> Result<RunRecord, SolverError> {
        let n = self.problem.layout().len();
        let kept: Vec<usize> = (0..n).filter(|k| !held.contains(k)).collect();
        let mut parameters = vec![0.0; n];
        let mut record = if kept.is_empty() {
            // Nothing left to fit: the record of the parameters at 0, no work done.
            let cost = self.backend.cost(self.problem, &Vector::zeros(n))?;
            RunRecord {
                iterations: 0,
                residual_evaluations: 1,
                jacobian_evaluations: 0,
                initial_cost: cost,
                final_cost: cost,
                history: Vec::new(),
                notes: Vec::new(),
                solve_seconds: 0.0,
                ..self.work.clone()
            }
        } else {
            let reduced = unseen::without(self.problem, held).map_err(|reason| SolverError::Setup {
                solver: self.backend.solver.to_string(),
                reason,
            })?;
            let x0 = Vector::from_iterator(kept.len(), kept.iter().map(|&k| start[k]));
            let fit = self.backend.fit(&reduced, &x0)?;
            for (j, &k) in kept.iter().enumerate() {
                parameters[k] = fit.parameters[j];
            }
            fit
        };
        self.work.iterations += record.iterations;
        self.work.residual_evaluations += record.residual_evaluations;
        self.work.jacobian_evaluations += record.jacobian_evaluations;
        self.work.solve_seconds += record.solve_seconds;
        for note in &record.notes {
            if !self.work.notes.contains(note) {
                self.work.notes.push(note.clone());
            }
        }
        record.parameter_names = self.work.parameter_names.clone();
        record.parameters = parameters;
        Ok(record)
    }

    /// Among `candidates` (held at 0 in `x`), the one with the largest scaled descent
    /// rate `w_k = −J_kᵀr / (‖J_k‖‖r‖)` above [`DESCENT_TOLERANCE`], under the loss.
    fn steepest_descent(&self, x: &[f64], candidates: &[usize]) -> Result<Option<usize>, SolverError> {
        if candidates.is_empty() {
            return Ok(None);
        }
        let x = Vector::from_column_slice(x);
        let evaluated = match self.backend.robust(self.problem)? {
            None => self
                .problem
                .residuals(&x)
                .and_then(|r| Ok((r, self.problem.jacobian(&x)?))),
            Some(robust) => robust.residuals(&x).and_then(|r| Ok((r, robust.jacobian(&x)?))),
        };
        let (r, jacobian) = evaluated.map_err(|source| self.backend.problem_error(source))?;
        let r_norm = r.norm();
        Ok(candidates
            .iter()
            .filter_map(|&k| {
                let column = jacobian.column(k);
                let scale = column.norm() * r_norm;
                (scale > 0.0).then(|| (k, -column.dot(&r) / scale))
            })
            .filter(|&(_, rate)| rate > DESCENT_TOLERANCE)
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| k))
    }

    /// The record of the last feasible fit with the work of every fit, and the note.
    fn finish(self, last: RunRecord, held: &[usize]) -> RunRecord {
        let layout = self.problem.layout();
        let mut notes = self.work.notes;
        if !held.is_empty() {
            notes.push(format!(
                "c ≥ 0: {} {} held at 0, the other parameters refitted (Lawson–Hanson active set)",
                held.iter()
                    .map(|&k| layout.label(k))
                    .collect::<Vec<_>>()
                    .join(", "),
                if held.len() == 1 { "is" } else { "are" }
            ));
        }
        RunRecord {
            iterations: self.work.iterations,
            residual_evaluations: self.work.residual_evaluations,
            jacobian_evaluations: self.work.jacobian_evaluations,
            solve_seconds: self.work.solve_seconds,
            notes,
            ..last
        }
    }
}

/// One back end with its options and seed, under the set-up's robust loss.
struct Backend<'a> {
    loss: Option<ScaledLoss>,
    solver: &'a str,
    options: &'a OptionMap,
    seed: u64,
}

impl Backend<'_> {
    /// The fit of `problem` from `x0`, without the condition c ≥ 0.
    fn fit(&self, problem: &CalibrationProblem, x0: &Vector) -> Result<RunRecord, SolverError> {
        match self.robust(problem)? {
            None => registry::run(self.solver, self.options, problem, x0, self.seed),
            Some(robust) => registry::run(self.solver, self.options, &robust, x0, self.seed),
        }
    }

    /// The cost ½‖r‖² of `problem` at `x`, under the loss.
    fn cost(&self, problem: &CalibrationProblem, x: &Vector) -> Result<f64, SolverError> {
        match self.robust(problem)? {
            None => problem.residuals(x),
            Some(robust) => robust.residuals(x),
        }
        .map(|r| half_squared_norm(&r))
        .map_err(|source| self.problem_error(source))
    }

    /// `problem` under the loss (one block per measurement), `None` for least squares.
    fn robust(
        &self,
        problem: &CalibrationProblem,
    ) -> Result<Option<Robust<CalibrationProblem>>, SolverError> {
        self.loss
            .map(|loss| Robust::new(problem.clone(), loss, problem.rows_per_measurement()))
            .transpose()
            .map_err(|source| self.problem_error(source))
    }

    fn problem_error(&self, source: ProblemError) -> SolverError {
        SolverError::Problem {
            solver: self.solver.to_string(),
            source,
        }
    }
}
