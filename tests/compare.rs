//! `mrrcal compare` end to end: the report and the files beside it, determinism
//! across repeated runs and thread counts, the thesis's contrasts on the built-in
//! studies, user files with and without a truth, run-time refusals recorded as
//! failed runs, and every bad solver spec refused before any work.
//!
//! Kept fast with three trials and short GA budgets (`--opt ga.generations=30`).

mod common;

use common::{assert_bad_input, files_in, mrrcal, stderr};
use std::path::Path;
use std::process::{Command, Output};

/// Cheap budgets for the stochastic and derivative-free back ends.
const CHEAP: &[&str] = &[
    "--opt",
    "ga.generations=30",
    "--opt",
    "ga-lm.ga.generations=10",
    "--opt",
    "nelder-mead.max-iterations=2000",
    "--opt",
    "pso.max-iterations=100",
];

/// Run `compare` in `dir` writing `NAME.md` there (a relative `--out`, so that the
/// reports of different directories can be compared byte for byte); returns the output.
fn compare(dir: &Path, name: &str, extra: &[&str]) -> Output {
    let out = format!("{name}.md");
    let mut args = vec!["compare", "--out", out.as_str()];
    args.extend_from_slice(extra);
    let o = Command::new(env!("CARGO_BIN_EXE_mrrcal"))
        .args(&args)
        .current_dir(dir)
        .output()
        .expect("the binary runs");
    assert!(o.status.success(), "compare {extra:?}: {}", stderr(&o));
    o
}

/// The CSV rows as maps column → value.
fn runs(path: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let head: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    reader
        .records()
        .map(|r| {
            head.iter()
                .cloned()
                .zip(r.unwrap().iter().map(String::from))
                .collect()
        })
        .collect()
}

fn successes(rows: &[std::collections::BTreeMap<String, String>], solver: &str) -> (usize, usize) {
    let mine: Vec<_> = rows.iter().filter(|r| r["solver"] == solver).collect();
    (
        mine.iter().filter(|r| r["outcome"] == "success").count(),
        mine.len(),
    )
}

#[test]
fn reports_are_identical_across_runs_and_thread_counts() {
    let dirs: Vec<tempfile::TempDir> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    for (dir, threads) in dirs.iter().zip(["1", "2", "2"]) {
        let mut args = vec![
            "--problem",
            "mrr1",
            "--trials",
            "3",
            "--threads",
            threads,
            "--no-timing",
        ];
        args.extend_from_slice(CHEAP);
        compare(dir.path(), "mrr1", &args);
    }
    let names = files_in(dirs[0].path());
    assert_eq!(
        names,
        [
            "mrr1-convergence.svg",
            "mrr1-ecdf.svg",
            "mrr1-runs.csv",
            "mrr1.md"
        ]
    );
    for dir in &dirs[1..] {
        assert_eq!(files_in(dir.path()), names);
        for n in &names {
            let a = std::fs::read(dirs[0].path().join(n)).unwrap();
            let b = std::fs::read(dir.path().join(n)).unwrap();
            assert!(a == b, "{n} differs between runs");
        }
    }
    let md = std::fs::read_to_string(dirs[0].path().join("mrr1.md")).unwrap();
    assert!(
        !md.contains("machine") && !md.contains("ms |"),
        "no timing or machine with --no-timing"
    );
}

#[test]
fn timing_is_the_only_difference_with_timing_on() {
    let (plain, timed) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let mut args = vec!["--problem", "mrr1", "--trials", "2", "--solvers", "lm,qp,linear"];
    compare(timed.path(), "r", &args);
    args.push("--no-timing");
    compare(plain.path(), "r", &args);
    let (a, b) = (
        runs(&plain.path().join("r-runs.csv")),
        runs(&timed.path().join("r-runs.csv")),
    );
    assert_eq!(a.len(), 6);
    for (x, y) in a.iter().zip(&b) {
        let mut y = y.clone();
        let seconds: f64 = y.remove("solve_seconds").unwrap().parse().unwrap();
        assert!(seconds > 0.0 && seconds < 10.0, "{seconds}");
        assert_eq!(x, &y);
    }
    let md = std::fs::read_to_string(timed.path().join("r.md")).unwrap();
    assert!(md.contains("**machine**") && md.contains("| time |"), "{md}");
    // The plots do not contain times.
    for n in ["r-convergence.svg", "r-ecdf.svg"] {
        assert_eq!(
            std::fs::read(plain.path().join(n)).unwrap(),
            std::fs::read(timed.path().join(n)).unwrap()
        );
    }
}

