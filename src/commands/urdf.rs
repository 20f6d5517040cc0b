//! `mrrcal import-urdf` and `mrrcal export-urdf`: a URDF chain as the six-parameter
//! model, and a (calibrated) robot as URDF. The conventions are those of
//! `mrrcal_problems::urdf`.

use crate::error::CliError;
use crate::inputs::read_text;
use crate::output::Outputs;
use crate::setup::RobotSource;
use clap::Args;
use mrrcal_problems::io::robot_toml;
use mrrcal_problems::urdf;
use std::path::PathBuf;

/// Arguments of `import-urdf`.
#[derive(Args, Debug)]
pub struct ImportUrdfArgs {
    /// The URDF file.
    pub urdf: String,
    /// Link the chain starts at (the base frame); default: the URDF's root link.
    #[arg(long, value_name = "LINK")]
    pub base: Option<String>,
    /// Link the chain ends at (the tip frame); default: the URDF's only leaf link.
    #[arg(long, value_name = "LINK")]
    pub tip: Option<String>,
    /// Robot TOML to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `export-urdf`.
#[derive(Args, Debug)]
pub struct ExportUrdfArgs {
    /// Robot: built-in name or TOML file (e.g. a calibrated robot).
    pub robot: String,
    /// URDF file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Import the chain from --base to --tip and write it as robot TOML.
pub fn import(args: &ImportUrdfArgs) -> Result<(), CliError> {
    let text = read_text(&args.urdf)?;
    let robot = urdf::import(&text, &args.urdf, args.base.as_deref(), args.tip.as_deref())?;
    let mut outputs = Outputs::new();
    outputs.add(&args.out, robot_toml::write(&robot));
    outputs.commit()?;
    let joints = robot.num_joint_variables();
    crate::outln!(
        "wrote {} ({} modules, {} joint variables q1..q{} in chain order)",
        args.out.display(),
        robot.modules.len(),
        joints,
        joints
    );
    Ok(())
}

/// Write a robot as URDF.
pub fn export(args: &ExportUrdfArgs) -> Result<(), CliError> {
    let robot = RobotSource::Named(args.robot.clone()).load()?;
    let mut outputs = Outputs::new();
    outputs.add(&args.out, urdf::export(&robot));
    outputs.commit()?;
    let note = if robot.reconfiguration.is_some() {
        " (joints in chain order, as the path matrix assembles them)"
    } else {
        ""
    };
    crate::outln!("wrote {}: base_link to tip{note}", args.out.display());
    Ok(())
}
