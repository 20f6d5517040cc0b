//! Full-pose self-calibration (thesis §7.4, the second Eq. 7.12) through the binary:
//! the tool is matched to two full-pose targets whose relative pose P is known; only
//! joint readings and P are recorded. The residual compares X_a⁻¹X_b with P.
//! Compared with the distance form (Eq. 7.12) on the same injected errors: both
//! reach the noise on held-out data of their own kind, the base stays invisible to
//! both, and the full pose sees parameters the distance cannot (the tool's
//! orientation), so a distance calibration mispredicts relative poses.

mod common;

use common::{assert_one_line_error, json, mrrcal, ok};
use std::path::Path;

/// σ of the simulated noise, m and rad.
const NOISE: &str = "1e-5";

struct Run {
    stdout: String,
    record: serde_json::Value,
    calibrated: String,
}

impl Run {
    /// The parameters fixed as unseen, with the reason (`m6.dp (invisible)`).
    fn fixed(&self) -> Vec<String> {
        strings(&self.record["setup"]["fixed_unseen"])
    }

    fn identified(&self) -> Vec<String> {
        strings(&self.record["record"]["parameter_names"])
    }

    fn validation(&self, when: &str, what: &str) -> f64 {
        self.record["validation"][when][what].as_f64().unwrap()
    }
}

fn strings(v: &serde_json::Value) -> Vec<String> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect()
}

/// Simulate `kind` data of `robot` (seed 4: the same injected errors for every kind)
/// into `dir/sim-KIND` and calibrate it with lm; `extra` options for calibrate
/// (default `--frame known`).
fn calibrate(robot: &str, kind: &str, poses: usize, extra: &[&str], dir: &Path) -> Run {
    let sim = common::simulate(
        robot,
        &dir.join(format!("sim-{kind}")),
        &[
            "--kind",
            kind,
            "--poses",
            &poses.to_string(),
            "--noise-pos",
            NOISE,
            "--noise-rot",
            NOISE,
            "--seed",
            "4",
        ],
    );
    let d = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let (out, record) = (d(&format!("{kind}.toml")), d(&format!("{kind}.json")));
    let mut args = vec![
        "calibrate",
        "--robot",
        robot,
        "--solver",
        "lm",
        "--data",
        &sim.data,
        "--validation",
        &sim.validation,
        "--out",
        &out,
        "--json",
        &record,
    ];
    if extra.is_empty() {
        args.extend_from_slice(&["--frame", "known"]);
    }
    args.extend_from_slice(extra);
    let stdout = ok(mrrcal(&args));
    Run {
        stdout,
        record: json(&record),
        calibrated: std::fs::read_to_string(&out).unwrap(),
    }
}

/// Held-out accuracy at the noise: millimetres and tenths of a degree before, the
/// noise level (σ = 1e-5 m, rad; the RMS of a 3-D error is √3·σ plus the model's
/// own error) after, position and orientation.
fn assert_recovered(run: &Run) {
    let (before, after) = (
        run.validation("before", "rms_position"),
        run.validation("after", "rms_position"),
    );
    let (before_rot, after_rot) = (
        run.validation("before", "rms_orientation"),
        run.validation("after", "rms_orientation"),
    );
    eprintln!("validation RMS {before:.3e} m, {before_rot:.3e} rad -> {after:.3e} m, {after_rot:.3e} rad");
    assert!(before > 1e-3 && before_rot > 1e-3, "{before}, {before_rot}");
    assert!(after < 3e-5 && after_rot < 3e-5, "{after}, {after_rot}");
}

/// The kind's unseen parameters are fixed and said so, and none is written as identified.
fn assert_fixed_said(run: &Run, free: usize) {
    let fixed = run.fixed();
    assert!(
        run.stdout.contains(&format!(
            "note: fixed {} parameters the data cannot see",
            fixed.len()
        )),
        "{}",
        run.stdout
    );
    assert_eq!(run.identified().len() + fixed.len(), free);
    for label in &fixed {
        let name = label.split(" (").next().unwrap();
        assert!(!run.calibrated.contains(&format!("\"{name}\" =")), "{name}");
    }
}

