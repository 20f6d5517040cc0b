//! Every back end on degenerate calibration data: too few measurements, identical
//! poses, a singular configuration, measurements far from the model or of absurd
//! magnitude, nearly or entirely fixed parameters, wild start points, noise that
//! swamps the errors. Whatever the data, a run must give a setup `Err` or an honest
//! record: no panic, no hang, no NaN parameters reported as converged, no converged
//! status with a cost worse than the start, a message that says something, and the
//! same record for the same inputs and seed.

use mrrcal::calibration_run::{calibrate, CalibrationRun};
use mrrcal_problems::builtin;
use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::joint::JointType;
use mrrcal_problems::measurement::{Dataset, MeasurementKind, Observation};
use mrrcal_problems::params::{ModelErrors, ParameterLayout};
use mrrcal_problems::robot::Robot;
use mrrcal_problems::simulate::{simulate, Noise, SimulationSpec};
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::Vector;
use mrrcal_solvers::record::TerminationStatus;
use mrrcal_solvers::registry::SOLVER_NAMES;
use std::sync::{mpsc, Arc};
use std::time::Duration;

/// A run that takes longer than this is a hang (the budgets below finish in well
/// under a second on these problems).
const HANG: Duration = Duration::from_secs(30);

/// Small budgets for the population and simplex back ends, so that the file stays fast.
fn budget(solver: &str) -> OptionMap {
    let pairs: &[(&str, &str)] = match solver {
        "ga" => &[("generations", "30")],
        "ga-lm" => &[("ga.generations", "20")],
        "nelder-mead" => &[("max-iterations", "1500")],
        "pso" => &[("max-iterations", "40")],
        _ => &[],
    };
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

type Outcome = Result<CalibrationRun, SolverError>;

/// `solver` on `problem` from `x0` in a thread of its own: a panic or a run longer
/// than [`HANG`] fails the test, naming the case and the solver.
fn run_guarded(case: &str, solver: &'static str, problem: &Arc<CalibrationProblem>, x0: &Vector) -> Outcome {
    let (send, receive) = mpsc::channel();
    let (problem, x0) = (Arc::clone(problem), x0.clone());
    std::thread::spawn(move || {
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            calibrate(&problem, solver, &budget(solver), &x0, 7, None)
        }));
        let _ = send.send(outcome);
    });
    match receive.recv_timeout(HANG) {
        Ok(Ok(outcome)) => outcome,
        Ok(Err(_)) => panic!("{case}: {solver} panicked"),
        Err(_) => panic!("{case}: {solver} did not finish within {HANG:?}"),
    }
}

/// A comparable form of an outcome (the record without its wall time, as JSON, or
/// the error's text).
fn fingerprint(outcome: &Outcome) -> String {
    match outcome {
        Ok(run) => serde_json::to_string(&run.record.without_timing()).unwrap(),
        Err(e) => format!("error: {e}"),
    }
}

/// The standard every outcome is held to (see the file's doc comment).
fn assert_honest(case: &str, solver: &str, outcome: &Outcome, num_params: usize) {
    let run = match outcome {
        Err(e) => {
            assert!(!e.to_string().trim().is_empty(), "{case}: {solver}: empty error");
            return;
        }
        Ok(run) => run,
    };
    let r = &run.record;
    let what = format!(
        "{case}: {solver}: {} ({}), cost {:e} -> {:e}",
        r.termination.status.as_str(),
        r.termination.message,
        r.initial_cost,
        r.final_cost
    );
    assert!(!r.termination.message.trim().is_empty(), "{what}: empty message");
    for phase in &r.phases {
        assert!(
            !phase.termination.message.trim().is_empty(),
            "{what}: phase {} has an empty message",
            phase.name
        );
    }
    assert_eq!(r.parameters.len(), num_params, "{what}");
    if r.termination.status == TerminationStatus::Converged {
        assert!(
            r.parameters.iter().all(|v| v.is_finite()),
            "{what}: converged to non-finite parameters {:?}",
            r.parameters
        );
        assert!(r.final_cost.is_finite(), "{what}: converged to a non-finite cost");
        // False for a NaN start cost too: no convergence can be claimed from it.
        let round_off = 1e-12 * r.initial_cost + f64::MIN_POSITIVE;
        assert!(
            r.final_cost <= r.initial_cost + round_off,
            "{what}: converged to a cost worse than the start"
        );
    }
}

