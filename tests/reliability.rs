//! Reliability of the command line (issue 15, docs/outputs.md): bad inputs by class,
//! the outputs of a command as one set under injected faults (failed rename, abort,
//! SIGTERM at each rename), concurrent writers, refused outputs, and symlinks and
//! permissions of destinations kept.

mod common;

use common::{assert_one_line_error, mrrcal_env, ok, stderr};
use std::collections::BTreeMap;
use std::fs;
use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::{Command, Output, Stdio};

/// The date of every run here, so that the same command writes the same bytes.
const FIXED_DATE: (&str, &str) = ("SOURCE_DATE_EPOCH", "0");

/// The options of the MRR-1 simulations here: 4 poses of `seed`.
fn four_poses(seed: &str) -> [&str; 4] {
    ["--poses", "4", "--seed", seed]
}

/// [`four_poses`] into `out` with the fixed date and `env`, which may fail: its output.
fn try_simulate(out: &Path, seed: &str, env: &[(&str, &str)]) -> Output {
    let out = out.to_str().unwrap();
    let args = [
        &["simulate", "--robot", "mrr1", "--out", out][..],
        &four_poses(seed),
    ]
    .concat();
    mrrcal_env(&args, &[&[FIXED_DATE][..], env].concat())
}

/// [`four_poses`] into `out` with the fixed date, asserting success.
fn simulate(out: &Path, seed: &str) {
    common::simulate_env("mrr1", out, &four_poses(seed), &[FIXED_DATE]);
}

/// Every file under `dir` (names relative to it) with its contents.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut files = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let name = path.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                files.insert(name, fs::read(&path).unwrap_or_default());
            }
        }
    }
    files
}

/// The staging, backup, journal and lock files under `dir`.
fn leftovers(dir: &Path) -> Vec<String> {
    snapshot(dir)
        .into_keys()
        .filter(|n| n.contains(".mrrcal-"))
        .collect()
}

const WIDE_LIMITS: &str = "name = \"wide\"\n[base]\nposition = [0.0, 0.0, 0.0]\n\
[[module]]\njoint = \"prismatic\"\nbody = [0.0, 0.0, 0.1]\npry = [0.0, 0.0, 0.0]\nlimits = [[-1e308, 1e308]]\n";
const HUGE_BODY: &str = "name = \"huge\"\n[base]\nposition = [1e308, 0.0, 0.0]\n\
[[module]]\njoint = \"revolute\"\nbody = [1e308, 0.0, 0.0]\npry = [0.0, 0.0, 0.0]\n";

/// A bad command line: argv, environment, what the error line must say.
type Case<'a> = (&'a [&'a str], &'a [(&'a str, &'a str)], &'a str);

#[rustfmt::skip]
#[test]
fn bad_inputs_by_class_fail_with_one_line_and_write_nothing() {
    // argv (DIR/ is a fresh directory holding wide.toml and huge.toml), environment,
    // what the error line must say.
    let cases: &[Case] = &[
        // The argument parser.
        (&[], &[], "no command given"),
        (&["--bogus"], &[], "unexpected argument '--bogus'"),
        (&["calibrate"], &[], "required arguments were not provided: --data"),
        (&["simulate", "--robot", "mrr1", "--poses", "x", "--out", "DIR/o"], &[], "invalid value 'x'"),
        (&["fk", "--robot", "mrr1", "--q", "1", "--q", "2"], &[], "cannot be used multiple times"),
        // Results that would not be finite, limits that cannot be sampled.
        (&["simulate", "--robot", "mrr1", "--error-sigma", "1e308", "--out", "DIR/o"], &[], "not finite"),
        (&["simulate", "--robot", "mrr1", "--noise-pos", "1e308", "--out", "DIR/o"], &[], "not finite"),
        (&["simulate", "--robot", "DIR/wide.toml", "--out", "DIR/o"], &[], "width is not finite"),
        (&["simulate", "--robot", "DIR/wide.toml", "--out", "DIR/"], &[], "width is not finite"),
        (&["fk", "--robot", "DIR/huge.toml", "--q", "0"], &[], "not finite"),
        // Counts and the environment.
        (&["simulate", "--robot", "mrr1", "--validation-poses", "0", "--out", "DIR/o"], &[], "--validation-poses"),
        (&["simulate", "--robot", "mrr1", "--out", "DIR/o"], &[("SOURCE_DATE_EPOCH", "yesterday")], "SOURCE_DATE_EPOCH"),
        (&["simulate", "--robot", "mrr1", "--out", "DIR/o"], &[("SOURCE_DATE_EPOCH", "-1")], "SOURCE_DATE_EPOCH"),
        (&["simulate", "--robot", "mrr1", "--out", "DIR/o"], &[("MRRCAL_FAULT", "rename")], "MRRCAL_FAULT"),
        // Paths: control characters escaped, a file where a directory should be.
        (&["fk", "--robot", "DIR/a\nb\u{1b}[2J.toml", "--q", "0"], &[], "a\\nb\\u{1b}[2J.toml"),
        (&["simulate", "--robot", "mrr1", "--out", "DIR/wide.toml/o"], &[], "wide.toml is not a directory"),
    ];
    for (args, env, needle) in cases {
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join("wide.toml"), WIDE_LIMITS).unwrap();
        fs::write(dir.path().join("huge.toml"), HUGE_BODY).unwrap();
        let before = snapshot(dir.path());
        let root = format!("{}/", dir.path().display());
        let args: Vec<String> = args.iter().map(|a| a.replace("DIR/", &root)).collect();
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = mrrcal_env(&args, &[&[FIXED_DATE][..], env].concat());
        assert_one_line_error(&o, &[needle], 1);
        assert_eq!(snapshot(dir.path()), before, "{args:?} wrote something");
    }
}

