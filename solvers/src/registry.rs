//! The back ends by name: `--solver NAME` and `mrrcal solvers`.

use crate::backend::{option_specs, read_options, run_backend, Backend, Solvable, Start};
use crate::error::SolverError;
use crate::options::{OptionMap, OptionSpec};
use crate::problem::Vector;
use crate::record::RunRecord;
use crate::{
    cmaes::Cmaes, ga::Ga, ga_lm::GaLm, linear::Linear, lm::Lm, nelder_mead::NelderMead, pso::Pso, qp::Qp,
};

/// Names of all back ends, in listing order.
pub const SOLVER_NAMES: &[&str] = &[
    Linear::NAME,
    Lm::NAME,
    NelderMead::NAME,
    Ga::NAME,
    GaLm::NAME,
    Qp::NAME,
    Pso::NAME,
    Cmaes::NAME,
];

/// A back end's name, summary and options, for listings.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SolverDescription {
    /// Name.
    pub name: &'static str,
    /// One line.
    pub summary: &'static str,
    /// Options with defaults.
    pub options: Vec<OptionSpec>,
}

fn unknown(name: &str) -> SolverError {
    SolverError::UnknownSolver {
        name: name.to_string(),
        known: SOLVER_NAMES.join(", "),
    }
}

macro_rules! dispatch {
    ($name:expr, $backend:ident => $body:expr) => {
        match $name {
            n if n == Linear::NAME => {
                type $backend = Linear;
                $body
            }
            n if n == Lm::NAME => {
                type $backend = Lm;
                $body
            }
            n if n == NelderMead::NAME => {
                type $backend = NelderMead;
                $body
            }
            n if n == Ga::NAME => {
                type $backend = Ga;
                $body
            }
            n if n == GaLm::NAME => {
                type $backend = GaLm;
                $body
            }
            n if n == Qp::NAME => {
                type $backend = Qp;
                $body
            }
            n if n == Pso::NAME => {
                type $backend = Pso;
                $body
            }
            n if n == Cmaes::NAME => {
                type $backend = Cmaes;
                $body
            }
            other => Err(unknown(other)),
        }
    };
}

/// Every back end with its options and defaults.
pub fn describe() -> Vec<SolverDescription> {
    SOLVER_NAMES
        .iter()
        .map(|name| {
            dispatch!(*name, B => Ok::<_, SolverError>(SolverDescription {
                name: B::NAME,
                summary: B::SUMMARY,
                options: option_specs::<B>(),
            }))
            .expect("every listed name dispatches")
        })
        .collect()
}

/// Validate `given` for back end `name` before any work; returns the options as used.
pub fn validate(name: &str, given: &OptionMap) -> Result<OptionMap, SolverError> {
    dispatch!(name, B => read_options::<B>(given).map(|(_, used)| used))
}

/// Run back end `name` on `problem` from `x0` with random seed `seed`, in the
/// default box ([`crate::bounds::Bounds::default_around`] the start).
pub fn run<P: Solvable>(
    name: &str,
    given: &OptionMap,
    problem: &P,
    x0: &Vector,
    seed: u64,
) -> Result<RunRecord, SolverError> {
    run_from(name, given, problem, Start::new(x0, seed))
}

/// Run back end `name` on `problem` from `start` (start point, the set-up's box, seed).
pub fn run_from<P: Solvable>(
    name: &str,
    given: &OptionMap,
    problem: &P,
    start: Start,
) -> Result<RunRecord, SolverError> {
    dispatch!(name, B => run_backend::<B, P>(given, problem, start))
}
