//! TEMPORARY STUB — being written.
use crate::error::CliError;
use clap::Args;

/// Arguments.
#[derive(Args, Debug)]
pub struct AnalyzeArgs {}

/// Run.
pub fn run(_args: &AnalyzeArgs) -> Result<(), CliError> {
    Err(CliError::Usage("not implemented yet".into()))
}
