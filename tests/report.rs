//! The report renderer and the aggregation it rests on.
//!
//! - Aggregation against hand-computed values: type-7 quantiles, aRT, the runtime
//!   ECDF, best-so-far traces and convergence bands, the success rule and the
//!   failure taxonomy.
//! - Snapshot tests (STYLE.md 9): the Markdown and the CSV rendered from a small fixed
//!   set of run records are compared with `tests/snapshots/report.md` and
//!   `tests/snapshots/report-runs.csv`. After an intended change, regenerate them with
//!   `UPDATE_SNAPSHOTS=1 cargo test --test report` and review the diff.

use mrrcal::calibration_run::{BeforeAfter, CalibrationRun};
use mrrcal::compare::aggregate::{
    average_running_time, convergence_band, log_grid, quantile, quantiles, sorted_values, Ecdf, Trace,
};
use mrrcal::compare::metrics::{Outcome, ParameterError, Reference, ReferenceSource, RunResult, SuccessRule};
use mrrcal::compare::solvers::SolverSpec;
use mrrcal::compare::Comparison;
use mrrcal::report::{plots, Report, RunCard};
use mrrcal_problems::accuracy::Accuracy;
use mrrcal_solvers::record::{IterationRecord, RunRecord, Termination, TerminationStatus};
use std::collections::BTreeMap;
use std::path::PathBuf;

#[test]
fn quantiles_interpolate_between_order_statistics() {
    // n = 4: h = 3p; median at h = 1.5 → 2.5; p10 at h = 0.3 → 1.3; p90 at h = 2.7 → 3.7.
    let q = quantiles([4.0, 1.0, 3.0, 2.0]).unwrap();
    assert_eq!((q.p10, q.median, q.p90), (1.3, 2.5, 3.7));
    // Odd count: the median is the middle value.
    assert_eq!(quantiles([5.0, 1.0, 3.0]).unwrap().median, 3.0);
    // A missing value counts as +∞: the median moves up, and interpolation touching ∞ is ∞.
    let q = quantiles([1.0, f64::NAN, 3.0]).unwrap();
    assert_eq!((q.p10, q.median, q.p90), (1.4, 3.0, f64::INFINITY));
    assert_eq!(
        sorted_values([2.0, f64::NAN, -1.0]),
        vec![-1.0, 2.0, f64::INFINITY]
    );
    assert_eq!(quantile(&[7.0], 0.9), 7.0);
    assert!(quantiles(Vec::<f64>::new()).is_none());
}

#[test]
fn average_running_time_is_all_evaluations_over_successes() {
    assert_eq!(average_running_time(&[10, 20, 30], 2), 30.0);
    assert_eq!(average_running_time(&[10, 20, 30], 3), 20.0);
    assert_eq!(average_running_time(&[10, 20], 0), f64::INFINITY);
}

fn trace(initial: f64, points: &[(usize, f64)]) -> Trace {
    Trace {
        initial_cost: initial,
        points: points.to_vec(),
    }
}

#[test]
fn ecdf_counts_run_target_pairs_by_the_evaluations_that_reached_them() {
    // Reference 0, initial gap 1: targets 0.1, 0.01, 0.001.
    let a = trace(1.0, &[(1, 0.5), (3, 0.05), (10, 1e-3), (12, f64::NAN)]);
    let targets = [1e-1, 1e-2, 1e-3];
    let mut e = Ecdf::new();
    e.add_run(&a, 0.0, &targets); // reaches 0.1 at 3, 0.01 and 0.001 at 10
    e.add_unreached(targets.len()); // a run that never started
                                    // A run whose reference is 0.5 and initial cost 2.5 (gap 2): targets 0.7, 0.52, 0.502.
    e.add_run(&trace(2.5, &[(4, 0.6), (8, 0.5)]), 0.5, &targets); // 0.7 at 4; the others at 8
    assert_eq!(e.pairs(), 9);
    assert_eq!(e.fraction_at(2), 0.0);
    assert_eq!(e.fraction_at(3), 1.0 / 9.0);
    assert_eq!(e.fraction_at(4), 2.0 / 9.0);
    assert_eq!(e.fraction_at(9), 4.0 / 9.0);
    assert_eq!(e.fraction_at(100), 6.0 / 9.0);
    assert_eq!(
        e.steps(),
        vec![(3, 1.0 / 9.0), (4, 2.0 / 9.0), (8, 4.0 / 9.0), (10, 6.0 / 9.0)]
    );
    // A start at or below the reference reaches every target at once.
    let mut at_start = Ecdf::new();
    at_start.add_run(&trace(1.0, &[]), 1.0, &targets);
    assert_eq!(at_start.fraction_at(0), 1.0);
}

