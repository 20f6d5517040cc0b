//! The Markdown report (GitHub-flavoured), rendered from the run records only:
//! run card, solver options as used, per start level a summary table and an
//! accuracy table, the plots, the identifiability of trial 0, the per-run CSV, and
//! the definitions the numbers follow.

use super::{Report, ReportFiles};
use crate::compare::aggregate::{quantiles, Quantiles, GAP_TARGETS};
use crate::compare::metrics::{validation_or_data, Outcome, ReferenceSource, SolverSummary};
use crate::compare::Comparison;
use std::fmt::Write;

/// A number in three significant digits (`1.76e-5`), `∞`, `0`, or `–` for NaN.
pub fn sci(v: f64) -> String {
    if v.is_nan() {
        "–".into()
    } else if v.is_infinite() {
        if v > 0.0 { "∞" } else { "−∞" }.into()
    } else if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.2e}")
    }
}

/// `median [p10, p90]`, or the one value when p10 = p90 (one run, or all alike).
fn spread(q: &Quantiles) -> String {
    if q.p10 == q.p90 {
        return sci(q.median);
    }
    format!("{} [{}, {}]", sci(q.median), sci(q.p10), sci(q.p90))
}

/// A count: whole numbers as such, halves (medians of even counts) with one decimal.
fn count(v: f64) -> String {
    if v.is_infinite() {
        "∞".into()
    } else if v.is_nan() {
        "–".into()
    } else if v.fract() == 0.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.1}")
    }
}

/// Seconds as milliseconds below one second.
fn seconds(v: f64) -> String {
    if !v.is_finite() {
        sci(v)
    } else if v < 1.0 {
        format!("{:.1} ms", v * 1e3)
    } else {
        format!("{v:.2} s")
    }
}

/// What start level `level` is, in words.
pub fn level_title(level: f64) -> String {
    if level == 0.0 {
        "nominal start (Δg = 0)".into()
    } else {
        format!("perturbed start, x0 ~ N(0, {level}²) per parameter")
    }
}

fn counts<K: Copy>(items: impl IntoIterator<Item = (K, usize)>, name: impl Fn(K) -> &'static str) -> String {
    let parts: Vec<String> = items
        .into_iter()
        .filter(|(_, n)| *n > 0)
        .map(|(k, n)| format!("{} {n}", name(k)))
        .collect();
    if parts.is_empty() {
        "–".into()
    } else {
        parts.join(", ")
    }
}

/// A table row `| a | b |`.
pub(crate) fn row(out: &mut String, cells: &[String]) {
    let _ = writeln!(out, "| {} |", cells.join(" | "));
}

/// A table's header row and its `---` rule.
pub(crate) fn header(out: &mut String, cells: &[&str]) {
    row(out, &cells.iter().map(|s| s.to_string()).collect::<Vec<_>>());
    row(out, &cells.iter().map(|_| "---".to_string()).collect::<Vec<_>>());
}

/// Which optional columns the comparison has.
struct Columns {
    orientation: bool,
    parameters: bool,
    fisher: bool,
    timing: bool,
}

fn columns(report: &Report, summaries: &[SolverSummary]) -> Columns {
    Columns {
        orientation: summaries.iter().any(|s| s.validation_orientation.is_some()),
        parameters: summaries.iter().any(|s| s.parameter_error.is_some()),
        fisher: summaries.iter().any(|s| s.fisher_error.is_some()),
        timing: report.timing,
    }
}

fn summary_table(out: &mut String, c: &Comparison, summaries: &[SolverSummary], cols: &Columns) {
    let mut head = vec![
        "solver",
        "success",
        "aRT (effort)",
        "effort",
        "evals",
        "Jacobians",
    ];
    if cols.timing {
        head.push("time");
    }
    head.push("val. RMS position (m)");
    if cols.orientation {
        head.push("val. RMS orientation (rad)");
    }
    if cols.parameters {
        head.push(if cols.fisher {
            "param. error (Fisher)"
        } else {
            "identifiable param. error"
        });
    }
    head.extend(["terminations", "failures"]);
    header(out, &head);
    for (spec, s) in c.solvers.iter().zip(summaries) {
        let mut cells = vec![
            format!("`{}`", spec.label),
            format!("{}/{}", s.successes, s.runs),
            count(s.art.round()),
            count(s.effort.median),
            count(s.residual_evaluations.median),
            count(s.jacobian_evaluations.median),
        ];
        if cols.timing {
            cells.push(seconds(s.seconds.median));
        }
        cells.push(spread(&s.validation_position));
        if cols.orientation {
            cells.push(s.validation_orientation.as_ref().map_or("–".into(), spread));
        }
        if cols.parameters {
            cells.push(if cols.fisher {
                s.fisher_error.as_ref().map_or("–".into(), spread)
            } else {
                s.parameter_error.as_ref().map_or("–".into(), |p| spread(&p[0]))
            });
        }
        cells.push(counts(s.terminations.iter().map(|(k, v)| (*k, *v)), |k| {
            k.as_str()
        }));
        cells.push(counts(
            Outcome::ALL
                .iter()
                .filter(|o| **o != Outcome::Success)
                .map(|o| (*o, s.outcomes.get(o).copied().unwrap_or(0))),
            Outcome::as_str,
        ));
        row(out, &cells);
    }
}

