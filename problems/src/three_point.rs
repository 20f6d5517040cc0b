//! Three-point target measurements (thesis §3.3, Fig. 3.6–3.7): three spheres of
//! known centres `t₁, t₂, t₃` in the tip frame (the robot's `[target]`) are measured
//! at `m₁, m₂, m₃`, and the tip pose is the rigid transform `m_k ≈ p + R t_k`.
//!
//! Three ways to use such a measurement in a calibration, chosen by
//! `calibrate --three-point`:
//!
//! - [`ThreePointMethod::Points`]: the residual on the nine measured coordinates
//!   directly, `p + R t_k − m_k` (the `Observation::ThreePoint` rows of the
//!   calibration problem). No rotation is computed from the data at all.
//! - [`RotationFit::Kabsch`]: each measurement becomes a pose: the least-squares
//!   rotation of the centred points (Kabsch 1976, through the SVD with the
//!   determinant correction), which is orthonormal whatever the noise, and the
//!   position `p = m̄ − R t̄` it implies.
//! - [`RotationFit::LineVectors`]: the thesis's rotation from line vectors,
//!   `R_m = D_f D_o⁻¹` (Eq. 3.50–3.53). Under noise this matrix is not a rotation;
//!   its loss of orthogonality `‖R_mᵀR_m − I‖` is measured and reported, and the
//!   pose residual (which needs a rotation, `log(R R_mᵀ)`) is given the nearest
//!   rotation to it (polar decomposition).

use crate::kinematics::Pose;
use crate::measurement::{Dataset, Measurement, MeasurementKind, Observation};
use crate::robot::Target;
use crate::rotation::orthogonality_loss;
use nalgebra::{Matrix3, Vector3};

/// How a rotation is obtained from three measured centres.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RotationFit {
    /// Least squares (Kabsch): orthonormal, det +1, under any noise.
    Kabsch,
    /// The thesis's line vectors, R_m = D_f D_o⁻¹ (Eq. 3.53): exact without noise,
    /// not orthonormal with it.
    LineVectors,
}

/// How `calibrate` uses three-point data (`--three-point`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThreePointMethod {
    /// The residual on the nine measured coordinates.
    Points,
    /// Convert every measurement to a pose with this rotation fit.
    Pose(RotationFit),
}

impl ThreePointMethod {
    /// The accepted `--three-point` values, in listing order.
    pub const NAMES: [&'static str; 3] = ["points", "kabsch", "line-vectors"];

    /// The default: the direct nine-coordinate residual, the most accurate after
    /// calibration in `tests/three_point.rs` (MRR-1, 30 poses, σ = 1e-5 m on the
    /// centres, four seeds: model error 3.2e-6 m against 2.8e-5 m for `kabsch` and
    /// 2.9e-5 m for `line-vectors` at the default weights). It needs no rotation and
    /// no orientation weight: converted poses match it only when w2 is about the
    /// target's size in metres per radian.
    pub const DEFAULT: ThreePointMethod = ThreePointMethod::Points;

    /// Name as on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            ThreePointMethod::Points => "points",
            ThreePointMethod::Pose(RotationFit::Kabsch) => "kabsch",
            ThreePointMethod::Pose(RotationFit::LineVectors) => "line-vectors",
        }
    }

    /// Parse a `--three-point` value.
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "points" => Some(ThreePointMethod::Points),
            "kabsch" => Some(ThreePointMethod::Pose(RotationFit::Kabsch)),
            "line-vectors" => Some(ThreePointMethod::Pose(RotationFit::LineVectors)),
            _ => None,
        }
    }
}

/// The line-vector matrix D = [l₁, l₂, l₁ × l₂] of Eq. 3.50 and 3.52, with
/// l₁ = p₁ − p₂ and l₂ = p₂ − p₃.
fn line_vector_matrix(p: &[Vector3<f64>; 3]) -> Matrix3<f64> {
    let l1 = p[0] - p[1];
    let l2 = p[1] - p[2];
    Matrix3::from_columns(&[l1, l2, l1.cross(&l2)])
}

/// The thesis's measured rotation R_m = D_f D_o⁻¹ (Eq. 3.51–3.53) from the target
/// points `initial` (tip frame) to the measured centres `measured`. Not orthonormal
/// when the centres are noisy. `None` when the target points are collinear (D_o
/// singular).
pub fn line_vector_rotation(
    initial: &[Vector3<f64>; 3],
    measured: &[Vector3<f64>; 3],
) -> Option<Matrix3<f64>> {
    line_vector_matrix(initial)
        .try_inverse()
        .map(|inverse| line_vector_matrix(measured) * inverse)
}

