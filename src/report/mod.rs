//! The reports. The calibration report of `calibrate --report` is [`calibration`];
//! the rest of this module is the comparison report: Markdown rendered from the run records ([`markdown`]),
//! convergence and ECDF plots as SVG ([`plots`]), the per-run data as CSV
//! ([`runs_csv`]) and, on request, every run's history as CSV ([`history_csv`]), all
//! beside the report and linked from it.
//!
//! Nothing in a report depends on the machine or the clock unless `timing` is on:
//! with it off, the same study and seed give byte-identical files whatever the
//! thread count (the wall times, the date and the machine description are the only
//! things left out).

pub mod calibration;
pub mod console;
pub mod history_csv;
pub mod markdown;
pub mod plots;
pub mod residuals;
pub mod runs_csv;

use crate::compare::Comparison;

/// The run card's facts, in display order, as (name, value) rows of Markdown text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunCard {
    /// Report title (the study's name).
    pub title: String,
    /// One sentence on the study.
    pub description: String,
    /// The rows.
    pub rows: Vec<(String, String)>,
}

/// A report to render.
#[derive(Debug, Clone, Copy)]
pub struct Report<'a> {
    /// The run card.
    pub card: &'a RunCard,
    /// The comparison.
    pub comparison: &'a Comparison,
    /// Identifiability analysis of trial 0, as Markdown.
    pub identifiability: Option<&'a str>,
    /// Whether wall-clock times appear (columns, CSV).
    pub timing: bool,
    /// File-name stem of the files beside the report (`mrr1` for `mrr1.md`).
    pub stem: &'a str,
    /// Whether every run's history is written too.
    pub history: bool,
}

/// The names of the files beside the report.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportFiles {
    /// Convergence plot per start level.
    pub convergence: Vec<String>,
    /// ECDF plot per start level.
    pub ecdf: Vec<String>,
    /// Wall-time ECDF plot per start level, with timing (none without).
    pub time_ecdf: Vec<String>,
    /// Per-run CSV.
    pub runs: String,
    /// Per-iteration CSV, when asked for.
    pub history: Option<String>,
}

impl Report<'_> {
    /// File names: `STEM-convergence.svg`, `STEM-ecdf.svg`, with timing
    /// `STEM-time-ecdf.svg` (each with `-K` for level K when there are several start
    /// levels), `STEM-runs.csv` and, with `history`, `STEM-history.csv`. A plot of more
    /// than [`plots::MAX_SERIES`] solver entries has its panels in the one file.
    pub fn file_names(&self) -> ReportFiles {
        let levels = self.comparison.levels.len();
        let name = |kind: &str, level: usize| {
            if levels == 1 {
                format!("{}-{kind}.svg", self.stem)
            } else {
                format!("{}-{kind}-{}.svg", self.stem, level + 1)
            }
        };
        ReportFiles {
            convergence: (0..levels).map(|l| name("convergence", l)).collect(),
            ecdf: (0..levels).map(|l| name("ecdf", l)).collect(),
            time_ecdf: if self.timing {
                (0..levels).map(|l| name("time-ecdf", l)).collect()
            } else {
                Vec::new()
            },
            runs: format!("{}-runs.csv", self.stem),
            history: self.history.then(|| format!("{}-history.csv", self.stem)),
        }
    }

    /// The Markdown report.
    pub fn markdown(&self) -> String {
        markdown::render(self, &self.file_names())
    }

    /// The files beside the report: (file name, contents).
    pub fn side_files(&self) -> Result<Vec<(String, Vec<u8>)>, String> {
        let names = self.file_names();
        let mut out = Vec::new();
        for level in 0..self.comparison.levels.len() {
            out.push((
                names.convergence[level].clone(),
                plots::convergence(self.comparison, level, &self.card.title)?.into_bytes(),
            ));
            out.push((
                names.ecdf[level].clone(),
                plots::ecdf(self.comparison, level, &self.card.title)?.into_bytes(),
            ));
            if let Some(name) = names.time_ecdf.get(level) {
                out.push((
                    name.clone(),
                    plots::time_ecdf(self.comparison, level, &self.card.title)?.into_bytes(),
                ));
            }
        }
        out.push((names.runs.clone(), runs_csv::write(self.comparison, self.timing)?));
        if let Some(name) = names.history {
            out.push((name, history_csv::write(self.comparison)?));
        }
        Ok(out)
    }
}