/// `median [p10, p90]` of a count, or the one value when p10 = p90.
fn count_spread(q: &Quantiles) -> String {
    if q.p10 == q.p90 {
        return count(q.median);
    }
    format!("{} [{}, {}]", count(q.median), count(q.p10), count(q.p90))
}

fn effort_table(out: &mut String, c: &Comparison, summaries: &[SolverSummary], cols: &Columns) {
    let mut head = vec![
        "solver",
        "iterations",
        "residual evaluations",
        "Jacobian evaluations",
    ];
    if cols.timing {
        head.push("time");
    }
    header(out, &head);
    for (spec, s) in c.solvers.iter().zip(summaries) {
        let mut cells = vec![
            format!("`{}`", spec.label),
            count_spread(&s.iterations),
            count_spread(&s.residual_evaluations),
            count_spread(&s.jacobian_evaluations),
        ];
        if cols.timing {
            let q = &s.seconds;
            cells.push(format!(
                "{} [{}, {}]",
                seconds(q.median),
                seconds(q.p10),
                seconds(q.p90)
            ));
        }
        row(out, &cells);
    }
}

/// The bootstrap confidence intervals of level `level` ([`crate::compare::bootstrap`]):
/// success rate, aRT and median validation RMS position per solver; nothing for one
/// trial (there is nothing to resample).
fn intervals_table(out: &mut String, c: &Comparison, level: usize) {
    use crate::compare::bootstrap::{CONFIDENCE, RESAMPLES};
    if c.trials < 2 {
        return;
    }
    let percent = CONFIDENCE * 100.0;
    let _ = writeln!(
        out,
        "\n### Confidence intervals: {}\n\n\
         Estimate [{percent:.0} % interval] by the percentile bootstrap over trials: {RESAMPLES} resamples of the \
         {} trials with replacement, seeded from the study seed and shared by the solvers; each statistic \
         recomputed on every resample (aRT as effort of all runs / successes, ∞ on a resample without a \
         success), the interval between its {:.1} % and {:.1} % quantiles.\n",
        level_title(c.levels[level]),
        c.trials,
        (100.0 - percent) / 2.0,
        (100.0 + percent) / 2.0,
    );
    header(
        out,
        &[
            "solver",
            "success rate",
            "aRT (effort)",
            "median val. RMS position (m)",
        ],
    );
    let draws = c.bootstrap_draws(level);
    for (solver, spec) in c.solvers.iter().enumerate() {
        let i = c.intervals(level, solver, &draws);
        let rate = |v: f64| format!("{v:.2}");
        let art = |v: f64| count(v.round());
        row(
            out,
            &[
                format!("`{}`", spec.label),
                format!(
                    "{} [{}, {}]",
                    rate(i.success_rate.estimate),
                    rate(i.success_rate.lower),
                    rate(i.success_rate.upper)
                ),
                format!(
                    "{} [{}, {}]",
                    art(i.art.estimate),
                    art(i.art.lower),
                    art(i.art.upper)
                ),
                format!(
                    "{} [{}, {}]",
                    sci(i.median_validation.estimate),
                    sci(i.median_validation.lower),
                    sci(i.median_validation.upper)
                ),
            ],
        );
    }
}

