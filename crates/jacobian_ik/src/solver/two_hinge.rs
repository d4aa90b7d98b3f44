//! A limb of two hinges about parallel axes (a finger's last two joints, a planar leg) in closed
//! form. Such a limb moves in a plane across the axis: the target's component along the axis is
//! out of its reach, and the nearest pose is the one whose effector lands on the target's
//! projection into that plane: the second hinge's angle from the triangle, the first's turning
//! the limb onto the projection, the bend on the side the pole or the rest pose asks for.

use glam::{Quat, Vec3};

use super::report::SolveReport;
use super::two_bone::{elbow_angle, one_pass};
use crate::{Chain, wrap_angle};

/// Below this, a length counts as zero (relative to the limb's reach).
const EPSILON: f32 = 1e-6;

/// Solves a [hinge pair](Chain::is_hinge_pair) toward `target`, its bend toward `side` (a
/// direction from the first joint; `None`: the side the rest pose bends to, else the one
/// nearest the present angle); within `tolerance` of the target it is converged. `None`, with
/// the chain as it was, where the closed form does not apply: the first hinge's limits would
/// cut its turn, or the limb's plane holds no direction to turn to.
pub(super) fn solve(
    chain: &mut Chain,
    target: Vec3,
    side: Option<Vec3>,
    tolerance: f32,
) -> Option<SolveReport> {
    let (first, second) = (chain.joints[0], chain.joints[1]);
    let initial_error = chain.effector_position().distance(target);
    let reach = chain.reach();
    // Everything in the first hinge's frame at angle 0 (its pivot the origin): the axis `k`,
    // the knee at `u`, the effector at `u + R(a, θ) w` with `a` the second axis (±k).
    let frame = chain.root.rotation * first.rest;
    let pivot = chain.root.transform_point(first.offset);
    let to_local = |p: Vec3| frame.inverse() * (p - pivot);
    let k = first.axis.normalize();
    let flat = |v: Vec3| v - k * v.dot(k);
    let (a, u, w) = (
        second.rest * second.axis,
        flat(second.offset),
        flat(second.rest * chain.effector),
    );
    // |u + R(a, θ) w|² in the plane = c + x cos θ + y sin θ.
    let c = u.length_squared() + w.length_squared();
    let (x, y) = (2.0 * u.dot(w), 2.0 * u.dot(a.cross(w)));
    let swing = x.hypot(y);
    let goal = flat(to_local(target));
    if swing <= EPSILON * reach * reach || goal.length() <= EPSILON * reach {
        return None;
    }
    let phase = y.atan2(x);
    let distance = goal.length();
    // The bend's sign: `sin(θ − phase)` is positive on one side of the straight limb.
    let bent = |theta: f32| (theta - phase).sin();
    let wanted = match side {
        Some(side) => {
            // The knee toward the pole, seen across the line from the pivot to the goal: the
            // knee lies on the side `k · (goal × knee)` of it, which is `−(k · a) sin(θ − phase)`
            // for the limb turned onto the goal.
            let pole = flat(frame.inverse() * side);
            let across = k.cross(goal).dot(pole);
            (across.abs() > EPSILON * reach).then(|| -across * k.dot(a))
        }
        None => Some(bent(0.0)).filter(|s| s.abs() > EPSILON),
    };
    let elbow = elbow_angle(&second, distance, c, swing, phase, wanted);
    let limb = u + Quat::from_axis_angle(a, elbow) * w;
    let turn = k.dot(limb.cross(goal)).atan2(limb.dot(goal));
    let first_angle = first.angle + wrap_angle(turn - first.angle);
    if first.limits.is_some_and(|l| !l.contains(first_angle)) {
        return None;
    }
    chain.joints[0].angle = first_angle;
    chain.joints[1].angle = elbow;
    let distance = target.distance(pivot);
    Some(one_pass(chain, target, distance, initial_error, tolerance))
}
