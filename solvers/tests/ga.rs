//! The genetic algorithm (thesis ch. 5): it finds known minimisers inside its box,
//! is reproducible from its seed whatever the thread count, rejects bad options,
//! survives non-finite objectives, and its Monte Carlo loops (Fig. 5.2,
//! Eq. 5.7–5.10) give the means of independently recomputed runs.
mod common;
mod ga_support;

use common::{Misra1a, Rosenbrock};
use ga_support::Grouped;
use mrrcal_solvers::backend::{read_options, run_backend, Start};
use mrrcal_solvers::bounds::Bounds;
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::evaluation::{CostKind, Counters, Evaluator};
use mrrcal_solvers::ga::monte_carlo::{run_seed, split_blocks};
use mrrcal_solvers::ga::{self, minimize, Ga};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::{Blocks, Merit, ProblemError, Vector};
use mrrcal_solvers::record::{RunRecord, TerminationStatus};

fn options(pairs: &[(&str, &str)]) -> OptionMap {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

fn square(side: f64) -> Bounds {
    Bounds {
        lower: Vector::from_element(2, -side),
        upper: Vector::from_element(2, side),
    }
}

/// Misra1a with b₁ and b₂ in groups of their own, bounded around the certified values.
fn misra1a() -> Grouped<Misra1a> {
    Grouped {
        problem: Misra1a::new(),
        groups: vec!["amplitude", "rate"],
    }
}
const MISRA1A_BOUNDS: &str = "amplitude=200:280;rate=4e-4:7e-4";

fn misra1a_bounds() -> Bounds {
    Bounds {
        lower: Vector::from_vec(vec![200.0, 4e-4]),
        upper: Vector::from_vec(vec![280.0, 7e-4]),
    }
}

/// A small Monte Carlo set-up on Misra1a: least squares, short GA runs.
fn misra1a_monte_carlo(extra: &[(&str, &str)]) -> OptionMap {
    let mut map = options(&[
        ("group-bounds", MISRA1A_BOUNDS),
        ("cost", "sum-of-squares"),
        ("population", "30"),
        ("generations", "60"),
    ]);
    map.extend(options(extra));
    map
}

/// Arithmetic crossover with two subpopulations (migration on) finds Rosenbrock's
/// valley floor quickly; the MATLAB default operators are kept elsewhere.
fn rosenbrock_options() -> ga::Options {
    ga::Options {
        generations: 400,
        fitness_limit: 1e-3,
        crossover: ga::Crossover::Arithmetic,
        subpopulations: 2,
        migration_interval: 10,
        ..ga::Options::default()
    }
}

#[test]
fn rosenbrock_minimiser_is_found_inside_the_box() {
    let counters = Counters::default();
    let evaluator = Evaluator::new(&Rosenbrock, &counters);
    let objective = |x: &Vector| evaluator.scalar(CostKind::Merit, x);
    let outcome = minimize(
        &evaluator,
        &objective,
        &square(2.0),
        &[],
        &rosenbrock_options(),
        11,
    )
    .unwrap();
    assert_eq!(
        outcome.termination.status,
        TerminationStatus::Converged,
        "{}",
        outcome.termination.message
    );
    // Merit Σ|rᵢ| ≤ 1e-3 puts x within 1e-3 of x₁ = 1 and 1e-4 of x₂ = x₁², so within 1e-2 of (1, 1).
    assert!(
        (&outcome.x - Rosenbrock::solution()).amax() < 1e-2,
        "{}",
        outcome.x
    );
    let history = evaluator.take_history();
    assert_eq!(
        history.len(),
        outcome.iterations + 1,
        "one record per generation, from 0"
    );
    assert!(history
        .windows(2)
        .all(|w| w[1].extra["best-fitness"] <= w[0].extra["best-fitness"]));
    assert!(history
        .iter()
        .all(|h| h.extra["mean-fitness"] >= h.extra["best-fitness"]));
    // Each generation evaluates the 2 × (50 − 2) non-elite children, after the 100 initial individuals.
    assert_eq!(counters.residual_evaluations(), 100 + 96 * outcome.iterations);
}

fn rosenbrock_record(seed: u64) -> RunRecord {
    let given = options(&[
        ("lower", "-2"),
        ("upper", "2"),
        ("generations", "60"),
        ("crossover", "arithmetic"),
        ("subpopulations", "2"),
        ("migration-interval", "5"),
        ("selection", "tournament"),
    ]);
    run_backend::<Ga, _>(&given, &Rosenbrock, Start::new(&Rosenbrock::start(), seed)).unwrap()
}

fn serialized(record: &RunRecord) -> String {
    serde_json::to_string(&record.without_timing()).unwrap()
}

#[test]
fn same_seed_same_record_different_seed_different_result() {
    let first = rosenbrock_record(5);
    assert_eq!(serialized(&first), serialized(&rosenbrock_record(5)));
    assert_ne!(first.parameters, rosenbrock_record(6).parameters);
    assert!(first.final_cost < first.initial_cost);
}

#[test]
fn thread_count_does_not_change_the_result() {
    let problem = misra1a();
    let given = misra1a_monte_carlo(&[("runs", "3"), ("configurations", "2"), ("subpopulations", "2")]);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| run_backend::<Ga, _>(&given, &problem, Start::new(&Misra1a::start2(), 9)).unwrap())
    };
    assert_eq!(serialized(&run(1)), serialized(&run(2)));
}

