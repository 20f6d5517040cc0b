//! The model interface of the linearised method (thesis ch. 4, Fig. 4.1).
//!
//! Unlike the other back ends, the conventional method does not only move a
//! parameter vector: it linearises the model, identifies Δg by pseudo-inverse and
//! *compensates the model itself* (Eq. 4.28–4.30), possibly leaving it in a state no
//! parameter vector describes (a non-orthogonal static rotation after Eq. 4.30). The
//! model owns that state; this trait is what the iteration needs from it. Which of
//! the thesis's variants the model uses is fixed when it is built ([`LinearConfig`]).

use crate::problem::{Matrix, ProblemError, Vector};

/// Error model (thesis §4.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorModel {
    /// Full pose where the data observe orientation, position rows otherwise (the
    /// model decides from its data).
    Auto,
    /// Position rows only, Eq. 4.5–4.6 (also on full-pose data).
    Position,
    /// Position and orientation rows, Eq. 4.2–4.4.
    FullPose,
}

/// End-effector orientation-error calculation (thesis §4.2; columns of Table 4.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorCalculation {
    /// Differential transformation, Δβ = vect(R_m R_nᵀ − I) (Eq. 4.15b, 4.20).
    Differential,
    /// PRY inversion, Δβ = Φ(θ_m − θ_n) (Eq. 4.22–4.25), quadrant-sensitive.
    AngleInversion,
}

/// Compensation of the identified orientation errors (thesis §4.3.2; rows of Table 4.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compensation {
    /// R_s ← R_s(I + δ̃) (Eq. 4.30): loses orthogonality.
    SkewUpdate,
    /// R_s ← R_pry(θ + Δθ) (Eq. 4.29).
    AngleUpdate,
}

/// The variant of the model the linear method runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinearConfig {
    /// Position-only or full-pose rows.
    pub error_model: ErrorModel,
    /// How orientation errors are computed.
    pub error_calculation: ErrorCalculation,
    /// How orientation corrections are applied.
    pub compensation: Compensation,
}

impl LinearConfig {
    /// Table 4.1's categories: 1 = (skew update, differential), 2 = (skew update,
    /// PRY inversion), 3 = (PRY update, differential), 4 = (PRY update, PRY inversion).
    pub fn category(error_model: ErrorModel, category: u8) -> Option<LinearConfig> {
        let (compensation, error_calculation) = match category {
            1 => (Compensation::SkewUpdate, ErrorCalculation::Differential),
            2 => (Compensation::SkewUpdate, ErrorCalculation::AngleInversion),
            3 => (Compensation::AngleUpdate, ErrorCalculation::Differential),
            4 => (Compensation::AngleUpdate, ErrorCalculation::AngleInversion),
            _ => return None,
        };
        Some(LinearConfig {
            error_model,
            error_calculation,
            compensation,
        })
    }
}

/// What a row of the stacked error vector measures (for RMSPE/RMSOE, Eq. 4.31a–b).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowKind {
    /// A position component (m).
    Position,
    /// An orientation component (rad).
    Orientation,
    /// Anything else (e.g. a distance).
    Other,
}

/// The model linearised at its current state.
#[derive(Debug, Clone)]
pub struct Linearization {
    /// Stacked pose error ΔX = measured − model (Eq. 4.7).
    pub error: Vector,
    /// Error-mapping matrix J with ΔX ≈ J Δg (Eq. 4.1, 4.3).
    pub jacobian: Matrix,
    /// What each row measures.
    pub row_kinds: Vec<RowKind>,
}

/// A model the linearised method can identify and compensate.
pub trait LinearModel {
    /// Number of identified parameters.
    fn num_params(&self) -> usize;
    /// ΔX and J at the current state.
    fn linearize(&mut self) -> Result<Linearization, ProblemError>;
    /// Apply an identified correction Δg (Eq. 4.28 and 4.29 or 4.30).
    fn compensate(&mut self, delta: &Vector) -> Result<(), ProblemError>;
    /// The current state as a parameter vector of the generic problem (for a
    /// non-orthogonal static rotation: the PRY angles read back from it).
    fn parameters(&self) -> Vector;
    /// Diagnostics of the current state, e.g. `("orthogonality-loss", ‖R_sᵀR_s − I‖)`.
    fn diagnostics(&self) -> Vec<(String, f64)>;
}

/// A problem that can hand out its linearised model, started at `x0`.
pub trait LinearModelSource {
    /// The model type; it may borrow the problem.
    type Model<'a>: LinearModel
    where
        Self: 'a;
    /// The model at parameter vector `x0`, in variant `config`. Fails when the
    /// variant does not fit the data (e.g. full pose on position-only data).
    fn linear_model<'a>(&'a self, x0: &Vector, config: LinearConfig)
        -> Result<Self::Model<'a>, ProblemError>;
}

/// The linearised model of any problem with a Jacobian: ΔX = −r(x), J = ∂r/∂x,
/// compensation x ← x + Δg. The iteration is then Gauss–Newton with the thesis's
/// pseudo-inverse; the thesis's variants (Table 4.1) do not apply and are ignored.
pub struct JacobianModel<'a, P> {
    problem: &'a P,
    x: Vector,
}

impl<'a, P: crate::problem::Jacobian> JacobianModel<'a, P> {
    /// The model of `problem` at `x0`.
    pub fn new(problem: &'a P, x0: &Vector) -> Self {
        JacobianModel {
            problem,
            x: x0.clone(),
        }
    }
}

impl<P: crate::problem::Jacobian> LinearModel for JacobianModel<'_, P> {
    fn num_params(&self) -> usize {
        self.problem.num_params()
    }
    fn linearize(&mut self) -> Result<Linearization, ProblemError> {
        let error = -self.problem.residuals(&self.x)?;
        let jacobian = self.problem.jacobian(&self.x)?;
        let row_kinds = vec![RowKind::Other; error.len()];
        Ok(Linearization {
            error,
            jacobian,
            row_kinds,
        })
    }
    fn compensate(&mut self, delta: &Vector) -> Result<(), ProblemError> {
        self.x += delta;
        Ok(())
    }
    fn parameters(&self) -> Vector {
        self.x.clone()
    }
    fn diagnostics(&self) -> Vec<(String, f64)> {
        Vec::new()
    }
}
