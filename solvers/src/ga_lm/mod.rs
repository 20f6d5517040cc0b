//! Back end `ga-lm`: a short run of the thesis's GA (ch. 5) for a global start,
//! then Levenberg–Marquardt from the GA's result for the local precision the GA
//! lacks (the thesis notes GA's convergence "gradually becomes slow", §6.2).
//!
//! Options are the GA's under `ga.` and LM's under `lm.` (e.g. `ga.generations=100`,
//! `lm.ftol=1e-12`); the GA phase defaults to a shorter budget ([`Options::ga_defaults`]).
//! The box (the set-up's, with the overrides `ga.lower`, `ga.upper`,
//! `ga.group-bounds`) constrains the GA phase only; LM is unconstrained. The run record has one
//! [`PhaseSummary`] per phase; the history is the GA phase's followed by LM's (each
//! numbers its own iterations from 0; the evaluation counts in it are cumulative).

use crate::backend::{Backend, RunContext, Solve, SolverOutcome};
use crate::bounds::Bounds;
use crate::error::SolverError;
use crate::evaluation::{Counters, Evaluator};
use crate::options::OptionReader;
use crate::problem::{Blocks, Jacobian, LinearModelSource, Merit, Residuals, Vector};
use crate::record::{PhaseSummary, Termination};
use crate::{ga, lm};

/// Back end `ga-lm`.
pub struct GaLm;

/// Options of `ga-lm`: the GA phase's and the LM phase's.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// GA phase (options `ga.*`).
    pub ga: ga::Options,
    /// LM phase (options `lm.*`).
    pub lm: lm::Options,
}

impl Options {
    /// The GA phase's defaults: the GA's, with 100 generations instead of 1500 (a
    /// start for LM, not a final answer).
    pub fn ga_defaults() -> ga::Options {
        ga::Options {
            generations: 100,
            ..ga::Options::default()
        }
    }

    /// Read `ga.*` (defaults [`Options::ga_defaults`]) and `lm.*`.
    pub fn read(reader: &mut OptionReader) -> Result<Options, SolverError> {
        let ga = reader.with_prefix("ga.", |r| {
            ga::Options::read_with_defaults(r, &Self::ga_defaults())
        })?;
        let lm = reader.with_prefix("lm.", lm::Options::read)?;
        Ok(Options { ga, lm })
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            ga: Self::ga_defaults(),
            lm: lm::Options::default(),
        }
    }
}

/// The counts of one phase: differences of the shared counters.
fn phase<P: Residuals>(
    name: &str,
    evaluator: &Evaluator<P>,
    before: (usize, usize),
    outcome: &SolverOutcome,
) -> PhaseSummary {
    let after = counts(evaluator.counters());
    PhaseSummary {
        name: name.into(),
        iterations: outcome.iterations,
        residual_evaluations: after.0 - before.0,
        jacobian_evaluations: after.1 - before.1,
        final_cost: evaluator.uncounted_cost(&outcome.x).unwrap_or(f64::NAN),
        termination: outcome.termination.clone(),
    }
}

fn counts(counters: &Counters) -> (usize, usize) {
    (counters.residual_evaluations(), counters.jacobian_evaluations())
}

/// Prefix every diagnostic key with `phase.` and every note with `phase: `.
fn absorb(into: &mut SolverOutcome, phase: &str, from: SolverOutcome) {
    into.diagnostics.extend(
        from.diagnostics
            .into_iter()
            .map(|(k, v)| (format!("{phase}.{k}"), v)),
    );
    into.notes
        .extend(from.notes.into_iter().map(|n| format!("{phase}: {n}")));
}

/// GA phase ([`ga::monte_carlo::solve`]) from `x0`, then [`lm::minimize`] from its result.
pub fn solve<P: Jacobian + Merit + Blocks + LinearModelSource>(
    evaluator: &Evaluator<P>,
    x0: &Vector,
    bounds: &Bounds,
    options: &Options,
    seed: u64,
) -> Result<SolverOutcome, SolverError> {
    let start = counts(evaluator.counters());
    let global = ga::monte_carlo::solve(evaluator, x0, bounds, &options.ga, seed)?;
    let ga_phase = phase("ga", evaluator, start, &global);
    let middle = counts(evaluator.counters());
    let local = lm::minimize(evaluator, &global.x, &options.lm)?;
    let lm_phase = phase("lm", evaluator, middle, &local);
    let termination = Termination::new(
        local.termination.status,
        format!(
            "GA phase {} after {} generations ({}); LM phase: {}",
            global.termination.status.as_str(),
            global.iterations,
            global.termination.message,
            local.termination.message
        ),
    );
    let mut outcome = SolverOutcome::new(local.x.clone(), termination, global.iterations + local.iterations);
    absorb(&mut outcome, "ga", global);
    absorb(&mut outcome, "lm", local);
    outcome.phases = vec![ga_phase, lm_phase];
    Ok(outcome)
}

impl Backend for GaLm {
    const NAME: &'static str = "ga-lm";
    const BOX_OPTIONS: Option<&'static str> = Some("ga.");
    const SUMMARY: &'static str =
        "short GA run (ch. 5) for a global start, then Levenberg-Marquardt from its best (options ga.*, lm.*)";
    type Options = Options;

    fn read_options(reader: &mut OptionReader) -> Result<Options, SolverError> {
        Options::read(reader)
    }
}

impl<P: Jacobian + Merit + Blocks + LinearModelSource> Solve<P> for GaLm {
    fn solve(context: &RunContext<P>, options: &Options) -> Result<SolverOutcome, SolverError> {
        solve(
            &context.evaluator,
            &context.x0,
            &context.bounds,
            options,
            context.seed,
        )
    }
}
