//! Secondary objectives met in the null space of the reach task: a pole the limb bends toward,
//! and a pull toward the rest pose. Only a Jacobian solver can do this: a redundant chain has
//! joint motions that leave the effector where it is, and the step is projected onto them.

#[cfg(feature = "bevy_reflect")]
use bevy_reflect::std_traits::ReflectDefault;
use glam::{Quat, Vec3};

use super::settings::SolverSettings;
use crate::ball::{log, turned};
use crate::{Chain, Frame, IkError, JointKind, damped_least_squares_step};

/// A joint step below this (radians, on every degree of freedom) ends the secondary pass.
const SETTLED: f32 = 1e-4;
/// Share of the way toward the secondary objectives' optimum one iteration moves.
const GAIN: f32 = 0.5;

/// What a solve prefers among the poses that reach the target: objectives met in the null space
/// of the reach task ([`Solver::solve_preferring`]), so that they never cost the effector its
/// target (to first order, with the reach corrected every iteration).
///
/// # Example
/// ```
/// use jacobian_ik::{Chain, Joint, Preference, Solver, SolverSettings, glam::Vec3};
///
/// // A shoulder (a yaw, a pitch and a roll about the upper arm) and an elbow: four joints for a
/// // point, so the arm can swing round the line from the shoulder to the target without the
/// // hand moving. The pole decides where the elbow goes on that circle.
/// let mut arm = Chain::new(
///     vec![
///         Joint::revolute(Vec3::ZERO, Vec3::Y),
///         Joint::revolute(Vec3::ZERO, Vec3::Z),
///         Joint::revolute(Vec3::ZERO, Vec3::X),
///         Joint::revolute(Vec3::X, Vec3::Z).with_limits(0.0, 2.5),
///     ],
///     Vec3::X,
/// );
/// let target = Vec3::new(1.2, 0.0, 0.6);
/// let mut solver = Solver::new(SolverSettings::default());
/// let up = Preference::pole(Vec3::new(0.6, 2.0, 0.3));
/// let report = solver.solve_preferring(&mut arm, target, &up).unwrap();
/// assert!(report.converged(), "{report:?}");
/// let mut frames = vec![Default::default(); 4];
/// arm.joint_frames(&mut frames);
/// assert!(frames[3].translation.y > 0.5, "the elbow is up: {}", frames[3].translation);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "bevy_reflect", derive(bevy_reflect::Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Debug, PartialEq, Default))]
pub struct Preference {
    /// A point (world space, like the target) the limb's bend turns toward: the pivot of
    /// [`pole_joint`](Self::pole_joint) is pulled toward it (the knee forward, the elbow out).
    pub pole: Option<Vec3>,
    /// The joint whose pivot the pole pulls; `None`: the chain's knee, the joint pivot farthest
    /// from both the base and the effector at the current pose.
    pub pole_joint: Option<usize>,
    /// How strongly the joints are pulled back toward rest (angle 0, a ball's identity: for a
    /// chain layered over an animation, the animated pose), so that redundant joints do not
    /// wander: the share of the way back each iteration would go, in `[0, 1]`; `0` is off.
    pub rest_pull: f32,
}

impl Preference {
    /// A pole and nothing else.
    #[must_use]
    pub fn pole(point: Vec3) -> Self {
        Self {
            pole: Some(point),
            ..Self::default()
        }
    }

    /// This preference with a pull toward rest (see [`rest_pull`](Self::rest_pull)).
    #[must_use]
    pub fn with_rest_pull(mut self, pull: f32) -> Self {
        self.rest_pull = pull;
        self
    }

    /// Whether it asks for anything.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.pole.is_none() && self.rest_pull == 0.0
    }

    pub(super) fn validate(&self, joints: usize) -> Result<(), IkError> {
        let pole_ok =
            self.pole.is_none_or(|p| p.is_finite()) && self.pole_joint.is_none_or(|j| j < joints);
        if pole_ok && (0.0..=1.0).contains(&self.rest_pull) {
            Ok(())
        } else {
            Err(IkError::InvalidPreference)
        }
    }
}

/// The secondary pass's buffers, reused across solves.
#[derive(Clone, Debug, Default)]
pub(super) struct SecondaryWork {
    frames: Vec<Frame>,
    columns: Vec<Vec3>,
    wanted: Vec<f32>,
    delta: Vec<f32>,
    scratch: Vec<f32>,
    /// The null-space projector `I − J⁺J`, column by column.
    null: Vec<f32>,
    /// The pole joint pivot's Jacobian, and that times the projector.
    pivot: Vec<Vec3>,
    projected: Vec<Vec3>,
}