#[test]
fn help_and_version_go_to_stdout() {
    for args in [&["--help"][..], &["--version"], &["simulate", "--help"]] {
        let o = mrrcal_env(args, &[FIXED_DATE]);
        assert_eq!(o.status.code(), Some(0), "{args:?}");
        assert!(o.stderr.is_empty() && !o.stdout.is_empty(), "{args:?}");
    }
}

#[test]
fn noisy_distances_are_never_negative() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let sim = common::simulate_env(
        "mrr1",
        &out,
        &["--kind", "distance", "--poses", "300", "--noise-pos", "0.5"],
        &[FIXED_DATE],
    );
    let text = fs::read_to_string(sim.data).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let column = header
        .iter()
        .position(|h| h.trim() == "d")
        .expect("a distance column d");
    let distances: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(column).unwrap().trim().parse().unwrap())
        .collect();
    assert_eq!(distances.len(), 300);
    assert!(distances.iter().all(|d| *d >= 0.0), "{distances:?}");
    // σ 0.5 m on distances of about a metre: some draws were negative and drawn again.
    assert!(distances.iter().any(|d| *d < 0.2));
}

/// A failure at each rename leaves the old set; the next run in the directory leaves
/// no staging, backup, journal or lock file.
#[test]
fn a_fault_at_any_rename_leaves_the_old_set() {
    let dir = tempfile::tempdir().unwrap();
    let new_reference = dir.path().join("new");
    simulate(&new_reference, "2");
    let new = snapshot(&new_reference);
    for fault in ["rename", "abort", "term"] {
        for k in 1..=4 {
            let out = dir.path().join(format!("{fault}-{k}"));
            simulate(&out, "1");
            let old = snapshot(&out);
            let spec = format!("{fault}:{k}");
            let o = try_simulate(&out, "2", &[("MRRCAL_FAULT", &spec)]);
            let err = stderr(&o);
            if k == 4 {
                // Three files, three renames: the fourth never comes.
                assert!(o.status.success(), "{spec}: {err}");
                assert_eq!(snapshot(&out), new, "{spec}");
                continue;
            }
            match fault {
                "rename" => assert_one_line_error(&o, &["cannot write"], 1),
                "term" => {
                    assert_eq!(o.status.code(), Some(143), "{spec}: {err}");
                    assert!(
                        err.starts_with("error: interrupted by SIGTERM; no output was written"),
                        "{err}"
                    );
                }
                _ => assert_eq!(o.status.code(), None, "{spec}: killed by SIGABRT; {err}"),
            }
            if fault != "abort" {
                // Rolled back by the process itself.
                assert_eq!(snapshot(&out), old, "{spec}");
            }
            // The next run writing in the directory repairs what a dead process left.
            let urdf = out.join("x.urdf");
            ok(mrrcal_env(
                &["export-urdf", "mrr1", "--out", urdf.to_str().unwrap()],
                &[FIXED_DATE],
            ));
            let mut after = snapshot(&out);
            assert!(after.remove("x.urdf").is_some());
            assert_eq!(after, old, "{spec}: the old set, whole");
            assert!(leftovers(&out).is_empty(), "{spec}: {:?}", leftovers(&out));
        }
    }
}