#[test]
fn mrr1_report_has_every_section_and_lm_qp_ga_lm_succeed() {
    let dir = tempfile::tempdir().unwrap();
    let mut args = vec!["--problem", "mrr1", "--trials", "3", "--no-timing"];
    args.extend_from_slice(CHEAP);
    compare(dir.path(), "mrr1", &args);
    let md = std::fs::read_to_string(dir.path().join("mrr1.md")).unwrap();
    for needle in [
        "## Run card",
        "### Solver options as used",
        "## Summary: nominal start",
        "truth (oracle)",
        "![Cost against effort](mrr1-convergence.svg)",
        "### Findings: nominal start (Δg = 0)",
        "- Most successes: ",
        "| first | second | pairs | W⁺ | W⁻ | p | Holm p̃ | lower |",
        "![Runtime ECDF](mrr1-ecdf.svg)",
        "## Identifiability (trial 0)",
        "[mrr1-runs.csv](mrr1-runs.csv)",
        "`ga.generations=10`",
        "`generations=30`",
        "`mrrcal compare --problem mrr1 --opt ga.generations=30",
        "--trials 3 --out mrr1.md`",
    ] {
        assert!(md.contains(needle), "report lacks {needle}:\n{md}");
    }
    let rows = runs(&dir.path().join("mrr1-runs.csv"));
    assert_eq!(rows.len(), 3 * 8);
    for solver in ["lm", "qp", "ga-lm", "linear"] {
        assert_eq!(successes(&rows, solver), (3, 3), "{solver}");
    }
    // Every solver saw the same instance and start: same initial cost and reference per trial.
    for t in 0..3 {
        let trial: Vec<_> = rows.iter().filter(|r| r["trial"] == t.to_string()).collect();
        assert!(trial
            .iter()
            .all(|r| r["initial_cost"] == trial[0]["initial_cost"]));
        assert!(trial
            .iter()
            .all(|r| r["reference_cost"] == trial[0]["reference_cost"]));
        assert!(trial.iter().all(|r| r["solver_seed"] == trial[0]["solver_seed"]));
    }
    // A success is within 1.5× the oracle on the held-out poses.
    for r in rows.iter().filter(|r| r["outcome"] == "success") {
        let after: f64 = r["validation_rms_position_after"].parse().unwrap();
        let oracle: f64 = r["reference_validation_rms_position"].parse().unwrap();
        assert!(after <= 1.5 * oracle, "{r:?}");
    }
    let svg = std::fs::read_to_string(dir.path().join("mrr1-convergence.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("effort: residual evaluations") && svg.contains("\nga-lm\n")
    );
}

#[test]
fn mrr1_hard_shows_the_thesis_contrasts() {
    let dir = tempfile::tempdir().unwrap();
    compare(
        dir.path(),
        "hard",
        &[
            "--problem",
            "mrr1-hard",
            "--trials",
            "4",
            "--start-perturbation",
            "0",
            "--solvers",
            "linear:category=1,linear:category=2,linear:category=3,lm",
            "--no-timing",
        ],
    );
    let rows = runs(&dir.path().join("hard-runs.csv"));
    // Eq. 4.30's skew update loses orthogonality; category 2 adds the PRY inversion.
    assert_eq!(successes(&rows, "linear:category=1").0, 0);
    assert_eq!(successes(&rows, "linear:category=2").0, 0);
    assert!(successes(&rows, "linear:category=3").0 >= 3);
    assert!(successes(&rows, "lm").0 >= 3);
    let md = std::fs::read_to_string(dir.path().join("hard.md")).unwrap();
    assert!(md.contains("| `linear:category=1` | 0/4 |"), "{md}");
}

/// A user's files for `compare`: 30 simulated MRR-1 poses, σ = 1e-5 m and rad, seed 5.
fn user_data(dir: &Path) -> common::Simulated {
    common::simulate(
        "mrr1",
        dir,
        &[
            "--poses",
            "30",
            "--noise-pos",
            "1e-5",
            "--noise-rot",
            "1e-5",
            "--seed",
            "5",
        ],
    )
}

#[test]
fn user_files_with_and_without_truth() {
    let dir = tempfile::tempdir().unwrap();
    let sim = user_data(dir.path());
    let (data, validation, truth) = (sim.data, sim.validation, sim.truth);
    let base = [
        "--robot",
        "mrr1",
        "--data",
        data.as_str(),
        "--validation",
        validation.as_str(),
    ];
    let solvers = ["--solvers", "lm,qp:lower=-0.05:upper=0.05,linear", "--no-timing"];

    let mut with_truth: Vec<&str> = base.to_vec();
    with_truth.extend(["--truth", truth.as_str()]);
    with_truth.extend(solvers);
    compare(dir.path(), "known", &with_truth);
    let rows = runs(&dir.path().join("known-runs.csv"));
    assert_eq!(rows.len(), 3, "one trial by default on user files");
    assert!(rows.iter().all(|r| r["outcome"] == "success"), "{rows:?}");
    assert!(rows.iter().all(|r| !r["parameter_error"].is_empty()));
    let md = std::fs::read_to_string(dir.path().join("known.md")).unwrap();
    assert!(md.contains("truth (oracle)") && md.contains("`qp:lower=-0.05:upper=0.05`"));
    // Titled by the dataset; one trial: every cell is the run's value, no [x, x] range.
    assert!(md.starts_with(&format!("# Solver comparison: {data}\n")), "{md}");
    assert!(
        md.contains("1 run per solver: every column is its value."),
        "{md}"
    );
    let lm = md.lines().find(|l| l.starts_with("| `lm` | 1/1 |")).unwrap();
    assert!(!lm.contains('['), "{lm}");
    let value = rows[0]["validation_rms_position_after"].parse::<f64>().unwrap();
    assert!(lm.contains(&format!("| {value:.2e} |")), "{lm} has {value:.2e}");

    let mut without: Vec<&str> = base.to_vec();
    without.extend(solvers);
    compare(dir.path(), "unknown", &without);
    let rows = runs(&dir.path().join("unknown-runs.csv"));
    assert!(rows
        .iter()
        .all(|r| r["outcome"] == "success" && r["parameter_error"].is_empty()));
    let md = std::fs::read_to_string(dir.path().join("unknown.md")).unwrap();
    assert!(
        md.contains("the best run on the instance") && !md.contains("truth (oracle)"),
        "{md}"
    );
}

/// The number after `prefix` on the first line of `md` that holds it.
fn number_after(md: &str, prefix: &str) -> f64 {
    let at = md.find(prefix).unwrap_or_else(|| panic!("no '{prefix}' in {md}")) + prefix.len();
    let text: String = md[at..]
        .chars()
        .take_while(|c| c.is_ascii_digit() || ".e-+".contains(*c))
        .collect();
    text.parse()
        .unwrap_or_else(|_| panic!("'{text}' after '{prefix}'"))
}

#[test]
fn user_files_without_a_noise_level_use_the_fits_sigma_hat() {
    let dir = tempfile::tempdir().unwrap();
    let sigma = 1e-5;
    let sim = user_data(dir.path());
    let base = [
        "--robot",
        "mrr1",
        "--data",
        sim.data.as_str(),
        "--validation",
        sim.validation.as_str(),
        "--solvers",
        "lm",
        "--no-timing",
    ];
    compare(dir.path(), "estimated", &base);
    let estimated = std::fs::read_to_string(dir.path().join("estimated.md")).unwrap();
    let mut stated_args = base.to_vec();
    stated_args.extend(["--noise-pos", "1e-5", "--noise-rot", "1e-5"]);
    compare(dir.path(), "stated", &stated_args);
    let stated = std::fs::read_to_string(dir.path().join("stated.md")).unwrap();

    // σ̂ from the residuals: 180 rows, 18 − unseen parameters; within 10 % of the truth.
    assert!(
        estimated.contains("estimated from the residuals of a lm fit"),
        "{estimated}"
    );
    let sigma_hat = number_after(&estimated, "): σ_pos = ");
    assert!((sigma_hat / sigma - 1.0).abs() < 0.1, "σ̂ = {sigma_hat:e}");
    assert!(
        stated.contains("σ_pos = 1.0000e-5 m, σ_rot = 1.0000e-5 rad, as stated"),
        "{stated}"
    );
    // The bound is linear in σ: the predicted validation RMS scales by σ̂/σ, and is no
    // longer the 0 it was before σ̂ was used.
    let prefix = "- predicted RMS position error of the calibrated model on ";
    let rms = |md: &str| {
        let line = md
            .lines()
            .find(|l| l.starts_with(prefix))
            .unwrap_or_else(|| panic!("{md}"));
        number_after(line, ": ")
    };
    let (from_estimate, from_stated) = (rms(&estimated), rms(&stated));
    assert!(from_stated > 0.0 && from_estimate > 0.0);
    assert!(
        (from_estimate / from_stated - sigma_hat / sigma).abs() < 1e-3,
        "{from_estimate:e} / {from_stated:e} against σ̂/σ = {}",
        sigma_hat / sigma
    );
}

#[test]
fn a_run_time_refusal_is_a_failed_run_not_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    // Starts drawn with σ = 0.01 fall outside qp's ±0.001 box: qp refuses those runs.
    compare(
        dir.path(),
        "r",
        &[
            "--problem",
            "mrr1",
            "--trials",
            "2",
            "--solvers",
            "qp:lower=-0.001:upper=0.001,lm",
            "--start-perturbation",
            "0.01",
            "--no-timing",
        ],
    );
    let rows = runs(&dir.path().join("r-runs.csv"));
    let qp: Vec<_> = rows.iter().filter(|r| r["backend"] == "qp").collect();
    assert!(
        qp.iter()
            .all(|r| r["outcome"] == "error" && r["message"].contains("outside its bounds")),
        "{qp:?}"
    );
    assert_eq!(successes(&rows, "lm"), (2, 2));
    let md = std::fs::read_to_string(dir.path().join("r.md")).unwrap();
    assert!(
        md.contains("| `qp:lower=-0.001:upper=0.001` | 0/2 |") && md.contains("error 2"),
        "{md}"
    );
}

