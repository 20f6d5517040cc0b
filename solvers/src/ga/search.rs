//! Loop 1 of Fig. 5.2: one GA run (Fig. 5.1, §5.2), as MATLAB's `ga` does it.
//!
//! Each generation, in every subpopulation: rank the individuals (non-finite
//! objectives worst), keep the `elite` best, select parents on rank-scaled fitness,
//! make `round(crossover-fraction·(population − elite))` children by crossover and the
//! rest by Gaussian mutation, evaluate the children in parallel; every
//! `migration-interval` generations migrate between subpopulations.

use super::population::{self, rank_key, ranking, FailureLog};
use super::{crossover, migration, mutation, selection, Ga, Options};
use crate::backend::Backend;
use crate::bounds::Bounds;
use crate::error::SolverError;
use crate::evaluation::{Evaluator, Objective};
use crate::problem::{Residuals, Vector};
use crate::record::{SolverOutcome, Termination, TerminationStatus};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The best individual found so far.
struct Best {
    x: Vector,
    score: f64,
}

impl Best {
    /// The best of `individuals`.
    fn of(individuals: &[Vector], scores: &[f64]) -> Best {
        let i = ranking(scores)[0];
        Best {
            x: individuals[i].clone(),
            score: scores[i],
        }
    }

    /// Take the best of `individuals` if it ranks better; returns whether the
    /// improvement exceeds `tolerance·|best|` (any improvement on a non-finite best).
    fn update(&mut self, individuals: &[Vector], scores: &[f64], tolerance: f64) -> bool {
        let candidate = Best::of(individuals, scores);
        let (old, new) = (rank_key(self.score), rank_key(candidate.score));
        if new >= old {
            return false;
        }
        let significant = !old.is_finite() || old - new > tolerance * old.abs();
        *self = candidate;
        significant
    }
}

fn setup_error(reason: String) -> SolverError {
    SolverError::Setup {
        solver: Ga::NAME.into(),
        reason,
    }
}

/// Check bounds and seeds against the problem and the population size.
fn check_setup(
    num_params: usize,
    bounds: &Bounds,
    seeds: &[Vector],
    population: usize,
) -> Result<(), SolverError> {
    if bounds.lower.len() != num_params || bounds.upper.len() != num_params {
        return Err(setup_error(format!(
            "bounds have {} lower and {} upper entries, the problem has {num_params} parameters",
            bounds.lower.len(),
            bounds.upper.len()
        )));
    }
    bounds.validate().map_err(setup_error)?;
    if seeds.len() > population {
        return Err(setup_error(format!(
            "{} seed individuals for a population of {population}",
            seeds.len()
        )));
    }
    for (i, seed) in seeds.iter().enumerate() {
        if seed.len() != num_params || !bounds.contains(seed) {
            return Err(setup_error(format!(
                "seed individual {i} ({} entries) is not a point of the box",
                seed.len()
            )));
        }
    }
    Ok(())
}

/// The next generation of `individuals` (subpopulations of `options.population`
/// in a row) with its scores; elite scores are kept, children evaluated.
fn next_generation(
    individuals: &[Vector],
    scores: &[f64],
    generation: usize,
    context: (&Objective, &Bounds, &Options),
    rng: &mut ChaCha8Rng,
    failures: &mut FailureLog,
) -> (Vec<Vector>, Vec<f64>) {
    let (objective, bounds, options) = context;
    let size = options.population;
    let elite = options.elite;
    let crossover_children = (options.crossover_fraction * (size - elite) as f64).round() as usize;
    let mutation_children = size - elite - crossover_children;
    let parents = 2 * crossover_children + mutation_children;
    let spread = mutation::spread(
        options.mutation_scale,
        options.mutation_shrink,
        generation,
        options.generations,
    );
    let mut groups = Vec::with_capacity(options.subpopulations);
    for start in (0..individuals.len()).step_by(size) {
        let members = &individuals[start..start + size];
        let order = ranking(&scores[start..start + size]);
        let elites: Vec<(Vector, f64)> = order[..elite]
            .iter()
            .map(|&i| (members[i].clone(), scores[start + i]))
            .collect();
        let chosen = selection::select(options.selection, &order, parents, rng);
        let (pairs, mutants) = chosen.split_at(2 * crossover_children);
        let mut children: Vec<Vector> = pairs
            .chunks_exact(2)
            .map(|pair| crossover::cross(options.crossover, &members[pair[0]], &members[pair[1]], rng))
            .collect();
        children.extend(
            mutants
                .iter()
                .map(|&i| mutation::gaussian(&members[i], spread, bounds, rng)),
        );
        groups.push((elites, children));
    }
    let all_children: Vec<Vector> = groups.iter().flat_map(|(_, c)| c.iter().cloned()).collect();
    let mut child_scores = population::evaluate(objective, &all_children, failures).into_iter();
    let mut next = Vec::with_capacity(individuals.len());
    let mut next_scores = Vec::with_capacity(individuals.len());
    for (elites, children) in groups {
        for (x, score) in elites {
            next.push(x);
            next_scores.push(score);
        }
        for x in children {
            next.push(x);
            next_scores.push(child_scores.next().unwrap_or(f64::NAN));
        }
    }
    (next, next_scores)
}

