//! How freely the effector can move from a pose: the manipulability ellipsoid of `JJᵀ`.

use glam::Vec3;

use crate::TaskSvd;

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
        // The ellipsoid is the Jacobian's SVD: axes uᵢ, radii σᵢ.
        let svd = TaskSvd::new(columns);
        Self {
            axes: svd.u,
            radii: svd.sigma,
        }
    }

    /// Yoshikawa's measure `√det(JJᵀ)`: the ellipsoid's volume up to a constant; 0 at a singular
    /// pose.
    #[must_use]
    pub fn measure(&self) -> f32 {
        self.radii.iter().product()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ellipsoid_radii_are_the_singular_values() {
        // Columns along the axes with lengths 3, 2 and 0: radii 3, 2, 0 in that order.
        let m = Manipulability::from_columns(&[Vec3::Y * 2.0, Vec3::X * 3.0, Vec3::ZERO]);
        assert!((m.radii[0] - 3.0).abs() < 1e-5 && (m.radii[1] - 2.0).abs() < 1e-5);
        assert!(m.radii[2].abs() < 1e-5 && m.measure().abs() < 1e-5);
        assert!(m.axes[0].dot(Vec3::X).abs() > 0.9999 && m.axes[1].dot(Vec3::Y).abs() > 0.9999);
    }
}