fn targets_table(out: &mut String, c: &Comparison, level: usize) {
    let names: Vec<String> = GAP_TARGETS.iter().map(|t| format!("{t:e}")).collect();
    let mut head = vec!["solver"];
    head.extend(names.iter().map(String::as_str));
    header(out, &head);
    for (solver, spec) in c.solvers.iter().enumerate() {
        let mut cells = vec![format!("`{}`", spec.label)];
        for hits in c.target_hits(level, solver) {
            let reached: Vec<f64> = hits.iter().flatten().map(|e| *e as f64).collect();
            cells.push(match quantiles(reached.iter().copied()) {
                Some(q) => format!("{}/{}, {}", reached.len(), hits.len(), count(q.median)),
                None => format!("0/{}", hits.len()),
            });
        }
        row(out, &cells);
    }
}

fn median_of(values: impl IntoIterator<Item = f64>) -> String {
    quantiles(values).map_or("–".into(), |q| sci(q.median))
}

fn accuracy_table(
    out: &mut String,
    c: &Comparison,
    level: usize,
    summaries: &[SolverSummary],
    cols: &Columns,
) {
    let mut head = vec!["model", "val. RMS pos. (m)", "val. max pos. (m)"];
    if cols.orientation {
        head.extend(["val. RMS rot. (rad)", "val. max rot. (rad)"]);
    }
    head.push("id. RMS pos. (m)");
    if cols.orientation {
        head.push("id. RMS rot. (rad)");
    }
    if cols.parameters {
        head.extend(["param. error, lengths (m)", "param. error, angles (rad)"]);
    }
    head.push("‖Δg‖");
    header(out, &head);
    // The start: the same for every solver of a trial; read from any run with a result.
    let starts: Vec<&crate::calibration_run::CalibrationRun> = (0..c.trials)
        .filter_map(|t| {
            c.runs
                .iter()
                .filter(|r| r.level == level && r.trial == t)
                .find_map(|r| r.run.as_ref())
        })
        .collect();
    let orient = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let mut start = vec![
        "start (before)".to_string(),
        median_of(starts.iter().map(|r| validation_or_data(r).before.rms_position)),
        median_of(starts.iter().map(|r| validation_or_data(r).before.max_position)),
    ];
    if cols.orientation {
        start.push(median_of(
            starts
                .iter()
                .map(|r| orient(validation_or_data(r).before.rms_orientation)),
        ));
        start.push(median_of(
            starts
                .iter()
                .map(|r| orient(validation_or_data(r).before.max_orientation)),
        ));
    }
    start.push(median_of(starts.iter().map(|r| r.data.before.rms_position)));
    if cols.orientation {
        start.push(median_of(
            starts.iter().map(|r| orient(r.data.before.rms_orientation)),
        ));
    }
    if cols.parameters {
        start.extend(["–".to_string(), "–".to_string()]);
    }
    start.push("–".to_string());
    row(out, &start);
    let oracles: Vec<_> = c.references.iter().filter_map(|r| r.oracle).collect();
    if !oracles.is_empty() {
        let mut cells = vec![
            "truth (oracle)".to_string(),
            median_of(oracles.iter().map(|(_, v)| v.rms_position)),
            median_of(oracles.iter().map(|(_, v)| v.max_position)),
        ];
        if cols.orientation {
            cells.push(median_of(oracles.iter().map(|(_, v)| orient(v.rms_orientation))));
            cells.push(median_of(oracles.iter().map(|(_, v)| orient(v.max_orientation))));
        }
        cells.push(median_of(oracles.iter().map(|(d, _)| d.rms_position)));
        if cols.orientation {
            cells.push(median_of(oracles.iter().map(|(d, _)| orient(d.rms_orientation))));
        }
        if cols.parameters {
            cells.extend(["0".to_string(), "0".to_string()]);
        }
        cells.push(median_of(c.references.iter().filter_map(|r| r.truth_norm)));
        row(out, &cells);
    }
    for (spec, s) in c.solvers.iter().zip(summaries) {
        let m = |q: &Option<Quantiles>| q.as_ref().map_or("–".into(), |q| sci(q.median));
        let mut cells = vec![
            format!("`{}`", spec.label),
            sci(s.validation_position.median),
            sci(s.validation_max_position.median),
        ];
        if cols.orientation {
            cells.push(m(&s.validation_orientation));
            cells.push(m(&s.validation_max_orientation));
        }
        cells.push(sci(s.data_position.median));
        if cols.orientation {
            cells.push(m(&s.data_orientation));
        }
        if cols.parameters {
            cells.push(m(&s.parameter_error.map(|p| p[1])));
            cells.push(m(&s.parameter_error.map(|p| p[2])));
        }
        cells.push(sci(s.parameter_norm.median));
        row(out, &cells);
    }
}

