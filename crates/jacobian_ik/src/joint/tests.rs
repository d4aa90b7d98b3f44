//! The joint's own tests: the half-angle polynomials, the blend of a ball's turn, the sign
//! of a ball's quaternion.

use super::*;

/// The angle between two rotations (atan2: exact near 0).
fn angle(a: Quat, b: Quat) -> f32 {
    let d = a.inverse() * b;
    2.0 * Vec3::new(d.x, d.y, d.z).length().atan2(d.w.abs())
}

/// A ball's turn growing past π, its quaternion continuous (`w` through 0): the scaled turn
/// moves as little as the turn does, where the short way round would flip it.
#[test]
fn a_scaled_ball_turn_is_continuous_through_pi() {
    let axis = Vec3::new(0.2, 1.0, -0.3).normalize();
    for weight in [0.25, 0.5, 0.75] {
        let at = |turned: f32| {
            Joint::ball(Vec3::ZERO, Vec3::X)
                .with_rotation(Quat::from_axis_angle(axis, turned))
                .scaled(weight)
                .turn()
        };
        let mut last = at(2.8);
        for k in 1..=80 {
            let turned = 2.8 + 0.01 * k as f32;
            let now = at(turned);
            let moved = angle(now, last);
            assert!(
                moved < 0.011 * weight + 1e-4,
                "weight {weight}, turn {turned}: the scaled turn moved {moved}"
            );
            let expected = Quat::from_axis_angle(axis, turned * weight);
            assert!(angle(now, expected) < 1e-4, "turn {turned}");
            last = now;
        }
    }
}

/// `set_rotation` keeps the sign of the quaternion it had, also where the projection into
/// limits hands back the other one.
#[test]
fn set_rotation_keeps_the_quaternion_continuous() {
    let mut joint = Joint::ball(Vec3::ZERO, Vec3::X).with_limits(-0.5, 0.5);
    let swing = Quat::from_rotation_z(3.1);
    joint.set_rotation(swing);
    let before = joint.turn();
    // Past π about Z (`w < 0`) and twisted past the limit: projected, canonical `w ≥ 0`.
    let wanted = Quat::from_rotation_z(3.2) * Quat::from_rotation_x(0.8);
    joint.set_rotation(wanted);
    let after = joint.turn();
    assert!(after.dot(before) > 0.9, "{before} then {after}");
    assert!(angle(after, joint.admissible_rotation(wanted)) < 1e-5);
}

#[test]
fn half_angle_sin_cos_matches_the_library() {
    let mut worst = 0.0f64;
    for i in -20_000..=20_000 {
        let angle = i as f32 * (PI / 20_000.0) * 1.2; // a little past ±π too
        let (s, c) = half_angle_sin_cos(angle);
        let (es, ec) = (0.5 * f64::from(angle)).sin_cos();
        worst = worst
            .max((f64::from(s) - es).abs())
            .max((f64::from(c) - ec).abs());
    }
    assert!(worst < 2e-7, "worst error {worst:e}");
}