/// The back ends whose `converged` claims a stationary point that the same method
/// cannot leave, checked by [`assert_converged_is_final`] (see also
/// [`lm_converged_is_final_from_far_starts`]); `ga-lm` restarts with a fresh GA, and
/// the derivative-free back ends stop on a spread or a fitness limit.
const RESTARTED: &[&str] = &["linear", "lm", "qp"];

/// A converged run restarted from its own result finds no cost below half of its
/// final cost (beyond 1e-20, the round-off floor of a zero-residual fit): it was at
/// a stationary point, not merely stopped.
fn assert_converged_is_final(
    case: &str,
    solver: &'static str,
    problem: &Arc<CalibrationProblem>,
    outcome: &Outcome,
) {
    let Ok(run) = outcome else { return };
    if run.record.termination.status != TerminationStatus::Converged {
        return;
    }
    let x = Vector::from_column_slice(&run.record.parameters);
    let again = run_guarded(case, solver, problem, &x)
        .unwrap_or_else(|e| panic!("{case}: {solver}: restart from its converged result: {e}"));
    assert!(
        again.record.final_cost >= 0.5 * run.record.final_cost - 1e-20,
        "{case}: {solver}: converged at cost {:e} ({}), but a restart from there reached {:e}",
        run.record.final_cost,
        run.record.termination.message,
        again.record.final_cost
    );
}

/// Every back end on `problem` from `x0`, twice: each outcome honest, both runs
/// identical. Returns the first run's outcome of each back end.
fn every_solver(case: &str, problem: CalibrationProblem, x0: &Vector) -> Vec<(&'static str, Outcome)> {
    let n = problem.layout().len();
    let problem = Arc::new(problem);
    SOLVER_NAMES
        .iter()
        .map(|&solver| {
            let first = run_guarded(case, solver, &problem, x0);
            assert_honest(case, solver, &first, n);
            if RESTARTED.contains(&solver) {
                assert_converged_is_final(case, solver, &problem, &first);
            }
            let second = run_guarded(case, solver, &problem, x0);
            assert_eq!(
                fingerprint(&first),
                fingerprint(&second),
                "{case}: {solver}: the same inputs and seed gave different records"
            );
            (solver, first)
        })
        .collect()
}

/// Every back end from x = 0.
fn every_solver_from_zero(case: &str, problem: CalibrationProblem) -> Vec<(&'static str, Outcome)> {
    let x0 = Vector::zeros(problem.layout().len());
    every_solver(case, problem, &x0)
}

/// `poses` measurements of `nominal` with `errors` (drawn from N(0, `sigma`²) when
/// `None`) under `noise`.
fn data(
    nominal: &Robot,
    errors: Option<ModelErrors>,
    kind: MeasurementKind,
    poses: usize,
    sigma: f64,
    noise: Noise,
) -> Dataset {
    let spec = SimulationSpec {
        kind,
        poses,
        validation_poses: 0,
        error_sigma: sigma,
        base_errors: false,
        noise,
        seed: 3,
    };
    simulate(nominal, errors, &spec).unwrap().data
}

/// MRR-1 measured with the errors of Table 6.3, noise-free.
fn mrr1_data(kind: MeasurementKind, poses: usize) -> Dataset {
    data(
        &builtin::mrr1(),
        Some(builtin::table_6_3_errors()),
        kind,
        poses,
        0.0,
        Noise::default(),
    )
}

/// The problem of correcting `robot`'s module parameters (all free but `fixed`) from `data`.
fn problem_with(robot: Robot, data: Dataset, fixed: &[String]) -> CalibrationProblem {
    let layout = ParameterLayout::new(robot.modules.len(), false, fixed).unwrap();
    CalibrationProblem::new(robot, layout, data, Weights::default()).unwrap()
}

fn problem(robot: Robot, data: Dataset) -> CalibrationProblem {
    problem_with(robot, data, &[])
}

/// Every module parameter name of a robot of `modules` modules.
fn all_names(modules: usize) -> Vec<String> {
    ParameterLayout::new(modules, false, &[])
        .unwrap()
        .parameters()
        .into_iter()
        .map(|p| p.name)
        .collect()
}