#[test]
fn invalid_options_are_rejected_before_any_work() {
    let invalid = |pairs: &[(&str, &str)]| match read_options::<Ga>(&options(pairs)) {
        Err(SolverError::InvalidOption { option, .. }) => option,
        other => panic!("{pairs:?}: {other:?}"),
    };
    assert_eq!(invalid(&[("population", "0")]), "population");
    assert_eq!(invalid(&[("lower", "1"), ("upper", "-1")]), "lower");
    assert_eq!(invalid(&[("population", "10"), ("elite", "10")]), "elite");
    assert_eq!(invalid(&[("crossover-fraction", "1.5")]), "crossover-fraction");
    assert_eq!(invalid(&[("mutation-shrink", "nan")]), "mutation-shrink");
    assert_eq!(invalid(&[("selection", "roulette")]), "selection");
    assert_eq!(
        invalid(&[("selection", "tournament"), ("tournament-size", "51")]),
        "tournament-size"
    );
    assert!(matches!(
        read_options::<Ga>(&options(&[("generation", "10")])),
        Err(SolverError::UnknownOption { option, .. }) if option == "generation"
    ));
    // Misra1a has 14 residual blocks: 15 disjoint configurations cannot be made.
    let err = run_backend::<Ga, _>(
        &misra1a_monte_carlo(&[("configurations", "15")]),
        &misra1a(),
        Start::new(&Misra1a::start2(), 1),
    )
    .unwrap_err();
    assert!(
        matches!(&err, SolverError::InvalidOption { option, reason, .. }
            if option == "configurations" && reason.contains("14")),
        "{err:?}"
    );
    // Every count is bounded, and so are the products that size the population and
    // the evaluation budget: no allocation abort, no capacity overflow.
    for huge in ["1000000000000", "18446744073709551615"] {
        let error = read_options::<Ga>(&options(&[("population", huge)])).unwrap_err();
        assert!(error.to_string().contains("[2, 1000000]"), "{error}");
    }
    let product = read_options::<Ga>(&options(&[("population", "1000"), ("subpopulations", "1001")]));
    assert!(
        matches!(&product, Err(SolverError::InvalidOption { option, reason, .. })
            if option == "population" && reason.contains("1000000 individuals")),
        "{product:?}"
    );
    let budget = read_options::<Ga>(&options(&[
        ("population", "1000000"),
        ("generations", "1000000000"),
    ]));
    assert!(
        matches!(&budget, Err(SolverError::InvalidOption { option, .. }) if option == "generations"),
        "{budget:?}"
    );
    assert_eq!(invalid(&[("generations", "18446744073709551615")]), "generations");
    assert_eq!(invalid(&[("runs", "1000000000")]), "runs");
}

#[test]
fn non_finite_and_failing_objectives_rank_worst() {
    let counters = Counters::default();
    let evaluator = Evaluator::new(&Rosenbrock, &counters);
    // NaN on the left half of the box, an evaluation error in the top strip.
    let objective = |x: &Vector| {
        if x[0] < 0.0 {
            Ok(f64::NAN)
        } else if x[1] > 1.5 {
            Err(ProblemError::Evaluation("outside the model's domain".into()))
        } else {
            evaluator.scalar(CostKind::Merit, x)
        }
    };
    let outcome = minimize(
        &evaluator,
        &objective,
        &square(2.0),
        &[],
        &rosenbrock_options(),
        3,
    )
    .unwrap();
    assert_eq!(
        outcome.termination.status,
        TerminationStatus::Converged,
        "{}",
        outcome.termination.message
    );
    assert!(
        (&outcome.x - Rosenbrock::solution()).amax() < 1e-2,
        "{}",
        outcome.x
    );
    assert!(outcome.diagnostics["failed-evaluations"] > 0.0);
    assert!(
        outcome.notes[0].contains("outside the model's domain"),
        "{:?}",
        outcome.notes
    );

    // Nothing finite anywhere: diverged at generation 0, no panic.
    let nowhere = |_: &Vector| Ok(f64::NAN);
    let outcome = minimize(
        &evaluator,
        &nowhere,
        &square(2.0),
        &[],
        &ga::Options::default(),
        3,
    )
    .unwrap();
    assert_eq!(outcome.termination.status, TerminationStatus::Diverged);
    assert_eq!(outcome.iterations, 0);
}