#[test]
fn bad_solver_specs_and_options_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.md");
    let out = out.to_str().unwrap();
    for (args, needle) in [
        (vec!["--solvers", "lm,nope"], "unknown solver 'nope'"),
        (vec!["--solvers", "linear:category=9"], "category"),
        (vec!["--solvers", "lm:colour=red"], "unknown option 'colour'"),
        (vec!["--solvers", "lm,lm"], "listed twice"),
        (
            vec!["--solvers", "lm", "--opt", "ga.generations=3"],
            "not among --solvers",
        ),
        (vec!["--opt", "generations=3"], "names no solver"),
        (vec!["--opt", "ga.generations=many"], "generations"),
        (vec!["--trials", "0"], "--trials"),
        (
            vec!["--trials", "99999999999"],
            "--trials: 99999999999 is not a whole number in [1, 10000]",
        ),
        (vec!["--poses", "0"], "--poses"),
        (vec!["--threads", "0"], "--threads"),
        (vec!["--threads", "5000"], "--threads"),
        (vec!["--start-perturbation", "0,-1"], "--start-perturbation"),
        (vec!["--kind", "sideways"], "--kind"),
        (vec!["--noise-pos=-1"], "--noise-pos"),
    ] {
        let mut all = vec!["compare", "--problem", "mrr1", "--out", out];
        all.extend(&args);
        let started = std::time::Instant::now();
        let o = mrrcal(&all);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.starts_with("error:") && err.contains(needle),
            "{args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            started.elapsed().as_secs_f64() < 2.0,
            "{args:?} refused only after work"
        );
    }
    let o = mrrcal(&["compare", "--problem", "nope", "--out", out]);
    assert!(
        o.status.code() == Some(2) && stderr(&o).contains("mrr1-hard"),
        "{}",
        stderr(&o)
    );
    let o = mrrcal(&["compare", "--out", out]);
    assert!(
        o.status.code() == Some(2) && stderr(&o).contains("--problem"),
        "{}",
        stderr(&o)
    );
    let o = mrrcal(&[
        "compare",
        "--problem",
        "mrr1",
        "--poses",
        "3",
        "--data",
        "x.csv",
        "--out",
        out,
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        files_in(dir.path()).is_empty(),
        "nothing written: {:?}",
        files_in(dir.path())
    );
}