#[test]
fn best_so_far_and_convergence_band() {
    let a = trace(8.0, &[(2, 4.0), (5, 6.0), (9, 1.0)]);
    let b = trace(16.0, &[(1, 2.0), (20, f64::NAN)]);
    assert_eq!(a.best_within(0), 8.0);
    assert_eq!(a.best_within(2), 4.0);
    assert_eq!(a.best_within(6), 4.0, "best so far, not the last cost");
    assert_eq!(a.best_within(100), 1.0);
    assert_eq!(b.best_within(100), 2.0, "NaN costs are ignored");
    assert_eq!(a.first_reaching(4.0), Some(2));
    assert_eq!(a.first_reaching(0.5), None);
    let band = convergence_band(&[&a, &b], &[1, 9]);
    // Budget 1: values {8, 2} → quartiles at h = 0.25, 0.5, 0.75: 3.5, 5, 6.5.
    assert_eq!((band.lower[0], band.median[0], band.upper[0]), (3.5, 5.0, 6.5));
    // Budget 9: {1, 2} → 1.25, 1.5, 1.75.
    assert_eq!((band.lower[1], band.median[1], band.upper[1]), (1.25, 1.5, 1.75));
    let grid = log_grid(1000, 4);
    assert_eq!(grid, vec![1, 10, 100, 1000]);
    assert_eq!(log_grid(1, 5), vec![1]);
}

fn accuracy(position: f64, orientation: f64) -> Accuracy {
    Accuracy {
        count: 10,
        rms_position: position,
        max_position: 2.0 * position,
        rms_orientation: Some(orientation),
        max_orientation: Some(2.0 * orientation),
    }
}

fn record(
    solver: &str,
    status: TerminationStatus,
    history: &[(usize, usize, f64)],
    final_cost: f64,
) -> RunRecord {
    let (r, j) = history.last().map_or((0, 0), |h| (h.0, h.1));
    RunRecord {
        solver: solver.into(),
        options_given: BTreeMap::new(),
        options_used: [("max-iterations".to_string(), "50".to_string())]
            .into_iter()
            .collect(),
        seed: 7,
        termination: Termination::new(status, format!("{} after {} evaluations", status.as_str(), r)),
        iterations: history.len(),
        residual_evaluations: r,
        jacobian_evaluations: j,
        initial_cost: 1.0,
        final_cost,
        parameter_names: vec!["m1.dx".into(), "m1.dp".into()],
        parameters: vec![3e-3, 4e-3],
        history: history
            .iter()
            .enumerate()
            .map(|(i, &(r, j, cost))| IterationRecord {
                iteration: i,
                residual_evaluations: r,
                jacobian_evaluations: j,
                cost,
                extra: BTreeMap::new(),
            })
            .collect(),
        phases: Vec::new(),
        diagnostics: BTreeMap::new(),
        notes: Vec::new(),
        solve_seconds: 0.25,
    }
}

fn calibration(record: RunRecord, after: (f64, f64)) -> CalibrationRun {
    let before = accuracy(1e-2, 1e-2);
    CalibrationRun {
        setup: None,
        validation_in_range: None,
        uncertainty: None,
        record,
        data: BeforeAfter {
            before,
            after: accuracy(after.0 * 0.9, after.1 * 0.9),
        },
        validation: Some(BeforeAfter {
            before,
            after: accuracy(after.0, after.1),
        }),
        failed: false,
    }
}

