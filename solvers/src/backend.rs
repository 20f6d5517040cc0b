//! What a back end is, and the one driver that runs any of them.
//!
//! A back end is a folder under `solvers/src/` with a type implementing [`Backend`]:
//! a name, a typed options struct read (and validated) from `name=value` strings,
//! and a `solve` that gets a counting [`Evaluator`] and returns a [`SolverOutcome`].
//! [`run_backend`] turns that into the common [`RunRecord`], computing initial and
//! final cost itself and timing the solve.

use crate::error::SolverError;
use crate::evaluation::{Counters, Evaluator};
use crate::options::{OptionMap, OptionReader, OptionSpec};
use crate::problem::{Blocks, Jacobian, LinearModelSource, Merit, Vector};
use crate::record::{RunRecord, Termination, TerminationStatus};
use std::time::Instant;

/// Everything the registry's back ends may ask of a problem. The robot calibration
/// problem implements all of it; test problems call back ends' own functions.
pub trait Solvable: Jacobian + Merit + Blocks + LinearModelSource {}
impl<P: Jacobian + Merit + Blocks + LinearModelSource> Solvable for P {}

/// The inputs of one solve.
pub struct RunContext<'a, P> {
    /// Counting access to the problem.
    pub evaluator: Evaluator<'a, P>,
    /// Start point.
    pub x0: Vector,
    /// Seed of the run's random generator (`ChaCha8Rng::seed_from_u64`).
    pub seed: u64,
}

/// One interchangeable back end.
pub trait Backend {
    /// Name on the command line (`--solver NAME`).
    const NAME: &'static str;
    /// One line for `mrrcal solvers`.
    const SUMMARY: &'static str;
    /// Typed, validated options.
    type Options;
    /// Read and validate the options (all checks that need no problem).
    fn read_options(reader: &mut OptionReader) -> Result<Self::Options, SolverError>;
    /// Solve. Set-up problems are `Err`; every numerical outcome is a termination status.
    fn solve<P: Solvable>(
        context: &RunContext<P>,
        options: &Self::Options,
    ) -> Result<SolverOutcome, SolverError>;
}

pub use crate::record::SolverOutcome;

/// Read and validate `given` for back end `B`; returns the typed options and the
/// options as used (defaults filled in).
pub fn read_options<B: Backend>(given: &OptionMap) -> Result<(B::Options, OptionMap), SolverError> {
    let mut reader = OptionReader::new(B::NAME, given);
    let options = B::read_options(&mut reader)?;
    Ok((options, reader.finish()?))
}

/// The options of back end `B` with their defaults.
pub fn option_specs<B: Backend>() -> Vec<OptionSpec> {
    let empty = OptionMap::new();
    let mut reader = OptionReader::new(B::NAME, &empty);
    // Defaults are valid by construction; an error here is a bug in the back end's
    // defaults, and is reported in the listing rather than hidden.
    let _ = B::read_options(&mut reader);
    reader.specs().to_vec()
}

