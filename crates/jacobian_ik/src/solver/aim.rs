//! A lone ball joint aimed in closed form (a neck turning a point ahead of the face toward
//! what it looks at): the shortest arc from the rest pose's direction to the effector onto the
//! direction to the target, clamped to the ball's cone when the effector lies along its axis
//! (else, where the limits bind, the iterative solve runs). The arc is taken from the rest pose,
//! not from the present turn, so the roll about the line of sight never wanders from solve to
//! solve.

use glam::Vec3;

use super::report::SolveReport;
use super::two_bone::{one_pass, shortest_arc, within_limits};
use crate::Chain;

/// Aims a chain of one ball (free to move, weight 1) at `target`; within `tolerance` of it is
/// converged, and a target at another distance than the effector's from the pivot gets the
/// effector on the line to it. `None` where the aim has no direction (the effector on the
/// pivot, the target on it), or where the ball's limits bind with the effector off its axis.
pub(super) fn solve(chain: &mut Chain, target: Vec3, tolerance: f32) -> Option<SolveReport> {
    let ball = chain.joints[0];
    let initial_error = chain.effector_position().distance(target);
    let pivot = chain.root.transform_point(ball.offset);
    let parent = chain.root.rotation * ball.rest;
    let from = chain.effector.try_normalize()?;
    let toward = (parent.inverse() * (target - pivot)).try_normalize()?;
    let arc = shortest_arc(from, toward);
    let turn = if within_limits(&ball, arc) {
        arc
    } else if from.cross(ball.axis).length() <= 1e-6 {
        // Past the limits, with the effector along the ball's axis: the swing toward the target
        // as far as the cone allows is the nearest the effector gets (its twist moves nothing).
        ball.admissible_rotation(arc).normalize()
    } else {
        // Off the axis, the twist could bring it nearer: the iterative solve finds how near.
        return None;
    };
    chain.joints[0].set_admissible_rotation(turn);
    let distance = target.distance(pivot);
    Some(one_pass(chain, target, distance, initial_error, tolerance))
}
