//! The comparison report's statistics and plot layout: the percentile bootstrap of
//! `mrrcal::compare::bootstrap` against hand-computed binomial quantiles, its
//! invariants (the interval holds the estimate, has zero width when all trials
//! agree, is reproducible from its seed), and the faceting of many solvers into
//! panels of `mrrcal::report::plots`.

use mrrcal::compare::bootstrap::{
    art, median_validation, percentile_interval, resamples, success_rate, TrialRun, CONFIDENCE, RESAMPLES,
};
use mrrcal::report::plots::{facets, MAX_SERIES};

fn run(success: bool, effort: usize, validation: f64) -> TrialRun {
    TrialRun {
        success,
        effort,
        validation,
    }
}

/// Four trials, three successes, each of effort 10. A resample's success count k is
/// Binomial(4, 3/4): P(k = 0) = 1/256 = 0.0039, P(k ≤ 1) = 13/256 = 0.0508, P(k = 4) =
/// 81/256 = 0.316. The 2.5 % quantile of the rate is therefore k = 1 (0.25) and the
/// 97.5 % one k = 4 (1.0); aRT = 40/k gives [10, 40] (∞ only at k = 0, below 2.5 %).
/// With 2000 resamples the empirical 2.5 % point lies within a few counts of 50 of
/// 2000, far from the 7.8 expected at k = 0 and the 101 at k ≤ 1.
#[test]
fn bootstrap_matches_the_binomial_by_hand() {
    let runs = [
        run(true, 10, 1.0),
        run(true, 10, 2.0),
        run(true, 10, 3.0),
        run(false, 10, 4.0),
    ];
    let draws = resamples(runs.len(), RESAMPLES, 7);
    let rate = percentile_interval(&runs, &draws, CONFIDENCE, success_rate);
    assert_eq!((rate.estimate, rate.lower, rate.upper), (0.75, 0.25, 1.0));
    let a = percentile_interval(&runs, &draws, CONFIDENCE, art);
    assert_eq!((a.estimate, a.lower, a.upper), (40.0 / 3.0, 10.0, 40.0));
    // The resampled counts follow the binomial: k = 4 in 31.6 % of the draws (σ ≈ 1 %).
    let all = draws.iter().filter(|d| d.iter().all(|&i| i < 3)).count() as f64 / RESAMPLES as f64;
    assert!((all - 81.0 / 256.0).abs() < 0.04, "{all}");
}

/// Median of five distinct values 1 … 5: the resampled median is ≤ 1 when at least
/// three of the five draws are the 1, P = Σ_{j≥3} C(5, j) 0.2ʲ 0.8⁵⁻ʲ = 0.0579 > 2.5 %,
/// so the interval is [1, 5] (by symmetry at the top); a run without a result is +∞.
#[test]
fn median_interval_by_hand() {
    let runs: Vec<TrialRun> = (1..=5).map(|v| run(true, 1, v as f64)).collect();
    let draws = resamples(runs.len(), RESAMPLES, 3);
    let m = percentile_interval(&runs, &draws, CONFIDENCE, median_validation);
    assert_eq!((m.estimate, m.lower, m.upper), (3.0, 1.0, 5.0));
    let with_failure = [
        run(true, 1, 1.0),
        run(false, 1, f64::NAN),
        run(false, 1, f64::NAN),
    ];
    let draws = resamples(3, RESAMPLES, 3);
    let m = percentile_interval(&with_failure, &draws, CONFIDENCE, median_validation);
    assert_eq!(
        (m.estimate, m.lower, m.upper),
        (f64::INFINITY, 1.0, f64::INFINITY)
    );
    // No success on a resample: aRT is infinite, not NaN.
    let none = [run(false, 5, 1.0), run(false, 5, 1.0)];
    let a = percentile_interval(&none, &resamples(2, 100, 1), CONFIDENCE, art);
    assert_eq!(
        (a.estimate, a.lower, a.upper),
        (f64::INFINITY, f64::INFINITY, f64::INFINITY)
    );
}

/// On varied data the interval holds the estimate; as the trials come to agree its
/// width shrinks to zero; the same seed gives the same interval, another seed another
/// set of resamples.
#[test]
fn bootstrap_invariants() {
    // Validation errors spread around 1e-4 by a deterministic sequence.
    let spread = |scale: f64| -> Vec<TrialRun> {
        (0..30)
            .map(|i| {
                let u = ((i * 37 + 11) % 30) as f64 / 29.0 - 0.5;
                run(i % 4 != 0, 100 + (i * 13) % 50, 1e-4 * (1.0 + scale * u))
            })
            .collect()
    };
    let draws = resamples(30, RESAMPLES, 42);
    let mut last_width = f64::INFINITY;
    for scale in [1.0, 0.1, 0.01, 0.0] {
        let runs = spread(scale);
        for statistic in [success_rate, art, median_validation] {
            let i = percentile_interval(&runs, &draws, CONFIDENCE, statistic);
            assert!(i.lower <= i.estimate && i.estimate <= i.upper, "{i:?}");
        }
        let m = percentile_interval(&runs, &draws, CONFIDENCE, median_validation);
        let width = m.upper - m.lower;
        assert!(
            width < last_width || width == 0.0,
            "{scale}: {width} after {last_width}"
        );
        last_width = width;
    }
    assert_eq!(last_width, 0.0, "all trials agree: zero width");
    let agree = vec![run(true, 7, 2e-5); 30];
    for statistic in [success_rate, art, median_validation] {
        let i = percentile_interval(&agree, &draws, CONFIDENCE, statistic);
        assert_eq!((i.lower, i.upper), (i.estimate, i.estimate));
    }
    // Reproducible from the seed.
    assert_eq!(resamples(30, 50, 42), resamples(30, 50, 42));
    assert_ne!(resamples(30, 50, 42), resamples(30, 50, 43));
    let runs = spread(1.0);
    assert_eq!(
        percentile_interval(&runs, &resamples(30, RESAMPLES, 5), CONFIDENCE, median_validation),
        percentile_interval(&runs, &resamples(30, RESAMPLES, 5), CONFIDENCE, median_validation)
    );
}

/// 7 series make 2 panels of at most 6, every series in exactly one; 6 stay in one;
/// the 11 default hard-study entries make 2 panels; none make one empty panel.
#[test]
fn facets_split_every_series_once() {
    for n in 0..=25 {
        let panels = facets(n);
        assert_eq!(panels.len(), n.div_ceil(MAX_SERIES).max(1), "{n}");
        let all: Vec<usize> = panels.iter().flat_map(|r| r.clone()).collect();
        assert_eq!(all, (0..n).collect::<Vec<_>>(), "{n}: each once, in order");
        assert!(panels.iter().all(|r| r.len() <= MAX_SERIES));
        let (lo, hi) = panels
            .iter()
            .map(|r| r.len())
            .fold((usize::MAX, 0), |(lo, hi), l| (lo.min(l), hi.max(l)));
        assert!(hi - lo <= 1, "{n}: balanced");
    }
    assert_eq!(facets(7), vec![0..4, 4..7]);
    assert_eq!(facets(6), vec![0..6]);
    assert_eq!(facets(11), vec![0..6, 6..11]);
}
