//! Back end `nelder-mead` against known minimisers: Rosenbrock, NIST Misra1a, and a
//! location problem whose least-squares (mean) and least-absolute (median) answers differ.
mod common;

use common::{log_relative_error, Misra1a, Rosenbrock};
use mrrcal_solvers::backend::{read_options, run_backend, Start};
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::evaluation::{Counters, Evaluator};
use mrrcal_solvers::nelder_mead::{minimize, NelderMead, Options};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::{Merit, ProblemError, Residuals, Vector};
use mrrcal_solvers::record::TerminationStatus;

fn options(items: &[(&str, &str)]) -> OptionMap {
    items
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

#[test]
fn rosenbrock_from_the_classical_start() {
    let record = run_backend::<NelderMead, _>(
        &OptionMap::new(),
        &Rosenbrock,
        Start::new(&Rosenbrock::start(), 0),
    )
    .unwrap();
    assert_eq!(
        record.termination.status,
        TerminationStatus::Converged,
        "{:?}",
        record.termination
    );
    let error = (Vector::from_vec(record.parameters.clone()) - Rosenbrock::solution()).amax();
    assert!(error < 1e-5, "{:?}", record.parameters);
    // One history entry per iteration plus the start simplex, best vertex descending.
    assert_eq!(record.history.len(), record.iterations + 1);
    for (k, entry) in record.history.iter().enumerate() {
        assert_eq!(entry.iteration, k);
    }
    assert!(record
        .history
        .windows(2)
        .all(|w| w[1].cost <= w[0].cost && w[1].residual_evaluations > w[0].residual_evaluations));
    assert_eq!(
        record.history.last().unwrap().residual_evaluations,
        record.residual_evaluations
    );
    assert_eq!(record.jacobian_evaluations, 0);
}

#[test]
fn misra1a_from_nist_start_2_gets_four_digits() {
    let record = run_backend::<NelderMead, _>(
        &OptionMap::new(),
        &Misra1a::new(),
        Start::new(&Misra1a::start2(), 0),
    )
    .unwrap();
    for (estimate, certified) in record.parameters.iter().zip(Misra1a::CERTIFIED) {
        let lre = log_relative_error(*estimate, certified);
        assert!(
            lre >= 4.0,
            "{estimate} vs {certified}: LRE {lre} ({:?})",
            record.termination
        );
    }
}

/// Residuals rᵢ = c − yᵢ of a location c: least squares gives the mean of y,
/// least absolute deviations (the merit Σ|rᵢ|) the median.
struct Location(Vec<f64>);

impl Residuals for Location {
    fn num_params(&self) -> usize {
        1
    }
    fn num_residuals(&self) -> usize {
        self.0.len()
    }
    fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError> {
        Ok(Vector::from_iterator(
            self.0.len(),
            self.0.iter().map(|y| x[0] - y),
        ))
    }
}

impl Merit for Location {
    fn merit(&self, x: &Vector) -> Result<f64, ProblemError> {
        Ok(self.residuals(x)?.iter().map(|r| r.abs()).sum())
    }
}

#[test]
fn cost_fitness_minimises_the_merit_not_the_sum_of_squares() {
    // The L1 cost has slopes −4 and +2 either side of the median: no simplex
    // symmetric about it has equal vertex costs (which would stop the sd test early).
    let data = Location(vec![0.0, 2.0, 2.0, 2.0, 10.0, 20.0]);
    let (median, mean) = (2.0, 6.0);
    // Off the lattice x0 + k·step/2 on which the simplex could straddle the mean
    // symmetrically, with equal costs.
    let start = Vector::from_element(1, 0.3137);
    let l1 =
        run_backend::<NelderMead, _>(&options(&[("cost", "fitness")]), &data, Start::new(&start, 0)).unwrap();
    assert_eq!(
        l1.termination.status,
        TerminationStatus::Converged,
        "{:?}",
        l1.termination
    );
    assert!((l1.parameters[0] - median).abs() < 1e-6, "{:?}", l1.parameters);
    assert_eq!(l1.options_used["cost"], "fitness");
    let l2 = run_backend::<NelderMead, _>(&OptionMap::new(), &data, Start::new(&start, 0)).unwrap();
    assert!((l2.parameters[0] - mean).abs() < 1e-6, "{:?}", l2.parameters);
    // The history is on the framework's convention whatever is minimised.
    let cost_at_median = 0.5
        * [2.0f64, 0.0, 0.0, 0.0, 8.0, 18.0]
            .iter()
            .map(|r| r * r)
            .sum::<f64>();
    assert!((l1.history.last().unwrap().cost - cost_at_median).abs() < 1e-4);
}

#[test]
fn invalid_and_unknown_options_are_rejected() {
    for (name, value) in [
        ("cost", "l1"),
        ("max-iterations", "0"),
        ("sd-tolerance", "-1"),
        ("initial-step", "0"),
        ("max-seconds", "-2"),
    ] {
        match read_options::<NelderMead>(&options(&[(name, value)])) {
            Err(SolverError::InvalidOption { option, .. }) => assert_eq!(option, name),
            other => panic!("{name}={value}: {other:?}"),
        }
    }
    assert!(matches!(
        read_options::<NelderMead>(&options(&[("ftol", "1e-8")])),
        Err(SolverError::UnknownOption { .. })
    ));
    let (parsed, _) = read_options::<NelderMead>(&OptionMap::new()).unwrap();
    assert_eq!(parsed, Options::default());
}

#[test]
fn the_iteration_budget_is_a_status_not_an_error() {
    let record = run_backend::<NelderMead, _>(
        &options(&[("max-iterations", "10")]),
        &Rosenbrock,
        Start::new(&Rosenbrock::start(), 0),
    )
    .unwrap();
    assert_eq!(record.termination.status, TerminationStatus::BudgetExhausted);
    assert_eq!(record.iterations, 10);
    assert!(record.final_cost < record.initial_cost);
}

#[test]
fn non_finite_objective_values() {
    let counters = Counters::default();
    let evaluator = Evaluator::new(&Rosenbrock, &counters);
    let start = Rosenbrock::start();
    let nan = |_: &Vector| Ok(f64::NAN);
    let outcome = minimize(&evaluator, &nan, &start, &Options::default()).unwrap();
    assert_eq!(outcome.termination.status, TerminationStatus::Diverged);
    assert!(!outcome.notes.is_empty());

    // Undefined (an error) left of x₁ = 0.9999, just short of the minimiser: the
    // simplex, which probes there, stays right of it and still finds (1, 1).
    let walled = |x: &Vector| {
        if x[0] < 0.9999 {
            Err(ProblemError::Evaluation("outside the domain".into()))
        } else {
            evaluator.cost(x)
        }
    };
    let start = Vector::from_vec(vec![1.2, 1.2]);
    let outcome = minimize(&evaluator, &walled, &start, &Options::default()).unwrap();
    assert_eq!(
        outcome.termination.status,
        TerminationStatus::Converged,
        "{:?}",
        outcome.termination
    );
    assert!(
        (&outcome.x - Rosenbrock::solution()).amax() < 1e-5,
        "{}",
        outcome.x
    );
    assert!(
        outcome.notes[0].contains("outside the domain"),
        "{:?}",
        outcome.notes
    );
}