#[test]
fn a_single_pose_or_position_for_eighteen_parameters() {
    for (case, kind) in [
        ("one pose (6 residuals)", MeasurementKind::Pose),
        ("one position (3 residuals)", MeasurementKind::Position),
        ("one three-point (9 residuals)", MeasurementKind::ThreePoint),
        ("one distance (1 residual)", MeasurementKind::Distance),
    ] {
        every_solver_from_zero(case, problem(builtin::mrr1(), mrr1_data(kind, 1)));
    }
}

#[test]
fn the_same_pose_twenty_times() {
    for kind in [MeasurementKind::Pose, MeasurementKind::Position] {
        let mut data = mrr1_data(kind, 1);
        data.measurements = vec![data.measurements[0].clone(); 20];
        every_solver_from_zero(
            &format!("one {} repeated 20 times", kind.as_str()),
            problem(builtin::mrr1(), data),
        );
    }
}

/// Joint ranges of zero width at q = 0, MRR-1's stretched singular configuration;
/// and a robot of fixed joints only (no joint variables at all).
#[test]
fn joint_ranges_of_zero_width_and_a_robot_without_joints() {
    let mut pinned = builtin::mrr1();
    for m in &mut pinned.modules {
        m.limits = vec![[0.0, 0.0]; m.limits.len()];
    }
    let mut rigid = builtin::mrr1();
    for m in &mut rigid.modules {
        m.joint = JointType::Fixed;
        m.limits.clear();
    }
    for (name, robot) in [("zero-width limits", pinned), ("fixed joints only", rigid)] {
        for kind in [MeasurementKind::Pose, MeasurementKind::Position] {
            let d = data(
                &robot,
                Some(builtin::table_6_3_errors()),
                kind,
                20,
                0.0,
                Noise::default(),
            );
            assert!(d.measurements.iter().all(|m| m.q.iter().all(|&q| q == 0.0)));
            every_solver_from_zero(&format!("{name}, {}", kind.as_str()), problem(robot.clone(), d));
        }
    }
}

/// Body errors of up to a metre and static rotations of 60–90° in the "truth": far
/// outside the linearisation and outside every box of ±0.005.
fn huge_errors() -> ModelErrors {
    ModelErrors {
        base: [0.0; 6],
        modules: vec![
            [1.0, -0.8, 0.6, 1.5, -1.2, 1.4],
            [-0.7, 1.1, -0.9, -1.3, 1.5, -1.0],
            [0.9, 0.5, -1.0, 1.1, 1.4, -1.5],
        ],
        compliance: vec![0.0; 3],
    }
}

#[test]
fn measurements_far_from_the_model() {
    for kind in [MeasurementKind::Pose, MeasurementKind::Position] {
        let d = data(
            &builtin::mrr1(),
            Some(huge_errors()),
            kind,
            20,
            0.0,
            Noise::default(),
        );
        every_solver_from_zero(
            &format!("errors of 1 m and 90°, {}", kind.as_str()),
            problem(builtin::mrr1(), d),
        );
    }
}

/// Measured positions a million metres away (finite, absurd), orientations as measured.
#[test]
fn measurements_of_absurd_magnitude() {
    for kind in [MeasurementKind::Pose, MeasurementKind::Position] {
        let mut d = mrr1_data(kind, 20);
        for m in &mut d.measurements {
            match &mut m.observation {
                Observation::Position(p) | Observation::Pose { position: p, .. } => *p *= 1e6,
                _ => unreachable!("position and pose data only"),
            }
        }
        every_solver_from_zero(
            &format!("positions of 1e6 m, {}", kind.as_str()),
            problem(builtin::mrr1(), d),
        );
    }
}

/// One free parameter: one the data see (m2.dy), and one that position data cannot
/// see at all (m3.ds, a rotation about the line through the tip: its Jacobian column
/// is round-off, ~1e-17).
#[test]
fn every_parameter_fixed_but_one() {
    let names = all_names(3);
    for free in ["m2.dy", "m3.ds"] {
        let fixed: Vec<String> = names.iter().filter(|n| *n != free).cloned().collect();
        for kind in [MeasurementKind::Pose, MeasurementKind::Position] {
            let p = problem_with(builtin::mrr1(), mrr1_data(kind, 20), &fixed);
            assert_eq!(p.layout().len(), 1);
            every_solver_from_zero(&format!("only {free} free, {}", kind.as_str()), p);
        }
    }
}

