//! `cmaes`: CMA-ES with IPOP restarts reaches NIST's certified Misra1a values in a
//! box given by the set-up, is deterministic for a seed, says `at-bound` when the box
//! excludes the minimiser, and bounds its options.
mod common;

use common::{log_relative_error, Misra1a, Rosenbrock};
use mrrcal_solvers::backend::{read_options, run_backend, Start};
use mrrcal_solvers::bounds::Bounds;
use mrrcal_solvers::cmaes::Cmaes;
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::{Residuals, Vector};
use mrrcal_solvers::record::{RunRecord, TerminationStatus};

fn options(pairs: &[(&str, &str)]) -> OptionMap {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// The box b₁ ∈ [100, 400], b₂ ∈ [1e-4, 1e-3] around NIST's Misra1a solution.
fn misra1a_box() -> Bounds {
    Bounds {
        lower: Vector::from_column_slice(&[100.0, 1e-4]),
        upper: Vector::from_column_slice(&[400.0, 1e-3]),
    }
}

fn misra1a_run(given: &OptionMap, seed: u64) -> RunRecord {
    let bounds = misra1a_box();
    let start = Misra1a::start1();
    run_backend::<Cmaes, _>(given, &Misra1a::new(), Start::new(&start, seed).within(&bounds)).unwrap()
}

#[test]
fn misra1a_reaches_the_certified_values_in_a_box() {
    // NIST start 1 (500, 1e-4) is outside the box: the first run starts at its projection.
    let record = misra1a_run(&OptionMap::new(), 5);
    assert_eq!(
        record.termination.status,
        TerminationStatus::Converged,
        "{:?}",
        record.termination
    );
    for (estimate, certified) in record.parameters.iter().zip(Misra1a::CERTIFIED) {
        let lre = log_relative_error(*estimate, certified);
        assert!(lre >= 6.0, "{estimate} vs {certified}: LRE {lre}");
    }
    assert!(log_relative_error(record.final_cost, Misra1a::CERTIFIED_RSS / 2.0) >= 9.0);
    // Every evaluation is counted by the framework, within the budget; one history
    // record per generation, the best so far never worse.
    assert!(record.residual_evaluations <= 100_000 + 1000);
    assert_eq!(record.jacobian_evaluations, 0);
    assert_eq!(record.history.len(), record.iterations);
    assert!(record.history.windows(2).all(|w| w[1].cost <= w[0].cost));
    assert_eq!(record.diagnostics["runs"], 5.0);
}

#[test]
fn a_seed_gives_the_same_run_bit_for_bit() {
    let given = options(&[("restarts", "1"), ("max-evaluations", "3000")]);
    let a = misra1a_run(&given, 11).without_timing();
    let b = misra1a_run(&given, 11).without_timing();
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
    let c = misra1a_run(&given, 12).without_timing();
    assert_ne!(a.history, c.history);
}

#[test]
fn rosenbrock_in_a_box_that_excludes_the_minimiser_is_at_bound() {
    // With x₁ ≤ 0.5 the minimiser is (0.5, 0.25), on the bound.
    let given = options(&[("lower", "-2"), ("upper", "0.5")]);
    let start = Vector::from_vec(vec![-1.2, 0.4]);
    let record = run_backend::<Cmaes, _>(&given, &Rosenbrock, Start::new(&start, 3)).unwrap();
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
            .starts_with("parameters on a bound: x0 (upper)"),
        "{}",
        record.termination.message
    );
    assert_eq!(record.parameters[0], 0.5);
    assert!(
        (record.parameters[1] - 0.25).abs() < 1e-6,
        "{:?}",
        record.parameters
    );
    // Inside a box that holds it, the minimiser (1, 1) is found and not at a bound.
    let wide = options(&[("lower", "-2"), ("upper", "2")]);
    let record = run_backend::<Cmaes, _>(&wide, &Rosenbrock, Start::new(&start, 3)).unwrap();
    assert_eq!(
        record.termination.status,
        TerminationStatus::Converged,
        "{:?}",
        record.termination
    );
    let x = Vector::from_vec(record.parameters.clone());
    assert!((x - Rosenbrock::solution()).amax() < 1e-6);
    assert!(Rosenbrock.residuals(&Rosenbrock::solution()).unwrap().amax() == 0.0);
}

#[test]
fn options_are_bounded_and_checked_when_read() {
    for (name, value) in [
        ("population", "1000000000000"),
        ("population", "18446744073709551615"),
        ("sigma0", "0"),
        ("sigma0", "2"),
        ("restarts", "17"),
        ("max-evaluations", "0"),
        ("tol-fun", "-1"),
        ("cost", "median"),
    ] {
        match read_options::<Cmaes>(&options(&[(name, value)])) {
            Err(SolverError::InvalidOption { option, .. }) => assert_eq!(option, name, "{name}={value}"),
            other => panic!("{name}={value}: {other:?}"),
        }
    }
    // The population after the IPOP doublings is bounded too.
    let doubled = read_options::<Cmaes>(&options(&[("population", "50000"), ("restarts", "2")]));
    assert!(
        matches!(&doubled, Err(SolverError::InvalidOption { option, reason, .. })
            if option == "restarts" && reason.contains("100000")),
        "{doubled:?}"
    );
    let (_, used) = read_options::<Cmaes>(&OptionMap::new()).unwrap();
    assert_eq!(used["sigma0"], "0.3");
    assert_eq!(used["max-seconds"], "0");
    assert!(
        !used.contains_key("lower"),
        "box overrides are recorded only when given"
    );
}
