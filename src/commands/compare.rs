//! `mrrcal compare`: run solvers on identical instances and write the report
//! (Markdown, SVG plots and per-run CSV beside it). See [`crate::compare`] for the
//! studies and measures, [`crate::report`] for the files.
//!
//! `--no-timing` leaves out everything that depends on the machine or the clock
//! (wall times, date, CPU, core and thread counts), so that the same command and
//! seed give byte-identical files on any thread count; without it the wall-time
//! columns and the machine are reported and the rest is still identical.

use crate::analysis::identifiability_of;
use crate::args::{ColumnArgs, Defaults, ModelArgs, RobotArgs};
use crate::calibration_run::VERSION;
use crate::commands::{count_in, non_negative, parse_numbers, MAX_POSES, MAX_THREADS, MAX_TRIALS};
use crate::compare::metrics::{Outcome, SuccessRule};
use crate::compare::solvers::resolve;
use crate::compare::study::{
    builtin_study, default_bounds, FileInstance, SimulationDesign, Source, Study, BUILTIN_STUDIES,
    DEFAULT_SOLVERS,
};
use crate::compare::{run_study, trial, Comparison};
use crate::error::CliError;
use crate::output::Outputs;
use crate::report::{Report, RunCard};
use crate::setup::{prepare, Inputs, Knowledge, RobotSource};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_problems::simulate::Noise;
use mrrcal_solvers::problem::Residuals;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Built-in study: mrr1, mrr1-position, mrr1-hard, mrr1-reconfigured, arm6.
    #[arg(long, conflicts_with_all = ["robot", "urdf", "data", "validation", "truth"])]
    pub problem: Option<String>,
    /// The robot of a user instance (with --data).
    #[command(flatten)]
    pub robot: RobotArgs,
    /// Identification measurements (CSV) of a user instance (with --robot or --urdf).
    #[arg(long)]
    pub data: Option<String>,
    /// Validation measurements of a user instance (default: the identification data stand in).
    #[arg(long, requires = "data")]
    pub validation: Option<String>,
    /// The true robot of a user instance (TOML), for the oracle and the parameter error.
    #[arg(long, requires = "data")]
    pub truth: Option<String>,
    /// Solver entries, comma-separated, each NAME[:opt=v[:opt=v]] (e.g. linear:category=1);
    /// default: the study's list (linear,lm,nelder-mead,ga,ga-lm,qp,pso,cmaes).
    #[arg(long, value_delimiter = ',')]
    pub solvers: Option<Vec<String>>,
    /// Option for every entry of a back end, SOLVER.NAME=VALUE (repeatable), e.g. ga.generations=30.
    #[arg(long = "opt", value_name = "SOLVER.NAME=VALUE")]
    pub options: Vec<String>,
    /// Trials (seeded instances); default 20 for studies, 1 for user files.
    #[arg(long)]
    pub trials: Option<usize>,
    /// Master seed: trial seeds, start perturbations and solver seeds derive from it.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (default: all cores). The numbers do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Start-perturbation levels, comma-separated σ (m, rad): x0 ~ N(0, σ²) per parameter; 0 = nominal.
    #[arg(long)]
    pub start_perturbation: Option<String>,
    /// Override the study's measurement kind: position | pose | three-point | distance.
    #[arg(long)]
    pub kind: Option<String>,
    /// Override the study's identification poses per trial.
    #[arg(long)]
    pub poses: Option<usize>,
    /// Override the study's position noise σ (m); for user files, the noise assumed by the identifiability analysis.
    #[arg(long)]
    pub noise_pos: Option<f64>,
    /// Override the study's rotation noise σ (rad); for user files, as --noise-pos.
    #[arg(long)]
    pub noise_rot: Option<f64>,
    /// Override the study's σ of the true errors (m, rad).
    #[arg(long)]
    pub error_sigma: Option<f64>,
    /// Leave out wall times, date and machine, for byte-identical reports.
    #[arg(long)]
    pub no_timing: bool,
    /// Also write every run's per-iteration history beside the report (STEM-history.csv).
    #[arg(long)]
    pub history: bool,
    /// The Markdown report to write; plots and CSV go beside it.
    #[arg(long)]
    pub out: PathBuf,
    /// How the measurement files are read.
    #[command(flatten)]
    pub columns: ColumnArgs,
    /// The calibration model.
    #[command(flatten)]
    pub model: ModelArgs,
}

