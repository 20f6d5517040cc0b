//! One module per command.

pub mod analyze;
pub mod calibrate;
pub mod compare;
pub mod design;
pub mod evaluate;
pub mod fk;
pub mod report;
pub mod show;
pub mod simulate;
pub mod solvers;
pub mod urdf;

use crate::error::CliError;

/// Most poses `simulate` and `compare` generate per dataset (a million rows of CSV is
/// about 150 MB; more is a typo, not a calibration).
pub const MAX_POSES: usize = 1_000_000;
/// Most trials of `compare` (10 000 MRR-1 trials of every solver take about an hour).
pub const MAX_TRIALS: usize = 10_000;
/// Most worker threads of `compare`.
pub const MAX_THREADS: usize = 1024;

/// A count given to option `option`, checked to lie in [min, max].
pub fn count_in(value: usize, option: &str, min: usize, max: usize) -> Result<usize, CliError> {
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(CliError::Usage(format!(
            "{option}: {value} is not a whole number in [{min}, {max}]"
        )))
    }
}

/// A value given to option `option`, checked to be finite and ≥ 0.
pub fn non_negative(value: f64, option: &str) -> Result<f64, CliError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(CliError::Usage(format!(
            "{option}: {value} must be a finite number >= 0"
        )))
    }
}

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
