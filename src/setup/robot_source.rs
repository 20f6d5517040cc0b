//! Where a robot comes from: a built-in name, a robot TOML file, or a chain of a
//! URDF file imported in memory (`--urdf FILE --base LINK --tip LINK`).

use crate::error::CliError;
use crate::inputs::read_text;
use mrrcal_problems::builtin;
use mrrcal_problems::io::{robot_toml, InputError};
use mrrcal_problems::robot::Robot;
use mrrcal_problems::urdf;

/// A robot source, as every command that takes `--robot` accepts it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RobotSource {
    /// A built-in robot (`mrr1`, `mrr1-reconfigured`, `arm6`) or a robot TOML path.
    Named(String),
    /// The chain of a URDF file from `base` (default: the root link) to `tip`
    /// (default: the only leaf reached through movable joints).
    Urdf {
        /// The URDF file.
        file: String,
        /// The chain's first link.
        base: Option<String>,
        /// The chain's last link.
        tip: Option<String>,
    },
}

impl RobotSource {
    /// Load the robot.
    pub fn load(&self) -> Result<Robot, CliError> {
        Ok(self.load_with_notes()?.0)
    }

    /// Load the robot, with the notes of a URDF import (what was skipped, folded or
    /// chosen by default).
    pub fn load_with_notes(&self) -> Result<(Robot, Vec<String>), CliError> {
        match self {
            RobotSource::Named(name) => Ok((load_named(name)?, Vec::new())),
            RobotSource::Urdf { file, base, tip } => {
                let text = read_text(file)?;
                let imported = urdf::import(&text, file, base.as_deref(), tip.as_deref())?;
                Ok((imported.robot, imported.notes))
            }
        }
    }

    /// How reports name the source (`mrr1`, `robot.toml`, `arm.urdf (base → tool0)`).
    pub fn describe(&self) -> String {
        match self {
            RobotSource::Named(name) => name.clone(),
            RobotSource::Urdf { file, base, tip } => format!(
                "{file} ({} → {})",
                base.as_deref().unwrap_or("root link"),
                tip.as_deref().unwrap_or("only leaf")
            ),
        }
    }

    /// The command-line flags that name this source (`--robot mrr1`,
    /// `--urdf arm.urdf --base b --tip t`).
    pub fn flags(&self) -> String {
        match self {
            RobotSource::Named(name) => format!("--robot {name}"),
            RobotSource::Urdf { file, base, tip } => {
                let mut out = format!("--urdf {file}");
                for (flag, value) in [("base", base), ("tip", tip)] {
                    if let Some(v) = value {
                        out.push_str(&format!(" --{flag} {v}"));
                    }
                }
                out
            }
        }
    }

    /// The file the robot is read from, if any (outputs must not overwrite it).
    pub fn file(&self) -> Option<&str> {
        match self {
            RobotSource::Named(name) if builtin::by_name(name).is_some() => None,
            RobotSource::Named(path) => Some(path),
            RobotSource::Urdf { file, .. } => Some(file),
        }
    }
}

/// A robot by built-in name (`mrr1`, `mrr1-reconfigured`, `arm6`) or TOML path.
fn load_named(arg: &str) -> Result<Robot, CliError> {
    if let Some(robot) = builtin::by_name(arg) {
        return Ok(robot);
    }
    if !std::path::Path::new(arg).exists() {
        return Err(CliError::Input(InputError::file(
            arg,
            format!(
                "no such file, and not a built-in robot ({})",
                builtin::BUILTIN_ROBOTS.join(", ")
            ),
        )));
    }
    Ok(robot_toml::parse(&read_text(arg)?, arg)?)
}
