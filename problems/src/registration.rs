//! Closed-form registration of an unknown measurement frame and tool (issue 11 §2).
//!
//! A tracker measures in its own frame W. The robot's nominal forward kinematics
//! (docs/model.md) gives the flange pose `F(q) = (R_q, p_q)` in the base frame; the unknown
//! frame `X = (R_x, t_x)` maps base coordinates to W, and the unknown tool sits in the
//! flange frame:
//!
//! - positions of a tool point t: `m_i = R_x (R_qi t + p_qi) + t_x`;
//! - poses of a tool frame `Y = (R_y, t_y)`: `M_i = X · F(q_i) · Y`.
//!
//! These functions find X (and the tool) before any solver runs, so that every solver
//! starts from the nominal robot in the best frame. They are pure: no I/O, no robot
//! beyond [`flange_poses`] and the `apply_*` functions, which write a registration into a
//! [`Robot`] (the base for X, the last module for the tool).
//!
//! References: K. S. Arun, T. S. Huang, S. D. Blostein, "Least-squares fitting of two
//! 3-D point sets", IEEE PAMI 9(5), 1987; S. Umeyama, "Least-squares estimation of
//! transformation parameters between two point patterns", IEEE PAMI 13(4), 1991
//! (Eq. 38–42); M. Shah, "Solving the robot-world/hand-eye calibration problem using
//! the Kronecker product", ASME J. Mechanisms Robotics 5(3), 2013.

use crate::joint::JointType;
use crate::kinematics::Chain;
use crate::robot::Robot;
use crate::rotation::{exp_so3, pry_from_matrix, pry_matrix, rotation_angle, skew, PryInverse};
use nalgebra::{Matrix3, SMatrix, SVector, SymmetricEigen, Vector3};

/// A rigid transform `(R, t)`: x ↦ R·x + t.
pub type Transform = (Matrix3<f64>, Vector3<f64>);

/// Why a registration cannot be computed: the geometry of the data does not determine
/// it, or the input is malformed. Each message is one sentence.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RegistrationError {
    /// Different numbers of flange poses and measurements.
    #[error("registration needs one measurement per flange pose, got {flange} flange poses and {measured} measurements")]
    LengthMismatch {
        /// Flange poses given.
        flange: usize,
        /// Measurements given.
        measured: usize,
    },
    /// Too few measurements for the unknowns.
    #[error("registration needs at least {needed} measurements, got {got}")]
    TooFew {
        /// The minimum.
        needed: usize,
        /// Given.
        got: usize,
    },
    /// An input holds NaN, infinity, or a value beyond ±1e30 (the SVDs square products
    /// of squares, which would overflow).
    #[error("{what} {index} (counted from 0) is not a finite number within ±1e30")]
    NonFinite {
        /// `"flange pose"`, `"measurement"`, `"model point"` or `"tool"`.
        what: &'static str,
        /// Its index.
        index: usize,
    },
    /// The points do not span a plane, so a rotation about their line is free.
    #[error("the points are collinear or coincide, so the rotation of the measurement frame is not determined (need 3 points not on one line)")]
    Collinear,
    /// Every flange orientation is the same: the tool cannot be told from the frame.
    #[error("all flange orientations are equal, so the tool cannot be told apart from the measurement frame's translation (vary the orientation)")]
    SameOrientation,
    /// The flange rotations turn about one axis only.
    #[error("the flange rotations all turn about one axis ({:.3}, {:.3}, {:.3} in the flange frame), so the tool cannot be told apart from the measurement frame along it", axis[0], axis[1], axis[2])]
    OneAxis {
        /// The common axis, a unit vector in the flange frame.
        axis: [f64; 3],
    },
    /// The model points have no spread, so no scale can be fitted.
    #[error("the model points coincide, so no scale can be fitted")]
    NoSpread,
    /// The robot has no module to carry a tool.
    #[error("the robot has no modules, so there is no flange to carry a tool")]
    NoModules,
    /// A tool frame is appended to the last module, which must be `fixed`.
    #[error("the last module of the chain is {joint}, not fixed: a tool frame can only be merged into a fixed tool module")]
    NoToolModule {
        /// The joint type of the last module.
        joint: &'static str,
    },
}

