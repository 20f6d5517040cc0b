//! `mrrcal fk --robot R --q 30,60,0.2`: tip pose as JSON.

use super::parse_numbers;
use crate::args::RobotArgs;
use crate::error::CliError;
use clap::Args;
use mrrcal_problems::gravity::Gravity;
use mrrcal_problems::joint::VariableKind;
use mrrcal_problems::kinematics::Chain;

/// Arguments of `fk`.
#[derive(Args, Debug)]
pub struct FkArgs {
    /// The robot.
    #[command(flatten)]
    pub robot: RobotArgs,
    /// Joint values q1..qK, comma-separated (degrees for angles, metres for slides).
    #[arg(long, allow_hyphen_values = true)]
    pub q: String,
}

/// Print `{"position":[..],"rotation":[[..],[..],[..]]}`; a pose that overflows is an
/// error (JSON has no infinity, and `null` would read as "absent").
pub fn run(args: &FkArgs) -> Result<(), CliError> {
    let robot = args.robot.source()?.load()?;
    let q = parse_numbers(&args.q, "--q")?;
    let kinds = robot.variable_kinds();
    if q.len() != kinds.len() {
        return Err(CliError::Usage(format!(
            "--q: {} joint values given, robot '{}' has {} joint variables",
            q.len(),
            robot.name,
            kinds.len()
        )));
    }
    let q: Vec<f64> = q
        .iter()
        .zip(&kinds)
        .map(|(v, k)| match k {
            VariableKind::Angle => v.to_radians(),
            VariableKind::Length => *v,
        })
        .collect();
    // A compliant robot's joints deflect under the default gravity (docs/model.md).
    let pose = Chain::new(&robot).loaded_tip(&q, &Gravity::default());
    if !(pose.position.iter().all(|v| v.is_finite()) && pose.rotation.iter().all(|v| v.is_finite())) {
        return Err(CliError::Usage(format!(
            "--q: the tip pose of robot '{}' at these joint values is not finite (the kinematics overflow)",
            robot.name
        )));
    }
    let clean = |v: f64| if v.abs() < 1e-15 { 0.0 } else { v };
    let json = serde_json::json!({
        "position": [clean(pose.position.x), clean(pose.position.y), clean(pose.position.z)],
        "rotation": (0..3).map(|i| (0..3).map(|j| clean(pose.rotation[(i, j)])).collect::<Vec<_>>()).collect::<Vec<_>>(),
    });
    crate::outln!("{json}");
    Ok(())
}
