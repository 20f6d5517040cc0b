//! Statistics a user can trust (docs/statistics.md), checked against simulations of
//! known σ: the estimated noise, the reported standard errors against the spread of
//! the estimates over many seeds, and the residual report's outlier flags against
//! rows corrupted on purpose.

mod common;

use common::{mrrcal, ok};
use mrrcal::calibration_run::{calibrate, uncertainty};
use mrrcal::setup::{prepare_problem, ModelSpec, Unseen};
use mrrcal_problems::builtin;
use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_problems::params::ModelErrors;
use mrrcal_problems::simulate::{simulate, Noise, SimulationSpec};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::Vector;

const SIGMA: f64 = 1e-4;

fn spec(seed: u64) -> SimulationSpec {
    SimulationSpec {
        kind: MeasurementKind::Position,
        poses: 60,
        validation_poses: 1,
        error_sigma: 0.003,
        base_errors: false,
        noise: Noise {
            position: SIGMA,
            rotation: 0.0,
        },
        seed,
    }
}

/// 200 seeds of arm6 position data with the same true errors and σ = 0.1 mm: σ̂ is
/// within 10 % of σ on average, and the standard deviation of each identified
/// parameter over the seeds is within 15 % of its mean reported standard error.
#[test]
fn standard_errors_match_the_spread_over_seeds() {
    let robot = builtin::arm6();
    let truth_errors: ModelErrors = simulate(&robot, None, &spec(1)).unwrap().errors;
    let model = ModelSpec {
        unseen: Unseen::Fix,
        ..ModelSpec::default()
    };
    let mut estimates: Vec<Vec<f64>> = Vec::new();
    let mut reported: Vec<Vec<f64>> = Vec::new();
    let mut sigmas = Vec::new();
    let mut names: Option<Vec<String>> = None;
    // The parameters the first seed's poses can see; every seed identifies those, so
    // that the estimates are of the same quantities.
    let first = simulate(&robot, Some(truth_errors.clone()), &spec(1000)).unwrap();
    let layout = prepare_problem(robot.clone(), &first.data, &model)
        .unwrap()
        .0
        .layout()
        .clone();
    for seed in 0..200 {
        let sim = simulate(&robot, Some(truth_errors.clone()), &spec(1000 + seed)).unwrap();
        let problem =
            CalibrationProblem::new(robot.clone(), layout.clone(), sim.data, Weights::default()).unwrap();
        let x0 = Vector::zeros(problem.layout().len());
        let run = calibrate(&problem, "lm", &OptionMap::new(), &x0, 1, None).unwrap();
        let x = Vector::from_column_slice(&run.record.parameters);
        let u = uncertainty(&problem, &x, false).unwrap();
        let labels: Vec<String> = u.standard_errors.iter().map(|(n, _)| n.clone()).collect();
        names.get_or_insert(labels);
        sigmas.push(u.sigma);
        estimates.push(run.record.parameters.clone());
        reported.push(u.standard_errors.iter().map(|(_, s)| *s).collect());
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let sigma_hat = mean(&sigmas);
    assert!(
        (sigma_hat / SIGMA - 1.0).abs() < 0.10,
        "σ̂ {sigma_hat:e} vs σ {SIGMA:e}"
    );
    let p = estimates[0].len();
    for k in 0..p {
        let values: Vec<f64> = estimates.iter().map(|e| e[k]).collect();
        let m = mean(&values);
        let spread = (values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (values.len() - 1) as f64).sqrt();
        let se = mean(&reported.iter().map(|r| r[k]).collect::<Vec<_>>());
        assert!(
            (spread / se - 1.0).abs() < 0.15,
            "{}: spread {spread:e}, reported standard error {se:e}",
            names.as_ref().unwrap()[k]
        );
    }
}

/// Three of 60 rows given 20 mm gross errors: the residual report flags exactly those
/// rows as outliers.
#[test]
fn residuals_flag_exactly_the_corrupted_rows() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    common::simulate(
        "arm6",
        &dir.path().join("sim"),
        &[
            "--kind",
            "pose",
            "--poses",
            "60",
            "--noise-pos",
            "1e-5",
            "--noise-rot",
            "1e-5",
            "--seed",
            "4",
        ],
    );
    let corrupted = [6usize, 18, 41];
    // Column 7 is x (after q1..q6).
    common::with_gross_errors(&d("sim/data.csv"), &d("bad.csv"), &corrupted, 6, 0.02);
    let stdout = ok(mrrcal(&[
        "calibrate",
        "--robot",
        "arm6",
        "--frame",
        "known",
        "--data",
        &d("bad.csv"),
        "--out",
        &d("cal.toml"),
        "--residuals",
        &d("res.csv"),
    ]));
    assert!(stdout.contains("flagged: 3 outlier"), "{stdout}");
    let flagged: Vec<usize> = std::fs::read_to_string(d("res.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .filter(|l| l.ends_with("outlier") || l.contains(",outlier "))
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(flagged, corrupted);
}

/// `--weight-column`: each row's σ weighs its position rows (w₁ = 1/σ). Three rows with
/// 20 mm gross errors and a σ of 100 mm barely count, and the fit reaches the noise
/// floor on validation; with equal σ they spoil it.
#[test]
fn per_row_sigma_weighs_each_measurement() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    common::simulate(
        "arm6",
        &dir.path().join("sim"),
        &[
            "--kind",
            "position",
            "--poses",
            "60",
            "--noise-pos",
            "1e-5",
            "--seed",
            "5",
        ],
    );
    let text = std::fs::read_to_string(d("sim/data.csv")).unwrap();
    let mut lines: Vec<String> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut fields: Vec<String> = line.split(',').map(String::from).collect();
        let bad = [6usize, 18, 41].contains(&(i + 1));
        if i == 0 {
            fields.push("sigma_mm".into());
        } else {
            if bad {
                let x: f64 = fields[6].parse().unwrap();
                fields[6] = format!("{}", x + 0.02);
            }
            fields.push(if bad { "100" } else { "0.01" }.into());
        }
        lines.push(fields.join(","));
    }
    std::fs::write(d("weighted.csv"), lines.join("\n") + "\n").unwrap();
    let (data, validation) = (d("weighted.csv"), d("sim/validation.csv"));
    let validation_after = |extra: &[&str], name: &str| {
        let (record, out) = (d(&format!("{name}.json")), d(&format!("{name}.toml")));
        let mut args = vec![
            "calibrate",
            "--robot",
            "arm6",
            "--frame",
            "known",
            "--data",
            &data,
            "--validation",
            &validation,
            "--out",
            &out,
            "--json",
            &record,
        ];
        args.extend_from_slice(extra);
        ok(mrrcal(&args));
        common::json(&record)["validation"]["after"]["rms_position"]
            .as_f64()
            .unwrap()
    };
    let weighted = validation_after(
        &["--weight-column", "sigma_mm", "--weight-unit", "mm"],
        "weighted",
    );
    let plain = validation_after(&[], "plain");
    assert!(weighted < 5e-5, "weighted fit: {weighted:e} m");
    assert!(
        plain > 10.0 * weighted,
        "plain {plain:e} vs weighted {weighted:e}"
    );
}

