//! How freely the effector can move from a pose: the manipulability ellipsoid of `JJᵀ`.

use glam::{Mat3, Vec3};

/// The velocity ellipsoid at the effector: joint speeds of unit norm move the effector inside an
/// ellipsoid whose axes are the eigenvectors of `JJᵀ` and whose radii are the singular values of
/// `J`. A radius near zero means a singular pose: the effector cannot move that way.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Manipulability {
    /// Unit axes of the ellipsoid, largest radius first. They are orthonormal.
    pub axes: [Vec3; 3],
    /// Radii along [`axes`](Self::axes): the singular values of `J`, descending.
    pub radii: [f32; 3],
}

impl Manipulability {
    /// The ellipsoid of a positional Jacobian given as its columns
    /// ([`Chain::jacobian`](crate::Chain::jacobian)).
    ///
    /// # Example
    /// ```
    /// use jacobian_ik::{Chain, Frame, Manipulability, glam::Vec3};
    ///
    /// let mut arm = Chain::arm([1.0, 0.8, 0.6]);
    /// arm.set_angles(&[0.0, 0.3, 0.6, 0.4]);
    /// let mut frames = [Frame::IDENTITY; 4];
    /// let mut columns = [Vec3::ZERO; 4];
    /// let effector = arm.joint_frames(&mut frames);
    /// arm.jacobian(&frames, effector, &mut columns);
    /// let m = Manipulability::from_columns(&columns);
    /// assert!(m.radii[0] >= m.radii[1] && m.radii[1] >= m.radii[2] && m.radii[2] > 0.0);
    /// ```
    #[must_use]
    pub fn from_columns(columns: &[Vec3]) -> Self {
        let mut jjt = Mat3::ZERO;
        for c in columns {
            jjt.x_axis += *c * c.x;
            jjt.y_axis += *c * c.y;
            jjt.z_axis += *c * c.z;
        }
        let (values, vectors) = symmetric_eigen(jjt);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
        Self {
            axes: order.map(|i| vectors.col(i)),
            radii: order.map(|i| values[i].max(0.0).sqrt()),
        }
    }

    /// Yoshikawa's measure `√det(JJᵀ)`: the ellipsoid's volume up to a constant; 0 at a singular
    /// pose.
    #[must_use]
    pub fn measure(&self) -> f32 {
        self.radii.iter().product()
    }
}

/// Eigenvalues and eigenvectors (as columns) of a symmetric 3×3 matrix, by cyclic Jacobi
/// rotations: robust for the small, possibly rank-deficient matrices `JJᵀ` is.
#[allow(clippy::needless_range_loop)] // the rotations read best with matrix indices
fn symmetric_eigen(m: Mat3) -> ([f32; 3], Mat3) {
    let mut a = m.to_cols_array_2d();
    let mut v = Mat3::IDENTITY.to_cols_array_2d();
    for _sweep in 0..32 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        let scale = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if off <= 1e-14 * scale || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() <= f32::MIN_POSITIVE {
                continue;
            }
            // The rotation that zeroes a[p][q] (Golub & Van Loan, symmetric Schur).
            let tau = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = tau.signum() / (tau.abs() + (1.0 + tau * tau).sqrt());
            let c = 1.0 / (1.0 + t * t).sqrt();
            let s = t * c;
            for k in 0..3 {
                let (akp, akq) = (a[k][p], a[k][q]);
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[p][k], a[q][k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    // `v` holds columns as `[column][row]` in glam's layout; the eigenvectors are its columns.
    ([a[0][0], a[1][1], a[2][2]], transpose_back(v))
}

/// `v` was rotated as if indexed `[row][column]`; glam's `from_cols_array_2d` reads
/// `[column][row]`, so the eigenvectors (columns of the accumulated rotation) need a transpose.
fn transpose_back(v: [[f32; 3]; 3]) -> Mat3 {
    Mat3::from_cols_array_2d(&v).transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    fn check(m: Mat3) {
        let (values, vectors) = symmetric_eigen(m);
        for (i, &value) in values.iter().enumerate() {
            let v = vectors.col(i);
            assert!(
                (v.length() - 1.0).abs() < 1e-4,
                "eigenvector {i} not unit: {v}"
            );
            let residual = m * v - v * value;
            assert!(
                residual.length() < 1e-4 * (1.0 + value.abs()),
                "A v ≠ λ v for {i}: {residual}"
            );
        }
    }

    #[test]
    fn eigen_decomposition_satisfies_av_equals_lambda_v() {
        check(Mat3::from_diagonal(Vec3::new(3.0, 1.0, 2.0)));
        let r = Mat3::from_quat(Quat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 0.7));
        check(r * Mat3::from_diagonal(Vec3::new(4.0, 0.5, 0.0)) * r.transpose());
        check(Mat3::ZERO);
        check(Mat3::from_cols(
            Vec3::new(2.0, 1.0, 0.0),
            Vec3::new(1.0, 2.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        ));
    }

    #[test]
    fn ellipsoid_radii_are_the_singular_values() {
        // Columns along the axes with lengths 3, 2 and 0: radii 3, 2, 0 in that order.
        let m = Manipulability::from_columns(&[Vec3::Y * 2.0, Vec3::X * 3.0, Vec3::ZERO]);
        assert!((m.radii[0] - 3.0).abs() < 1e-5 && (m.radii[1] - 2.0).abs() < 1e-5);
        assert!(m.radii[2].abs() < 1e-5 && m.measure().abs() < 1e-5);
        assert!(m.axes[0].dot(Vec3::X).abs() > 0.9999 && m.axes[1].dot(Vec3::Y).abs() > 0.9999);
    }
}
