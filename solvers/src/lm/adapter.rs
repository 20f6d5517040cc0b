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
//! - Subspace steps: with a [`Subspace`] the crate's parameters are coordinates z of
//!   x = x₀ + B z, and it sees the Jacobian J B; the problem is evaluated at x.

use crate::evaluation::Evaluator;
use crate::problem::{half_squared_norm, Jacobian, Matrix, ProblemError, Vector};
use crate::record::{Termination, TerminationStatus};
use levenberg_marquardt::LeastSquaresProblem;
use nalgebra::storage::Owned;
use nalgebra::Dyn;
use std::cell::RefCell;

/// What the adapter saw during one minimisation (over all its rounds: handed from
/// one round's adapter to the next).
#[derive(Debug, Default)]
pub(super) struct Observed {
    /// Jacobian evaluations, i.e. iterations.
    pub jacobians: usize,
    /// ½‖r‖² of the last residual evaluation, if it was at the current parameters.
    pub cost_here: Option<f64>,
    /// With a subspace: that evaluation's residuals.
    pub residual_here: Option<Vector>,
    /// ½‖r‖² of the first residual evaluation (at the start of the first round).
    pub start_cost: Option<f64>,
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
    /// With a subspace: the problem's whole Jacobian at `recorded_at`, if it was finite.
    pub jacobian_at_record: Option<Matrix>,
    /// With a subspace: the residuals at `recorded_at`.
    pub residual_at_record: Option<Vector>,
}

/// The affine subspace x = origin + basis·z of the problem's parameters the crate
/// searches.
pub(super) struct Subspace {
    pub origin: Vector,
    /// n×r, full column rank.
    pub basis: Matrix,
}

impl Subspace {
    fn point(&self, z: &Vector) -> Vector {
        &self.origin + &self.basis * z
    }
}

/// [`LeastSquaresProblem`] over an [`Evaluator`].
pub(super) struct Adapter<'e, 'a, P> {
    evaluator: &'e Evaluator<'a, P>,
    subspace: Option<Subspace>,
    /// The crate's parameters: x, or z of the subspace.
    coordinates: Vector,
    /// The problem's parameters.
    x: Vector,
    /// The Jacobian evaluation already made at the start, handed over on the first request.
    start_jacobian: RefCell<Option<Result<Matrix, ProblemError>>>,
    observed: RefCell<Observed>,
}

impl<'e, 'a, P: Jacobian> Adapter<'e, 'a, P> {
    /// The problem behind `evaluator`, at `x0`: over all its parameters, or over the
    /// `subspace` through `x0` (z = 0). `start_jacobian`, if given, is J(x0), counted
    /// by `evaluator` already; `observed`, what earlier rounds saw.
    pub fn new(
        evaluator: &'e Evaluator<'a, P>,
        x0: &Vector,
        subspace: Option<Subspace>,
        start_jacobian: Option<Result<Matrix, ProblemError>>,
        observed: Observed,
    ) -> Self {
        let coordinates = match &subspace {
            Some(s) => Vector::zeros(s.basis.ncols()),
            None => x0.clone(),
        };
        Adapter {
            evaluator,
            subspace,
            coordinates,
            x: x0.clone(),
            start_jacobian: RefCell::new(start_jacobian),
            observed: RefCell::new(observed),
        }
    }

    /// The problem's parameters at the crate's current iterate.
    pub fn x(&self) -> &Vector {
        &self.x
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

    fn set_params(&mut self, coordinates: &Vector) {
        self.coordinates.copy_from(coordinates);
        self.x = match &self.subspace {
            Some(s) => s.point(coordinates),
            None => coordinates.clone(),
        };
        self.start_jacobian.get_mut().take();
        let observed = self.observed.get_mut();
        observed.cost_here = None;
        observed.residual_here = None;
    }

    fn params(&self) -> Vector {
        self.coordinates.clone()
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
        observed.start_cost.get_or_insert(cost);
        if self.subspace.is_some() {
            observed.residual_here = Some(r.clone());
        }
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
        observed.jacobian_at_record = None;
        observed.residual_at_record = observed.residual_here.clone();
        observed.jacobians += 1;
        let evaluated = match self.start_jacobian.borrow_mut().take() {
            Some(evaluated) => evaluated,
            None => self.evaluator.jacobian(&self.x),
        };
        let failure = match evaluated {
            Ok(jacobian) if jacobian.iter().all(|v| v.is_finite()) => {
                return Some(match &self.subspace {
                    Some(s) => {
                        let reduced = &jacobian * &s.basis;
                        observed.jacobian_at_record = Some(jacobian);
                        reduced
                    }
                    None => jacobian,
                });
            }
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