/// No free parameter: nothing to solve is a setup error for every back end.
#[test]
fn every_parameter_fixed_is_a_setup_error() {
    let p = problem_with(
        builtin::mrr1(),
        mrr1_data(MeasurementKind::Pose, 20),
        &["m1.*".into(), "m2.*".into(), "m3.*".into()],
    );
    assert!(p.layout().is_empty());
    for (solver, outcome) in every_solver_from_zero("no free parameter", p) {
        match outcome {
            Err(SolverError::Setup { reason, .. }) => assert!(reason.contains("no free parameters")),
            other => panic!("{solver}: {:?}", other.map(|run| run.record.termination)),
        }
    }
}

/// Start points far from the solution, and beyond overflow (a start cost of ∞).
#[test]
fn a_start_point_of_huge_entries() {
    let p = problem(builtin::mrr1(), mrr1_data(MeasurementKind::Pose, 20));
    for (case, value) in [("x0 = 1e3", 1e3), ("x0 = 1e300", 1e300)] {
        every_solver(case, p.clone(), &Vector::from_element(18, value));
    }
}

/// A NaN or infinite start entry is no point to start from: a setup error for every
/// back end (before, `pso` panicked and `ga-lm` claimed convergence from a NaN cost).
#[test]
fn a_start_point_that_is_not_finite_is_a_setup_error() {
    let p = problem(builtin::mrr1(), mrr1_data(MeasurementKind::Pose, 20));
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut x0 = Vector::zeros(18);
        x0[4] = bad;
        for (solver, outcome) in every_solver(&format!("x0 with {bad}"), p.clone(), &x0) {
            match outcome {
                Err(SolverError::Setup { reason, .. }) => {
                    assert_eq!(
                        reason,
                        format!("start value {bad} of parameter m1.dr is not finite")
                    )
                }
                other => panic!(
                    "{solver} from {bad}: {:?}",
                    other.map(|run| run.record.termination)
                ),
            }
        }
    }
}

/// Errors of 0.01 mm/mrad under noise of 5 cm and 0.3 rad.
#[test]
fn noise_much_larger_than_the_errors() {
    let noise = Noise {
        position: 0.05,
        rotation: 0.3,
    };
    for kind in [MeasurementKind::Pose, MeasurementKind::Position] {
        let d = data(&builtin::mrr1(), None, kind, 20, 1e-5, noise);
        every_solver_from_zero(
            &format!("noise swamps the errors, {}", kind.as_str()),
            problem(builtin::mrr1(), d),
        );
    }
}

/// Weights of zero (Eq. 5.4's w₁, w₂): every residual row, or every position or
/// orientation row, is zero whatever the parameters.
#[test]
fn weights_of_zero() {
    for (position, orientation) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)] {
        let weights = Weights::new(position, orientation);
        let layout = ParameterLayout::new(3, false, &[]).unwrap();
        let data = mrr1_data(MeasurementKind::Pose, 20);
        let p = CalibrationProblem::new(builtin::mrr1(), layout, data, weights).unwrap();
        every_solver_from_zero(&format!("w1 = {position}, w2 = {orientation}"), p);
    }
}

/// `lm` with `subspace=identifiable` steps in the subspace the Jacobian sees at a
/// round's start. Far from the start that subspace turns (at the same rank), and a
/// point stationary only within it is not a minimum: `lm` must go on from there
/// (before it did, it reported `converged` from x0 = 1e3 on 20 poses at cost 0.41,
/// max |cos(r, Jⱼ)| 0.023, where a restart reached 6e-19; with the errors of 1 m and
/// 90° on 20 positions at 1.5e-4, restart 1.4e-30).
#[test]
fn lm_converged_is_final_from_far_starts() {
    let far = problem(
        builtin::mrr1(),
        data(
            &builtin::mrr1(),
            Some(huge_errors()),
            MeasurementKind::Position,
            20,
            0.0,
            Noise::default(),
        ),
    );
    let poses = problem(builtin::mrr1(), mrr1_data(MeasurementKind::Pose, 20));
    for (case, p, x0) in [
        ("errors of 1 m and 90°, position", far, Vector::zeros(18)),
        ("x0 = 1e3", poses, Vector::from_element(18, 1e3)),
    ] {
        let p = Arc::new(p);
        let outcome = run_guarded(case, "lm", &p, &x0);
        assert_converged_is_final(case, "lm", &p, &outcome);
    }
}
