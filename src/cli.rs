//! The command line (SPEC §4), parsed with clap. Every failure becomes one
//! `error:` line on stderr and exit status 2 (bad usage or input) or 3 (solver failed).

use crate::commands;
use crate::error::CliError;
use clap::{Args, Parser, Subcommand};

/// mrrcal: kinematic calibration of modular reconfigurable robots, and a bench that
/// compares optimizers on it.
#[derive(Parser, Debug)]
#[command(name = "mrrcal", version, about, max_term_width = 100)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Forward kinematics: tip pose at joint values, as JSON.
    Fk(commands::fk::FkArgs),
    /// Simulate a calibration dataset: DIR/data.csv, DIR/validation.csv, DIR/truth.toml.
    Simulate(commands::simulate::SimulateArgs),
    /// Identify the geometric errors from measurements and write the calibrated robot.
    Calibrate(commands::calibrate::CalibrateArgs),
    /// Identifiability of the parameters from a dataset: rank, singular values, κ, O1–O4, null space.
    Analyze(commands::analyze::AnalyzeArgs),
    /// Compare solvers on identical datasets and write a Markdown report with plots.
    Compare(commands::compare::CompareArgs),
    /// List the solvers with their options and defaults.
    Solvers(commands::solvers::SolversArgs),
    /// Convert a URDF chain into the six-parameter model.
    ImportUrdf(commands::urdf::ImportUrdfArgs),
    /// Write a (calibrated) robot as URDF.
    ExportUrdf(commands::urdf::ExportUrdfArgs),
    /// Write the joint zero offsets of a calibrated robot by joint name (YAML).
    ExportOffsets(commands::urdf::ExportOffsetsArgs),
}

/// Options shared by commands that build a calibration problem.
#[derive(Args, Debug, Clone)]
pub struct ModelArgs {
    /// Also identify six errors of the base (the measurement frame).
    #[arg(long)]
    pub base_errors: bool,
    /// Parameters to hold fixed, comma-separated: names (m2.dz, base.yaw) or patterns (m3.*, *.dz).
    #[arg(long, value_delimiter = ',')]
    pub fix: Vec<String>,
    /// Position weight w1 of the residual and fitness (Eq. 5.4), per metre.
    #[arg(long, default_value_t = 1.0)]
    pub w1: f64,
    /// Orientation weight w2 of the residual and fitness (Eq. 5.4), per radian.
    #[arg(long, default_value_t = 1.0)]
    pub w2: f64,
}

/// Parse the arguments and run; returns the exit status.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    match run(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Fk(args) => commands::fk::run(&args),
        Command::Simulate(args) => commands::simulate::run(&args),
        Command::Calibrate(args) => commands::calibrate::run(&args),
        Command::Analyze(args) => commands::analyze::run(&args),
        Command::Compare(args) => commands::compare::run(&args),
        Command::Solvers(args) => commands::solvers::run(&args),
        Command::ImportUrdf(args) => commands::urdf::import(&args),
        Command::ExportUrdf(args) => commands::urdf::export(&args),
        Command::ExportOffsets(args) => commands::urdf::export_offsets(&args),
    }
}
