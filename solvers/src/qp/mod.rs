//! Back end `qp`: Gauss–Newton on the nonlinear formulation (Lin 2008, Eq. 1.7) kept
//! inside the run's box on Δg (the set-up's box, see [`crate::bounds`]; the thesis's GA
//! searches ±0.005, Fig. 6.8) —
//! with each step the bounded linear least-squares problem solved as a QP by Clarabel
//! (see `subproblem.rs`).
//!
//! Globalisation is a box trust region |Δᵢ| ≤ radius (unscaled: the calibration
//! parameters share one scale), the basic trust-region algorithm of Nocedal & Wright
//! (2006, Alg. 4.1): the step is accepted when the actual reduction of ½‖r‖² is at
//! least [`ACCEPT`] times the reduction the linear model predicts; the radius shrinks
//! to a quarter of the step when the ratio is below ¼ and doubles when it is above ¾
//! and the step reached the radius. Stopping tests follow Ceres's definitions
//! (`Solver::Options`): `ftol` on the relative cost reduction of an accepted step,
//! `xtol` on the step, ‖Δ‖∞ ≤ xtol·(‖x‖∞ + xtol), and `gtol` on the projected
//! gradient ‖x − Π(x − Jᵀr)‖∞, Π the projection on the box.
//!
//! Iterations are step attempts (one QP each, accepted or not); a Jacobian is
//! evaluated at the start and after each accepted step. A trial point whose residuals
//! fail or are not finite is a rejected step; the run is `Diverged` if it then stops
//! on the step test.

mod subproblem;

use crate::backend::{Backend, RunContext, Solve, SolverOutcome};
use crate::bounds::Bounds;
use crate::error::SolverError;
use crate::evaluation::Evaluator;
use crate::options::OptionReader;
use crate::problem::{half_squared_norm, Jacobian, Vector};
use crate::record::{Termination, TerminationStatus};
use subproblem::box_gauss_newton_step;

/// Smallest ratio of actual to predicted reduction for which a step is accepted.
pub const ACCEPT: f64 = 1e-3;

/// Options of `qp`.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Trust-region radius at the start (∞-norm of the step, in parameter units).
    pub initial_radius: f64,
    /// Stop when an accepted step reduces the cost by at most `ftol`·cost.
    pub ftol: f64,
    /// Stop when the step is at most `xtol`·(‖x‖∞ + `xtol`).
    pub xtol: f64,
    /// Stop when the projected gradient's ∞-norm is at most `gtol`.
    pub gtol: f64,
    /// Budget of step attempts.
    pub max_iterations: usize,
}

impl Default for Options {
    /// Radius 1, tolerances 1e-12, 1e-12, 1e-14, 200 iterations.
    fn default() -> Self {
        Options {
            initial_radius: 1.0,
            ftol: 1e-12,
            xtol: 1e-12,
            gtol: 1e-14,
            max_iterations: 200,
        }
    }
}

impl Options {
    /// Read and validate `initial-radius`, `ftol`, `xtol`, `gtol`, `max-iterations`.
    pub fn read(reader: &mut OptionReader) -> Result<Options, SolverError> {
        let d = Options::default();
        let initial_radius = reader.f64_in(
            "initial-radius",
            d.initial_radius,
            0.0,
            f64::MAX,
            "trust-region radius at the start, |step|_inf in parameter units; > 0",
        )?;
        if initial_radius <= 0.0 {
            return Err(reader.invalid("initial-radius", initial_radius, "must be > 0"));
        }
        let ftol = reader.f64_in(
            "ftol",
            d.ftol,
            0.0,
            1.0,
            "stop when an accepted step reduces the cost by <= ftol * cost",
        )?;
        let xtol = reader.f64_in(
            "xtol",
            d.xtol,
            0.0,
            1.0,
            "stop when |step|_inf <= xtol * (|x|_inf + xtol)",
        )?;
        let gtol = reader.f64_in(
            "gtol",
            d.gtol,
            0.0,
            f64::MAX,
            "stop when the projected gradient |x - P(x - J^T r)|_inf <= gtol",
        )?;
        let max_iterations = reader.usize_in(
            "max-iterations",
            d.max_iterations,
            1,
            100_000_000,
            "budget of trust-region steps (QP solves)",
        )?;
        Ok(Options {
            initial_radius,
            ftol,
            xtol,
            gtol,
            max_iterations,
        })
    }
}

