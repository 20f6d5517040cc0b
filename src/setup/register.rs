//! The closed-form start of a model with an unknown measurement frame or tool
//! (`mrrcal_problems::registration`): before any solver, the nominal robot is put in
//! the best frame (and given the best tool), so that every back end — the bounded
//! ones too — starts there, and the "before" accuracy is that of the nominal robot
//! in the best frame, the number a user compares against.
//!
//! | data | frame unknown | frame known, tool unknown |
//! |---|---|---|
//! | position | Kabsch/Horn with the tool point found jointly (`register_points`) | tool point by linear least squares |
//! | pose | robot-world/hand-eye M = X·F·Y in closed form (Shah 2013, `register_poses`) | tool frame: chordal mean of R_Fᵀ R_M, mean of R_Fᵀ(p_M − p_F) |
//! | three-point | Kabsch/Horn on the nine centres, target points as known tool points | not registered (the solver starts at the nominal tool) |
//! | distance | the frame is invisible to distances: nothing to register | not registered |

use super::model::Knowledge;
use super::SetupRecord;
use crate::error::CliError;
use mrrcal_problems::accuracy::accuracy;
use mrrcal_problems::measurement::{Dataset, MeasurementKind, Observation};
use mrrcal_problems::registration::{
    apply_tool_frame, apply_tool_point, apply_world, flange_poses, register_points, register_poses,
    similarity_scale, units_hint, Transform,
};
use mrrcal_problems::robot::Robot;
use mrrcal_problems::rotation::log_so3;
use mrrcal_problems::three_point::nearest_rotation;
use nalgebra::{Matrix3, Vector3};

/// What is registered.
#[derive(Debug, Clone, Copy)]
pub struct Unknowns {
    /// The measurement frame.
    pub frame: Knowledge,
    /// The tool (only when the robot has a tool module, or for a tool point).
    pub tool: Knowledge,
}

