//! Back end `qp` against known answers: NIST Misra1a unconstrained, the Rosenbrock
//! minimum on a bound (derived by hand, checked by KKT and a grid), a linear problem
//! at calibration scale (normal equations), and its set-up errors.
mod common;

use common::{log_relative_error, Misra1a, Rosenbrock, MISRA1A_DATA};
use mrrcal_solvers::backend::{read_options, run_backend, Start};
use mrrcal_solvers::bounds::{Bounds, THESIS_BOUND};
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::evaluation::{Counters, Evaluator};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::{half_squared_norm, Jacobian, Matrix, ProblemError, Residuals, Vector};
use mrrcal_solvers::qp::{minimize, Options, Qp};
use mrrcal_solvers::record::TerminationStatus;

fn options(items: &[(&str, &str)]) -> OptionMap {
    items
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

const WIDE: [(&str, &str); 2] = [("lower", "-1e6"), ("upper", "1e6")];

#[test]
fn unconstrained_misra1a_reaches_the_certified_values() {
    for start in [Misra1a::start1(), Misra1a::start2()] {
        let record = run_backend::<Qp, _>(&options(&WIDE), &Misra1a::new(), Start::new(&start, 0)).unwrap();
        assert_eq!(
            record.termination.status,
            TerminationStatus::Converged,
            "{:?}",
            record.termination
        );
        for (estimate, certified) in record.parameters.iter().zip(Misra1a::CERTIFIED) {
            let lre = log_relative_error(*estimate, certified);
            assert!(lre >= 6.0, "start {start}: {estimate} vs {certified}: LRE {lre}");
        }
        assert!(log_relative_error(record.final_cost, Misra1a::CERTIFIED_RSS / 2.0) >= 6.0);
        // One history entry per step attempt, plus the start; each carries the radius.
        assert_eq!(record.history.len(), record.iterations + 1);
        assert!(record.history.iter().all(|h| h.extra["radius"] > 0.0));
        assert!(record.history.windows(2).all(|w| w[1].cost <= w[0].cost));
    }
}

/// ½‖r‖² of Rosenbrock.
fn rosenbrock_cost(x1: f64, x2: f64) -> f64 {
    half_squared_norm(&Rosenbrock.residuals(&Vector::from_vec(vec![x1, x2])).unwrap())
}

#[test]
fn rosenbrock_with_a_bound_excluding_the_minimiser_ends_on_the_bound() {
    // With x ≤ 0.5 the minimiser is (0.5, 0.25): on the valley x₂ = x₁² the cost is
    // ½(1 − x₁)², decreasing up to the bound; x₂ ≤ 0.5 is not active there.
    let start = Vector::from_vec(vec![-1.2, 0.4]);
    let given = options(&[("lower", "-2"), ("upper", "0.5")]);
    let record = run_backend::<Qp, _>(&given, &Rosenbrock, Start::new(&start, 0)).unwrap();
    // Converged on the bound is `at-bound`, with the parameter and side named.
    assert_eq!(
        record.termination.status,
        TerminationStatus::AtBound,
        "{:?}",
        record.termination
    );
    assert!(
        record
            .termination
            .message
            .starts_with("parameters on a bound: x0 (upper); back end said: "),
        "{}",
        record.termination.message
    );
    let x = Vector::from_vec(record.parameters.clone());
    assert_eq!(x[0], 0.5);
    assert!((x[1] - 0.25).abs() < 1e-8, "{x}");
    assert!((record.final_cost - 0.125).abs() < 1e-12);
    // KKT: the gradient pushes against the active upper bound, and vanishes along x₂.
    let gradient = Rosenbrock.jacobian(&x).unwrap().transpose() * Rosenbrock.residuals(&x).unwrap();
    assert!(gradient[0] < -0.1 && gradient[1].abs() < 1e-7, "{gradient}");
    // No feasible point on a fine grid nearby is lower.
    for a in 0..=100 {
        for b in 0..=200 {
            let (x1, x2) = (0.4 + 0.001 * a as f64, 0.15 + 0.001 * b as f64);
            assert!(
                rosenbrock_cost(x1, x2) >= record.final_cost - 1e-12,
                "({x1}, {x2})"
            );
        }
    }
}

#[test]
fn a_parameter_fixed_by_equal_bounds_stays_fixed() {
    // b₂ fixed at its certified value: b₁ is then a linear least-squares fit,
    // b₁ = Σ yᵢ(1 − e⁻ᵇ²ˣⁱ) / Σ (1 − e⁻ᵇ²ˣⁱ)².
    let b2 = Misra1a::CERTIFIED[1];
    let (num, den) = MISRA1A_DATA.iter().fold((0.0, 0.0), |(num, den), (x, y)| {
        let u = 1.0 - (-b2 * x).exp();
        (num + y * u, den + u * u)
    });
    let problem = Misra1a::new();
    let counters = Counters::default();
    let evaluator = Evaluator::new(&problem, &counters);
    let bounds = Bounds {
        lower: Vector::from_vec(vec![0.0, b2]),
        upper: Vector::from_vec(vec![1000.0, b2]),
    };
    let start = Vector::from_vec(vec![250.0, b2]);
    let outcome = minimize(&evaluator, &start, &bounds, &Options::default()).unwrap();
    assert_eq!(outcome.termination.status, TerminationStatus::Converged);
    assert_eq!(outcome.x[1], b2);
    assert!(
        log_relative_error(outcome.x[0], num / den) >= 10.0,
        "{} vs {}",
        outcome.x[0],
        num / den
    );
}

/// r = A x − b, a linear problem at the scale of calibration errors (1e-3).
struct Linear {
    a: Matrix,
    b: Vector,
}

impl Linear {
    fn new() -> Self {
        let a = Matrix::from_fn(12, 3, |i, j| {
            ((i * 7 + j * 3) % 5) as f64 - 2.0 + 0.1 * (i + j) as f64
        });
        let truth = Vector::from_vec(vec![1e-3, -2e-3, 3e-3]);
        let noise = Vector::from_fn(12, |i, _| 1e-6 * (((i * 5) % 7) as f64 - 3.0));
        let b = &a * truth + noise;
        Linear { a, b }
    }
}

impl Residuals for Linear {
    fn num_params(&self) -> usize {
        3
    }
    fn num_residuals(&self) -> usize {
        12
    }
    fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError> {
        Ok(&self.a * x - &self.b)
    }
}

impl Jacobian for Linear {
    fn jacobian(&self, _x: &Vector) -> Result<Matrix, ProblemError> {
        Ok(self.a.clone())
    }
}

#[test]
fn a_linear_problem_at_calibration_scale_is_solved_to_the_normal_equations_answer() {
    let problem = Linear::new();
    let exact = (problem.a.transpose() * &problem.a)
        .cholesky()
        .unwrap()
        .solve(&(problem.a.transpose() * &problem.b));
    let counters = Counters::default();
    let evaluator = Evaluator::new(&problem, &counters);
    let bounds = Bounds {
        lower: Vector::from_element(3, -0.005),
        upper: Vector::from_element(3, 0.005),
    };
    let outcome = minimize(&evaluator, &Vector::zeros(3), &bounds, &Options::default()).unwrap();
    assert_eq!(
        outcome.termination.status,
        TerminationStatus::Converged,
        "{:?}",
        outcome.termination
    );
    for i in 0..3 {
        assert!(
            log_relative_error(outcome.x[i], exact[i]) >= 8.0,
            "{} vs {exact}",
            outcome.x
        );
    }
}

#[test]
fn bounds_that_are_inverted_or_exclude_the_start_are_rejected() {
    assert!(matches!(
        read_options::<Qp>(&options(&[("lower", "1"), ("upper", "-1")])),
        Err(SolverError::InvalidOption { option, .. }) if option == "lower"
    ));
    let inverted_group = options(&[("group-bounds", "default=1:-1")]);
    assert!(matches!(
        run_backend::<Qp, _>(&inverted_group, &Rosenbrock, Start::new(&Vector::zeros(2), 0)),
        Err(SolverError::Setup { reason, .. }) if reason.contains("lower bound")
    ));
    // The classical start (−1.2, 1) is outside the thesis's ±0.005 box given by the set-up.
    let thesis = Bounds::from_spec(-THESIS_BOUND, THESIS_BOUND, "", &Rosenbrock.parameters()).unwrap();
    let start = Rosenbrock::start();
    match run_backend::<Qp, _>(
        &OptionMap::new(),
        &Rosenbrock,
        Start::new(&start, 0).within(&thesis),
    ) {
        Err(SolverError::Setup { reason, .. }) => assert!(reason.contains("x0"), "{reason}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn invalid_and_unknown_options_are_rejected() {
    for (name, value) in [
        ("initial-radius", "0"),
        ("ftol", "-1"),
        ("xtol", "inf"),
        ("gtol", "x"),
        ("max-iterations", "0"),
    ] {
        match read_options::<Qp>(&options(&[(name, value)])) {
            Err(SolverError::InvalidOption { option, .. }) => assert_eq!(option, name),
            other => panic!("{name}={value}: {other:?}"),
        }
    }
    assert!(matches!(
        read_options::<Qp>(&options(&[("radius", "1")])),
        Err(SolverError::UnknownOption { .. })
    ));
    let (parsed, _) = read_options::<Qp>(&OptionMap::new()).unwrap();
    assert_eq!(parsed, Options::default());
}

#[test]
fn the_iteration_budget_is_a_status() {
    let given = options(&[WIDE[0], WIDE[1], ("max-iterations", "2")]);
    let record = run_backend::<Qp, _>(&given, &Rosenbrock, Start::new(&Rosenbrock::start(), 0)).unwrap();
    assert_eq!(record.termination.status, TerminationStatus::BudgetExhausted);
    assert_eq!(record.iterations, 2);
}
