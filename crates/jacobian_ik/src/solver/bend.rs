//! Keeping a limb's bend: the swing of a ball-rooted chain round the line from its ball to its
//! effector, turned to the side its rest pose bends to, in closed form; and, for a stretched
//! chain of balls, each ball's twist about the line to the effector taken out.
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

use crate::{Chain, Frame, Joint, JointKind};

/// The most one solve turns the swing (radians): a bend that points far from the rest pose's
/// (a cold start elsewhere, a limb straightened and bent again) comes back over a few frames,
/// never in a pop.
const MAX_SWING: f32 = 0.2;
/// Below this share of the upper bone's length off the line (the rest knee nearly on it, or the
/// limb nearly straight), the side the knee lies on is ill-defined: the turn fades out toward
/// none there, so that it stays continuous.
pub(super) const CLEAR: f32 = 0.1;
/// A swing below this (radians) is not made: the bend is kept, and a settled chain is left
/// untouched.
const SETTLED: f32 = 1e-5;

/// The forward kinematics the swing needs, reused across solves.
#[derive(Clone, Debug, Default)]
pub(super) struct BendWork {
    frames: Vec<Frame>,
    pivots: Vec<Vec3>,
    /// The joints as [`save`](Self::save) found them.
    saved: Vec<crate::Joint>,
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
        let Some((side, rest_knee)) = rest_side(chain, frames, ball, knee) else {
            return false;
        };
        let off_line = |p: Vec3| (p - pivot) - line * (p - pivot).dot(line);
        let (bend, wanted) = (off_line(frames[knee].translation), off_line(pivot + side));
        let clear = CLEAR * rest_knee.translation.distance(pivot);
        let fade = (bend.length() / clear).min(1.0) * (wanted.length() / CLEAR).min(1.0);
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
        let error = effector.distance(target);
        turn_holding(chain, ball, local * rotation, error, target, tolerance)
    }
}

/// Sets ball `ball`'s turn to `turn` (inside its limits), unless that moves the effector away
/// from `target` (it was `error` off): a cone that cut a turn about the line through the
/// effector short moved it, and the pose is put back. Returns whether the turn was kept.
fn turn_holding(
    chain: &mut Chain,
    ball: usize,
    turn: Quat,
    error: f32,
    target: Vec3,
    tolerance: f32,
) -> bool {
    let before = chain.joints[ball];
    chain.joints[ball].set_rotation(turn.normalize());
    if chain.effector_position().distance(target) > error.max(tolerance) + 0.01 * tolerance {
        chain.joints[ball] = before;
        return false;
    }
    true
}

/// The side the rest pose's knee bends to (see [`bend_side`]), and the rest knee's frame: the
/// rest pose from joint `ball` down, from the ball's parent frame as `frames` has it now (the
/// joints above the ball keep their turns: the swing is the ball's).
pub(super) fn rest_side(
    chain: &Chain,
    frames: &[Frame],
    ball: usize,
    knee: usize,
) -> Option<(Vec3, Frame)> {
    let mut reference = if ball == 0 {
        chain.root
    } else {
        frames[ball - 1]
    };
    let mut rest_knee = reference;
    for (j, joint) in chain.joints.iter().enumerate().skip(ball) {
        reference = reference.mul_frame(&Frame::new(joint.offset, joint.rest));
        if j == knee {
            rest_knee = reference;
        }
    }
    let pivot = if ball == 0 {
        chain.root.transform_point(chain.joints[0].offset)
    } else {
        frames[ball - 1].transform_point(chain.joints[ball].offset)
    };
    let rest_effector = reference.transform_point(chain.effector);
    bend_side(chain, knee, pivot, &rest_knee, rest_effector).map(|side| (side, rest_knee))
}

/// The side the rest pose's knee bends to, as a unit vector: the knee's offset from the rest
/// pose's own line from the ball's `pivot` to its effector. Where the rest pose is nearly
/// straight, that offset fades into the side a knee hinge bends to (against the turn its
/// limits allow the bone below: a knee that bends the shin back comes forward), so that a
/// limb the animation straightens keeps its side; without such a hinge it is shorter the
/// straighter the pose. `None` where neither says.
fn bend_side(
    chain: &Chain,
    knee: usize,
    pivot: Vec3,
    rest_knee: &Frame,
    rest_effector: Vec3,
) -> Option<Vec3> {
    let joint = &chain.joints[knee];
    side_of(
        rest_knee.translation - pivot,
        rest_effector - rest_knee.translation,
        rest_knee.rotation * joint.axis,
        bend_sign(joint),
    )
}