/// `robot` with the closed-form registration of `unknowns` applied, the notes and
/// diagnostics written to `setup`. A registration the data do not determine is a
/// note, and the robot is returned unchanged; positions whose scale says the units are
/// wrong are an error.
pub fn registered(
    robot: Robot,
    data: &Dataset,
    unknowns: Unknowns,
    setup: &mut SetupRecord,
) -> Result<Robot, CliError> {
    check_units(&robot, data)?;
    let frame = unknowns.frame == Knowledge::Unknown;
    let tool = unknowns.tool == Knowledge::Unknown;
    if !frame {
        if let Some(warning) = foreign_frame(&robot, data, tool) {
            setup.warnings.push(warning);
        }
    }
    if !(frame || tool) || data.kind.is_paired() {
        return Ok(robot);
    }
    let q: Vec<&[f64]> = data.measurements.iter().map(|m| m.q.as_slice()).collect();
    let flange = flange_poses(&robot, &q);
    let before = accuracy(&robot, data).rms_position;
    let attempt: Result<(Robot, String), String> = match data.kind {
        MeasurementKind::Position => {
            let measured: Vec<Vector3<f64>> = data.measurements.iter().map(measured_position).collect();
            if frame {
                register_points(
                    &flange,
                    &measured,
                    if tool { None } else { Some(Vector3::zeros()) },
                )
                .map_err(|e| e.to_string())
                .and_then(|r| {
                    let world = apply_world(&robot, &r.world);
                    let out = if tool {
                        apply_tool_point(&world, &r.tool).map_err(|e| e.to_string())?
                    } else {
                        world
                    };
                    Ok((out, describe(Some(&r.world), tool.then_some(&r.tool), None)))
                })
            } else {
                let t = mean_tool_point(&flange, &measured);
                apply_tool_point(&robot, &t)
                    .map(|r| (r, describe(None, Some(&t), None)))
                    .map_err(|e| e.to_string())
            }
        }
        MeasurementKind::Pose => {
            let measured: Vec<Transform> = data
                .measurements
                .iter()
                .map(|m| match &m.observation {
                    Observation::Pose { position, rotation } => (*rotation, *position),
                    _ => unreachable!("a pose dataset holds poses"),
                })
                .collect();
            let identity = (Matrix3::identity(), Vector3::zeros());
            let known_tool = (!tool).then_some(identity);
            let found = if frame {
                register_poses(&flange, &measured, known_tool).map_err(|e| e.to_string())
            } else {
                Ok(mrrcal_problems::registration::PoseRegistration {
                    world: identity,
                    tool: mean_tool_frame(&flange, &measured),
                    rms_position: f64::NAN,
                    rms_orientation: f64::NAN,
                })
            };
            found.and_then(|r| {
                let world = if frame {
                    apply_world(&robot, &r.world)
                } else {
                    robot.clone()
                };
                let out = if tool {
                    apply_tool_frame(&world, &r.tool).map_err(|e| e.to_string())?
                } else {
                    world
                };
                Ok((
                    out,
                    describe(frame.then_some(&r.world), None, tool.then_some(&r.tool)),
                ))
            })
        }
        MeasurementKind::ThreePoint if frame => {
            let target = robot.target.clone().ok_or_else(|| {
                CliError::Usage(format!(
                    "{}: three-point measurements need a [target] in the robot file",
                    data.name
                ))
            })?;
            let mut points = Vec::new();
            let mut measured = Vec::new();
            for (f, m) in flange.iter().zip(&data.measurements) {
                if let Observation::ThreePoint(centres) = &m.observation {
                    for (t, c) in target.points.iter().zip(centres) {
                        points.push((f.0, f.1 + f.0 * t));
                        measured.push(*c);
                    }
                }
            }
            register_points(&points, &measured, Some(Vector3::zeros()))
                .map(|r| {
                    (
                        apply_world(&robot, &r.world),
                        describe(Some(&r.world), None, None),
                    )
                })
                .map_err(|e| e.to_string())
        }
        MeasurementKind::ThreePoint | MeasurementKind::Distance | MeasurementKind::RelativePose => {
            return Ok(robot)
        }
    };
    match attempt {
        Ok((out, what)) => {
            let after = accuracy(&out, data).rms_position;
            setup.notes.push(format!(
                "closed-form registration ({what}): RMS position of the model {:.3} mm in the robot file's \
                 frame, {:.3} mm registered; every solver starts there",
                before * 1e3,
                after * 1e3
            ));
            setup
                .diagnostics
                .insert("registration_rms_position_before".into(), before);
            setup
                .diagnostics
                .insert("registration_rms_position_after".into(), after);
            Ok(out)
        }
        Err(reason) => {
            setup.notes.push(format!(
                "no closed-form registration ({reason}); the solvers start from the robot file's frame and tool"
            ));
            Ok(robot)
        }
    }
}

/// The tool point t of `m_i = R_i t + p_i` in the least-squares sense:
/// t = (1/n) Σ R_iᵀ (m_i − p_i), since every R_iᵀR_i = I.
fn mean_tool_point(flange: &[Transform], measured: &[Vector3<f64>]) -> Vector3<f64> {
    let sum: Vector3<f64> = flange
        .iter()
        .zip(measured)
        .map(|((r, p), m)| r.transpose() * (m - p))
        .sum();
    sum / flange.len() as f64
}

/// The tool frame Y of `M_i = F_i Y`: the chordal mean of R_Fᵀ R_M (the nearest
/// rotation to their sum) and the mean of R_Fᵀ (p_M − p_F).
fn mean_tool_frame(flange: &[Transform], measured: &[Transform]) -> Transform {
    let rotation: Matrix3<f64> = flange
        .iter()
        .zip(measured)
        .map(|((rf, _), (rm, _))| rf.transpose() * rm)
        .sum();
    let translation: Vector3<f64> = flange
        .iter()
        .zip(measured)
        .map(|((rf, pf), (_, pm))| rf.transpose() * (pm - pf))
        .sum();
    (nearest_rotation(&rotation), translation / flange.len() as f64)
}

