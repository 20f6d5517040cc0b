//! Loading the command line's inputs: robots (built-in names or TOML files) and
//! measurement files, with errors that name the file.

use crate::error::CliError;
use mrrcal_problems::builtin;
use mrrcal_problems::io::{measurements_csv, robot_toml, InputError};
use mrrcal_problems::measurement::Dataset;
use mrrcal_problems::robot::Robot;
use std::fs;

/// Read a whole file; a missing or unreadable file is an input error naming it.
pub fn read_text(path: &str) -> Result<String, CliError> {
    fs::read_to_string(path).map_err(|e| CliError::Input(InputError::file(path, format!("cannot read: {e}"))))
}

/// A robot by built-in name (`mrr1`, `mrr1-reconfigured`, `arm6`) or TOML path.
pub fn load_robot(arg: &str) -> Result<Robot, CliError> {
    if let Some(robot) = builtin::by_name(arg) {
        return Ok(robot);
    }
    if !std::path::Path::new(arg).exists() {
        return Err(CliError::Input(InputError::file(
            arg,
            format!(
                "no such file, and not a built-in robot ({})",
                builtin::BUILTIN_ROBOTS.join(", ")
            ),
        )));
    }
    Ok(robot_toml::parse(&read_text(arg)?, arg)?)
}

/// A measurement CSV for `robot`.
pub fn load_dataset(path: &str, robot: &Robot) -> Result<Dataset, CliError> {
    Ok(measurements_csv::parse(&read_text(path)?, path, robot)?)
}

/// Identification data and, when given, validation data of the same kind for `robot`.
pub fn load_data_and_validation(
    data: &str,
    validation: Option<&str>,
    robot: &Robot,
) -> Result<(Dataset, Option<Dataset>), CliError> {
    let data = load_dataset(data, robot)?;
    let validation = validation.map(|v| load_dataset(v, robot)).transpose()?;
    if let Some(v) = &validation {
        if v.kind != data.kind {
            return Err(CliError::Usage(format!(
                "--validation {} holds {} measurements, --data holds {}",
                v.name,
                v.kind.as_str(),
                data.kind.as_str()
            )));
        }
    }
    Ok((data, validation))
}
