//! Rotations: the thesis's PRY angle set (Lin 2008, Eq. 3.12–3.21), its rate matrix
//! Φ (Eq. 4.25), skew/vect (Eq. 4.12, 4.20), and the SO(3) exponential/logarithm used
//! by the calibration residual.

use nalgebra::{Matrix3, Vector3};

/// Rotation about x, Eq. 3.12.
pub fn rot_x(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Rotation about y, Eq. 3.13.
pub fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Rotation about z, Eq. 3.14.
pub fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// `R_pry(θ) = Rx(θx)·Ry(θy)·Rz(θz)` for PRY angles `[pitch, roll, yaw] = [θx, θy, θz]`
/// (radians), Eq. 3.15, expanded as Eq. 3.17.
pub fn pry_matrix(angles: &Vector3<f64>) -> Matrix3<f64> {
    let (sx, cx) = angles.x.sin_cos();
    let (sy, cy) = angles.y.sin_cos();
    let (sz, cz) = angles.z.sin_cos();
    Matrix3::new(
        cy * cz,
        -cy * sz,
        sy,
        sx * sy * cz + cx * sz,
        -sx * sy * sz + cx * cz,
        -sx * cy,
        -cx * sy * cz + sx * sz,
        cx * sy * sz + sx * cz,
        cx * cy,
    )
}

/// Φ(θ) of Eq. 4.25: maps PRY angle increments to the angular increment in the frame
/// the PRY rotation is applied in, ω = Φ(θ)·Δθ (its columns are x̂, Rx(θx)ŷ, Rx(θx)Ry(θy)ẑ).
pub fn pry_rate_matrix(angles: &Vector3<f64>) -> Matrix3<f64> {
    let (sx, cx) = angles.x.sin_cos();
    let (sy, cy) = angles.y.sin_cos();
    Matrix3::new(1.0, 0.0, sy, 0.0, cx, -sx * cy, 0.0, sx, cx * cy)
}

/// The inverse PRY formulas of the thesis. None is valid in all four quadrants
/// (the "quadrant sensitivity" of §3.1.3, Table 3.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PryInverse {
    /// Eq. 3.18 / 4.22 (arc-cosines): valid only for 0 ≤ θy ≤ 90°, 0 ≤ θx ≤ 180°, 0 ≤ θz ≤ 180°.
    ArcCos,
    /// Eq. 3.19 (Bai and Teo, atan2): valid while θy lies in the first or fourth quadrant;
    /// for θy in the second or third it returns the other solution (θx ± 180°, 180° − θy, θz ± 180°).
    Atan2,
    /// Eq. 3.19 with θy from Eq. 3.21, atan2(r13, √(r23² + r33²)): always the solution
    /// with −90° ≤ θy ≤ 90°, a one-to-one map away from θy = ±90°.
    Atan2PositiveRoot,
}

/// PRY angles (radians) of rotation matrix `r` by the given inverse formula.
pub fn pry_from_matrix(r: &Matrix3<f64>, method: PryInverse) -> Vector3<f64> {
    let (r11, r13) = (r[(0, 0)], r[(0, 2)]);
    let (r21, r22, r23) = (r[(1, 0)], r[(1, 1)], r[(1, 2)]);
    let (r31, r32, r33) = (r[(2, 0)], r[(2, 1)], r[(2, 2)]);
    match method {
        PryInverse::ArcCos => {
            let cy = (r23 * r23 + r33 * r33).sqrt().min(1.0);
            let ty = cy.acos();
            let tx = (r33 / cy).clamp(-1.0, 1.0).acos();
            let tz = (r11 / cy).clamp(-1.0, 1.0).acos();
            Vector3::new(tx, ty, tz)
        }
        PryInverse::Atan2 | PryInverse::Atan2PositiveRoot => {
            let tx = (-r23).atan2(r33);
            let (sx, cx) = tx.sin_cos();
            let ty = match method {
                PryInverse::Atan2 => r13.atan2(-r23 * sx + r33 * cx),
                _ => r13.atan2((r23 * r23 + r33 * r33).sqrt()),
            };
            let tz = (r21 * cx + r31 * sx).atan2(r22 * cx + r32 * sx);
            Vector3::new(tx, ty, tz)
        }
    }
}

/// Skew-symmetric matrix ṽ with ṽ·u = v × u (Eq. 4.12).
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// vect(A) of Eq. 4.20: the vector of the skew-symmetric part ½(A − Aᵀ), so that
/// vect(ṽ) = v exactly and, for A = R_m R_nᵀ − I with small errors, Δβ ≈ vect(A).
pub fn vect(a: &Matrix3<f64>) -> Vector3<f64> {
    0.5 * Vector3::new(
        a[(2, 1)] - a[(1, 2)],
        a[(0, 2)] - a[(2, 0)],
        a[(1, 0)] - a[(0, 1)],
    )
}