fn describe(world: Option<&Transform>, point: Option<&Vector3<f64>>, frame: Option<&Transform>) -> String {
    let mm = |v: &Vector3<f64>| format!("({:.3}, {:.3}, {:.3}) mm", v.x * 1e3, v.y * 1e3, v.z * 1e3);
    let turn = |r: &Matrix3<f64>| format!("{:.3}°", log_so3(r).norm().to_degrees());
    let mut parts = Vec::new();
    if let Some((r, t)) = world {
        parts.push(format!(
            "measurement frame: translation {}, rotation {}",
            mm(t),
            turn(r)
        ));
    }
    if let Some(t) = point {
        parts.push(format!("tool point {}", mm(t)));
    }
    if let Some((r, t)) = frame {
        parts.push(format!("tool frame: translation {}, rotation {}", mm(t), turn(r)));
    }
    parts.join("; ")
}

/// With the frame known, measured positions this many times closer to the nominal
/// model in the best rigid frame than in the robot file's frame…
pub const FOREIGN_FRAME_GAIN: f64 = 10.0;
/// …and farther than this from it in the robot file's frame (m) are probably in
/// another frame: a calibration's own errors are millimetres, not decimetres.
pub const FOREIGN_FRAME_DISTANCE: f64 = 0.05;

/// The warning for position or pose data given with `--frame known` that are in
/// another frame: the nominal model's RMS position error in the robot file's frame
/// (with the least-squares tool point when the tool is unknown) is above
/// [`FOREIGN_FRAME_DISTANCE`] and [`FOREIGN_FRAME_GAIN`] times that in the best frame
/// (Kabsch/Horn, `register_points`). None for other data, or when the registration
/// cannot be computed.
fn foreign_frame(robot: &Robot, data: &Dataset, tool: bool) -> Option<String> {
    if !matches!(data.kind, MeasurementKind::Position | MeasurementKind::Pose) || data.measurements.len() < 3
    {
        return None;
    }
    let q: Vec<&[f64]> = data.measurements.iter().map(|m| m.q.as_slice()).collect();
    let flange = flange_poses(robot, &q);
    let measured: Vec<Vector3<f64>> = data.measurements.iter().map(measured_position).collect();
    let point = if tool {
        mean_tool_point(&flange, &measured)
    } else {
        Vector3::zeros()
    };
    let squares: f64 = flange
        .iter()
        .zip(&measured)
        .map(|((r, p), m)| (r * point + p - m).norm_squared())
        .sum();
    let given = (squares / measured.len() as f64).sqrt();
    let best = register_points(&flange, &measured, (!tool).then_some(Vector3::zeros()))
        .ok()?
        .rms;
    (given > FOREIGN_FRAME_DISTANCE && given > FOREIGN_FRAME_GAIN * best).then(|| {
        format!(
            "{}: with --frame known the nominal model is {:.3} mm RMS from the measured positions, and {:.3} mm in \
             the best-fitting frame: the measurements are probably in another frame (a tracker's or a \
             motion-capture system's). Calibrate with --frame unknown",
            data.name,
            given * 1e3,
            best * 1e3
        )
    })
}

/// The measured position of a position or pose measurement.
fn measured_position(m: &mrrcal_problems::measurement::Measurement) -> Vector3<f64> {
    match &m.observation {
        Observation::Position(p) | Observation::Pose { position: p, .. } => *p,
        _ => unreachable!("position or pose data"),
    }
}

/// Positions whose best similarity fit to the model needs a scale near 1000 or 0.001
/// are in the wrong unit: an error that says so, before any solver.
fn check_units(robot: &Robot, data: &Dataset) -> Result<(), CliError> {
    if !matches!(data.kind, MeasurementKind::Position | MeasurementKind::Pose) || data.measurements.len() < 3
    {
        return Ok(());
    }
    let q: Vec<&[f64]> = data.measurements.iter().map(|m| m.q.as_slice()).collect();
    let model: Vec<Vector3<f64>> = flange_poses(robot, &q).into_iter().map(|(_, p)| p).collect();
    let measured: Vec<Vector3<f64>> = data.measurements.iter().map(measured_position).collect();
    match similarity_scale(&model, &measured).ok().and_then(units_hint) {
        Some(hint) => Err(CliError::Usage(format!(
            "{}: {hint} (give the file's unit with --lengths mm|m)",
            data.name
        ))),
        None => Ok(()),
    }
}
