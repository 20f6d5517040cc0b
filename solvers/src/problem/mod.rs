//! The generic problem: capability traits a back end asks for, in the argmin style.
//!
//! A problem implements only what it can provide: [`Residuals`] (a residual vector
//! r(x)), [`Jacobian`] (∂r/∂x), [`Merit`] (its own scalar figure of merit, when it
//! has one that is not ½‖r‖²), [`Blocks`] (independent residual blocks that can be
//! restricted to a subset), and [`LinearModelSource`] (a linearised model the thesis's
//! conventional method identifies and compensates, [`linear_model`]). Nothing here
//! knows what the parameters mean.
//!
//! The framework's cost convention, used for every number reported, is
//! `cost(x) = ½‖r(x)‖²` (the convention of MINPACK/levenberg-marquardt and Ceres).

use nalgebra::{DMatrix, DVector};
use thiserror::Error;

pub mod linear_model;
pub mod robust;
pub use linear_model::{JacobianModel, LinearConfig, LinearModel, LinearModelSource};
pub use robust::{Loss, Robust, ScaledLoss};

/// Dense parameter or residual vector.
pub type Vector = DVector<f64>;
/// Dense matrix (Jacobians are `num_residuals × num_params`).
pub type Matrix = DMatrix<f64>;

/// An evaluation of the problem could not be done at all (as opposed to giving
/// a non-finite value, which a back end reports as divergence).
#[derive(Debug, Clone, Error, PartialEq)]
pub enum ProblemError {
    /// The parameter vector has the wrong length.
    #[error("parameter vector has {got} entries, the problem has {expected}")]
    Dimension {
        /// Parameters the problem has.
        expected: usize,
        /// Parameters passed in.
        got: usize,
    },
    /// The problem failed to evaluate; the message says why.
    #[error("{0}")]
    Evaluation(String),
}

/// Name and group of one parameter, for reports and per-group bounds.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ParameterInfo {
    /// Unique name, e.g. `x0` or (in the robot problem) `m2.dy`.
    pub name: String,
    /// Group name, e.g. `length` or `angle`; options such as bounds can be set per group.
    pub group: String,
}

/// A residual vector r(x) ∈ ℝᵐ of n parameters.
pub trait Residuals: Sync {
    /// Number of parameters n.
    fn num_params(&self) -> usize;
    /// Number of residuals m.
    fn num_residuals(&self) -> usize;
    /// Evaluate r(x).
    fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError>;
    /// Names and groups of the parameters; by default `x0, x1, …`, all in group `default`.
    fn parameters(&self) -> Vec<ParameterInfo> {
        (0..self.num_params())
            .map(|i| ParameterInfo {
                name: format!("x{i}"),
                group: "default".into(),
            })
            .collect()
    }
}

/// The Jacobian J(x) = ∂r/∂x, `num_residuals × num_params`.
pub trait Jacobian: Residuals {
    /// Evaluate J(x).
    fn jacobian(&self, x: &Vector) -> Result<Matrix, ProblemError>;
}

/// A problem's own scalar figure of merit, minimised by scalar back ends when asked
/// for (`cost = merit`), e.g. the thesis's GA fitness (Lin 2008, Eq. 5.3–5.4).
pub trait Merit: Residuals {
    /// Evaluate the merit function at x (lower is better).
    fn merit(&self, x: &Vector) -> Result<f64, ProblemError>;
}

/// A problem made of independent residual blocks (e.g. one per measurement) that
/// can be restricted to a subset of them: the GA's Monte Carlo loop 3 (Fig. 5.2,
/// Eq. 5.10) runs on disjoint subsets and averages.
pub trait Blocks: Residuals + Sized {
    /// Number of blocks.
    fn num_blocks(&self) -> usize;
    /// The same problem on the given blocks only (indices are valid and distinct).
    fn restrict(&self, blocks: &[usize]) -> Self;
}

/// ½‖r‖², the framework's cost convention.
pub fn half_squared_norm(r: &Vector) -> f64 {
    0.5 * r.norm_squared()
}

/// Central finite-difference Jacobian of a residual function, step `h·max(1,|xⱼ|)`.
/// For checking analytic Jacobians in tests (levenberg-marquardt's `differentiate_numerically`).
pub fn finite_difference_jacobian<P: Residuals + ?Sized>(
    problem: &P,
    x: &Vector,
    h: f64,
) -> Result<Matrix, ProblemError> {
    let mut jac = Matrix::zeros(problem.num_residuals(), problem.num_params());
    let mut xp = x.clone();
    for j in 0..x.len() {
        let step = h * x[j].abs().max(1.0);
        xp[j] = x[j] + step;
        let rp = problem.residuals(&xp)?;
        xp[j] = x[j] - step;
        let rm = problem.residuals(&xp)?;
        xp[j] = x[j];
        jac.set_column(j, &((rp - rm) / (2.0 * step)));
    }
    Ok(jac)
}