mod library {
    use mrrcal::compare::study::{SimulationDesign, Source, Study};
    use mrrcal::compare::trial::{errors_between, instances, start_point};
    use mrrcal::setup::{ModelSpec, Unseen};
    use mrrcal_problems::accuracy::accuracy;
    use mrrcal_problems::builtin;
    use mrrcal_problems::measurement::MeasurementKind;
    use mrrcal_problems::simulate::Noise;
    use mrrcal_solvers::problem::{Matrix, Vector};

    fn study(trials: usize) -> Study {
        Study {
            name: "mrr1".into(),
            case: String::new(),
            description: String::new(),
            robot: builtin::mrr1(),
            source: Source::Simulated(SimulationDesign {
                kind: MeasurementKind::Pose,
                poses: 50,
                validation_poses: 50,
                error_sigma: 0.003,
                noise: Noise {
                    position: 1e-5,
                    rotation: 1e-5,
                },
                base_errors: false,
            }),
            model: ModelSpec {
                unseen: Unseen::Free,
                ..ModelSpec::default()
            },
            trials,
            seed: 1,
            start_perturbation: vec![0.0],
            solvers: Vec::new(),
        }
    }

    #[test]
    fn errors_between_robots_recovers_the_injected_errors_with_wrapped_angles() {
        let nominal = builtin::mrr1();
        let table = builtin::table_6_3_errors();
        let got = errors_between(&nominal, &table.apply(&nominal)).unwrap();
        for (g, t) in got.modules.iter().flatten().zip(table.modules.iter().flatten()) {
            assert!((g - t).abs() < 1e-15, "{g} vs {t}");
        }
        // Module 3's nominal roll is 180°: a truth at −179.9° is 0.1° away, not −359.9°.
        let mut turned = nominal.clone();
        turned.modules[2].pry.y = (-179.9f64).to_radians();
        let e = errors_between(&nominal, &turned).unwrap();
        assert!(
            (e.modules[2][4] - 0.1f64.to_radians()).abs() < 1e-12,
            "{}",
            e.modules[2][4]
        );
        assert!(errors_between(&nominal, &builtin::arm6()).is_err());
    }

