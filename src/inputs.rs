//! Reading the command line's input files, with errors that name the file (robots
//! come through [`crate::setup::RobotSource`]).

use crate::error::CliError;
use mrrcal_problems::io::measurements_csv::{self, ReadOptions, ReadResult};
use mrrcal_problems::io::InputError;
use mrrcal_problems::robot::Robot;
use std::fs;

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
pub fn load_dataset(path: &str, robot: &Robot, options: &ReadOptions) -> Result<ReadResult, CliError> {
    Ok(measurements_csv::read(&read_text(path)?, path, robot, options)?)
}
