//! `mrrcal compare`: run solvers on identical instances and write the report
//! (Markdown, SVG plots and per-run CSV beside it). See [`crate::compare`] for the
//! studies and measures, [`crate::report`] for the files.
//!
//! `--no-timing` leaves out everything that depends on the machine or the clock
//! (wall times, date, CPU, core and thread counts), so that the same command and
//! seed give byte-identical files on any thread count; without it the wall-time
//! columns and the machine are reported and the rest is still identical.

use crate::analysis::identifiability_of;
use crate::args::{ColumnArgs, Defaults, GravityArgs, ModelArgs, RobotArgs};
use crate::calibration_run::VERSION;
use crate::commands::{count_in, non_negative, parse_numbers, MAX_POSES, MAX_THREADS, MAX_TRIALS};
use crate::compare::metrics::{Outcome, SuccessRule};
use crate::compare::shard::{self, Shard};
use crate::compare::solvers::{parse_spec, resolve};
use crate::compare::study::{default_bounds, FileInstance, SimulationDesign, Source, Study, DEFAULT_SOLVERS};
use crate::compare::study_file::{self, StudyDefinition};
use crate::compare::{jobs, run_jobs, run_study, trial, Comparison, Job};
use crate::error::CliError;
use crate::inputs::read_text;
use crate::noise::assumed_noise;
use crate::output::Outputs;
use crate::report::{Report, RunCard};
use crate::setup::{prepare, Inputs, Knowledge, RobotSource};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_solvers::problem::Residuals;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Built-in study: mrr1, mrr1-position, mrr1-hard, mrr1-reconfigured, arm6 (the
    /// study files studies/NAME.toml, compiled in).
    #[arg(long, conflicts_with_all = ["study", "robot", "urdf", "data", "validation", "truth"])]
    pub problem: Option<String>,
    /// Study file (TOML, docs/compare.md): robots × kinds × poses × error σ × noise,
    /// trials, seed, solvers, options, model. Command-line options override it.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["robot", "urdf", "data", "validation", "truth"])]
    pub study: Option<String>,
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
    /// Trials (seeded instances); default: the study's (20), 1 for user files.
    #[arg(long)]
    pub trials: Option<usize>,
    /// Master seed: trial seeds, start perturbations and solver seeds derive from it
    /// (default: the study's, 1 for user files).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Worker threads (default: all cores). The numbers do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Start-perturbation levels, comma-separated σ (m, rad): x0 ~ N(0, σ²) per parameter; 0 = nominal.
    #[arg(long)]
    pub start_perturbation: Option<String>,
    /// Override the study's measurement kind: position | pose | three-point | distance | relative-pose.
    #[arg(long)]
    pub kind: Option<String>,
    /// Override the study's identification poses per trial.
    #[arg(long)]
    pub poses: Option<usize>,
    /// Override the study's position noise σ (m); for user files, the noise assumed by the
    /// identifiability analysis (default: --sigma-pos, else σ̂ estimated from the residuals of an lm fit).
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
    #[arg(long, required_unless_present = "shard")]
    pub out: Option<PathBuf>,
    /// Run only shard K of N of the study's jobs (K/N, e.g. 3/16) and write them to
    /// --out-runs, for `mrrcal report --runs` to merge (docs/compare.md).
    #[arg(long, value_name = "K/N", requires = "out_runs", conflicts_with = "out")]
    pub shard: Option<String>,
    /// The shard file of --shard (CSV, one run per row).
    #[arg(long, value_name = "FILE", requires = "shard")]
    pub out_runs: Option<PathBuf>,
    /// How the measurement files are read.
    #[command(flatten)]
    pub columns: ColumnArgs,
    /// The calibration model.
    #[command(flatten)]
    pub model: ModelArgs,
}

/// What `compare` runs: the cases of a study (one [`Study`] each), or the one
/// instance of user files.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The study's name.
    pub name: String,
    /// What the study is for.
    pub description: String,
    /// One study per case, in the study file's order.
    pub studies: Vec<Study>,
    /// Whether the reports also write every run's history.
    pub history: bool,
}

