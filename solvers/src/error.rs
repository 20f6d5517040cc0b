//! Set-up errors: a back end cannot start. Numerical outcomes are not errors; they
//! are a [`crate::record::TerminationStatus`].

use crate::problem::ProblemError;
use thiserror::Error;

/// Why a back end refused to run.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum SolverError {
    /// No back end has this name.
    #[error("unknown solver '{name}' (known: {known})")]
    UnknownSolver {
        /// The name given.
        name: String,
        /// Comma-separated list of known names.
        known: String,
    },
    /// An option the back end does not have.
    #[error("solver '{solver}': unknown option '{option}' (options: {known})")]
    UnknownOption {
        /// Back end name.
        solver: String,
        /// Option given.
        option: String,
        /// Comma-separated list of its options.
        known: String,
    },
    /// An option value that cannot be parsed or is out of range.
    #[error("solver '{solver}': option '{option}' = '{value}': {reason}")]
    InvalidOption {
        /// Back end name.
        solver: String,
        /// Option name.
        option: String,
        /// Value given.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The problem does not fit the back end (e.g. no parameters, bounds that exclude the start).
    #[error("solver '{solver}': {reason}")]
    Setup {
        /// Back end name.
        solver: String,
        /// What is wrong.
        reason: String,
    },
    /// The problem could not be evaluated at the start point.
    #[error("solver '{solver}': problem evaluation failed: {source}")]
    Problem {
        /// Back end name.
        solver: String,
        /// The problem's error.
        source: ProblemError,
    },
}