/// MRR-1 (three vertical parallel axes): both forms reach the noise on their own
/// held-out pairs; the full pose identifies one more parameter combination than the
/// distance (rank 8 against 7 of 18).
#[test]
fn mrr1_full_pose_self_calibration_reaches_the_noise_and_sees_more_than_distance() {
    let dir = tempfile::tempdir().unwrap();
    let full = calibrate("mrr1", "relative-pose", 60, &[], dir.path());
    let distance = calibrate("mrr1", "distance", 60, &[], dir.path());
    assert_recovered(&full);
    assert_fixed_said(&full, 18);
    assert_fixed_said(&distance, 18);
    let (a, b) = (full.identified().len(), distance.identified().len());
    eprintln!("identified: relative-pose {a}, distance {b}");
    assert!(a > b, "relative-pose {a} vs distance {b}");
}

/// A six-axis arm: the distance cannot see the tool's orientation (m6.dp turns the
/// tool about its own tip: no tip moves), the relative pose can; the arm calibrated
/// from distances predicts distances to the noise but relative poses by millimetres,
/// the one calibrated from relative poses predicts them to the noise (the truth is
/// the same: seed 4 draws the errors first).
#[test]
fn arm6_full_pose_sees_the_tool_orientation_that_distances_cannot() {
    let dir = tempfile::tempdir().unwrap();
    let full = calibrate("arm6", "relative-pose", 100, &[], dir.path());
    let distance = calibrate("arm6", "distance", 100, &[], dir.path());
    assert_recovered(&full);
    assert_fixed_said(&full, 36);
    assert!(
        distance.fixed().iter().any(|f| f == "m6.dp (invisible)"),
        "{:?}",
        distance.fixed()
    );
    assert!(
        full.identified().iter().any(|p| p == "m6.dp"),
        "{:?}",
        full.identified()
    );
    assert!(full.identified().len() > distance.identified().len());
    assert!(distance.validation("after", "rms_position") < 3e-5);
    let evaluate = |model: &str| {
        let (robot, record) = (
            dir.path().join(format!("{model}.toml")),
            dir.path().join(format!("eval-{model}.json")),
        );
        let data = dir.path().join("sim-relative-pose/validation.csv");
        ok(mrrcal(&[
            "evaluate",
            "--robot",
            robot.to_str().unwrap(),
            "--data",
            data.to_str().unwrap(),
            "--json",
            record.to_str().unwrap(),
        ]));
        let accuracy = json(&record)["accuracy"].clone();
        (
            accuracy["rms_position"].as_f64().unwrap(),
            accuracy["rms_orientation"].as_f64().unwrap(),
        )
    };
    let (from_distance, from_distance_rot) = evaluate("distance");
    let (from_full, from_full_rot) = evaluate("relative-pose");
    eprintln!(
        "relative poses predicted by the distance calibration {from_distance:.3e} m, {from_distance_rot:.3e} rad; \
         by the full-pose one {from_full:.3e} m, {from_full_rot:.3e} rad"
    );
    assert!(from_full < 3e-5 && from_full_rot < 3e-5);
    assert!(from_distance > 1e-3 && from_distance_rot > 1e-3);
}

/// A rigid motion of the whole robot changes no relative pose: with the frame free
/// (the default for files) all six base parameters are found invisible and fixed,
/// and the fit still reaches the noise.
#[test]
fn the_base_pose_is_invisible_to_relative_poses() {
    let dir = tempfile::tempdir().unwrap();
    let run = calibrate("mrr1", "relative-pose", 60, &["--frame", "unknown"], dir.path());
    assert_recovered(&run);
    assert_fixed_said(&run, 24);
    for name in [
        "base.x",
        "base.y",
        "base.z",
        "base.pitch",
        "base.roll",
        "base.yaw",
    ] {
        assert!(
            run.fixed().contains(&format!("{name} (invisible)")),
            "{name}: {:?}",
            run.fixed()
        );
    }
}