/// Minimise ½‖r(x)‖² from `x0` within `bounds` by box-constrained Gauss–Newton steps.
///
/// Set-up errors: bounds of the wrong length, invalid, or not containing `x0`; the
/// problem failing at `x0`. Everything else is a termination status.
pub fn minimize<P: Jacobian>(
    evaluator: &Evaluator<P>,
    x0: &Vector,
    bounds: &Bounds,
    options: &Options,
) -> Result<SolverOutcome, SolverError> {
    let setup = |reason: String| SolverError::Setup {
        solver: Qp::NAME.into(),
        reason,
    };
    let n = evaluator.num_params();
    if x0.len() != n || bounds.lower.len() != n || bounds.upper.len() != n {
        return Err(setup(format!(
            "the problem has {n} parameters, the start point {} and the bounds {}/{}",
            x0.len(),
            bounds.lower.len(),
            bounds.upper.len()
        )));
    }
    bounds.validate().map_err(setup)?;
    if let Some(i) = (0..n).find(|&i| !(bounds.lower[i] <= x0[i] && x0[i] <= bounds.upper[i])) {
        let name = evaluator.problem().parameters().swap_remove(i).name;
        return Err(setup(format!(
            "start value {} of parameter {name} is outside its bounds [{}, {}]",
            x0[i], bounds.lower[i], bounds.upper[i]
        )));
    }
    let r0 = evaluator.residuals(x0).map_err(|source| SolverError::Problem {
        solver: Qp::NAME.into(),
        source,
    })?;
    let mut run = Run {
        evaluator,
        bounds,
        options,
        x: x0.clone(),
        cost: half_squared_norm(&r0),
        residuals: r0,
        radius: options.initial_radius,
        iteration: 0,
        bad_trials: 0,
        first_bad_trial: None,
    };
    let termination = run.iterate();
    let mut outcome = SolverOutcome::new(run.x.clone(), termination, run.iteration);
    if let Some(first) = &run.first_bad_trial {
        outcome.notes.push(format!(
            "{} trial point(s) had failed or non-finite residuals and were rejected (first {first})",
            run.bad_trials
        ));
    }
    Ok(outcome)
}

/// The state of one minimisation.
struct Run<'r, 'a, P> {
    evaluator: &'r Evaluator<'a, P>,
    bounds: &'r Bounds,
    options: &'r Options,
    x: Vector,
    residuals: Vector,
    cost: f64,
    radius: f64,
    iteration: usize,
    bad_trials: usize,
    first_bad_trial: Option<String>,
}

impl<P: Jacobian> Run<'_, '_, P> {
    fn record(&self) {
        self.evaluator
            .record_cost(self.iteration, self.cost, &[("radius", self.radius)]);
    }