impl SecondaryWork {
    /// Moves `chain`, which reaches `target`, toward what `preference` asks for within the
    /// reach task's null space (see [`Solver::solve_preferring`](super::Solver::solve_preferring));
    /// returns the iterations taken.
    pub(super) fn prefer(
        &mut self,
        settings: &SolverSettings,
        chain: &mut Chain,
        target: Vec3,
        preference: &Preference,
    ) -> u32 {
        let work = self;
        let n = chain.len();
        let dofs = chain.dofs();
        work.frames.resize(n, Frame::IDENTITY);
        work.columns.resize(dofs, Vec3::ZERO);
        work.wanted.resize(dofs, 0.0);
        work.delta.resize(dofs, 0.0);
        work.scratch.resize(dofs, 0.0);
        work.null.resize(dofs * dofs, 0.0);
        work.pivot.resize(dofs, Vec3::ZERO);
        work.projected.resize(dofs, Vec3::ZERO);
        // Light damping: the projector must be close to exact, or the secondary motion leaks
        // into the effector and the two steps fight.
        let lambda = settings.damping.min(0.01 * chain.reach());
        let mut iterations = 0;
        while iterations < settings.max_iterations {
            let effector = chain.joint_frames(&mut work.frames);
            chain.jacobian(&work.frames, effector, &mut work.columns);
            iterations += 1;
            // Frozen joints neither take part in the task nor move.
            let mut d = 0;
            for joint in &chain.joints {
                for _ in 0..joint.dofs() {
                    if joint.weight == 0.0 {
                        work.columns[d] = Vec3::ZERO;
                    }
                    d += 1;
                }
            }
            // N = I − J⁺J, column k being e_k − J⁺(J e_k).
            for k in 0..dofs {
                let column = &mut work.null[k * dofs..(k + 1) * dofs];
                damped_least_squares_step(&work.columns, work.columns[k], lambda, column);
                for (j, n) in column.iter_mut().enumerate() {
                    *n = f32::from(j == k) - *n;
                }
            }
            // J⁺e: what is left of the reach.
            damped_least_squares_step(&work.columns, target - effector, lambda, &mut work.delta);
            work.wanted.fill(0.0);
            if let Some(pole) = preference.pole {
                // The task-priority step for the pole joint's pivot within the null space:
                // `(J_p N)⁺ (pole − pivot)`, which lies in the null space already.
                let knee = preference
                    .pole_joint
                    .unwrap_or_else(|| knee(&work.frames, effector));
                let pivot = work.frames[knee].translation;
                pivot_jacobian(chain, &work.frames, knee, &mut work.pivot);
                for (k, projected) in work.projected.iter_mut().enumerate() {
                    let column = &work.null[k * dofs..(k + 1) * dofs];
                    *projected = (work.pivot.iter().zip(column)).map(|(c, n)| *c * *n).sum();
                }
                // `J_p N` has the null space's rank, often 1 (a limb's swing round the line
                // to its target), where a damped solve in f32 is all rounding: the gradient
                // step `(J_p N)ᵀ m / |J_p N|²` is the exact least-squares step at rank 1 and a
                // safe one above it.
                let miss = pole_miss(work.frames[0].translation, effector, pivot, pole);
                let norm: f32 = work.projected.iter().map(|c| c.length_squared()).sum();
                if norm > f32::MIN_POSITIVE {
                    for (s, c) in work.scratch.iter_mut().zip(&work.projected) {
                        *s = GAIN * c.dot(miss) / norm;
                    }
                    project(&work.null, &work.scratch, &mut work.wanted);
                }
            }
            if preference.rest_pull > 0.0 {
                // Back toward rest, projected into the null space.
                rest_direction(chain, preference.rest_pull, &mut work.scratch);
                project(&work.null, &work.scratch, &mut work.wanted);
            }
            let mut largest = 0.0f32;
            for (d, w) in work.delta.iter_mut().zip(&work.wanted) {
                *d += *w;
                largest = largest.max(w.abs());
            }
            let biggest = work.delta.iter().fold(0.0f32, |m, d| m.max(d.abs()));
            let scale = if biggest > settings.max_angle_step {
                settings.max_angle_step / biggest
            } else {
                1.0
            };
            apply(chain, &work.delta, scale);
            if largest < SETTLED {
                break;
            }
        }
        iterations
    }
}

