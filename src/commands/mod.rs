//! One module per command.

pub mod analyze;
pub mod calibrate;
pub mod compare;
pub mod fk;
pub mod simulate;
pub mod solvers;
pub mod urdf;

use crate::error::CliError;

/// Parse a comma-separated list of numbers given to option `option`.
pub fn parse_numbers(text: &str, option: &str) -> Result<Vec<f64>, CliError> {
    text.split(',')
        .map(|s| {
            let s = s.trim();
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(CliError::Usage(format!("{option}: '{s}' is not a finite number"))),
            }
        })
        .collect()
}
