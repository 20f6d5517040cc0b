//! Identifiability analysis (`mrrcal analyze`, `mrrcal::analysis`) against answers
//! derived by hand, and verified independently on MRR-1.
//!
//! One revolute module, base at the origin, θ_s = 0, body vector b: the tip is
//! p = Rz(Δs)·Rz(q)·(b + Δb). A yaw Δs of R_s moves it by Rz(q)(ẑ × b)Δs =
//! Rz(q)(−b_y, b_x, 0)Δs, which the body change Δb = (b_y, −b_x, 0)Δs undoes at every
//! q: from positions alone the direction (Δx, Δy, Δs) = (b_y, −b_x, 1) is invisible
//! (rank 5 of 6). The tip's orientation Rz(Δs + q) does see Δs (rank 6 of 6). For one
//! prismatic module p = R_s(b + Δb + q ẑ): the yaw about the slide axis moves it by
//! ẑ × b, constant, the same direction.

mod common;

use common::{assert_bad_input, json, mrrcal, ok};
use mrrcal::analysis::identifiability_of;
use mrrcal_problems::builtin;
use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::io::measurements_csv;
use mrrcal_problems::joint::JointType;
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_problems::params::ParameterLayout;
use mrrcal_problems::robot::{Base, Module, Robot};
use mrrcal_problems::simulate::{simulate, Noise, SimulationSpec};
use mrrcal_solvers::identifiability::NEGLIGIBLE_COLUMN;
use mrrcal_solvers::problem::{Jacobian, Matrix, Residuals, Vector};
use nalgebra::Vector3;

const BODY: [f64; 3] = [0.3, 0.1, 0.05];

fn one_module(joint: JointType) -> Robot {
    Robot {
        name: format!("one {}", joint.as_str()),
        base: Base {
            position: Vector3::zeros(),
            orientation: Vector3::zeros(),
        },
        modules: vec![Module {
            joint,
            body: Vector3::from(BODY),
            pry: Vector3::zeros(),
            limits: Module::default_limits(joint),
            ..Default::default()
        }],
        target: None,
        reconfiguration: None,
        calibration: None,
    }
}

fn problem(robot: &Robot, kind: MeasurementKind, poses: usize) -> CalibrationProblem {
    let spec = SimulationSpec {
        kind,
        poses,
        validation_poses: 0,
        error_sigma: 0.0,
        base_errors: false,
        noise: Noise::default(),
        seed: 4,
    };
    let data = simulate(robot, None, &spec).expect("simulates").data;
    let layout = ParameterLayout::new(robot.modules.len(), false, &[]).expect("layout");
    CalibrationProblem::new(robot.clone(), layout, data, Weights::default()).expect("problem")
}

#[test]
fn one_revolute_and_one_prismatic_module() {
    for joint in [JointType::Revolute, JointType::Prismatic] {
        let robot = one_module(joint);
        let pose = identifiability_of(&problem(&robot, MeasurementKind::Pose, 10), 1e-5, 1e-5, None);
        assert_eq!(
            (pose.identifiability.rank, pose.identifiability.num_params),
            (6, 6),
            "{joint:?} pose"
        );
        assert!(pose.identifiability.unidentifiable.is_empty());
        let position = identifiability_of(&problem(&robot, MeasurementKind::Position, 10), 1e-5, 1e-5, None);
        let id = &position.identifiability;
        assert_eq!(id.rank, 5, "{joint:?} position");
        assert_eq!(id.unidentifiable.len(), 1);
        // (Δx, Δy, Δs) = (b_y, −b_x, 1), the largest coefficient scaled to 1.
        let expected = [("m1.dx", BODY[1]), ("m1.dy", -BODY[0]), ("m1.ds", 1.0)];
        let largest = expected.iter().fold(0.0f64, |a, (_, c)| a.max(c.abs()));
        let terms = &id.unidentifiable[0].terms;
        assert_eq!(terms.len(), 3, "{}", id.unidentifiable[0]);
        for ((name, c), (want_name, want)) in terms.iter().zip(expected) {
            assert_eq!(name, want_name);
            assert!(
                (c - want / largest).abs() < 1e-9,
                "{name}: {c} vs {}",
                want / largest
            );
        }
        assert_eq!(id.unidentifiable[0].to_string(), "0.1·m1.dx − 0.3·m1.dy + m1.ds");
    }
}

