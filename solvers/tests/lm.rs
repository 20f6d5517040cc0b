//! Back end `lm` against independent truth: NIST certified values, the Rosenbrock
//! minimiser, evaluation counts seen by a counting wrapper, and the statuses of
//! non-finite problems.
mod common;

use common::{log_relative_error, Misra1a, Rosenbrock};
use mrrcal_solvers::backend::{read_options, run_backend, Start};
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::evaluation::{Counters, Evaluator};
use mrrcal_solvers::lm::{minimize, Lm, Options};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::{half_squared_norm, Jacobian, Matrix, ProblemError, Residuals, Vector};
use mrrcal_solvers::record::{RunRecord, TerminationStatus};
use std::sync::atomic::{AtomicUsize, Ordering};

fn options(items: &[(&str, &str)]) -> OptionMap {
    items
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// `lm` from `start` on Misra1a: converged, to 6 significant digits of the certified values.
fn misra1a_certified_from(start: &Vector) -> RunRecord {
    let record = run_backend::<Lm, _>(&OptionMap::new(), &Misra1a::new(), Start::new(start, 0)).unwrap();
    assert_eq!(
        record.termination.status,
        TerminationStatus::Converged,
        "{record:?}"
    );
    for (estimate, certified) in record.parameters.iter().zip(Misra1a::CERTIFIED) {
        let lre = log_relative_error(*estimate, certified);
        assert!(lre >= 6.0, "start {start}: {estimate} vs {certified}: LRE {lre}");
    }
    record
}

#[test]
fn misra1a_from_both_nist_starts_reaches_the_certified_values() {
    for start in [Misra1a::start1(), Misra1a::start2()] {
        let record = misra1a_certified_from(&start);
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
    let record = run_backend::<Lm, _>(
        &OptionMap::new(),
        &Rosenbrock,
        Start::new(&Rosenbrock::start(), 0),
    )
    .unwrap();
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
    for subspace in ["identifiable", "full"] {
        let problem = Counting {
            inner: &misra,
            residuals: AtomicUsize::new(0),
            jacobians: AtomicUsize::new(0),
        };
        let counters = Counters::default();
        let evaluator = Evaluator::new(&problem, &counters);
        let (lm_options, _) = read_options::<Lm>(&options(&[("subspace", subspace)])).unwrap();
        let outcome = minimize(&evaluator, &Misra1a::start1(), &lm_options).unwrap();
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
        // Misra1a has full rank: no subspace, one Jacobian per iteration either way.
        assert_eq!(outcome.iterations, counters.jacobian_evaluations());
        assert!(counters.residual_evaluations() > outcome.iterations);
        // One entry per Jacobian evaluation, plus possibly the final iterate. With
        // `Identifiable` the Jacobian at the start is evaluated (to be analysed) before
        // the residuals there, so it is counted in the first entry.
        let analysed_first = usize::from(subspace == "identifiable");
        assert!(history.len() == outcome.iterations || history.len() == outcome.iterations + 1);
        for (k, entry) in history.iter().enumerate() {
            assert_eq!(entry.iteration, k);
            assert_eq!(entry.jacobian_evaluations, k.max(analysed_first));
        }
        let start_cost = half_squared_norm(&misra.residuals(&Misra1a::start1()).unwrap());
        assert_eq!(history[0].cost, start_cost);
        let final_cost = half_squared_norm(&misra.residuals(&outcome.x).unwrap());
        assert_eq!(history.last().unwrap().cost, final_cost);
        // MINPACK accepts only steps that reduce the cost: the accepted iterates descend.
        assert!(history.windows(2).all(|w| w[1].cost <= w[0].cost));
    }
}

#[test]
fn the_run_record_carries_framework_costs_and_counts() {
    let start = Misra1a::start2();
    let record = run_backend::<Lm, _>(&OptionMap::new(), &Misra1a::new(), Start::new(&start, 7)).unwrap();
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
    // The default tolerance (Options::default, 1e-14), as the record states it.
    assert_eq!(record.options_used["ftol"].parse::<f64>(), Ok(1e-14));
    let again = run_backend::<Lm, _>(&OptionMap::new(), &Misra1a::new(), Start::new(&start, 7)).unwrap();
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
        ("subspace", "some"),
        ("rank-tolerance", "-1e-8"),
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
    assert_eq!(used.len(), 9);
    let (parsed, used) = read_options::<Lm>(&options(&[("scale-diag", "false"), ("patience", "7")])).unwrap();
    assert_ne!(parsed, Options::default());
    assert_eq!(
        (used["scale-diag"].as_str(), used["patience"].as_str()),
        ("false", "7")
    );
    let counters = Counters::default();
    let evaluator = Evaluator::new(&Rosenbrock, &counters);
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

/// rᵢ = exp((a + b)tᵢ) − exp(0.5 tᵢ): only a + b is identifiable, everywhere.
struct SumOnly;

const SUM_ONLY_T: [f64; 5] = [0.0, 0.5, 1.0, 1.5, 2.0];

impl Residuals for SumOnly {
    fn num_params(&self) -> usize {
        2
    }
    fn num_residuals(&self) -> usize {
        SUM_ONLY_T.len()
    }
    fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError> {
        Ok(Vector::from_iterator(
            SUM_ONLY_T.len(),
            SUM_ONLY_T
                .iter()
                .map(|t| ((x[0] + x[1]) * t).exp() - (0.5 * t).exp()),
        ))
    }
}

impl Jacobian for SumOnly {
    fn jacobian(&self, x: &Vector) -> Result<Matrix, ProblemError> {
        Ok(Matrix::from_fn(SUM_ONLY_T.len(), 2, |i, _| {
            SUM_ONLY_T[i] * ((x[0] + x[1]) * SUM_ONLY_T[i]).exp()
        }))
    }
}

#[test]
fn steps_stay_in_the_identifiable_subspace_of_a_rank_deficient_problem() {
    let counters = Counters::default();
    let evaluator = Evaluator::new(&SumOnly, &counters);
    let x0 = Vector::from_vec(vec![0.3, -0.1]);
    let outcome = minimize(&evaluator, &x0, &Options::default()).unwrap();
    assert_eq!(outcome.termination.status, TerminationStatus::Converged);
    let (a, b) = (outcome.x[0], outcome.x[1]);
    assert!((a + b - 0.5).abs() < 1e-12, "a + b = {}", a + b);
    // The invisible difference keeps its start value; the step is the least-norm one.
    assert!((a - b - 0.4).abs() < 1e-15, "a - b = {}", a - b);
    assert!(
        outcome.notes.iter().any(|n| n.contains("1 of 2 directions")),
        "{:?}",
        outcome.notes
    );
}

#[test]
fn a_direction_invisible_only_at_the_start_is_taken_up_once_it_can_be_seen() {
    // At b₁ = 0 the model b₁(1 − exp(−b₂x)) does not depend on b₂: rank 1 of 2. Once
    // b₁ is fitted, b₂ is visible and LM continues in both to the certified values.
    let record = misra1a_certified_from(&Vector::from_vec(vec![0.0, 5e-4]));
    assert!(
        record
            .notes
            .iter()
            .any(|n| n.contains("Gauss-Newton step over the 2 directions")),
        "{:?}",
        record.notes
    );
    assert!(record.history.windows(2).all(|w| w[1].cost <= w[0].cost));
}

/// The relative-reduction tolerance has a floor at the round-off of a sum of m squares,
/// √m·ε: on Misra1a's model observed at 30 000 points (floor 3.8e-14 above the default
/// 1e-14), lm stops on it, at the least-squares solution — the Gauss–Newton fixed point
/// computed independently by nalgebra's QR — and with the first-order condition met.
#[test]
fn the_ftol_floor_stops_at_round_off_and_at_the_least_squares_solution() {
    let defaults = Options::default();
    assert_eq!(defaults.ftol_for(300), 1e-14, "no floor on small problems");
    let m = 30_000;
    assert_eq!(defaults.ftol_for(m), (m as f64).sqrt() * f64::EPSILON);
    let b = Misra1a::certified();
    let observations = (0..m)
        .map(|i| {
            let x = 77.6 + (760.0 - 77.6) * i as f64 / (m - 1) as f64;
            (
                x,
                b[0] * (1.0 - (-b[1] * x).exp()) + 0.05 * (0.7 * i as f64).sin(),
            )
        })
        .collect();
    let problem = Misra1a { observations };
    let record =
        run_backend::<Lm, _>(&OptionMap::new(), &problem, Start::new(&Misra1a::start2(), 0)).unwrap();
    assert_eq!(
        record.termination.status,
        TerminationStatus::Converged,
        "{record:?}"
    );
    assert!(
        record
            .termination
            .message
            .contains("round-off floor sqrt(m) * eps on 30000 residuals"),
        "{}",
        record.termination.message
    );
    let x = Vector::from_vec(record.parameters.clone());
    // Independent: Gauss–Newton by nalgebra's QR until the step is at round-off.
    let mut reference = x.clone();
    for _ in 0..20 {
        let (j, r) = (
            problem.jacobian(&reference).unwrap(),
            problem.residuals(&reference).unwrap(),
        );
        let qr = j.qr();
        let step = qr
            .r()
            .solve_upper_triangular(&(qr.q().transpose() * -r))
            .expect("full column rank");
        reference += &step;
        if step.norm() <= 1e-15 * reference.norm() {
            break;
        }
    }
    for (estimate, exact) in x.iter().zip(reference.iter()) {
        let lre = log_relative_error(*estimate, *exact);
        assert!(lre >= 9.0, "{estimate} vs {exact}: LRE {lre}");
    }
    let (j, r) = (problem.jacobian(&x).unwrap(), problem.residuals(&x).unwrap());
    for column in j.column_iter() {
        let cosine = column.dot(&r).abs() / (column.norm() * r.norm());
        assert!(cosine <= 1e-8, "gradient not zero: |cos| = {cosine:e}");
    }
}