/// Result of [`register_points`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointRegistration {
    /// The measurement frame X = (R_x, t_x): base coordinates ↦ tracker coordinates.
    pub world: Transform,
    /// The tool point t in the flange frame (m): the given one, or the estimate.
    pub tool: Vector3<f64>,
    /// RMS of ‖R_x (R_qi t + p_qi) + t_x − m_i‖ (m).
    pub rms: f64,
    /// Rounds run, each an alternation step and a Gauss–Newton step (0 with a known
    /// tool, or when the closed-form start is exact to round-off).
    pub iterations: usize,
}

/// Result of [`register_poses`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseRegistration {
    /// The measurement frame X = (R_x, t_x).
    pub world: Transform,
    /// The tool frame Y = (R_y, t_y) in the flange frame: the given one, or the estimate.
    pub tool: Transform,
    /// RMS position error of X·F_i·Y against the measured poses (m).
    pub rms_position: f64,
    /// RMS orientation error angle ∠(R_x R_Fi R_y R_Miᵀ) (rad).
    pub rms_orientation: f64,
}

/// Below this, a normalised spread (σ₂/σ₁ of a covariance, an eigenvalue of
/// I − R̄ᵀR̄) counts as zero: the geometry is degenerate.
const DEGENERATE: f64 = 1e-10;

/// Alternation stops when a round lowers the RMS by less than this, relatively.
const RELATIVE_DECREASE: f64 = 1e-12;

/// Rounds stop when the RMS is this small relative to the measurements' extent: the
/// fit is exact to round-off and further "decreases" are noise.
const ROUND_OFF: f64 = 1e-14;

/// Alternation rounds at most.
const MAX_ROUNDS: usize = 100;

/// The flange (tip) poses `(R_n, p)` of `robot`'s nominal forward kinematics (docs/model.md)
/// at each joint vector of `q` (radians and metres, `robot.num_joint_variables()` each).
pub fn flange_poses<Q: AsRef<[f64]>>(robot: &Robot, q: &[Q]) -> Vec<Transform> {
    let chain = Chain::new(robot);
    q.iter()
        .map(|q| {
            let tip = chain.tip(q.as_ref());
            (tip.rotation, tip.position)
        })
        .collect()
}

