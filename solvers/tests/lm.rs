//! Back end `lm` against independent truth: NIST certified values, the Rosenbrock
//! minimiser, evaluation counts seen by a counting wrapper, and the statuses of
//! non-finite problems.
mod common;

use common::{log_relative_error, Misra1a, Rosenbrock};
use mrrcal_solvers::backend::{read_options, run_backend};
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::evaluation::{Counters, Evaluator};
use mrrcal_solvers::lm::{minimize, Lm, Options};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::{half_squared_norm, Jacobian, Matrix, ProblemError, Residuals, Vector};
use mrrcal_solvers::record::TerminationStatus;
use std::sync::atomic::{AtomicUsize, Ordering};

fn options(items: &[(&str, &str)]) -> OptionMap {
    items
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

#[test]
fn misra1a_from_both_nist_starts_reaches_the_certified_values() {
    let problem = Misra1a::new();
    for start in [Misra1a::start1(), Misra1a::start2()] {
        let record = run_backend::<Lm, _>(&OptionMap::new(), &problem, &start, 0).unwrap();
        assert_eq!(
            record.termination.status,
            TerminationStatus::Converged,
            "{record:?}"
        );
        for (estimate, certified) in record.parameters.iter().zip(Misra1a::CERTIFIED) {
            let lre = log_relative_error(*estimate, certified);
            assert!(lre >= 6.0, "start {start}: {estimate} vs {certified}: LRE {lre}");
        }
        let cost_lre = log_relative_error(record.final_cost, Misra1a::CERTIFIED_RSS / 2.0);
        assert!(
            cost_lre >= 6.0,
            "final cost {} (LRE {cost_lre})",
            record.final_cost
        );
    }
}

#[test]
fn rosenbrock_from_the_classical_start_reaches_the_minimiser() {
    let record = run_backend::<Lm, _>(&OptionMap::new(), &Rosenbrock, &Rosenbrock::start(), 0).unwrap();
    assert_eq!(record.termination.status, TerminationStatus::Converged);
    let error = (Vector::from_vec(record.parameters.clone()) - Rosenbrock::solution()).amax();
    assert!(
        error < 1e-8,
        "{:?} ({})",
        record.parameters,
        record.termination.message
    );
}

/// Counts its own evaluations, independently of the framework's counters.
struct Counting<'a, P> {
    inner: &'a P,
    residuals: AtomicUsize,
    jacobians: AtomicUsize,
}

impl<P: Jacobian> Residuals for Counting<'_, P> {
    fn num_params(&self) -> usize {
        self.inner.num_params()
    }
    fn num_residuals(&self) -> usize {
        self.inner.num_residuals()
    }
    fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError> {
        self.residuals.fetch_add(1, Ordering::Relaxed);
        self.inner.residuals(x)
    }
}

impl<P: Jacobian> Jacobian for Counting<'_, P> {
    fn jacobian(&self, x: &Vector) -> Result<Matrix, ProblemError> {
        self.jacobians.fetch_add(1, Ordering::Relaxed);
        self.inner.jacobian(x)
    }
}

#[test]
fn counts_and_history_match_what_the_problem_saw() {
    let misra = Misra1a::new();
    let problem = Counting {
        inner: &misra,
        residuals: AtomicUsize::new(0),
        jacobians: AtomicUsize::new(0),
    };
    let counters = Counters::default();
    let evaluator = Evaluator::new(&problem, &counters);
    let outcome = minimize(&evaluator, &Misra1a::start1(), &Options::default()).unwrap();
    let history = evaluator.take_history();
    // `record_cost` uses costs the back end already had: the framework's uncounted
    // evaluations are the only other calls, and there are none here.
    assert_eq!(
        counters.residual_evaluations(),
        problem.residuals.load(Ordering::Relaxed)
    );
    assert_eq!(
        counters.jacobian_evaluations(),
        problem.jacobians.load(Ordering::Relaxed)
    );
    assert_eq!(outcome.iterations, counters.jacobian_evaluations());
    assert!(counters.residual_evaluations() > outcome.iterations);
    // One entry per Jacobian evaluation, plus possibly the final iterate.
    assert!(history.len() == outcome.iterations || history.len() == outcome.iterations + 1);
    for (k, entry) in history.iter().enumerate() {
        assert_eq!(entry.iteration, k);
        assert_eq!(entry.jacobian_evaluations, k);
    }
    let start_cost = half_squared_norm(&misra.residuals(&Misra1a::start1()).unwrap());
    assert_eq!(history[0].cost, start_cost);
    let final_cost = half_squared_norm(&misra.residuals(&outcome.x).unwrap());
    assert_eq!(history.last().unwrap().cost, final_cost);
    // MINPACK accepts only steps that reduce the cost: the accepted iterates descend.
    assert!(history.windows(2).all(|w| w[1].cost <= w[0].cost));
}

