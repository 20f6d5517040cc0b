//! `mrrcal solvers`: the back ends, one line each, with their options and defaults.

use crate::error::CliError;
use clap::Args;
use mrrcal_solvers::{bounds, registry};

/// Arguments of `solvers`.
#[derive(Args, Debug)]
pub struct SolversArgs {
    /// Print as JSON instead.
    #[arg(long)]
    pub json: bool,
}

/// List the solvers.
pub fn run(args: &SolversArgs) -> Result<(), CliError> {
    let all = registry::describe();
    if args.json {
        crate::outln!("{}", serde_json::to_string_pretty(&all).unwrap_or_default());
        return Ok(());
    }
    for solver in &all {
        let options: Vec<String> = solver
            .options
            .iter()
            .map(|o| format!("{}={}", o.name, o.default))
            .collect();
        crate::outln!("{:<12} {}  [{}]", solver.name, solver.summary, options.join(" "));
    }
    let boxes: Vec<String> = bounds::DEFAULT_HALF_WIDTHS
        .iter()
        .map(|(group, w)| format!("{group} ±{w}"))
        .chain(
            bounds::DEFAULT_ONE_SIDED_WIDTHS
                .iter()
                .map(|(group, w)| format!("{group} [0, {w}]")),
        )
        .collect();
    crate::outln!(
        "default box of the bounded back ends, around the start per parameter group: {} (others ±{})",
        boxes.join(", "),
        bounds::DEFAULT_HALF_WIDTH
    );
    Ok(())
}