    #[test]
    fn starts_share_one_direction_per_trial() {
        let z = start_point(42, 18, 1.0);
        assert_eq!(start_point(42, 18, 0.0), Vector::zeros(18));
        assert_eq!(start_point(42, 18, 0.5), &z * 0.5);
        assert_ne!(start_point(43, 18, 1.0), z);
        // Standard normal draws: the sample variance of 18 values is of order 1.
        let variance = z.norm_squared() / 18.0;
        assert!(variance > 0.2 && variance < 3.0, "{variance}");
    }

    /// The Fisher distance is the change of the whitened residual for a small step
    /// (finite differences of the residual function, σ = 1e-5 on every row of the
    /// study's pose data under unit weights), and nothing along the unseen directions.
    #[test]
    fn fisher_parameter_error_is_the_whitened_residual_change() {
        use mrrcal_solvers::problem::Residuals;
        let s = study(1);
        let list = instances(&s).unwrap();
        let inst = &list[0];
        let truth = inst.truth.as_ref().unwrap();
        let n = truth.x.len();
        let v = Vector::from_iterator(n, (0..n).map(|i| ((i * 5 + 2) % 7) as f64 - 3.0)).normalize();
        let step = 1e-6;
        let d = &v * step;
        let moved = &truth.x + &d;
        let r0 = inst.problem.residuals(&truth.x).unwrap();
        let r1 = inst.problem.residuals(&moved).unwrap();
        let fd = (r1 - r0).norm() / 1e-5;
        let fisher = truth.parameter_error(&inst.problem, &moved).fisher.unwrap();
        assert!((fisher - fd).abs() < 1e-4 * fd, "{fisher} vs {fd}");
        let hidden = (Matrix::identity(n, n) - &truth.projector) * &d;
        let unseen = truth
            .parameter_error(&inst.problem, &(&truth.x + &hidden))
            .fisher
            .unwrap();
        assert!(
            hidden.norm() > 0.1 * step && unseen < 1e-6 * fd,
            "{unseen} vs {fd}"
        );
    }

    /// The Fisher distance of an efficient estimate has E(d²) = rank also when the fixed
    /// parameters carry true errors (self-calibration by distances fixes 11 of MRR-1's 18
    /// module parameters, most of them redundant with kept ones): it is measured from the
    /// pseudo-true parameters, not from x_true. The mean of d² over 40 lm fits is within a
    /// factor 2 of the rank (its standard error is about 0.2·rank here); measured from
    /// x_true it was about 6e6.
    #[test]
    fn fisher_distance_of_lm_estimates_is_chi_square_of_the_rank() {
        use mrrcal::calibration_run::calibrate_measured;
        use mrrcal_solvers::options::OptionMap;
        use mrrcal_solvers::problem::Residuals;
        let mut s = study(40);
        s.model.unseen = Unseen::Fix;
        if let Source::Simulated(design) = &mut s.source {
            design.kind = MeasurementKind::Distance;
        }
        let list = instances(&s).unwrap();
        let rank = list[0].problem.num_params() as f64;
        assert!(rank < 18.0, "distances fix parameters: rank {rank}");
        let squares: Vec<f64> = list
            .iter()
            .map(|inst| {
                let run = calibrate_measured(
                    &inst.problem,
                    "lm",
                    &OptionMap::default(),
                    &Vector::zeros(inst.problem.num_params()),
                    1,
                    &inst.measured,
                    None,
                    None,
                )
                .unwrap();
                let x = Vector::from_column_slice(&run.record.parameters);
                let truth = inst.truth.as_ref().unwrap();
                truth.parameter_error(&inst.problem, &x).fisher.unwrap().powi(2)
            })
            .collect();
        let mean = squares.iter().sum::<f64>() / squares.len() as f64;
        assert!(
            mean > 0.5 * rank && mean < 2.0 * rank,
            "mean d² {mean} against rank {rank}"
        );
    }