/// Where the pole joint's pivot should move: toward the pole, but from the far side of the
/// limb (its bend pointing away from the pole, where the pull toward the pole has no part along
/// the swing and the pivot would stay on the wrong side for ever when the pole is exactly
/// opposite) along the swing round the line from `base` to `effector`, toward the pole's side.
fn pole_miss(base: Vec3, effector: Vec3, pivot: Vec3, pole: Vec3) -> Vec3 {
    let Some(line) = (effector - base).try_normalize() else {
        return pole - pivot;
    };
    let off_line = |p: Vec3| (p - base) - line * (p - base).dot(line);
    let (bend, wanted) = (off_line(pivot), off_line(pole));
    if bend.dot(wanted) >= 0.0 {
        return pole - pivot;
    }
    let swing = line.cross(bend);
    let toward = if swing.dot(wanted) >= 0.0 {
        swing
    } else {
        -swing
    };
    toward.normalize_or_zero() * bend.length()
}

/// Adds `N v` to `out`, `N` stored column by column (symmetric, so row by row too).
fn project(null: &[f32], v: &[f32], out: &mut [f32]) {
    let dofs = v.len();
    for (j, o) in out.iter_mut().enumerate() {
        *o += (0..dofs).map(|k| null[k * dofs + j] * v[k]).sum::<f32>();
    }
}

/// The Jacobian of joint `knee`'s pivot: one column per degree of freedom, zero for the
/// joints from `knee` on (they do not move it) and for frozen ones.
fn pivot_jacobian(chain: &Chain, frames: &[Frame], knee: usize, columns: &mut [Vec3]) {
    columns.fill(Vec3::ZERO);
    let pivot = frames[knee].translation;
    let mut d = 0;
    for (joint, frame) in chain.joints.iter().zip(frames).take(knee) {
        let lever = pivot - frame.translation;
        let moves = joint.weight > 0.0;
        each_axis(joint.kind, joint.axis, frame.rotation, |axis| {
            if moves {
                columns[d] = axis.cross(lever);
            }
            d += 1;
        });
    }
}

/// The motion `pull` of the way back to rest: `−pull·θ` for a hinge, `−pull·log q` for a
/// ball (its rotation vector is the same in the rest frame and its own).
fn rest_direction(chain: &Chain, pull: f32, out: &mut [f32]) {
    let mut d = 0;
    for joint in &chain.joints {
        let frozen = joint.weight == 0.0;
        match joint.kind {
            JointKind::Hinge => {
                out[d] = if frozen { 0.0 } else { -pull * joint.angle };
                d += 1;
            }
            JointKind::Ball { rotation, .. } => {
                let back = if frozen {
                    Vec3::ZERO
                } else {
                    -log(rotation) * pull
                };
                out[d..d + 3].copy_from_slice(&back.to_array());
                d += 3;
            }
        }
    }
}

/// Calls `f` with each of a joint's world axes (one for a hinge, three for a ball).
fn each_axis(kind: JointKind, axis: Vec3, rotation: Quat, mut f: impl FnMut(Vec3)) {
    match kind {
        JointKind::Hinge => f(rotation * axis),
        JointKind::Ball { .. } => {
            for a in [Vec3::X, Vec3::Y, Vec3::Z] {
                f(rotation * a);
            }
        }
    }
}

/// The joint whose pivot is farthest from both the chain's base and its effector: the knee or
/// elbow of a limb.
fn knee(frames: &[Frame], effector: Vec3) -> usize {
    let base = frames[0].translation;
    (0..frames.len())
        .max_by(|&a, &b| {
            let reach = |i: usize| {
                let p: Vec3 = frames[i].translation;
                p.distance(base).min(p.distance(effector))
            };
            reach(a).total_cmp(&reach(b))
        })
        .unwrap_or(0)
}

/// Moves the joints by `delta × scale`, each kept inside its limits.
fn apply(chain: &mut Chain, delta: &[f32], scale: f32) {
    let mut d = 0;
    for joint in &mut chain.joints {
        if joint.weight == 0.0 {
            d += joint.dofs();
            continue;
        }
        match joint.kind {
            JointKind::Hinge => {
                joint.angle = joint.admissible_angle(joint.angle + delta[d] * scale);
                d += 1;
            }
            JointKind::Ball { rotation, .. } => {
                let omega = Vec3::from_slice(&delta[d..d + 3]) * scale;
                joint.set_rotation(turned(rotation, omega));
                d += 3;
            }
        }
    }
}