fn reference(cost: f64, best_cost: f64) -> Reference {
    Reference {
        source: ReferenceSource::Truth,
        validation_position: 1e-5,
        validation_orientation: Some(1e-5),
        cost,
        best_cost,
        oracle: Some((accuracy(0.9e-5, 0.9e-5), accuracy(1e-5, 1e-5))),
        truth_norm: Some(5e-3),
    }
}

#[test]
fn success_rule_and_failure_taxonomy() {
    let rule = SuccessRule::default();
    let r = reference(1e-8, 1e-8);
    let (p, o) = rule.thresholds(&r);
    assert!(
        (p - 1.5e-5).abs() < 1e-20 && (o.unwrap() - 1.5e-5).abs() < 1e-20,
        "{p} {o:?}"
    );
    // Noise-free: the floor takes over from 1.5 × 1e-16.
    let exact = Reference {
        validation_position: 1e-16,
        validation_orientation: Some(1e-16),
        ..r
    };
    assert_eq!(rule.thresholds(&exact), (1e-9, Some(1e-9)));
    let run = |status, cost, after| calibration(record("lm", status, &[(5, 1, cost)], cost), after);
    let classify = |c: &CalibrationRun| rule.classify(Some(c), &r);
    use TerminationStatus::*;
    assert_eq!(
        classify(&run(Converged, 1e-8, (1.4e-5, 1.4e-5))),
        Outcome::Success
    );
    assert_eq!(
        classify(&run(BudgetExhausted, 1e-8, (1.4e-5, 1.4e-5))),
        Outcome::Success
    );
    // Position fine, orientation 1.6 × the oracle's: not a success.
    assert_eq!(
        classify(&run(Converged, 2e-8, (1.4e-5, 1.6e-5))),
        Outcome::WrongMinimum
    );
    // At the best fit found (within 1e-6 relative) but not accurate: the data's limit.
    assert_eq!(
        classify(&run(Converged, 1e-8 * (1.0 + 1e-7), (2e-5, 2e-5))),
        Outcome::DataLimited
    );
    assert_eq!(classify(&run(Stalled, 1e-3, (1e-3, 1e-3))), Outcome::Stalled);
    assert_eq!(
        classify(&run(BudgetExhausted, 1e-3, (1e-3, 1e-3))),
        Outcome::Budget
    );
    assert_eq!(
        classify(&run(NumericalError, 1e-3, (1e-3, 1e-3))),
        Outcome::Diverged
    );
    assert_eq!(
        classify(&run(Converged, f64::NAN, (1e-5, 1e-5))),
        Outcome::Diverged
    );
    assert_eq!(rule.classify(None, &r), Outcome::Error);
}

/// Two solvers, two trials, one level: a success and a budget run for `ga`, a
/// success and a refused run for `qp:upper=0.01`.
fn fixed_comparison() -> Comparison {
    let spec = |label: &str, solver: &str| SolverSpec {
        label: label.into(),
        solver: solver.into(),
        options: BTreeMap::new(),
    };
    let ga_ok = calibration(
        record(
            "ga",
            TerminationStatus::Converged,
            &[(50, 0, 0.1), (500, 0, 1e-6), (5000, 0, 1e-8)],
            1e-8,
        ),
        (1.2e-5, 1.1e-5),
    );
    let ga_budget = calibration(
        record(
            "ga",
            TerminationStatus::BudgetExhausted,
            &[(50, 0, 0.2), (5000, 0, 1e-4)],
            1e-4,
        ),
        (3e-4, 2e-4),
    );
    let qp_ok = calibration(
        record(
            "qp",
            TerminationStatus::Converged,
            &[(1, 1, 1e-3), (3, 3, 1e-8)],
            1e-8,
        ),
        (1.1e-5, 1.05e-5),
    );
    let result = |trial, solver, run: Option<CalibrationRun>, outcome| RunResult {
        level: 0,
        trial,
        solver,
        solver_seed: 1000 + trial as u64,
        error: run
            .is_none()
            .then(|| "solver 'qp': start value 0.02 of parameter m1.dx is outside its bounds".into()),
        parameter_error: run.as_ref().map(|_| ParameterError {
            total: 5e-6,
            length: 3e-6,
            angle: 4e-6,
            fisher: None,
        }),
        run,
        outcome,
    };
    Comparison {
        solvers: vec![spec("ga", "ga"), spec("qp:upper=0.01", "qp")],
        levels: vec![0.0],
        trials: 2,
        references: vec![reference(1e-8, 1e-8), reference(1.2e-8, 1e-4)],
        rule: SuccessRule::default(),
        runs: vec![
            result(0, 0, Some(ga_ok), Outcome::Success),
            result(0, 1, Some(qp_ok), Outcome::Success),
            result(1, 0, Some(ga_budget), Outcome::Budget),
            result(1, 1, None, Outcome::Error),
        ],
        seed: 1,
    }
}

