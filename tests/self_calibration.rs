//! Distance self-calibration (thesis §7.4, Eq. 7.9–7.12) through the binary: the tip
//! touches two fixed points a known distance apart; only joint readings and the
//! distance are recorded. Distances cannot see the base pose, nor several module
//! parameters; calibrate finds which by the identifiability analysis of the
//! Jacobian, fixes them, and says so on stdout and in the run record.

mod common;

use common::{json, mrrcal, ok};
use std::path::Path;

/// The parameter names of the "fixed N parameters the data cannot see: a, b, …" note.
/// The parameters the setup fixed, by name (the record's labels carry the reason:
/// `m1.dz (invisible)`, `m2.dy (redundant with m2.ds)`).
fn fixed_names(o: &Outcome) -> Vec<String> {
    o.record["setup"]["fixed_unseen"]
        .as_array()
        .expect("the record lists the fixed parameters")
        .iter()
        .map(|l| l.as_str().unwrap().split(" (").next().unwrap().to_string())
        .collect()
}

struct Outcome {
    stdout: String,
    record: serde_json::Value,
    calibrated: String,
}

fn self_calibrate(robot: &str, poses: usize, extra: &[&str], dir: &Path) -> Outcome {
    let d = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let sim = common::simulate(
        robot,
        &dir.join("sim"),
        &[
            "--kind",
            "distance",
            "--poses",
            &poses.to_string(),
            "--noise-pos",
            "1e-5",
            "--seed",
            "4",
        ],
    );
    let (data, validation, out, record) = (sim.data, sim.validation, d("cal.toml"), d("run.json"));
    let mut args = vec![
        "calibrate",
        "--robot",
        robot,
        "--data",
        &data,
        "--validation",
        &validation,
        "--out",
        &out,
        "--json",
        &record,
    ];
    if !extra.contains(&"--base-errors") {
        // The thesis's set-up: the robot's own frame.
        args.extend_from_slice(&["--frame", "known"]);
    }
    args.extend_from_slice(extra);
    let stdout = ok(mrrcal(&args));
    Outcome {
        stdout,
        record: json(Path::new(&record)),
        calibrated: std::fs::read_to_string(&out).unwrap(),
    }
}

/// Validation RMS distance error before and after (m).
fn validation(o: &Outcome) -> (f64, f64) {
    let v = &o.record["validation"];
    (
        v["before"]["rms_position"].as_f64().unwrap(),
        v["after"]["rms_position"].as_f64().unwrap(),
    )
}

fn unseen_note(o: &Outcome) -> String {
    let notes: Vec<String> = o.record["setup"]["notes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect();
    notes
        .into_iter()
        .find(|n| n.contains("parameters the data cannot see"))
        .expect("the record says what was fixed")
}

fn check(o: &Outcome, free: usize) -> Vec<String> {
    let (before, after) = validation(o);
    eprintln!("validation RMS distance error {before:.3e} -> {after:.3e} m");
    assert!(before > 1e-3, "millimetres before: {before}");
    assert!(after < 3e-5, "noise level (σ = 1e-5 m) after: {after}");
    let note = unseen_note(o);
    let fixed = fixed_names(o);
    eprintln!("{note}");
    // Said on stdout, counted right, and neither identified nor written as identified.
    assert!(
        o.stdout.contains(&format!(
            "note: fixed {} parameters the data cannot see",
            fixed.len()
        )),
        "{}",
        o.stdout
    );
    let identified: Vec<String> = o.record["record"]["parameter_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect();
    assert_eq!(identified.len() + fixed.len(), free);
    for name in &fixed {
        assert!(
            !identified.contains(name) && !o.calibrated.contains(&format!("\"{name}\" =")),
            "{name}"
        );
    }
    fixed
}

#[test]
fn distance_self_calibration_of_mrr1_reaches_the_noise_level() {
    let dir = tempfile::tempdir().unwrap();
    let o = self_calibrate("mrr1", 100, &[], dir.path());
    let fixed = check(&o, 18);
    // MRR-1's three axes are parallel (vertical): no distance changes with a module's
    // vertical offset or its turn about the vertical, one of each per chain at most.
    assert!(fixed.len() >= 6, "{fixed:?}");
}

#[test]
fn distance_self_calibration_of_arm6_reaches_the_noise_level() {
    let dir = tempfile::tempdir().unwrap();
    let o = self_calibrate("arm6", 150, &[], dir.path());
    check(&o, 36);
}

/// With --base-errors the six base parameters are free: a rigid motion of the whole
/// robot changes no distance, so the analysis must find all six (Eq. 7.11 holds for
/// any base pose).
#[test]
fn the_base_pose_is_invisible_to_distances() {
    let dir = tempfile::tempdir().unwrap();
    let o = self_calibrate("mrr1", 100, &["--base-errors"], dir.path());
    let fixed = check(&o, 24);
    for name in [
        "base.x",
        "base.y",
        "base.z",
        "base.pitch",
        "base.roll",
        "base.yaw",
    ] {
        assert!(fixed.iter().any(|f| f == name), "{name} not detected: {fixed:?}");
    }
}

/// The unseen parameters are fixed by default for any kind: MRR-1 from position data
/// has unidentifiable combinations (parallel axes); with --unseen free nothing is fixed.
#[test]
fn unseen_parameters_are_fixed_by_default_for_position_data() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    common::simulate(
        "mrr1",
        &dir.path().join("sim"),
        &["--kind", "position", "--poses", "30", "--noise-pos", "1e-5"],
    );
    let run = |extra: &[&str], name: &str| {
        let (v, data) = (d("sim/validation.csv"), d("sim/data.csv"));
        let (out, record) = (d(&format!("{name}.toml")), d(&format!("{name}.json")));
        let mut args = vec![
            "calibrate",
            "--frame",
            "known",
            "--robot",
            "mrr1",
            "--validation",
            &v,
            "--data",
            &data,
            "--out",
            &out,
            "--json",
            &record,
        ];
        args.extend_from_slice(extra);
        let stdout = ok(mrrcal(&args));
        (stdout, json(Path::new(&record)))
    };
    let (plain_stdout, plain) = run(&["--unseen", "free"], "plain");
    // With --unseen free: a warning, nothing fixed.
    assert!(!plain_stdout.contains("note: fixed"), "{plain_stdout}");
    assert!(
        plain_stdout.contains("their share of the corrections is arbitrary"),
        "{plain_stdout}"
    );
    assert_eq!(plain["record"]["parameter_names"].as_array().unwrap().len(), 18);
    let (stdout, fixed) = run(&[], "fixed");
    // --auto-fix, the flag of earlier versions, says the same as the default.
    let (_, auto_fixed) = run(&["--auto-fix"], "auto-fixed");
    assert_eq!(auto_fixed["record"]["parameters"], fixed["record"]["parameters"]);
    assert!(
        stdout.contains("note: fixed") && stdout.contains("parameters the data cannot see"),
        "{stdout}"
    );
    let kept = fixed["record"]["parameter_names"].as_array().unwrap().len();
    assert!(kept < 18, "{kept}");
    // Fixing what the data cannot see loses no accuracy.
    let after = |r: &serde_json::Value| r["validation"]["after"]["rms_position"].as_f64().unwrap();
    assert!(
        after(&fixed) < 1.05 * after(&plain) && after(&fixed) < 3e-5,
        "{} vs {}",
        after(&fixed),
        after(&plain)
    );
}
