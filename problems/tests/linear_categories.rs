//! The conventional linearised calibration (thesis ch. 4) on MRR-1 with the errors of
//! Table 6.3, noise-free: the four categories of Table 4.1, the position error model
//! (§6.1), the orthogonality sacrifice of Eq. 4.30 and the quadrant sensitivity of
//! Eq. 4.22 (§3.1.3). Accuracy is judged on 50 held-out validation poses against the
//! true robot's measurements; the error-mapping matrix against finite differences
//! of the model's own compensation.

use mrrcal_problems::accuracy::{accuracy, Accuracy};
use mrrcal_problems::builtin;
use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::measurement::{Dataset, MeasurementKind};
use mrrcal_problems::params::{ModelErrors, ParameterLayout};
use mrrcal_problems::robot::{Robot, Target};
use mrrcal_problems::rotation::{pry_from_matrix, PryInverse};
use mrrcal_problems::simulate::{simulate, Noise, SimulationSpec};
use mrrcal_solvers::backend::{run_backend, Start};
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::linear::{ErrorModel, Linear, LinearConfig, LinearModel, LinearModelSource, RowKind};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::Vector;
use mrrcal_solvers::record::{RunRecord, TerminationStatus};
use nalgebra::Vector3;

/// A noise-free case: the problem of correcting `robot` from 50 measurements of
/// `robot` with Table 6.3's errors, and 50 validation measurements.
fn case(robot: Robot, kind: MeasurementKind) -> (CalibrationProblem, Dataset) {
    case_with(
        robot,
        kind,
        builtin::table_6_3_errors(),
        false,
        &[],
        Weights::default(),
    )
}

/// As [`case`] with the given true errors, free base parameters or not, fixed
/// parameters and weights.
fn case_with(
    robot: Robot,
    kind: MeasurementKind,
    errors: ModelErrors,
    with_base: bool,
    fixed: &[String],
    weights: Weights,
) -> (CalibrationProblem, Dataset) {
    let spec = SimulationSpec {
        kind,
        poses: 50,
        validation_poses: 50,
        error_sigma: 0.0,
        base_errors: false,
        noise: Noise::default(),
        seed: 7,
    };
    let sim = simulate(&robot, Some(errors), &spec).expect("simulation");
    let layout = ParameterLayout::new(robot.modules.len(), with_base, fixed).expect("layout");
    let problem = CalibrationProblem::new(robot, layout, sim.data, weights).expect("problem");
    (problem, sim.validation)
}

fn run(problem: &CalibrationProblem, options: &[(&str, &str)]) -> Result<RunRecord, SolverError> {
    let map: OptionMap = options
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    run_backend::<Linear, _>(
        &map,
        problem,
        Start::new(&Vector::zeros(problem.layout().len()), 1),
    )
}

fn validation_accuracy(problem: &CalibrationProblem, record: &RunRecord, validation: &Dataset) -> Accuracy {
    let x = Vector::from_column_slice(&record.parameters);
    accuracy(&problem.corrected_robot(&x), validation)
}

fn orthogonality_loss(record: &RunRecord) -> f64 {
    record.diagnostics["orthogonality-loss"]
}

fn summary(label: &str, record: &RunRecord, a: &Accuracy) {
    println!(
        "{label}: {} after {} iterations ({}), validation RMS position {:.3e} m, orientation {:.3e} rad, \
         orthogonality loss {:.3e}",
        record.termination.status.as_str(),
        record.iterations,
        record.termination.message,
        a.rms_position,
        a.rms_orientation.unwrap_or(f64::NAN),
        orthogonality_loss(record)
    );
}