/// Runs of loop 2 recomputed with `minimize` and the derived seeds: the number of
/// runs at which the running mean (Σx/k, Eq. 5.8) first moves by ≤ Δ (Eq. 5.7), the
/// mean, and the generations used.
fn recompute_loop2<P: Merit>(
    problem: &P,
    options: &ga::Options,
    seed: u64,
    configuration: usize,
) -> (usize, Vector, usize) {
    let counters = Counters::default();
    let evaluator = Evaluator::new(problem, &counters);
    let objective = |x: &Vector| evaluator.scalar(options.cost, x);
    let mut sum = Vector::zeros(2);
    let mut previous: Option<Vector> = None;
    let mut generations = 0;
    for run in 0..options.runs {
        let seed = run_seed(seed, configuration, run);
        let outcome = minimize(&evaluator, &objective, &misra1a_bounds(), &[], options, seed).unwrap();
        generations += outcome.iterations;
        sum += &outcome.x;
        let mean = &sum / (run + 1) as f64;
        let stable = previous
            .as_ref()
            .is_some_and(|p| (&mean - p).amax() <= options.mean_tolerance);
        if stable || run + 1 == options.runs {
            return (run + 1, mean, generations);
        }
        previous = Some(mean);
    }
    unreachable!("runs >= 1")
}

#[test]
fn loop2_stops_when_the_running_mean_is_stable() {
    let given = misra1a_monte_carlo(&[("runs", "12"), ("mean-tolerance", "1.0")]);
    let (ga_options, _) = read_options::<Ga>(&given).unwrap();
    let record = run_backend::<Ga, _>(&given, &misra1a(), Start::new(&Misra1a::start2(), 21)).unwrap();
    let (runs, mean, generations) = recompute_loop2(&misra1a(), &ga_options, 21, 0);
    assert!(
        (2..12).contains(&runs),
        "the tolerance, not the budget, stops the loop: {runs}"
    );
    assert_eq!(record.diagnostics["configuration-1-runs"], runs as f64);
    assert_eq!(record.diagnostics["monte-carlo-runs"], runs as f64);
    assert!(record.diagnostics["configuration-1-mean-movement"] <= 1.0);
    assert_eq!(
        record.termination.status,
        TerminationStatus::Converged,
        "{}",
        record.termination.message
    );
    for (got, want) in record.parameters.iter().zip(mean.iter()) {
        assert!((got - want).abs() <= 1e-12 * want.abs(), "{got} vs {want}");
    }
    assert_eq!(record.iterations, generations);
    assert_eq!(record.history.len(), runs, "one history record per GA run");
    // GA results scatter around the least-squares solution: their mean is near it.
    assert!((mean[0] / Misra1a::CERTIFIED[0] - 1.0).abs() < 0.05, "{mean}");

    // Without a reachable tolerance the budget of runs is used up.
    let given = misra1a_monte_carlo(&[("runs", "3"), ("mean-tolerance", "0")]);
    let record = run_backend::<Ga, _>(&given, &misra1a(), Start::new(&Misra1a::start2(), 21)).unwrap();
    assert_eq!(record.termination.status, TerminationStatus::BudgetExhausted);
    assert_eq!(record.diagnostics["monte-carlo-runs"], 3.0);
}

#[test]
fn loop3_averages_the_means_of_disjoint_restricted_problems() {
    let given = misra1a_monte_carlo(&[("configurations", "2")]);
    let (ga_options, _) = read_options::<Ga>(&given).unwrap();
    let record = run_backend::<Ga, _>(&given, &misra1a(), Start::new(&Misra1a::start2(), 4)).unwrap();
    let groups = split_blocks(14, 2, 4);
    let mut all: Vec<usize> = groups.concat();
    all.sort_unstable();
    assert_eq!(
        all,
        (0..14).collect::<Vec<_>>(),
        "disjoint groups covering every block"
    );
    assert_eq!((groups[0].len(), groups[1].len()), (7, 7));
    let means: Vec<Vector> = groups
        .iter()
        .enumerate()
        .map(|(j, group)| recompute_loop2(&misra1a().restrict(group), &ga_options, 4, j).1)
        .collect();
    assert_ne!(means[0], means[1]);
    let global = (&means[0] + &means[1]) / 2.0;
    for (got, want) in record.parameters.iter().zip(global.iter()) {
        assert!((got - want).abs() <= 1e-12 * want.abs(), "{got} vs {want}");
    }
    assert_eq!(record.diagnostics["monte-carlo-configurations"], 2.0);
    assert_eq!(record.diagnostics["configuration-2-runs"], 1.0);
    assert_eq!(record.history.len(), 2);
}

#[test]
fn linear_initialisation_seeds_the_population_with_the_linear_result() {
    let problem = misra1a();
    let run = |init: &str| {
        let given = options(&[
            ("group-bounds", MISRA1A_BOUNDS),
            ("generations", "1"),
            ("init", init),
        ]);
        run_backend::<Ga, _>(&given, &problem, Start::new(&Misra1a::start2(), 2)).unwrap()
    };
    let seeded = run("linear");
    // The linear method (Gauss–Newton here) reaches the least-squares solution, and
    // that individual is in generation 0: its best fitness is at most the fitness there.
    let at_solution = problem.merit(&Misra1a::certified()).unwrap();
    let best_at_start = seeded.history[0].extra["best-fitness"];
    assert!(
        best_at_start <= at_solution + 1e-6,
        "{best_at_start} vs {at_solution}"
    );
    assert!(run("random").history[0].extra["best-fitness"] > at_solution + 1e-3);
    assert!(seeded.notes[0].starts_with("init=linear"), "{:?}", seeded.notes);
}
