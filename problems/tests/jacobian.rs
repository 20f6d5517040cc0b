//! The analytic Jacobian of the calibration residual equals central finite
//! differences, for every joint type, a rotated base with its own error group, and
//! every measurement kind, at a non-zero parameter vector.

use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::joint::JointType;
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_problems::params::ParameterLayout;
use mrrcal_problems::robot::{Base, Module, Robot, Target};
use mrrcal_problems::simulate::{simulate, Noise, SimulationSpec};
use mrrcal_solvers::problem::{finite_difference_jacobian, Jacobian, Merit, Residuals, Vector};
use nalgebra::Vector3;

fn module(joint: JointType, body: [f64; 3], pry_deg: [f64; 3]) -> Module {
    Module {
        joint,
        body: Vector3::from(body),
        pry: Vector3::from(pry_deg.map(f64::to_radians)),
        limits: Module::default_limits(joint),
        ..Default::default()
    }
}

/// Every joint type, non-zero static angles, a rotated base, a tool offset.
fn every_joint_robot() -> Robot {
    Robot {
        name: "every-joint".into(),
        base: Base {
            position: Vector3::new(0.1, -0.2, 0.5),
            orientation: Vector3::new(10f64.to_radians(), -20f64.to_radians(), 30f64.to_radians()),
        },
        modules: vec![
            module(JointType::Revolute, [0.3, 0.05, 0.1], [5.0, -10.0, 15.0]),
            module(JointType::Cylindrical, [0.2, 0.0, 0.05], [90.0, 0.0, 0.0]),
            module(JointType::Universal, [0.0, 0.25, 0.0], [0.0, 45.0, -30.0]),
            module(JointType::Prismatic, [0.05, 0.0, 0.1], [0.0, 180.0, 0.0]),
            module(JointType::Spherical, [0.0, 0.0, 0.15], [-20.0, 0.0, 60.0]),
            module(JointType::Fixed, [0.02, 0.01, 0.08], [0.0, 0.0, 12.0]),
        ],
        target: Some(Target {
            points: [
                Vector3::new(0.05, 0.0, 0.0),
                Vector3::new(0.0, 0.05, 0.0),
                Vector3::new(0.0, 0.0, 0.05),
            ],
        }),
        reconfiguration: None,
        calibration: None,
    }
}

fn problem(kind: MeasurementKind, with_base: bool) -> CalibrationProblem {
    let robot = every_joint_robot();
    let spec = SimulationSpec {
        kind,
        poses: 6,
        validation_poses: 0,
        error_sigma: 0.01,
        base_errors: with_base,
        noise: Noise {
            position: 1e-4,
            rotation: 1e-4,
        },
        seed: 7,
    };
    let sim = simulate(&robot, None, &spec).unwrap();
    let layout = ParameterLayout::new(robot.modules.len(), with_base, &[]).unwrap();
    // Per-axis weights (docs/statistics.md) where the kind takes them.
    let weights = match kind {
        MeasurementKind::Distance | MeasurementKind::RelativePose => Weights::new(1.3, 0.7),
        _ => Weights {
            position_axes: Vector3::new(1.0, 2.5, 0.4),
            orientation_axes: Vector3::new(0.6, 1.0, 1.7),
            ..Weights::new(1.3, 0.7)
        },
    };
    CalibrationProblem::new(robot, layout, sim.data, weights).unwrap()
}

fn assert_jacobian_matches(problem: &CalibrationProblem) {
    let n = problem.num_params();
    // A non-zero point: the Jacobian must hold away from the nominal model too.
    let x = Vector::from_iterator(n, (0..n).map(|i| 0.004 * ((i as f64) * 1.7).sin()));
    let analytic = problem.jacobian(&x).unwrap();
    let numeric = finite_difference_jacobian(problem, &x, 1e-6).unwrap();
    for (j, parameter) in problem.parameters().iter().enumerate() {
        let a = analytic.column(j);
        let d = (a - numeric.column(j)).norm();
        let scale = a.norm().max(numeric.column(j).norm());
        // Relative 1e-6, plus the finite differences' own round-off floor
        // (ε·|r|/h ≈ 1e-16·1/1e-6) for columns that are exactly zero.
        assert!(
            d <= 1e-6 * scale + 1e-9,
            "{:?} column {} ({}): |analytic - fd| = {d:e}, |column| = {scale:e}",
            problem.dataset().kind,
            j,
            parameter.name
        );
    }
}

#[test]
fn pose_jacobian_matches_finite_differences_for_every_joint_type_and_the_base() {
    assert_jacobian_matches(&problem(MeasurementKind::Pose, true));
}

#[test]
fn position_jacobian_matches_finite_differences() {
    assert_jacobian_matches(&problem(MeasurementKind::Position, true));
}

#[test]
fn three_point_jacobian_matches_finite_differences() {
    assert_jacobian_matches(&problem(MeasurementKind::ThreePoint, true));
}

#[test]
fn distance_jacobian_matches_finite_differences() {
    assert_jacobian_matches(&problem(MeasurementKind::Distance, false));
}

/// The relative pose (thesis §7.4, the second Eq. 7.12) with the base free: its base
/// columns are zero (both tips move with the base), analytically and numerically.
#[test]
fn relative_pose_jacobian_matches_finite_differences_and_ignores_the_base() {
    let problem = problem(MeasurementKind::RelativePose, true);
    assert_jacobian_matches(&problem);
    let x = Vector::from_element(problem.num_params(), 0.002);
    let jacobian = problem.jacobian(&x).unwrap();
    for (j, parameter) in problem.parameters().iter().enumerate() {
        let norm = jacobian.column(j).norm();
        if parameter.name.starts_with("base") {
            assert!(norm < 1e-12, "{}: |column| = {norm:e}", parameter.name);
        }
    }
    assert!(jacobian.columns(6, problem.num_params() - 6).amax() > 0.1);
}

#[test]
fn residual_and_merit_vanish_at_the_true_errors_without_noise() {
    let robot = every_joint_robot();
    let spec = SimulationSpec {
        kind: MeasurementKind::Pose,
        poses: 5,
        validation_poses: 0,
        error_sigma: 0.003,
        base_errors: true,
        noise: Noise::default(),
        seed: 3,
    };
    let sim = simulate(&robot, None, &spec).unwrap();
    let layout = ParameterLayout::new(robot.modules.len(), true, &[]).unwrap();
    let x_true = layout.vector(&sim.errors);
    let problem = CalibrationProblem::new(robot, layout, sim.data, Weights::default()).unwrap();
    assert!(problem.residuals(&x_true).unwrap().amax() < 1e-14);
    assert!(problem.merit(&x_true).unwrap() < 1e-12);
    let zero = Vector::zeros(problem.num_params());
    assert!(problem.residuals(&zero).unwrap().amax() > 1e-4);
}