/// Registers positions `m_i` measured in an unknown frame to the flange poses
/// `F_i = (R_qi, p_qi)`: the frame X = (R_x, t_x) and, when `tool` is `None`, the tool
/// point t, minimising Σ‖R_x (R_qi t + p_qi) + t_x − m_i‖².
///
/// - Known tool: the model points `a_i = R_qi t + p_qi` are fitted by Kabsch/Horn with
///   the reflection guard (Umeyama 1991, Eq. 39–41): R_x = U·diag(1, 1, det UVᵀ)·Vᵀ of
///   the SVD of Σ(m_i − m̄)(a_i − ā)ᵀ, t_x = m̄ − R_x ā. One step, exact.
/// - Unknown tool: rigid motions keep distances, so
///   ‖m_i − m_j‖² = ‖(R_qi − R_qj) t + p_qi − p_qj‖² for every pair, whatever X. With
///   T = t tᵀ this is linear in (T, t) — nine unknowns — and solved by least squares over
///   pairs (each measurement with up to 32 others spread over the list): the closed-form
///   start, exact without noise. From it (or from t = 0 if that fits better or the lifted
///   system is singular), rounds alternate the Kabsch step for X given t and the linear
///   least squares for (t, t_x) given R_x:
///   `S t = Σ (R_qi − R̄)ᵀ (R_xᵀ(m_i − m̄) − (p_qi − p̄))`, `S = Σ (R_qi − R̄)ᵀ(R_qi − R̄)`,
///   `t_x = m̄ − R_x (R̄ t + p̄)`. Each of these steps minimises over its block, so the
///   RMS never rises, but together they converge only linearly (slowly with few points,
///   when the start is t = 0); each round therefore ends with one Gauss–Newton step on
///   all nine unknowns, kept only if it lowers the RMS. Rounds stop when one lowers the
///   RMS by less than 1e-12 relatively, when the RMS is at round-off (1e-14 of the
///   measurements' extent), or after 100.
///
/// Errors: mismatched lengths, fewer than 3 measurements, non-finite input, collinear
/// points, and with an unknown tool flange rotations that are all equal or all about
/// one axis (S singular: the tool moves with the frame along that axis).
///
/// ```
/// use mrrcal_problems::registration::register_points;
/// use nalgebra::{Matrix3, Vector3};
/// let flange: Vec<_> = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
///     .iter()
///     .map(|p| (Matrix3::identity(), Vector3::from(*p)))
///     .collect();
/// // The tracker is the base moved by (1, 2, 3).
/// let measured: Vec<_> = flange.iter().map(|(_, p)| p + Vector3::new(1.0, 2.0, 3.0)).collect();
/// let fit = register_points(&flange, &measured, Some(Vector3::zeros())).unwrap();
/// assert!((fit.world.1 - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-12);
/// assert!(fit.rms < 1e-12);
/// ```
pub fn register_points(
    flange: &[Transform],
    measured: &[Vector3<f64>],
    tool: Option<Vector3<f64>>,
) -> Result<PointRegistration, RegistrationError> {
    check_inputs(flange, measured.len(), 3)?;
    check_values("measurement", measured.iter().map(|m| m.iter()))?;
    if let Some(t) = tool {
        check_values("tool", std::iter::once(t.iter()))?;
        let world = kabsch(&model_points(flange, &t), measured)?;
        return Ok(PointRegistration {
            world,
            tool: t,
            rms: point_rms(flange, measured, &world, &t),
            iterations: 0,
        });
    }
    let tool_system = ToolSystem::new(flange)?;
    // Either start may see collinear points where the other does not (a pivoting
    // flange has one position but its tool points spread).
    let mut best: Option<(Transform, Vector3<f64>, f64)> = None;
    for t in [Some(Vector3::zeros()), lifted_tool_point(flange, measured)]
        .into_iter()
        .flatten()
    {
        if let Ok(world) = kabsch(&model_points(flange, &t), measured) {
            let rms = point_rms(flange, measured, &world, &t);
            if best.is_none_or(|(_, _, b)| rms < b) {
                best = Some((world, t, rms));
            }
        }
    }
    let (mut world, mut t, mut rms) = best.ok_or(RegistrationError::Collinear)?;
    let measured_mean = mean(measured);
    let extent = measured
        .iter()
        .map(|m| (m - measured_mean).norm())
        .fold(0.0, f64::max);
    let mut iterations = 0;
    while iterations < MAX_ROUNDS && rms > ROUND_OFF * extent {
        iterations += 1;
        let before = rms;
        // The t_x of this step is superseded by the Kabsch step's, optimal for t_new.
        let (t_new, _) = tool_system.solve(&world.0, flange, measured);
        if let Ok(world_new) = kabsch(&model_points(flange, &t_new), measured) {
            let rms_new = point_rms(flange, measured, &world_new, &t_new);
            if rms_new < rms {
                (world, t, rms) = (world_new, t_new, rms_new);
            }
        }
        if let Some((world_new, t_new)) = gauss_newton_step(flange, measured, &world, &t) {
            let rms_new = point_rms(flange, measured, &world_new, &t_new);
            if rms_new < rms {
                (world, t, rms) = (world_new, t_new, rms_new);
            }
        }
        if before - rms <= RELATIVE_DECREASE * before {
            break;
        }
    }
    Ok(PointRegistration {
        world,
        tool: t,
        rms,
        iterations,
    })
}