/// Mean of the finite scores, if any.
fn finite_mean(scores: &[f64]) -> Option<f64> {
    let finite: Vec<f64> = scores.iter().copied().filter(|s| s.is_finite()).collect();
    (!finite.is_empty()).then(|| finite.iter().sum::<f64>() / finite.len() as f64)
}

/// One GA run (loop 1 of Fig. 5.2) minimising `objective` in `bounds`, from an
/// initial population holding `seeds` (spread over the subpopulations) and
/// uniform individuals, with every random draw from `ChaCha8Rng::seed_from_u64(seed)`.
///
/// Uses the search fields of `options` (`population` … `function_tolerance`; valid,
/// as [`Options::read`] checks them). One
/// history record per generation (0 = the initial population) at the best individual
/// so far, with `best-fitness` and `mean-fitness` (mean over finite objectives) —
/// the data of the thesis's Fig. 6.9. Ends, checked in this order each generation:
/// Diverged when no individual has a finite objective; Converged when the best is
/// ≤ `fitness-limit`; BudgetExhausted after `generations` or when the run's time
/// budget is spent; Stalled after
/// `stall-generations` generations in which the best never improved by more than
/// `function-tolerance·|best|`. The result is the best individual found.
pub fn minimize<P: Residuals>(
    evaluator: &Evaluator<P>,
    objective: &Objective,
    bounds: &Bounds,
    seeds: &[Vector],
    options: &Options,
    seed: u64,
) -> Result<SolverOutcome, SolverError> {
    let total = options.population * options.subpopulations;
    check_setup(evaluator.num_params(), bounds, seeds, total)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut failures = FailureLog::default();
    let mut individuals = population::initial(
        bounds,
        seeds,
        options.population,
        options.subpopulations,
        &mut rng,
    );
    let mut scores = population::evaluate(objective, &individuals, &mut failures);
    let mut best = Best::of(&individuals, &scores);
    let migrants = (options.migration_fraction * options.population as f64).round() as usize;
    let mut stalled_for = 0;
    let mut generation = 0;
    let termination = loop {
        let mut extra = Vec::with_capacity(2);
        if best.score.is_finite() {
            extra.push(("best-fitness", best.score));
        }
        if let Some(mean) = finite_mean(&scores) {
            extra.push(("mean-fitness", mean));
        }
        evaluator.record_iteration(generation, &best.x, &extra);
        if !best.score.is_finite() {
            let cause = failures
                .first
                .as_ref()
                .map(|e| format!("; first evaluation error: {e}"))
                .unwrap_or_default();
            break Termination::new(
                TerminationStatus::Diverged,
                format!(
                    "no individual of the {total} has a finite objective at generation {generation}{cause}"
                ),
            );
        }
        if best.score <= options.fitness_limit {
            break Termination::new(
                TerminationStatus::Converged,
                format!(
                    "best fitness {:e} <= fitness-limit {:e} at generation {generation}",
                    best.score, options.fitness_limit
                ),
            );
        }
        if generation >= options.generations {
            break Termination::new(
                TerminationStatus::BudgetExhausted,
                format!(
                    "generation budget {} used; best fitness {:e} > fitness-limit {:e}",
                    options.generations, best.score, options.fitness_limit
                ),
            );
        }
        if evaluator.out_of_time() {
            break Termination::new(
                TerminationStatus::BudgetExhausted,
                format!("time limit reached at generation {generation}"),
            );
        }
        if stalled_for >= options.stall_generations {
            break Termination::new(
                TerminationStatus::Stalled,
                format!(
                    "best fitness {:e} improved by no more than function-tolerance {:e} x |best| \
                     in the last {stalled_for} generations (generation {generation})",
                    best.score, options.function_tolerance
                ),
            );
        }
        (individuals, scores) = next_generation(
            &individuals,
            &scores,
            generation,
            (objective, bounds, options),
            &mut rng,
            &mut failures,
        );
        generation += 1;
        if options.subpopulations >= 2 && generation % options.migration_interval == 0 {
            migration::migrate(&mut individuals, &mut scores, options.population, migrants);
        }
        if best.update(&individuals, &scores, options.function_tolerance) {
            stalled_for = 0;
        } else {
            stalled_for += 1;
        }
    };
    let mut outcome = SolverOutcome::new(best.x, termination, generation);
    if best.score.is_finite() {
        outcome.diagnostics.insert("best-fitness".into(), best.score);
    }
    if failures.count > 0 {
        outcome
            .diagnostics
            .insert("failed-evaluations".into(), failures.count as f64);
        outcome.notes.push(format!(
            "{} objective evaluations failed and were ranked worst (first: {})",
            failures.count,
            failures.first.unwrap_or_default()
        ));
    }
    Ok(outcome)
}