/// A set spread over two directories is rolled back whole from either of them.
#[test]
fn an_aborted_set_in_two_directories_is_rolled_back_from_either() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    simulate(&data, "1");
    let data_csv = data.join("data.csv");
    let calibrate = |out: &Path, json: &Path, env: &[(&str, &str)]| {
        mrrcal_env(
            &[
                "calibrate",
                "--robot",
                "mrr1",
                "--data",
                data_csv.to_str().unwrap(),
                "--solver",
                "lm",
                "--out",
                out.to_str().unwrap(),
                "--json",
                json.to_str().unwrap(),
            ],
            &[&[FIXED_DATE][..], env].concat(),
        )
    };
    for (k, repair_in) in [(1, "a"), (2, "b"), (2, "a")] {
        let (a, b) = (
            dir.path().join(format!("a{k}{repair_in}")),
            dir.path().join(format!("b{k}{repair_in}")),
        );
        let (robot, json) = (a.join("cal.toml"), b.join("run.json"));
        fs::create_dir_all(&a).unwrap();
        fs::create_dir_all(&b).unwrap();
        fs::write(&robot, "old robot").unwrap();
        fs::write(&json, "old run").unwrap();
        let spec = format!("abort:{k}");
        let o = calibrate(&robot, &json, &[("MRRCAL_FAULT", &spec)]);
        assert_eq!(o.status.code(), None, "{spec}: {}", stderr(&o));
        let repair = if repair_in == "a" { &a } else { &b };
        ok(mrrcal_env(
            &[
                "export-urdf",
                "mrr1",
                "--out",
                repair.join("x.urdf").to_str().unwrap(),
            ],
            &[FIXED_DATE],
        ));
        assert_eq!(
            fs::read_to_string(&robot).unwrap(),
            "old robot",
            "{spec} repaired in {repair_in}"
        );
        assert_eq!(
            fs::read_to_string(&json).unwrap(),
            "old run",
            "{spec} repaired in {repair_in}"
        );
        // The repair restored both directories; the dead writer's lock in the other
        // one is removed by the next run there.
        let other = if repair_in == "a" { &b } else { &a };
        ok(mrrcal_env(
            &[
                "export-urdf",
                "mrr1",
                "--out",
                other.join("x.urdf").to_str().unwrap(),
            ],
            &[FIXED_DATE],
        ));
        assert!(
            leftovers(&a).is_empty() && leftovers(&b).is_empty(),
            "{:?} {:?}",
            leftovers(&a),
            leftovers(&b)
        );
    }
}

#[test]
fn a_destination_locked_by_a_live_process_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    simulate(&out, "1");
    let old = snapshot(&out);
    let mut holder = Command::new("sleep")
        .arg("60")
        .stdin(Stdio::null())
        .spawn()
        .unwrap();
    let lock = out.join(".truth.toml.mrrcal-lock");
    fs::write(&lock, format!("{}\n", holder.id())).unwrap();
    let o = try_simulate(&out, "2", &[]);
    let needle = format!("is being written by process {}", holder.id());
    assert_one_line_error(&o, &[needle.as_str()], 1);
    let mut expected = old.clone();
    expected.insert(".truth.toml.mrrcal-lock".into(), fs::read(&lock).unwrap());
    assert_eq!(snapshot(&out), expected);
    holder.kill().unwrap();
    holder.wait().unwrap();
    // The holder is dead: its lock is stale and removed.
    simulate(&out, "2");
    assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));
}

