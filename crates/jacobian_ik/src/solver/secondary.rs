//! Secondary objectives met in the null space of the reach task: a pole the limb bends toward,
//! and a pull toward the rest pose. Only a Jacobian solver can do this: a redundant chain has
//! joint motions that leave the effector where it is, and the step is projected onto them.

use glam::{Quat, Vec3};

use super::Preference;
use super::poses::PoseStore;
use super::report::StopReason;
use super::settings::SolverSettings;
use super::solve_loop::{self, Objective, Poses, Progress, ReachLimits, Sample, step_scale};
use crate::ball::{log, turned};
use crate::{Chain, Frame, JointKind, damped_least_squares_step};

/// A joint step below this (radians, on every degree of freedom) ends the secondary pass.
const SETTLED: f32 = 1e-4;
/// Share of the way toward the secondary objectives' optimum one iteration moves.
const GAIN: f32 = 0.5;
/// The most one iteration's secondary motion turns a joint (radians): a longer step leaks into
/// the reach (the null space is exact only to first order) more than the reach's correction
/// takes back.
const MAX_SECONDARY_STEP: f32 = 0.2;
/// How much a metre of distance from the target weighs in the pass's merit against a metre of
/// secondary motion left: the reach comes first.
const REACH_WEIGHT: f32 = 10.0;

/// The secondary pass's buffers, reused across solves.
#[derive(Clone, Debug, Default)]
pub(super) struct SecondaryWork {
    frames: Vec<Frame>,
    columns: Vec<Vec3>,
    /// The secondary motion wanted, already in the null space.
    wanted: Vec<f32>,
    /// `J⁺e` plus `wanted`: the step.
    delta: Vec<f32>,
    scratch: Vec<f32>,
    /// The null-space projector `I − J⁺J`, column by column.
    null: Vec<f32>,
    /// The pole joint pivot's Jacobian, and that times the projector.
    pivot: Vec<Vec3>,
    projected: Vec<Vec3>,
    poses: PoseStore,
}

impl SecondaryWork {
    /// Moves `chain`, which reaches `target`, toward what `preference` asks for within the
    /// reach task's null space (see [`Solver::solve_preferring`](super::Solver::solve_preferring)),
    /// through the solve loop every solve runs; returns the iterations taken.
    pub(super) fn prefer(
        &mut self,
        settings: &SolverSettings,
        chain: &mut Chain,
        target: Vec3,
        preference: &Preference,
    ) -> u32 {
        let dofs = chain.dofs();
        let work = self;
        work.frames.resize(chain.len(), Frame::IDENTITY);
        for v in [&mut work.wanted, &mut work.delta, &mut work.scratch] {
            v.resize(dofs, 0.0);
        }
        for v in [&mut work.columns, &mut work.pivot, &mut work.projected] {
            v.resize(dofs, Vec3::ZERO);
        }
        work.null.resize(dofs * dofs, 0.0);
        let balls = chain.has_balls();
        work.poses.begin(&chain.joints, balls);
        // Light damping: the projector must be close to exact, or the secondary motion leaks
        // into the effector and the two steps fight.
        let reach = chain.reach();
        let lambda = settings.damping.min(0.01 * reach);
        let limits = ReachLimits::new(settings, reach);
        let mut pass = Prefer {
            chain,
            work,
            target,
            preference,
            lambda,
            balls,
            reach,
        };
        let mut progress = Progress::new(lambda, false);
        solve_loop::run(&mut pass, settings, &limits, &mut progress).iterations
    }
}

/// The secondary pass as an [`Objective`] of the solve loop. Each step is the reach's own
/// correction `J⁺e` plus the secondary motion projected into its null space (at most
/// [`MAX_SECONDARY_STEP`] per joint). A pose is judged by a merit: the distance to the target
/// ([`REACH_WEIGHT`] times), plus the reach times what is left of each objective (the pole's:
/// the angle from the limb's bend to the pole's side, round the line from the base to the
/// target; the rest pull's: half the squared distance of the joints from rest, which its steps
/// descend). The loop's line search, stall test, budget and best-pose bookkeeping apply as in
/// any solve; it arrives when the target is met and no joint wants to move by more than
/// [`SETTLED`]. It never nudges or restarts: it moves only among the poses that reach the
/// target, and a jump elsewhere would leave them.
struct Prefer<'a> {
    chain: &'a mut Chain,
    work: &'a mut SecondaryWork,
    target: Vec3,
    preference: &'a Preference,
    lambda: f32,
    balls: bool,
    /// The chain's reach: what turns radians of wanted motion into the merit's length.
    reach: f32,
}

impl Poses for Prefer<'_> {
    fn keep_best(&mut self) {
        (self.work.poses).keep_best(&self.chain.joints, self.balls);
    }

    fn restore_best(&mut self) {
        (self.work.poses).restore_best(&mut self.chain.joints, self.balls);
    }

    fn stash_best(&mut self) {
        (self.work.poses).stash_best(self.chain.len(), self.balls);
    }

    fn restore_stash(&mut self) {
        (self.work.poses).restore_stash(&mut self.chain.joints, self.balls);
    }

    fn restore_start(&mut self) {
        (self.work.poses).restore_start(&mut self.chain.joints, self.balls);
    }

    /// Never called: [`can_nudge`](Poses::can_nudge) is false.
    fn nudge(&mut self, _seed: &mut u32) {}

    fn can_nudge(&self) -> bool {
        false
    }
}

