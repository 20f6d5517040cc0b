//! A test problem with its parameters put in named groups, so that `group-bounds`
//! can bound each parameter on its own (the GA and ga-lm tests bound Misra1a's
//! b₁ and b₂ around their certified values through the options).
#![allow(dead_code)]

use mrrcal_solvers::linear::{JacobianModel, LinearConfig, LinearModelSource};
use mrrcal_solvers::problem::{
    Blocks, Jacobian, Matrix, Merit, ParameterInfo, ProblemError, Residuals, Vector,
};

/// `problem` with parameter `i` in group `groups[i]`.
#[derive(Debug, Clone)]
pub struct Grouped<P> {
    /// The wrapped problem.
    pub problem: P,
    /// Group of each parameter.
    pub groups: Vec<&'static str>,
}

impl<P: Residuals> Residuals for Grouped<P> {
    fn num_params(&self) -> usize {
        self.problem.num_params()
    }
    fn num_residuals(&self) -> usize {
        self.problem.num_residuals()
    }
    fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError> {
        self.problem.residuals(x)
    }
    fn parameters(&self) -> Vec<ParameterInfo> {
        self.groups
            .iter()
            .enumerate()
            .map(|(i, g)| ParameterInfo {
                name: format!("x{i}"),
                group: (*g).into(),
            })
            .collect()
    }
}

impl<P: Jacobian> Jacobian for Grouped<P> {
    fn jacobian(&self, x: &Vector) -> Result<Matrix, ProblemError> {
        self.problem.jacobian(x)
    }
}

impl<P: Merit> Merit for Grouped<P> {
    fn merit(&self, x: &Vector) -> Result<f64, ProblemError> {
        self.problem.merit(x)
    }
}

impl<P: Blocks> Blocks for Grouped<P> {
    fn num_blocks(&self) -> usize {
        self.problem.num_blocks()
    }
    fn restrict(&self, blocks: &[usize]) -> Self {
        Grouped {
            problem: self.problem.restrict(blocks),
            groups: self.groups.clone(),
        }
    }
}

impl<P: Jacobian> LinearModelSource for Grouped<P> {
    type Model<'a>
        = JacobianModel<'a, Grouped<P>>
    where
        P: 'a;
    fn linear_model<'a>(
        &'a self,
        x0: &Vector,
        _config: LinearConfig,
    ) -> Result<Self::Model<'a>, ProblemError> {
        Ok(JacobianModel::new(self, x0))
    }
}
