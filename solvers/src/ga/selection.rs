//! Fitness scaling and parent selection (§5.2.3; MATLAB `fitscalingrank`,
//! `selectionstochunif`, `selectiontournament`).

use super::Selection;
use rand::seq::SliceRandom;
use rand::Rng;

/// Rank fitness scaling (MATLAB `fitscalingrank`): the individual of rank `i` (1 = best)
/// has expectation ∝ 1/√i, scaled so that the expectations sum to `parents`.
/// Returned in rank order.
pub fn rank_expectations(individuals: usize, parents: usize) -> Vec<f64> {
    let raw: Vec<f64> = (1..=individuals).map(|rank| 1.0 / (rank as f64).sqrt()).collect();
    let total: f64 = raw.iter().sum();
    raw.iter().map(|e| e * parents as f64 / total).collect()
}

/// Stochastic universal sampling (Baker 1987; MATLAB `selectionstochunif`): the
/// expectations are laid end to end on a line, which is stepped through in
/// `parents` equal steps from one uniform random offset. Returns rank positions.
pub fn stochastic_uniform<R: Rng>(expectations: &[f64], parents: usize, rng: &mut R) -> Vec<usize> {
    let total: f64 = expectations.iter().sum();
    let step = total / parents as f64;
    let mut position = rng.random::<f64>() * step;
    let mut cumulative = expectations[0];
    let mut slot = 0;
    let mut chosen = Vec::with_capacity(parents);
    for _ in 0..parents {
        // The last slot absorbs rounding of the cumulative sum.
        while position >= cumulative && slot + 1 < expectations.len() {
            slot += 1;
            cumulative += expectations[slot];
        }
        chosen.push(slot);
        position += step;
    }
    chosen
}

/// Tournament selection (MATLAB `selectiontournament`): each parent is the
/// best-ranked of `size` rank positions drawn uniformly with replacement.
pub fn tournament<R: Rng>(individuals: usize, size: usize, parents: usize, rng: &mut R) -> Vec<usize> {
    (0..parents)
        .map(|_| {
            (0..size)
                .map(|_| rng.random_range(0..individuals))
                .min()
                .unwrap_or(0)
        })
        .collect()
}

/// `parents` parents, as indices into the subpopulation, from `order` (indices
/// best first), shuffled so that crossover pairs and mutants are well mixed
/// (MATLAB `stepGA` shuffles the selected parents the same way).
pub fn select<R: Rng>(selection: Selection, order: &[usize], parents: usize, rng: &mut R) -> Vec<usize> {
    let positions = match selection {
        Selection::StochasticUniform => {
            stochastic_uniform(&rank_expectations(order.len(), parents), parents, rng)
        }
        Selection::Tournament { size } => tournament(order.len(), size, parents, rng),
    };
    let mut chosen: Vec<usize> = positions.into_iter().map(|p| order[p]).collect();
    chosen.shuffle(rng);
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn rank_expectations_follow_inverse_square_root_and_sum_to_parents() {
        let e = rank_expectations(4, 10);
        assert!((e.iter().sum::<f64>() - 10.0).abs() < 1e-12);
        assert!((e[0] / e[3] - 2.0).abs() < 1e-12, "rank 1 vs rank 4: sqrt(4) = 2");
    }

    #[test]
    fn stochastic_uniform_gives_each_slot_its_expectation_rounded() {
        // Expectations 3, 1, 0.5, 0.5 for 5 parents: slot 0 is chosen 3 times, slot 1 once,
        // and one of slots 2, 3 once, whatever the offset.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..20 {
            let chosen = stochastic_uniform(&[3.0, 1.0, 0.5, 0.5], 5, &mut rng);
            let count = |s| chosen.iter().filter(|&&c| c == s).count();
            assert_eq!((count(0), count(1), count(2) + count(3)), (3, 1, 1), "{chosen:?}");
        }
    }

    #[test]
    fn tournament_of_the_whole_population_favours_the_best() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let chosen = tournament(10, 10, 200, &mut rng);
        let best = chosen.iter().filter(|&&c| c == 0).count();
        // P(rank 0 wins a 10-draw tournament of 10) = 1 - 0.9^10 ≈ 0.65.
        assert!((100..170).contains(&best), "{best}");
    }
}
