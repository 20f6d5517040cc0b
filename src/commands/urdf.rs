//! `mrrcal import-urdf`, `mrrcal export-urdf` and `mrrcal export-offsets`: a URDF chain
//! as the six-parameter model, a (calibrated) robot as URDF (standalone, or the
//! original file with its chain's origins patched), and joint zero offsets by joint
//! name. The conventions are those of `mrrcal_problems::urdf` (docs/urdf.md).

use crate::error::CliError;
use crate::inputs::read_text;
use crate::output::Outputs;
use crate::setup::RobotSource;
use clap::Args;
use mrrcal_problems::io::robot_toml;
use mrrcal_problems::joint::VariableKind;
use mrrcal_problems::params::ParameterSpace;
use mrrcal_problems::robot::Robot;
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
    /// Link the chain ends at (the tip frame); default: the only leaf link reached through movable joints.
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
    /// The URDF the robot was imported from: write it with only the chain's origins changed.
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<String>,
    /// With --urdf: the chain's base link (default: the first module's parent link).
    #[arg(long, value_name = "LINK", requires = "urdf")]
    pub base: Option<String>,
    /// With --urdf: the chain's tip link (default: the tool module's child link).
    #[arg(long, value_name = "LINK", requires = "urdf")]
    pub tip: Option<String>,
    /// Compose the measured transform "measurement frame → base link" (calibration.frame) before the base.
    #[arg(long)]
    pub include_frame: bool,
    /// URDF file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `export-offsets`.
#[derive(Args, Debug)]
pub struct ExportOffsetsArgs {
    /// Calibrated robot TOML.
    pub robot: String,
    /// YAML file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// A limit for the table: degrees for angles, metres for slides.
fn show_limit(v: f64, kind: VariableKind) -> String {
    match kind {
        VariableKind::Angle => format!("{:.6}", v.to_degrees())
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string(),
        VariableKind::Length => format!("{v}"),
    }
}

/// Import the chain from --base to --tip, write it as robot TOML and print its table.
pub fn import(args: &ImportUrdfArgs) -> Result<(), CliError> {
    let text = read_text(&args.urdf)?;
    let imported = urdf::import(&text, &args.urdf, args.base.as_deref(), args.tip.as_deref())?;
    let robot = &imported.robot;
    let mut outputs = Outputs::new();
    outputs.add(&args.out, robot_toml::write(robot));
    outputs.commit()?;
    let joints = robot.num_joint_variables();
    crate::outln!(
        "wrote {} ({} modules, {} joint variables q1..q{} in chain order)",
        args.out.display(),
        robot.modules.len(),
        joints,
        joints
    );
    let offsets = robot.joint_offsets();
    crate::outln!(
        "module  q    URDF joint                type        limits                      folded fixed joints"
    );
    for (k, m) in robot.modules.iter().enumerate() {
        let kinds = m.joint.variables();
        let q = if kinds.is_empty() {
            "-".to_string()
        } else {
            format!("q{}", offsets[k] + 1)
        };
        let kind = if m.continuous {
            "continuous"
        } else {
            m.joint.as_str()
        };
        let limits = if m.continuous || kinds.is_empty() {
            "-".to_string()
        } else {
            let unit = if kinds[0] == VariableKind::Angle {
                "°"
            } else {
                " m"
            };
            m.limits
                .iter()
                .zip(kinds)
                .map(|([lo, hi], kind)| {
                    format!("[{}, {}]{unit}", show_limit(*lo, *kind), show_limit(*hi, *kind))
                })
                .collect::<Vec<_>>()
                .join(" ")
        };
        let folded = imported
            .folded
            .iter()
            .find(|(i, _)| *i == k)
            .map(|(_, names)| names.join(", "))
            .unwrap_or_else(|| "-".into());
        crate::outln!(
            "m{:<6} {:<4} {:<25} {:<11} {:<27} {}",
            k + 1,
            q,
            m.names.name.as_deref().unwrap_or("-"),
            kind,
            limits,
            folded
        );
    }
    for note in &imported.notes {
        crate::outln!("note: {note}");
    }
    Ok(())
}

/// The labels (`m3.c (arm_3_joint.c)`) of the non-zero compliances of `robot`.
fn compliances(robot: &Robot) -> Vec<String> {
    let space = ParameterSpace::of(robot);
    (0..robot.modules.len())
        .filter(|&m| robot.modules[m].compliance != 0.0)
        .map(|m| space.alias(space.compliance_index(m)))
        .collect()
}

/// Write a robot as URDF: standalone, or the original file patched. URDF has no
/// joint compliance: a compliant robot's geometry is written with a warning.
pub fn export(args: &ExportUrdfArgs) -> Result<(), CliError> {
    let robot = RobotSource::Named(args.robot.clone()).load()?;
    let compliant = compliances(&robot);
    if !compliant.is_empty() {
        eprintln!(
            "warning: {} has joint compliances ({}) that URDF cannot represent: the URDF carries the geometry \
             only; the compliances stay in the robot TOML. That geometry was fitted together with them and \
             is not the best rigid model: for a URDF used without deflection compensation, calibrate without \
             --compliance (docs/model.md)",
            args.robot,
            compliant.join(", ")
        );
    }
    let mut outputs = Outputs::new();
    match &args.urdf {
        Some(original) => {
            let text = read_text(original)?;
            let patched = urdf::patch(
                &text,
                original,
                &robot,
                args.base.as_deref(),
                args.tip.as_deref(),
                args.include_frame,
            )?;
            outputs.add(&args.out, patched.text);
            outputs.commit()?;
            crate::outln!(
                "wrote {}: {original} with the calibrated origins",
                args.out.display()
            );
            for note in &patched.notes {
                crate::outln!("note: {note}");
            }
        }
        None => {
            outputs.add(&args.out, urdf::export(&robot, args.include_frame));
            outputs.commit()?;
            let note = if robot.reconfiguration.is_some() {
                " (joints in chain order, as the path matrix assembles them)"
            } else {
                ""
            };
            crate::outln!("wrote {}{note}", args.out.display());
        }
    }
    Ok(())
}

/// Write the joint zero offsets of a calibrated robot as YAML.
pub fn export_offsets(args: &ExportOffsetsArgs) -> Result<(), CliError> {
    let robot = RobotSource::Named(args.robot.clone()).load()?;
    let compliant = compliances(&robot);
    if !compliant.is_empty() {
        return Err(CliError::Usage(format!(
            "{}: the calibration also identified compliances {}; a controller's joint offsets cannot carry them \
             (use the calibrated robot TOML, which has them)",
            args.robot,
            compliant.join(", ")
        )));
    }
    let yaml = urdf::joint_offsets(&robot, &args.robot)?;
    let mut outputs = Outputs::new();
    outputs.add(&args.out, yaml);
    outputs.commit()?;
    crate::outln!("wrote {}", args.out.display());
    Ok(())
}