    /// Iterate until a stopping test; the termination says which.
    fn iterate(&mut self) -> Termination {
        use TerminationStatus::*;
        let o = self.options;
        if !self.cost.is_finite() {
            return Termination::new(
                Diverged,
                format!("the cost at the start is not finite ({})", self.cost),
            );
        }
        self.record();
        let mut last_trial_finite = true;
        loop {
            if self.cost == 0.0 {
                return Termination::new(Converged, "the cost is zero");
            }
            let jacobian = match self.evaluator.jacobian(&self.x) {
                Ok(j) if j.iter().all(|v| v.is_finite()) => j,
                Ok(_) => {
                    return Termination::new(
                        Diverged,
                        format!(
                            "the Jacobian has non-finite entries at iteration {}",
                            self.iteration
                        ),
                    )
                }
                Err(e) => {
                    return Termination::new(
                        NumericalError,
                        format!("Jacobian evaluation failed at iteration {}: {e}", self.iteration),
                    )
                }
            };
            let gradient = jacobian.tr_mul(&self.residuals);
            let projected = (&self.x - self.bounds.clamp(&(&self.x - &gradient))).amax();
            if projected <= o.gtol {
                return Termination::new(
                    Converged,
                    format!("gtol reached: projected gradient {projected:e} <= {:e}", o.gtol),
                );
            }
            loop {
                if self.evaluator.out_of_time() {
                    return Termination::new(
                        BudgetExhausted,
                        format!("time limit reached at iteration {}", self.iteration),
                    );
                }
                if self.iteration >= o.max_iterations {
                    return Termination::new(
                        BudgetExhausted,
                        format!("max-iterations = {} reached", o.max_iterations),
                    );
                }
                let lo = Vector::from_fn(self.x.len(), |i, _| {
                    (self.bounds.lower[i] - self.x[i]).max(-self.radius)
                });
                let hi = Vector::from_fn(self.x.len(), |i, _| {
                    (self.bounds.upper[i] - self.x[i]).min(self.radius)
                });
                let step = match box_gauss_newton_step(&jacobian, &self.residuals, &lo, &hi) {
                    Ok(step) => step,
                    Err(status) => {
                        return Termination::new(
                            NumericalError,
                            format!(
                                "the step QP was not solved at iteration {}: {status}",
                                self.iteration
                            ),
                        )
                    }
                };
                let trial = self.bounds.clamp(&(&self.x + &step));
                let step = &trial - &self.x;
                let size = step.amax();
                let threshold = o.xtol * (self.x.amax() + o.xtol);
                if size <= threshold {
                    let message = format!("xtol reached: step {size:e} <= {threshold:e}");
                    return if last_trial_finite {
                        Termination::new(Converged, message)
                    } else {
                        Termination::new(
                            Diverged,
                            format!(
                                "the residuals at the last trial point were not finite; stopped at \
                                 the last finite iterate ({message})"
                            ),
                        )
                    };
                }
                self.iteration += 1;
                let predicted = self.cost - half_squared_norm(&(&jacobian * &step + &self.residuals));
                let (trial_residuals, trial_cost) = self.evaluate_trial(&trial);
                last_trial_finite = trial_cost.is_finite();
                let ratio = if last_trial_finite && predicted > 0.0 {
                    (self.cost - trial_cost) / predicted
                } else {
                    f64::NEG_INFINITY
                };
                if ratio < 0.25 {
                    self.radius = 0.25 * size;
                } else if ratio > 0.75 && size >= 0.99 * self.radius {
                    self.radius *= 2.0;
                }
                if ratio < ACCEPT {
                    self.record();
                    continue;
                }
                let reduction = self.cost - trial_cost;
                let previous = self.cost;
                self.x = trial;
                self.residuals = trial_residuals;
                self.cost = trial_cost;
                self.record();
                if reduction <= o.ftol * previous {
                    return Termination::new(
                        Converged,
                        format!(
                            "ftol reached: cost reduction {reduction:e} <= ftol * cost = {:e}",
                            o.ftol * previous
                        ),
                    );
                }
                break;
            }
        }
    }

    /// Residuals and cost at a trial point; a failure counts as a non-finite cost.
    fn evaluate_trial(&mut self, trial: &Vector) -> (Vector, f64) {
        let (residuals, why) = match self.evaluator.residuals(trial) {
            Ok(r) => (r, None),
            Err(e) => (Vector::zeros(0), Some(e.to_string())),
        };
        let cost = if why.is_none() {
            half_squared_norm(&residuals)
        } else {
            f64::NAN
        };
        if !cost.is_finite() {
            self.bad_trials += 1;
            if self.first_bad_trial.is_none() {
                let why = why.unwrap_or_else(|| format!("cost {cost}"));
                self.first_bad_trial = Some(format!("at iteration {}: {why}", self.iteration));
            }
        }
        (residuals, cost)
    }
}

/// Back end `qp`.
pub struct Qp;

impl Backend for Qp {
    const NAME: &'static str = "qp";
    const SUMMARY: &'static str =
        "box-bounded Gauss-Newton, each step a QP solved by clarabel, in a box trust region";
    const BOX_OPTIONS: Option<&'static str> = Some("");
    type Options = Options;

    fn read_options(reader: &mut OptionReader) -> Result<Options, SolverError> {
        Options::read(reader)
    }
}

impl<P: Jacobian> Solve<P> for Qp {
    fn solve(context: &RunContext<P>, options: &Options) -> Result<SolverOutcome, SolverError> {
        minimize(&context.evaluator, &context.x0, &context.bounds, options)
    }
}
