//! `mrrcal report`: the report of a study from the shard files of `compare --shard`
//! (docs/compare.md). The study is resolved from the same options as `compare`'s,
//! its instances drawn again from the seed, every shard run rebuilt from its record
//! ([`crate::compare::trial::rebuild`]) and judged as `compare` judges, so the report
//! equals the unsharded one (with `--no-timing`, byte for byte).

use crate::commands::compare::{declare_inputs, resolve_plan, write_reports, CompareArgs};
use crate::compare::metrics::SuccessRule;
use crate::compare::shard::{self, ShardRun};
use crate::compare::{assemble, jobs, trial};
use crate::error::CliError;
use crate::inputs::read_text;
use crate::output::Outputs;
use clap::Args;
use std::collections::HashMap;

/// Arguments of `report`.
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// Shard files of `compare --shard K/N --out-runs FILE`: paths or quoted glob
    /// patterns ('shard-*.csv'), repeatable or comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    pub runs: Vec<String>,
    /// The study, as given to `compare --shard` (the same options).
    #[command(flatten)]
    pub compare: CompareArgs,
}

/// The shard files of `--runs`, patterns expanded, sorted, each once.
fn shard_files(patterns: &[String]) -> Result<Vec<String>, CliError> {
    let mut files = Vec::new();
    for pattern in patterns {
        let matched: Vec<String> = glob::glob(pattern)
            .map_err(|e| CliError::Usage(format!("--runs: '{pattern}': {e}")))?
            .filter_map(Result::ok)
            .map(|p| p.display().to_string())
            .collect();
        if matched.is_empty() {
            return Err(CliError::Usage(format!("--runs: no file matches '{pattern}'")));
        }
        files.extend(matched);
    }
    files.sort();
    files.dedup();
    Ok(files)
}

/// Merge the shards and write the report.
pub fn run(args: &ReportArgs) -> Result<(), CliError> {
    let c = &args.compare;
    if c.shard.is_some() {
        return Err(CliError::Usage(
            "report merges shards: --shard belongs to compare".into(),
        ));
    }
    let plan = resolve_plan(c)?;
    let files = shard_files(&args.runs)?;
    let mut outputs = Outputs::new();
    declare_inputs(&mut outputs, c);
    for f in &files {
        outputs.input(f);
    }
    let out = c
        .out
        .as_deref()
        .ok_or_else(|| CliError::Usage("give the report: --out FILE.md".into()))?;
    outputs.output(out);
    outputs.check()?;
    let mut found: HashMap<(usize, usize, usize, usize), ShardRun> = HashMap::new();
    for f in &files {
        for run in shard::read(&read_text(f)?, f)? {
            let key = (run.case, run.level, run.trial, run.solver);
            let label = plan
                .studies
                .get(run.case)
                .and_then(|s| s.solvers.get(run.solver))
                .map(|s| s.label.as_str());
            if label != Some(run.label.as_str()) {
                return Err(CliError::Usage(format!(
                    "{}: run of solver '{}' (case {}, solver {}) is not of this study: shards of another study or options?",
                    run.place, run.label, run.case, run.solver
                )));
            }
            if let Some(first) = found.get(&key) {
                return Err(CliError::Usage(format!(
                    "{}: the same run as {} (a shard given twice?)",
                    run.place, first.place
                )));
            }
            found.insert(key, run);
        }
    }
    let mut results = Vec::with_capacity(plan.studies.len());
    for (case, study) in plan.studies.iter().enumerate() {
        let instances = trial::instances(study)?;
        let mut runs = Vec::new();
        let mut seconds = 0.0;
        for (level, t, s) in jobs(study, instances.len()) {
            let run = found.remove(&(case, level, t, s)).ok_or_else(|| {
                CliError::Usage(format!(
                    "--runs: no run of {} level {} trial {} solver '{}' in {}: a shard is missing",
                    study.name,
                    level + 1,
                    t + 1,
                    study.solvers[s].label,
                    files.join(", ")
                ))
            })?;
            seconds += run.solved.as_ref().map_or(0.0, |r| r.solve_seconds);
            runs.push(trial::rebuild(study, &instances[t], level, s, run.solved));
        }
        let comparison = assemble(study, &instances, runs, SuccessRule::default());
        results.push((instances, comparison, seconds));
    }
    if let Some(extra) = found.values().next() {
        return Err(CliError::Usage(format!(
            "{}: a run the study does not have (trial {} of {})",
            extra.place,
            extra.trial + 1,
            plan.studies.get(extra.case).map_or(0, |s| s.trials)
        )));
    }
    write_reports(outputs, c, &plan, &results, 1)
}