/// Registers poses `M_i` measured in an unknown frame to the flange poses `F_i`:
/// `M_i = X · F_i · Y`, the robot-world/hand-eye problem, in closed form.
///
/// - Unknown tool (Shah 2013): rotations first. `R_Mi = R_x R_Fi R_y` gives
///   `vec(R_x) = (R_Fi ⊗ R_Mi) vec(R_yᵀ)` for every i (vec stacks columns), and each
///   `R_Fi ⊗ R_Mi` is orthogonal, so `K = (1/N) Σ R_Fi ⊗ R_Mi` has largest singular value
///   1 with singular vectors u₁ ∝ vec(R_x), v₁ ∝ vec(R_yᵀ). Their 3×3 reshapes, signed so
///   that det > 0, are projected onto SO(3) (SVD with the reflection guard). Translations
///   then by linear least squares: `R_x R_Fi t_y + t_x = p_Mi − R_x p_Fi`, six unknowns,
///   solved as in [`register_points`] (the same normal equations with S).
/// - Known tool Y: `R_x = R_Mi R_yᵀ R_Fiᵀ` for every i; their chordal mean (the SO(3)
///   projection of the sum) is R_x, and `t_x` the mean of `p_Mi − R_x (R_Fi t_y + p_Fi)`.
///
/// Errors: mismatched lengths, non-finite input, no measurement (known tool) or fewer
/// than 3 (unknown tool), and with an unknown tool flange rotations that are all equal
/// or all about one axis.
pub fn register_poses(
    flange: &[Transform],
    measured: &[Transform],
    tool_known: Option<Transform>,
) -> Result<PoseRegistration, RegistrationError> {
    let needed = if tool_known.is_some() { 1 } else { 3 };
    check_inputs(flange, measured.len(), needed)?;
    check_values(
        "measurement",
        measured.iter().map(|(r, p)| r.iter().chain(p.iter())),
    )?;
    let (world, tool) = match tool_known {
        Some(y) => {
            check_values("tool", std::iter::once(y.0.iter().chain(y.1.iter())))?;
            let sum: Matrix3<f64> = flange
                .iter()
                .zip(measured)
                .map(|((rf, _), (rm, _))| rm * y.0.transpose() * rf.transpose())
                .sum();
            let rx = nearest_rotation(&sum);
            let tx = flange
                .iter()
                .zip(measured)
                .map(|((rf, pf), (_, pm))| pm - rx * (rf * y.1 + pf))
                .sum::<Vector3<f64>>()
                / flange.len() as f64;
            ((rx, tx), y)
        }
        None => {
            let tool_system = ToolSystem::new(flange)?;
            let (rx, ry) = shah_rotations(flange, measured);
            let positions: Vec<Vector3<f64>> = measured.iter().map(|(_, p)| *p).collect();
            let (ty, tx) = tool_system.solve(&rx, flange, &positions);
            ((rx, tx), (ry, ty))
        }
    };
    let mut position = 0.0;
    let mut orientation = 0.0;
    for ((rf, pf), (rm, pm)) in flange.iter().zip(measured) {
        let (r, p) = compose(&compose(&world, &(*rf, *pf)), &tool);
        position += (p - pm).norm_squared();
        orientation += rotation_angle(&(r * rm.transpose())).powi(2);
    }
    let n = flange.len() as f64;
    Ok(PoseRegistration {
        world,
        tool,
        rms_position: (position / n).sqrt(),
        rms_orientation: (orientation / n).sqrt(),
    })
}

/// Umeyama's similarity scale s of the best fit `measured_i ≈ s R model_i + t`
/// (Umeyama 1991, Eq. 42): `s = tr(D S) / σ²_model`, D the singular values of the
/// cross-covariance and S the reflection guard. A scale near 1000 means the measurements
/// are in millimetres while the model is in metres; see [`units_hint`].
///
/// Errors: mismatched lengths, fewer than 2 points, non-finite input, or model points
/// that coincide.
pub fn similarity_scale(model: &[Vector3<f64>], measured: &[Vector3<f64>]) -> Result<f64, RegistrationError> {
    if model.len() != measured.len() {
        return Err(RegistrationError::LengthMismatch {
            flange: model.len(),
            measured: measured.len(),
        });
    }
    if model.len() < 2 {
        return Err(RegistrationError::TooFew {
            needed: 2,
            got: model.len(),
        });
    }
    check_values("model point", model.iter().map(|m| m.iter()))?;
    check_values("measurement", measured.iter().map(|m| m.iter()))?;
    let (model_mean, measured_mean) = (mean(model), mean(measured));
    let variance = model.iter().map(|x| (x - model_mean).norm_squared()).sum::<f64>();
    let scale_of_model = model.iter().map(|x| x.norm_squared()).sum::<f64>();
    if variance <= DEGENERATE * DEGENERATE * scale_of_model || variance == 0.0 {
        return Err(RegistrationError::NoSpread);
    }
    let h = cross_covariance(model, &model_mean, measured, &measured_mean);
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
    let sign = (u * v_t).determinant().signum();
    let mut values = svd.singular_values;
    // The guard flips the smallest singular value's sign.
    let smallest = values.imin();
    values[smallest] *= sign;
    Ok(values.sum() / variance)
}

