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
//! - Compression: with m rows and r crate parameters, m > r + 1, the crate does not
//!   see the m-row problem (its unblocked pivoted QR of an m×r Jacobian at every
//!   iteration was most of the solve, docs/performance.md) but an orthogonally
//!   equivalent one of r + 1 rows. The crate uses a residual vector only through its
//!   norm (at trial points) and, at a Jacobian, through its QR: Qᵀr, column norms,
//!   Jᵀr (`lm.rs`, `qr.rs`). So a residual is handed over as ‖r‖·e_{r+1}, and a
//!   Jacobian A (J or J B) at a point with residual r as H·[R; 0], where
//!   [R c; 0 ρ] is the triangular factor of [A r] (faer's blocked QR,
//!   [`compress_least_squares`]) and H is the Householder reflection mapping (c, ρ)
//!   to ‖(c, ρ)‖·e_{r+1} = ‖r‖·e_{r+1}. For every step p then ‖H[R; 0]p − ‖r‖e‖ =
//!   ‖[R; 0]p − (c, ρ)‖ = ‖A p − r‖: the crate's QR, Qᵀr, gradient, column norms and
//!   predicted reductions are those of the m-row problem (up to round-off), for O(r³)
//!   instead of O(mr²) work in its QR.

use crate::evaluation::Evaluator;
use crate::linalg::compress_least_squares;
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
    /// With a subspace or compression: that evaluation's residuals.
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
    /// Whether the crate sees the compressed problem (module doc): m > r + 1.
    compressed: bool,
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
        let compressed = evaluator.num_residuals() > coordinates.len() + 1;
        Adapter {
            evaluator,
            compressed,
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
        observed.last_finite = cost.is_finite();
        let handed = if self.compressed {
            let k = self.coordinates.len() + 1;
            if observed.last_finite {
                let mut handed = Vector::zeros(k);
                handed[k - 1] = r.norm();
                handed
            } else {
                Vector::from_element(k, f64::NAN)
            }
        } else {
            r.clone()
        };
        if !observed.last_finite {
            observed.bad_residuals += 1;
            if observed.first_bad_residual.is_none() {
                let why = problem.unwrap_or_else(|| format!("cost {cost}"));
                observed.first_bad_residual = Some(format!("at iteration {}: {why}", observed.jacobians));
            }
        }
        if self.subspace.is_some() || self.compressed {
            observed.residual_here = Some(r);
        }
        Some(handed)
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
                let seen = match &self.subspace {
                    Some(s) => {
                        let reduced = &jacobian * &s.basis;
                        observed.jacobian_at_record = Some(jacobian);
                        reduced
                    }
                    None => jacobian,
                };
                if !self.compressed {
                    return Some(seen);
                }
                // The crate evaluates r before J at every new iterate, so r is here.
                match observed
                    .residual_here
                    .as_ref()
                    .and_then(|r| compress_least_squares(&seen, r))
                {
                    Some((triangle, rhs)) => return Some(reflected(triangle, &rhs)),
                    None => Termination::new(
                        TerminationStatus::NumericalError,
                        format!("no finite residuals to compress the Jacobian with at iteration {iteration}"),
                    ),
                }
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

/// H·a for the Householder reflection H that maps t to ‖t‖·e_k (k = t's length;
/// Golub & Van Loan Alg. 5.1.1, with its cancellation-free last entry of v = t − ‖t‖e_k).
fn reflected(mut a: Matrix, t: &Vector) -> Matrix {
    let k = t.len();
    let head = t.rows(0, k - 1).norm_squared();
    let norm = (head + t[k - 1] * t[k - 1]).sqrt();
    let mut v = t.clone();
    v[k - 1] = if t[k - 1] <= 0.0 {
        t[k - 1] - norm
    } else {
        -head / (t[k - 1] + norm)
    };
    let vv = v.norm_squared();
    if vv > 0.0 {
        let w = a.tr_mul(&v) * (2.0 / vv);
        a.ger(-1.0, &v, &w, 1.0);
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reflection_maps_t_to_its_norm_times_the_last_axis_and_keeps_products() {
        for t in [
            Vector::from_vec(vec![3.0, -1.0, 2.0, 5.0]),
            Vector::from_vec(vec![1e-9, 2e-9, 0.0, -7.0]),
            Vector::from_vec(vec![0.0, 0.0, 0.0, 4.0]),
        ] {
            let norm = t.norm();
            let a = Matrix::from_fn(4, 3, |i, j| ((i * 3 + j) as f64).sin());
            // The reflection of [a t] is H·[a t]: its last column must be ‖t‖e₄, and
            // Hᵀ H = I keeps every ‖a p − t‖.
            let mut both = Matrix::zeros(4, 4);
            both.columns_mut(0, 3).copy_from(&a);
            both.column_mut(3).copy_from(&t);
            let h = reflected(both, &t);
            let mut expected = Vector::zeros(4);
            expected[3] = norm;
            assert!(
                (h.column(3) - &expected).norm() <= 1e-15 * norm,
                "{t}: {}",
                h.column(3)
            );
            let p = Vector::from_vec(vec![0.3, -1.1, 2.0]);
            let before = (&a * &p - &t).norm();
            let after = (h.columns(0, 3) * &p - h.column(3)).norm();
            assert!((before - after).abs() <= 1e-14 * before);
        }
    }
}
