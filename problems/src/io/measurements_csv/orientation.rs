//! Orientations as files write them (docs/measurements.md `--rotation-format`), turned into
//! rotation matrices, and the projection of nearly orthonormal matrices onto SO(3).

use super::options::RotationFormat;
use crate::rotation::{exp_so3, rot_x, rot_y, rot_z};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// A matrix is accepted when max |RᵀR − I| (entry-wise) is at most this; it is then
/// projected onto SO(3). Spreadsheets and tracker exports with 4–6 decimals are
/// off by about 1e-6 to 1e-4.
pub const PROJECTION_TOLERANCE: f64 = 1e-3;

/// Deviations up to this are floating-point rounding: the matrix is kept as read.
pub const ROUNDING_TOLERANCE: f64 = 1e-9;

/// A quaternion is accepted when |‖q‖ − 1| is at most this; it is then normalised.
pub const QUATERNION_TOLERANCE: f64 = 1e-3;

/// A rotation read from a file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadRotation {
    /// The rotation (orthonormal, det +1).
    pub matrix: Matrix3<f64>,
    /// For a matrix projected onto SO(3): its max |RᵀR − I| before; 0 otherwise.
    pub projected_from: f64,
}

/// The rotation of `values` (`format.columns()` numbers) in `format`.
///
/// - matrix: row-major, projected onto SO(3) when within [`PROJECTION_TOLERANCE`];
/// - rotvec: R = exp(φ̃) (Rodrigues);
/// - rpy: R = Rz(φz)·Ry(φy)·Rx(φx) (URDF `rpy`, fixed axes);
/// - quaternions: normalised when within [`QUATERNION_TOLERANCE`] of unit norm.
pub fn rotation(format: RotationFormat, values: &[f64]) -> Result<ReadRotation, String> {
    let exact = |matrix| ReadRotation {
        matrix,
        projected_from: 0.0,
    };
    match format {
        RotationFormat::Matrix => nearest_rotation(&Matrix3::from_row_slice(values)),
        RotationFormat::RotationVector => Ok(exact(exp_so3(&Vector3::from_row_slice(values)))),
        RotationFormat::Rpy => Ok(exact(rot_z(values[2]) * rot_y(values[1]) * rot_x(values[0]))),
        RotationFormat::QuatXyzw | RotationFormat::QuatWxyz => {
            let (w, x, y, z) = if format == RotationFormat::QuatXyzw {
                (values[3], values[0], values[1], values[2])
            } else {
                (values[0], values[1], values[2], values[3])
            };
            let q = Quaternion::new(w, x, y, z);
            let norm = q.norm();
            if (norm - 1.0).abs() > QUATERNION_TOLERANCE {
                return Err(format!(
                    "quaternion norm {norm:.6} is not 1 within {QUATERNION_TOLERANCE:e}"
                ));
            }
            Ok(exact(
                UnitQuaternion::from_quaternion(q)
                    .to_rotation_matrix()
                    .into_inner(),
            ))
        }
    }
}

/// The rotation nearest to `m` (Frobenius norm), R = U·diag(1, 1, det(UVᵀ))·Vᵀ for
/// m = U·Σ·Vᵀ (the orthogonal Procrustes solution; Higham 1989), if `m` is
/// orthonormal within [`PROJECTION_TOLERANCE`] with a positive determinant.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Result<ReadRotation, String> {
    let worst = (m.transpose() * m - Matrix3::identity()).amax();
    if worst > PROJECTION_TOLERANCE {
        return Err(format!(
            "rotation is not orthonormal: max |RᵀR − I| = {worst:.3e} > {PROJECTION_TOLERANCE:e}"
        ));
    }
    let det = m.determinant();
    if det <= 0.0 {
        return Err(format!("matrix is a reflection, not a rotation (det = {det:.6})"));
    }
    if worst <= ROUNDING_TOLERANCE {
        return Ok(ReadRotation {
            matrix: *m,
            projected_from: 0.0,
        });
    }
    Ok(ReadRotation {
        matrix: project(m),
        projected_from: worst,
    })
}

/// The projection of any (non-degenerate) matrix onto SO(3), as in [`nearest_rotation`].
pub fn project(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u.expect("u requested"), svd.v_t.expect("v_t requested"));
    let d = (u * v_t).determinant().signum();
    u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t
}

/// The mean of rotations: the projection onto SO(3) of their arithmetic mean (the
/// chordal L2 mean; Hartley et al. 2013, "Rotation averaging", §5.1).
pub fn mean_rotation<'a>(rotations: impl Iterator<Item = &'a Matrix3<f64>>) -> Matrix3<f64> {
    let (sum, n) = rotations.fold((Matrix3::zeros(), 0usize), |(s, n), r| (s + r, n + 1));
    project(&(sum / n.max(1) as f64))
}
