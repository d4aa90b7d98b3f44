//! A limb of two bones in closed form: a ball joint and a hinge (a shoulder and an elbow, a hip
//! and a knee), the hinge's angle from the distance to the target (the triangle), the ball's
//! rotation aiming the limb at it with the knee on a given side of the line from the ball to
//! the target. One pass, no iteration: the effector lands on a reachable target to rounding.

use glam::{Quat, Vec3};

use super::report::{SolveReport, StopReason};
use crate::{Chain, Joint, JointKind};

/// Below this, a length or an offset from a line counts as zero (in the chain's units, relative
/// to its reach).
const EPSILON: f32 = 1e-6;

/// Whether `chain` is a limb the closed form solves: a ball joint, then a hinge, both free to
/// move (weight 1), nothing else.
pub(super) fn fits(chain: &Chain) -> bool {
    chain.len() == 2 && chain.is_closed_form_limb() && chain.joints[0].is_ball()
}

/// Whether a ball's limits leave `turn` as it is. A swing cone alone is a test of the turned
/// axis against the cone's cosine; a twist range goes through the projection, compared by
/// components (`angle_between` is all rounding this close to 0).
pub(super) fn within_limits(ball: &Joint, turn: Quat) -> bool {
    match (ball.kind, ball.limits) {
        (JointKind::Ball { swing: None, .. }, None) => true,
        (
            JointKind::Ball {
                swing: Some(cone), ..
            },
            None,
        ) => {
            // (The projection's own tolerance: a turn past the cone by rounding is inside.)
            cone >= core::f32::consts::PI
                || (turn * ball.axis).dot(ball.axis) >= (cone + 1e-5).cos()
        }
        _ => {
            let admissible = ball.admissible_rotation(turn);
            (admissible - turn).length() <= 1e-5 || (admissible + turn).length() <= 1e-5
        }
    }
}

/// Solves a limb that [`fits`] toward `target`, its knee toward the side `side` points to (a
/// world direction, seen across the line from the ball to the target); within `tolerance` of
/// the target it is converged. `None`, with the chain as it was, where the closed form does not
/// apply: the ball's limits would cut its turn, the elbow does not change the limb's length.
///
/// The limbs of the common case go through the kernel the SIMD lanes run (`limb_kernel`)
/// first; this is the closed form of the others (no exact elbow angle within the limits, a
/// straight limb, a turn at the edge of the ball's limits or past them).
pub(super) fn solve(
    chain: &mut Chain,
    target: Vec3,
    side: Vec3,
    tolerance: f32,
) -> Option<SolveReport> {
    let (ball, hinge) = (chain.joints[0], chain.joints[1]);
    let JointKind::Ball { rotation, .. } = ball.kind else {
        return None;
    };
    let initial_error = chain.effector_position().distance(target);
    let reach = chain.reach();
    let base = chain.root.transform_point(ball.offset);
    // In the ball's turned frame: the knee at `u`, the effector at `u + R(a, θ) w`.
    let (u, a, w) = (
        hinge.offset,
        hinge.rest * hinge.axis,
        hinge.rest * chain.effector,
    );
    let along = a * a.dot(w);
    let across = w - along;
    // |u + R(a, θ) w|² = c + x cos θ + y sin θ.
    let c = u.length_squared() + w.length_squared() + 2.0 * u.dot(along);
    let (x, y) = (2.0 * u.dot(across), 2.0 * u.dot(a.cross(across)));
    let swing = x.hypot(y);
    if swing <= EPSILON * reach * reach {
        return None;
    }
    let phase = y.atan2(x);
    let distance = target.distance(base);
    let angle = elbow_angle(&hinge, distance, c, swing, phase, None);
    let bent = u + Quat::from_axis_angle(a, angle) * w;
    // The ball's world frame: the limb's line turned onto the target's, then round it so that
    // the knee lies toward `side`.
    let line = (target - base)
        .try_normalize()
        .or_else(|| side.try_normalize())?;
    let aim = shortest_arc(bent.try_normalize()?, line);
    let knee = aim * u;
    let off = |v: Vec3| v - line * v.dot(line);
    let (mut bend, wanted) = (off(knee), off(side));
    if bend.length() <= EPSILON * reach
        && let Some(sign) = super::bend::bend_sign(&hinge)
    {
        // Straight: the side the knee would go to as it bends (the roll keeps the hinge's
        // axis where the side asks, so a stretched limb does not spin about its line).
        bend = off(aim * (-sign * a.cross(Quat::from_axis_angle(a, angle) * w)));
    }
    let parent = chain.root.rotation * ball.rest;
    let roll = if bend.length() > EPSILON * reach && wanted.length() > EPSILON {
        line.dot(bend.cross(wanted)).atan2(bend.dot(wanted))
    } else {
        // No side to turn to: the roll nearest the ball's present one.
        let now = (parent * rotation) * aim.inverse();
        2.0 * line.dot(now.xyz()).atan2(now.w)
    };
    let world = Quat::from_axis_angle(line, roll) * aim;
    let turn = (parent.inverse() * world).normalize();
    // A ball with limits that would cut this turn: the iterative solve handles it.
    if !within_limits(&chain.joints[0], turn) {
        return None;
    }
    // (Its sign kept nearest the last, as every solve keeps a ball's.) A turn strictly inside
    // a lone swing cone, or without limits, is not projected again.
    let ball = &mut chain.joints[0];
    match ball.kind {
        JointKind::Ball { swing: None, .. } if ball.limits.is_none() => {
            ball.set_admissible_rotation(turn);
        }
        JointKind::Ball {
            swing: Some(cone), ..
        } if ball.limits.is_none() && (turn * ball.axis).dot(ball.axis) >= cone.cos() => {
            ball.set_admissible_rotation(turn);
        }
        _ => ball.set_rotation(turn),
    }
    chain.joints[1].angle = angle;
    Some(one_pass(chain, target, distance, initial_error, tolerance))
}

