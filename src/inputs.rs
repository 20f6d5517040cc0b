//! Reading the command line's input files, with errors that name the file (robots
//! come through [`crate::setup::RobotSource`]).

use crate::error::CliError;
use indicatif::{ProgressBar, ProgressStyle};
use mrrcal_problems::io::measurements_csv::{self, ReadOptions, ReadResult};
use mrrcal_problems::io::InputError;
use mrrcal_problems::robot::Robot;
use std::fs;
use std::time::{Duration, Instant};

/// A read that has taken this long shows a progress bar (bytes) on a terminal's stderr.
pub const PROGRESS_AFTER: Duration = Duration::from_secs(1);

/// Read a whole file; a missing or unreadable file is an input error naming it, and
/// a byte that is not UTF-8 an error naming its line.
pub fn read_text(path: &str) -> Result<String, CliError> {
    let bytes =
        fs::read(path).map_err(|e| CliError::Input(InputError::file(path, format!("cannot read: {e}"))))?;
    match String::from_utf8(bytes) {
        Ok(text) => Ok(text),
        Err(e) => Err(CliError::Input(
            measurements_csv::decode(e.as_bytes(), path)
                .err()
                .unwrap_or_else(|| InputError::file(path, "not UTF-8 text")),
        )),
    }
}

/// A measurement CSV for `robot`, read with `options`, with the reader's notes and
/// the defaults it assumed.
///
/// A read that takes longer than [`PROGRESS_AFTER`] shows a progress bar of the bytes
/// read on stderr (drawn only when stderr is a terminal, cleared at the end).
pub fn load_dataset(path: &str, robot: &Robot, options: &ReadOptions) -> Result<ReadResult, CliError> {
    let text = read_text(path)?;
    let started = Instant::now();
    let mut bar: Option<ProgressBar> = None;
    let result = measurements_csv::read_with_progress(&text, path, robot, options, &mut |bytes| {
        if bar.is_none() && started.elapsed() >= PROGRESS_AFTER {
            bar = Some(reading_bar(path, text.len(), bytes, started.elapsed()));
        }
        if let Some(bar) = &bar {
            bar.set_position(bytes as u64);
        }
    });
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    Ok(result?)
}

/// The progress bar of a long read of `path` (`bytes` in all), `done` bytes read in
/// `elapsed` so far.
fn reading_bar(path: &str, bytes: usize, done: usize, elapsed: Duration) -> ProgressBar {
    let bar = ProgressBar::new(bytes as u64)
        .with_position(done as u64)
        .with_elapsed(elapsed);
    if let Ok(style) =
        ProgressStyle::with_template("reading {msg} {bar:40} {bytes}/{total_bytes}  {elapsed} (eta {eta})")
    {
        bar.set_style(style);
    }
    bar.set_message(path.to_string());
    bar
}