/// MRR-1 on a base turned by R_pry(−135°, −30°, 0), with q1 ∈ [0°, 60°] and
/// q2 ∈ [30°, 90°]. Its nominal tip is Rx(−135°)Ry(−30°)Rz(a)Ry(180°), a = q1 + q2,
/// whose PRY angles are (45°, 30°, 180° − a) with 180° − a ∈ [30°, 150°]: inside Eq.
/// 4.22's valid range 0 ≤ θy ≤ 90°, 0 ≤ θx, θz ≤ 180°, with a margin of 30° that
/// Table 6.3's errors (< 0.4°) do not use up.
fn mrr1_inside_eq_4_22() -> Robot {
    let mut robot = builtin::mrr1();
    robot.base.orientation = Vector3::new((-135f64).to_radians(), (-30f64).to_radians(), 0.0);
    robot.modules[0].limits = vec![[0.0, 60f64.to_radians()]];
    robot.modules[1].limits = vec![[30f64.to_radians(), 90f64.to_radians()]];
    robot
}

/// Whether every measured tip rotation of `data` has PRY angles (Eq. 3.19/3.21,
/// valid on these) inside Eq. 4.22's range by at least `margin` radians.
fn all_inside_eq_4_22(data: &Dataset, margin: f64) -> bool {
    data.measurements.iter().all(|m| match &m.observation {
        mrrcal_problems::measurement::Observation::Pose { rotation, .. } => {
            let t = pry_from_matrix(rotation, PryInverse::Atan2PositiveRoot);
            let inside = |v: f64, hi: f64| v >= margin && v <= hi - margin;
            inside(t.x, std::f64::consts::PI)
                && inside(t.y, std::f64::consts::FRAC_PI_2)
                && inside(t.z, std::f64::consts::PI)
        }
        _ => false,
    })
}

/// Category 3 (the default: PRY update, differential error) on full-pose data
/// recovers the true robot: validation errors at rounding level. J has rank 12 of
/// 18: MRR-1's six-parameter model has six redundancies (Δz of all three modules move
/// the tip along z; Δx₃ = −Δx₂ and Δy₃ = Δy₂ share frame axes; Δs₁ and Δs₂ equal
/// Δs₃ plus a rotation of b_s,1 and b_s,2 about z), so Δg is the minimum-norm
/// equivalent of Table 6.3, not Table 6.3 itself.
#[test]
fn category_3_full_pose_reaches_the_true_robot() {
    let (problem, validation) = case(builtin::mrr1(), MeasurementKind::Pose);
    let record = run(&problem, &[]).unwrap();
    let a = validation_accuracy(&problem, &record, &validation);
    summary("category 3, full pose", &record, &a);
    assert_eq!(record.termination.status, TerminationStatus::Converged);
    assert!(a.rms_position < 1e-9, "{a:?}");
    assert!(a.rms_orientation.unwrap() < 1e-9, "{a:?}");
    assert!(orthogonality_loss(&record) < 1e-12);
    assert_eq!(record.diagnostics["rank"], 12.0);
}

/// §6.1: position-only calibration on position data converges in a few iterations
/// (the thesis: ≤ 6) to the true robot's positions.
#[test]
fn position_error_model_converges_in_few_iterations() {
    let (problem, validation) = case(builtin::mrr1(), MeasurementKind::Position);
    let record = run(&problem, &[("error-model", "position")]).unwrap();
    let a = validation_accuracy(&problem, &record, &validation);
    summary("position error model", &record, &a);
    assert_eq!(record.termination.status, TerminationStatus::Converged);
    assert!(a.rms_position < 1e-9, "{a:?}");
    assert!(record.iterations <= 10, "{} iterations", record.iterations);
    // On pose data the position model uses the position rows only (Eq. 4.5).
    let (pose_problem, pose_validation) = case(builtin::mrr1(), MeasurementKind::Pose);
    let record = run(&pose_problem, &[("error-model", "position")]).unwrap();
    assert!(validation_accuracy(&pose_problem, &record, &pose_validation).rms_position < 1e-9);
    let model = pose_problem
        .linear_model(
            &Vector::zeros(18),
            LinearConfig::category(ErrorModel::Position, 3).unwrap(),
        )
        .unwrap();
    let mut model = model;
    let lin = model.linearize().unwrap();
    assert_eq!(lin.error.len(), 3 * 50);
    assert!(lin.row_kinds.iter().all(|k| *k == RowKind::Position));
}

