//! `calibrate --report cal.md`: the Markdown report of one calibration and its plots.
//!
//! - The report and its three plots are written with the other outputs, with every
//!   section; its numbers are the JSON run record's (accuracy, identified parameters,
//!   standard errors), formatted here from the JSON independently of the renderer.
//! - The plots hold one mark per posture (bars before and after, one scatter point
//!   per posture and joint).
//! - A row given a gross error is in the flagged table as an outlier.
//! - Nothing is written on bad input; the same seed with `--no-timing` gives
//!   byte-identical files.

mod common;

use common::{assert_bad_input, files_in, json, mrrcal, simulate, with_gross_errors};
use std::fs;
use std::path::Path;

const SECTIONS: [&str; 9] = [
    "## Run card",
    "## Accuracy",
    "## Error per posture",
    "## Error against each joint",
    "## Identified parameters",
    "### Most correlated pairs",
    "## Flagged rows",
    "## Setup",
    "### Notes",
];

const PLOTS: [&str; 3] = ["cal-errors.svg", "cal-joints.svg", "cal-parameters.svg"];

/// `calibrate` MRR-1 on `data` (validation `validation`) with the report `cal.md` and
/// the outputs `cal.toml`, `cal.json` in `dir`; its stdout.
fn calibrate(data: &str, validation: &str, dir: &Path, extra: &[&str]) -> String {
    let report = dir.join("cal.md");
    let mut args = vec![
        "--robot",
        "mrr1",
        "--data",
        data,
        "--validation",
        validation,
        "--report",
        report.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    common::calibrate_json(dir, "cal", &args).0
}

#[test]
fn the_report_has_every_section_and_the_run_records_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(
        "mrr1",
        &dir.path().join("sim"),
        &[
            "--kind",
            "pose",
            "--poses",
            "40",
            "--seed",
            "4",
            "--noise-pos",
            "1e-5",
            "--noise-rot",
            "1e-5",
        ],
    );
    let out = dir.path().join("a");
    calibrate(&sim.data, &sim.validation, &out, &["--no-timing"]);
    assert_eq!(
        files_in(&out),
        [
            "cal-errors.svg",
            "cal-joints.svg",
            "cal-parameters.svg",
            "cal.json",
            "cal.md",
            "cal.toml"
        ]
    );
    let md = fs::read_to_string(out.join("cal.md")).unwrap();
    for section in SECTIONS {
        assert!(md.contains(&format!("\n{section}\n")), "no {section}: {md}");
    }
    for plot in PLOTS {
        assert!(md.contains(&format!("]({plot})")), "{plot} is not linked");
    }
    assert!(!md.contains("Model selection"), "no --model auto, no CV table");
    assert!(
        !md.contains("**date**") && !md.contains("**solve time**"),
        "--no-timing"
    );
    for row in [
        "| **seed** | 1 |",
        "| **solver** | `lm` |",
        "**mrrcal**",
        "**options as used**",
    ] {
        assert!(md.contains(row), "run card lacks {row}");
    }

    // The numbers are the run record's.
    let record = json(out.join("cal.json"));
    let mm = |v: &serde_json::Value| format!("{:.4}", v.as_f64().unwrap() * 1e3);
    let deg = |v: &serde_json::Value| format!("{:.4}", v.as_f64().unwrap().to_degrees());
    for (set, label) in [
        ("data", "fit, 40 poses"),
        ("validation", "validation, 40 held-out poses"),
    ] {
        let (b, a) = (&record[set]["before"], &record[set]["after"]);
        let before = format!(
            "| {label} | before | {} | {} | {} | {} |",
            mm(&b["rms_position"]),
            mm(&b["max_position"]),
            deg(&b["rms_orientation"]),
            deg(&b["max_orientation"])
        );
        let after = format!(
            "|  | after | {} | {} | {} | {} |",
            mm(&a["rms_position"]),
            mm(&a["max_position"]),
            deg(&a["rms_orientation"]),
            deg(&a["max_orientation"])
        );
        assert!(
            md.contains(&format!("{before}\n{after}\n")),
            "{set}: {before} / {after} in {md}"
        );
    }
    let names = record["record"]["parameter_names"].as_array().unwrap();
    let values = record["record"]["parameters"].as_array().unwrap();
    let errors = record["uncertainty"]["standard_errors"].as_array().unwrap();
    assert_eq!(names.len(), errors.len());
    for ((name, value), se) in names.iter().zip(values).zip(errors) {
        let name = name.as_str().unwrap();
        let angle = ["roll", "pitch", "yaw", "dr", "dp", "ds"]
            .iter()
            .any(|a| name.ends_with(&format!(".{a}")));
        let shown = |v: f64| {
            if angle {
                format!("{:.4}", v.to_degrees() * 1e3)
            } else {
                format!("{:.4}", v * 1e3)
            }
        };
        let line = format!(
            "| `{name}` | {} | {} | {} |",
            shown(value.as_f64().unwrap()),
            shown(se[1].as_f64().unwrap()),
            if angle { "mdeg" } else { "mm" }
        );
        assert!(md.contains(&line), "{line} in {md}");
    }

    // One mark per posture: two bars each (fit and validation, 40 each) beside the
    // background, and one point per posture and joint variable (3 of MRR-1).
    let svg = |name: &str| fs::read_to_string(out.join(name)).unwrap();
    assert_eq!(svg("cal-errors.svg").matches("<rect").count(), 1 + 2 * 80);
    let joints = svg("cal-joints.svg");
    assert_eq!(joints.matches("<circle").count(), 3 * 80);
    for axis in ["q1 (deg)", "q2 (deg)", "q3 (mm)"] {
        assert!(joints.contains(axis), "{axis}");
    }
    let parameters = svg("cal-parameters.svg");
    for name in names {
        assert!(
            parameters.contains(&format!(">\n{}\n</text>", name.as_str().unwrap())),
            "{name}"
        );
    }

    // The same seed with --no-timing: byte-identical files.
    let again = dir.path().join("b");
    calibrate(&sim.data, &sim.validation, &again, &["--no-timing"]);
    for name in PLOTS.iter().chain(&["cal.md"]) {
        assert_eq!(
            fs::read(out.join(name)).unwrap(),
            fs::read(again.join(name)).unwrap(),
            "{name} differs between two runs"
        );
    }
    // With timing the card says when and how long.
    let timed = dir.path().join("c");
    calibrate(&sim.data, &sim.validation, &timed, &[]);
    let md = fs::read_to_string(timed.join("cal.md")).unwrap();
    assert!(md.contains("**date**") && md.contains("**solve time**"));
}

