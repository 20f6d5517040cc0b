//! Sharding a study over processes or cluster nodes (docs/compare.md).
//!
//! The jobs of a study are its cases' (level, trial, solver) jobs, case after case in
//! grid order, each case's in [`crate::compare::jobs`] order, numbered 0, 1, … across
//! the study. Shard K of N (`--shard K/N`, 1 ≤ K ≤ N) runs the jobs whose number j
//! has j mod N = K − 1: a deterministic slice that needs nothing but K and N, and
//! spreads every case and solver over the shards.
//!
//! A shard file (`--out-runs FILE`) is CSV, one row per run: `case`, `level`,
//! `trial`, `solver` (indices), `label` (the solver entry, to catch shards of another
//! study), `error` (the back end's refusal, else empty) and `record`, the back end's
//! whole run record in RON (floats in shortest round-trip form, NaN and infinities
//! kept). Everything else a report shows is recomputed from the study: the instances
//! are seeded, and the accuracy, parameter error and judgement follow from the
//! record, so the merged report equals the unsharded one.

use crate::error::CliError;
use mrrcal_problems::io::InputError;
use mrrcal_solvers::record::RunRecord;

/// Most shards of `--shard K/N`.
pub const MAX_SHARDS: usize = 1_000_000;

/// Shard K of N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K, from 1.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl Shard {
    /// Read `K/N` (`--shard 3/16`).
    pub fn parse(text: &str) -> Result<Shard, CliError> {
        let bad = || {
            CliError::Usage(format!(
                "--shard: '{text}' is not K/N with 1 <= K <= N <= {MAX_SHARDS}"
            ))
        };
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if index == 0 || index > count || count > MAX_SHARDS {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// Whether job number `job` of the study is this shard's.
    pub fn takes(&self, job: usize) -> bool {
        job % self.count == self.index - 1
    }
}

/// Column names of a shard file.
pub const COLUMNS: &[&str] = &["case", "level", "trial", "solver", "label", "error", "record"];

/// One run of a shard file.
#[derive(Debug, Clone)]
pub struct ShardRun {
    /// Case index in the study's grid order.
    pub case: usize,
    /// Start-level index.
    pub level: usize,
    /// Trial index.
    pub trial: usize,
    /// Solver-entry index.
    pub solver: usize,
    /// Solver entry label.
    pub label: String,
    /// The back end's record, or its refusal.
    pub solved: Result<RunRecord, String>,
    /// Where the row is (`shard-3.csv: line 5`), for messages.
    pub place: String,
}

/// A run to write to a shard file: (case, level, trial, solver, label, the back end's
/// record or refusal).
pub type ShardRow<'a> = (
    usize,
    usize,
    usize,
    usize,
    &'a str,
    Result<&'a RunRecord, &'a str>,
);

/// The text of a shard file of `runs`.
pub fn write(runs: &[ShardRow]) -> Result<Vec<u8>, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(COLUMNS).map_err(|e| e.to_string())?;
    for (case, level, trial, solver, label, solved) in runs {
        let (error, record) = match solved {
            Ok(record) => (String::new(), ron::to_string(record).map_err(|e| e.to_string())?),
            Err(e) => (e.to_string(), String::new()),
        };
        w.write_record([
            case.to_string(),
            level.to_string(),
            trial.to_string(),
            solver.to_string(),
            label.to_string(),
            error,
            record,
        ])
        .map_err(|e| e.to_string())?;
    }
    w.into_inner().map_err(|e| e.to_string())
}

/// Read shard file `text`; `file` names it in messages.
pub fn read(text: &str, file: &str) -> Result<Vec<ShardRun>, InputError> {
    let mut reader = csv::ReaderBuilder::new().from_reader(text.as_bytes());
    let head: Vec<String> = reader
        .headers()
        .map_err(|e| InputError::at(file, 1, None, e.to_string()))?
        .iter()
        .map(String::from)
        .collect();
    if head != COLUMNS {
        return Err(InputError::at(
            file,
            1,
            None,
            format!(
                "not a shard file of `compare --out-runs` (columns {})",
                COLUMNS.join(",")
            ),
        ));
    }
    let mut out = Vec::new();
    for row in reader.records() {
        let row = row.map_err(|e| {
            let line = e.position().map_or(1, |p| p.line() as usize);
            InputError::at(file, line, None, e.to_string())
        })?;
        let line = row.position().map_or(1, |p| p.line() as usize);
        let index = |i: usize| -> Result<usize, InputError> {
            row[i].parse().map_err(|_| {
                InputError::at(
                    file,
                    line,
                    Some(COLUMNS[i]),
                    format!("'{}' is not an index", &row[i]),
                )
            })
        };
        let solved = if row[6].is_empty() {
            Err(row[5].to_string())
        } else {
            Ok(ron::from_str::<RunRecord>(&row[6])
                .map_err(|e| InputError::at(file, line, Some("record"), format!("not a run record: {e}")))?)
        };
        out.push(ShardRun {
            case: index(0)?,
            level: index(1)?,
            trial: index(2)?,
            solver: index(3)?,
            label: row[4].to_string(),
            solved,
            place: format!("{file}: line {line}"),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_jobs() {
        let shards: Vec<Shard> = (1..=4)
            .map(|k| Shard::parse(&format!("{k}/4")).unwrap())
            .collect();
        for job in 0..50 {
            assert_eq!(shards.iter().filter(|s| s.takes(job)).count(), 1);
        }
        for bad in ["0/4", "5/4", "4", "a/b", "1/0", ""] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }
}