/// The sentence for a similarity scale near 1000 ("positions look like mm") or near
/// 0.001 ("positions look like m"), within a factor of 3; `None` otherwise.
pub fn units_hint(scale: f64) -> Option<&'static str> {
    let near = |target: f64| scale.is_finite() && scale > target / 3.0 && scale < target * 3.0;
    if near(1000.0) {
        Some("positions look like mm: the best similarity fit to the model (in metres) needs a scale near 1000")
    } else if near(0.001) {
        Some("positions look like m: the best similarity fit to the model (read in mm) needs a scale near 0.001")
    } else {
        None
    }
}

/// `robot` with its base moved into the measurement frame X: `R₀' = R_x R₀`,
/// `p₀' = R_x p₀ + t_x`, so that its forward kinematics is X·F(q). The orientation is
/// written back as PRY angles by Eq. 3.19/3.21 (`θy` in [−90°, 90°]); near θy = ±90°
/// the angles are not unique but still give R₀' to round-off. The base's additive PRY
/// error parameters are singular there (Eq. 4.25's Φ loses rank).
pub fn apply_world(robot: &Robot, world: &Transform) -> Robot {
    let (rx, tx) = world;
    let rotation = rx * pry_matrix(&robot.base.orientation);
    let mut out = robot.clone();
    out.base.position = rx * robot.base.position + tx;
    out.base.orientation = pry_from_matrix(&rotation, PryInverse::Atan2PositiveRoot);
    out
}

/// `robot` carrying the tool point t (flange frame): the last module of the chain gets
/// `b_s' = b_s + t`. Its FK adds `R_n (b_s + b_m)` with R_n the frame after its joint, so
/// the new tip is `p + R_n t` whatever the joint type; the tip rotation is unchanged.
pub fn apply_tool_point(robot: &Robot, tool: &Vector3<f64>) -> Result<Robot, RegistrationError> {
    let last = last_module(robot)?;
    let mut out = robot.clone();
    out.modules[last].body += tool;
    Ok(out)
}

/// `robot` carrying the tool frame Y = (R_y, t_y) after its flange, merged into the last
/// module of the chain, which must be `fixed` (the tool module). For a fixed module
/// `R_n = R_{n−1} R_s` and `p_n = p_{n−1} + R_n b_s`; the tool's pose is
/// `(R_n R_y, p_n + R_n t_y)`. Writing it as one fixed module, `R_s' = R_s R_y` and
/// `p_{n−1} + R_n R_y b_s' = p_n + R_n t_y` give `b_s' = R_yᵀ (b_s + t_y)`.
pub fn apply_tool_frame(robot: &Robot, tool: &Transform) -> Result<Robot, RegistrationError> {
    let last = last_module(robot)?;
    let module = &robot.modules[last];
    if module.joint != JointType::Fixed {
        return Err(RegistrationError::NoToolModule {
            joint: module.joint.as_str(),
        });
    }
    let (ry, ty) = tool;
    let mut out = robot.clone();
    let rotation = pry_matrix(&module.pry) * ry;
    out.modules[last].pry = pry_from_matrix(&rotation, PryInverse::Atan2PositiveRoot);
    out.modules[last].body = ry.transpose() * (module.body + ty);
    Ok(out)
}

