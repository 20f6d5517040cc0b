//! `mrrcal show --robot R` (or `--urdf FILE --base LINK --tip LINK`): the robot as
//! robot TOML on stdout, to start an own robot from a built-in one or to see what a
//! URDF import made.

use crate::args::RobotArgs;
use crate::error::CliError;
use clap::Args;
use mrrcal_problems::io::robot_toml;

/// Arguments of `show`.
#[derive(Args, Debug)]
pub struct ShowArgs {
    /// The robot.
    #[command(flatten)]
    pub robot: RobotArgs,
}

/// Print the robot as TOML.
pub fn run(args: &ShowArgs) -> Result<(), CliError> {
    let robot = args.robot.source()?.load()?;
    crate::out!("{}", robot_toml::write(&robot));
    Ok(())
}
