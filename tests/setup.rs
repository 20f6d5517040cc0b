//! One setup layer for every command: `calibrate` and `compare` make the same problem
//! from the same files and options — the same free and fixed parameters, the same
//! registered start, the same residuals; and a known frame that the data do not fit
//! is said.

mod common;

use clap::Parser;
use mrrcal::args::Defaults;
use mrrcal::cli::{Cli, Command};
use mrrcal::compare::study::Source;
use mrrcal::setup::prepare;
use mrrcal_solvers::problem::{Residuals, Vector};

#[test]
fn calibrate_and_compare_make_the_same_problem() {
    let dir = tempfile::tempdir().unwrap();
    let sim = common::simulate(
        "arm6",
        &dir.path().join("sim"),
        &[
            "--kind",
            "position",
            "--poses",
            "30",
            "--noise-pos",
            "1e-5",
            "--seed",
            "3",
        ],
    );
    let model = [
        "--model",
        "joint-offsets",
        "--free",
        "m2.*",
        "--sigma-pos",
        "0.01mm",
    ];
    let files = [
        "--robot",
        "arm6",
        "--data",
        &sim.data,
        "--validation",
        &sim.validation,
    ];
    let args = |command: &str, out: &str| {
        let mut v = vec!["mrrcal", command];
        v.extend_from_slice(&files);
        v.extend_from_slice(&model);
        v.extend_from_slice(&["--out", out]);
        Cli::try_parse_from(v).unwrap()
    };
    let (Command::Calibrate(calibrate), Command::Compare(compare)) = (
        args("calibrate", "c.toml").command,
        args("compare", "r.md").command,
    ) else {
        panic!("parsed as other commands");
    };
    // What `calibrate` prepares.
    let inputs = mrrcal::setup::Inputs {
        robot: calibrate.robot.source().unwrap(),
        from: None,
        data: calibrate.data.clone(),
        validation: calibrate.validation.clone(),
        holdout: None,
        columns: calibrate.columns.options().unwrap(),
    };
    let from_calibrate = prepare(&inputs, &calibrate.model.spec(Defaults::MEASURED).unwrap()).unwrap();
    // What `compare` prepares.
    let study = mrrcal::commands::compare::resolve_plan(&compare)
        .unwrap()
        .studies
        .remove(0);
    let Source::Files(files) = &study.source else {
        panic!("a user-file study")
    };
    let from_compare = &files.prepared;
    assert_eq!(
        from_calibrate.setup.free_parameters,
        from_compare.setup.free_parameters
    );
    assert_eq!(from_calibrate.setup.fixed_unseen, from_compare.setup.fixed_unseen);
    assert_eq!(from_calibrate.setup.decisions, from_compare.setup.decisions);
    let x = Vector::from_element(from_calibrate.problem.num_params(), 1e-4);
    assert_eq!(
        from_calibrate.problem.residuals(&x).unwrap(),
        from_compare.problem.residuals(&x).unwrap()
    );
    // The model options reached both: joint offsets and module 2, frame registered.
    assert!(from_calibrate.setup.free_parameters.iter().any(|p| p == "m2.dx"));
    assert!(from_calibrate.setup.free_parameters.iter().any(|p| p == "base.x"));
    assert!(!from_calibrate.setup.free_parameters.iter().any(|p| p == "m3.dx"));
}

/// Positions given with `--frame known` but measured in another frame (arm6's
/// simulated positions moved by 2 m along x, as a tracker's would be) are a warning
/// that names both RMS errors and `--frame unknown`; in the robot's own frame, or with
/// `--frame unknown`, there is none.
#[test]
fn a_known_frame_that_does_not_fit_is_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let sim = common::simulate(
        "arm6",
        &dir.path().join("sim"),
        &["--kind", "position", "--poses", "20", "--seed", "2"],
    );
    let text = std::fs::read_to_string(&sim.data).unwrap();
    let mut lines = text.lines();
    let mut moved = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let mut fields: Vec<String> = line.split(',').map(str::to_string).collect();
        let x: f64 = fields[6].parse().unwrap();
        fields[6] = (x + 2.0).to_string();
        moved.push_str(&(fields.join(",") + "\n"));
    }
    let tracker = dir.path().join("tracker.csv");
    std::fs::write(&tracker, moved).unwrap();
    let out = dir.path().join("cal.toml");
    let run = |data: &str, frame: &str| {
        let output = common::mrrcal(&[
            "calibrate",
            "--robot",
            "arm6",
            "--data",
            data,
            "--frame",
            frame,
            "--out",
            out.to_str().unwrap(),
            "--force",
        ]);
        let stderr = common::stderr(&output);
        common::ok(output);
        stderr
    };
    let warned = run(tracker.to_str().unwrap(), "known");
    assert!(
        warned.contains("warning:")
            && warned.contains("probably in another frame")
            && warned.contains("--frame unknown"),
        "{warned}"
    );
    let given: f64 = warned
        .split("nominal model is ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|v| v.parse().ok())
        .expect("the RMS in the robot file's frame");
    assert!((1900.0..2100.0).contains(&given), "about the 2 m moved: {warned}");
    for (data, frame) in [
        (sim.data.as_str(), "known"),
        (tracker.to_str().unwrap(), "unknown"),
    ] {
        let stderr = run(data, frame);
        assert!(
            !stderr.contains("another frame"),
            "{data} --frame {frame}: {stderr}"
        );
    }
}