/// The plan of the command line, every option validated.
pub fn resolve_plan(args: &CompareArgs) -> Result<Plan, CliError> {
    let definition = definition(args)?;
    let studies = resolve_studies(args, definition.as_ref())?;
    let (name, description, history) = match definition {
        Some(d) => (d.name, d.description, d.history || args.history),
        None => (
            studies[0].name.clone(),
            studies[0].description.clone(),
            args.history,
        ),
    };
    Ok(Plan {
        name,
        description,
        studies,
        history,
    })
}

/// The studies of the command line (one per case of a study file, one for user
/// files), every option validated (no data file is read before the solver entries are
/// known to be valid).
fn resolve_studies(args: &CompareArgs, definition: Option<&StudyDefinition>) -> Result<Vec<Study>, CliError> {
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
                CliError::Usage(format!("--kind: '{k}' is not one of {}", MeasurementKind::NAMES))
            })
        })
        .transpose()?;
    let solver_list = |default: &[String]| args.solvers.clone().unwrap_or_else(|| default.to_vec());
    if let Some(definition) = definition {
        return cases(args, definition, kind, noise_pos, noise_rot, error_sigma, levels);
    }
    match &args.data {
        Some(data) => {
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
            let noise = assumed_noise(
                noise_pos.or(model.weights.sigma_position),
                noise_rot.or(model.weights.sigma_rotation),
                &prepared,
            )?;
            let truth = args
                .truth
                .as_deref()
                .map(|t| RobotSource::Named(t.to_string()).load())
                .transpose()?;
            Ok(vec![Study {
                // The report is titled by the dataset.
                name: data.clone(),
                case: String::new(),
                description: format!("user data `{data}` on robot `{}`", source.describe()),
                robot: prepared.nominal.clone(),
                source: Source::Files(Box::new(FileInstance {
                    prepared,
                    truth,
                    noise,
                })),
                model,
                trials: args.trials.unwrap_or(1),
                seed: args.seed.unwrap_or(1),
                start_perturbation: levels.unwrap_or_else(|| vec![0.0]),
                solvers,
            }])
        }
        None => Err(CliError::Usage(
            "give a study (--study FILE or --problem NAME) or user files (--robot R --data D.csv)".into(),
        )),
    }
}

/// The study definition of `--study FILE` or `--problem NAME`, if either was given.
fn definition(args: &CompareArgs) -> Result<Option<StudyDefinition>, CliError> {
    if let Some(file) = &args.study {
        let text = read_text(file)?;
        let dir = Path::new(file).parent().unwrap_or(Path::new(""));
        return Ok(Some(study_file::parse(&text, file, dir)?));
    }
    let Some(name) = &args.problem else {
        return Ok(None);
    };
    let text = study_file::builtin_text(name).ok_or_else(|| {
        CliError::Usage(format!(
            "--problem: unknown study '{name}' (built-in: {})",
            study_file::builtin_names().join(", ")
        ))
    })?;
    Ok(Some(study_file::parse(
        text,
        &format!("studies/{name}.toml"),
        Path::new(""),
    )?))
}

/// The model flags of the command line over the study file's: a flag given on the
/// command line wins.
fn merged_model(cli: &ModelArgs, file: &ModelArgs) -> ModelArgs {
    let pick = |c: &Vec<String>, f: &Vec<String>| if c.is_empty() { f.clone() } else { c.clone() };
    ModelArgs {
        model: cli.model.clone().or_else(|| file.model.clone()),
        frame: cli.frame.clone().or_else(|| file.frame.clone()),
        base_errors: cli.base_errors || file.base_errors,
        tool: cli.tool.clone().or_else(|| file.tool.clone()),
        fix: pick(&cli.fix, &file.fix),
        free: pick(&cli.free, &file.free),
        w1: cli.w1.or(file.w1),
        w2: cli.w2.or(file.w2),
        sigma_pos: cli.sigma_pos.clone().or_else(|| file.sigma_pos.clone()),
        sigma_rot: cli.sigma_rot.clone().or_else(|| file.sigma_rot.clone()),
        unseen: cli.unseen.clone().or_else(|| file.unseen.clone()),
        auto_fix: cli.auto_fix || file.auto_fix,
        three_point: cli.three_point.clone().or_else(|| file.three_point.clone()),
        loss: cli.loss.clone().or_else(|| file.loss.clone()),
        loss_scale: cli.loss_scale.or(file.loss_scale),
        compliance: cli.compliance || file.compliance,
        load: GravityArgs {
            payload: cli.load.payload.clone().or_else(|| file.load.payload.clone()),
            gravity: cli.load.gravity.clone().or_else(|| file.load.gravity.clone()),
        },
    }
}

