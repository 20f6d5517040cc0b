//! Joint compliance under gravity end to end (docs/model.md): simulated compliances
//! and joint offsets recovered by `calibrate --model joint-offsets --compliance`
//! within their standard errors, the held-out error at the noise floor and clearly
//! below that of the same model without compliance; compliances indistinguishable
//! from 0 on a purely geometric simulation; the bad inputs and the exports.

mod common;

use common::{assert_bad_input, mrrcal, ok, simulate, stderr};
use mrrcal_problems::io::robot_toml;
use mrrcal_problems::robot::Robot;
use std::path::Path;

/// The small arm with masses of tests/data.
const ARM: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/compliant_arm.toml");

/// Noise σ per measured coordinate (m).
const NOISE: f64 = 5e-5;

fn path(dir: &Path, name: &str) -> String {
    dir.join(name).to_str().unwrap().to_string()
}

fn read(path: &str) -> Robot {
    robot_toml::parse(&std::fs::read_to_string(path).unwrap(), path).unwrap()
}

/// The arm with joint zero offsets of a few mrad (its ds angles changed): a geometric
/// error that the joint-offsets model holds.
fn with_offsets(dir: &Path) -> String {
    let text = std::fs::read_to_string(ARM).unwrap();
    let mut changed = text.clone();
    for (from, to) in [
        ("pry = [90.0, 0.0, 0.0]", "pry = [90.0, 0.0, 0.2]"),
        ("pry = [0.0, 0.0, 10.0]", "pry = [0.0, 0.0, 10.15]"),
        ("pry = [0.0, 90.0, 0.0]", "pry = [0.0, 90.0, -0.1]"),
    ] {
        assert_eq!(changed.matches(from).count(), 1, "{from}");
        changed = changed.replace(from, to);
    }
    let out = path(dir, "offset_arm.toml");
    std::fs::write(&out, changed).unwrap();
    out
}

/// `calibrate` of the arm on `data` with `extra` options; the calibrated robot and
/// its held-out RMS position error (m).
fn calibrate(dir: &Path, name: &str, data: &common::Simulated, extra: &[&str]) -> (Robot, f64) {
    let out = path(dir, name);
    let mut args = vec![
        "calibrate",
        "--robot",
        ARM,
        "--data",
        &data.data,
        "--validation",
        &data.validation,
        "--out",
        &out,
    ];
    args.extend_from_slice(extra);
    ok(mrrcal(&args));
    let robot = read(&out);
    let rms = robot.calibration.as_ref().unwrap().statistics["validation_rms_position_after"];
    (robot, rms)
}

/// The identified compliances `(canonical name, estimate, standard error)` of a
/// calibrated robot (its parameters are labelled `m2.c (shoulder.c)`).
fn compliances(robot: &Robot) -> Vec<(String, f64, f64)> {
    let c = robot.calibration.as_ref().unwrap();
    c.identified
        .iter()
        .map(|(label, v)| (label.split(' ').next().unwrap(), label, v))
        .filter(|(name, _, _)| name.ends_with(".c"))
        .map(|(name, label, v)| {
            (
                name.to_string(),
                *v,
                c.statistics[&format!("standard_error.{label}")],
            )
        })
        .collect()
}

