//! TEMPORARY STUB — replaced by the back end's implementation.

use crate::backend::{Backend, RunContext, Solvable, SolverOutcome};
use crate::error::SolverError;
use crate::options::OptionReader;

/// Back end `nelder-mead`.
pub struct NelderMead;

impl Backend for NelderMead {
    const NAME: &'static str = "nelder-mead";
    const SUMMARY: &'static str = "stub";
    type Options = ();
    fn read_options(_reader: &mut OptionReader) -> Result<(), SolverError> {
        Ok(())
    }
    fn solve<P: Solvable>(_context: &RunContext<P>, _options: &()) -> Result<SolverOutcome, SolverError> {
        Err(SolverError::Setup {
            solver: Self::NAME.into(),
            reason: "not implemented".into(),
        })
    }
}