/// The least-squares rotation (Kabsch 1976) minimising Σ‖R(t_k − t̄) − (m_k − m̄)‖²:
/// with H = Σ (t_k − t̄)(m_k − m̄)ᵀ = U Σ Vᵀ, R = V diag(1, 1, d) Uᵀ, d = sign det(V Uᵀ)
/// so that R is a rotation, never a reflection. H has rank 2 for three points; the
/// third singular pair is the plane normals' and the determinant fixes its sign.
pub fn kabsch_rotation(initial: &[Vector3<f64>; 3], measured: &[Vector3<f64>; 3]) -> Matrix3<f64> {
    let ti = centroid(initial);
    let mi = centroid(measured);
    let h: Matrix3<f64> = initial
        .iter()
        .zip(measured)
        .map(|(t, m)| (t - ti) * (m - mi).transpose())
        .sum();
    rotation_of_svd(&h, true)
}

/// The nearest rotation to `m` in the Frobenius norm (polar decomposition with the
/// determinant correction): for M = U Σ Vᵀ, U diag(1, 1, d) Vᵀ.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    rotation_of_svd(m, false)
}

/// U diag(1,1,d) Vᵀ of the SVD of `m` (or its transpose, V diag(1,1,d) Uᵀ, when
/// `transposed`), with d making the determinant +1.
fn rotation_of_svd(m: &Matrix3<f64>, transposed: bool) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    let (u, v_t) = match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => (u, v_t),
        _ => return Matrix3::identity(), // nalgebra always returns them when asked for
    };
    let (a, b) = if transposed {
        (v_t.transpose(), u.transpose())
    } else {
        (u, v_t)
    };
    // The singular values are sorted in decreasing order only up to nalgebra's
    // convention; correct the column of the smallest one.
    let smallest = svd.singular_values.imin();
    let mut d = Matrix3::identity();
    d[(smallest, smallest)] = (a * b).determinant().signum();
    a * d * b
}

fn centroid(p: &[Vector3<f64>; 3]) -> Vector3<f64> {
    (p[0] + p[1] + p[2]) / 3.0
}

/// A tip pose fitted to one three-point measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FittedPose {
    /// The pose handed to the pose residual: a proper rotation and the position
    /// p = m̄ − R t̄ it implies.
    pub pose: Pose,
    /// ‖R_mᵀR_m − I‖ (Frobenius) of the rotation as the method computed it, before
    /// any projection: 0 (to rounding) for Kabsch, the Eq. 3.53 loss for line vectors.
    pub orthogonality_loss: f64,
}

/// Fit the tip pose to measured centres `measured` of `target` with `fit`.
/// `None` when the target points are collinear.
pub fn fit_pose(target: &Target, measured: &[Vector3<f64>; 3], fit: RotationFit) -> Option<FittedPose> {
    let (raw, rotation) = match fit {
        RotationFit::Kabsch => {
            let r = kabsch_rotation(&target.points, measured);
            (r, r)
        }
        RotationFit::LineVectors => {
            let r = line_vector_rotation(&target.points, measured)?;
            (r, nearest_rotation(&r))
        }
    };
    let position = centroid(measured) - rotation * centroid(&target.points);
    Some(FittedPose {
        pose: Pose { position, rotation },
        orthogonality_loss: orthogonality_loss(&raw),
    })
}

/// Three-point data converted to pose data, with what the conversion lost.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseConversion {
    /// The pose dataset (same name, lines and joint values).
    pub dataset: Dataset,
    /// The rotation fit used.
    pub fit: RotationFit,
    /// Largest ‖R_mᵀR_m − I‖ over the measurements, before projection.
    pub orthogonality_loss_max: f64,
    /// RMS of ‖R_mᵀR_m − I‖ over the measurements, before projection.
    pub orthogonality_loss_rms: f64,
}