#[test]
fn the_run_record_carries_framework_costs_and_counts() {
    let start = Misra1a::start2();
    let record = run_backend::<Lm, _>(&OptionMap::new(), &Misra1a::new(), &start, 7).unwrap();
    let by_hand: f64 = 0.5
        * common::MISRA1A_DATA
            .iter()
            .map(|(x, y)| (start[0] * (1.0 - (-start[1] * x).exp()) - y).powi(2))
            .sum::<f64>();
    assert!((record.initial_cost - by_hand).abs() <= 1e-12 * by_hand);
    assert!(record.final_cost <= record.initial_cost);
    assert!(record.residual_evaluations > 0);
    assert_eq!(record.jacobian_evaluations, record.iterations);
    assert!(!record.history.is_empty());
    assert_eq!(record.history[0].cost, record.initial_cost);
    assert_eq!(
        record.options_used["ftol"].parse::<f64>(),
        Ok(Options::default().ftol)
    );
    let again = run_backend::<Lm, _>(&OptionMap::new(), &Misra1a::new(), &start, 7).unwrap();
    assert_eq!(record.without_timing(), again.without_timing());
}

#[test]
fn invalid_and_unknown_options_are_rejected_before_any_work() {
    for (name, value) in [
        ("ftol", "-1"),
        ("xtol", "nan"),
        ("gtol", "2"),
        ("stepbound", "0"),
        ("patience", "0"),
        ("scale-diag", "yes"),
    ] {
        match read_options::<Lm>(&options(&[(name, value)])) {
            Err(SolverError::InvalidOption { option, .. }) => assert_eq!(option, name),
            other => panic!("{name}={value}: {other:?}"),
        }
    }
    assert!(matches!(
        read_options::<Lm>(&options(&[("foo", "1")])),
        Err(SolverError::UnknownOption { option, .. }) if option == "foo"
    ));
    let (parsed, used) = read_options::<Lm>(&OptionMap::new()).unwrap();
    assert_eq!(parsed, Options::default());
    assert_eq!(used.len(), 6);
    let (parsed, _) = read_options::<Lm>(&options(&[("scale-diag", "false"), ("patience", "7")])).unwrap();
    assert!(!parsed.scale_diag);
    assert_eq!(parsed.patience, 7);
    // Options built in code are checked too (the crate would panic on them).
    let bad = Options {
        stepbound: -1.0,
        ..Options::default()
    };
    let counters = Counters::default();
    let evaluator = Evaluator::new(&Rosenbrock, &counters);
    assert!(matches!(
        minimize(&evaluator, &Rosenbrock::start(), &bad),
        Err(SolverError::InvalidOption { option, .. }) if option == "stepbound"
    ));
    assert!(matches!(
        minimize(&evaluator, &Vector::zeros(3), &Options::default()),
        Err(SolverError::Setup { .. })
    ));
    assert_eq!(counters.residual_evaluations(), 0);
}

/// A one-parameter problem given by functions.
struct Scalar {
    r: fn(f64) -> f64,
    dr: fn(f64) -> f64,
}

impl Residuals for Scalar {
    fn num_params(&self) -> usize {
        1
    }
    fn num_residuals(&self) -> usize {
        1
    }
    fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError> {
        Ok(Vector::from_element(1, (self.r)(x[0])))
    }
}

impl Jacobian for Scalar {
    fn jacobian(&self, x: &Vector) -> Result<Matrix, ProblemError> {
        Ok(Matrix::from_element(1, 1, (self.dr)(x[0])))
    }
}

fn run_scalar(problem: &Scalar, x0: f64) -> mrrcal_solvers::record::SolverOutcome {
    let counters = Counters::default();
    let evaluator = Evaluator::new(problem, &counters);
    minimize(&evaluator, &Vector::from_element(1, x0), &Options::default()).unwrap()
}

#[test]
fn non_finite_residuals_or_jacobians_end_as_diverged() {
    let nan_everywhere = Scalar {
        r: |_| f64::NAN,
        dr: |_| 1.0,
    };
    let outcome = run_scalar(&nan_everywhere, 1.0);
    assert_eq!(
        outcome.termination.status,
        TerminationStatus::Diverged,
        "{:?}",
        outcome.termination
    );

    let nan_jacobian = Scalar {
        r: |x| x - 3.0,
        dr: |_| f64::NAN,
    };
    let outcome = run_scalar(&nan_jacobian, 1.0);
    assert_eq!(outcome.termination.status, TerminationStatus::Diverged);
    assert_eq!(outcome.x[0], 1.0);

    // Finite at the start only: every trial step is rejected until the trust region
    // collapses, which the crate calls xtol convergence; we call it divergence.
    let isolated = Scalar {
        r: |x| if x == 0.5 { x - 3.0 } else { f64::NAN },
        dr: |_| 1.0,
    };
    let outcome = run_scalar(&isolated, 0.5);
    assert_eq!(
        outcome.termination.status,
        TerminationStatus::Diverged,
        "{:?}",
        outcome.termination
    );
    assert!(
        outcome.termination.message.contains("xtol"),
        "{}",
        outcome.termination.message
    );
    assert_eq!(outcome.x[0], 0.5);
}

#[test]
fn a_non_finite_trial_step_is_rejected_and_the_run_recovers() {
    // r = ln x − ln 2: the first Gauss–Newton step from 10 lands at x < 0 (NaN).
    let log = Scalar {
        r: |x| x.ln() - 2f64.ln(),
        dr: |x| 1.0 / x,
    };
    let outcome = run_scalar(&log, 10.0);
    assert_eq!(
        outcome.termination.status,
        TerminationStatus::Converged,
        "{:?}",
        outcome.termination
    );
    assert!((outcome.x[0] - 2.0).abs() < 1e-10, "{}", outcome.x[0]);
    assert!(
        outcome.notes.iter().any(|n| n.contains("rejected")),
        "{:?}",
        outcome.notes
    );
}
