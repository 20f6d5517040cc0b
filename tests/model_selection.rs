//! `--model auto`: cross-validation chooses the model the data support
//! (docs/statistics.md, "Choosing the model"). Truth is known: robots whose only
//! errors are joint offsets, or errors everywhere, or none.

mod common;

use common::{json, mrrcal, ok, simulate};
use std::path::Path;

/// arm6 as TOML with every joint's zero offset (the static s angle, docs/model.md)
/// moved by `offset_deg`.
fn arm6_with_offsets(offset_deg: f64) -> String {
    let text = ok(mrrcal(&["show", "--robot", "arm6"]));
    let mut in_module = false;
    text.lines()
        .map(|line| {
            if line.starts_with("[[module]]") {
                in_module = true;
            }
            match line.strip_prefix("pry = [").filter(|_| in_module) {
                Some(rest) => {
                    let values: Vec<f64> = rest
                        .trim_end_matches(']')
                        .split(',')
                        .map(|v| v.trim().parse().unwrap())
                        .collect();
                    format!("pry = [{}, {}, {}]", values[0], values[1], values[2] + offset_deg)
                }
                None => line.to_string(),
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

/// Calibrate arm6 with `--model auto` on `data`; the chosen model and the run record.
fn auto(data: &str, validation: &str, dir: &Path) -> (String, serde_json::Value) {
    let run = dir.join("run.json");
    ok(mrrcal(&[
        "calibrate",
        "--robot",
        "arm6",
        "--data",
        data,
        "--validation",
        validation,
        "--model",
        "auto",
        "--out",
        dir.join("cal.toml").to_str().unwrap(),
        "--json",
        run.to_str().unwrap(),
    ]));
    let record = json(&run);
    let cv = &record["setup"]["cross_validation"];
    let chosen = cv["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["chosen"] == true)
        .map(|c| c["model"].as_str().unwrap().to_string())
        .collect::<Vec<_>>();
    assert_eq!(chosen.len(), 1, "{cv}");
    (chosen[0].clone(), record)
}

fn validation_rms(record: &serde_json::Value) -> f64 {
    record["validation"]["after"]["rms_position"].as_f64().unwrap()
}

#[test]
fn offsets_only_choose_joint_offsets_and_everything_chooses_full() {
    let dir = tempfile::tempdir().unwrap();
    let noise = [
        "--kind",
        "position",
        "--poses",
        "60",
        "--noise-pos",
        "2e-5",
        "--seed",
        "3",
    ];
    // Only zero offsets wrong (0.3° each): the joint-offsets model is complete.
    let truth = dir.path().join("offsets.toml");
    std::fs::write(&truth, arm6_with_offsets(0.3)).unwrap();
    let mut args = noise.to_vec();
    args.extend(["--error-sigma", "0"]);
    let offsets = simulate(truth.to_str().unwrap(), &dir.path().join("offsets"), &args);
    let (chosen, record) = auto(&offsets.data, &offsets.validation, dir.path());
    assert_eq!(chosen, "joint-offsets", "{}", record["setup"]["cross_validation"]);
    let decision = record["setup"]["decisions"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["setting"] == "model")
        .unwrap()
        .clone();
    assert_eq!(decision["value"], "joint-offsets");
    assert!(
        decision["reason"].as_str().unwrap().contains("cross-validation"),
        "{decision}"
    );
    // The chosen model predicts held-out poses at the noise floor (√3·σ).
    assert!(
        validation_rms(&record) < 1.5 * 3f64.sqrt() * 2e-5,
        "{}",
        validation_rms(&record)
    );

    // Errors in every parameter: only the full model reaches the floor.
    let mut args = noise.to_vec();
    args.extend(["--error-sigma", "0.001"]);
    let everything = simulate("arm6", &dir.path().join("everything"), &args);
    let (chosen, record) = auto(&everything.data, &everything.validation, dir.path());
    assert_eq!(chosen, "full", "{}", record["setup"]["cross_validation"]);
    let candidates = record["setup"]["cross_validation"]["candidates"]
        .as_array()
        .unwrap()
        .clone();
    assert_eq!(candidates.len(), 3);
    let cv = |model: &str| {
        candidates.iter().find(|c| c["model"] == model).unwrap()["rms_position"]
            .as_f64()
            .unwrap()
    };
    assert!(cv("full") < cv("joint-offsets") && cv("joint-offsets") < cv("registration"));
    // The CV estimate of the held-out error agrees with the held-out file's (±30 %).
    let held_out = validation_rms(&record);
    assert!(
        (cv("full") / held_out - 1.0).abs() < 0.3,
        "CV {} vs held out {held_out}",
        cv("full")
    );
}

#[test]
fn an_exact_model_chooses_the_simplest() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(
        "arm6",
        &dir.path().join("exact"),
        &[
            "--kind",
            "position",
            "--poses",
            "45",
            "--error-sigma",
            "0",
            "--noise-pos",
            "2e-5",
            "--seed",
            "5",
        ],
    );
    let (chosen, record) = auto(&sim.data, &sim.validation, dir.path());
    assert_eq!(chosen, "registration", "{}", record["setup"]["cross_validation"]);
    // 45 measurements: 10-fold, interleaved.
    assert_eq!(record["setup"]["cross_validation"]["folds"], 10);
}

#[test]
fn too_few_measurements_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(
        "arm6",
        &dir.path().join("two"),
        &["--kind", "position", "--poses", "2"],
    );
    let out = dir.path().join("cal.toml");
    let o = mrrcal(&[
        "calibrate",
        "--robot",
        "arm6",
        "--data",
        &sim.data,
        "--model",
        "auto",
        "--out",
        out.to_str().unwrap(),
    ]);
    common::assert_bad_input(&o, &["--model auto", "cross-validation needs at least 3"]);
    assert!(!out.exists());
}