/// Ratio of a solver's median ‖Δg‖ to the truth's beyond which the report points
/// out that it drifted along unidentifiable directions.
pub const DRIFT_RATIO: f64 = 3.0;

/// A note for each solver whose successful runs have a median ‖Δg‖ above
/// [`DRIFT_RATIO`] × the truth's: accurate on held-out poses, so equivalent models,
/// but far along the directions the data cannot see.
fn drift_notes(out: &mut String, c: &Comparison, level: usize) {
    let Some(truth) = quantiles(c.references.iter().filter_map(|r| r.truth_norm)).map(|q| q.median) else {
        return;
    };
    for (solver, spec) in c.solvers.iter().enumerate() {
        let norms = c
            .runs_of(level, solver)
            .into_iter()
            .filter(|r| r.outcome == Outcome::Success)
            .filter_map(|r| r.run.as_ref())
            .map(|r| r.record.parameters.iter().map(|v| v * v).sum::<f64>().sqrt());
        let Some(norm) = quantiles(norms).map(|q| q.median) else {
            continue;
        };
        if norm > DRIFT_RATIO * truth {
            let _ = writeln!(
                out,
                "\nThe successful runs of `{}` end with a median ‖Δg‖ of {}, {:.1}× the truth's {}: \
                 accurate on the held-out poses, they are equivalent models that moved along directions the \
                 data cannot see (see Identifiability), and their identifiable parameter error measures the \
                 curvature of those directions away from the truth.",
                spec.label,
                sci(norm),
                norm / truth,
                sci(truth)
            );
        }
    }
}

fn options_table(out: &mut String, c: &Comparison) {
    header(out, &["solver", "options as used"]);
    for (i, spec) in c.solvers.iter().enumerate() {
        let used = c
            .runs
            .iter()
            .filter(|r| r.solver == i)
            .find_map(|r| r.run.as_ref())
            .map(|r| &r.record.options_used);
        let (options, note) = match used {
            Some(o) => (o, ""),
            None => (&spec.options, " (as given: no run started)"),
        };
        let text: Vec<String> = options.iter().map(|(k, v)| format!("`{k}={v}`")).collect();
        row(
            out,
            &[format!("`{}`", spec.label), format!("{}{note}", text.join(" "))],
        );
    }
}

