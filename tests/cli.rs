//! The command line end to end (docs/cli.md): fk, simulate, calibrate, and every bad
//! input of docs/measurements.md plus malformed robot files, answered with an `error:` line naming
//! the place, exit status 2, no panic, and no output left behind.

mod common;

use common::{assert_bad_input, files_in, json, mrrcal, ok};
use std::path::Path;
use std::process::Output;

fn json_number(v: &serde_json::Value) -> f64 {
    v.as_f64().expect("a number")
}

#[test]
fn fk_of_mrr1_gives_the_nominal_row_of_table_6_8() {
    let v: serde_json::Value =
        serde_json::from_str(&ok(mrrcal(&["fk", "--robot", "mrr1", "--q", "30,60,0.2"]))).unwrap();
    let p: Vec<f64> = v["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(json_number)
        .collect();
    for (got, want) in p.iter().zip([0.4330127, 0.65, 0.25]) {
        assert!((got - want).abs() < 1e-7, "{p:?}");
    }
    let r: Vec<Vec<f64>> = v["rotation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|row| row.as_array().unwrap().iter().map(json_number).collect())
        .collect();
    assert_eq!(
        r,
        vec![vec![0.0, -1.0, 0.0], vec![-1.0, 0.0, 0.0], vec![0.0, 0.0, -1.0]]
    );
}

/// 50 MRR-1 poses of seed 4 into `dir` (with `extra` options), which then holds just
/// the three simulated files.
fn mrr1_poses(dir: &Path, extra: &[&str]) {
    let options = [&["--poses", "50", "--seed", "4"], extra].concat();
    common::simulate("mrr1", dir, &options);
    assert_eq!(files_in(dir), ["data.csv", "truth.toml", "validation.csv"]);
}

fn calibrate_json(dir: &Path, solver: &str) -> serde_json::Value {
    let d = |f: &str| dir.join(f).to_str().unwrap().to_string();
    let o = mrrcal(&[
        "calibrate",
        "--robot",
        "mrr1",
        "--data",
        &d("data.csv"),
        "--validation",
        &d("validation.csv"),
        "--solver",
        solver,
        "--out",
        &d("calibrated.toml"),
        "--json",
        &d("run.json"),
    ]);
    assert!(ok(o).contains("validation"));
    json(dir.join("run.json"))
}

#[test]
fn lm_recovers_table_6_3_errors_on_validation_poses_without_noise() {
    let dir = tempfile::tempdir().unwrap();
    mrr1_poses(dir.path(), &["--errors", "table6.3"]);
    let run = calibrate_json(dir.path(), "lm");
    let before = json_number(&run["validation"]["before"]["rms_position"]);
    let after_p = json_number(&run["validation"]["after"]["rms_position"]);
    let after_r = json_number(&run["validation"]["after"]["rms_orientation"]);
    assert!(before > 1e-3, "millimetres before: {before}");
    assert!(
        after_p < 1e-9 && after_r < 1e-9,
        "after: {after_p} m, {after_r} rad"
    );
    let record = &run["record"];
    assert_eq!(record["solver"], "lm");
    assert_eq!(record["termination"]["status"], "converged");
    assert!(record["residual_evaluations"].as_u64().unwrap() > 0);
    assert!(!record["history"].as_array().unwrap().is_empty());
    // The calibrated robot reads back and predicts the validation poses.
    let cal = dir.path().join("calibrated.toml");
    ok(mrrcal(&[
        "fk",
        "--robot",
        cal.to_str().unwrap(),
        "--q",
        "30,60,0.2",
    ]));
    let text = std::fs::read_to_string(&cal).unwrap();
    assert!(text.contains("[calibration]") && text.contains("solver = \"lm\"") && text.contains("m2.dy"));
}

#[test]
fn with_noise_the_validation_error_sits_at_the_noise_level() {
    let dir = tempfile::tempdir().unwrap();
    mrr1_poses(dir.path(), &["--noise-pos", "1e-5", "--noise-rot", "1e-5"]);
    let run = calibrate_json(dir.path(), "lm");
    let after_p = json_number(&run["validation"]["after"]["rms_position"]);
    let after_r = json_number(&run["validation"]["after"]["rms_orientation"]);
    // Noise σ per axis: the RMS of the 3-D error of a measurement is σ√3 ≈ 1.7e-5;
    // a calibrated model adds only a fraction of that on poses it has not seen.
    let noise_rms = 1e-5 * 3f64.sqrt();
    assert!(
        after_p < 1.3 * noise_rms && after_p > 0.7 * noise_rms,
        "{after_p}"
    );
    assert!(
        after_r < 1.3 * noise_rms && after_r > 0.7 * noise_rms,
        "{after_r}"
    );
}

#[test]
fn simulate_is_reproducible_from_its_seed() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    mrr1_poses(a.path(), &["--noise-pos", "1e-5"]);
    mrr1_poses(b.path(), &["--noise-pos", "1e-5"]);
    for f in ["data.csv", "validation.csv", "truth.toml"] {
        assert_eq!(
            std::fs::read(a.path().join(f)).unwrap(),
            std::fs::read(b.path().join(f)).unwrap(),
            "{f}"
        );
    }
}

const POSE_HEADER: &str = "q1,q2,q3,x,y,z,r11,r12,r13,r21,r22,r23,r31,r32,r33";
const GOOD_ROW: &str = "30,60,0.2,0.4330127018922193,0.65,0.25,0,-1,0,-1,0,0,0,0,-1";

/// Write `contents` as data.csv and calibrate; the calibrated file must not appear.
fn calibrate_bad_data(contents: &str, robot: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data.csv");
    std::fs::write(&data, contents).unwrap();
    let out = dir.path().join("cal.toml");
    let o = mrrcal(&[
        "calibrate",
        "--robot",
        robot,
        "--data",
        data.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_bad_input(&o, needles);
    assert_eq!(files_in(dir.path()), ["data.csv"], "nothing written");
}

#[test]
fn wrong_field_count_names_file_and_line() {
    calibrate_bad_data(
        &format!("{POSE_HEADER}\n{GOOD_ROW}\n30,60,0.2,1,2\n"),
        "mrr1",
        &["data.csv", "line 3", "fields"],
    );
}

#[test]
fn non_number_names_the_column() {
    let row = GOOD_ROW.replace("0.65", "abc");
    calibrate_bad_data(
        &format!("{POSE_HEADER}\n{row}\n"),
        "mrr1",
        &["line 2", "field 'y'", "not a number"],
    );
}

#[test]
fn nan_and_infinity_are_rejected() {
    for bad in ["NaN", "inf", "-inf"] {
        let row = GOOD_ROW.replacen("0.25", bad, 1);
        calibrate_bad_data(
            &format!("{POSE_HEADER}\n{row}\n"),
            "mrr1",
            &["line 2", "field 'z'", "not finite"],
        );
    }
}

#[test]
fn non_orthonormal_rotation_is_rejected() {
    let row = GOOD_ROW.replace(",0,-1,0,-1,0,0,0,0,-1", ",0,-1,0,-1,0,0,0,0,-1.001");
    calibrate_bad_data(
        &format!("{POSE_HEADER}\n{row}\n"),
        "mrr1",
        &["line 2", "r11..r33", "not orthonormal"],
    );
    let reflection = GOOD_ROW.replace(",0,-1,0,-1,0,0,0,0,-1", ",0,-1,0,-1,0,0,0,0,1");
    calibrate_bad_data(
        &format!("{POSE_HEADER}\n{reflection}\n"),
        "mrr1",
        &["line 2", "reflection"],
    );
}

#[test]
fn collinear_target_points_are_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let robot = dir.path().join("robot.toml");
    std::fs::write(&robot, ROBOT_WITH_TARGET).unwrap();
    let header = "q1,q2,q3,p1x,p1y,p1z,p2x,p2y,p2z,p3x,p3y,p3z";
    let row = "10,20,0.1,0,0,0,1,1,1,2,2,2";
    calibrate_bad_data(
        &format!("{header}\n{row}\n"),
        robot.to_str().unwrap(),
        &["line 2", "collinear"],
    );
}

#[test]
fn joint_count_that_does_not_match_the_robot_is_rejected() {
    let header = "q1,q2,x,y,z";
    calibrate_bad_data(
        &format!("{header}\n30,60,0.1,0.2,0.3\n"),
        "mrr1",
        &["field 'q3'", "missing column"],
    );
    let header = "q1,q2,q3,q4,x,y,z";
    calibrate_bad_data(
        &format!("{header}\n30,60,0.1,1,0.1,0.2,0.3\n"),
        "mrr1",
        &["field 'q4'", "3 joint variables"],
    );
}

#[test]
fn empty_and_headerless_files_are_rejected() {
    calibrate_bad_data("", "mrr1", &["data.csv", "header"]);
    calibrate_bad_data(
        &format!("{POSE_HEADER}\n"),
        "mrr1",
        &["data.csv", "no measurements"],
    );
    calibrate_bad_data("a,b,c\n1,2,3\n", "mrr1", &["data.csv", "measurement kind"]);
}

const ROBOT_WITH_TARGET: &str = r#"
name = "MRR-1 with target"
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

[target]
points = [[0.05, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.05]]
"#;

fn fk_with_robot_file(contents: &str) -> Output {
    let dir = tempfile::tempdir().unwrap();
    let robot = dir.path().join("robot.toml");
    std::fs::write(&robot, contents).unwrap();
    mrrcal(&["fk", "--robot", robot.to_str().unwrap(), "--q", "1,2,0.1"])
}

#[test]
fn robot_files_bad_and_good() {
    ok(fk_with_robot_file(ROBOT_WITH_TARGET));
    assert_bad_input(
        &fk_with_robot_file(&ROBOT_WITH_TARGET.replace("[base]", "[base\n")),
        &["robot.toml", "line"],
    );
    assert_bad_input(
        &fk_with_robot_file(&ROBOT_WITH_TARGET.replacen("\"revolute\"", "\"revolut\"", 1)),
        &["robot.toml", "line 7", "revolut"],
    );
    assert_bad_input(
        &fk_with_robot_file(&ROBOT_WITH_TARGET.replacen("[0.4, 0.0, 0.0]", "[0.4, nan, 0.0]", 1)),
        &["line 12", "module[2].body", "not a finite number"],
    );
    assert_bad_input(
        &fk_with_robot_file(&ROBOT_WITH_TARGET.replacen("body = [0.5", "bodyy = [0.5", 1)),
        &["robot.toml", "bodyy"],
    );
    assert_bad_input(
        &fk_with_robot_file(&ROBOT_WITH_TARGET.replace(
            "[[0.05, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.05]]",
            "[[0.05, 0.0, 0.0], [0.1, 0.0, 0.0], [0.15, 0.0, 0.0]]",
        )),
        &["target.points", "collinear"],
    );
    assert_bad_input(
        &fk_with_robot_file(&format!(
            "{ROBOT_WITH_TARGET}\n[reconfiguration]\npath_matrix = [[1,0,0],[1,1,1],[1,0,2]]\n"
        )),
        &["reconfiguration.path_matrix", "not 0 or 1"],
    );
    assert_bad_input(
        &fk_with_robot_file(&ROBOT_WITH_TARGET.replacen(
            "body = [0.4, 0.0, 0.0]",
            "body = [0.4, 0.0, 0.0]\nlimits = [[10.0, -10.0]]",
            1,
        )),
        &["module[2].limits", "min <= max"],
    );
}

#[test]
fn missing_files_unknown_robot_and_bad_options() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cal.toml");
    let out = out.to_str().unwrap();
    assert_bad_input(
        &mrrcal(&[
            "calibrate",
            "--robot",
            "mrr1",
            "--data",
            "/no/such/file.csv",
            "--out",
            out,
        ]),
        &["/no/such/file.csv", "cannot read"],
    );
    assert_bad_input(
        &mrrcal(&["fk", "--robot", "mrr9", "--q", "1,2,3"]),
        &["mrr9", "built-in"],
    );
    assert_bad_input(
        &mrrcal(&["fk", "--robot", "mrr1", "--q", "1,2"]),
        &["--q", "3 joint variables"],
    );
    assert_bad_input(
        &mrrcal(&["fk", "--robot", "mrr1", "--q", "1,x,2"]),
        &["--q", "'x'"],
    );
    mrr1_poses(dir.path(), &[]);
    let data = dir.path().join("data.csv");
    let data = data.to_str().unwrap();
    assert_bad_input(
        &mrrcal(&[
            "calibrate",
            "--robot",
            "mrr1",
            "--data",
            data,
            "--solver",
            "newton",
            "--out",
            out,
        ]),
        &["unknown solver 'newton'", "lm"],
    );
    for (solver, opt, needle) in [
        ("ga", "population=0", "population"),
        ("ga", "lower=0.1", "lower"),
        ("lm", "foo=1", "unknown option 'foo'"),
        ("linear", "category=7", "category"),
        ("lm", "ftol", "name=value"),
    ] {
        assert_bad_input(
            &mrrcal(&[
                "calibrate",
                "--robot",
                "mrr1",
                "--data",
                data,
                "--solver",
                solver,
                "--opt",
                opt,
                "--out",
                out,
            ]),
            &[needle],
        );
    }
    assert_bad_input(
        &mrrcal(&[
            "calibrate",
            "--robot",
            "mrr1",
            "--data",
            data,
            "--fix",
            "m7.dx",
            "--out",
            out,
        ]),
        &["--fix", "m7.dx"],
    );
    assert_bad_input(
        &mrrcal(&["simulate", "--robot", "mrr1", "--kind", "laser", "--out", out]),
        &["--kind", "laser"],
    );
    // Counts beyond any calibration are typos, refused before any work.
    for (flag, value) in [
        ("--poses", "0"),
        ("--poses", "99999999999"),
        ("--validation-poses", "99999999999"),
    ] {
        assert_bad_input(
            &mrrcal(&["simulate", "--robot", "mrr1", flag, value, "--out", out]),
            &[flag, value, "not a whole number in"],
        );
    }
    assert_bad_input(&mrrcal(&["frobnicate"]), &["frobnicate"]);
    assert!(!Path::new(out).exists(), "no calibrated robot written");
}

#[test]
fn an_output_into_a_missing_directory_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    mrr1_poses(dir.path(), &[]);
    let data = dir.path().join("data.csv");
    let o = mrrcal(&[
        "calibrate",
        "--robot",
        "mrr1",
        "--data",
        data.to_str().unwrap(),
        "--out",
        dir.path().join("data.csv/sub/cal.toml").to_str().unwrap(),
    ]);
    // Missing directories are made (docs/outputs.md); a file in the way is an error.
    assert_bad_input(&o, &["data.csv is not a directory"]);
}
