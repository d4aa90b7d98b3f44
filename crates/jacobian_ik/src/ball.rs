//! Ball joints' rotations: the exponential-map update, the swing-twist split about the bone,
//! and the projection of a rotation into a swing cone and a twist range.

use glam::{Quat, Vec3};

use crate::bounds::{AngleLimits, wrap_angle};

/// A ball joint's rotation split about its twist axis `axis` (the bone): `rotation = swing ·
/// twist`, where `twist` turns about `axis` and `swing` about an axis perpendicular to it.
/// Returns the swing's angle in `[0, π]` (the angle between `axis` and `rotation · axis`) and
/// the twist's signed angle in `[-π, π]`.
///
/// # Example
/// ```
/// use jacobian_ik::{glam::{Quat, Vec3}, swing_twist};
///
/// let twist = Quat::from_rotation_y(0.4);
/// let swing = Quat::from_rotation_x(0.7);
/// let (s, t) = swing_twist(swing * twist, Vec3::Y);
/// assert!((s - 0.7).abs() < 1e-5 && (t - 0.4).abs() < 1e-5);
/// ```
#[must_use]
pub fn swing_twist(rotation: Quat, axis: Vec3) -> (f32, f32) {
    let q = if rotation.w < 0.0 {
        -rotation
    } else {
        rotation
    };
    let along = Vec3::new(q.x, q.y, q.z).dot(axis);
    // |swing.w| = √(w² + along²): the swing's half-angle cosine.
    let swing = 2.0 * (q.w * q.w + along * along).sqrt().min(1.0).acos();
    let twist = 2.0 * along.atan2(q.w);
    (swing, wrap_angle(twist))
}

/// `rotation` brought inside a swing cone of half-angle `swing` about `axis` and a `twist`
/// range about it (either may be absent): the twist clamped into its range, the swing turned
/// back onto the cone about its own axis. A rotation inside both is returned as it is.
#[must_use]
pub fn project_into_limits(
    rotation: Quat,
    axis: Vec3,
    swing: Option<f32>,
    twist: Option<AngleLimits>,
) -> Quat {
    let q = if rotation.w < 0.0 {
        -rotation
    } else {
        rotation
    };
    let along = Vec3::new(q.x, q.y, q.z).dot(axis);
    let twist_angle = wrap_angle(2.0 * along.atan2(q.w));
    let twist_q = Quat::from_axis_angle(axis, twist_angle);
    let swing_q = q * twist_q.conjugate();
    let swing_angle = 2.0 * swing_q.w.clamp(-1.0, 1.0).acos();
    let twist_ok = twist.is_none_or(|l| l.contains(twist_angle));
    let swing_ok = swing.is_none_or(|s| swing_angle <= s);
    if twist_ok && swing_ok {
        return rotation;
    }
    let twist_q = match twist {
        Some(l) if !twist_ok => Quat::from_axis_angle(axis, l.clamp(twist_angle)),
        _ => twist_q,
    };
    let swing_q = match swing {
        Some(s) if !swing_ok => {
            let swing_axis = Vec3::new(swing_q.x, swing_q.y, swing_q.z).normalize_or_zero();
            if swing_axis == Vec3::ZERO {
                Quat::IDENTITY
            } else {
                Quat::from_axis_angle(swing_axis, s)
            }
        }
        _ => swing_q,
    };
    (swing_q * twist_q).normalize()
}

/// `rotation` turned by the rotation vector `omega` in its own frame, through the exponential
/// map (`rotation · exp(ω)`), renormalized so that rounding never builds up.
#[inline]
#[must_use]
pub(crate) fn turned(rotation: Quat, omega: Vec3) -> Quat {
    (rotation * Quat::from_scaled_axis(omega)).normalize()
}

/// The rotation vector of `rotation` (the inverse of the exponential map), the short way round.
#[inline]
#[must_use]
pub(crate) fn log(rotation: Quat) -> Vec3 {
    let q = if rotation.w < 0.0 {
        -rotation
    } else {
        rotation
    };
    q.to_scaled_axis()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn swing_twist_recovers_its_parts_whatever_the_axis() {
        let axis = Vec3::new(0.3, 0.8, -0.2).normalize();
        let perpendicular = axis.any_orthonormal_vector();
        for (s, t) in [
            (0.0, 0.0),
            (0.5, -1.0),
            (1.4, 2.5),
            (2.9, -3.0),
            (0.01, 0.02),
        ] {
            let q = Quat::from_axis_angle(perpendicular, s) * Quat::from_axis_angle(axis, t);
            let (swing, twist) = swing_twist(q, axis);
            assert!((swing - s).abs() < 1e-4, "swing {swing} for {s}");
            assert!((twist - t).abs() < 1e-4, "twist {twist} for {t}");
            let (swing, twist) = swing_twist(-q, axis);
            assert!(
                (swing - s).abs() < 1e-4 && (twist - t).abs() < 1e-4,
                "q ≡ −q"
            );
        }
    }

    #[test]
    fn projection_holds_the_limits_and_keeps_what_is_inside() {
        let axis = Vec3::Y;
        let twist = Some(AngleLimits::new(-0.5, 0.3));
        let inside = Quat::from_rotation_x(0.4) * Quat::from_rotation_y(0.1);
        assert_eq!(project_into_limits(inside, axis, Some(1.0), twist), inside);
        let outside = Quat::from_rotation_z(1.6) * Quat::from_rotation_y(-1.2);
        let projected = project_into_limits(outside, axis, Some(1.0), twist);
        let (s, t) = swing_twist(projected, axis);
        assert!((s - 1.0).abs() < 1e-4 && (t + 0.5).abs() < 1e-4, "{s} {t}");
        // The swing keeps its direction: the bone still leans toward −X.
        assert!((projected * axis).x < -0.8);
    }
}
