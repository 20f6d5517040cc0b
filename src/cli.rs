//! The command line (docs/cli.md), parsed with clap. Every failure becomes one
//! `error:` line on stderr and exit status 2 (bad usage or input) or 3 (solver failed).

use crate::commands;
use crate::error::CliError;
use crate::output::escape_controls;
use clap::{Parser, Subcommand};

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
    /// Choose the postures to measure (optimal design) and predict the accuracy per pose count.
    Design(commands::design::DesignArgs),
    /// The accuracy of an existing model on new measurements (frame registered again).
    Evaluate(commands::evaluate::EvaluateArgs),
    /// Compare solvers on identical datasets and write a Markdown report with plots.
    Compare(commands::compare::CompareArgs),
    /// Merge the shard files of `compare --shard` into the study's report.
    Report(commands::report::ReportArgs),
    /// List the solvers with their options and defaults.
    Solvers(commands::solvers::SolversArgs),
    /// Print a robot (built-in, TOML or URDF chain) as robot TOML.
    Show(commands::show::ShowArgs),
    /// Convert a URDF chain into the six-parameter model.
    ImportUrdf(commands::urdf::ImportUrdfArgs),
    /// Write a (calibrated) robot as URDF.
    ExportUrdf(commands::urdf::ExportUrdfArgs),
    /// Write the joint zero offsets of a calibrated robot by joint name (YAML).
    ExportOffsets(commands::urdf::ExportOffsetsArgs),
}

/// Parse the arguments and run; returns the exit status. Every failure is one
/// `error:` line on stderr (control characters escaped), an argument error at most
/// one `hint:` line more; `--help` and `--version` go to stdout with status 0.
pub fn main() -> i32 {
    if std::env::args_os().len() <= 1 {
        eprintln!("error: no command given; usage: mrrcal <COMMAND> [OPTIONS]");
        eprintln!("hint: 'mrrcal --help' lists the commands, 'mrrcal COMMAND --help' their options");
        return 2;
    }
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            let _ = e.print();
            return 0;
        }
        Err(e) => {
            let (error, hint) = one_line(&e.render().to_string());
            eprintln!("{error}");
            if let Some(hint) = hint {
                eprintln!("{hint}");
            }
            return 2;
        }
    };
    match run(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {}", escape_controls(&e.to_string()));
            e.exit_code()
        }
    }
}

/// clap's rendered error (an `error:` line, indented details, tips, a usage block and
/// "For more information, try '--help'.") as one `error:` line — the details joined
/// to it — and one `hint:` line: the first tip, else the pointer to `--help`.
fn one_line(rendered: &str) -> (String, Option<String>) {
    let mut lines = rendered.lines().map(str::trim).filter(|l| !l.is_empty());
    let first = lines.next().unwrap_or("error: bad arguments");
    let mut details = Vec::new();
    let mut tip = None;
    let mut more = None;
    let mut in_usage = false;
    for line in lines {
        if let Some(t) = line.strip_prefix("tip:") {
            tip = tip.or(Some(t.trim().to_string()));
        } else if line.starts_with("For more information") {
            more = Some(line.to_string());
        } else if line.starts_with("Usage:") {
            in_usage = true;
        } else if !in_usage {
            details.push(line);
        }
    }
    let mut error = escape_controls(first);
    if !error.starts_with("error:") {
        error = format!("error: {error}");
    }
    if !details.is_empty() {
        let joint = if error.ends_with(':') { " " } else { ": " };
        error = format!("{error}{joint}{}", escape_controls(&details.join(", ")));
    }
    let hint = tip.or(more).map(|h| {
        let mut chars = h.chars();
        let h: String = chars
            .next()
            .map(|c| c.to_lowercase().chain(chars).collect())
            .unwrap_or_default();
        format!("hint: {}", escape_controls(&h))
    });
    (error, hint)
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Fk(args) => commands::fk::run(&args),
        Command::Simulate(args) => commands::simulate::run(&args),
        Command::Calibrate(args) => commands::calibrate::run(&args),
        Command::Analyze(args) => commands::analyze::run(&args),
        Command::Design(args) => commands::design::run(&args),
        Command::Evaluate(args) => commands::evaluate::run(&args),
        Command::Compare(args) => commands::compare::run(&args),
        Command::Report(args) => commands::report::run(&args),
        Command::Solvers(args) => commands::solvers::run(&args),
        Command::Show(args) => commands::show::run(&args),
        Command::ImportUrdf(args) => commands::urdf::import(&args),
        Command::ExportUrdf(args) => commands::urdf::export(&args),
        Command::ExportOffsets(args) => commands::urdf::export_offsets(&args),
    }
}