/// Shift Markdown headings down by two levels (outside code fences), so that an
/// embedded document nests under a `##` section.
fn demote_headings(text: &str) -> String {
    let mut fenced = false;
    let mut out = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        }
        if !fenced && line.starts_with('#') {
            out.push_str("##");
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// The run card section (`## Run card`): the facts of a run — seed, options, version,
/// and, with timing, the machine and date — as a two-column table; the comparison and
/// the calibration report (`super::calibration`) share it.
pub fn run_card(out: &mut String, card: &super::RunCard) {
    out.push_str("## Run card\n\n");
    header(out, &["", ""]);
    for (name, value) in &card.rows {
        row(out, &[format!("**{name}**"), value.clone()]);
    }
}

/// Render the report.
pub fn render(report: &Report, files: &ReportFiles) -> String {
    let c = report.comparison;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Solver comparison: {}\n\n{}\n",
        report.card.title, report.card.description
    );
    run_card(&mut out, report.card);
    out.push_str("\n### Solver options as used\n\n");
    options_table(&mut out, c);

    let truth = c.references.iter().all(|r| r.source == ReferenceSource::Truth);
    for (level, value) in c.levels.iter().enumerate() {
        let summaries: Vec<SolverSummary> = (0..c.solvers.len()).map(|s| c.summary(level, s)).collect();
        let cols = columns(report, &summaries);
        let _ = writeln!(out, "\n## Summary: {}\n", level_title(*value));
        let _ = writeln!(
            out,
            "{}\n",
            if c.trials == 1 {
                "1 run per solver: every column is its value.".to_string()
            } else {
                format!(
                    "{} runs per solver. Accuracy columns: median [10 %, 90 %] over the runs (one value where the \
                     10 % and 90 % quantiles agree); effort, evals, Jacobians{}: medians.",
                    c.trials,
                    if cols.timing { ", time" } else { "" }
                )
            }
        );
        summary_table(&mut out, c, &summaries, &cols);
        intervals_table(&mut out, c, level);
        findings(&mut out, c, level, &summaries);
        let _ = writeln!(
            out,
            "\n### Effort: {} (median [10 %, 90 %] over the runs)\n",
            level_title(*value)
        );
        effort_table(&mut out, c, &summaries, &cols);
        let _ = writeln!(
            out,
            "\n### Accuracy: {} (medians over the runs)\n",
            level_title(*value)
        );
        accuracy_table(&mut out, c, level, &summaries, &cols);
        drift_notes(&mut out, c, level);
        let panels = crate::report::plots::facets(c.solvers.len()).len();
        let _ = writeln!(
            out,
            "\n### Convergence: {}\n\n![Cost against effort]({})\n\n\
             Cost ½‖r‖² of the best point found so far against effort (evals + n × Jacobians): median \
             (line) and inter-quartile range (band) over the runs; the dashed line is the median \
             {} cost. The large hollow ring (legend: returned) marks where each solver returned: the \
             median over its runs of the effort used and of the final cost, which exceeds the best so far \
             when a solver moves away from its best point (a ring at the top edge: off the axis or not \
             finite).{}\n\n![Runtime ECDF]({})\n\n\
             Fraction of (run, target) pairs reached against effort (evals + n × Jacobians), for the \
             targets cost − f_ref ≤ 10⁻ᵏ (cost₀ − f_ref), k = 1..{}.",
            level_title(*value),
            files.convergence[level],
            if truth {
                "oracle (true robot's)"
            } else {
                "reference (best run's)"
            },
            if panels > 1 {
                format!(
                    " The {} solver entries are split over {panels} panels of at most {} curves, with the same \
                     axes and each solver's colour, dash and marker in every panel (so too the ECDFs).",
                    c.solvers.len(),
                    crate::report::plots::MAX_SERIES
                )
            } else {
                String::new()
            },
            files.ecdf[level],
            GAP_TARGETS.len()
        );
        match files.time_ecdf.get(level) {
            Some(file) => {
                let _ = writeln!(
                    out,
                    "\n![Wall-time ECDF]({file})\n\n\
                     Fraction of the runs that succeeded within wall time t: success is judged on the returned \
                     result, so a successful run counts at its whole solve time and a failed one never (the \
                     time rule; the effort rule above counts evaluations instead). Times are the back ends' solve \
                     wall times on the machine of the run card, runs in parallel on its threads."
                );
            }
            None => {
                let _ = writeln!(
                    out,
                    "\nWall time was not recorded (`--no-timing`): no wall-time ECDF is drawn."
                );
            }
        }
        let _ = writeln!(
            out,
            "\nRuns that reached each target cost − f_ref ≤ t (cost₀ − f_ref), and the median effort \
             they took to reach it:\n"
        );
        targets_table(&mut out, c, level);
    }
    if let Some(text) = report.identifiability {
        out.push_str("\n## Identifiability (trial 0)\n\n");
        out.push_str(&demote_headings(text.trim_end()));
    }
    let _ = writeln!(
        out,
        "\n## Per-run data\n\n[{0}]({0}): one row per run (start level, trial, solver) with the solver seed, \
         the termination and its message, the counts, the costs, the accuracies before and after, the \
         reference's, the identifiable parameter error and ‖Δg‖{1}.",
        files.runs,
        if report.timing { ", and the wall time" } else { "" }
    );
    if let Some(history) = &files.history {
        let _ = writeln!(
            out,
            "\n[{history}]({history}): every run's history, one row per iteration, with the evaluations \
             used so far and the cost ½‖r‖² at the iterate (the best point for the population and simplex \
             back ends)."
        );
    }
    let _ = write!(
        out,
        "\n## Definitions\n\n\
         - **success**: validation RMS position error ≤ max({f} × reference, {fp:e} m) and, with orientation \
           data, validation RMS orientation error ≤ max({f} × reference, {fo:e} rad). The reference is {reference}. \
           The validation poses are held out: they are not used for identification.\n\
         - **failures**: `error` the back end refused the instance (no record); `diverged` NaN/infinite cost, \
           divergence or a numerical error; `data-limited` ended at the best cost any run reached on the \
           instance (relative {best:e}), so the least-squares fit of these poses itself misses the criterion: a \
           limit of the data, not of the solver; `budget` budget exhausted; `stalled` stopped at a \
           non-stationary point; `wrong-minimum` converged by the back end's own test to a point of higher \
           cost that is not a success.\n\
         - **evals**: residual evaluations, cost and merit evaluations included, counted by the framework; \
           **Jacobians**: Jacobian evaluations, counted apart.\n\
         - **effort**: evals + n × Jacobians, n the number of parameters: a Jacobian costs what its \
           forward-difference equivalent would (one residual evaluation per column), so that derivative-based \
           and derivative-free back ends share one axis. The convergence plots and ECDFs are drawn against it.\n\
         - **aRT**: expected running time to a success (COCO): effort of all runs / successful runs; ∞ when \
           none succeeded.\n\
         - **param. error (Fisher)**: ‖Σ^(−1/2) (r(x) − r_true)‖, the change of the residual rows from the \
           true robot's to the model's, each divided by its measurement noise; to first order \
           ‖Σ^(−1/2) J (x − x*)‖, the Mahalanobis distance of the estimate from the pseudo-true x* (the free \
           parameters closest to the truth, which absorb true errors of redundant fixed parameters) under the \
           Cramér–Rao covariance (JᵀΣ⁻¹J)⁺, in the identifiable subspace. Directions the data barely see weigh \
           little, unseen ones nothing; an efficient estimator has E[d²] = rank (here √rank is typical). \
           The summary shows it when the noise is known; the runs CSV keeps the plain norm beside it.\n\
         - **identifiable param. error**: ‖P(x − x_true)‖, P the projector on the row space of J at the truth: \
           only the parameter combinations the data can tell apart (mixed units, m and rad; split by group in \
           the accuracy table). P is the linearisation at the truth: a solution far along the unidentifiable \
           directions (large ‖Δg‖ = ‖x‖, an equivalent but implausible model) shows their curvature here.\n\
         - **quantiles**: linear interpolation between order statistics (type 7) over all the runs; a run \
           without a value (refused, or no orientation measured) counts as +∞ in the accuracy measures, and a \
           refused run as 0 evaluations and 0 s.\n",
        f = c.rule.factor,
        best = crate::compare::metrics::AT_BEST_FIT,
        fp = c.rule.floor_position,
        fo = c.rule.floor_orientation,
        reference = if truth {
            "the true robot on the same poses (the noise floor)"
        } else {
            "the best run on the instance (the truth is not known)"
        }
    );
    out
}

