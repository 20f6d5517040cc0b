//! The population: ranking, parallel fitness evaluation and the initial
//! population (§5.2.2).

use super::mutation;
use crate::bounds::Bounds;
use crate::evaluation::Objective;
use crate::problem::Vector;
use rand::Rng;
use rayon::prelude::*;

/// The value an objective is ranked by: non-finite values (NaN, ±∞, failed
/// evaluations) rank as +∞, i.e. worst.
pub fn rank_key(score: f64) -> f64 {
    if score.is_finite() {
        score
    } else {
        f64::INFINITY
    }
}

/// Indices of `scores`, best first by [`rank_key`]; ties keep index order.
pub fn ranking(scores: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| rank_key(scores[a]).total_cmp(&rank_key(scores[b])));
    order
}

/// Evaluations of the objective that failed (problem errors), kept for the report.
#[derive(Debug, Default)]
pub struct FailureLog {
    /// How many evaluations failed.
    pub count: usize,
    /// The first failure's message.
    pub first: Option<String>,
}

/// The objective at every individual, evaluated in parallel (rayon) into an
/// indexed vector, so that the result does not depend on the number of threads.
/// A failed evaluation scores NaN (ranked worst) and is logged.
pub fn evaluate(objective: &Objective, individuals: &[Vector], failures: &mut FailureLog) -> Vec<f64> {
    let results: Vec<_> = individuals.par_iter().map(objective).collect();
    results
        .into_iter()
        .map(|result| {
            result.unwrap_or_else(|error| {
                failures.count += 1;
                failures.first.get_or_insert_with(|| error.to_string());
                f64::NAN
            })
        })
        .collect()
}

/// A point drawn uniformly in the box.
pub fn uniform<R: Rng>(bounds: &Bounds, rng: &mut R) -> Vector {
    Vector::from_iterator(
        bounds.lower.len(),
        bounds
            .lower
            .iter()
            .zip(bounds.upper.iter())
            .map(|(lo, hi)| lo + (hi - lo) * rng.random::<f64>())
            .collect::<Vec<_>>(),
    )
}

/// The initial population of `subpopulations × size` individuals, subpopulation
/// after subpopulation: seed `i` goes to subpopulation `i mod subpopulations`
/// (so that every subpopulation gets its share), every other slot is uniform in
/// the box. `seeds.len()` must not exceed the population.
pub fn initial<R: Rng>(
    bounds: &Bounds,
    seeds: &[Vector],
    size: usize,
    subpopulations: usize,
    rng: &mut R,
) -> Vec<Vector> {
    let mut slots: Vec<Option<Vector>> = vec![None; size * subpopulations];
    for (i, seed) in seeds.iter().enumerate() {
        slots[(i % subpopulations) * size + i / subpopulations] = Some(seed.clone());
    }
    slots
        .into_iter()
        .map(|slot| slot.unwrap_or_else(|| uniform(bounds, rng)))
        .collect()
}

/// `count` individuals seeded from `center` (§5.2.2, the linear formulation's
/// result): `center` itself, then copies with Gaussian jitter of σ = `jitter`·(upper −
/// lower), reflected into the bounds (the mutation operator's perturbation).
pub fn jittered_copies<R: Rng>(
    center: &Vector,
    bounds: &Bounds,
    count: usize,
    jitter: f64,
    rng: &mut R,
) -> Vec<Vector> {
    (0..count)
        .map(|i| {
            if i == 0 {
                center.clone()
            } else {
                mutation::gaussian(center, jitter, bounds, rng)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn non_finite_scores_rank_last_and_ties_keep_order() {
        assert_eq!(
            ranking(&[2.0, f64::NAN, 1.0, f64::NEG_INFINITY, 1.0]),
            vec![2, 4, 0, 1, 3]
        );
    }

    #[test]
    fn seeds_are_spread_over_subpopulations_and_the_rest_is_in_the_box() {
        let bounds = Bounds {
            lower: Vector::from_vec(vec![-1.0, 0.0]),
            upper: Vector::from_vec(vec![1.0, 0.5]),
        };
        let seeds: Vec<Vector> = (0..3).map(|i| Vector::from_element(2, 0.1 * i as f64)).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let population = initial(&bounds, &seeds, 4, 2, &mut rng);
        assert_eq!(population.len(), 8);
        assert_eq!(
            (&population[0], &population[4], &population[1]),
            (&seeds[0], &seeds[1], &seeds[2])
        );
        assert!(population.iter().all(|x| bounds.contains(x)));
    }
}