/// [`rest_side`] of a ball and a hinge (`chain.joints`, in that order), worked out in the
/// ball's rest frame and turned into the chain's once.
pub(super) fn limb_rest_side(chain: &Chain) -> Option<Vec3> {
    let (ball, hinge) = (&chain.joints[0], &chain.joints[1]);
    let side = side_of(
        hinge.offset,
        hinge.rest * chain.effector,
        hinge.rest * hinge.axis,
        bend_sign(hinge),
    )?;
    Some((chain.root.rotation * ball.rest) * side)
}

/// [`bend_side`] from the rest knee's offset from the pivot, the lower bone (knee to effector),
/// the knee hinge's axis, all in one frame, and the way the hinge bends.
fn side_of(knee: Vec3, lower: Vec3, axis: Vec3, sign: Option<f32>) -> Option<Vec3> {
    let line = (knee + lower).try_normalize()?;
    let out = knee - line * knee.dot(line);
    let clear = CLEAR * knee.length();
    let hinge = sign.and_then(|sign| (-sign * axis.cross(lower)).try_normalize());
    let share = (out.length() / clear).min(1.0);
    match (out.try_normalize(), hinge) {
        (Some(out), Some(hinge)) => (out * share + hinge * (1.0 - share)).try_normalize(),
        // Fading out with the bend, so that the turn toward it does too.
        (Some(out), None) => Some(out * share),
        (None, hinge) => hinge,
    }
}

/// The way a knee-like hinge bends, `1` or `-1` (the sign of the angles that bend it), where its
/// limits say: all of their range on one side of its present zero, or at least twice as much on
/// one side as on the other (a knee layered over an animation that has bent it a little: its
/// limits from straight shifted by that bend). `None` for a ball, or a hinge free both ways.
pub(super) fn bend_sign(joint: &Joint) -> Option<f32> {
    let limits = match (joint.kind, joint.limits) {
        (JointKind::Hinge, Some(limits)) => limits,
        _ => return None,
    };
    let (below, above) = ((-limits.min).max(0.0), limits.max.max(0.0));
    if above > 0.0 && above >= 2.0 * below {
        Some(1.0)
    } else if below > 0.0 && below >= 2.0 * above {
        Some(-1.0)
    } else {
        None
    }
}

/// How many ball joints `chain` has that can turn.
pub(super) fn moving_balls(chain: &Chain) -> usize {
    (chain.joints.iter())
        .filter(|j| j.is_ball() && j.weight > 0.0)
        .count()
}

impl BendWork {
    /// Keeps a copy of `chain`'s joints, for [`restore`](Self::restore).
    pub(super) fn save(&mut self, chain: &Chain) {
        self.saved.clear();
        self.saved.extend_from_slice(&chain.joints);
    }

    /// Puts back the joints [`save`](Self::save) kept.
    pub(super) fn restore(&self, chain: &mut Chain) {
        chain.joints.copy_from_slice(&self.saved);
    }

    /// Turns each ball joint of `chain` round the line from its pivot to the effector (which
    /// leaves the effector where it is) so that its turn has no twist about that line, at most
    /// [`MAX_SWING`] a joint: the spare freedom of a stretched chain of balls, whose joints can
    /// each spin about the line without moving the effector. Returns whether it turned any.
    pub(super) fn untwist(&mut self, chain: &mut Chain, target: Vec3, tolerance: f32) -> bool {
        let mut turned = false;
        for ball in 0..chain.len() {
            let joint = chain.joints[ball];
            let JointKind::Ball { rotation, .. } = joint.kind else {
                continue;
            };
            if joint.weight == 0.0 {
                continue;
            }
            let frames = &mut self.frames;
            frames.resize(chain.len(), Frame::IDENTITY);
            let effector = chain.joint_frames(frames);
            let Some(line) = (effector - frames[ball].translation).try_normalize() else {
                continue;
            };
            let rest_frame = frames[ball].rotation * rotation.inverse();
            let axis = rest_frame.inverse() * line;
            // The turn about `axis` that brings `rotation` nearest the identity: the one that
            // maximizes the product's `w`, `cos(φ/2)·w − sin(φ/2)·(axis·v)`.
            let angle = 2.0 * (-axis.dot(rotation.xyz())).atan2(rotation.w);
            let angle = wrap(angle).clamp(-MAX_SWING, MAX_SWING);
            if angle.abs() < SETTLED {
                continue;
            }
            let error = effector.distance(target);
            let turn = Quat::from_axis_angle(axis, angle) * rotation;
            turned |= turn_holding(chain, ball, turn, error, target, tolerance);
        }
        turned
    }
}

/// `angle` in `[-π, π]`.
fn wrap(angle: f32) -> f32 {
    let tau = core::f32::consts::TAU;
    angle - tau * (angle / tau).round()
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