/// The study of the command line, every option validated (no file is read before
/// the solver entries are known to be valid).
pub fn resolve_study(args: &CompareArgs) -> Result<Study, CliError> {
    let noise_pos = args
        .noise_pos
        .map(|v| non_negative(v, "--noise-pos"))
        .transpose()?;
    let noise_rot = args
        .noise_rot
        .map(|v| non_negative(v, "--noise-rot"))
        .transpose()?;
    let error_sigma = args
        .error_sigma
        .map(|v| non_negative(v, "--error-sigma"))
        .transpose()?;
    if let Some(trials) = args.trials {
        count_in(trials, "--trials", 1, MAX_TRIALS)?;
    }
    if let Some(poses) = args.poses {
        count_in(poses, "--poses", 1, MAX_POSES)?;
    }
    let levels = match &args.start_perturbation {
        None => None,
        Some(text) => {
            let levels = parse_numbers(text, "--start-perturbation")?;
            if let Some(bad) = levels.iter().find(|l| **l < 0.0) {
                return Err(CliError::Usage(format!(
                    "--start-perturbation: {bad} must be >= 0"
                )));
            }
            Some(levels)
        }
    };
    let kind = args
        .kind
        .as_deref()
        .map(|k| {
            MeasurementKind::parse(k).ok_or_else(|| {
                CliError::Usage(format!(
                    "--kind: '{k}' is not one of position, pose, three-point, distance"
                ))
            })
        })
        .transpose()?;
    let solver_list = |default: &[String]| args.solvers.clone().unwrap_or_else(|| default.to_vec());
    match (&args.problem, &args.data) {
        (Some(name), _) => {
            let builtin = builtin_study(name).ok_or_else(|| {
                CliError::Usage(format!(
                    "--problem: unknown study '{name}' (built-in: {})",
                    BUILTIN_STUDIES.join(", ")
                ))
            })?;
            let mut design: SimulationDesign = builtin.design.clone();
            design.kind = kind.unwrap_or(design.kind);
            design.poses = args.poses.unwrap_or(design.poses);
            design.noise.position = noise_pos.unwrap_or(design.noise.position);
            design.noise.rotation = noise_rot.unwrap_or(design.noise.rotation);
            design.error_sigma = error_sigma.unwrap_or(design.error_sigma);
            // Built-in studies leave the unseen parameters free (lm steps in the visible
            // directions) unless --unseen says otherwise.
            let model = args.model.spec(Defaults::STUDY)?;
            design.base_errors = model.frame == Knowledge::Unknown;
            let start_perturbation = levels.unwrap_or(builtin.start_perturbation);
            let widest = start_perturbation
                .iter()
                .copied()
                .fold(design.error_sigma, f64::max);
            let solvers = resolve(
                &solver_list(&builtin.solvers),
                &args.options,
                &default_bounds(widest),
            )?;
            Ok(Study {
                name: builtin.name.to_string(),
                description: builtin.description.to_string(),
                robot: builtin.robot,
                source: Source::Simulated(design),
                model,
                trials: args.trials.unwrap_or(20),
                seed: args.seed,
                start_perturbation,
                solvers,
            })
        }
        (None, Some(data)) => {
            for (given, flag) in [
                (args.kind.is_some(), "--kind"),
                (args.poses.is_some(), "--poses"),
                (args.error_sigma.is_some(), "--error-sigma"),
            ] {
                if given {
                    return Err(CliError::Usage(format!(
                        "{flag} applies to built-in studies (--problem); the data of --data are as measured"
                    )));
                }
            }
            let default_list: Vec<String> = DEFAULT_SOLVERS.iter().map(|s| s.to_string()).collect();
            let solvers = resolve(&solver_list(&default_list), &args.options, &[])?;
            let source = args.robot.source()?;
            let model = args.model.spec(Defaults::MEASURED)?;
            let inputs = Inputs {
                robot: source.clone(),
                from: None,
                data: data.clone(),
                validation: args.validation.clone(),
                holdout: None,
                columns: args.columns.options()?,
            };
            let prepared = prepare(&inputs, &model)?;
            let truth = args
                .truth
                .as_deref()
                .map(|t| RobotSource::Named(t.to_string()).load())
                .transpose()?;
            Ok(Study {
                name: "files".into(),
                description: format!("user data `{data}` on robot `{}`", source.describe()),
                robot: prepared.nominal.clone(),
                source: Source::Files(Box::new(FileInstance {
                    prepared,
                    truth,
                    noise: Noise {
                        position: noise_pos.unwrap_or(0.0),
                        rotation: noise_rot.unwrap_or(0.0),
                    },
                })),
                model,
                trials: args.trials.unwrap_or(1),
                seed: args.seed,
                start_perturbation: levels.unwrap_or_else(|| vec![0.0]),
                solvers,
            })
        }
        (None, None) => Err(CliError::Usage(
            "give a built-in study (--problem NAME) or user files (--robot R --data D.csv)".into(),
        )),
    }
}

