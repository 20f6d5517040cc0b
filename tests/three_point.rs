//! Measurement kinds other than full pose (docs/measurements.md): the three-point target of thesis
//! §3.3 (Fig. 3.6–3.7) with its three uses (`calibrate --three-point points | kabsch |
//! line-vectors`), and position-only data (the thesis's partial-pose case) through
//! every back end.
//!
//! Accuracy is judged against the simulation's truth, not against noisy data: the
//! calibrated and the true robot are compared at random joint values (tip position
//! and orientation), so that different measurement kinds are scored alike.

mod common;

use common::{mrrcal, ok, robot_file};
use mrrcal_problems::builtin;
use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::kinematics::Chain;
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_problems::params::ParameterLayout;
use mrrcal_problems::robot::Robot;
use mrrcal_problems::rotation::rotation_angle;
use mrrcal_problems::simulate::{random_joint_values, simulate, Noise, SimulationSpec};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::Vector;
use mrrcal_solvers::registry::{self, SOLVER_NAMES};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// RMS tip position error (m) and orientation error (rad) of `model` against `truth`
/// over 300 joint configurations drawn within the limits.
fn model_error(model: &Robot, truth: &Robot) -> (f64, f64) {
    let (a, b) = (Chain::new(model), Chain::new(truth));
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let (mut p, mut r) = (0.0, 0.0);
    let n = 300;
    for _ in 0..n {
        let q = random_joint_values(truth, &mut rng);
        let (ta, tb) = (a.tip(&q), b.tip(&q));
        p += (ta.position - tb.position).norm_squared();
        r += rotation_angle(&(ta.rotation * tb.rotation.transpose())).powi(2);
    }
    ((p / n as f64).sqrt(), (r / n as f64).sqrt())
}

const NOISE: f64 = 1e-5;
/// The orientation noise a three-point target of 5 cm arms gives with NOISE on its
/// centres: σ / 0.05 m. Full-pose data get this, so that both kinds carry the same
/// measurement quality ("equal noise on the centres").
const NOISE_ROTATION: f64 = NOISE / 0.05;
const METHODS: [&str; 3] = ["points", "kabsch", "line-vectors"];

/// MRR-1 (Table 6.1) with a scalene target: for an equilateral target (such as the
/// built-ins') the nearest rotation to the line-vector matrix of Eq. 3.53 is exactly
/// the Kabsch rotation, and the two conversions could not be told apart.
const ROBOT: &str = r#"
name = "MRR-1, scalene target"
[base]
position = [0.0, 0.0, 0.8]
[[module]]
joint = "revolute"
body = [0.5, 0.0, -0.15]
[[module]]
joint = "revolute"
body = [0.4, 0.0, 0.0]
[[module]]
joint = "prismatic"
body = [0.0, 0.0, 0.2]
pry = [0.0, 180.0, 0.0]
limits = [[0.0, 0.3]]
[target]
points = [[0.08, 0.0, 0.0], [0.0, 0.03, 0.0], [0.01, 0.01, 0.05]]
"#;

/// Per seed: model errors (position, orientation) of the three three-point methods,
/// of full-pose calibration, and of the nominal model; the line-vector orthogonality
/// loss (max over the measurements).
struct Case {
    three_point: [(f64, f64); 3],
    pose: (f64, f64),
    nominal: (f64, f64),
    line_vector_loss: f64,
    validation_after: [f64; 3],
}