/// The listed index of the last module in chain order.
fn last_module(robot: &Robot) -> Result<usize, RegistrationError> {
    robot
        .chain_order()
        .last()
        .copied()
        .ok_or(RegistrationError::NoModules)
}

/// `a · b` for rigid transforms.
fn compose(a: &Transform, b: &Transform) -> Transform {
    (a.0 * b.0, a.0 * b.1 + a.1)
}

/// Lengths agree, at least `needed` measurements, finite flange poses.
fn check_inputs(flange: &[Transform], measured: usize, needed: usize) -> Result<(), RegistrationError> {
    if flange.len() != measured {
        return Err(RegistrationError::LengthMismatch {
            flange: flange.len(),
            measured,
        });
    }
    if measured < needed {
        return Err(RegistrationError::TooFew {
            needed,
            got: measured,
        });
    }
    check_values(
        "flange pose",
        flange.iter().map(|(r, p)| r.iter().chain(p.iter())),
    )
}

/// Largest magnitude accepted: the distance system holds fourth powers of coordinates
/// and the SVDs square their entries again, far from overflow at 1e30.
const LARGEST: f64 = 1e30;

/// The first index whose values are not all finite numbers within ±[`LARGEST`], as an
/// error.
fn check_values<'a, V: IntoIterator<Item = &'a f64>>(
    what: &'static str,
    mut items: impl Iterator<Item = V>,
) -> Result<(), RegistrationError> {
    // `abs() <= LARGEST` is false for NaN and infinities too.
    match items.position(|values| !values.into_iter().all(|v| v.abs() <= LARGEST)) {
        Some(index) => Err(RegistrationError::NonFinite { what, index }),
        None => Ok(()),
    }
}

fn mean(points: &[Vector3<f64>]) -> Vector3<f64> {
    points.iter().sum::<Vector3<f64>>() / points.len() as f64
}

/// Σ (b_i − b̄)(a_i − ā)ᵀ.
fn cross_covariance(
    a: &[Vector3<f64>],
    a_mean: &Vector3<f64>,
    b: &[Vector3<f64>],
    b_mean: &Vector3<f64>,
) -> Matrix3<f64> {
    a.iter()
        .zip(b)
        .map(|(a, b)| (b - b_mean) * (a - a_mean).transpose())
        .sum()
}

/// The rotation nearest to `m` in the Frobenius norm: U·diag(1, 1, det UVᵀ)·Vᵀ of its
/// SVD (Umeyama 1991, Eq. 39–40; the guard keeps det = +1).
fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
    let mut guard = Matrix3::identity();
    let smallest = svd.singular_values.imin();
    guard[(smallest, smallest)] = (u * v_t).determinant().signum();
    u * guard * v_t
}