/// A fit with as many free parameters as measured values passes through every
/// measurement: `calibrate` says so loudly (warning, in the run record too), and with
/// enough postures it does not. arm6 position data, frame and tool unknown, `full`: 4
/// postures give 12 values, so the data can see only 12 of the free parameters.
#[test]
fn a_fit_without_degrees_of_freedom_is_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [("4", true), ("30", false)];
    for (poses, interpolates) in cases {
        let sim = common::simulate(
            "arm6",
            &dir.path().join(poses),
            &[
                "--kind",
                "position",
                "--poses",
                poses,
                "--seed",
                "3",
                "--base-errors",
            ],
        );
        let out = dir.path().join(format!("cal{poses}.toml"));
        let json = dir.path().join(format!("cal{poses}.json"));
        let output = mrrcal(&[
            "calibrate",
            "--robot",
            "arm6",
            "--data",
            &sim.data,
            "--frame",
            "unknown",
            "--out",
            out.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ]);
        let stderr = common::stderr(&output);
        ok(output);
        let warned = stderr.contains("warning: 12 measured values (4 measurements) for 12 free parameters");
        assert_eq!(warned, interpolates, "{poses} postures: {stderr}");
        let record: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let in_record = record["setup"]["warnings"].as_array().is_some_and(|w| {
            w.iter()
                .any(|w| w.as_str().unwrap().contains("passes through every measurement"))
        });
        assert_eq!(in_record, interpolates, "{poses} postures: {}", record["setup"]);
    }
}
