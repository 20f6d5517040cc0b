//! One setup layer for every command: `calibrate` and `compare` make the same problem
//! from the same files and options — the same free and fixed parameters, the same
//! registered start, the same residuals.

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
