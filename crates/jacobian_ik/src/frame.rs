//! Rigid frames: a rotation and a translation, no scale.

#[cfg(feature = "bevy_reflect")]
use bevy_reflect::std_traits::ReflectDefault;
use glam::{Quat, Vec3};

/// A rigid transform: rotate by [`rotation`](Self::rotation), then move by
/// [`translation`](Self::translation).
///
/// It is the frame of a joint or of a chain's root in world space. It has no scale on purpose: a
/// revolute Jacobian (`aᵢ × (p − pᵢ)`) is only valid for rigid motion.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "bevy_reflect", derive(bevy_reflect::Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Debug, PartialEq, Default))]
pub struct Frame {
    /// Where the frame's origin is.
    pub translation: Vec3,
    /// How the frame is turned. Kept normalized.
    pub rotation: Quat,
}

impl Default for Frame {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Frame {
    /// The frame at the origin, not rotated.
    pub const IDENTITY: Self = Self {
        translation: Vec3::ZERO,
        rotation: Quat::IDENTITY,
    };

    /// A frame from its translation and rotation.
    #[inline]
    #[must_use]
    pub const fn new(translation: Vec3, rotation: Quat) -> Self {
        Self {
            translation,
            rotation,
        }
    }

    /// A frame that only moves.
    #[inline]
    #[must_use]
    pub const fn from_translation(translation: Vec3) -> Self {
        Self::new(translation, Quat::IDENTITY)
    }

    /// Maps a point given in this frame to the parent space.
    #[inline]
    #[must_use]
    pub fn transform_point(&self, point: Vec3) -> Vec3 {
        self.translation + self.rotation * point
    }

    /// `self * child`: the child frame, given in this frame, expressed in the parent space.
    #[inline]
    #[must_use]
    pub fn mul_frame(&self, child: &Frame) -> Frame {
        Frame {
            translation: self.transform_point(child.translation),
            rotation: self.rotation * child.rotation,
        }
    }

    /// Whether every component is finite.
    #[inline]
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.translation.is_finite() && self.rotation.is_finite()
    }
}

impl core::ops::Mul for Frame {
    type Output = Frame;

    #[inline]
    fn mul(self, rhs: Frame) -> Frame {
        self.mul_frame(&rhs)
    }
}
