//! TEMPORARY: the robot's linearised model (thesis ch. 4) — being replaced.
use crate::calibration::CalibrationProblem;
use mrrcal_solvers::linear::{JacobianModel, LinearConfig, LinearModelSource};
use mrrcal_solvers::problem::{ProblemError, Vector};

impl LinearModelSource for CalibrationProblem {
    type Model<'a> = JacobianModel<'a, CalibrationProblem>;
    fn linear_model<'a>(&'a self, x0: &Vector, _config: LinearConfig) -> Result<Self::Model<'a>, ProblemError> {
        Ok(JacobianModel::new(self, x0))
    }
}
