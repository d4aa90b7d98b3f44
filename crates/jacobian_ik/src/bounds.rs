//! Bounds on the numbers a chain holds: angle ranges, angles wrapped into one turn, and the
//! largest coordinate accepted anywhere.

use core::f32::consts::PI;

/// Largest absolute coordinate accepted for targets, roots and offsets. Beyond it squared
/// distances would overflow `f32`.
pub const MAX_COORDINATE: f32 = 1e15;

/// Inclusive bounds on a joint's angle, in radians, measured from the joint's rest rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "bevy_reflect", derive(bevy_reflect::Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Debug, PartialEq))]
pub struct AngleLimits {
    /// The smallest angle the joint may take.
    pub min: f32,
    /// The largest angle the joint may take.
    pub max: f32,
}

impl AngleLimits {
    /// Limits from `min` to `max` (radians).
    #[inline]
    #[must_use]
    pub const fn new(min: f32, max: f32) -> Self {
        Self { min, max }
    }

    /// `angle` moved inside the limits.
    #[inline]
    #[must_use]
    pub fn clamp(&self, angle: f32) -> f32 {
        angle.clamp(self.min, self.max)
    }

    /// Whether `angle` lies inside the limits.
    #[inline]
    #[must_use]
    pub fn contains(&self, angle: f32) -> bool {
        (self.min..=self.max).contains(&angle)
    }

    pub(crate) fn is_valid(&self) -> bool {
        self.min.is_finite() && self.max.is_finite() && self.min <= self.max
    }
}

/// `angle` wrapped into `[-π, π]`.
#[inline]
#[must_use]
pub fn wrap_angle(angle: f32) -> f32 {
    if (-PI..=PI).contains(&angle) {
        angle
    } else if (-3.0 * PI..=3.0 * PI).contains(&angle) {
        // One turn off, as a sum of two wrapped angles is: no division needed.
        if angle > 0.0 {
            angle - 2.0 * PI
        } else {
            angle + 2.0 * PI
        }
    } else {
        (angle + PI).rem_euclid(2.0 * PI) - PI
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_keeps_the_turn_and_bounds_the_value() {
        for &a in &[
            0.0f32, 1.0, -3.0, 3.5, -3.5, 6.0, -9.0, 9.42, -9.42, -7.0, 100.0, -1000.25,
        ] {
            let w = wrap_angle(a);
            assert!(
                (-PI..=PI).contains(&w),
                "wrap_angle({a}) = {w} is outside [-π, π]"
            );
            let (s0, c0) = a.sin_cos();
            let (s1, c1) = w.sin_cos();
            assert!(
                (s0 - s1).abs() < 1e-3 && (c0 - c1).abs() < 1e-3,
                "wrap_angle({a}) = {w} is another turn"
            );
        }
    }
}