/// Convert every measurement of a three-point `data` set into a pose measurement.
/// Fails when the set is not three-point data or the target points are collinear.
pub fn to_pose_dataset(data: &Dataset, target: &Target, fit: RotationFit) -> Result<PoseConversion, String> {
    if data.kind != MeasurementKind::ThreePoint {
        return Err(format!(
            "{}: holds {} measurements, not three-point measurements",
            data.name,
            data.kind.as_str()
        ));
    }
    let mut measurements = Vec::with_capacity(data.measurements.len());
    let mut losses = Vec::with_capacity(data.measurements.len());
    for m in &data.measurements {
        let Observation::ThreePoint(centres) = &m.observation else {
            return Err(format!(
                "{}: line {}: not a three-point measurement",
                data.name, m.line
            ));
        };
        let fitted = fit_pose(target, centres, fit).ok_or("the target points are collinear")?;
        losses.push(fitted.orthogonality_loss);
        measurements.push(Measurement {
            line: m.line,
            q: m.q.clone(),
            observation: Observation::Pose {
                position: fitted.pose.position,
                rotation: fitted.pose.rotation,
            },
            sigma: m.sigma,
        });
    }
    let count = losses.len().max(1) as f64;
    Ok(PoseConversion {
        dataset: Dataset {
            kind: MeasurementKind::Pose,
            name: data.name.clone(),
            measurements,
        },
        fit,
        orthogonality_loss_max: losses.iter().copied().fold(0.0, f64::max),
        orthogonality_loss_rms: (losses.iter().map(|l| l * l).sum::<f64>() / count).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::{exp_so3, rotation_angle};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn target() -> Target {
        Target {
            points: [
                Vector3::new(0.05, 0.0, 0.0),
                Vector3::new(0.0, 0.05, 0.0),
                Vector3::new(0.0, 0.0, 0.05),
            ],
        }
    }

    fn moved(r: &Matrix3<f64>, p: &Vector3<f64>, t: &Target) -> [Vector3<f64>; 3] {
        t.points.map(|x| p + r * x)
    }

    #[test]
    fn every_fit_recovers_an_exact_pose() {
        let t = target();
        for phi in [
            Vector3::new(0.3, -1.2, 2.0),
            Vector3::new(0.0, 3.1, 0.0),
            Vector3::zeros(),
        ] {
            let r = exp_so3(&phi);
            let p = Vector3::new(0.4, -0.2, 0.9);
            let m = moved(&r, &p, &t);
            for fit in [RotationFit::Kabsch, RotationFit::LineVectors] {
                let f = fit_pose(&t, &m, fit).unwrap();
                assert!((f.pose.rotation - r).norm() < 1e-13, "{fit:?} {phi}");
                assert!((f.pose.position - p).norm() < 1e-14, "{fit:?}");
                assert!(f.orthogonality_loss < 1e-13);
            }
            assert!((line_vector_rotation(&t.points, &m).unwrap() - r).norm() < 1e-13);
        }
    }

    /// Under noise the line-vector matrix loses orthogonality, about in proportion to
    /// the noise over the target size; Kabsch stays a rotation and fits the centres
    /// at least as well as the projected line-vector rotation (it is the minimiser).
    #[test]
    fn under_noise_kabsch_stays_orthonormal_and_fits_best() {
        let t = target();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let noise = Normal::new(0.0, 1e-4).unwrap();
        let mut losses = Vec::new();
        for _ in 0..50 {
            let r = exp_so3(&Vector3::new(0.7, -0.4, 1.9));
            let p = Vector3::new(0.1, 0.2, 0.3);
            let m = moved(&r, &p, &t).map(|x| {
                x + Vector3::new(
                    noise.sample(&mut rng),
                    noise.sample(&mut rng),
                    noise.sample(&mut rng),
                )
            });
            let k = fit_pose(&t, &m, RotationFit::Kabsch).unwrap();
            let l = fit_pose(&t, &m, RotationFit::LineVectors).unwrap();
            assert!(orthogonality_loss(&k.pose.rotation) < 1e-14 && k.pose.rotation.determinant() > 0.0);
            assert!(orthogonality_loss(&l.pose.rotation) < 1e-14);
            let misfit = |f: &FittedPose| {
                t.points
                    .iter()
                    .zip(&m)
                    .map(|(x, c)| (f.pose.position + f.pose.rotation * x - c).norm_squared())
                    .sum::<f64>()
            };
            assert!(misfit(&k) <= misfit(&l) * (1.0 + 1e-12));
            assert!(rotation_angle(&(k.pose.rotation * r.transpose())) < 1e-2);
            losses.push(l.orthogonality_loss);
        }
        let mean = losses.iter().sum::<f64>() / losses.len() as f64;
        // σ / |l| = 1e-4 / 0.07 ≈ 1.4e-3; the loss is of that order.
        assert!(mean > 1e-4 && mean < 2e-2, "mean loss {mean}");
    }

    #[test]
    fn kabsch_never_returns_a_reflection() {
        // Mirrored centres: the best orthogonal matrix is a reflection; the
        // determinant correction gives a rotation instead.
        let t = target();
        let m = t.points.map(|x| Vector3::new(-x.x, x.y, x.z));
        let r = kabsch_rotation(&t.points, &m);
        assert!((r.determinant() - 1.0).abs() < 1e-12 && orthogonality_loss(&r) < 1e-12);
    }

    #[test]
    fn conversion_keeps_lines_and_joint_values_and_rejects_other_kinds() {
        let t = target();
        let m = moved(&Matrix3::identity(), &Vector3::new(1.0, 2.0, 3.0), &t);
        let data = Dataset {
            kind: MeasurementKind::ThreePoint,
            name: "d.csv".into(),
            measurements: vec![Measurement {
                line: 2,
                q: vec![0.1, 0.2],
                observation: Observation::ThreePoint(m),
                sigma: None,
            }],
        };
        let c = to_pose_dataset(&data, &t, RotationFit::LineVectors).unwrap();
        assert_eq!(c.dataset.kind, MeasurementKind::Pose);
        assert_eq!(
            (c.dataset.measurements[0].line, &c.dataset.measurements[0].q),
            (2, &vec![0.1, 0.2])
        );
        let mut other = data.clone();
        other.kind = MeasurementKind::Position;
        assert!(to_pose_dataset(&other, &t, RotationFit::Kabsch)
            .unwrap_err()
            .contains("not three-point"));
    }

    #[test]
    fn method_names_round_trip() {
        for name in ThreePointMethod::NAMES {
            assert_eq!(ThreePointMethod::parse(name).unwrap().as_str(), name);
        }
        assert!(ThreePointMethod::parse("svd").is_none());
    }
}