/// A fit row shifted by 2 mm is flagged as an outlier in the report's table.
#[test]
fn a_gross_error_is_in_the_flagged_table() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(
        "mrr1",
        &dir.path().join("sim"),
        &[
            "--kind",
            "position",
            "--poses",
            "60",
            "--seed",
            "8",
            "--noise-pos",
            "1e-5",
        ],
    );
    let bad = dir.path().join("bad.csv");
    // Columns q1, q2, q3, x, y, z: x is column 3.
    with_gross_errors(&sim.data, bad.to_str().unwrap(), &[17], 3, 2e-3);
    let out = dir.path().join("r");
    calibrate(bad.to_str().unwrap(), &sim.validation, &out, &["--no-timing"]);
    let md = fs::read_to_string(out.join("cal.md")).unwrap();
    let flagged = md.split("## Flagged rows").nth(1).unwrap();
    let row = flagged
        .lines()
        .find(|l| l.starts_with("| fit | 17 |"))
        .unwrap_or_else(|| panic!("line 17 not flagged: {flagged}"));
    assert!(row.ends_with("outlier |") || row.contains("outlier,"), "{row}");
    assert!(
        !flagged
            .lines()
            .any(|l| l.starts_with("| fit |") && !l.starts_with("| fit | 17 |") && l.contains("outlier")),
        "only line 17 is an outlier: {flagged}"
    );
}

/// With `--model auto` the report has the cross-validation table of the run record,
/// the chosen model in bold.
#[test]
fn the_model_selection_table_is_the_run_records() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(
        "mrr1",
        &dir.path().join("sim"),
        &[
            "--kind",
            "position",
            "--poses",
            "30",
            "--seed",
            "3",
            "--noise-pos",
            "1e-5",
        ],
    );
    let out = dir.path().join("auto");
    calibrate(
        &sim.data,
        &sim.validation,
        &out,
        &["--model", "auto", "--no-timing"],
    );
    let md = fs::read_to_string(out.join("cal.md")).unwrap();
    let section = md
        .split("## Model selection (cross-validation)")
        .nth(1)
        .unwrap_or_else(|| panic!("no model selection: {md}"));
    let record = json(out.join("cal.json"));
    let candidates = record["setup"]["cross_validation"]["candidates"]
        .as_array()
        .unwrap();
    assert!(!candidates.is_empty());
    for c in candidates {
        let model = c["model"].as_str().unwrap();
        let chosen = c["chosen"].as_bool().unwrap();
        let name = if chosen {
            format!("| **`{model}`** |")
        } else {
            format!("| `{model}` |")
        };
        let line = section
            .lines()
            .find(|l| l.starts_with(&name))
            .unwrap_or_else(|| panic!("{name} not in {section}"));
        let rms = format!("| {:.4} |", c["rms_position"].as_f64().unwrap() * 1e3);
        assert!(line.contains(&rms), "{line}: {rms}");
        assert_eq!(line.ends_with("| yes |"), chosen, "{line}");
    }
}

#[test]
fn nothing_is_written_on_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(
        "mrr1",
        &dir.path().join("sim"),
        &["--kind", "pose", "--poses", "20", "--seed", "2"],
    );
    let out = dir.path().join("out");
    fs::create_dir(&out).unwrap();
    let run = |extra: &[&str]| {
        let cal = out.join("cal.toml");
        let mut args = vec!["calibrate", "--robot", "mrr1", "--out", cal.to_str().unwrap()];
        args.extend_from_slice(extra);
        mrrcal(&args)
    };
    let report = out.join("cal.md");
    let report = report.to_str().unwrap();
    // A data file with a bad field: its line and column are named.
    let broken = dir.path().join("broken.csv");
    let text = fs::read_to_string(&sim.data).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut fields: Vec<&str> = lines[3].split(',').collect();
    fields[4] = "abc";
    lines[3] = fields.join(",");
    fs::write(&broken, lines.join("\n") + "\n").unwrap();
    assert_bad_input(
        &run(&["--data", broken.to_str().unwrap(), "--report", report]),
        &["broken.csv", "line 4"],
    );
    // The report over an input; a plot over another output; --no-timing alone.
    let plot_as_json = out.join("cal-joints.svg");
    for (extra, needle) in [
        (
            vec!["--data", &sim.data, "--report", &sim.data],
            "it is an input of this command",
        ),
        (
            vec![
                "--data",
                &sim.data,
                "--report",
                report,
                "--json",
                plot_as_json.to_str().unwrap(),
            ],
            "named twice",
        ),
        (vec!["--data", &sim.data, "--no-timing"], "--report"),
    ] {
        assert_bad_input(&run(&extra), &[needle]);
    }
    assert!(files_in(&out).is_empty(), "{:?}", files_in(&out));
    assert_eq!(fs::read_to_string(&sim.data).unwrap(), text);
}
