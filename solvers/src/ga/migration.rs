//! Migration between subpopulations (§5.2.3; MATLAB `MigrationDirection = forward`):
//! the best individuals of each subpopulation replace the worst of the next one, in a ring.

use super::population::ranking;
use crate::problem::Vector;

/// Migrate `count` individuals forward: for every subpopulation `s` (consecutive
/// blocks of `size` in `individuals`/`scores`), copies of its `count` best replace
/// the `count` worst of subpopulation `s + 1` (the last feeds the first). All
/// migrants are chosen before any is placed.
pub fn migrate(individuals: &mut [Vector], scores: &mut [f64], size: usize, count: usize) {
    let groups = individuals.len() / size;
    if groups < 2 || count == 0 {
        return;
    }
    let orders: Vec<Vec<usize>> = (0..groups)
        .map(|s| ranking(&scores[s * size..(s + 1) * size]))
        .collect();
    let migrants: Vec<Vec<(Vector, f64)>> = (0..groups)
        .map(|s| {
            orders[s][..count]
                .iter()
                .map(|&i| (individuals[s * size + i].clone(), scores[s * size + i]))
                .collect()
        })
        .collect();
    for (s, group) in migrants.into_iter().enumerate() {
        let target = (s + 1) % groups;
        let worst = orders[target].iter().rev();
        for ((x, score), &slot) in group.into_iter().zip(worst) {
            individuals[target * size + slot] = x;
            scores[target * size + slot] = score;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn best_of_each_subpopulation_replace_the_worst_of_the_next() {
        let mut xs: Vec<Vector> = (0..6).map(|i| Vector::from_element(1, i as f64)).collect();
        // Subpopulation 0: scores 3, 1, 2 (best: index 1); subpopulation 1: 9, 7, 8 (worst: index 0).
        let mut scores = vec![3.0, 1.0, 2.0, 9.0, 7.0, 8.0];
        migrate(&mut xs, &mut scores, 3, 1);
        assert_eq!(scores, vec![7.0, 1.0, 2.0, 1.0, 7.0, 8.0]);
        assert_eq!(xs[3][0], 1.0);
        assert_eq!(xs[0][0], 4.0);
    }
}
