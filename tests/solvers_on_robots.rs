//! Every back end on the calibration problem itself, held to validation poses that
//! were not used for identification (issue: interchangeable back ends).

use mrrcal::calibration_run::calibrate;
use mrrcal_problems::builtin;
use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::joint::JointType;
use mrrcal_problems::kinematics::Chain;
use mrrcal_problems::measurement::{Dataset, Measurement, MeasurementKind, Observation};
use mrrcal_problems::params::ParameterLayout;
use mrrcal_problems::robot::{Base, Module, Robot};
use mrrcal_problems::simulate::{simulate, Noise, Simulation, SimulationSpec};
use mrrcal_solvers::identifiability::{analyze, DEFAULT_RANK_TOLERANCE};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::{Jacobian, Merit, Vector};
use nalgebra::Vector3;

fn case(
    robot: &Robot,
    errors: Option<mrrcal_problems::params::ModelErrors>,
    base: bool,
    seed: u64,
) -> (CalibrationProblem, Simulation) {
    let spec = SimulationSpec {
        kind: MeasurementKind::Pose,
        poses: 50,
        validation_poses: 50,
        error_sigma: 0.003,
        base_errors: base,
        noise: Noise::default(),
        seed,
    };
    let sim = simulate(robot, errors, &spec).unwrap();
    let layout = ParameterLayout::new(robot.modules.len(), base, &[]).unwrap();
    let problem =
        CalibrationProblem::new(robot.clone(), layout, sim.data.clone(), Weights::default()).unwrap();
    (problem, sim)
}

