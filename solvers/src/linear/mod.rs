//! TEMPORARY STUB — replaced by the back end's implementation.
pub mod model;
use crate::backend::{Backend, RunContext, Solvable, SolverOutcome};
use crate::error::SolverError;
use crate::options::OptionReader;
pub use model::*;

/// Back end `linear`.
pub struct Linear;

impl Backend for Linear {
    const NAME: &'static str = "linear";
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