/// The index of a study with several cases: per case its report and, per solver,
/// the successes at the nominal (first) start level. `cases` are (case name, report
/// file name, comparison), in the study's order; `reproduce` is the command.
pub fn study_index(
    title: &str,
    description: &str,
    cases: &[(String, String, &Comparison)],
    reproduce: &str,
) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Solver comparison: {title}\n");
    if !description.is_empty() {
        let _ = writeln!(out, "{description}\n");
    }
    let _ = writeln!(out, "Reproduce: `{reproduce}`\n");
    let Some((_, _, first)) = cases.first() else {
        return out;
    };
    let _ = writeln!(
        out,
        "## Cases\n\nSuccesses per solver at the first start level ({}), out of the runs.\n",
        level_title(first.levels[0])
    );
    let labels: Vec<String> = first.solvers.iter().map(|s| format!("`{}`", s.label)).collect();
    let _ = writeln!(out, "| case | report | {} |", labels.join(" | "));
    let _ = writeln!(out, "| --- | --- |{}", " --- |".repeat(labels.len()));
    for (name, file, c) in cases {
        let cells: Vec<String> = (0..c.solvers.len())
            .map(|s| {
                let summary = c.summary(0, s);
                format!("{}/{}", summary.successes, summary.runs)
            })
            .collect();
        let _ = writeln!(out, "| {name} | [{file}]({file}) | {} |", cells.join(" | "));
    }
    out
}

/// Family-wise level of the paired tests.
const ALPHA: f64 = 0.05;

/// Per trial, solver `solver`'s validation RMS position error at `level` to six
/// significant digits (results that agree that far are ties, not round-off wins), and
/// f64::MAX for a run without a result: worse than any, tied with another such run.
fn validation_by_trial(c: &Comparison, level: usize, solver: usize) -> Vec<f64> {
    c.runs_of(level, solver)
        .iter()
        .map(|r| {
            let v = r.validation_position();
            if v.is_finite() {
                format!("{v:.5e}").parse().unwrap_or(v)
            } else {
                f64::MAX
            }
        })
        .collect()
}