/// Kabsch/Horn: the rigid X minimising Σ‖X a_i − b_i‖², or an error when the points
/// are collinear (the cross-covariance has rank < 2).
fn kabsch(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> Result<Transform, RegistrationError> {
    let (a_mean, b_mean) = (mean(a), mean(b));
    let h = cross_covariance(a, &a_mean, b, &b_mean);
    let values = h.singular_values();
    let (largest, middle) = (values.max(), values.sum() - values.max() - values.min());
    if middle.is_nan() || middle <= DEGENERATE * largest {
        return Err(RegistrationError::Collinear);
    }
    let r = nearest_rotation(&h);
    Ok((r, b_mean - r * a_mean))
}

/// The base-frame points a_i = R_qi t + p_qi.
fn model_points(flange: &[Transform], tool: &Vector3<f64>) -> Vec<Vector3<f64>> {
    flange.iter().map(|(r, p)| r * tool + p).collect()
}

fn point_rms(flange: &[Transform], measured: &[Vector3<f64>], world: &Transform, tool: &Vector3<f64>) -> f64 {
    let sum: f64 = flange
        .iter()
        .zip(measured)
        .map(|((r, p), m)| (world.0 * (r * tool + p) + world.1 - m).norm_squared())
        .sum();
    (sum / flange.len() as f64).sqrt()
}

/// The linear least squares for a tool point t and the frame translation t_x given
/// R_x: minimise Σ‖R_x R_i t + t_x − (m_i − R_x p_i)‖². Eliminating t_x
/// (`t_x = m̄ − R_x(R̄ t + p̄)`) leaves `S t = Σ (R_i − R̄)ᵀ (R_xᵀ(m_i − m̄) − (p_i − p̄))`
/// with `S = Σ (R_i − R̄)ᵀ(R_i − R̄) = N (I − R̄ᵀR̄)`, independent of R_x: its
/// eigenvalues are N(1 − σ_k(R̄)²), zero exactly when every R_i maps one flange
/// direction to the same base direction (rotations about one axis).
struct ToolSystem {
    mean_rotation: Matrix3<f64>,
    mean_position: Vector3<f64>,
    /// S⁻¹ (S checked invertible).
    s_inverse: Matrix3<f64>,
}

impl ToolSystem {
    fn new(flange: &[Transform]) -> Result<ToolSystem, RegistrationError> {
        let n = flange.len() as f64;
        let mean_rotation = flange.iter().map(|(r, _)| r).sum::<Matrix3<f64>>() / n;
        let mean_position = flange.iter().map(|(_, p)| p).sum::<Vector3<f64>>() / n;
        let s: Matrix3<f64> = flange
            .iter()
            .map(|(r, _)| (r - mean_rotation).transpose() * (r - mean_rotation))
            .sum();
        let eigen = SymmetricEigen::new(s / n);
        let (low, high) = (eigen.eigenvalues.imin(), eigen.eigenvalues.imax());
        if eigen.eigenvalues[high] <= DEGENERATE {
            return Err(RegistrationError::SameOrientation);
        }
        if eigen.eigenvalues[low] <= DEGENERATE {
            let axis = eigen.eigenvectors.column(low);
            // A deterministic sign: the largest component positive.
            let axis = axis * axis[axis.iamax()].signum();
            return Err(RegistrationError::OneAxis {
                axis: [axis[0], axis[1], axis[2]],
            });
        }
        let s_inverse = s.try_inverse().ok_or(RegistrationError::SameOrientation)?;
        Ok(ToolSystem {
            mean_rotation,
            mean_position,
            s_inverse,
        })
    }

    /// (t, t_x) for the frame rotation `rx`.
    fn solve(
        &self,
        rx: &Matrix3<f64>,
        flange: &[Transform],
        measured: &[Vector3<f64>],
    ) -> (Vector3<f64>, Vector3<f64>) {
        let measured_mean = mean(measured);
        let rhs: Vector3<f64> = flange
            .iter()
            .zip(measured)
            .map(|((r, p), m)| {
                (r - self.mean_rotation).transpose()
                    * (rx.transpose() * (m - measured_mean) - (p - self.mean_position))
            })
            .sum();
        let t = self.s_inverse * rhs;
        let tx = measured_mean - rx * (self.mean_rotation * t + self.mean_position);
        (t, tx)
    }
}

/// One Gauss–Newton step on all nine unknowns of Σ‖R_x a_i + t_x − m_i‖²,
/// a_i = R_i t + p_i, with R_x ← exp(ω̃)·R_x: the residual's Jacobian is
/// `[−(R_x a_i)~, I, R_x R_i]` in (ω, δt_x, δt). `None` when the normal equations are
/// singular.
fn gauss_newton_step(
    flange: &[Transform],
    measured: &[Vector3<f64>],
    world: &Transform,
    tool: &Vector3<f64>,
) -> Option<(Transform, Vector3<f64>)> {
    let mut normal = SMatrix::<f64, 9, 9>::zeros();
    let mut gradient = SVector::<f64, 9>::zeros();
    for ((r, p), m) in flange.iter().zip(measured) {
        let seen = world.0 * (r * tool + p);
        let residual = seen + world.1 - m;
        let mut jacobian = SMatrix::<f64, 3, 9>::zeros();
        jacobian.fixed_view_mut::<3, 3>(0, 0).copy_from(&-skew(&seen));
        jacobian
            .fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&Matrix3::identity());
        jacobian.fixed_view_mut::<3, 3>(0, 6).copy_from(&(world.0 * r));
        normal += jacobian.transpose() * jacobian;
        gradient += jacobian.transpose() * residual;
    }
    let step = -normal.cholesky()?.solve(&gradient);
    if !step.iter().all(|v| v.is_finite()) {
        return None;
    }
    let omega = Vector3::new(step[0], step[1], step[2]);
    let rotation = exp_so3(&omega) * world.0;
    let translation = world.1 + Vector3::new(step[3], step[4], step[5]);
    Some((
        (rotation, translation),
        tool + Vector3::new(step[6], step[7], step[8]),
    ))
}

