//! What a back end is, and the one driver that runs any of them.
//!
//! A back end is a folder under `solvers/src/` with a type implementing [`Backend`]:
//! a name, a typed options struct read (and validated) from `name=value` strings,
//! and a `solve` that gets a counting [`Evaluator`] and returns a [`SolverOutcome`].
//! [`run_backend`] turns that into the common [`RunRecord`], computing initial and
//! final cost itself and timing the solve.

use crate::bounds::{Bounds, BoxOverride};
use crate::error::SolverError;
use crate::evaluation::{Counters, Evaluator};
use crate::options::{OptionMap, OptionReader, OptionSpec};
use crate::problem::{Blocks, Jacobian, LinearModelSource, Merit, Residuals, Vector};
use crate::record::{RunRecord, Termination, TerminationStatus};
use std::time::Instant;

/// Everything the back ends of the by-name [`crate::registry`] ask of a problem, for
/// dispatch by name only; each back end asks for its own part ([`Solve`]'s bounds).
pub trait Solvable: Jacobian + Merit + Blocks + LinearModelSource {}
impl<P: Jacobian + Merit + Blocks + LinearModelSource> Solvable for P {}

/// Where a run starts: the start point, the search box of the problem set-up (the
/// user's box or the model preset's; `None` for [`Bounds::default_around`] the start)
/// and the seed of the run's random generator (`ChaCha8Rng::seed_from_u64`).
#[derive(Debug, Clone, Copy)]
pub struct Start<'a> {
    /// Start point.
    pub x0: &'a Vector,
    /// Search box of the set-up, if it gives one.
    pub bounds: Option<&'a Bounds>,
    /// Seed of the run.
    pub seed: u64,
}

impl<'a> Start<'a> {
    /// From `x0` with seed `seed`, in the default box.
    pub fn new(x0: &'a Vector, seed: u64) -> Self {
        Start {
            x0,
            bounds: None,
            seed,
        }
    }

    /// The same start in the set-up's box `bounds`.
    pub fn within(self, bounds: &'a Bounds) -> Self {
        Start {
            bounds: Some(bounds),
            ..self
        }
    }
}

/// The inputs of one solve.
pub struct RunContext<'a, P> {
    /// Counting access to the problem (it refuses evaluations after `max-seconds`).
    pub evaluator: Evaluator<'a, P>,
    /// Start point.
    pub x0: Vector,
    /// The search box: the set-up's (or the default), with the back end's `lower`,
    /// `upper`, `group-bounds` options applied. Only bounded back ends use it.
    pub bounds: Bounds,
    /// Seed of the run's random generator (`ChaCha8Rng::seed_from_u64`).
    pub seed: u64,
}

/// One interchangeable back end: its name, summary and options. What it solves is
/// [`Solve`], implemented for exactly the problems that have what it uses.
pub trait Backend {
    /// Name on the command line (`--solver NAME`).
    const NAME: &'static str;
    /// One line for `mrrcal solvers`.
    const SUMMARY: &'static str;
    /// `Some(prefix)` when the back end keeps its search in the box: it then reads the
    /// box overrides `lower`, `upper`, `group-bounds` under `prefix` (`ga-lm`: `ga.`)
    /// and its result is checked against the box (status `at-bound`). `None`: the
    /// back end is unbounded, and a box given by the set-up is ignored with a note.
    const BOX_OPTIONS: Option<&'static str> = None;
    /// Typed, validated options.
    type Options;
    /// Read and validate the options (all checks that need no problem): the only
    /// place they are checked.
    fn read_options(reader: &mut OptionReader) -> Result<Self::Options, SolverError>;
}

/// Back end `Self` solving problems of type `P`.
pub trait Solve<P>: Backend {
    /// Solve. Set-up problems are `Err`; every numerical outcome is a termination status.
    fn solve(context: &RunContext<P>, options: &Self::Options) -> Result<SolverOutcome, SolverError>;
}

pub use crate::record::SolverOutcome;

/// The options the framework reads for every back end: the time budget, and for
/// bounded back ends the box overrides.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CommonOptions {
    /// Wall-time budget of the run in seconds (option `max-seconds`); 0 for none.
    pub max_seconds: f64,
    /// Box overrides of a bounded back end (options `lower`, `upper`, `group-bounds`).
    pub bounds: BoxOverride,
}

/// Largest `max-seconds` (about 31 years; beyond it the budget means nothing).
pub const MAX_SECONDS: f64 = 1e9;