/// The full-rank case's Cramér–Rao bound: one σ on every row, so the std of singular
/// direction i is σ/σᵢ; the predicted validation error is that of an independent
/// computation, √(mean trace(J_k (JᵀJ)⁻¹ J_kᵀ) σ²).
#[test]
fn cramer_rao_bound_and_predicted_validation_error_of_a_full_rank_case() {
    let robot = one_module(JointType::Revolute);
    let p = problem(&robot, MeasurementKind::Pose, 12);
    let sigma = 2e-5;
    let spec = SimulationSpec {
        kind: MeasurementKind::Pose,
        poses: 1,
        validation_poses: 9,
        error_sigma: 0.0,
        base_errors: false,
        noise: Noise::default(),
        seed: 8,
    };
    let validation = simulate(&robot, None, &spec).expect("simulates").validation;
    let report = identifiability_of(&p, sigma, sigma, Some(&validation));
    let id = &report.identifiability;
    assert_eq!(id.rank, 6);
    let j = p.jacobian(&Vector::zeros(6)).expect("evaluates");
    let cov = (j.transpose() * &j).try_inverse().expect("full rank") * (sigma * sigma);
    let vp =
        CalibrationProblem::new(robot, p.layout().clone(), validation, Weights::default()).expect("problem");
    let jv = vp.jacobian(&Vector::zeros(6)).expect("evaluates");
    let mean = |rows: std::ops::Range<usize>| {
        (0..9)
            .map(|i| {
                let block = jv.rows(6 * i + rows.start, rows.len());
                (block * &cov * block.transpose()).trace()
            })
            .sum::<f64>()
            / 9.0
    };
    let position = report.predicted_validation_rms_position.expect("predicted");
    let orientation = report.predicted_validation_rms_orientation.expect("predicted");
    assert!((position / mean(0..3).sqrt() - 1.0).abs() < 1e-9, "{position}");
    assert!(
        (orientation / mean(3..6).sqrt() - 1.0).abs() < 1e-9,
        "{orientation}"
    );
    let observed = report.predicted_observed_rms_position.expect("predicted");
    assert!((observed - (position * position + 3.0 * sigma * sigma).sqrt()).abs() < 1e-15);
    for (i, std) in report.direction_std.iter().enumerate() {
        assert!((std / (sigma / id.singular_values[i]) - 1.0).abs() < 1e-9);
    }
    for (j_index, std) in report.parameter_std.iter().enumerate() {
        let std = std.expect("every parameter identifiable");
        assert!((std / cov[(j_index, j_index)].sqrt() - 1.0).abs() < 1e-9);
    }
    assert!(report.to_markdown().contains("| numerical rank r | 6 of 6"));
}

/// Rank of the column-scaled J by nalgebra's QR with column pivoting: |R_kk| above
/// 1e-8·|R_00|, columns below `NEGLIGIBLE_COLUMN` of the largest taken as zero.
fn qr_rank(j: &Matrix) -> usize {
    let norms: Vec<f64> = j.column_iter().map(|c| c.norm()).collect();
    let largest = norms.iter().copied().fold(0.0, f64::max);
    let mut scaled = j.clone();
    for (k, n) in norms.iter().enumerate() {
        if *n > NEGLIGIBLE_COLUMN * largest {
            scaled.column_mut(k).unscale_mut(*n);
        } else {
            scaled.column_mut(k).fill(0.0);
        }
    }
    let r = scaled.col_piv_qr().r();
    let diagonal: Vec<f64> = r.diagonal().iter().map(|v| v.abs()).collect();
    diagonal.iter().filter(|&&d| d > 1e-8 * diagonal[0]).count()
}

