//! One iteration's update `Δθ` from a positional Jacobian and an error vector.
//!
//! Both functions take the Jacobian as its columns (one `Vec3` per joint, as
//! [`Chain::jacobian`](crate::Chain::jacobian) writes them), never allocate, and never produce a
//! NaN from finite input: where the formula would divide by zero they return a zero step.

use glam::{Mat3, Vec3};

/// Jacobian transpose: `Δθ = α Jᵀe` with Buss's step size (Buss 2004, "Introduction to inverse
/// kinematics with Jacobian transpose, pseudoinverse and damped least squares methods"),
/// `α = ⟨e, JJᵀe⟩ / ⟨JJᵀe, JJᵀe⟩` (the step that best reduces the linearised error along `Jᵀe`).
///
/// Writes `Δθ` into `delta` and returns `α`. When `JJᵀe = 0` (the error lies in the null space of
/// `Jᵀ`, or `e = 0`) no direction reduces the error to first order: `α = 0` and `Δθ = 0`.
///
/// # Panics
/// If `delta` is shorter than `columns`.
///
/// # Example
/// ```
/// use jacobian_ik::{jacobian_transpose_step, glam::Vec3};
///
/// // One joint whose effector moves along +Y; the error points along +Y.
/// let mut delta = [0.0];
/// let alpha = jacobian_transpose_step(&[Vec3::Y * 2.0], Vec3::Y, &mut delta);
/// assert!((alpha - 0.25).abs() < 1e-6);
/// assert!((delta[0] - 0.5).abs() < 1e-6); // exactly cancels the error: 2 · 0.5 = 1
/// ```
pub fn jacobian_transpose_step(columns: &[Vec3], error: Vec3, delta: &mut [f32]) -> f32 {
    let delta = &mut delta[..columns.len()];
    // g = Jᵀe, and JJᵀe = J g = Σ cᵢ gᵢ.
    let mut jjte = Vec3::ZERO;
    for (d, c) in delta.iter_mut().zip(columns) {
        *d = c.dot(error);
        jjte += *c * *d;
    }
    let numerator = error.dot(jjte);
    let denominator = jjte.length_squared();
    // `numerator = |Jᵀe|² ≥ 0`; a denominator that is zero, subnormal or overflowed gives no
    // usable α.
    let alpha = if denominator > f32::MIN_POSITIVE && denominator.is_finite() {
        numerator / denominator
    } else {
        0.0
    };
    for d in delta.iter_mut() {
        *d *= alpha;
    }
    alpha
}

/// Smallest `λ²` used, relative to the mean squared column length: it keeps `JJᵀ + λ²I`
/// invertible at a singular pose when the caller asks for `λ = 0`, and is far below any damping a
/// user would choose.
pub const DAMPING_FLOOR: f32 = 1e-6;

/// Damped least squares (Wampler 1986): `Δθ = (JᵀJ + λ²I)⁻¹ Jᵀe`, computed in the identical and
/// cheaper form `Jᵀ (JJᵀ + λ²I)⁻¹ e`, a 3×3 solve whatever the number of joints.
///
/// `λ = 0` is the least-squares (pseudo-inverse) step; at a singular pose `λ²` is floored at
/// [`DAMPING_FLOOR`] × the mean squared column length so the step stays finite. A Jacobian of zero
/// columns gives `Δθ = 0`.
///
/// # Panics
/// If `delta` is shorter than `columns`.
///
/// # Example
/// ```
/// use jacobian_ik::{damped_least_squares_step, glam::Vec3};
///
/// let mut delta = [0.0];
/// damped_least_squares_step(&[Vec3::Y * 2.0], Vec3::Y, 0.0, &mut delta);
/// assert!((delta[0] - 0.5).abs() < 1e-6); // undamped: the exact solution
/// damped_least_squares_step(&[Vec3::Y * 2.0], Vec3::Y, 2.0, &mut delta);
/// assert!((delta[0] - 0.25).abs() < 1e-6); // 2 / (4 + 4): damping shortens the step
/// ```
pub fn damped_least_squares_step(columns: &[Vec3], error: Vec3, damping: f32, delta: &mut [f32]) {
    let delta = &mut delta[..columns.len()];
    let mut jjt = Mat3::ZERO;
    for c in columns {
        jjt.x_axis += *c * c.x;
        jjt.y_axis += *c * c.y;
        jjt.z_axis += *c * c.z;
    }
    let trace = jjt.x_axis.x + jjt.y_axis.y + jjt.z_axis.z;
    let floor = DAMPING_FLOOR * trace / 3.0;
    let lambda2 = (damping * damping).max(floor);
    let solved = if trace > f32::MIN_POSITIVE && trace.is_finite() {
        let a = jjt + Mat3::from_diagonal(Vec3::splat(lambda2));
        solve_symmetric(&a, error)
    } else {
        None
    };
    match solved {
        Some(y) => {
            for (d, c) in delta.iter_mut().zip(columns) {
                *d = c.dot(y);
            }
        }
        None => delta.fill(0.0),
    }
}

