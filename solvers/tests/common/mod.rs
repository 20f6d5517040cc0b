//! Problems with known answers that are not robots: the generic back ends are held
//! to them to show that they know nothing of kinematics.
#![allow(dead_code)]

use mrrcal_solvers::linear::{JacobianModel, LinearConfig, LinearModelSource};
use mrrcal_solvers::problem::{Blocks, Jacobian, Matrix, Merit, ProblemError, Residuals, Vector};

fn check_dim(expected: usize, x: &Vector) -> Result<(), ProblemError> {
    if x.len() == expected {
        Ok(())
    } else {
        Err(ProblemError::Dimension {
            expected,
            got: x.len(),
        })
    }
}

/// Rosenbrock's function as least squares: r = (10(x₂ − x₁²), 1 − x₁); minimum 0 at (1, 1).
#[derive(Debug, Clone, Copy)]
pub struct Rosenbrock;

impl Rosenbrock {
    /// The classical start (−1.2, 1).
    pub fn start() -> Vector {
        Vector::from_vec(vec![-1.2, 1.0])
    }
    /// The minimiser (1, 1).
    pub fn solution() -> Vector {
        Vector::from_vec(vec![1.0, 1.0])
    }
}

impl Residuals for Rosenbrock {
    fn num_params(&self) -> usize {
        2
    }
    fn num_residuals(&self) -> usize {
        2
    }
    fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError> {
        check_dim(2, x)?;
        Ok(Vector::from_vec(vec![10.0 * (x[1] - x[0] * x[0]), 1.0 - x[0]]))
    }
}

impl Jacobian for Rosenbrock {
    fn jacobian(&self, x: &Vector) -> Result<Matrix, ProblemError> {
        check_dim(2, x)?;
        Ok(Matrix::from_row_slice(2, 2, &[-20.0 * x[0], 10.0, -1.0, 0.0]))
    }
}

/// Merit Σ|rᵢ| (same minimiser, zero-residual problem).
impl Merit for Rosenbrock {
    fn merit(&self, x: &Vector) -> Result<f64, ProblemError> {
        Ok(self.residuals(x)?.iter().map(|r| r.abs()).sum())
    }
}

/// One block: the problem cannot be split.
impl Blocks for Rosenbrock {
    fn num_blocks(&self) -> usize {
        1
    }
    fn restrict(&self, _blocks: &[usize]) -> Self {
        *self
    }
}

impl LinearModelSource for Rosenbrock {
    type Model<'a> = JacobianModel<'a, Rosenbrock>;
    fn linear_model<'a>(
        &'a self,
        x0: &Vector,
        _config: LinearConfig,
    ) -> Result<Self::Model<'a>, ProblemError> {
        Ok(JacobianModel::new(self, x0))
    }
}

/// NIST StRD nonlinear regression `Misra1a` (lower difficulty):
/// y = b₁(1 − exp(−b₂x)), 14 observations.
#[derive(Debug, Clone)]
pub struct Misra1a {
    /// (x, y) observations in use.
    pub observations: Vec<(f64, f64)>,
}

/// The 14 (x, y) observations of Misra1a.
pub const MISRA1A_DATA: [(f64, f64); 14] = [
    (77.6, 10.07),
    (114.9, 14.73),
    (141.1, 17.94),
    (190.8, 23.93),
    (239.9, 29.61),
    (289.0, 35.18),
    (332.8, 40.02),
    (378.4, 44.82),
    (434.8, 50.76),
    (477.3, 55.05),
    (536.8, 61.01),
    (593.1, 66.40),
    (689.1, 75.47),
    (760.0, 81.78),
];

impl Misra1a {
    /// Certified parameter values.
    pub const CERTIFIED: [f64; 2] = [2.3894212918e+02, 5.5015643181e-04];
    /// Certified residual sum of squares.
    pub const CERTIFIED_RSS: f64 = 1.2455138894e-01;

    /// All 14 observations.
    pub fn new() -> Self {
        Misra1a {
            observations: MISRA1A_DATA.to_vec(),
        }
    }
    /// NIST start 1 (b₁ = 500, b₂ = 1e-4).
    pub fn start1() -> Vector {
        Vector::from_vec(vec![500.0, 1e-4])
    }
    /// NIST start 2 (b₁ = 250, b₂ = 5e-4).
    pub fn start2() -> Vector {
        Vector::from_vec(vec![250.0, 5e-4])
    }
    /// The certified values as a vector.
    pub fn certified() -> Vector {
        Vector::from_row_slice(&Self::CERTIFIED)
    }
}

impl Residuals for Misra1a {
    fn num_params(&self) -> usize {
        2
    }
    fn num_residuals(&self) -> usize {
        self.observations.len()
    }
    fn residuals(&self, b: &Vector) -> Result<Vector, ProblemError> {
        check_dim(2, b)?;
        Ok(Vector::from_iterator(
            self.observations.len(),
            self.observations
                .iter()
                .map(|(x, y)| b[0] * (1.0 - (-b[1] * x).exp()) - y),
        ))
    }
}

impl Jacobian for Misra1a {
    fn jacobian(&self, b: &Vector) -> Result<Matrix, ProblemError> {
        check_dim(2, b)?;
        let mut j = Matrix::zeros(self.observations.len(), 2);
        for (i, (x, _)) in self.observations.iter().enumerate() {
            let e = (-b[1] * x).exp();
            j[(i, 0)] = 1.0 - e;
            j[(i, 1)] = b[0] * x * e;
        }
        Ok(j)
    }
}

/// Merit Σ|rᵢ| (least absolute deviations; its minimiser differs from least squares).
impl Merit for Misra1a {
    fn merit(&self, b: &Vector) -> Result<f64, ProblemError> {
        Ok(self.residuals(b)?.iter().map(|r| r.abs()).sum())
    }
}

/// One block per observation.
impl Blocks for Misra1a {
    fn num_blocks(&self) -> usize {
        self.observations.len()
    }
    fn restrict(&self, blocks: &[usize]) -> Self {
        Misra1a {
            observations: blocks.iter().map(|&i| self.observations[i]).collect(),
        }
    }
}

impl LinearModelSource for Misra1a {
    type Model<'a> = JacobianModel<'a, Misra1a>;
    fn linear_model<'a>(
        &'a self,
        x0: &Vector,
        _config: LinearConfig,
    ) -> Result<Self::Model<'a>, ProblemError> {
        Ok(JacobianModel::new(self, x0))
    }
}

/// Log relative error of `estimate` against `certified`, the NIST/Ceres accuracy
/// score: number of correct significant digits (capped at 15).
pub fn log_relative_error(estimate: f64, certified: f64) -> f64 {
    let rel = ((estimate - certified) / certified).abs();
    if rel == 0.0 {
        15.0
    } else {
        (-rel.log10()).min(15.0)
    }
}