/// The CPU model named in /proc/cpuinfo ("unknown" elsewhere).
fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// The command that reproduces the study (the thread count and `--no-timing` are
/// left out: they do not change the numbers).
fn reproduce_command(args: &CompareArgs) -> String {
    let m = &args.model;
    let mut flags: Vec<(&str, Option<String>)> = vec![
        ("problem", args.problem.clone()),
        ("robot", args.robot.robot.clone()),
        ("urdf", args.robot.urdf.clone()),
        ("base", args.robot.base.clone()),
        ("tip", args.robot.tip.clone()),
        ("data", args.data.clone()),
        ("validation", args.validation.clone()),
        ("truth", args.truth.clone()),
        ("solvers", args.solvers.as_ref().map(|s| s.join(","))),
    ];
    flags.extend(args.options.iter().map(|o| ("opt", Some(o.clone()))));
    flags.extend([
        ("trials", args.trials.map(|t| t.to_string())),
        ("seed", (args.seed != 1).then(|| args.seed.to_string())),
        ("start-perturbation", args.start_perturbation.clone()),
        ("kind", args.kind.clone()),
        ("poses", args.poses.map(|p| p.to_string())),
        ("noise-pos", args.noise_pos.map(|v| format!("{v:e}"))),
        ("noise-rot", args.noise_rot.map(|v| format!("{v:e}"))),
        ("error-sigma", args.error_sigma.map(|v| v.to_string())),
        ("base-errors", m.base_errors.then(String::new)),
        ("fix", (!m.fix.is_empty()).then(|| m.fix.join(","))),
        ("w1", m.w1.filter(|w| *w != 1.0).map(|w| w.to_string())),
        ("w2", m.w2.filter(|w| *w != 1.0).map(|w| w.to_string())),
        ("model", m.model.clone()),
        ("frame", m.frame.clone()),
        ("tool", m.tool.clone()),
        ("free", (!m.free.is_empty()).then(|| m.free.join(","))),
        ("sigma-pos", m.sigma_pos.clone()),
        ("sigma-rot", m.sigma_rot.clone()),
        ("unseen", m.unseen.clone()),
        ("auto-fix", m.auto_fix.then(String::new)),
        ("three-point", m.three_point.clone()),
        ("history", args.history.then(String::new)),
        ("out", Some(args.out.display().to_string())),
    ]);
    let mut out = "mrrcal compare".to_string();
    for (name, value) in flags {
        match value.as_deref() {
            None => {}
            Some("") => out.push_str(&format!(" --{name}")),
            Some(v) => out.push_str(&format!(" --{name} {v}")),
        }
    }
    out
}