/// `mrrcal simulate` 50 random MRR-1 poses, `mrrcal analyze --json`, then check the
/// reported ranks and directions against the Jacobian computed here.
#[test]
fn mrr1_pose_and_position_data_through_the_command_line() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let mut ranks = Vec::new();
    for kind in ["pose", "position"] {
        let out = dir.path().join(kind);
        let sim = common::simulate("mrr1", &out, &["--kind", kind, "--poses", "50", "--seed", "3"]);
        let data = &sim.data;
        let json_path = out.join("analysis.json");
        let text = ok(mrrcal(&[
            "analyze",
            "--frame",
            "known",
            "--robot",
            "mrr1",
            "--data",
            data,
            "--validation",
            &sim.validation,
            "--json",
            json_path.to_str().unwrap(),
        ]));
        assert!(
            text.contains("unidentifiable directions") && text.contains("predicted RMS position error"),
            "{text}"
        );
        let report = json(&json_path);
        let id = &report["identifiability"];
        let rank = id["rank"].as_u64().unwrap() as usize;
        let directions = id["unidentifiable"].as_array().unwrap();
        assert_eq!(rank + directions.len(), 18);

        // Independently: the Jacobian of the same data, here.
        let robot = builtin::mrr1();
        let dataset =
            measurements_csv::parse(&std::fs::read_to_string(data).unwrap(), "data.csv", &robot).unwrap();
        let layout = ParameterLayout::new(3, false, &[]).unwrap();
        let problem = CalibrationProblem::new(robot, layout, dataset, Weights::default()).unwrap();
        let j = problem.jacobian(&Vector::zeros(18)).unwrap();
        assert_eq!(qr_rank(&j), rank, "{kind}: QR rank");
        let names: Vec<String> = problem.parameters().into_iter().map(|p| p.name).collect();
        let mut pivots = Vec::new();
        for d in directions {
            let terms = d["terms"].as_array().unwrap();
            let mut x = Vector::zeros(18);
            let mut weight = 0.0;
            for t in terms {
                let (name, c) = (t[0].as_str().unwrap(), t[1].as_f64().unwrap());
                let k = names.iter().position(|n| n == name).unwrap();
                x[k] = c;
                weight += c.abs() * j.column(k).norm();
            }
            // J·v = 0, relative to the size of the columns it combines (a column of
            // round-off, below NEGLIGIBLE_COLUMN of the largest, counts as zero).
            let largest = j.column_iter().map(|c| c.norm()).fold(0.0, f64::max);
            let floor = NEGLIGIBLE_COLUMN * largest * x.amax();
            assert!(
                (&j * &x).norm() <= 1e-10 * weight + floor,
                "{kind}: J·v = {:e} for {d}",
                (&j * &x).norm()
            );
            assert!(terms.len() <= 4, "{kind}: {d} is not sparse");
            pivots.push(terms[0][0].as_str().unwrap().to_string());
        }
        // Independent: each direction's first parameter appears in no other direction.
        for (i, p) in pivots.iter().enumerate() {
            for (k, d) in directions.iter().enumerate() {
                let involves = d["terms"].as_array().unwrap().iter().any(|t| t[0] == p.as_str());
                assert_eq!(involves, i == k, "{kind}: {p} in direction {k}");
            }
        }
        ranks.push(rank);
    }
    // MRR-1's three parallel joint axes: 12 of 18 from poses; from positions the yaw
    // of the last module (about the tool axis through the measured point) is lost too.
    assert_eq!(ranks, [12, 11]);
}