/// The full-pose model cannot be built on position data: a set-up error, not a run;
/// the default (`error-model=auto`) picks the position model there.
#[test]
fn full_pose_on_position_data_is_a_setup_error() {
    let (problem, validation) = case(builtin::mrr1(), MeasurementKind::Position);
    let record = run(&problem, &[]).unwrap();
    assert!(validation_accuracy(&problem, &record, &validation).rms_position < 1e-9);
    let err = run(&problem, &[("error-model", "pose")]).unwrap_err();
    assert!(matches!(err, SolverError::Setup { .. }), "{err}");
    assert!(err.to_string().contains("error-model=position"), "{err}");
}

/// Table 4.1, category 1 (Eq. 4.30 skew update) loses the orthogonality of the
/// static rotations — the thesis's "orthogonality sacrifice" — while category 3
/// (Eq. 4.29 PRY update) keeps them rotations to rounding.
#[test]
fn skew_update_sacrifices_orthogonality() {
    let (problem, validation) = case(builtin::mrr1(), MeasurementKind::Pose);
    let skew = run(&problem, &[("category", "1")]).unwrap();
    let pry = run(&problem, &[("category", "3")]).unwrap();
    summary(
        "category 1",
        &skew,
        &validation_accuracy(&problem, &skew, &validation),
    );
    summary(
        "category 3",
        &pry,
        &validation_accuracy(&problem, &pry, &validation),
    );
    let first_loss = skew.history[1].extra["orthogonality-loss"];
    println!("category 1 orthogonality loss after the first compensation: {first_loss:.3e}");
    assert!(first_loss > 1e-8);
    assert!(orthogonality_loss(&skew) > 1e-8, "{}", orthogonality_loss(&skew));
    assert!(orthogonality_loss(&pry) < 1e-12, "{}", orthogonality_loss(&pry));
}

/// §3.1.3, §4.2.2: with MRR-1's full ±180° joint ranges the tip PRY angles leave
/// Eq. 4.22's valid range (yaw 180° − (q1 + q2) goes negative, and θx = 180°,
/// θy = 0° sit on its edges), and category 4 (PRY inversion and update) does not
/// reach the true robot, while category 3 on the same data does; on poses whose tip
/// angles stay inside the range, category 4 converges too.
#[test]
fn pry_inversion_is_quadrant_sensitive() {
    let (problem, validation) = case(builtin::mrr1(), MeasurementKind::Pose);
    assert!(!all_inside_eq_4_22(problem.dataset(), 0.0));
    let cat4 = run(&problem, &[("category", "4")]).unwrap();
    let cat3 = run(&problem, &[("category", "3")]).unwrap();
    let a4 = validation_accuracy(&problem, &cat4, &validation);
    let a3 = validation_accuracy(&problem, &cat3, &validation);
    summary("full range, category 4", &cat4, &a4);
    summary("full range, category 3", &cat3, &a3);
    println!(
        "full range, category 4: {} of 50 poses mismatched by Eq. 4.22 at the start, {} at the end",
        cat4.history[0].extra["pry-inversion-mismatches"], cat4.diagnostics["pry-inversion-mismatches"]
    );
    assert!(a4.rms_position > 1e-6, "{a4:?}");
    assert!(cat4.diagnostics["pry-inversion-mismatches"] > 0.0);
    assert!(
        a3.rms_position < 1e-9 && a3.rms_orientation.unwrap() < 1e-9,
        "{a3:?}"
    );

    let (inside, inside_validation) = case(mrr1_inside_eq_4_22(), MeasurementKind::Pose);
    assert!(all_inside_eq_4_22(inside.dataset(), 20f64.to_radians()));
    let cat4 = run(&inside, &[("category", "4")]).unwrap();
    let a4 = validation_accuracy(&inside, &cat4, &inside_validation);
    summary("inside Eq. 4.22's range, category 4", &cat4, &a4);
    assert_eq!(cat4.termination.status, TerminationStatus::Converged);
    assert_eq!(cat4.diagnostics["pry-inversion-mismatches"], 0.0);
    assert!(
        a4.rms_position < 1e-9 && a4.rms_orientation.unwrap() < 1e-9,
        "{a4:?}"
    );
}

