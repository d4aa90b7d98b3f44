//! Keeping a limb's bend: the swing of a ball-rooted chain round the line from its ball to its
//! effector, turned to the side its rest pose bends to, in closed form.
//!
//! A ball and a hinge have four degrees of freedom for a point's three: the limb can swing round
//! the line from the shoulder to the hand without the hand moving. A warm-started solve moves
//! that swing by a little each time the target moves, and the little adds up: along a periodic
//! path the steps do not return it to where it was (about 5° a cycle for a target circling
//! 10 cm at half the limb's reach), and over a walk the elbow ends pointing anywhere. Turning the
//! swing back to the rest pose's every solve makes it a function of where the target is, not of
//! the path it took there: no drift. For a chain layered over an animation the rest pose is the
//! animated pose, so the limb keeps the bend the animation gives it, as Unreal's Two Bone IK keeps
//! the animated bend plane.

use glam::{Quat, Vec3};

use crate::{Chain, Frame, JointKind};

/// The most one solve turns the swing (radians): a bend that points far from the rest pose's
/// (a cold start elsewhere, a limb straightened and bent again) comes back over a few frames,
/// never in a pop.
const MAX_SWING: f32 = 0.2;
/// Below this share of the upper bone's length off the line (the rest knee nearly on it, or the
/// limb nearly straight), the side the knee lies on is ill-defined: the turn fades out toward
/// none there, so that it stays continuous.
const CLEAR: f32 = 0.1;
/// A swing below this (radians) is not made: the bend is kept, and a settled chain is left
/// untouched.
const SETTLED: f32 = 1e-5;

/// The forward kinematics the swing needs, reused across solves.
#[derive(Clone, Debug, Default)]
pub(super) struct BendWork {
    frames: Vec<Frame>,
    pivots: Vec<Vec3>,
}

impl BendWork {
    /// Swings `chain` round the line from its first ball joint (one before its knee) to its
    /// effector, toward the side its rest pose's knee lies on (see the module's text); the
    /// effector stays where it is. A chain with no such ball, or whose rest knee or current knee
    /// lies on the line, is left as it is, as is a turn that a ball's limits would cut short
    /// enough to move the effector. Returns whether it turned the chain.
    pub(super) fn keep(&mut self, chain: &mut Chain, target: Vec3, tolerance: f32) -> bool {
        let Some(knee) = rest_knee(chain, &mut self.pivots) else {
            return false;
        };
        let frames = &mut self.frames;
        frames.resize(chain.len(), Frame::IDENTITY);
        let effector = chain.joint_frames(frames);
        let Some(ball) =
            (0..knee).find(|&j| chain.joints[j].is_ball() && chain.joints[j].weight > 0.0)
        else {
            return false;
        };
        let pivot = frames[ball].translation;
        let Some(line) = (effector - pivot).try_normalize() else {
            return false;
        };
        // The rest knee, from the ball's parent frame as it is now (the joints above the ball
        // keep their turns: the swing is the ball's).
        let mut reference = if ball == 0 {
            chain.root
        } else {
            frames[ball - 1]
        };
        for joint in &chain.joints[ball..=knee] {
            reference = reference.mul_frame(&Frame::new(joint.offset, joint.rest));
        }
        let off_line = |p: Vec3| (p - pivot) - line * (p - pivot).dot(line);
        let (bend, wanted) = (
            off_line(frames[knee].translation),
            off_line(reference.translation),
        );
        let clear = CLEAR * reference.translation.distance(pivot);
        let fade = (bend.length() / clear).min(1.0) * (wanted.length() / clear).min(1.0);
        if fade.is_nan() || fade <= 0.0 {
            return false;
        }
        let angle = line.dot(bend.cross(wanted)).atan2(bend.dot(wanted)) * fade;
        let angle = angle.clamp(-MAX_SWING, MAX_SWING);
        if angle.abs() < SETTLED {
            return false;
        }
        let JointKind::Ball { rotation, .. } = chain.joints[ball].kind else {
            return false;
        };
        // The world swing in the ball's rest frame: its frame is `parent · rest · rotation`.
        let rest_frame = frames[ball].rotation * rotation.inverse();
        let local = Quat::from_axis_angle(rest_frame.inverse() * line, angle);
        let before = chain.joints[ball];
        let error = effector.distance(target);
        chain.joints[ball].set_rotation((local * rotation).normalize());
        // A cone that cut the turn short moved the effector: keep the solve's pose instead.
        if chain.effector_position().distance(target) > error.max(tolerance) + 0.01 * tolerance {
            chain.joints[ball] = before;
            return false;
        }
        true
    }
}

/// The chain's knee at its rest pose: the joint whose pivot is farthest from both the base and
/// the effector (`None` for a chain of one joint). `pivots` is scratch.
fn rest_knee(chain: &Chain, pivots: &mut Vec<Vec3>) -> Option<usize> {
    if chain.len() < 2 {
        return None;
    }
    pivots.clear();
    let mut frame = chain.root;
    for joint in &chain.joints {
        frame = frame.mul_frame(&Frame::new(joint.offset, joint.rest));
        pivots.push(frame.translation);
    }
    let (base, effector) = (pivots[0], frame.transform_point(chain.effector));
    let clearance = |p: Vec3| p.distance(base).min(p.distance(effector));
    (1..pivots.len()).max_by(|&a, &b| clearance(pivots[a]).total_cmp(&clearance(pivots[b])))
}