impl Objective for Prefer<'_> {
    type Point = Vec3;

    /// The pose's Jacobian, its null-space projector, the reach's correction and the secondary
    /// motion wanted, all at once: the merit needs the motion wanted, which needs the rest.
    fn evaluate(&mut self, tolerance: f32) -> Sample<Vec3> {
        let (chain, work) = (&mut *self.chain, &mut *self.work);
        let dofs = work.delta.len();
        let effector = chain.joint_frames(&mut work.frames);
        chain.jacobian(&work.frames, effector, &mut work.columns);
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
            damped_least_squares_step(&work.columns, work.columns[k], self.lambda, column);
            for (j, n) in column.iter_mut().enumerate() {
                *n = f32::from(j == k) - *n;
            }
        }
        // J⁺e: what is left of the reach.
        let e = self.target - effector;
        damped_least_squares_step(&work.columns, e, self.lambda, &mut work.delta);
        work.wanted.fill(0.0);
        let preference = self.preference;
        let mut left = 0.0;
        if preference.rest_pull > 0.0 {
            // Back toward rest, projected into the null space: `−pull·Nθ`, a step down half
            // the squared distance from rest within the poses that keep the effector.
            rest_direction(chain, preference.rest_pull, &mut work.scratch);
            project(&work.null, &work.scratch, &mut work.wanted);
            left += rest_distance(chain);
        }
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
            // `J_p N` has the null space's rank, often 1 (a limb's swing round the line to its
            // target), where a damped solve in f32 is all rounding: the gradient step
            // `(J_p N)ᵀ m / |J_p N|²` is the exact least-squares step at rank 1 and a safe one
            // above it.
            let base = work.frames[0].translation;
            left += swing_left(base, self.target, pivot, pole);
            let miss = pole_miss(base, effector, pivot, pole);
            let norm: f32 = work.projected.iter().map(|c| c.length_squared()).sum();
            if norm > f32::MIN_POSITIVE {
                for (s, c) in work.scratch.iter_mut().zip(&work.projected) {
                    *s = GAIN * c.dot(miss) / norm;
                }
                project(&work.null, &work.scratch, &mut work.wanted);
            }
        }
        let wanted = largest(&work.wanted);
        let distance = e.length();
        Sample {
            error: REACH_WEIGHT * distance + self.reach * left,
            target_error: distance,
            arrived: (distance <= tolerance && wanted < SETTLED).then_some(StopReason::Converged),
            point: effector,
        }
    }

    /// Everything the step needs was computed with the sample.
    fn jacobian(&mut self, _at: &Sample<Vec3>) {}

    fn step(&mut self, _at: &Sample<Vec3>, settings: &SolverSettings, progress: &Progress) {
        let work = &mut *self.work;
        let share = (MAX_SECONDARY_STEP / largest(&work.wanted)).min(1.0);
        for (d, w) in work.delta.iter_mut().zip(&work.wanted) {
            *d += *w * share;
        }
        let scale = step_scale(
            &work.delta,
            progress.control.step_scale,
            settings.max_angle_step,
        );
        apply(self.chain, &work.delta, scale);
    }

    /// By the merit: a pose nearer what is preferred is better, even a hair farther from the
    /// target (within tolerance).
    fn worse(&self, a: &Sample<Vec3>, b: &Sample<Vec3>) -> bool {
        a.error > b.error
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

/// The angle, round the line from `base` to `target`, from the bend at `pivot` to the pole's
/// side (0 where either lies on the line: nothing to turn toward). Round the target's line
/// rather than the effector's, so that the reach's own correction does not change it.
fn swing_left(base: Vec3, target: Vec3, pivot: Vec3, pole: Vec3) -> f32 {
    let Some(line) = (target - base).try_normalize() else {
        return 0.0;
    };
    let off_line = |p: Vec3| (p - base) - line * (p - base).dot(line);
    let (bend, wanted) = (off_line(pivot), off_line(pole));
    // atan2 rather than acos: exact near 0, where the pass ends.
    bend.cross(wanted).length().atan2(bend.dot(wanted))
}

/// Half the squared distance of the moving joints from rest (angles, a ball's rotation vector):
/// what the rest pull's steps descend.
fn rest_distance(chain: &Chain) -> f32 {
    let moving = chain.joints.iter().filter(|j| j.weight != 0.0);
    let squared = |j: &crate::Joint| match j.kind {
        JointKind::Hinge => j.angle * j.angle,
        JointKind::Ball { rotation, .. } => log(rotation).length_squared(),
    };
    0.5 * moving.map(squared).sum::<f32>()
}

/// The largest magnitude in `v`.
fn largest(v: &[f32]) -> f32 {
    v.iter().fold(0.0f32, |m, x| m.max(x.abs()))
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