impl CommonOptions {
    fn read<B: Backend>(reader: &mut OptionReader) -> Result<Self, SolverError> {
        let max_seconds = reader.f64_in(
            "max-seconds",
            0.0,
            0.0,
            MAX_SECONDS,
            "wall-time budget in seconds, 0 = none (a budget makes results machine-dependent)",
        )?;
        let bounds = match B::BOX_OPTIONS {
            Some(prefix) => reader.with_prefix(prefix, BoxOverride::read)?,
            None => BoxOverride::default(),
        };
        Ok(CommonOptions { max_seconds, bounds })
    }
}

/// Read and validate `given` for back end `B`: its own options and the
/// [`CommonOptions`]; returns them and the options as used (defaults filled in).
/// The only place options are checked.
pub fn read_run_options<B: Backend>(
    given: &OptionMap,
) -> Result<(B::Options, CommonOptions, OptionMap), SolverError> {
    let mut reader = OptionReader::new(B::NAME, given);
    let options = B::read_options(&mut reader)?;
    let common = CommonOptions::read::<B>(&mut reader)?;
    Ok((options, common, reader.finish()?))
}

/// [`read_run_options`] without the common options: the back end's typed options
/// and the options as used.
pub fn read_options<B: Backend>(given: &OptionMap) -> Result<(B::Options, OptionMap), SolverError> {
    read_run_options::<B>(given).map(|(options, _, used)| (options, used))
}

/// The options of back end `B` with their defaults.
pub fn option_specs<B: Backend>() -> Vec<OptionSpec> {
    let empty = OptionMap::new();
    let mut reader = OptionReader::new(B::NAME, &empty);
    // Defaults are valid by construction; an error here is a bug in the back end's
    // defaults, and is reported in the listing rather than hidden.
    let _ = B::read_options(&mut reader).and_then(|_| CommonOptions::read::<B>(&mut reader));
    reader.specs().to_vec()
}

/// Relative distance, in box widths, within which a parameter counts as on its bound.
pub const AT_BOUND_TOLERANCE: f64 = 1e-12;

/// Names of the parameters of `x` on a bound of `bounds` (within
/// [`AT_BOUND_TOLERANCE`] of the box width; fixed ones, lower = upper, excepted),
/// each with its side.
pub fn parameters_at_bound(x: &Vector, bounds: &Bounds, names: &[String]) -> Vec<String> {
    (0..x.len())
        .filter_map(|i| {
            let (lo, hi) = (bounds.lower[i], bounds.upper[i]);
            let tolerance = AT_BOUND_TOLERANCE * (hi - lo);
            let side = if hi <= lo {
                return None;
            } else if x[i] - lo <= tolerance {
                "lower"
            } else if hi - x[i] <= tolerance {
                "upper"
            } else {
                return None;
            };
            Some(format!("{} ({side})", names[i]))
        })
        .collect()
}

fn setup_error(solver: &str, reason: String) -> SolverError {
    SolverError::Setup {
        solver: solver.into(),
        reason,
    }
}