    /// The projector's row space is what the data see: a step along its null space
    /// leaves the validation accuracy at the truth's (to second order), a step in its
    /// row space of the same size spoils it; the parameter error sees only the second.
    #[test]
    fn identifiable_parameter_error_sees_only_what_the_data_see() {
        let s = study(2);
        let list = instances(&s).unwrap();
        assert_eq!(list.len(), 2);
        assert_ne!(list[0].seed, list[1].seed);
        let inst = &list[0];
        let truth = inst.truth.as_ref().unwrap();
        let n = truth.x.len();
        let p = &truth.projector;
        assert!((p * p - p).norm() < 1e-10, "P is a projector");
        let rank = p.trace().round() as usize;
        assert_eq!(
            rank, 12,
            "MRR-1's 18 parameters have 12 identifiable combinations"
        );
        let v = Vector::from_iterator(n, (0..n).map(|i| ((i * 7 + 3) % 11) as f64 - 5.0)).normalize();
        let hidden = (Matrix::identity(n, n) - p) * &v;
        let seen = p * &v;
        let step = 1e-4;
        let at = |dx: &Vector| {
            let x = &truth.x + dx * step;
            let robot = inst.problem.corrected_robot(&x);
            (
                accuracy(&robot, &inst.validation).rms_position,
                truth.parameter_error(&inst.problem, &x).total,
            )
        };
        let oracle = truth.validation.rms_position;
        assert_eq!(truth.parameter_error(&inst.problem, &truth.x).total, 0.0);
        let (hidden_rms, hidden_error) = at(&(hidden.clone() / hidden.norm()));
        let (seen_rms, seen_error) = at(&(seen.clone() / seen.norm()));
        assert!(
            (hidden_rms - oracle).abs() < 1e-7,
            "{hidden_rms} vs oracle {oracle}"
        );
        assert!(hidden_error < 1e-10, "{hidden_error}");
        assert!(seen_rms > oracle + 1e-5, "{seen_rms} vs oracle {oracle}");
        assert!((seen_error - step).abs() < 1e-12, "{seen_error}");
    }
}

/// `--history` writes every run's history beside the report: per run, the rows end at
/// the run's final cost, start where the back end starts, and iterations and
/// evaluation counts never go back.
#[test]
fn history_csv_holds_every_run_history() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "--problem",
        "mrr1",
        "--trials",
        "2",
        "--solvers",
        "lm,nelder-mead,ga",
        "--opt",
        "ga.generations=5",
        "--no-timing",
        "--history",
    ];
    compare(dir.path(), "h", &args);
    let md = std::fs::read_to_string(dir.path().join("h.md")).unwrap();
    assert!(md.contains("[h-history.csv](h-history.csv)"), "{md}");
    assert!(md.contains("--history --out h.md"), "{md}");
    let history = runs(&dir.path().join("h-history.csv"));
    for run in runs(&dir.path().join("h-runs.csv")) {
        let mine: Vec<_> = history
            .iter()
            .filter(|h| h["trial"] == run["trial"] && h["solver"] == run["solver"])
            .collect();
        let number = |s: &str| s.parse::<f64>().unwrap();
        let (first, last) = (mine.first().unwrap(), mine.last().unwrap());
        // LM's history starts at x0, Nelder–Mead's at the best vertex of a start simplex
        // that holds x0 (the GA's at the fittest of a random population: no bound).
        match run["solver"].as_str() {
            "lm" => assert_eq!(number(&first["cost"]), number(&run["initial_cost"]), "{run:?}"),
            "nelder-mead" => assert!(number(&first["cost"]) <= number(&run["initial_cost"]), "{run:?}"),
            _ => {}
        }
        assert_eq!(number(&last["cost"]), number(&run["final_cost"]), "{run:?}");
        for key in ["iteration", "residual_evaluations", "jacobian_evaluations"] {
            assert!(
                mine.windows(2).all(|w| number(&w[0][key]) <= number(&w[1][key])),
                "{key} goes back in {run:?}"
            );
        }
        assert!(number(&last["residual_evaluations"]) <= number(&run["residual_evaluations"]));
    }
    // Without the flag there is no history file.
    let plain = tempfile::tempdir().unwrap();
    compare(plain.path(), "h", &args[..args.len() - 1]);
    assert!(!plain.path().join("h-history.csv").exists());
}