/// Full-pose calibration from three-point data, through the measured pose of
/// Eq. 3.50–3.53, reaches the true robot; the position model uses the nine centres.
#[test]
fn three_point_data_give_the_pose_of_eq_3_53() {
    let mut robot = builtin::mrr1();
    robot.target = Some(Target {
        points: [
            Vector3::new(0.05, 0.0, 0.0),
            Vector3::new(0.0, 0.05, 0.0),
            Vector3::new(0.0, 0.0, 0.05),
        ],
    });
    let (problem, validation) = case(robot, MeasurementKind::ThreePoint);
    for options in [&[][..], &[("error-model", "position")][..]] {
        let record = run(&problem, options).unwrap();
        let a = validation_accuracy(&problem, &record, &validation);
        summary(&format!("three-point {options:?}"), &record, &a);
        assert_eq!(record.termination.status, TerminationStatus::Converged);
        assert!(a.rms_position < 1e-9, "{a:?}");
    }
}

/// J is the derivative of the model along its own compensation: at the true robot
/// (ΔX = 0), column k of J equals −∂ΔX/∂Δg_k by central differences of
/// `compensate`, for every category (the Eq. 4.22 inversion on the in-range robot),
/// with the base's parameters free, a fixed parameter (m2.dr, whose true error is
/// then zero) and unequal weights.
#[test]
fn error_mapping_matrix_is_the_derivative_of_the_compensation() {
    let mut errors = builtin::table_6_3_errors();
    errors.modules[1][4] = 0.0;
    let weights = Weights::new(2.0, 0.5);
    for (robot, categories) in [(builtin::mrr1(), [1, 3]), (mrr1_inside_eq_4_22(), [2, 4])] {
        let fixed = ["m2.dr".to_string()];
        let (problem, _) = case_with(
            robot,
            MeasurementKind::Pose,
            errors.clone(),
            true,
            &fixed,
            weights,
        );
        let truth = problem.layout().vector(&errors);
        assert_eq!(truth.len(), 6 + 18 - 1);
        for category in categories {
            let config = LinearConfig::category(ErrorModel::FullPose, category).unwrap();
            let mut model = problem.linear_model(&truth, config).unwrap();
            let lin = model.linearize().unwrap();
            assert!(
                lin.error.amax() < 1e-12,
                "category {category}: ΔX = {:e}",
                lin.error.amax()
            );
            let h = 1e-6;
            for k in 0..model.num_params() {
                let shifted = |sign: f64| {
                    let mut m = problem.linear_model(&truth, config).unwrap();
                    let mut step = Vector::zeros(m.num_params());
                    step[k] = sign * h;
                    m.compensate(&step).unwrap();
                    m.linearize().unwrap().error
                };
                let derivative = (shifted(-1.0) - shifted(1.0)) / (2.0 * h);
                let difference = (derivative - lin.jacobian.column(k)).amax();
                assert!(
                    difference < 1e-7,
                    "category {category}, column {k}: {difference:e}"
                );
            }
        }
    }
}

/// Distance data (§7.4) under the position model: one row per pair, and the
/// calibrated model reproduces the held-out distances.
#[test]
fn distance_data_under_the_position_model() {
    let (problem, validation) = case(builtin::mrr1(), MeasurementKind::Distance);
    let record = run(&problem, &[("error-model", "position")]).unwrap();
    let a = validation_accuracy(&problem, &record, &validation);
    summary("distance, position model", &record, &a);
    assert_eq!(record.termination.status, TerminationStatus::Converged);
    assert!(a.rms_position < 1e-9, "{a:?}");
    assert!(matches!(
        run(&problem, &[("error-model", "pose")]),
        Err(SolverError::Setup { .. })
    ));
}