/// Partners per measurement in the pairwise system of [`lifted_tool_point`].
const PARTNERS: usize = 32;

/// The closed-form tool point from distances, which no rigid X changes:
/// `‖m_i − m_j‖² − ‖Δp‖² = tᵀ A t + 2 (ΔRᵀΔp)·t`, `ΔR = R_i − R_j`, `A = ΔRᵀΔR`, linear
/// in the six entries of T = t tᵀ and the three of t. Each measurement i is paired with
/// up to [`PARTNERS`] others, j = i + k·⌊N/33⌋ (mod N), spread over the list so that
/// neighbours along a trajectory do not give only small rotations. `None` when the
/// lifted system is singular (too little variety of rotation axes).
fn lifted_tool_point(flange: &[Transform], measured: &[Vector3<f64>]) -> Option<Vector3<f64>> {
    let n = flange.len();
    let step = (n / (PARTNERS + 1)).max(1);
    let mut normal = SMatrix::<f64, 9, 9>::zeros();
    let mut rhs = SVector::<f64, 9>::zeros();
    for i in 0..n {
        for k in 1..=PARTNERS.min(n - 1) {
            let j = (i + k * step) % n;
            let dr = flange[i].0 - flange[j].0;
            let dp = flange[i].1 - flange[j].1;
            let a = dr.transpose() * dr;
            let b = dr.transpose() * dp * 2.0;
            let row = SVector::<f64, 9>::from_column_slice(&[
                a[(0, 0)],
                a[(1, 1)],
                a[(2, 2)],
                2.0 * a[(0, 1)],
                2.0 * a[(0, 2)],
                2.0 * a[(1, 2)],
                b[0],
                b[1],
                b[2],
            ]);
            let value = (measured[i] - measured[j]).norm_squared() - dp.norm_squared();
            normal += row * row.transpose();
            rhs += row * value;
        }
    }
    let eigen = SymmetricEigen::new(normal);
    let (smallest, largest) = (eigen.eigenvalues.min(), eigen.eigenvalues.max());
    if smallest.is_nan() || smallest <= 1e-14 * largest {
        return None;
    }
    let solution = normal.cholesky()?.solve(&rhs);
    let t = Vector3::new(solution[6], solution[7], solution[8]);
    t.iter().all(|v| v.is_finite()).then_some(t)
}

/// Shah 2013's rotations (R_x, R_y) from the leading singular pair of
/// K = (1/N) Σ R_Fi ⊗ R_Mi (see [`register_poses`]).
fn shah_rotations(flange: &[Transform], measured: &[Transform]) -> (Matrix3<f64>, Matrix3<f64>) {
    let mut k = SMatrix::<f64, 9, 9>::zeros();
    for ((rf, _), (rm, _)) in flange.iter().zip(measured) {
        k += rf.kronecker(rm);
    }
    let svd = k.svd(true, true);
    let (u, v_t) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
    let top = svd.singular_values.imax();
    let x = Matrix3::from_column_slice(u.column(top).as_slice());
    let y_t = Matrix3::from_column_slice(v_t.row(top).transpose().as_slice());
    // u₁, v₁ are determined up to one common sign; a rotation has det > 0.
    let sign = x.determinant().signum();
    (
        nearest_rotation(&(x * sign)),
        nearest_rotation(&(y_t * sign)).transpose(),
    )
}