fn options(pairs: &[(&str, &str)]) -> OptionMap {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

fn mrr1_table_6_3() -> (CalibrationProblem, Simulation) {
    case(&builtin::mrr1(), Some(builtin::table_6_3_errors()), false, 11)
}

#[test]
fn derivative_back_ends_reach_the_exact_model_on_noise_free_mrr1() {
    let (problem, sim) = mrr1_table_6_3();
    let x0 = Vector::zeros(problem.layout().len());
    for solver in ["lm", "ga-lm", "qp", "linear"] {
        let run = calibrate(&problem, solver, &OptionMap::new(), &x0, 1, Some(&sim.validation)).unwrap();
        let v = run.validation.unwrap();
        assert!(v.before.rms_position > 1e-3, "{solver}: millimetres before");
        assert!(
            v.after.rms_position < 1e-9,
            "{solver}: {} m",
            v.after.rms_position
        );
        assert!(
            v.after.rms_orientation.unwrap() < 1e-9,
            "{solver}: {:?} rad",
            v.after.rms_orientation
        );
        assert!(!run.failed, "{solver}: {:?}", run.record.termination);
    }
}

/// MRR-1 from pose data has rank 12 of 18. `lm` steps only in the identifiable
/// subspace of the start: every combination `analyze` finds invisible there keeps its
/// start value (0) exactly, and LM converges like Gauss–Newton (MINPACK over all 18
/// took 18 iterations, converging linearly while parameters drifted to 0.25 m).
#[test]
fn lm_leaves_the_invisible_combinations_at_the_start_and_converges_quadratically() {
    let (problem, sim) = mrr1_table_6_3();
    let x0 = Vector::zeros(problem.layout().len());
    let analysis = analyze(
        &problem.jacobian(&x0).unwrap(),
        &problem
            .layout()
            .parameters()
            .into_iter()
            .map(|p| p.name)
            .collect::<Vec<_>>(),
        DEFAULT_RANK_TOLERANCE,
    );
    assert_eq!((analysis.rank, analysis.num_params), (12, 18));
    let run = calibrate(&problem, "lm", &OptionMap::new(), &x0, 1, Some(&sim.validation)).unwrap();
    let x = Vector::from_column_slice(&run.record.parameters);
    for i in analysis.rank..analysis.num_params {
        let c = Vector::from_vec(analysis.singular_direction_coefficients(i));
        let moved = c.dot(&x).abs();
        assert!(moved < 1e-15, "invisible direction {i} moved by {moved:e}");
    }
    assert!(run.validation.unwrap().after.rms_position < 1e-9);
    assert!(run.record.iterations <= 6, "{} iterations", run.record.iterations);
    // The identifiable part alone accounts for errors of millimetres.
    assert!(x.amax() < 0.02, "largest correction {}", x.amax());
}

#[test]
fn derivative_free_back_ends_improve_validation_at_least_tenfold() {
    let (problem, sim) = mrr1_table_6_3();
    let x0 = Vector::zeros(problem.layout().len());
    for (solver, opts) in [
        ("nelder-mead", options(&[])),
        // The thesis's box (Fig. 6.8): the default box (±0.1 rad, ±0.05 m) is for real robots.
        (
            "ga",
            options(&[("generations", "400"), ("lower", "-0.005"), ("upper", "0.005")]),
        ),
        (
            "pso",
            options(&[("lower", "-0.015"), ("upper", "0.015"), ("max-iterations", "400")]),
        ),
    ] {
        let run = calibrate(&problem, solver, &opts, &x0, 1, Some(&sim.validation)).unwrap();
        let v = run.validation.unwrap();
        let gain = v.before.rms_position / v.after.rms_position;
        assert!(
            gain >= 10.0,
            "{solver}: {} -> {} m ({gain:.1}x)",
            v.before.rms_position,
            v.after.rms_position
        );
        let gain_r = v.before.rms_orientation.unwrap() / v.after.rms_orientation.unwrap();
        assert!(gain_r >= 10.0, "{solver}: orientation {gain_r:.1}x");
    }
}

/// Thesis §6.2, Fig. 6.9: the single configuration of Table 6.1 (q = 30°, 60°,
/// 0.2 m), one measured pose of the robot with the Table 6.3 errors; the GA with
/// the thesis's panel (population 50, 1500 generations, fitness limit 1e-5, bounds
/// ±0.005, w1 = w2 = 1) reaches fitness ≤ 1e-5.
#[test]
fn ga_with_thesis_defaults_reaches_the_fitness_limit_on_the_single_configuration() {
    let nominal = builtin::mrr1();
    let truth = builtin::table_6_3_errors().apply(&nominal);
    let q = vec![30f64.to_radians(), 60f64.to_radians(), 0.2];
    let tip = Chain::new(&truth).tip(&q);
    let data = Dataset {
        kind: MeasurementKind::Pose,
        name: "table-6.1-configuration".into(),
        measurements: vec![Measurement {
            line: 0,
            q,
            observation: Observation::Pose {
                position: tip.position,
                rotation: tip.rotation,
            },
            sigma: None,
        }],
    };
    let layout = ParameterLayout::new(3, false, &[]).unwrap();
    let problem = CalibrationProblem::new(nominal, layout, data, Weights::default()).unwrap();
    let x0 = Vector::zeros(18);
    let initial = problem.merit(&x0).unwrap();
    assert!(
        initial > 4e-3,
        "Fig. 6.9 starts near 4.5e-3 (mean fitness): {initial}"
    );
    let run = calibrate(&problem, "ga", &OptionMap::new(), &x0, 1, None).unwrap();
    let x = Vector::from_column_slice(&run.record.parameters);
    let fitness = problem.merit(&x).unwrap();
    assert!(
        fitness <= 1e-5,
        "best fitness {fitness} after {} generations",
        run.record.iterations
    );
    assert!(run.record.iterations <= 1500);
    assert_eq!(
        run.record.termination.status.as_str(),
        "converged",
        "{}",
        run.record.termination.message
    );
}

#[test]
fn stochastic_back_ends_are_byte_reproducible_from_the_seed() {
    let (problem, _) = mrr1_table_6_3();
    let x0 = Vector::zeros(problem.layout().len());
    for (solver, opts) in [
        ("ga", options(&[("generations", "60")])),
        ("ga-lm", options(&[("ga.generations", "30")])),
        ("nelder-mead", options(&[("max-iterations", "300")])),
    ] {
        let json = |seed| {
            let run = calibrate(&problem, solver, &opts, &x0, seed, None).unwrap();
            serde_json::to_string(&run.record.without_timing()).unwrap()
        };
        assert_eq!(json(5), json(5), "{solver}");
        if solver != "nelder-mead" {
            assert_ne!(json(5), json(6), "{solver}: the seed matters");
        }
    }
}

fn module(joint: JointType, body: [f64; 3], pry_deg: [f64; 3]) -> Module {
    Module {
        joint,
        body: Vector3::from(body),
        pry: Vector3::from(pry_deg.map(f64::to_radians)),
        limits: Module::default_limits(joint),
        ..Default::default()
    }
}

/// Cylindrical, universal and spherical joints and a rotated base whose own six
/// errors are identified too: LM recovers the pose accuracy on validation poses.
#[test]
fn lm_calibrates_robots_with_every_joint_type_and_a_rotated_base() {
    let robot = Robot {
        name: "mixed".into(),
        base: Base {
            position: Vector3::new(0.2, 0.1, 0.6),
            orientation: Vector3::new(15f64.to_radians(), -25f64.to_radians(), 40f64.to_radians()),
        },
        modules: vec![
            module(JointType::Cylindrical, [0.3, 0.0, 0.1], [0.0, 0.0, 0.0]),
            module(JointType::Universal, [0.25, 0.05, 0.0], [90.0, 0.0, 0.0]),
            module(JointType::Spherical, [0.0, 0.0, 0.2], [0.0, 30.0, -45.0]),
            module(JointType::Fixed, [0.01, 0.02, 0.1], [0.0, 0.0, 0.0]),
        ],
        target: None,
        reconfiguration: None,
        calibration: None,
    };
    let (problem, sim) = case(&robot, None, true, 21);
    let x0 = Vector::zeros(problem.layout().len());
    let run = calibrate(&problem, "lm", &OptionMap::new(), &x0, 1, Some(&sim.validation)).unwrap();
    let v = run.validation.unwrap();
    assert!(v.before.rms_position > 1e-3);
    assert!(v.after.rms_position < 1e-9, "{} m", v.after.rms_position);
    assert!(v.after.rms_orientation.unwrap() < 1e-9);
}