/// The run card of a study.
pub fn run_card(
    study: &Study,
    instances: &[trial::Instance],
    args: &CompareArgs,
    machine: Option<(usize, f64)>,
) -> Result<RunCard, CliError> {
    let mut rows: Vec<(String, String)> = Vec::new();
    let mut put = |k: &str, v: String| rows.push((k.to_string(), v));
    let problem = &instances[0].problem;
    let joints: Vec<&str> = study.robot.modules.iter().map(|m| m.joint.as_str()).collect();
    put(
        "robot",
        format!(
            "{}: {} modules ({}), {} error parameters identified{}",
            study.robot.name,
            study.robot.modules.len(),
            joints.join(", "),
            problem.num_params(),
            if study.model.frame == Knowledge::Unknown {
                " (base included)"
            } else {
                ""
            }
        ),
    );
    if !study.model.fix.is_empty() {
        put("fixed", format!("`{}`", study.model.fix.join(", ")));
    }
    put(
        "weights",
        format!(
            "w₁ = {} per m, w₂ = {} per rad (Eq. 5.4)",
            study.model.weights.position, study.model.weights.orientation
        ),
    );
    match &study.source {
        Source::Simulated(d) => {
            put(
                "instances",
                format!(
                    "per trial: true errors N(0, σ²) with σ = {} (m, rad) on every module parameter{}; {} {} \
                     measurements for identification and {} held-out validation poses, joint values uniform \
                     within the joint limits",
                    d.error_sigma,
                    if d.base_errors { " and the base" } else { "" },
                    d.poses,
                    d.kind.as_str(),
                    d.validation_poses
                ),
            );
            put(
                "noise",
                if d.kind == MeasurementKind::Pose {
                    format!(
                        "σ = {:e} m per measured coordinate, {:e} rad per rotation axis",
                        d.noise.position, d.noise.rotation
                    )
                } else {
                    format!("σ = {:e} m per measured coordinate", d.noise.position)
                },
            );
        }
        Source::Files(f) => {
            put(
                "data",
                format!(
                    "`{}`: {} {} measurements",
                    f.prepared.measured.name,
                    f.prepared.measured.measurements.len(),
                    f.prepared.measured.kind.as_str()
                ),
            );
            put(
                "validation",
                match &f.prepared.validation {
                    Some(v) => format!("`{}`: {} measurements", v.name, v.measurements.len()),
                    None => "none given: the identification data stand in (accuracy is not held-out)".into(),
                },
            );
            put(
                "truth",
                match &args.truth {
                    Some(t) => format!("`{t}`"),
                    None => "unknown: successes are judged against the best run on the instance".into(),
                },
            );
        }
    }
    put(
        "trials",
        format!(
            "{} (seed {}; trial t has seed SplitMix64-derived from ({}, t))",
            study.trials, study.seed, study.seed
        ),
    );
    let levels: Vec<String> = study
        .start_perturbation
        .iter()
        .map(|l| crate::report::markdown::level_title(*l))
        .collect();
    put("starts", levels.join("; "));
    if let Source::Simulated(d) = &study.source {
        let widest = study
            .start_perturbation
            .iter()
            .copied()
            .fold(d.error_sigma, f64::max);
        put(
            "study defaults",
            format!(
                "bounded back ends (`ga`, `qp`, `pso`, `ga-lm`'s GA phase): lower/upper = ±{} (5 × the largest of σ and \
                 the start levels, at least 0.005) unless set",
                (5.0 * widest).max(mrrcal_solvers::bounds::THESIS_BOUND)
            ),
        );
    }
    put("mrrcal", VERSION.to_string());
    if let Some((threads, seconds)) = machine {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        put(
            "machine",
            format!("{}, {cores} cores, {threads} threads", cpu_model()),
        );
        put("run time", format!("{seconds:.1} s"));
        put("date", crate::output::today()?);
    }
    put("reproduce", format!("`{}`", reproduce_command(args)));
    Ok(RunCard {
        title: study.name.clone(),
        description: study.description.clone(),
        rows,
    })
}