/// Rotation angle of a rotation matrix, in [0, π].
pub fn rotation_angle(r: &Matrix3<f64>) -> f64 {
    let v = vect(r);
    let s = v.norm();
    let c = 0.5 * (r.trace() - 1.0);
    s.atan2(c)
}

/// Rotation vector φ = log(R) (axis·angle), robust for all angles in [0, π].
pub fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    let v = vect(r);
    let s = v.norm();
    let c = 0.5 * (r.trace() - 1.0);
    let angle = s.atan2(c);
    if angle < 1e-6 {
        // sin(θ)/θ ≈ 1 − θ²/6
        v * (1.0 + angle * angle / 6.0)
    } else if angle < std::f64::consts::PI - 1e-6 {
        v * (angle / s)
    } else {
        // Near π: axis from the symmetric part, R + I = 2 a aᵀ (for θ = π).
        let b = (r + Matrix3::identity()) * 0.5;
        let diag = b.diagonal();
        let k = diag.imax();
        let mut axis = b.column(k).into_owned() / diag[k].max(1e-300).sqrt();
        if axis.dot(&v) < 0.0 {
            axis = -axis;
        }
        axis.normalize() * angle
    }
}

/// R = exp(φ̃), Rodrigues' formula.
pub fn exp_so3(phi: &Vector3<f64>) -> Matrix3<f64> {
    let angle = phi.norm();
    let k = skew(phi);
    if angle < 1e-8 {
        Matrix3::identity() + k + k * k * 0.5
    } else {
        Matrix3::identity() + k * (angle.sin() / angle) + k * k * ((1.0 - angle.cos()) / (angle * angle))
    }
}

/// Inverse of the left Jacobian of SO(3): for R ← exp(ω̃)·R, log(R) changes by
/// J_l⁻¹(φ)·ω to first order, φ = log(R).
pub fn left_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let angle = phi.norm();
    let k = skew(phi);
    let coefficient = if angle < 1e-4 {
        1.0 / 12.0 + angle * angle / 720.0
    } else {
        let half = 0.5 * angle;
        (1.0 - half * half.cos() / half.sin()) / (angle * angle)
    };
    Matrix3::identity() - k * 0.5 + k * k * coefficient
}

/// ‖RᵀR − I‖ (Frobenius): the loss of orthogonality of a would-be rotation matrix.
pub fn orthogonality_loss(r: &Matrix3<f64>) -> f64 {
    (r.transpose() * r - Matrix3::identity()).norm()
}