/// The cases of study `def` (robots outermost, as [`StudyDefinition::cases`]), each a
/// [`Study`], with the command line's overrides: an override replaces its axis by
/// its one value.
fn cases(
    args: &CompareArgs,
    def: &StudyDefinition,
    kind: Option<MeasurementKind>,
    noise_pos: Option<f64>,
    noise_rot: Option<f64>,
    error_sigma: Option<f64>,
    levels: Option<Vec<f64>>,
) -> Result<Vec<Study>, CliError> {
    let mut def = def.clone();
    if let Some(kind) = kind {
        def.kinds = vec![kind];
    }
    if let Some(poses) = args.poses {
        def.poses = vec![poses];
    }
    if let Some(sigma) = error_sigma {
        def.error_sigma = vec![sigma];
    }
    for noise in &mut def.noise {
        noise.position = noise_pos.unwrap_or(noise.position);
        noise.rotation = noise_rot.unwrap_or(noise.rotation);
    }
    def.noise.dedup();
    let start_perturbation = levels.unwrap_or_else(|| def.start_perturbation.clone());
    // Built-in studies leave the unseen parameters free (lm steps in the visible
    // directions) unless the model says otherwise.
    let model = merged_model(&args.model, &def.model).spec(Defaults::STUDY)?;
    let solver_list = args.solvers.clone().unwrap_or_else(|| def.solvers.clone());
    // The file's options for back ends that --solvers left out do not apply.
    let backends: Vec<String> = solver_list
        .iter()
        .map(|spec| parse_spec(spec).map(|(name, _)| name))
        .collect::<Result<_, _>>()?;
    let options: Vec<String> = def
        .options
        .iter()
        .filter(|o| backends.iter().any(|b| o.starts_with(&format!("{b}."))))
        .chain(&args.options)
        .cloned()
        .collect();
    let mut robots = Vec::with_capacity(def.robots.len());
    for r in &def.robots {
        robots.push(r.source.load()?);
    }
    def.cases()
        .into_iter()
        .map(|case| {
            let design = SimulationDesign {
                kind: def.kinds[case.kind],
                poses: def.poses[case.poses],
                validation_poses: def.validation_poses,
                error_sigma: def.error_sigma[case.error_sigma],
                noise: def.noise[case.noise],
                base_errors: model.frame == Knowledge::Unknown,
            };
            let widest = start_perturbation
                .iter()
                .copied()
                .fold(design.error_sigma, f64::max);
            let solvers = resolve(&solver_list, &options, &default_bounds(widest))?;
            let label = def.case_label(&case);
            Ok(Study {
                name: if label.is_empty() {
                    def.name.clone()
                } else {
                    format!("{}-{label}", def.name)
                },
                case: label,
                description: def.description.clone(),
                robot: robots[case.robot].clone(),
                source: Source::Simulated(design),
                model: model.clone(),
                trials: args.trials.unwrap_or(def.trials),
                seed: args.seed.unwrap_or(def.seed),
                start_perturbation: start_perturbation.clone(),
                solvers,
            })
        })
        .collect()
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
        ("study", args.study.clone()),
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
        ("seed", args.seed.map(|s| s.to_string())),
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
        ("out", args.out.as_ref().map(|o| o.display().to_string())),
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
                if d.kind.has_orientation() {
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
                "noise",
                format!(
                    "{} (for the Cramér–Rao analysis and the Fisher-metric parameter error)",
                    f.noise.describe(f.prepared.measured.kind)
                ),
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

/// The report of one case and the files beside it, added to `outputs`: `out` and
/// `STEM-*` in `dir`. `machine` is (threads, seconds) with timing. Returns the names of
/// the files beside the report.
#[allow(clippy::too_many_arguments)]
pub fn write_case(
    outputs: &mut Outputs,
    args: &CompareArgs,
    study: &Study,
    instances: &[trial::Instance],
    comparison: &Comparison,
    machine: Option<(usize, f64)>,
    out: &Path,
    history: bool,
) -> Result<Vec<String>, CliError> {
    let stem = file_stem(out)?;
    let noise = study.noise();
    let identifiability = identifiability_of(
        &instances[0].problem,
        noise.position,
        noise.rotation,
        Some(&instances[0].validation),
    )
    .to_markdown();
    let card = run_card(study, instances, args, machine)?;
    let report = Report {
        card: &card,
        comparison,
        identifiability: Some(&identifiability),
        timing: machine.is_some(),
        stem: &stem,
        history,
    };
    outputs.add(out, report.markdown());
    let side = report.side_files().map_err(CliError::Output)?;
    let names: Vec<String> = side.iter().map(|(n, _)| n.clone()).collect();
    let dir = report_dir(out);
    for (name, contents) in side {
        outputs.add(dir.join(name), contents);
    }
    Ok(names)
}

/// The file-name stem of report `out` (`mrr1` for `reports/mrr1.md`).
fn file_stem(out: &Path) -> Result<String, CliError> {
    out.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| CliError::Output(format!("--out {}: not a file path", out.display())))
}

/// Where the report of case `study` of a plan goes: `out` itself for a one-case plan,
/// else `STEM-CASE.md` beside it (`out` then holds the index of the cases).
pub fn case_report_path(out: &Path, plan: &Plan, study: &Study) -> Result<PathBuf, CliError> {
    if plan.studies.len() == 1 {
        return Ok(out.to_path_buf());
    }
    Ok(report_dir(out).join(format!("{}-{}.md", file_stem(out)?, study.case)))
}

/// Write the reports of every case of `plan` (and the index of a several-case plan)
/// and print the console summary; `results` are each case's instances, comparison
/// and run seconds, in plan order.
pub fn write_reports(
    mut outputs: Outputs,
    args: &CompareArgs,
    plan: &Plan,
    results: &[(Vec<trial::Instance>, Comparison, f64)],
    threads: usize,
) -> Result<(), CliError> {
    let report = report_path(args)?;
    let mut written = Vec::new();
    let mut index = Vec::new();
    for (study, (instances, comparison, seconds)) in plan.studies.iter().zip(results) {
        let out = case_report_path(report, plan, study)?;
        let machine = (!args.no_timing).then_some((threads, *seconds));
        let names = write_case(
            &mut outputs,
            args,
            study,
            instances,
            comparison,
            machine,
            &out,
            plan.history,
        )?;
        written.push((out.clone(), names, comparison.runs.len(), *seconds));
        let file = out
            .file_name()
            .map_or_else(String::new, |f| f.to_string_lossy().into_owned());
        index.push((study.name.clone(), file, comparison));
    }
    if plan.studies.len() > 1 {
        outputs.add(
            report,
            crate::report::markdown::study_index(
                &plan.name,
                &plan.description,
                &index,
                &reproduce_command(args),
            ),
        );
    }
    outputs.commit()?;
    for ((study, (_, comparison, _)), (out, names, runs, seconds)) in
        plan.studies.iter().zip(results).zip(written)
    {
        if plan.studies.len() > 1 {
            crate::outln!("{}:", study.name);
        }
        crate::out!("{}", console_summary(comparison));
        crate::outln!(
            "wrote {} and {} in {}/ ({runs} runs, {seconds:.1} s)",
            out.display(),
            names.join(", "),
            report_dir(&out).display(),
        );
    }
    if plan.studies.len() > 1 {
        crate::outln!("wrote {} (the index of the cases)", report.display());
    }
    Ok(())
}

/// The thread count of `--threads` (default: all cores).
fn thread_count(args: &CompareArgs) -> Result<usize, CliError> {
    match args.threads {
        Some(n) => count_in(n, "--threads", 1, MAX_THREADS),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

/// `--out` (required unless `--shard`, which clap checks).
fn report_path(args: &CompareArgs) -> Result<&Path, CliError> {
    args.out
        .as_deref()
        .ok_or_else(|| CliError::Usage("give the report: --out FILE.md".into()))
}

/// The inputs of the command line, declared to `outputs` (no output may overwrite one).
pub fn declare_inputs(outputs: &mut Outputs, args: &CompareArgs) {
    for input in [
        &args.study,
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
}

/// A progress bar of `jobs` runs on stderr.
fn progress_bar(jobs: usize) -> ProgressBar {
    let bar = ProgressBar::new(jobs as u64);
    if let Ok(style) = ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {elapsed} (eta {eta})") {
        bar.set_style(style);
    }
    bar
}

/// Run the comparison and write the report and the files beside it (with `--shard`,
/// the shard's runs only).
pub fn run(args: &CompareArgs) -> Result<(), CliError> {
    let plan = resolve_plan(args)?;
    let threads = thread_count(args)?;
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
    // Inputs and the outputs are declared before the study runs, so that a report over
    // an input, or a directory that cannot be written, is refused before any work
    // (the directory is made when missing).
    let mut outputs = Outputs::new();
    declare_inputs(&mut outputs, args);
    match (&shard, &args.out_runs) {
        (Some(_), Some(runs)) => {
            outputs.output(runs);
        }
        _ => {
            let out = report_path(args)?;
            file_stem(out)?;
            outputs.output(out);
        }
    }
    outputs.check()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| CliError::Usage(format!("--threads {threads}: {e}")))?;
    if let (Some(shard), Some(file)) = (shard, &args.out_runs) {
        return pool.install(|| run_shard(outputs, &plan, shard, file));
    }
    let results = pool.install(|| -> Result<Vec<_>, CliError> {
        let mut results = Vec::with_capacity(plan.studies.len());
        for study in &plan.studies {
            let started = Instant::now();
            let instances = trial::instances(study)?;
            let bar = progress_bar(jobs(study, instances.len()).len());
            let comparison = run_study(study, &instances, SuccessRule::default(), &|| bar.inc(1));
            bar.finish_and_clear();
            results.push((instances, comparison, started.elapsed().as_secs_f64()));
        }
        Ok(results)
    })?;
    write_reports(outputs, args, &plan, &results, threads)
}

/// Run shard `shard` of `plan`'s jobs ([`crate::compare::shard`]) and write them to `file`.
fn run_shard(mut outputs: Outputs, plan: &Plan, shard: Shard, file: &Path) -> Result<(), CliError> {
    let started = Instant::now();
    let mut numbered = 0;
    let mut cases = Vec::with_capacity(plan.studies.len());
    for study in &plan.studies {
        let instances = trial::instances(study)?;
        let all = jobs(study, instances.len());
        let mine: Vec<Job> = all
            .iter()
            .enumerate()
            .filter(|(j, _)| shard.takes(numbered + j))
            .map(|(_, job)| *job)
            .collect();
        numbered += all.len();
        cases.push((instances, mine));
    }
    let bar = progress_bar(cases.iter().map(|(_, mine)| mine.len()).sum());
    let mut rows = Vec::new();
    for (case, (study, (instances, mine))) in plan.studies.iter().zip(&cases).enumerate() {
        for run in run_jobs(study, instances, mine, &|| bar.inc(1)) {
            let label = study.solvers[run.solver].label.clone();
            rows.push((case, run, label));
        }
    }
    bar.finish_and_clear();
    let table: Vec<_> = rows
        .iter()
        .map(|(case, r, label)| {
            let solved = match (&r.run, &r.error) {
                (Some(run), _) => Ok(&run.record),
                (None, e) => Err(e.as_deref().unwrap_or("")),
            };
            (*case, r.level, r.trial, r.solver, label.as_str(), solved)
        })
        .collect();
    outputs.add(file, shard::write(&table).map_err(CliError::Output)?);
    outputs.commit()?;
    crate::outln!(
        "wrote {} (shard {}/{}: {} of {numbered} runs, {:.1} s)",
        file.display(),
        shard.index,
        shard.count,
        rows.len(),
        started.elapsed().as_secs_f64()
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