fn card() -> RunCard {
    RunCard {
        title: "fixture".into(),
        description: "two solvers on two hand-made trials".into(),
        rows: vec![
            ("robot".into(), "MRR-1: 3 modules".into()),
            ("trials".into(), "2 (seed 1)".into()),
        ],
    }
}

fn snapshot(name: &str, actual: &str) {
    let path: PathBuf = [env!("CARGO_MANIFEST_DIR"), "tests", "snapshots", name]
        .iter()
        .collect();
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, actual).unwrap();
        return;
    }
    let expected = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; run with UPDATE_SNAPSHOTS=1 to create it",
            path.display()
        )
    });
    if expected != actual {
        let line = expected
            .lines()
            .zip(actual.lines())
            .position(|(a, b)| a != b)
            .unwrap_or_else(|| expected.lines().count().min(actual.lines().count()));
        panic!(
            "{name} differs from the snapshot at line {}:\n  expected: {:?}\n  actual:   {:?}\n(UPDATE_SNAPSHOTS=1 to accept)",
            line + 1,
            expected.lines().nth(line),
            actual.lines().nth(line)
        );
    }
}

#[test]
fn markdown_report_matches_its_snapshot() {
    let comparison = fixed_comparison();
    let card = card();
    let report = Report {
        card: &card,
        comparison: &comparison,
        identifiability: Some("# Identifiability\n\nrank 2 of 2\n"),
        timing: true,
        stem: "fixture",
        history: false,
    };
    let md = report.markdown();
    // Hand-checked facts the snapshot must contain.
    let ga_row = md.lines().find(|l| l.starts_with("| `ga` | 1/2 |")).unwrap();
    // aRT = (5000 + 5000) / 1 (no Jacobians: effort = evals); medians of (5000, 5000)
    // effort and evals and (0.25, 0.25) s.
    assert!(
        ga_row.starts_with("| `ga` | 1/2 | 10000 | 5000 | 5000 | 0 | 250.0 ms |"),
        "{ga_row}"
    );
    // Validation RMS position median of (1.2e-5, 3e-4) is 1.56e-4; p10 = 1.2e-5 + 0.1·2.88e-4.
    assert!(ga_row.contains("1.56e-4 [4.08e-5, 2.71e-4]"), "{ga_row}");
    assert!(ga_row.contains("budget 1"), "{ga_row}");
    let qp_row = md
        .lines()
        .find(|l| l.starts_with("| `qp:upper=0.01` | 1/2 |"))
        .unwrap();
    // The refused run counts as +∞ in the medians and has no evaluations. The other
    // made 3 residual and 3 Jacobian evaluations of n = 2 parameters: effort 3 + 2·3 = 9,
    // aRT 9 / 1, median effort of (9, 0) 4.5.
    assert!(
        qp_row.starts_with("| `qp:upper=0.01` | 1/2 | 9 | 4.5 | 1.5 | 1.5 |"),
        "{qp_row}"
    );
    // Median, 10 % and 90 % quantiles of (1.1e-5, ∞) are all ∞: printed once.
    assert!(
        qp_row.contains("| ∞ | ∞ |") && qp_row.contains("error 1"),
        "{qp_row}"
    );
    // Targets: trial 0 reaches 1e-1 at 50 evaluations and 1e-2…1e-6 at 500; trial 1
    // (cost 0.2 at 50, 1e-4 at 5000) reaches 1e-1…1e-4 at 5000 only; 1e-7 and 1e-8 need
    // trial 0's final 1e-8 at 5000. Medians of (50, 5000) = 2525, of (500, 5000) = 2750.
    let targets = "| `ga` | 2/2, 2525 | 2/2, 2750 | 2/2, 2750 | 2/2, 2750 | 1/2, 500 | 1/2, 500 | 1/2, 5000 | 1/2, 5000 |";
    assert!(md.contains(targets), "{md}");
    // Iterations 3 and 2 (history lengths): median 2.5, p10 = 2 + 0.1·1; evaluations
    // 5000 in both runs, printed once.
    assert!(md.contains("| `ga` | 2.5 [2.1, 2.9] | 5000 | 0 |"), "{md}");
    assert!(
        md.contains("\n### Identifiability\n"),
        "embedded headings are demoted"
    );
    assert_eq!(
        report.file_names().convergence,
        vec!["fixture-convergence.svg".to_string()]
    );
    // Bootstrap over the two trials: a resample has k = 0, 1, 2 of ga's one success
    // with probability ¼, ½, ¼, so the 95 % intervals span the extremes: rate [0, 1],
    // aRT 10000/k in [5000, ∞], median of (1.2e-5, 3e-4) resampled in [1.2e-5, 3e-4].
    assert!(
        md.contains("| `ga` | 0.50 [0.00, 1.00] | 10000 [5000, ∞] | 1.56e-4 [1.20e-5, 3.00e-4] |"),
        "{md}"
    );
    // With timing, the wall-time ECDF is drawn and linked.
    assert_eq!(
        report.file_names().time_ecdf,
        vec!["fixture-time-ecdf.svg".to_string()]
    );
    assert!(md.contains("![Wall-time ECDF](fixture-time-ecdf.svg)"));
    snapshot("report.md", &md);
}