/// `--lengths mm` scales the slides and the relative position, not the rotation:
/// the same file in millimetres gives the same calibration.
#[test]
fn relative_pose_lengths_follow_the_lengths_option() {
    let dir = tempfile::tempdir().unwrap();
    let metres = calibrate("mrr1", "relative-pose", 20, &[], dir.path());
    let text = std::fs::read_to_string(dir.path().join("sim-relative-pose/data.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    // MRR-1's third joint is a slide.
    let lengths = ["a_q3", "b_q3", "dx", "dy", "dz"].map(|c| header.iter().position(|h| *h == c).unwrap());
    let mut mm = header.join(",") + "\n";
    for line in lines {
        let fields: Vec<String> = line
            .split(',')
            .enumerate()
            .map(|(i, f)| {
                let v: f64 = f.parse().unwrap();
                if lengths.contains(&i) {
                    format!("{}", v * 1e3)
                } else {
                    f.to_string()
                }
            })
            .collect();
        mm += &(fields.join(",") + "\n");
    }
    let path = dir.path().join("mm.csv");
    std::fs::write(&path, mm).unwrap();
    let record = dir.path().join("mm.json");
    ok(mrrcal(&[
        "calibrate",
        "--robot",
        "mrr1",
        "--frame",
        "known",
        "--lengths",
        "mm",
        "--data",
        path.to_str().unwrap(),
        "--out",
        dir.path().join("mm.toml").to_str().unwrap(),
        "--json",
        record.to_str().unwrap(),
    ]));
    let parameters = |r: &serde_json::Value| -> Vec<f64> {
        r["record"]["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let (a, b) = (parameters(&metres.record), parameters(&json(&record)));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-9, "{a:?} vs {b:?}");
    }
}

/// Bad input: a rotation that is not orthonormal names the file, the line and the
/// rotation columns; a missing column is named; one line, exit 2.
#[test]
fn bad_relative_pose_files_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let sim = common::simulate(
        "mrr1",
        &dir.path().join("sim"),
        &["--kind", "relative-pose", "--poses", "4", "--seed", "2"],
    );
    let text = std::fs::read_to_string(&sim.data).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let header: Vec<String> = lines[0].split(',').map(String::from).collect();
    let r11 = header.iter().position(|h| h == "r11").unwrap();
    let out = dir.path().join("out.toml");
    let calibrate_with = |path: &Path, extra: &[&str]| {
        let mut args = vec![
            "calibrate",
            "--robot",
            "mrr1",
            "--data",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        mrrcal(&args)
    };
    let calibrate = |path: &Path| calibrate_with(path, &[]);
    // Line 3: r11 scaled by 1.1, far beyond the projection tolerance.
    let mut fields: Vec<String> = lines[2].split(',').map(String::from).collect();
    fields[r11] = format!("{}", fields[r11].parse::<f64>().unwrap() * 1.1 + 0.1);
    lines[2] = fields.join(",");
    let bad = dir.path().join("not-orthonormal.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let o = calibrate(&bad);
    assert_one_line_error(
        &o,
        &["not-orthonormal.csv", "line 3", "r11..r33", "not orthonormal"],
        1,
    );
    // Without r23: named as the missing column of a relative-pose file.
    let r23 = header.iter().position(|h| h == "r23").unwrap();
    let dropped: Vec<String> = text
        .lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| *i != r23)
                .map(|(_, f)| f)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect();
    let missing = dir.path().join("missing.csv");
    std::fs::write(&missing, dropped.join("\n") + "\n").unwrap();
    let o = calibrate(&missing);
    assert_one_line_error(&o, &["missing.csv", "r23", "relative-pose"], 1);
    // --relative-to makes no sense for frame-free data.
    let data = Path::new(&sim.data);
    let o = calibrate_with(
        data,
        &["--relative-to", "bx,by,bz,b11,b12,b13,b21,b22,b23,b31,b32,b33"],
    );
    assert_one_line_error(&o, &["--relative-to", "relative-pose"], 1);
    // Per-axis σ name axes of a measurement frame, which relative poses do not have.
    let o = calibrate_with(data, &["--sigma-pos", "1mm,2mm,1mm"]);
    assert_one_line_error(&o, &["per-axis σ", "not to relative poses"], 1);
}

/// `simulate --kind relative-pose` writes pairs: P is the true X_a⁻¹X_b, so without
/// noise the truth's accuracy on its own data is zero, and the nominal robot's is not.
#[test]
fn simulated_relative_poses_are_those_of_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let sim = common::simulate(
        "arm6",
        &dir.path().join("sim"),
        &["--kind", "relative-pose", "--poses", "5", "--seed", "9"],
    );
    let header = std::fs::read_to_string(&sim.data).unwrap();
    assert!(header.starts_with("a_q1,"), "{header}");
    let accuracy = |robot: &str| {
        let record = dir.path().join("eval.json");
        ok(mrrcal(&[
            "evaluate",
            "--robot",
            robot,
            "--data",
            &sim.data,
            "--json",
            record.to_str().unwrap(),
        ]));
        let a = json(&record)["accuracy"].clone();
        (
            a["rms_position"].as_f64().unwrap(),
            a["rms_orientation"].as_f64().unwrap(),
        )
    };
    let (p, r) = accuracy(&sim.truth);
    assert!(p < 1e-12 && r < 1e-9, "{p}, {r}");
    let (p, r) = accuracy("arm6");
    assert!(p > 1e-3 && r > 1e-3, "{p}, {r}");
}

/// The shipped self-calibration study compares both forms: one case per kind, every
/// run of lm a success on its own kind's held-out pairs.
#[test]
fn the_self_calibration_study_runs_both_forms() {
    let dir = tempfile::tempdir().unwrap();
    let study = format!(
        "{}/studies/mrr1-self-calibration.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let out = dir.path().join("self.md");
    ok(mrrcal(&[
        "compare",
        "--study",
        &study,
        "--trials",
        "2",
        "--solvers",
        "lm",
        "--no-timing",
        "--out",
        out.to_str().unwrap(),
    ]));
    let index = std::fs::read_to_string(&out).unwrap();
    for kind in ["distance", "relative-pose"] {
        let case = dir.path().join(format!("self-{kind}.md"));
        let report = std::fs::read_to_string(&case).unwrap();
        assert!(report.contains(&format!("{kind} measurements")), "{report}");
        assert!(
            index.contains(&format!(
                "| mrr1-self-calibration-{kind} | [self-{kind}.md](self-{kind}.md) | 2/2 |"
            )),
            "{index}"
        );
    }
}

/// The thesis's linear method (ch. 4) on relative poses: the relative-position rows
/// alone (error-model=position) and with the orientation rows (error-model=pose, Δβ of
/// R_P against R_aᵀR_b) both reach the noise on held-out pairs, as lm does.
#[test]
fn the_linear_method_uses_relative_poses_with_and_without_their_orientation() {
    let dir = tempfile::tempdir().unwrap();
    let lm = calibrate("mrr1", "relative-pose", 60, &[], dir.path());
    let sim = dir.path().join("sim-relative-pose");
    for model in ["position", "pose"] {
        let record = dir.path().join(format!("linear-{model}.json"));
        let option = format!("error-model={model}");
        ok(mrrcal(&[
            "calibrate",
            "--robot",
            "mrr1",
            "--frame",
            "known",
            "--solver",
            "linear",
            "--opt",
            &option,
            "--data",
            sim.join("data.csv").to_str().unwrap(),
            "--validation",
            sim.join("validation.csv").to_str().unwrap(),
            "--out",
            dir.path().join("linear.toml").to_str().unwrap(),
            "--json",
            record.to_str().unwrap(),
        ]));
        let after = json(&record)["validation"]["after"].clone();
        let (p, r) = (
            after["rms_position"].as_f64().unwrap(),
            after["rms_orientation"].as_f64().unwrap(),
        );
        eprintln!("linear, error-model={model}: {p:.3e} m, {r:.3e} rad");
        assert!(p < 1.1 * lm.validation("after", "rms_position"), "{model}: {p}");
        assert!(
            r < 1.1 * lm.validation("after", "rms_orientation"),
            "{model}: {r}"
        );
    }
}

/// `design --kind relative-pose` chooses pairs of postures: its plan has the paired
/// joint columns, one row per chosen pair.
#[test]
fn design_plans_pairs_for_relative_poses() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.csv");
    let stdout = ok(mrrcal(&[
        "design",
        "--robot",
        "mrr1",
        "--kind",
        "relative-pose",
        "--poses",
        "8",
        "--candidates",
        "200",
        "--out",
        plan.to_str().unwrap(),
    ]));
    assert!(stdout.contains("chose 8 of 200 candidates"), "{stdout}");
    let text = std::fs::read_to_string(&plan).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("a_q1,a_q2,a_q3,b_q1,b_q2,b_q3"));
    assert_eq!(lines.filter(|l| l.split(',').count() == 6).count(), 8);
}
