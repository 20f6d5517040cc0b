//! Helpers shared by the integration tests that drive the `mrrcal` binary.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// Run `mrrcal` with `args`.
pub fn mrrcal(args: &[&str]) -> Output {
    mrrcal_env(args, &[])
}

/// Run `mrrcal` with `args` and the environment variables `env` set. The fault hook
/// `MRRCAL_FAULT` (docs/outputs.md) of the tests' own environment is removed, so that
/// only `env` can inject a fault.
pub fn mrrcal_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_mrrcal"));
    command.args(args).env_remove("MRRCAL_FAULT");
    for (k, v) in env {
        command.env(k, v);
    }
    command.output().expect("the binary runs")
}

/// Its stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Its stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Bad input: exit 2, stderr starting `error:` and mentioning every `needle`, no
/// panic or backtrace.
pub fn assert_bad_input(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "exit status; stderr: {err}");
    assert!(err.starts_with("error:"), "stderr: {err}");
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "stderr: {err}"
    );
    for n in needles {
        assert!(err.contains(n), "stderr lacks '{n}': {err}");
    }
}

/// [`assert_bad_input`] with the whole message on one `error:` line, which holds every
/// `needle`, followed by at most `hints` lines starting `hint:`.
pub fn assert_one_line_error(o: &Output, needles: &[&str], hints: usize) {
    assert_bad_input(o, &[]);
    let err = stderr(o);
    let lines: Vec<&str> = err.lines().collect();
    for n in needles {
        assert!(lines[0].contains(n), "the error line lacks '{n}': {err}");
    }
    assert!(
        lines.len() <= 1 + hints && lines[1..].iter().all(|l| l.starts_with("hint:")),
        "more than an error line and {hints} hint lines: {err}"
    );
}

/// The files in `dir`, sorted: to check that a failure wrote nothing.
pub fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Assert that the run succeeded; its stdout.
pub fn ok(o: Output) -> String {
    assert!(o.status.success(), "stderr: {}", stderr(&o));
    stdout(&o)
}

/// The path of the test input `tests/data/<name>`.
pub fn test_data(name: &str) -> String {
    format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// A robot file (docs/robot-toml.md), parsed.
pub fn robot_file(path: impl AsRef<Path>) -> mrrcal_problems::robot::Robot {
    let path = path.as_ref();
    let name = path.to_str().expect("a UTF-8 path");
    mrrcal_problems::io::robot_toml::parse(&std::fs::read_to_string(path).unwrap(), name).unwrap()
}

/// A JSON file, parsed.
pub fn json(path: impl AsRef<Path>) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `mrrcal calibrate ARGS --out DIR/NAME.toml --json DIR/NAME.json --force`, asserting
/// success: its stdout and the run record. `args` name the robot, the data and any
/// other option.
pub fn calibrate_json(dir: &Path, name: &str, args: &[&str]) -> (String, serde_json::Value) {
    let (out, record) = (dir.join(format!("{name}.toml")), dir.join(format!("{name}.json")));
    let mut all = vec!["calibrate"];
    all.extend_from_slice(args);
    all.extend([
        "--out",
        out.to_str().expect("a UTF-8 path"),
        "--json",
        record.to_str().expect("a UTF-8 path"),
        "--force",
    ]);
    let text = ok(mrrcal(&all));
    (text, json(&record))
}

/// Copy the measurement CSV `from` to `to` with the measured x of the given lines
/// (1-based, the header is line 1) shifted by `shift` metres: gross errors on purpose.
/// `x_column` is x's 0-based column (after the joint columns).
pub fn with_gross_errors(from: &str, to: &str, lines_to_shift: &[usize], x_column: usize, shift: f64) {
    let text = std::fs::read_to_string(from).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for &line in lines_to_shift {
        let mut fields: Vec<String> = lines[line - 1].split(',').map(String::from).collect();
        let x: f64 = fields[x_column].parse().unwrap();
        fields[x_column] = format!("{}", x + shift);
        lines[line - 1] = fields.join(",");
    }
    std::fs::write(to, lines.join("\n") + "\n").unwrap();
}

/// Simulate measurements of `robot` into the directory `out` (`simulate --robot ROBOT
/// … --out OUT`, with `extra` options such as `--kind pose --poses 50 --seed 3`),
/// asserting success; the paths of its data, validation and truth files.
pub fn simulate(robot: &str, out: &Path, extra: &[&str]) -> Simulated {
    simulate_env(robot, out, extra, &[])
}

/// [`simulate`] with the environment variables `env` set (see [`mrrcal_env`]).
pub fn simulate_env(robot: &str, out: &Path, extra: &[&str], env: &[(&str, &str)]) -> Simulated {
    let out_text = out.to_str().expect("a UTF-8 path");
    let mut args = vec!["simulate", "--robot", robot, "--out", out_text];
    args.extend_from_slice(extra);
    ok(mrrcal_env(&args, env));
    Simulated {
        data: out.join("data.csv").to_str().unwrap().to_string(),
        validation: out.join("validation.csv").to_str().unwrap().to_string(),
        truth: out.join("truth.toml").to_str().unwrap().to_string(),
    }
}

/// The files a [`simulate`] run wrote.
pub struct Simulated {
    /// `data.csv`.
    pub data: String,
    /// `validation.csv`.
    pub validation: String,
    /// `truth.toml`.
    pub truth: String,
}
