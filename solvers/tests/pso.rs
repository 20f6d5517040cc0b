//! Back end `pso` against known minimisers (Rosenbrock in a box), its history and
//! counts, the start particle, reproducibility from the seed, and invalid options.
mod common;

use common::{Misra1a, Rosenbrock};
use mrrcal_solvers::backend::{read_options, run_backend, Start};
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::Vector;
use mrrcal_solvers::pso::Pso;
use mrrcal_solvers::record::TerminationStatus;

fn options(items: &[(&str, &str)]) -> OptionMap {
    items
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// Rosenbrock's valley in the box [−2, 2]², from the classical start.
fn rosenbrock(extra: &[(&str, &str)], seed: u64) -> mrrcal_solvers::record::RunRecord {
    let mut given = options(&[("lower", "-2"), ("upper", "2")]);
    given.extend(options(extra));
    run_backend::<Pso, _>(&given, &Rosenbrock, Start::new(&Rosenbrock::start(), seed)).unwrap()
}

#[test]
fn rosenbrock_in_a_box_reaches_the_minimiser() {
    // Without a reachable target cost (the default 0 is reached: the swarm lands on
    // (1, 1) exactly) the swarm runs its whole budget.
    let record = rosenbrock(&[("target-cost", "-1")], 1);
    assert_eq!(
        record.termination.status,
        TerminationStatus::BudgetExhausted,
        "{:?}",
        record.termination
    );
    let error = (Vector::from_vec(record.parameters.clone()) - Rosenbrock::solution()).amax();
    assert!(error < 1e-4, "{:?}", record.parameters);
    // Every iteration evaluates every particle once, after the start swarm.
    assert_eq!(record.iterations, 1000);
    assert_eq!(record.residual_evaluations, 40 * 1001);
    assert_eq!(record.history.len(), record.iterations + 1);
    for (k, entry) in record.history.iter().enumerate() {
        assert_eq!(entry.iteration, k);
    }
    // The swarm's best never gets worse.
    assert!(record.history.windows(2).all(|w| w[1].cost <= w[0].cost));
    assert_eq!(record.history.last().unwrap().cost, record.final_cost);
}

#[test]
fn the_start_is_a_particle_and_target_cost_stops_the_swarm() {
    // Started at the certified minimiser (cost RSS/2 = 0.0623) in a box of ±1000, only
    // the start particle is below 0.07: the target is reached at once, by the start.
    let problem = Misra1a::new();
    let record = run_backend::<Pso, _>(
        &options(&[("lower", "-1000"), ("upper", "1000"), ("target-cost", "0.07")]),
        &problem,
        Start::new(&Misra1a::certified(), 3),
    )
    .unwrap();
    assert_eq!(record.termination.status, TerminationStatus::Converged);
    assert!(
        record.termination.message.contains("target-cost"),
        "{}",
        record.termination.message
    );
    assert!(record.iterations <= 1, "{}", record.iterations);
    assert_eq!(Vector::from_vec(record.parameters), Misra1a::certified());
}

#[test]
fn runs_are_reproducible_from_the_seed() {
    let short = [("max-iterations", "50")];
    let a = rosenbrock(&short, 7);
    assert_eq!(a.without_timing(), rosenbrock(&short, 7).without_timing());
    assert_ne!(a.parameters, rosenbrock(&short, 8).parameters);
}

#[test]
fn invalid_options_are_rejected_before_any_work() {
    for (name, value) in [
        ("particles", "1"),
        ("max-iterations", "0"),
        ("inertia", "-0.5"),
        ("social", "nan"),
        ("cost", "median"),
    ] {
        match read_options::<Pso>(&options(&[(name, value)])) {
            Err(SolverError::InvalidOption { option, .. }) => assert_eq!(option, name),
            other => panic!("{name}={value}: {other:?}"),
        }
    }
    assert!(matches!(
        read_options::<Pso>(&options(&[("lower", "0.1"), ("upper", "-0.1")])),
        Err(SolverError::InvalidOption { option, .. }) if option == "lower"
    ));
    assert!(matches!(
        read_options::<Pso>(&options(&[("colour", "red")])),
        Err(SolverError::UnknownOption { .. })
    ));
    // A box so wide that the swarm's velocities would overflow is refused.
    assert!(matches!(
        run_backend::<Pso, _>(&options(&[("lower", "-1e300"), ("upper", "1e300")]), &Rosenbrock, Start::new(&Rosenbrock::start(), 0)),
        Err(SolverError::Setup { reason, .. }) if reason.contains("too wide")
    ));
    // Group bounds name groups the problem must have: a set-up error at the start.
    assert!(matches!(
        run_backend::<Pso, _>(
            &options(&[("group-bounds", "angle=-1:1")]),
            &Rosenbrock,
            Start::new(&Rosenbrock::start(), 0)
        ),
        Err(SolverError::Setup { .. })
    ));
}