#[test]
fn compliances_and_offsets_are_recovered_and_reach_the_noise_floor() {
    let dir = tempfile::tempdir().unwrap();
    let truth_robot = with_offsets(dir.path());
    let noise = NOISE.to_string();
    let sim = simulate(
        &truth_robot,
        &dir.path().join("sim"),
        &[
            "--kind",
            "position",
            "--poses",
            "80",
            "--error-sigma",
            "0",
            "--compliance-sigma",
            "2e-4",
            "--noise-pos",
            &noise,
            "--seed",
            "4",
        ],
    );
    let truth = read(&sim.truth);
    assert!(truth.modules[1].compliance > 0.0 && truth.modules[2].compliance > 0.0);
    let (with, rms_with) = calibrate(
        dir.path(),
        "with.toml",
        &sim,
        &["--model", "joint-offsets", "--compliance"],
    );
    let (_, rms_without) = calibrate(dir.path(), "without.toml", &sim, &["--model", "joint-offsets"]);
    let identified = compliances(&with);
    assert!(identified.len() >= 3, "{identified:?}");
    // The shoulder and elbow carry most of the arm: their compliances are well seen.
    let mut well_seen = 0;
    for (name, estimate, se) in &identified {
        let module: usize = name[1..name.len() - 2].parse().unwrap();
        let true_c = truth.modules[module - 1].compliance;
        assert!(
            (estimate - true_c).abs() <= 3.0 * se,
            "{name}: {estimate:e} vs true {true_c:e} (σ {se:e})"
        );
        if *se < 0.1 * true_c {
            well_seen += 1;
        }
    }
    assert!(well_seen >= 2, "{identified:?}");
    // The identified compliances are in the calibrated modules, and they predict.
    assert!(
        (with.modules[1].compliance - truth.modules[1].compliance).abs() < 0.05 * truth.modules[1].compliance
    );
    let floor = NOISE * 3f64.sqrt();
    assert!(
        rms_with < 1.3 * floor,
        "held-out RMS {rms_with:e} m, noise floor {floor:e} m"
    );
    assert!(
        rms_without > 5.0 * rms_with,
        "without compliance {rms_without:e} m, with {rms_with:e} m"
    );
    // --model auto --compliance: cross-validation finds the complete model.
    let run = path(dir.path(), "auto.json");
    calibrate(
        dir.path(),
        "auto.toml",
        &sim,
        &["--model", "auto", "--compliance", "--json", &run],
    );
    let record = common::json(&run);
    let chosen: Vec<&serde_json::Value> = record["setup"]["cross_validation"]["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["chosen"] == true)
        .collect();
    assert_eq!(chosen.len(), 1);
    assert_eq!(
        (chosen[0]["model"].as_str(), chosen[0]["compliance"].as_bool()),
        (Some("joint-offsets"), Some(true)),
        "{}",
        record["setup"]["cross_validation"]
    );
    // export-offsets refuses to drop the compliances; export-urdf warns.
    let cal = path(dir.path(), "with.toml");
    let refused = mrrcal(&["export-offsets", &cal, "--out", &path(dir.path(), "offsets.yaml")]);
    assert_bad_input(
        &refused,
        &["compliances", "shoulder.c", "joint offsets cannot carry them"],
    );
    assert!(!dir.path().join("offsets.yaml").exists());
    let exported = mrrcal(&["export-urdf", &cal, "--out", &path(dir.path(), "arm.urdf")]);
    assert!(exported.status.success(), "{}", stderr(&exported));
    assert!(stderr(&exported).contains("warning:") && stderr(&exported).contains("URDF cannot represent"));
    // Without compliances export-offsets works.
    ok(mrrcal(&[
        "export-offsets",
        &path(dir.path(), "without.toml"),
        "--out",
        &path(dir.path(), "offsets.yaml"),
    ]));
}

#[test]
fn a_geometric_simulation_gives_compliances_indistinguishable_from_zero() {
    let dir = tempfile::tempdir().unwrap();
    let noise = NOISE.to_string();
    let sim = simulate(
        ARM,
        &dir.path().join("sim"),
        &[
            "--kind",
            "pose",
            "--poses",
            "60",
            "--error-sigma",
            "1e-3",
            "--noise-pos",
            &noise,
            "--noise-rot",
            "1e-4",
            "--seed",
            "9",
        ],
    );
    let (robot, _) = calibrate(
        dir.path(),
        "cal.toml",
        &sim,
        &[
            "--model",
            "full",
            "--compliance",
            "--fix",
            "pan.c",
            "--sigma-pos",
            &noise,
            "--sigma-rot",
            "1e-4",
        ],
    );
    let identified = compliances(&robot);
    assert!(
        identified.iter().all(|(name, _, _)| name != "m1.c"),
        "--fix pan.c: {identified:?}"
    );
    assert!(identified.len() >= 2, "{identified:?}");
    for (name, estimate, se) in &identified {
        assert!(estimate.abs() <= 3.0 * se, "{name}: {estimate:e} (σ {se:e})");
        assert!(*se < 1e-4, "{name}: σ {se:e}: the data see it");
        // c ≥ 0 holds in the fit itself (active set), so the written robot is the
        // fitted one.
        assert!(*estimate >= 0.0, "{name}: {estimate:e}");
        let module: usize = name[1..name.len() - 2].parse().unwrap();
        assert_eq!(robot.modules[module - 1].compliance, *estimate, "{name}");
    }
    assert!(robot.modules.iter().all(|m| m.compliance >= 0.0));
}

#[test]
fn bad_compliance_inputs_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate("mrr1", &dir.path().join("sim"), &["--poses", "10"]);
    let out = path(dir.path(), "cal.toml");
    let run = |robot: &str, extra: &[&str]| {
        let mut args = vec!["calibrate", "--robot", robot, "--data", &sim.data, "--out", &out];
        args.extend_from_slice(extra);
        mrrcal(&args)
    };
    assert_bad_input(
        &run("mrr1", &["--compliance"]),
        &["--compliance", "no mass properties", "mass", "<inertial>"],
    );
    for bad in ["1.5", "1.5@0,0", "x@0,0,0", "-1@0,0,0", "1@0,0,nan"] {
        assert_bad_input(
            &run("mrr1", &["--compliance", "--payload", bad]),
            &["--payload", bad],
        );
    }
    assert_bad_input(
        &run("mrr1", &["--compliance", "--gravity", "0,-9.81"]),
        &["--gravity"],
    );
    // A payload alone loads the joints: the masses may come from it.
    ok(run(
        "mrr1",
        &[
            "--compliance",
            "--payload",
            "2@0,0,0.05",
            "--model",
            "joint-offsets",
        ],
    ));
    assert!(!dir.path().join("sim2").exists());
    let simulated = mrrcal(&[
        "simulate",
        "--robot",
        "mrr1",
        "--compliance-sigma",
        "1e-4",
        "--out",
        &path(dir.path(), "sim2"),
    ]);
    assert_bad_input(&simulated, &["no mass properties"]);
    // A negative mass: file, line and field.
    let text = std::fs::read_to_string(ARM)
        .unwrap()
        .replacen("mass = 3.0", "mass = -3.0", 1);
    let negative = path(dir.path(), "negative.toml");
    std::fs::write(&negative, text).unwrap();
    assert_bad_input(
        &mrrcal(&["fk", "--robot", &negative, "--q", "0,0,0,0"]),
        &["negative.toml", "line 25", "module[2].mass"],
    );
}