/// A solver whose ‖Δg‖ is far beyond the truth's gets a note; one near it does not.
#[test]
fn drift_along_unidentifiable_directions_is_pointed_out() {
    let card = card();
    let render = |truth_norm: f64| {
        let mut comparison = fixed_comparison();
        for r in &mut comparison.references {
            r.truth_norm = Some(truth_norm);
        }
        Report {
            card: &card,
            comparison: &comparison,
            identifiability: None,
            timing: false,
            stem: "fixture",
            history: false,
        }
        .markdown()
    };
    // ga's successful run has ‖Δg‖ = ‖(3e-3, 4e-3)‖ = 5e-3.
    let drifted = render(1e-3);
    assert!(
        drifted.contains(
            "The successful runs of `ga` end with a median ‖Δg‖ of 5.00e-3, 5.0× the truth's 1.00e-3"
        ),
        "{drifted}"
    );
    assert!(!render(5e-3).contains("end with a median ‖Δg‖"));
    // Without timing: one line says so, and no wall-time plot is linked.
    assert!(drifted.contains("\nWall time was not recorded (`--no-timing`): no wall-time ECDF is drawn.\n"));
    assert!(!drifted.contains("time-ecdf"));
}

#[test]
fn runs_csv_matches_its_snapshot() {
    let comparison = fixed_comparison();
    let csv = mrrcal::report::runs_csv::write(&comparison, false).unwrap();
    snapshot("report-runs.csv", &String::from_utf8(csv).unwrap());
}

#[test]
fn plots_are_svg_with_labels() {
    let comparison = fixed_comparison();
    for svg in [
        plots::convergence(&comparison, 0, "fixture").unwrap(),
        plots::ecdf(&comparison, 0, "fixture").unwrap(),
    ] {
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        // plotters writes each text on a line of its own.
        for label in [
            "\neffort: residual evaluations, a Jacobian as n\n",
            "\nga\n",
            "\nqp:upper=0.01\n",
            "\nfixture: nominal start",
        ] {
            assert!(svg.contains(label), "{label}");
        }
    }
    let time = plots::time_ecdf(&comparison, 0, "fixture").unwrap();
    for label in ["\nwall time of the solve (s)\n", "\nga\n", "\nqp:upper=0.01\n"] {
        assert!(time.contains(label), "{label}");
    }
}
