//! TEMPORARY STUB — being written.
use crate::error::CliError;
use clap::Args;

/// Arguments.
#[derive(Args, Debug)]
pub struct CompareArgs {}

/// Run.
pub fn run(_args: &CompareArgs) -> Result<(), CliError> {
    Err(CliError::Usage("not implemented yet".into()))
}