/// Writers racing for one destination set: each wins whole or is refused with a
/// message, and the set left is one writer's whole set.
#[test]
fn concurrent_writers_leave_one_whole_set() {
    let dir = tempfile::tempdir().unwrap();
    let seeds = 1..=4u64;
    let references: Vec<_> = seeds
        .clone()
        .map(|s| {
            let reference = dir.path().join(format!("ref{s}"));
            simulate(&reference, &s.to_string());
            snapshot(&reference)
        })
        .collect();
    let out = dir.path().join("shared");
    for _round in 0..3 {
        let children: Vec<_> = seeds
            .clone()
            .map(|s| {
                Command::new(env!("CARGO_BIN_EXE_mrrcal"))
                    .args([
                        "simulate",
                        "--robot",
                        "mrr1",
                        "--poses",
                        "4",
                        "--seed",
                        &s.to_string(),
                    ])
                    .arg("--out")
                    .arg(&out)
                    .env("SOURCE_DATE_EPOCH", "0")
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        let mut winners = 0;
        for child in children {
            let o = child.wait_with_output().unwrap();
            if o.status.success() {
                winners += 1;
            } else {
                assert_one_line_error(&o, &["is being written by process"], 1);
            }
        }
        assert!(winners >= 1);
        let left = snapshot(&out);
        assert!(references.contains(&left), "a mixed set: {:?}", left.keys());
    }
}

#[test]
fn same_path_twice_and_input_overwrites_are_refused_before_writing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    simulate(&out, "1");
    let before = snapshot(dir.path());
    // The truth robot as the input of a simulation into the same directory.
    let truth = out.join("truth.toml");
    let o = mrrcal_env(
        &[
            "simulate",
            "--robot",
            truth.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &[FIXED_DATE],
    );
    assert_one_line_error(&o, &["it is an input of this command"], 1);
    // One path given twice, directly and through a symlink.
    let link = dir.path().join("link.toml");
    std::os::unix::fs::symlink(dir.path().join("o.toml"), &link).unwrap();
    let data = out.join("data.csv");
    for json in [dir.path().join("o.toml"), link.clone()] {
        let o = mrrcal_env(
            &[
                "calibrate",
                "--robot",
                "mrr1",
                "--data",
                data.to_str().unwrap(),
                "--solver",
                "lm",
                "--out",
                dir.path().join("o.toml").to_str().unwrap(),
                "--json",
                json.to_str().unwrap(),
            ],
            &[FIXED_DATE],
        );
        assert_one_line_error(&o, &["is named twice as an output"], 1);
    }
    fs::remove_file(&link).unwrap();
    assert_eq!(snapshot(dir.path()), before);
    // calibrate: the measurements as the run record; the nominal robot as the result.
    let robot = dir.path().join("robot.toml");
    fs::write(&robot, fs::read(&truth).unwrap()).unwrap();
    let before = snapshot(dir.path());
    let calibrate = |out: &Path, json: &Path, force: bool| {
        let mut args = vec![
            "calibrate",
            "--robot",
            robot.to_str().unwrap(),
            "--data",
            data.to_str().unwrap(),
        ];
        args.extend(["--out", out.to_str().unwrap(), "--json", json.to_str().unwrap()]);
        if force {
            args.push("--force");
        }
        mrrcal_env(&args, &[FIXED_DATE])
    };
    let elsewhere = dir.path().join("run.json");
    let o = calibrate(&dir.path().join("cal.toml"), &data, true);
    assert_one_line_error(&o, &["it is an input of this command"], 1);
    let o = calibrate(&robot, &elsewhere, false);
    assert_one_line_error(&o, &["give --force"], 1);
    assert!(o.stdout.is_empty(), "refused before the solve");
    assert_eq!(snapshot(dir.path()), before);
    ok(calibrate(&robot, &elsewhere, true));
    // compare's derived runs CSV over its measurements; analyze's JSON over its data.
    let runs = out.join("rep-runs.csv");
    fs::copy(&data, &runs).unwrap();
    let (runs_s, report) = (runs.to_str().unwrap(), out.join("rep.md"));
    let o = mrrcal_env(
        &[
            "compare",
            "--robot",
            "mrr1",
            "--data",
            runs_s,
            "--solvers",
            "lm",
            "--trials",
            "1",
        ]
        .into_iter()
        .chain(["--out", report.to_str().unwrap()])
        .collect::<Vec<_>>(),
        &[FIXED_DATE],
    );
    assert_one_line_error(&o, &["it is an input of this command"], 1);
    assert_eq!(fs::read(&runs).unwrap(), fs::read(&data).unwrap());
    assert!(!report.exists());
    let o = mrrcal_env(
        &["analyze", "--robot", "mrr1", "--data", runs_s, "--json", runs_s],
        &[FIXED_DATE],
    );
    assert_one_line_error(&o, &["it is an input of this command"], 1);
    assert_eq!(fs::read(&runs).unwrap(), fs::read(&data).unwrap());
    let calibrated = fs::read_to_string(&robot).unwrap();
    assert!(
        calibrated.contains("[calibration]") && calibrated.contains("solver = \"lm\""),
        "{calibrated}"
    );
}

#[test]
fn symlinks_and_permissions_of_destinations_are_kept() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let elsewhere = dir.path().join("elsewhere");
    simulate(&out, "1");
    fs::create_dir(&elsewhere).unwrap();
    fs::rename(out.join("truth.toml"), elsewhere.join("real.toml")).unwrap();
    std::os::unix::fs::symlink("../elsewhere/real.toml", out.join("truth.toml")).unwrap();
    fs::set_permissions(out.join("data.csv"), fs::Permissions::from_mode(0o640)).unwrap();
    let reference = dir.path().join("ref");
    simulate(&reference, "2");
    simulate(&out, "2");
    let truth = out.join("truth.toml");
    assert!(fs::symlink_metadata(&truth).unwrap().file_type().is_symlink());
    assert_eq!(
        fs::read(elsewhere.join("real.toml")).unwrap(),
        fs::read(reference.join("truth.toml")).unwrap()
    );
    let mode = fs::metadata(out.join("data.csv")).unwrap().permissions().mode();
    assert_eq!(mode & 0o777, 0o640);
    assert_eq!(
        fs::read(out.join("data.csv")).unwrap(),
        fs::read(reference.join("data.csv")).unwrap()
    );
    assert!(leftovers(dir.path()).is_empty(), "{:?}", leftovers(dir.path()));
    // A missing output directory is made.
    let deep = dir.path().join("a/b/c");
    simulate(&deep, "1");
    assert!(deep.join("data.csv").is_file());
}