/// The shipped study file of `name` (`studies/NAME.toml`).
fn shipped_study(name: &str) -> String {
    format!("{}/studies/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

/// `--problem NAME` is the shipped `studies/NAME.toml`: the same runs byte for byte,
/// the same report but for the command in the run card.
#[test]
fn a_builtin_study_is_its_shipped_study_file() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let common = [
        "--trials",
        "2",
        "--solvers",
        "lm,qp,linear:category=1",
        "--no-timing",
    ];
    let study = shipped_study("mrr1-hard");
    let mut args = vec!["--problem", "mrr1-hard"];
    args.extend_from_slice(&common);
    compare(a.path(), "r", &args);
    let mut args = vec!["--study", study.as_str()];
    args.extend_from_slice(&common);
    compare(b.path(), "r", &args);
    assert_eq!(files_in(a.path()), files_in(b.path()));
    for name in files_in(a.path()) {
        let (x, y) = (
            std::fs::read_to_string(a.path().join(&name)).unwrap(),
            std::fs::read_to_string(b.path().join(&name)).unwrap(),
        );
        if name.ends_with(".md") {
            let differing: Vec<(&str, &str)> = x.lines().zip(y.lines()).filter(|(l, m)| l != m).collect();
            assert_eq!(differing.len(), 1, "{differing:?}");
            assert!(differing[0].0.contains("--problem mrr1-hard") && differing[0].1.contains("--study "));
        } else {
            assert!(x == y, "{name} differs");
        }
    }
}

/// A two-robot × two-kind grid: one report per case and an index; each case's runs
/// are those of the same case run as a study of its own (the built-in
/// `mrr1-position`), byte for byte; robot paths are relative to the study file.
#[test]
fn a_grid_study_runs_every_case_as_its_own_study() {
    let dir = tempfile::tempdir().unwrap();
    let urdf = format!("{}/tests/data/ur5_like.urdf", env!("CARGO_MANIFEST_DIR"));
    std::fs::create_dir(dir.path().join("robots")).unwrap();
    std::fs::copy(urdf, dir.path().join("robots/ur5.urdf")).unwrap();
    std::fs::write(
        dir.path().join("grid.toml"),
        r#"name = "grid"
description = "two robots, two kinds"
robots = ["mrr1", { urdf = "robots/ur5.urdf", base = "base_link", tip = "tool0" }]
kinds = ["pose", "position"]
poses = [50]
error-sigma = [0.003]
noise = [1e-5]
trials = 2
solvers = ["lm", "qp"]
"#,
    )
    .unwrap();
    let out = tempfile::tempdir().unwrap();
    let study = dir.path().join("grid.toml");
    compare(
        out.path(),
        "g",
        &["--study", study.to_str().unwrap(), "--no-timing"],
    );
    let names = files_in(out.path());
    for case in ["mrr1-pose", "mrr1-position", "ur5-pose", "ur5-position"] {
        for file in ["md", "runs.csv", "convergence.svg", "ecdf.svg"] {
            let sep = if file == "md" { "." } else { "-" };
            let name = format!("g-{case}{sep}{file}");
            assert!(names.contains(&name), "{name} in {names:?}");
        }
    }
    let index = std::fs::read_to_string(out.path().join("g.md")).unwrap();
    assert!(
        index.contains("| grid-ur5-position | [g-ur5-position.md](g-ur5-position.md) |"),
        "{index}"
    );
    let case = std::fs::read_to_string(out.path().join("g-ur5-pose.md")).unwrap();
    assert!(case.starts_with("# Solver comparison: grid-ur5-pose"), "{case}");
    let alone = tempfile::tempdir().unwrap();
    compare(
        alone.path(),
        "p",
        &[
            "--problem",
            "mrr1-position",
            "--trials",
            "2",
            "--solvers",
            "lm,qp",
            "--no-timing",
        ],
    );
    assert!(
        std::fs::read(out.path().join("g-mrr1-position-runs.csv")).unwrap()
            == std::fs::read(alone.path().join("p-runs.csv")).unwrap(),
        "the grid's case is the study of its own"
    );
}

#[test]
fn bad_study_files_name_the_file_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let good = "name = \"s\"\nrobots = [\"mrr1\"]\nkinds = [\"pose\"]\nposes = [10]\nerror-sigma = [0.003]\nnoise = [1e-5]\nsolvers = [\"lm\"]\n";
    let cases: Vec<(String, Vec<&str>)> = vec![
        (
            good.replace("kinds = [\"pose\"]", "kinds = [\"pose\", \"laser\"]"),
            vec!["line 3", "kinds", "'laser'"],
        ),
        (
            good.replace("poses = [10]", "poses = [0]"),
            vec!["line 4", "poses", "0 is not in [1,"],
        ),
        (
            good.replace("noise = [1e-5]", "noise = [-1e-5]"),
            vec!["line 6", "noise", ">= 0"],
        ),
        (
            good.replace("noise = [1e-5]", "noise = [[1e-5, 2e-5, 3e-5]]"),
            vec!["line 6", "noise"],
        ),
        (
            good.replace("solvers = [\"lm\"]", "solvers = [\"lm\", \"lm:ftol=x\"]"),
            vec!["line 7", "solvers", "ftol"],
        ),
        (
            good.replace("solvers = [\"lm\"]", "solvers = [\"newton\"]"),
            vec!["line 7", "solvers", "newton"],
        ),
        (
            format!("{good}trails = 3\n"),
            vec!["line 8", "unknown field `trails`"],
        ),
        (format!("{good}trials = 0\n"), vec!["line 8", "trials"]),
        (
            format!("{good}[options.lm]\nftol = \"many\"\n"),
            vec!["line 8", "options", "ftol"],
        ),
        (
            format!("{good}[model]\nunseen = \"maybe\"\n"),
            vec!["line 8", "model", "maybe"],
        ),
        (
            good.replace(
                "robots = [\"mrr1\"]",
                "robots = [{ urdf = \"a.urdf\", tipp = \"x\" }]",
            ),
            vec!["line 2", "robots", "tipp"],
        ),
        (
            good.replace("robots = [\"mrr1\"]", "robots = []"),
            vec!["line 2", "robots", "at least one"],
        ),
        (good.replace("name = \"s\"\n", ""), vec!["missing field `name`"]),
        (
            good.replace("poses = [10]", "poses = [10"),
            vec!["line 5", "expected `]`"],
        ),
    ];
    let path = dir.path().join("s.toml");
    let file = path.to_str().unwrap();
    for (text, needles) in cases {
        std::fs::write(&path, &text).unwrap();
        let out = dir.path().join("r.md");
        let o = mrrcal(&["compare", "--study", file, "--out", out.to_str().unwrap()]);
        let mut needles = needles.clone();
        needles.push("s.toml");
        assert_bad_input(&o, &needles);
        assert_eq!(stderr(&o).lines().count(), 1, "{}", stderr(&o));
        assert_eq!(files_in(dir.path()), ["s.toml"], "nothing written for {text}");
    }
}