/// Run the comparison and write the report and the files beside it.
pub fn run(args: &CompareArgs) -> Result<(), CliError> {
    let study = resolve_study(args)?;
    let threads = match args.threads {
        Some(n) => count_in(n, "--threads", 1, MAX_THREADS)?,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let stem = args
        .out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| CliError::Output(format!("--out {}: not a file path", args.out.display())))?;
    let dir = report_dir(&args.out);
    // Inputs and the report are declared before the study runs, so that a report over
    // an input, or a directory that cannot be written, is refused before any work
    // (the directory is made when missing).
    let mut outputs = Outputs::new();
    for input in [
        &args.robot.robot,
        &args.robot.urdf,
        &args.data,
        &args.validation,
        &args.truth,
    ]
    .into_iter()
    .flatten()
    {
        outputs.input(input);
    }
    outputs.output(&args.out);
    outputs.check()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| CliError::Usage(format!("--threads {threads}: {e}")))?;
    let started = Instant::now();
    let (instances, comparison) = pool.install(|| -> Result<_, CliError> {
        let instances = trial::instances(&study)?;
        let jobs = study.start_perturbation.len() * instances.len() * study.solvers.len();
        let bar = ProgressBar::new(jobs as u64);
        if let Ok(style) = ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {elapsed} (eta {eta})") {
            bar.set_style(style);
        }
        let comparison = run_study(&study, &instances, SuccessRule::default(), &|| bar.inc(1));
        bar.finish_and_clear();
        Ok((instances, comparison))
    })?;
    let seconds = started.elapsed().as_secs_f64();
    let noise = study.noise();
    let identifiability = identifiability_of(
        &instances[0].problem,
        noise.position,
        noise.rotation,
        Some(&instances[0].validation),
    )
    .to_markdown();
    let card = run_card(
        &study,
        &instances,
        args,
        (!args.no_timing).then_some((threads, seconds)),
    )?;
    let report = Report {
        card: &card,
        comparison: &comparison,
        identifiability: Some(&identifiability),
        timing: !args.no_timing,
        stem: &stem,
        history: args.history,
    };
    outputs.add(&args.out, report.markdown());
    let side = report.side_files().map_err(CliError::Output)?;
    let names: Vec<String> = side.iter().map(|(n, _)| n.clone()).collect();
    for (name, contents) in side {
        outputs.add(dir.join(name), contents);
    }
    outputs.commit()?;
    crate::out!("{}", console_summary(&comparison));
    crate::outln!(
        "wrote {} and {} in {}/ ({} runs, {seconds:.1} s)",
        args.out.display(),
        names.join(", "),
        dir.display(),
        comparison.runs.len()
    );
    Ok(())
}

/// One line per level and solver: successes and aRT.
fn console_summary(c: &Comparison) -> String {
    let mut out = String::new();
    for (level, value) in c.levels.iter().enumerate() {
        out.push_str(&format!("{}:\n", crate::report::markdown::level_title(*value)));
        for (s, spec) in c.solvers.iter().enumerate() {
            let summary = c.summary(level, s);
            let failures: Vec<String> = Outcome::ALL
                .iter()
                .filter(|o| **o != Outcome::Success)
                .filter_map(|o| summary.outcomes.get(o).map(|n| format!("{} {n}", o.as_str())))
                .collect();
            out.push_str(&format!(
                "  {:<20} success {:>3}/{:<3} aRT {:>10}  {}\n",
                spec.label,
                summary.successes,
                summary.runs,
                if summary.art.is_finite() {
                    format!("{:.0}", summary.art)
                } else {
                    "∞".into()
                },
                failures.join(", ")
            ));
        }
    }
    out
}

/// The directory of the report `out`, where the files beside it go.
fn report_dir(out: &Path) -> PathBuf {
    match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}