#[test]
fn bad_input_exits_2_with_an_error_line() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let missing = dir.path().join("missing.csv");
    for args in [
        vec!["analyze", "--robot", "mrr1", "--data", missing.to_str().unwrap()],
        vec!["analyze", "--robot", "mrr1", "--data", "x.csv", "--bogus"],
        vec!["analyze", "--robot", "no-such-robot", "--data", "x.csv"],
    ] {
        assert_bad_input(&mrrcal(&args), &[]);
    }
    let data = common::simulate("mrr1", &dir.path().join("sim"), &["--poses", "5"]).data;
    for bad in [["--noise-pos", "-1"], ["--noise-rot", "nan"], ["--w1", "-2"]] {
        let assignment = format!("{}={}", bad[0], bad[1]);
        let o = mrrcal(&[
            "analyze",
            "--frame",
            "known",
            "--robot",
            "mrr1",
            "--data",
            &data,
            &assignment,
        ]);
        assert_bad_input(&o, &[bad[0]]);
    }
    // Missing directories are made (docs/outputs.md); a file in the way is an error.
    std::fs::write(dir.path().join("a-file"), "").unwrap();
    let json = dir.path().join("a-file").join("a.json");
    let o = mrrcal(&[
        "analyze",
        "--frame",
        "known",
        "--robot",
        "mrr1",
        "--data",
        &data,
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_bad_input(&o, &[]);
    assert!(!json.exists());
}

/// Fixing parameters changes what is analysed: with the six null-space pivots of the
/// pose data fixed, MRR-1 is of full rank.
#[test]
fn fixing_the_pivots_leaves_a_full_rank_problem() {
    let robot = builtin::mrr1();
    let p = problem(&robot, MeasurementKind::Pose, 30);
    let report = identifiability_of(&p, 1e-5, 1e-5, None);
    let fixed: Vec<String> = report
        .identifiability
        .unidentifiable
        .iter()
        .map(|c| c.terms[0].0.clone())
        .collect();
    let layout = ParameterLayout::new(3, false, &fixed).unwrap();
    let reduced = CalibrationProblem::new(robot, layout, p.dataset().clone(), Weights::default()).unwrap();
    let again = identifiability_of(&reduced, 1e-5, 1e-5, None);
    assert_eq!(
        (again.identifiability.rank, again.identifiability.num_params),
        (12, 12)
    );
    assert_eq!(reduced.num_params(), 12);
}

/// The predicted validation error is what calibrations from noisy data achieve: over
/// many simulated MRR-1 cases (noise σ = 1e-5 on positions and rotations, rank 12 of
/// 18), the RMS position and orientation errors of `lm`'s calibrated model on
/// noise-free validation poses match the Cramér–Rao prediction (300 cases agree to
/// 2.5%; these 40 to the sampling error of about 5%).
#[test]
fn predicted_validation_error_matches_monte_carlo_calibrations() {
    use mrrcal_problems::accuracy::accuracy;
    use mrrcal_problems::kinematics::Chain;
    use mrrcal_problems::measurement::Observation;
    let robot = builtin::mrr1();
    let sigma = 1e-5;
    let (mut predicted, mut observed) = ([0.0; 2], [0.0; 2]);
    let cases = 40;
    for seed in 0..cases {
        let spec = SimulationSpec {
            kind: MeasurementKind::Pose,
            poses: 50,
            validation_poses: 50,
            error_sigma: 0.003,
            base_errors: false,
            noise: Noise {
                position: sigma,
                rotation: sigma,
            },
            seed,
        };
        let sim = simulate(&robot, None, &spec).expect("simulates");
        let truth = Chain::new(&sim.truth);
        let mut validation = sim.validation.clone();
        for m in &mut validation.measurements {
            let tip = truth.tip(&m.q);
            m.observation = Observation::Pose {
                position: tip.position,
                rotation: tip.rotation,
            };
        }
        let layout = ParameterLayout::new(3, false, &[]).expect("layout");
        let problem =
            CalibrationProblem::new(robot.clone(), layout, sim.data, Weights::default()).expect("problem");
        let report = identifiability_of(&problem, sigma, sigma, Some(&validation));
        let record =
            mrrcal_solvers::registry::run("lm", &Default::default(), &problem, &Vector::zeros(18), 1)
                .expect("runs");
        let calibrated = problem.corrected_robot(&Vector::from_column_slice(&record.parameters));
        let achieved = accuracy(&calibrated, &validation);
        predicted[0] += report
            .predicted_validation_rms_position
            .expect("predicted")
            .powi(2);
        predicted[1] += report
            .predicted_validation_rms_orientation
            .expect("predicted")
            .powi(2);
        observed[0] += achieved.rms_position.powi(2);
        observed[1] += achieved.rms_orientation.expect("pose data").powi(2);
    }
    for k in 0..2 {
        let ratio = (observed[k] / predicted[k]).sqrt();
        assert!(
            (ratio - 1.0).abs() < 0.15,
            "{k}: observed/predicted RMS = {ratio}"
        );
    }
}

/// Without a stated noise level, `analyze` fits the data (calibrate's default solver,
/// the unseen parameters fixed) and takes σ̂² = ‖r‖² / (m − rank) from the residuals:
/// on simulated data of known σ, σ̂ is within 10 % of σ, and the Cramér–Rao standard
/// deviations and the predicted validation RMS are those of σ = σ̂ (the bound is
/// linear in σ: compared with the same analysis at a stated σ).
#[test]
fn sigma_is_estimated_from_the_residuals_when_no_noise_is_given() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let sigma = 1e-4;
    for (kind, seed) in [("pose", "5"), ("position", "6")] {
        let sim = common::simulate(
            "mrr1",
            &dir.path().join(kind),
            &[
                "--kind",
                kind,
                "--poses",
                "300",
                "--seed",
                seed,
                "--noise-pos",
                "1e-4",
                "--noise-rot",
                "1e-4",
            ],
        );
        let analyze = |extra: &[&str], name: &str| {
            let json = dir.path().join(kind).join(name);
            let mut args = vec![
                "analyze",
                "--robot",
                "mrr1",
                "--data",
                &sim.data,
                "--validation",
                &sim.validation,
                "--json",
                json.to_str().unwrap(),
            ];
            args.extend_from_slice(extra);
            let text = common::ok(mrrcal(&args));
            (text, common::json(&json))
        };
        let (text, estimated) = analyze(&[], "estimated.json");
        let e = &estimated["noise_estimate"];
        let (m, rank) = (e["residual_rows"].as_u64().unwrap(), e["rank"].as_u64().unwrap());
        assert!(
            text.contains(&format!("(m − rank = {m} − {rank} = {})", m - rank))
                && text.contains("estimated from the residuals"),
            "{kind}: {text}"
        );
        let sigma_hat = estimated["noise_position"].as_f64().unwrap();
        assert!(
            (sigma_hat / sigma - 1.0).abs() < 0.1,
            "{kind}: σ̂ = {sigma_hat:e}, σ = {sigma:e}"
        );
        assert_eq!(e["sigma"].as_f64().unwrap(), sigma_hat, "{kind}: unit weights");
        // The same analysis at a stated σ of twice σ̂: every standard deviation doubles.
        let stated = format!("{:e}", 2.0 * sigma_hat);
        let (_, given) = analyze(&["--noise-pos", &stated, "--noise-rot", &stated], "given.json");
        assert!(given.get("noise_estimate").is_none(), "{kind}: σ was given");
        let values = |v: &serde_json::Value, key: &str| -> Vec<f64> {
            v[key]
                .as_array()
                .unwrap()
                .iter()
                .filter_map(|x| x.as_f64())
                .collect()
        };
        let (a, b) = (
            values(&estimated, "parameter_std"),
            values(&given, "parameter_std"),
        );
        assert!(!a.is_empty() && a.len() == b.len(), "{kind}: {a:?} {b:?}");
        for (s_est, s_given) in a.iter().zip(&b) {
            assert!(
                (s_given / s_est - 2.0).abs() < 1e-9,
                "{kind}: {s_est:e} {s_given:e}"
            );
        }
        let rms = |v: &serde_json::Value| v["predicted_validation_rms_position"].as_f64().unwrap();
        assert!((rms(&given) / rms(&estimated) - 2.0).abs() < 1e-9, "{kind}");
        assert!(rms(&estimated) > 0.0, "{kind}");
    }
}
