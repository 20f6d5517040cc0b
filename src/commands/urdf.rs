//! TEMPORARY STUB — being written.
use crate::error::CliError;
use clap::Args;

/// Arguments.
#[derive(Args, Debug)]
pub struct ImportUrdfArgs {}
/// Arguments.
#[derive(Args, Debug)]
pub struct ExportUrdfArgs {}

/// Run.
pub fn import(_args: &ImportUrdfArgs) -> Result<(), CliError> {
    Err(CliError::Usage("not implemented yet".into()))
}
/// Run.
pub fn export(_args: &ExportUrdfArgs) -> Result<(), CliError> {
    Err(CliError::Usage("not implemented yet".into()))
}
