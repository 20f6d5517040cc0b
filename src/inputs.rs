//! Reading the command line's input files, with errors that name the file (robots
//! come through [`crate::setup::RobotSource`]).

use crate::error::CliError;
use mrrcal_problems::io::{measurements_csv, InputError};
use mrrcal_problems::measurement::Dataset;
use mrrcal_problems::robot::Robot;
use std::fs;

/// Read a whole file; a missing or unreadable file is an input error naming it.
pub fn read_text(path: &str) -> Result<String, CliError> {
    fs::read_to_string(path).map_err(|e| CliError::Input(InputError::file(path, format!("cannot read: {e}"))))
}

/// A measurement CSV for `robot`.
pub fn load_dataset(path: &str, robot: &Robot) -> Result<Dataset, CliError> {
    Ok(measurements_csv::parse(&read_text(path)?, path, robot)?)
}
