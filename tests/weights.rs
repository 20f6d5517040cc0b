//! Weights in physical units per axis (`--sigma-pos σx,σy,σz`, docs/statistics.md):
//! with a measurement system much noisier along one axis, weighting each axis by its
//! own σ (generalised least squares) predicts held-out poses better than one σ for all.

mod common;

use common::{assert_bad_input, mrrcal, simulate};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// σ of the x, y and z coordinates added to the noise-free simulated positions (m).
const SIGMA: [f64; 3] = [1e-5, 1e-5, 4e-4];

/// `from` (a position CSV, x, y, z in the columns after `joints`) with Gaussian noise of
/// [`SIGMA`] added per axis, written to `to`.
fn with_anisotropic_noise(from: &str, to: &str, joints: usize, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normals = SIGMA.map(|s| Normal::new(0.0, s).unwrap());
    let text = std::fs::read_to_string(from).unwrap();
    let mut lines = text.lines();
    let mut out = vec![lines.next().unwrap().to_string()];
    for line in lines {
        let mut fields: Vec<String> = line.split(',').map(String::from).collect();
        for (axis, normal) in normals.iter().enumerate() {
            let v: f64 = fields[joints + axis].parse().unwrap();
            fields[joints + axis] = format!("{}", v + normal.sample(&mut rng));
        }
        out.push(fields.join(","));
    }
    std::fs::write(to, out.join("\n") + "\n").unwrap();
}

/// Calibrate arm6 on `data` with `sigma` options; the run record.
fn calibrate(
    dir: &std::path::Path,
    name: &str,
    data: &str,
    validation: &str,
    sigma: &[&str],
) -> serde_json::Value {
    let mut args = vec![
        "--robot",
        "arm6",
        "--frame",
        "known",
        "--data",
        data,
        "--validation",
        validation,
    ];
    args.extend_from_slice(sigma);
    common::calibrate_json(dir, name, &args).1
}

#[test]
fn per_axis_sigma_weighs_each_axis_and_predicts_better() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(
        "arm6",
        &dir.path().join("sim"),
        &[
            "--kind",
            "position",
            "--poses",
            "60",
            "--error-sigma",
            "0.001",
            "--seed",
            "8",
        ],
    );
    let noisy = dir.path().join("noisy.csv").to_str().unwrap().to_string();
    with_anisotropic_noise(&sim.data, &noisy, 6, 3);
    // The validation poses stay noise-free: their error is the model's alone.
    let isotropic = calibrate(
        dir.path(),
        "iso",
        &noisy,
        &sim.validation,
        &["--sigma-pos", "0.2mm"],
    );
    let per_axis = calibrate(
        dir.path(),
        "axes",
        &noisy,
        &sim.validation,
        &["--sigma-pos", "0.01mm,0.01mm,0.4mm"],
    );
    let rms = |r: &serde_json::Value| r["validation"]["after"]["rms_position"].as_f64().unwrap();
    assert!(
        rms(&per_axis) < 0.7 * rms(&isotropic),
        "per-axis {:e} m, isotropic {:e} m",
        rms(&per_axis),
        rms(&isotropic)
    );
    // The record states the weights; the per-axis factors make the rows 1/σ.
    let weights = &per_axis["setup"]["weights"];
    let w1 = weights["position"].as_f64().unwrap();
    let axes: Vec<f64> = weights["position_axes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(axes.len(), 3);
    for (a, s) in axes.iter().zip(SIGMA) {
        assert!((w1 * a * s - 1.0).abs() < 1e-9, "{weights}");
    }
    assert_eq!(
        isotropic["setup"]["weights"]["position_axes"],
        serde_json::json!([1.0, 1.0, 1.0])
    );
}

#[test]
fn per_axis_sigma_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cal.toml");
    let run = |robot: &str, data: &str, sigma: &str| {
        mrrcal(&[
            "calibrate",
            "--robot",
            robot,
            "--data",
            data,
            "--sigma-pos",
            sigma,
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let sim = simulate(
        "arm6",
        &dir.path().join("pos"),
        &["--kind", "position", "--poses", "10"],
    );
    assert_bad_input(
        &run("arm6", &sim.data, "1mm,2mm"),
        &["--sigma-pos", "has 2 values"],
    );
    assert_bad_input(&run("arm6", &sim.data, "1mm,-2mm,1mm"), &["--sigma-pos", "-2mm"]);
    let distance = simulate(
        "arm6",
        &dir.path().join("dist"),
        &["--kind", "distance", "--poses", "10"],
    );
    assert_bad_input(
        &run("arm6", &distance.data, "1mm,1mm,2mm"),
        &["per-axis σ", "not to distances"],
    );
    assert!(!out.exists());
}