/// The findings of level `level`, generated from the numbers only: the most successes,
/// the lowest aRT among those, the lowest median validation error, and the pairs of
/// solvers whose validation errors on the same trials differ significantly (Wilcoxon
/// signed-rank, Holm-adjusted over all pairs); then the table of every pair.
fn findings(out: &mut String, c: &Comparison, level: usize, summaries: &[SolverSummary]) {
    use crate::compare::stats::{holm, signed_rank};
    let label = |s: usize| format!("`{}`", c.solvers[s].label);
    let names = |list: &[usize]| list.iter().map(|&s| label(s)).collect::<Vec<_>>().join(", ");
    let _ = writeln!(out, "\n### Findings: {}\n", level_title(c.levels[level]));
    let best = summaries.iter().map(|s| s.successes).max().unwrap_or(0);
    let top: Vec<usize> = (0..summaries.len())
        .filter(|&s| summaries[s].successes == best)
        .collect();
    let _ = writeln!(
        out,
        "- Most successes: {} ({best}/{}).",
        names(&top),
        summaries.first().map_or(0, |s| s.runs)
    );
    if best > 0 {
        let art = top
            .iter()
            .map(|&s| summaries[s].art)
            .fold(f64::INFINITY, f64::min);
        let fastest: Vec<usize> = top.iter().copied().filter(|&s| summaries[s].art == art).collect();
        let _ = writeln!(
            out,
            "- Lowest aRT among them: {} ({}).",
            names(&fastest),
            count(art.round())
        );
    }
    let median = summaries
        .iter()
        .map(|s| s.validation_position.median)
        .fold(f64::INFINITY, f64::min);
    let accurate: Vec<usize> = (0..summaries.len())
        .filter(|&s| summaries[s].validation_position.median == median)
        .collect();
    let _ = writeln!(
        out,
        "- Lowest median validation RMS position: {} ({} m).",
        names(&accurate),
        sci(median)
    );
    let errors: Vec<Vec<f64>> = (0..c.solvers.len())
        .map(|s| validation_by_trial(c, level, s))
        .collect();
    let pairs: Vec<(usize, usize)> = (0..c.solvers.len())
        .flat_map(|a| (a + 1..c.solvers.len()).map(move |b| (a, b)))
        .collect();
    if pairs.is_empty() || c.trials < 2 {
        return;
    }
    let tests: Vec<_> = pairs
        .iter()
        .map(|&(a, b)| signed_rank(&errors[a], &errors[b]))
        .collect();
    let adjusted = holm(&tests.iter().map(|t| t.p).collect::<Vec<_>>());
    // The better of a pair: the one with the smaller signed-rank sum of its excess.
    let better = |k: usize| {
        let (a, b) = pairs[k];
        if tests[k].w_plus < tests[k].w_minus {
            (a, b)
        } else {
            (b, a)
        }
    };
    let significant: Vec<String> = (0..pairs.len())
        .filter(|&k| adjusted[k] < ALPHA)
        .map(|k| {
            let (lo, hi) = better(k);
            format!("{} < {} (p̃ = {})", label(lo), label(hi), sci(adjusted[k]))
        })
        .collect();
    let _ = writeln!(
        out,
        "- Validation RMS position on the same trials (Wilcoxon signed-rank, Holm-adjusted over the {} pairs, \
         p̃ < {ALPHA}): {}.",
        pairs.len(),
        if significant.is_empty() {
            "no pair differs significantly".to_string()
        } else {
            format!("{} of {} pairs differ: {}", significant.len(), pairs.len(), significant.join(", "))
        }
    );
    let _ = writeln!(
        out,
        "\n<details><summary>Every pair</summary>\n\nW⁺: rank sum of the trials where the first solver's \
         validation RMS position error is the larger; a run without a result counts as worse than any; \
         ties (results equal to six significant digits) are dropped.\n"
    );
    header(
        out,
        &["first", "second", "pairs", "W⁺", "W⁻", "p", "Holm p̃", "lower"],
    );
    for (k, &(a, b)) in pairs.iter().enumerate() {
        let t = &tests[k];
        row(
            out,
            &[
                label(a),
                label(b),
                t.n.to_string(),
                count(t.w_plus),
                count(t.w_minus),
                sci(t.p),
                sci(adjusted[k]),
                if t.n == 0 {
                    "–".into()
                } else {
                    label(better(k).0)
                },
            ],
        );
    }
    out.push_str("\n</details>\n");
}