/// `A⁻¹ b` for a symmetric positive-definite 3×3 `A`, or `None` if it is numerically singular.
#[inline]
fn solve_symmetric(a: &Mat3, b: Vec3) -> Option<Vec3> {
    // Cofactor inverse: the columns' cross products are the adjugate's rows.
    let r0 = a.y_axis.cross(a.z_axis);
    let r1 = a.z_axis.cross(a.x_axis);
    let r2 = a.x_axis.cross(a.y_axis);
    let det = a.x_axis.dot(r0);
    if det <= f32::MIN_POSITIVE || !det.is_finite() {
        return None;
    }
    let y = Vec3::new(r0.dot(b), r1.dot(b), r2.dot(b)) / det;
    y.is_finite().then_some(y)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A well-conditioned 3×4 Jacobian the step tests (and the SVD ones) share.
    pub(crate) fn columns() -> [Vec3; 4] {
        [
            Vec3::new(0.3, -1.2, 0.5),
            Vec3::new(1.0, 0.2, -0.4),
            Vec3::new(-0.7, 0.9, 0.1),
            Vec3::new(0.05, 0.4, 1.3),
        ]
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // Gaussian elimination reads best with indices.
    fn dls_matches_the_primal_form() {
        // (JᵀJ + λ²I)⁻¹ Jᵀe solved directly (4×4, Gaussian elimination in f64) must equal the
        // Jᵀ (JJᵀ + λ²I)⁻¹ e form the function uses.
        let cols = columns();
        let e = Vec3::new(0.4, -0.3, 0.8);
        let lambda = 0.3f64;
        let n = cols.len();
        let mut m = [[0.0f64; 5]; 4];
        for i in 0..n {
            for j in 0..n {
                m[i][j] =
                    f64::from(cols[i].dot(cols[j])) + if i == j { lambda * lambda } else { 0.0 };
            }
            m[i][n] = f64::from(cols[i].dot(e));
        }
        for p in 0..n {
            for r in p + 1..n {
                let f = m[r][p] / m[p][p];
                for c in p..=n {
                    m[r][c] -= f * m[p][c];
                }
            }
        }
        let mut x = [0.0f64; 4];
        for p in (0..n).rev() {
            let s: f64 = (p + 1..n).map(|c| m[p][c] * x[c]).sum();
            x[p] = (m[p][n] - s) / m[p][p];
        }
        let mut delta = [0.0f32; 4];
        damped_least_squares_step(&cols, e, lambda as f32, &mut delta);
        for i in 0..n {
            assert!(
                (f64::from(delta[i]) - x[i]).abs() < 1e-5,
                "joint {i}: dual form {} vs primal form {}",
                delta[i],
                x[i]
            );
        }
    }

    #[test]
    fn jt_alpha_is_the_assignment_formula() {
        let cols = columns();
        let e = Vec3::new(0.4, -0.3, 0.8);
        let mut delta = [0.0f32; 4];
        let alpha = jacobian_transpose_step(&cols, e, &mut delta);
        let jte: Vec<f32> = cols.iter().map(|c| c.dot(e)).collect();
        let jjte: Vec3 = cols.iter().zip(&jte).map(|(c, g)| *c * *g).sum();
        let expected = e.dot(jjte) / jjte.dot(jjte);
        assert!(
            (alpha - expected).abs() < 1e-6,
            "alpha {alpha} vs {expected}"
        );
        for i in 0..4 {
            assert!((delta[i] - expected * jte[i]).abs() < 1e-6, "Δθ{i}");
        }
    }

    #[test]
    fn jt_in_the_null_space_of_jt_is_a_zero_step() {
        // Both columns lie in the XY plane, the error along Z: Jᵀe = 0, so JJᵀe = 0.
        let cols = [Vec3::X, Vec3::Y];
        let mut delta = [f32::NAN; 2];
        let alpha = jacobian_transpose_step(&cols, Vec3::Z, &mut delta);
        assert_eq!(alpha, 0.0);
        assert_eq!(delta, [0.0, 0.0]);
        let alpha = jacobian_transpose_step(&cols, Vec3::ZERO, &mut delta);
        assert_eq!((alpha, delta), (0.0, [0.0, 0.0]), "e = 0 gives a zero step");
    }

    #[test]
    fn undamped_dls_at_a_singular_pose_is_finite() {
        // Rank one: all columns parallel. λ = 0 would make JJᵀ singular.
        let cols = [Vec3::Y, Vec3::Y * 2.0, Vec3::Y * 0.5];
        let mut delta = [0.0; 3];
        damped_least_squares_step(&cols, Vec3::new(1.0, 1.0, 1.0), 0.0, &mut delta);
        assert!(delta.iter().all(|d| d.is_finite()), "{delta:?}");
        // The Y part of the error is what the joints can do; the step must move along it.
        let moved: Vec3 = cols.iter().zip(&delta).map(|(c, d)| *c * *d).sum();
        assert!((moved.y - 1.0).abs() < 1e-3, "moved {moved}");
        // All-zero columns give no step at all.
        damped_least_squares_step(&[Vec3::ZERO; 3], Vec3::X, 0.0, &mut delta);
        assert_eq!(delta, [0.0; 3]);
    }
}