fn case(seed: u64, dir: &Path) -> Case {
    let sub = |name: &str| dir.join(format!("{name}-{seed}"));
    let arg = |p: &Path| p.to_str().unwrap().to_string();
    let robot_path = dir.join("robot.toml");
    std::fs::write(&robot_path, ROBOT).unwrap();
    let robot = arg(&robot_path);
    let nominal = robot_file(&robot_path);
    let seed_text = seed.to_string();
    let simulate = |kind: &str, out: &Path, rotation_noise: f64| {
        common::simulate(
            &robot,
            out,
            &[
                "--kind",
                kind,
                "--poses",
                "30",
                "--noise-pos",
                &NOISE.to_string(),
                "--noise-rot",
                &rotation_noise.to_string(),
                "--seed",
                &seed_text,
            ],
        );
    };
    simulate("three-point", &sub("tp"), 0.0);
    simulate("pose", &sub("pose"), NOISE_ROTATION);
    let truth = robot_file(sub("tp").join("truth.toml"));
    // The seed draws the errors first: both kinds share the truth.
    assert_eq!(truth.modules, robot_file(sub("pose").join("truth.toml")).modules);
    let calibrate = |data: &Path, method: Option<&str>, name: &str| -> (Robot, serde_json::Value) {
        let out = dir.join(format!("{name}-{seed}.toml"));
        let json = dir.join(format!("{name}-{seed}.json"));
        let mut args = vec![
            "calibrate".to_string(),
            "--frame".into(),
            "known".into(),
            "--robot".into(),
            robot.clone(),
            "--data".into(),
            arg(&data.join("data.csv")),
            "--validation".into(),
            arg(&data.join("validation.csv")),
            "--out".into(),
            arg(&out),
            "--json".into(),
            arg(&json),
        ];
        if let Some(m) = method {
            args.extend(["--three-point".to_string(), m.to_string()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        ok(mrrcal(&args));
        (robot_file(&out), common::json(&json))
    };
    let mut three_point = [(0.0, 0.0); 3];
    let mut validation_after = [0.0; 3];
    let mut line_vector_loss = 0.0;
    for (i, m) in METHODS.iter().enumerate() {
        let (robot, rec) = calibrate(&sub("tp"), Some(m), m);
        three_point[i] = model_error(&robot, &truth);
        validation_after[i] = rec["validation"]["after"]["rms_position"].as_f64().unwrap();
        let notes = rec["setup"]["notes"].to_string();
        let loss = rec["setup"]["diagnostics"]["three_point_orthogonality_loss_max"].as_f64();
        match *m {
            "points" => {
                assert!(notes.contains("nine measured coordinates"), "{notes}");
                assert!(loss.is_none());
            }
            "kabsch" => assert!(
                loss.unwrap() < 1e-12,
                "Kabsch rotations are orthonormal: {loss:?}"
            ),
            _ => {
                // Eq. 3.53 under noise: R_m is not a rotation. Its loss is about
                // σ / (target size) and is reported in the run notes.
                let loss = loss.unwrap();
                assert!(loss > 1e-5 && loss < 1e-2, "line-vector loss {loss}");
                assert!(
                    notes.contains("loss of orthogonality") && notes.contains("Eq. 3.50"),
                    "{notes}"
                );
                line_vector_loss = loss;
            }
        }
    }
    let (pose_robot, _) = calibrate(&sub("pose"), None, "pose");
    Case {
        three_point,
        pose: model_error(&pose_robot, &truth),
        nominal: model_error(&nominal, &truth),
        line_vector_loss,
        validation_after,
    }
}

/// Three-point calibration reaches full-pose accuracy at equal measurement quality,
/// and of its three uses the direct nine-coordinate residual (the default) is the most
/// accurate; the thesis's line vectors (Eq. 3.53) lose accuracy with orthogonality.
#[test]
fn three_point_data_calibrate_as_well_as_full_pose_data() {
    let dir = tempfile::tempdir().unwrap();
    let seeds = [1u64, 2, 3, 4];
    let cases: Vec<Case> = seeds.iter().map(|&s| case(s, dir.path())).collect();
    let mean = |f: &dyn Fn(&Case) -> f64| cases.iter().map(f).sum::<f64>() / cases.len() as f64;
    for (seed, c) in seeds.iter().zip(&cases) {
        eprintln!(
            "seed {seed}: nominal {:.2e} m / {:.2e} rad; pose {:.2e} / {:.2e}; points {:.2e} / {:.2e}; \
             kabsch {:.2e} / {:.2e}; line-vectors {:.2e} / {:.2e} (loss {:.2e}); validation centres after: {:.2e} {:.2e} {:.2e}",
            c.nominal.0, c.nominal.1, c.pose.0, c.pose.1, c.three_point[0].0, c.three_point[0].1, c.three_point[1].0,
            c.three_point[1].1, c.three_point[2].0, c.three_point[2].1, c.line_vector_loss, c.validation_after[0],
            c.validation_after[1], c.validation_after[2]
        );
        // Every method calibrates: from millimetres to the noise level.
        for (method, error) in METHODS.iter().zip(&c.three_point) {
            assert!(error.0 < c.nominal.0 / 50.0, "seed {seed} {method}: {error:?}");
        }
    }
    let position = |m: usize| mean(&|c: &Case| c.three_point[m].0);
    let orientation = |m: usize| mean(&|c: &Case| c.three_point[m].1);
    let (pose_p, pose_r) = (mean(&|c: &Case| c.pose.0), mean(&|c: &Case| c.pose.1));
    eprintln!(
        "mean over seeds: pose {pose_p:.3e} m / {pose_r:.3e} rad; points {:.3e} / {:.3e}; kabsch {:.3e} / {:.3e}; line-vectors {:.3e} / {:.3e}",
        position(0), orientation(0), position(1), orientation(1), position(2), orientation(2)
    );
    // The default (points) reaches full-pose accuracy within 1.5×, position and orientation.
    assert!(position(0) <= 1.5 * pose_p && orientation(0) <= 1.5 * pose_r);
    // It is the most accurate of the three (the others convert the centres into a
    // pose first, and weight the orientation rows by w2 instead of by the data).
    assert!(position(0) <= position(1) && position(0) <= position(2));
    assert!(orientation(0) <= orientation(1) && orientation(0) <= orientation(2));
}

/// Position-only data (partial pose, §4.1.2) through every back end: each improves
/// the validation accuracy (small budgets for the global searches).
#[test]
fn position_only_data_calibrate_with_every_back_end() {
    let robot = builtin::mrr1();
    let spec = SimulationSpec {
        kind: MeasurementKind::Position,
        poses: 30,
        validation_poses: 30,
        error_sigma: 0.003,
        base_errors: false,
        noise: Noise {
            position: 1e-5,
            rotation: 0.0,
        },
        seed: 8,
    };
    let sim = simulate(&robot, None, &spec).unwrap();
    let layout = ParameterLayout::new(3, false, &[]).unwrap();
    let problem =
        CalibrationProblem::new(robot.clone(), layout, sim.data.clone(), Weights::default()).unwrap();
    let before = mrrcal_problems::accuracy::accuracy(&robot, &sim.validation).rms_position;
    let largest = sim
        .errors
        .modules
        .iter()
        .flatten()
        .fold(0.0f64, |a, e| a.max(e.abs()));
    eprintln!("largest injected error {largest:.4}");
    for name in SOLVER_NAMES {
        let options: OptionMap = match *name {
            "ga" => [
                ("population", "60"),
                ("generations", "120"),
                ("lower", "-0.02"),
                ("upper", "0.02"),
            ]
            .as_slice(),
            "ga-lm" => [("ga.population", "40"), ("ga.generations", "40")].as_slice(),
            "nelder-mead" => [("max-iterations", "4000")].as_slice(),
            // The bounded back ends search ±0.02: the thesis's box ±0.005 is narrower
            // than some of the injected errors (σ = 0.003; the largest here is printed
            // below), the default box (±0.05 m, ±0.1 rad) wider than the GA's budget.
            "qp" => [("lower", "-0.02"), ("upper", "0.02")].as_slice(),
            "pso" => [("lower", "-0.02"), ("upper", "0.02"), ("max-iterations", "300")].as_slice(),
            _ => [].as_slice(),
        }
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        let x0 = Vector::zeros(problem.layout().len());
        let run = registry::run(name, &options, &problem, &x0, 1).unwrap();
        let calibrated = problem.corrected_robot(&Vector::from_column_slice(&run.parameters));
        let after = mrrcal_problems::accuracy::accuracy(&calibrated, &sim.validation).rms_position;
        eprintln!(
            "{name}: validation RMS position {before:.3e} -> {after:.3e} m ({})",
            run.termination.message
        );
        // Local methods reach the noise level; the global searches, on their small
        // budgets, at least a five-fold improvement.
        let needed = if matches!(*name, "ga" | "nelder-mead" | "pso") {
            before / 5.0
        } else {
            1e-4
        };
        assert!(after < needed, "{name}: {before:.3e} -> {after:.3e}");
    }
}
