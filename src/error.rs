//! Errors of the command line, with their exit statuses (docs/cli.md): 2 for bad usage
//! or bad input, 3 when the solver failed and no result was written, 128 + N when
//! signal N (SIGINT, SIGTERM) stopped the writing of the outputs (docs/outputs.md).

use mrrcal_problems::io::InputError;
use mrrcal_solvers::error::SolverError;
use std::fmt;

/// Why a command stopped.
#[derive(Debug)]
pub enum CliError {
    /// Bad usage: an option's value is impossible. Exit 2.
    Usage(String),
    /// Bad input file content. Exit 2.
    Input(InputError),
    /// The solver's set-up was refused (unknown solver, bad option). Exit 2.
    Solver(SolverError),
    /// The solver ran and failed; nothing was written. Exit 3.
    SolverFailed(String),
    /// An output could not be written. Exit 2 (the path given is unusable).
    Output(String),
    /// SIGINT or SIGTERM arrived while the outputs were being committed: the set was
    /// rolled back (`written: false`) or had passed its commit point and was finished
    /// (`written: true`). Exit 128 + signal (130, 143).
    Interrupted {
        /// The signal number.
        signal: i32,
        /// Whether the outputs are the new ones.
        written: bool,
    },
}

impl CliError {
    /// Exit status for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::SolverFailed(_) => 3,
            CliError::Interrupted { signal, .. } => 128 + signal,
            _ => 2,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Usage(m) | CliError::SolverFailed(m) | CliError::Output(m) => f.write_str(m),
            CliError::Input(e) => write!(f, "{e}"),
            CliError::Solver(e) => write!(f, "{e}"),
            CliError::Interrupted { signal, written } => {
                let name = signal_hook::low_level::signal_name(*signal).unwrap_or("a signal");
                if *written {
                    write!(
                        f,
                        "interrupted by {name}; the outputs had been written and are complete"
                    )
                } else {
                    write!(
                        f,
                        "interrupted by {name}; no output was written (the old files are kept)"
                    )
                }
            }
        }
    }
}

impl From<InputError> for CliError {
    fn from(e: InputError) -> Self {
        CliError::Input(e)
    }
}

impl From<SolverError> for CliError {
    fn from(e: SolverError) -> Self {
        CliError::Solver(e)
    }
}
