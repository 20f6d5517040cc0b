//! The generic problem as the `levenberg-marquardt` crate's [`LeastSquaresProblem`].
//!
//! The crate's convention is ours: it minimises ½‖r‖² and steps `x ← x − p` with
//! `J p ≈ r` (`lm.rs`, `trust_region_iteration`), so r is handed over unchanged.
//! Every evaluation goes through the counting [`Evaluator`].
//!
//! What the crate cannot express is kept here, to be reported by [`super::minimize`]:
//! - A residual evaluation that fails or is not finite is handed to the crate as a
//!   non-finite vector. MINPACK then sees no reduction (`actual_reduction = −1`)
//!   and rejects the step, shrinking the trust region, the way Ceres treats a failed
//!   residual evaluation. At the start the crate itself stops (`Numerical`).
//! - A Jacobian that fails or is not finite stops the crate (`None` → `User`), with
//!   the reason kept in [`Observed::jacobian_failure`].
//! - History: one entry per Jacobian evaluation (= iteration), at the iterate where
//!   the Jacobian is taken, with the cost ½‖r‖² of the residual evaluation the crate
//!   made there (the crate always evaluates r before J at a new iterate), so no extra
//!   evaluation is made.

use crate::evaluation::Evaluator;
use crate::problem::{half_squared_norm, Jacobian, Matrix, Vector};
use crate::record::{Termination, TerminationStatus};
use levenberg_marquardt::LeastSquaresProblem;
use nalgebra::storage::Owned;
use nalgebra::Dyn;
use std::cell::RefCell;

/// What the adapter saw during one minimisation.
#[derive(Debug, Default)]
pub(super) struct Observed {
    /// Jacobian evaluations, i.e. iterations.
    pub jacobians: usize,
    /// ½‖r‖² of the last residual evaluation, if it was at the current parameters.
    pub cost_here: Option<f64>,
    /// Whether the last residual evaluation was finite.
    pub last_finite: bool,
    /// Residual evaluations that failed or were not finite.
    pub bad_residuals: usize,
    /// The first of them, described.
    pub first_bad_residual: Option<String>,
    /// Why the last Jacobian was refused, if it was.
    pub jacobian_failure: Option<Termination>,
    /// Parameters of the last history entry.
    pub recorded_at: Option<Vector>,
}

/// [`LeastSquaresProblem`] over an [`Evaluator`].
pub(super) struct Adapter<'e, 'a, P> {
    evaluator: &'e Evaluator<'a, P>,
    x: Vector,
    observed: RefCell<Observed>,
}

impl<'e, 'a, P: Jacobian> Adapter<'e, 'a, P> {
    /// The problem behind `evaluator`, at `x0`.
    pub fn new(evaluator: &'e Evaluator<'a, P>, x0: &Vector) -> Self {
        Adapter {
            evaluator,
            x: x0.clone(),
            observed: RefCell::new(Observed::default()),
        }
    }

    /// What was seen.
    pub fn into_observed(self) -> Observed {
        self.observed.into_inner()
    }
}

impl<P: Jacobian> LeastSquaresProblem<f64, Dyn, Dyn> for Adapter<'_, '_, P> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &Vector) {
        self.x.copy_from(x);
        self.observed.get_mut().cost_here = None;
    }

    fn params(&self) -> Vector {
        self.x.clone()
    }

    fn residuals(&self) -> Option<Vector> {
        let mut observed = self.observed.borrow_mut();
        let (r, problem) = match self.evaluator.residuals(&self.x) {
            Ok(r) => (r, None),
            Err(error) => (
                Vector::from_element(self.evaluator.num_residuals(), f64::NAN),
                Some(error.to_string()),
            ),
        };
        let cost = half_squared_norm(&r);
        observed.cost_here = Some(cost);
        observed.last_finite = cost.is_finite();
        if !observed.last_finite {
            observed.bad_residuals += 1;
            if observed.first_bad_residual.is_none() {
                let why = problem.unwrap_or_else(|| format!("cost {cost}"));
                observed.first_bad_residual = Some(format!("at iteration {}: {why}", observed.jacobians));
            }
        }
        Some(r)
    }

    fn jacobian(&self) -> Option<Matrix> {
        let mut observed = self.observed.borrow_mut();
        let iteration = observed.jacobians;
        match observed.cost_here {
            Some(cost) => self.evaluator.record_cost(iteration, cost, &[]),
            None => self.evaluator.record_iteration(iteration, &self.x, &[]),
        }
        observed.recorded_at = Some(self.x.clone());
        observed.jacobians += 1;
        let failure = match self.evaluator.jacobian(&self.x) {
            Ok(jacobian) if jacobian.iter().all(|v| v.is_finite()) => return Some(jacobian),
            Ok(_) => Termination::new(
                TerminationStatus::Diverged,
                format!("the Jacobian has non-finite entries at iteration {iteration}"),
            ),
            Err(error) => Termination::new(
                TerminationStatus::NumericalError,
                format!("Jacobian evaluation failed at iteration {iteration}: {error}"),
            ),
        };
        observed.jacobian_failure = Some(failure);
        None
    }
}