/// Run back end `B` on `problem` from `x0`: validate options, solve, and assemble
/// the run record with framework-computed costs.
pub fn run_backend<B: Backend, P: Solvable>(
    given: &OptionMap,
    problem: &P,
    x0: &Vector,
    seed: u64,
) -> Result<RunRecord, SolverError> {
    let (options, options_used) = read_options::<B>(given)?;
    if x0.len() != problem.num_params() {
        return Err(SolverError::Setup {
            solver: B::NAME.into(),
            reason: format!(
                "start point has {} entries, the problem has {} parameters",
                x0.len(),
                problem.num_params()
            ),
        });
    }
    if problem.num_params() == 0 {
        return Err(SolverError::Setup {
            solver: B::NAME.into(),
            reason: "the problem has no free parameters".into(),
        });
    }
    // A non-finite start is no point to start from: the start cost is not a number,
    // so no outcome could be compared with it (population back ends would ignore it
    // and report convergence from a NaN start cost).
    if let Some((value, p)) = x0.iter().zip(problem.parameters()).find(|(v, _)| !v.is_finite()) {
        return Err(SolverError::Setup {
            solver: B::NAME.into(),
            reason: format!("start value {value} of parameter {} is not finite", p.name),
        });
    }
    let counters = Counters::default();
    let context = RunContext {
        evaluator: Evaluator::new(problem, &counters),
        x0: x0.clone(),
        seed,
    };
    let initial_cost = context
        .evaluator
        .uncounted_cost(x0)
        .map_err(|source| SolverError::Problem {
            solver: B::NAME.into(),
            source,
        })?;
    let started = Instant::now();
    let outcome = B::solve(&context, &options)?;
    let solve_seconds = started.elapsed().as_secs_f64();
    let final_cost = context.evaluator.uncounted_cost(&outcome.x).unwrap_or(f64::NAN);
    let termination = if final_cost.is_finite() {
        outcome.termination
    } else {
        Termination::new(
            TerminationStatus::Diverged,
            format!(
                "final cost is not finite ({final_cost}); back end said: {}",
                outcome.termination.message
            ),
        )
    };
    Ok(RunRecord {
        solver: B::NAME.into(),
        options_given: given.clone(),
        options_used,
        seed,
        termination,
        iterations: outcome.iterations,
        residual_evaluations: counters.residual_evaluations(),
        jacobian_evaluations: counters.jacobian_evaluations(),
        initial_cost,
        final_cost,
        parameter_names: problem.parameters().into_iter().map(|p| p.name).collect(),
        parameters: outcome.x.iter().copied().collect(),
        history: context.evaluator.take_history(),
        phases: outcome.phases,
        diagnostics: outcome.diagnostics,
        notes: outcome.notes,
        solve_seconds,
    })
}

#[cfg(test)]
mod tests {
    use crate::problem::{JacobianModel, LinearConfig, LinearModelSource};
    use crate::options::OptionMap;
    use crate::problem::{Blocks, Jacobian, Matrix, Merit, ProblemError, Residuals, Vector};
    use crate::{error::SolverError, record::TerminationStatus, registry};

    /// r(x) = x − 1: one parameter, minimum 0 at x = 1.
    struct Shift;

    impl Residuals for Shift {
        fn num_params(&self) -> usize {
            1
        }
        fn num_residuals(&self) -> usize {
            1
        }
        fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError> {
            Ok(x.add_scalar(-1.0))
        }
    }

    impl Jacobian for Shift {
        fn jacobian(&self, _: &Vector) -> Result<Matrix, ProblemError> {
            Ok(Matrix::from_element(1, 1, 1.0))
        }
    }

    impl Merit for Shift {
        fn merit(&self, x: &Vector) -> Result<f64, ProblemError> {
            Ok(self.residuals(x)?.amax())
        }
    }

    impl Blocks for Shift {
        fn num_blocks(&self) -> usize {
            1
        }
        fn restrict(&self, _: &[usize]) -> Self {
            Shift
        }
    }

    impl LinearModelSource for Shift {
        type Model<'a> = JacobianModel<'a, Shift>;
        fn linear_model<'a>(&'a self, x0: &Vector, _: LinearConfig) -> Result<Self::Model<'a>, ProblemError> {
            Ok(JacobianModel::new(self, x0))
        }
    }

    /// A NaN or infinite start is a setup error for every back end: before, `pso`
    /// panicked in argmin (sampling the empty range between NaN and 0) and `ga-lm`
    /// reported `converged` from a start cost of NaN, its GA having ignored x₀.
    #[test]
    fn every_back_end_refuses_a_start_that_is_not_finite() {
        for name in registry::SOLVER_NAMES {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                match registry::run(name, &OptionMap::new(), &Shift, &Vector::from_element(1, bad), 1) {
                    Err(SolverError::Setup { reason, .. }) => {
                        assert_eq!(reason, format!("start value {bad} of parameter x0 is not finite"))
                    }
                    other => panic!("{name} from {bad}: {other:?}"),
                }
            }
        }
        // A finite start still runs.
        let record = registry::run("lm", &OptionMap::new(), &Shift, &Vector::zeros(1), 1).unwrap();
        assert_eq!(record.termination.status, TerminationStatus::Converged);
        assert!((record.parameters[0] - 1.0).abs() < 1e-12);
    }
}
