//! Crossover: two parents make one child (§5.2.3; MATLAB `crossoverscattered`,
//! `crossoverarithmetic`). Both keep children inside the box of their parents.

use super::Crossover;
use crate::problem::Vector;
use rand::Rng;

/// The child of `first` and `second` by operator `kind`:
/// scattered takes each gene from either parent with probability ½;
/// arithmetic is `α·first + (1 − α)·second` with one uniform α ∈ [0, 1).
pub fn cross<R: Rng>(kind: Crossover, first: &Vector, second: &Vector, rng: &mut R) -> Vector {
    match kind {
        Crossover::Scattered => Vector::from_iterator(
            first.len(),
            first
                .iter()
                .zip(second.iter())
                .map(|(a, b)| if rng.random_bool(0.5) { *a } else { *b })
                .collect::<Vec<_>>(),
        ),
        Crossover::Arithmetic => {
            let alpha = rng.random::<f64>();
            first * alpha + second * (1.0 - alpha)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn children_take_genes_from_or_between_their_parents() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let a = Vector::from_vec(vec![0.0, 1.0, 2.0, 3.0]);
        let b = Vector::from_vec(vec![10.0, 11.0, 12.0, 13.0]);
        let child = cross(Crossover::Scattered, &a, &b, &mut rng);
        for i in 0..4 {
            assert!(child[i] == a[i] || child[i] == b[i]);
        }
        let child = cross(Crossover::Arithmetic, &a, &b, &mut rng);
        let alpha = (b[0] - child[0]) / 10.0;
        for i in 0..4 {
            assert!((child[i] - (alpha * a[i] + (1.0 - alpha) * b[i])).abs() < 1e-12);
        }
    }
}
