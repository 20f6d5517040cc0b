//! Gaussian mutation with shrinking spread (§5.2.3; MATLAB `mutationgaussian`),
//! children reflected back into the bounds.

use crate::bounds::Bounds;
use crate::problem::Vector;
use rand::Rng;
use rand_distr::StandardNormal;

/// σ of generation `generation` of `generations`, as a fraction of each bound
/// range: `scale·(1 − shrink·k/G)` (MATLAB `mutationgaussian`).
pub fn spread(scale: f64, shrink: f64, generation: usize, generations: usize) -> f64 {
    scale * (1.0 - shrink * generation as f64 / generations as f64)
}

/// `parent + fraction·(upper − lower)∘z`, z ~ N(0, I), each gene reflected into its bounds.
pub fn gaussian<R: Rng>(parent: &Vector, fraction: f64, bounds: &Bounds, rng: &mut R) -> Vector {
    Vector::from_iterator(
        parent.len(),
        (0..parent.len())
            .map(|i| {
                let (lower, upper) = (bounds.lower[i], bounds.upper[i]);
                let z: f64 = rng.sample(StandardNormal);
                reflect(parent[i] + fraction * (upper - lower) * z, lower, upper)
            })
            .collect::<Vec<_>>(),
    )
}

/// `value` folded into `[lower, upper]` by mirroring at the bounds (as often as
/// needed). Reflection, unlike clamping, piles no probability mass on the bounds.
pub fn reflect(value: f64, lower: f64, upper: f64) -> f64 {
    let width = upper - lower;
    if width <= 0.0 {
        return lower;
    }
    let t = (value - lower).rem_euclid(2.0 * width);
    let folded = if t > width { 2.0 * width - t } else { t };
    (lower + folded).clamp(lower, upper)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_mirrors_at_the_bounds() {
        assert_eq!(reflect(0.5, 0.0, 1.0), 0.5);
        assert!((reflect(1.25, 0.0, 1.0) - 0.75).abs() < 1e-15);
        assert!((reflect(-0.25, 0.0, 1.0) - 0.25).abs() < 1e-15);
        assert!((reflect(2.25, 0.0, 1.0) - 0.25).abs() < 1e-15);
        assert_eq!(reflect(3.0, 2.0, 2.0), 2.0);
    }

    #[test]
    fn spread_shrinks_linearly_to_zero_at_the_budget() {
        assert_eq!(spread(1.0, 1.0, 0, 100), 1.0);
        assert!((spread(0.5, 1.0, 50, 100) - 0.25).abs() < 1e-15);
        assert_eq!(spread(1.0, 1.0, 100, 100), 0.0);
        assert_eq!(spread(1.0, 0.0, 70, 100), 1.0);
    }
}