/// The report of a closed-form solve that left `chain` posed for `target` (`distance` from the
/// chain's base), in one pass: converged within `tolerance`, else unreachable where the target
/// lies beyond the reach or inside the inner reach, else stalled (a limit on the knee keeps it
/// from the length the target needs, or the chain cannot leave its plane).
pub(super) fn one_pass(
    chain: &Chain,
    target: Vec3,
    distance: f32,
    initial_error: f32,
    tolerance: f32,
) -> SolveReport {
    let effector = chain.effector_position();
    let error = effector.distance(target);
    let stop = if error <= tolerance {
        StopReason::Converged
    } else if distance > chain.reach() || distance < chain.inner_reach() {
        StopReason::Unreachable
    } else {
        StopReason::Stalled
    };
    SolveReport {
        iterations: 1,
        initial_error,
        error,
        stop,
        effector,
        rotation_error: f32::NAN,
    }
}

/// The elbow angle whose limb length, `√(c + swing·cos(θ − phase))`, is nearest `distance`,
/// within the hinge's limits: of the two exact solutions the one inside the limits (of two,
/// the one bending the `wanted` way, the sign of `sin(θ − phase)`, else the one nearest the
/// present angle), else the admissible angle whose length comes nearest.
pub(super) fn elbow_angle(
    hinge: &crate::Joint,
    distance: f32,
    c: f32,
    swing: f32,
    phase: f32,
    wanted: Option<f32>,
) -> f32 {
    let now = hinge.angle;
    // An angle as the hinge holds it: inside its limits' turn (then clamped), or, without
    // limits, the turn nearest the present angle (so that it stays continuous past ±π).
    let near_now = |theta: f32| match hinge.limits {
        Some(limits) => {
            let middle = 0.5 * (limits.min + limits.max);
            limits.clamp(middle + crate::wrap_angle(theta - middle))
        }
        None => now + crate::wrap_angle(theta - now),
    };
    let length = |theta: f32| (c + swing * (theta - phase).cos()).max(0.0).sqrt();
    let cosine = (distance * distance - c) / swing;
    let mut candidates: [Option<f32>; 6] = [None; 6];
    if (-1.0..=1.0).contains(&cosine) {
        let spread = cosine.acos();
        // Most solves: an exact angle the limits allow. It has no miss, so it wins over every
        // other candidate below (lengths within a micron tie, and only an exact angle comes
        // that near); of two, the nearer the present angle.
        let unclamped = |theta: f32| match hinge.limits {
            Some(limits) => {
                let middle = 0.5 * (limits.min + limits.max);
                let theta = middle + crate::wrap_angle(theta - middle);
                limits.contains(theta).then_some(theta)
            }
            None => Some(now + crate::wrap_angle(theta - now)),
        };
        let away = |theta: f32| crate::wrap_angle(theta - now).abs();
        match (unclamped(phase + spread), unclamped(phase - spread)) {
            // (`a` bends the positive way, `b` the negative.)
            (Some(a), Some(b)) => {
                return match wanted {
                    Some(side) if side > 0.0 => a,
                    Some(_) => b,
                    None if away(b) < away(a) => b,
                    None => a,
                };
            }
            (Some(a), None) | (None, Some(a)) => return a,
            (None, None) => {}
        }
        candidates[0] = Some(near_now(phase + spread));
        candidates[1] = Some(near_now(phase - spread));
    }
    // Where no exact angle is allowed: the longest and shortest limb, and the limits.
    candidates[2] = Some(near_now(phase));
    candidates[3] = Some(near_now(phase + core::f32::consts::PI));
    if let Some(limits) = hinge.limits {
        candidates[4] = Some(limits.min);
        candidates[5] = Some(limits.max);
    }
    let score = |theta: f32| {
        let miss = (length(theta) - distance).abs();
        (miss, crate::wrap_angle(theta - now).abs())
    };
    candidates
        .into_iter()
        .flatten()
        .map(near_now)
        .min_by(|&p, &q| {
            let (a, b) = (score(p), score(q));
            // Lengths within a micron of each other are a tie, decided by continuity.
            if (a.0 - b.0).abs() > 1e-6 {
                a.0.total_cmp(&b.0)
            } else {
                a.1.total_cmp(&b.1)
            }
        })
        .unwrap_or(now)
}

/// The shortest rotation taking the unit vector `from` onto `to`, accurate at every angle (the
/// usual half-way quaternion loses its precision near 0 and near π, where it is taken as
/// exactly 0 or π, a few tenths of a milliradian off).
pub(super) fn shortest_arc(from: Vec3, to: Vec3) -> Quat {
    let across = from.cross(to);
    let sine = across.length();
    let cosine = from.dot(to);
    if sine <= 1e-12 {
        return if cosine > 0.0 {
            Quat::IDENTITY
        } else {
            Quat::from_axis_angle(from.any_orthonormal_vector(), core::f32::consts::PI)
        };
    }
    Quat::from_axis_angle(across / sine, sine.atan2(cosine))
}