/// ‖A − B‖₂ (spectral norm) for rotation matrices A, B: A − B = (ABᵀ − I)B and the
/// singular values of E − I for a rotation E by θ are 2 sin(θ/2) (twice) and 0, so
/// ‖A − B‖₂ = 2 sin(θ/2) = √(3 − tr(ABᵀ)). Used by the thesis's fitness, Eq. 5.2/5.4.
pub fn rotation_difference_spectral_norm(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let trace = (a * b.transpose()).trace();
    (3.0 - trace).max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn deg(v: [f64; 3]) -> Vector3<f64> {
        Vector3::new(v[0].to_radians(), v[1].to_radians(), v[2].to_radians())
    }

    fn wrap_deg(a: f64) -> f64 {
        let w = (a + 180.0).rem_euclid(360.0) - 180.0;
        if w <= -180.0 + 1e-9 {
            180.0
        } else {
            w
        }
    }

    #[test]
    fn pry_is_proper_orthogonal_and_composes_as_rx_ry_rz() {
        for a in [[10.0, -20.0, 30.0], [170.0, 89.0, -179.0], [0.0, 180.0, 0.0]] {
            let t = deg(a);
            let r = pry_matrix(&t);
            assert!(orthogonality_loss(&r) < 1e-14);
            assert!((r.determinant() - 1.0).abs() < 1e-14);
            assert!((r - rot_x(t.x) * rot_y(t.y) * rot_z(t.z)).norm() < 1e-15);
        }
    }

    /// Table 3.1: Eq. 3.19 recovers the angles when θy is in the first or fourth
    /// quadrant and returns (θx − 180°, 180° − θy, θz − 180°) (wrapped) otherwise;
    /// both triples give the same rotation matrix.
    #[test]
    fn table_3_1_quadrant_sensitivity_of_eq_3_19() {
        let quadrants = [45.0, 135.0, 225.0, 315.0];
        for &tx in &quadrants {
            for &ty in &quadrants {
                for &tz in &quadrants {
                    let r = pry_matrix(&deg([tx, ty, tz]));
                    let got = pry_from_matrix(&r, PryInverse::Atan2);
                    let got = [got.x.to_degrees(), got.y.to_degrees(), got.z.to_degrees()];
                    let expected = if ty == 135.0 || ty == 225.0 {
                        [wrap_deg(tx - 180.0), wrap_deg(180.0 - ty), wrap_deg(tz - 180.0)]
                    } else {
                        [wrap_deg(tx), wrap_deg(ty), wrap_deg(tz)]
                    };
                    for k in 0..3 {
                        assert!(
                            (got[k] - expected[k]).abs() < 1e-9,
                            "({tx},{ty},{tz}) -> {got:?}, expected {expected:?}"
                        );
                    }
                    assert!((pry_matrix(&deg(got)) - r).norm() < 1e-12);
                }
            }
        }
        // Table 3.1's first failing entry, θ = (45, 135, 45) → x(−135, 45, −135).
        let got = pry_from_matrix(&pry_matrix(&deg([45.0, 135.0, 45.0])), PryInverse::Atan2);
        assert!((got - deg([-135.0, 45.0, -135.0])).norm() < 1e-12);
    }

    #[test]
    fn eq_3_18_is_valid_only_in_its_quadrant_and_eq_3_21_on_the_half_range() {
        let inside = deg([30.0, 60.0, 120.0]);
        let got = pry_from_matrix(&pry_matrix(&inside), PryInverse::ArcCos);
        assert!((got - inside).norm() < 1e-12);
        // Negative yaw: arc-cosine loses the sign.
        let outside = deg([30.0, 60.0, -120.0]);
        let got = pry_from_matrix(&pry_matrix(&outside), PryInverse::ArcCos);
        assert!((got - outside).norm() > 1.0);
        // Eq. 3.21: any θy in (−90°, 90°) and any θx, θz recovered.
        for a in [[-170.0, -80.0, 170.0], [100.0, 10.0, -100.0], [-45.0, 89.0, 0.0]] {
            let t = deg(a);
            let got = pry_from_matrix(&pry_matrix(&t), PryInverse::Atan2PositiveRoot);
            assert!((got - t).norm() < 1e-9, "{a:?}");
        }
    }

    #[test]
    fn pry_rate_matrix_matches_finite_differences() {
        let t = deg([20.0, -35.0, 50.0]);
        let r = pry_matrix(&t);
        let phi = pry_rate_matrix(&t);
        let h = 1e-7;
        for k in 0..3 {
            let mut tp = t;
            tp[k] += h;
            let mut tm = t;
            tm[k] -= h;
            let d_r = (pry_matrix(&tp) - pry_matrix(&tm)) / (2.0 * h);
            let omega = vect(&(d_r * r.transpose()));
            assert!((omega - phi.column(k)).norm() < 1e-8, "column {k}");
        }
    }

    #[test]
    fn log_and_exp_are_inverse_including_near_pi() {
        for v in [
            Vector3::new(0.1, -0.2, 0.3),
            Vector3::new(1e-9, 0.0, -2e-9),
            Vector3::new(0.0, PI - 1e-9, 0.0),
            Vector3::new(1.0, 1.0, 1.0).normalize() * (PI - 1e-3),
        ] {
            let r = exp_so3(&v);
            assert!(orthogonality_loss(&r) < 1e-13);
            assert!((log_so3(&r) - v).norm() < 1e-7, "{v}");
            assert!((rotation_angle(&r) - v.norm()).abs() < 1e-9);
        }
    }

    #[test]
    fn left_jacobian_inverse_matches_finite_differences() {
        let phi = Vector3::new(0.3, -0.5, 0.2);
        let r = exp_so3(&phi);
        let jinv = left_jacobian_inverse(&phi);
        let h = 1e-7;
        for k in 0..3 {
            let mut w = Vector3::zeros();
            w[k] = h;
            let d = (log_so3(&(exp_so3(&w) * r)) - log_so3(&(exp_so3(&-w) * r))) / (2.0 * h);
            assert!((d - jinv.column(k)).norm() < 1e-7, "column {k}");
        }
    }

    #[test]
    fn spectral_norm_formula_matches_svd() {
        let a = pry_matrix(&deg([10.0, 20.0, 30.0]));
        let b = pry_matrix(&deg([12.0, 17.0, 33.0]));
        let svd = (a - b).svd(false, false);
        let largest = svd.singular_values.max();
        assert!((rotation_difference_spectral_norm(&a, &b) - largest).abs() < 1e-12);
    }
}