/// Shards run as separate processes at the same time and merged by `report` give the
/// unsharded files byte for byte (two cases, two start levels, a stochastic back end
/// and a refusing one); a missing or repeated shard is refused.
#[test]
fn sharded_runs_merge_into_the_unsharded_report() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("s.toml"),
        r#"name = "sharded"
robots = ["mrr1"]
kinds = ["pose", "position"]
poses = [8]
error-sigma = [0.03]
noise = [1e-4]
trials = 2
start-perturbation = [0.0, 0.03]
solvers = ["lm", "linear:category=1", "ga", "nelder-mead", "qp:lower=-0.001:upper=0.001"]

[options.ga]
generations = 15
"#,
    )
    .unwrap();
    let study = dir.path().join("s.toml");
    let study = study.to_str().unwrap();
    let (whole, merged, shards) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    compare(whole.path(), "r", &["--study", study, "--no-timing"]);
    let children: Vec<_> = (1..=3)
        .map(|k| {
            Command::new(env!("CARGO_BIN_EXE_mrrcal"))
                .args(["compare", "--study", study, "--shard", &format!("{k}/3")])
                .args(["--out-runs", &format!("shard-{k}.csv"), "--threads", "1"])
                .current_dir(shards.path())
                .spawn()
                .unwrap()
        })
        .collect();
    for mut child in children {
        assert!(child.wait().unwrap().success());
    }
    let pattern = shards.path().join("shard-*.csv");
    let report = |extra: &[&str]| {
        let mut args = vec!["report", "--study", study, "--no-timing", "--out", "r.md"];
        args.extend_from_slice(extra);
        Command::new(env!("CARGO_BIN_EXE_mrrcal"))
            .args(&args)
            .current_dir(merged.path())
            .output()
            .unwrap()
    };
    let o = report(&["--runs", pattern.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let names = files_in(whole.path());
    assert!(names.len() > 10, "{names:?}");
    let refused = runs(&whole.path().join("r-position-runs.csv"));
    assert!(
        refused.iter().any(|r| r["outcome"] == "error"),
        "qp refuses the perturbed starts"
    );
    assert_eq!(files_in(merged.path()), names);
    for n in &names {
        assert!(
            std::fs::read(whole.path().join(n)).unwrap() == std::fs::read(merged.path().join(n)).unwrap(),
            "{n} differs between the unsharded and the merged report"
        );
    }
    let one = shards.path().join("shard-1.csv");
    let two = shards.path().join("shard-2.csv");
    let (one, two) = (one.to_str().unwrap(), two.to_str().unwrap());
    assert_bad_input(
        &report(&["--runs", &format!("{one},{two}")]),
        &["a shard is missing"],
    );
    let copy = shards.path().join("again.csv");
    std::fs::copy(one, &copy).unwrap();
    assert_bad_input(
        &report(&[
            "--runs",
            pattern.to_str().unwrap(),
            "--runs",
            copy.to_str().unwrap(),
        ]),
        &["line 2", "the same run as"],
    );
}
