//! Robust loss (docs/statistics.md, "Robust loss"), through the `mrrcal` binary: on
//! arm6 pose data (σ = 1e-5) with 5 % of the rows given 20 mm gross errors, the robust
//! fit's validation RMS stays within 10 % of the clean fit's and the plain fit's does
//! not, at a given scale and at the default one (from a robust σ̂); on clean data every
//! loss is no worse than least squares (within 5 %).

mod common;

use common::{assert_bad_input, mrrcal};

/// Simulated arm6 pose data and validation poses in `dir`, and a copy of the data with
/// 20 mm added to x of 3 of its 60 rows (5 %).
fn data(dir: &std::path::Path) {
    let d = |name: &str| dir.join(name).to_str().unwrap().to_string();
    common::simulate(
        "arm6",
        &dir.join("sim"),
        &[
            "--kind",
            "pose",
            "--poses",
            "60",
            "--validation-poses",
            "40",
            "--noise-pos",
            "1e-5",
            "--noise-rot",
            "1e-5",
            "--seed",
            "4",
        ],
    );
    // Column 7 is x (after q1..q6).
    common::with_gross_errors(&d("sim/data.csv"), &d("bad.csv"), &[7, 27, 47], 6, 0.02);
}

/// Calibrate `data` with `extra` options; the validation RMS position after, and the JSON.
fn fit(dir: &std::path::Path, data: &str, extra: &[&str]) -> (f64, serde_json::Value) {
    let (data, validation) = (dir.join(data), dir.join("sim/validation.csv"));
    let mut args = vec![
        "--robot",
        "arm6",
        "--frame",
        "known",
        "--data",
        data.to_str().unwrap(),
        "--validation",
        validation.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let (_, run) = common::calibrate_json(dir, "cal", &args);
    let rms = run["validation"]["after"]["rms_position"].as_f64().unwrap();
    (rms, run)
}

#[test]
fn robust_loss_resists_gross_errors_and_costs_nothing_on_clean_data() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    data(p);
    let (clean, _) = fit(p, "sim/data.csv", &[]);
    let (plain, _) = fit(p, "bad.csv", &[]);
    assert!(
        plain > 1.1 * clean,
        "plain fit on bad rows {plain:e} vs clean {clean:e}"
    );
    // Scale 10 σ: the corrupted rows are 2000 σ out.
    let (robust, run) = fit(p, "bad.csv", &["--loss", "cauchy", "--loss-scale", "1e-4"]);
    assert!(
        robust < 1.1 * clean,
        "cauchy fit on bad rows {robust:e} vs clean {clean:e}"
    );
    // The linear method gets the loss as iteratively reweighted least squares.
    let (irls, _) = fit(
        p,
        "bad.csv",
        &["--loss", "cauchy", "--loss-scale", "1e-4", "--solver", "linear"],
    );
    assert!(
        irls < 1.1 * clean,
        "linear (IRLS) fit on bad rows {irls:e} vs clean {clean:e}"
    );
    // The run record states the loss and its scale.
    assert_eq!(run["setup"]["loss"]["loss"], "cauchy");
    assert_eq!(run["setup"]["loss"]["scale"].as_f64(), Some(1e-4));
    let decision = run["setup"]["decisions"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["setting"] == "loss")
        .unwrap();
    assert_eq!(decision["value"], "cauchy, scale 1.0000e-4");
    // The default scale comes from a robust σ̂ of fits under the loss (median of the
    // squared block norms over median χ²₆): σ̂ within 10 % of σ despite the bad rows, the
    // scale σ̂·√χ²(6, 0.99) ≈ 4.1 σ, and every loss as good as the clean fit.
    for loss in ["cauchy", "huber", "soft-l1"] {
        let (default_scale, run) = fit(p, "bad.csv", &["--loss", loss]);
        let scale = run["setup"]["loss"]["scale"].as_f64().unwrap();
        let sigma_hat = scale / 16.812f64.sqrt();
        assert!(
            (sigma_hat / 1e-5 - 1.0).abs() < 0.1,
            "{loss}: default scale {scale:e}"
        );
        assert!(
            default_scale < 1.1 * clean,
            "default-scale {loss} {default_scale:e} vs clean {clean:e}"
        );
    }
    // Clean data: no loss is worse than least squares by more than 5 %.
    for loss in ["huber", "soft-l1", "cauchy"] {
        for scale in [None, Some("1e-4")] {
            let mut extra = vec!["--loss", loss];
            extra.extend(scale.iter().flat_map(|s| ["--loss-scale", s]));
            let (rms, _) = fit(p, "sim/data.csv", &extra);
            assert!(
                rms < 1.05 * clean,
                "{loss} {scale:?} on clean data {rms:e} vs {clean:e}"
            );
        }
    }
}

#[test]
fn bad_loss_options_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    data(p);
    let d = |name: &str| p.join(name).to_str().unwrap().to_string();
    let run = |extra: &[&str]| {
        let (data, out) = (d("sim/data.csv"), d("cal.toml"));
        let mut args = vec!["calibrate", "--robot", "arm6", "--data", &data, "--out", &out];
        args.extend(extra);
        mrrcal(&args)
    };
    assert_bad_input(&run(&["--loss", "l1"]), &["--loss", "l1", "soft-l1"]);
    assert_bad_input(
        &run(&["--loss", "huber", "--loss-scale", "0"]),
        &["--loss-scale", "0"],
    );
    assert!(!p.join("cal.toml").exists());
}
