//! `ga-lm`: a short GA run then Levenberg–Marquardt reaches NIST's certified Misra1a
//! values from a bounded global search, its phases add up to the run's totals, and
//! its options live under the `ga.` and `lm.` prefixes.
mod common;
mod ga_support;

use common::{log_relative_error, Misra1a};
use ga_support::Grouped;
use mrrcal_solvers::backend::{read_options, run_backend, Start};
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::ga_lm::GaLm;
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::record::TerminationStatus;

fn options(pairs: &[(&str, &str)]) -> OptionMap {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

fn misra1a() -> Grouped<Misra1a> {
    Grouped {
        problem: Misra1a::new(),
        groups: vec!["amplitude", "rate"],
    }
}

#[test]
fn misra1a_reaches_the_certified_values_and_phases_add_up() {
    let given = options(&[
        ("ga.group-bounds", "amplitude=100:400;rate=1e-4:1e-3"),
        ("ga.population", "30"),
        ("ga.generations", "40"),
    ]);
    // NIST start 1 is far from the solution; the GA does not use it.
    let record = run_backend::<GaLm, _>(&given, &misra1a(), Start::new(&Misra1a::start1(), 8)).unwrap();
    assert_eq!(
        record.termination.status,
        TerminationStatus::Converged,
        "{}",
        record.termination.message
    );
    for (estimate, certified) in record.parameters.iter().zip(Misra1a::CERTIFIED) {
        let digits = log_relative_error(*estimate, certified);
        assert!(digits >= 6.0, "{estimate} vs {certified}: {digits} digits");
    }
    assert!((2.0 * record.final_cost - Misra1a::CERTIFIED_RSS).abs() < 1e-8);

    let [ga, lm] = &record.phases[..] else {
        panic!("two phases: {:?}", record.phases)
    };
    assert_eq!((ga.name.as_str(), lm.name.as_str()), ("ga", "lm"));
    assert_eq!(ga.iterations + lm.iterations, record.iterations);
    assert_eq!(
        ga.residual_evaluations + lm.residual_evaluations,
        record.residual_evaluations
    );
    assert_eq!(
        ga.jacobian_evaluations + lm.jacobian_evaluations,
        record.jacobian_evaluations
    );
    assert_eq!(ga.jacobian_evaluations, 0, "the GA uses no Jacobian");
    assert_eq!(lm.final_cost, record.final_cost);
    assert!(
        ga.final_cost > lm.final_cost,
        "LM improves on the GA's least-absolute-deviation fit"
    );
    assert_eq!(ga.iterations, 40);
    assert!(record.termination.message.contains("GA phase"));
    // The history is the GA's 41 generation records followed by LM's.
    assert!(record.history[40].extra.contains_key("best-fitness"));
    assert!(record.history.len() > 41);
}

#[test]
fn options_are_read_under_their_phase_prefixes() {
    let (_, used) = read_options::<GaLm>(&options(&[("ga.population", "20"), ("lm.ftol", "1e-12")])).unwrap();
    assert_eq!(used["ga.population"], "20");
    assert_eq!(used["lm.ftol"], "1e-12");
    assert_eq!(
        used["ga.generations"], "100",
        "the GA phase's shorter default budget"
    );
    assert!(used.contains_key("ga.mutation-scale") && used.contains_key("lm.xtol"));

    for unknown in ["generations", "ga.ftol", "lm.generations", "ga.bogus"] {
        assert!(
            matches!(
                read_options::<GaLm>(&options(&[(unknown, "1")])),
                Err(SolverError::UnknownOption { option, .. }) if option == unknown
            ),
            "{unknown}"
        );
    }
    assert!(matches!(
        read_options::<GaLm>(&options(&[("ga.population", "0")])),
        Err(SolverError::InvalidOption { option, .. }) if option == "ga.population"
    ));
}