/// Run back end `B` on `problem` from `start`: validate options, solve, and
/// assemble the run record with framework-computed costs. The final status is
/// decided here for every back end: `diverged` when the final cost is not finite,
/// `budget-exhausted` when `max-seconds` ran out, `at-bound` (instead of
/// `converged`) when a bounded back end's result lies on the box.
pub fn run_backend<B: Solve<P>, P: Residuals>(
    given: &OptionMap,
    problem: &P,
    start: Start,
) -> Result<RunRecord, SolverError> {
    let (options, common, options_used) = read_run_options::<B>(given)?;
    let x0 = start.x0;
    let n = problem.num_params();
    if x0.len() != n {
        return Err(setup_error(
            B::NAME,
            format!(
                "start point has {} entries, the problem has {n} parameters",
                x0.len()
            ),
        ));
    }
    if n == 0 {
        return Err(setup_error(B::NAME, "the problem has no free parameters".into()));
    }
    let parameters = problem.parameters();
    // A non-finite start is no point to start from: the start cost is not a number,
    // so no outcome could be compared with it (population back ends would ignore it
    // and report convergence from a NaN start cost).
    if let Some((value, p)) = x0.iter().zip(&parameters).find(|(v, _)| !v.is_finite()) {
        return Err(setup_error(
            B::NAME,
            format!("start value {value} of parameter {} is not finite", p.name),
        ));
    }
    let bounds = match start.bounds {
        Some(given) => given.clone(),
        None => Bounds::default_around(x0, &parameters),
    };
    let bounds = common
        .bounds
        .apply(bounds, &parameters)
        .map_err(|reason| setup_error(B::NAME, format!("bounds: {reason}")))?;
    let counters = Counters::with_time_limit(common.max_seconds);
    let context = RunContext {
        evaluator: Evaluator::new(problem, &counters),
        x0: x0.clone(),
        bounds,
        seed: start.seed,
    };
    let initial_cost = context
        .evaluator
        .uncounted_cost(x0)
        .map_err(|source| SolverError::Problem {
            solver: B::NAME.into(),
            source,
        })?;
    let started = Instant::now();
    let outcome = match B::solve(&context, &options) {
        // The budget ran out before the back end's first evaluation: the start stands.
        Err(SolverError::Problem { .. }) if counters.timed_out() => SolverOutcome::new(
            x0.clone(),
            Termination::new(
                TerminationStatus::BudgetExhausted,
                "no evaluation within the time limit",
            ),
            0,
        ),
        other => other?,
    };
    let solve_seconds = started.elapsed().as_secs_f64();
    let final_cost = context.evaluator.uncounted_cost(&outcome.x).unwrap_or(f64::NAN);
    let names: Vec<String> = parameters.into_iter().map(|p| p.name).collect();
    let mut notes = outcome.notes;
    let said = &outcome.termination.message;
    let termination = if !final_cost.is_finite() {
        Termination::new(
            TerminationStatus::Diverged,
            format!("final cost is not finite ({final_cost}); back end said: {said}"),
        )
    } else if counters.timed_out() {
        Termination::new(
            TerminationStatus::BudgetExhausted,
            format!(
                "time limit max-seconds = {} s reached; back end said: {said}",
                common.max_seconds
            ),
        )
    } else if B::BOX_OPTIONS.is_none() {
        if start.bounds.is_some() {
            notes.push(format!("bounds ignored: {} does not bound its search", B::NAME));
        }
        outcome.termination
    } else {
        let at_bound = parameters_at_bound(&outcome.x, &context.bounds, &names);
        if outcome.termination.status == TerminationStatus::Converged && !at_bound.is_empty() {
            Termination::new(
                TerminationStatus::AtBound,
                format!(
                    "parameters on a bound: {}; back end said: {said}",
                    at_bound.join(", ")
                ),
            )
        } else {
            outcome.termination
        }
    };
    Ok(RunRecord {
        solver: B::NAME.into(),
        options_given: given.clone(),
        options_used,
        seed: start.seed,
        termination,
        iterations: outcome.iterations,
        residual_evaluations: counters.residual_evaluations(),
        jacobian_evaluations: counters.jacobian_evaluations(),
        initial_cost,
        final_cost,
        parameter_names: names,
        parameters: outcome.x.iter().copied().collect(),
        history: context.evaluator.take_history(),
        phases: outcome.phases,
        diagnostics: outcome.diagnostics,
        notes,
        solve_seconds,
    })
}

#[cfg(test)]
mod tests {
    use crate::options::OptionMap;
    use crate::problem::{Blocks, Jacobian, Matrix, Merit, ProblemError, Residuals, Vector};
    use crate::problem::{JacobianModel, LinearConfig, LinearModelSource};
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

    /// Every back end stops on the common time budget, whatever it was doing: a
    /// budget that is spent at once leaves the start point, `budget-exhausted`.
    #[test]
    fn every_back_end_keeps_the_time_budget() {
        let given: OptionMap = [("max-seconds".to_string(), "1e-9".to_string())].into();
        for name in registry::SOLVER_NAMES {
            let record = registry::run(name, &given, &Shift, &Vector::zeros(1), 1).unwrap();
            assert_eq!(
                record.termination.status,
                TerminationStatus::BudgetExhausted,
                "{name}"
            );
            assert!(
                record
                    .termination
                    .message
                    .starts_with("time limit max-seconds = 0.000000001 s reached"),
                "{name}: {}",
                record.termination.message
            );
        }
        // A budget that is not spent changes nothing.
        let ample: OptionMap = [("max-seconds".to_string(), "100".to_string())].into();
        let record = registry::run("lm", &ample, &Shift, &Vector::zeros(1), 1).unwrap();
        assert_eq!(record.termination.status, TerminationStatus::Converged);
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
