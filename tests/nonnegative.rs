//! The fit with every joint compliance c ≥ 0 (`setup::nonnegative`, Lawson–Hanson's
//! active set) against its independent truth: the best of the fits with every subset
//! of the compliances held at 0 that end with none of the others below 0 (the
//! constrained optimum, by enumeration).

use mrrcal::setup::{nonnegative, unseen};
use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::gravity::Gravity;
use mrrcal_problems::io::robot_toml;
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_problems::params::{ParameterLayout, ParameterSpace};
use mrrcal_problems::simulate::{simulate_compliant, ComplianceSpec, Noise, SimulationSpec};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::Vector;
use mrrcal_solvers::registry;

const ARM: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/compliant_arm.toml");

/// The arm's position problem on a simulation without compliance (true c = 0): the
/// frame, three joint offsets, the tool point and the three loaded joints' compliances
/// free, so that noise alone sends some compliance estimates below 0.
fn problem(seed: u64) -> CalibrationProblem {
    let robot = robot_toml::parse(&std::fs::read_to_string(ARM).unwrap(), ARM).unwrap();
    let gravity = Gravity::default();
    let spec = SimulationSpec {
        kind: MeasurementKind::Position,
        poses: 12,
        validation_poses: 0,
        error_sigma: 1e-3,
        base_errors: true,
        noise: Noise {
            position: 2e-4,
            rotation: 0.0,
        },
        seed,
    };
    let sim = simulate_compliant(&robot, None, &spec, &ComplianceSpec { sigma: 0.0, gravity }).unwrap();
    let space = ParameterSpace::of(&robot);
    let mut free: Vec<usize> = (0..6).collect();
    free.extend([1, 2, 3].map(|m| ParameterSpace::module_index(m, 5)));
    free.extend((0..3).map(|k| ParameterSpace::module_index(4, k)));
    free.extend([1, 2, 3].map(|m| space.compliance_index(m)));
    let layout = ParameterLayout::from_indices(space, free);
    CalibrationProblem::new(robot, layout, sim.data, Weights::default())
        .unwrap()
        .with_gravity(gravity)
}

/// Positions of the free compliances in the problem's layout.
fn compliances(problem: &CalibrationProblem) -> Vec<usize> {
    let layout = problem.layout();
    (0..layout.len())
        .filter(|&k| layout.compliance_of(k).is_some())
        .collect()
}

/// The constrained optimum by enumeration: the lowest cost of the fits with a subset of
/// the compliances held at 0 whose other compliances all end ≥ 0, and that subset.
fn enumerated_optimum(problem: &CalibrationProblem) -> (f64, Vec<usize>) {
    let c = compliances(problem);
    let x0 = Vector::zeros(problem.layout().len());
    let mut best = (f64::INFINITY, Vec::new());
    for mask in 0..1u32 << c.len() {
        let held: Vec<usize> = (0..c.len())
            .filter(|i| mask & (1 << i) != 0)
            .map(|i| c[i])
            .collect();
        let kept: Vec<usize> = (0..x0.len()).filter(|k| !held.contains(k)).collect();
        let reduced = unseen::without(problem, &held).unwrap();
        let fit = registry::run("lm", &OptionMap::new(), &reduced, &Vector::zeros(kept.len()), 1).unwrap();
        let feasible = kept
            .iter()
            .zip(&fit.parameters)
            .all(|(k, v)| !c.contains(k) || *v >= 0.0);
        if feasible && fit.final_cost < best.0 {
            best = (fit.final_cost, held);
        }
    }
    best
}

#[test]
fn the_active_set_reaches_the_enumerated_constrained_optimum() {
    let (mut constrained, mut kept_a_negative) = (0, 0);
    for seed in 1..=40 {
        let problem = problem(seed);
        let c = compliances(&problem);
        assert_eq!(c.len(), 3);
        let x0 = Vector::zeros(problem.layout().len());
        let free = registry::run("lm", &OptionMap::new(), &problem, &x0, 1).unwrap();
        let record = nonnegative::solve(&problem, None, "lm", &OptionMap::new(), &x0, 1).unwrap();
        assert!(
            c.iter().all(|&k| record.parameters[k] >= 0.0),
            "seed {seed}: {:?}",
            record.parameters
        );
        let (optimum, held) = enumerated_optimum(&problem);
        assert!(
            (record.final_cost - optimum).abs() <= 1e-9 * optimum,
            "seed {seed}: active set {:e}, enumeration {optimum:e}",
            record.final_cost
        );
        if c.iter().any(|&k| free.parameters[k] < 0.0) {
            constrained += 1;
            // The optimum keeps a compliance that the free fit sent below 0: holding every
            // negative compliance at once cannot reach it.
            if c.iter().any(|k| free.parameters[*k] < 0.0 && !held.contains(k)) {
                kept_a_negative += 1;
            }
            assert!(record.final_cost >= free.final_cost, "seed {seed}");
            assert!(
                record.notes.iter().any(|n| n.contains("held at 0")),
                "seed {seed}: {:?}",
                record.notes
            );
            // The work of every fit is counted: more than the unconstrained fit alone.
            assert!(
                record.jacobian_evaluations > free.jacobian_evaluations,
                "seed {seed}"
            );
        } else {
            assert_eq!(record.parameters, free.parameters, "seed {seed}: nothing to hold");
        }
    }
    assert!(
        constrained >= 20,
        "the condition binds on most seeds: {constrained} of 40"
    );
    assert!(kept_a_negative >= 1, "no seed needs a compliance freed again");
}
