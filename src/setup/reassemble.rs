//! A robot reassembled from the physical modules of another (thesis ch. 7):
//! `calibrate --from`.

use mrrcal_problems::robot::Robot;

/// `robot` reassembled from the physical modules of `from` (thesis ch. 7): identified
/// errors belong to the modules, so module i of `robot` takes the (calibrated) body
/// vector and static orientation of module i of `from`, whatever the chain order of
/// either (a path matrix re-orders the chain, not the listed modules). The base,
/// limits, target and path matrix stay `robot`'s. Fails unless both have the same
/// module count and the same joint type at every listed index.
pub fn reassemble(robot: &Robot, from: &Robot) -> Result<Robot, String> {
    if robot.modules.len() != from.modules.len() {
        return Err(format!(
            "'{}' has {} modules, '{}' has {}: modules are matched by listed index, so the counts must be equal",
            from.name,
            from.modules.len(),
            robot.name,
            robot.modules.len()
        ));
    }
    let mut out = robot.clone();
    for (i, (target, source)) in out.modules.iter_mut().zip(&from.modules).enumerate() {
        if target.joint != source.joint {
            return Err(format!(
                "module {} is {} in '{}' but {} in '{}': modules are matched by listed index",
                i + 1,
                source.joint.as_str(),
                from.name,
                target.joint.as_str(),
                robot.name
            ));
        }
        target.body = source.body;
        target.pry = source.pry;
    }
    out.calibration = None;
    Ok(out)
}
