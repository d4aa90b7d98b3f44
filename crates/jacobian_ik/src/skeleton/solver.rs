//! [`SkeletonSolver`]: the stacked task of a skeleton's goals, solved by the one solve loop.

use glam::{DVec3, Vec3};
use nalgebra::{DMatrix, DVector};

use super::dense::{dense_step, rotation_error, set_block, set_row_block};
use super::{EffectorError, Goal, Skeleton};
use crate::ball::{log, turned};
use crate::solver::PoseStore;
use crate::solver::{
    Objective, Poses, Progress, ReachLimits, Sample, clamp_into_limits, clamp_length, has_limits,
    nudge, run, seed_pose,
};
use crate::{Frame, IkError, JointKind, SolveReport, SolverSettings, StopReason};

/// One goal as the solve loop uses it.
#[derive(Clone, Copy, Debug)]
struct GoalRows {
    /// First task row of this goal.
    row: usize,
    /// The position aimed at: the goal, or the nearest point within reach of the effector's
    /// top joint.
    aim: Vec3,
    reachable: bool,
    /// Most the position error is allowed per iteration.
    max_error: f32,
}

/// The solver for [`Skeleton`]s: settings plus a workspace reused across solves (after the first
/// solve of a shape, damped least squares and Jacobian transpose allocate nothing; the SVD
/// methods allocate their decomposition).
///
/// It runs the loop of [`Solver::solve`](crate::Solver::solve) on the stacked task: backtracking
/// when an iteration makes the weighted error worse, `λ` lowered when progress is slow, joint
/// limits held inside the step with the update recomputed for the free joints, weights, and the
/// same per-iteration clamps; a pose stuck in a local minimum is nudged (at most eight times per
/// solve). Out-of-reach goals aim at the nearest point within their effector's reach.
#[derive(Clone, Debug, Default)]
pub struct SkeletonSolver {
    /// The settings every solve uses.
    pub settings: SolverSettings,
    frames: Vec<Frame>,
    tips: Vec<Frame>,
    tasks: Vec<GoalRows>,
    errors: Vec<EffectorError>,
    /// The start, the best pose and the best before a nudge.
    poses: PoseStore,
    /// Each joint's first degree of freedom (a row of `jt`); a ball has three.
    dof_of: Vec<usize>,
    delta: DVector<f64>,
    scales: Vec<f64>,
    held: Vec<bool>,
    /// `moves[k * n + j]`: joint `j` moves effector `k`.
    moves: Vec<bool>,
    /// `Jᵀ`, `dofs × m`: row `d` is degree of freedom `d`'s column of the task Jacobian.
    jt: DMatrix<f64>,
    /// `Jᵀ` as one step solves with it: weighted, zero rows for held joints.
    effective: DMatrix<f64>,
    jjt: DMatrix<f64>,
    error: DVector<f64>,
    remaining: DVector<f64>,
    task: DVector<f64>,
}

impl SkeletonSolver {
    /// A solver with these settings and an empty workspace.
    #[must_use]
    pub fn new(settings: SolverSettings) -> Self {
        Self {
            settings,
            ..Self::default()
        }
    }

    /// Each effector's distance from its goal after the last solve, in goal order.
    #[must_use]
    pub fn errors(&self) -> &[EffectorError] {
        &self.errors
    }

    /// Moves the skeleton's joint angles so that effector `k` reaches for `goals[k]`, all
    /// together. See [`SkeletonSolver`] for the loop.
    ///
    /// The report's [`stop`](SolveReport::stop) is checked on the pose the skeleton is left in:
    /// [`StopReason::Converged`] means every goal of non-zero weight is met within the tolerance
    /// (and its [`angle_tolerance`](Goal::angle_tolerance)); [`StopReason::Unreachable`]: some
    /// goal is out of its effector's reach and the skeleton stopped improving (or met the others
    /// and stretched toward it); [`StopReason::Stalled`]: reachable goals that cannot all be met
    /// together (the compromise is the weighted least-squares one) or limits in the way.
    ///
    /// # Errors
    /// [`IkError`] if the skeleton, a goal or the settings are unusable, or the goals do not
    /// match the effectors one for one; the skeleton is then not touched.
    pub fn solve(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
    ) -> Result<SolveReport, IkError> {
        skeleton.validate()?;
        self.settings.validate()?;
        if goals.len() != skeleton.effectors.len() {
            return Err(IkError::InvalidGoal {
                index: goals.len().min(skeleton.effectors.len()),
            });
        }
        for (index, goal) in goals.iter().enumerate() {
            goal.validate(index)?;
        }
        let settings = self.settings;
        clamp_into_limits(&mut skeleton.joints);
        self.prepare(skeleton, goals);
        self.poses.begin(&skeleton.joints, true);
        let scale = self
            .tasks
            .iter()
            .map(|t| t.max_error)
            .fold(0.0f32, f32::max)
            * 0.5;
        let limits = ReachLimits {
            // Each goal's position error is clamped to its own (see `jacobian`).
            max_error: f32::INFINITY,
            ..ReachLimits::new(&settings, scale)
        };
        let free_chain = skeleton
            .joints
            .iter()
            .all(|j| !j.has_limits() && j.weight == 1.0);
        let all_reachable = self.tasks.iter().all(|t| t.reachable);
        let mut progress = Progress::new(settings.damping, free_chain);
        let outcome = run(
            &mut Stacked {
                solver: self,
                skeleton,
                goals,
                all_reachable,
            },
            &settings,
            &limits,
            &mut progress,
        );
        // Leave the per-effector errors for the pose the skeleton ends in.
        self.evaluate(skeleton, goals);
        Ok(SolveReport {
            iterations: outcome.iterations,
            initial_error: outcome.initial_error,
            error: outcome.error,
            stop: outcome.stop,
            effector: self.tips[0].translation,
            rotation_error: self.errors[0].rotation,
        })
    }

    /// Sizes the workspace and works out each goal's rows, aim and clamp.
    fn prepare(&mut self, skeleton: &Skeleton, goals: &[Goal]) {
        let n = skeleton.joints.len();
        let k = goals.len();
        self.frames.resize(n, Frame::IDENTITY);
        self.tips.resize(k, Frame::IDENTITY);
        self.errors.resize(k, EffectorError::default());
        self.dof_of.clear();
        let mut dofs = 0;
        for joint in &skeleton.joints {
            self.dof_of.push(dofs);
            dofs += joint.dofs();
        }
        self.scales.resize(dofs, 1.0);
        self.held.resize(dofs, false);
        // One walk up each effector's path marks the joints that move it.
        self.moves.clear();
        self.moves.resize(n * k, false);
        for (e, effector) in skeleton.effectors.iter().enumerate() {
            let mut node = Some(effector.joint);
            while let Some(j) = node {
                self.moves[e * n + j] = true;
                node = skeleton.parents[j];
            }
        }
        skeleton.joint_frames(&mut self.frames);
        self.tasks.clear();
        let mut row = 0;
        for (index, goal) in goals.iter().enumerate() {
            let (top, reach) = skeleton.reach(index);
            let base = self.frames[top].translation;
            let distance = goal.position.distance(base);
            let reachable = distance <= reach;
            let aim = if reachable {
                goal.position
            } else {
                base + (goal.position - base) * (reach / distance)
            };
            self.tasks.push(GoalRows {
                row,
                aim,
                reachable,
                max_error: self
                    .settings
                    .max_error_step
                    .min(2.0 * reach.max(f32::MIN_POSITIVE)),
            });
            row += goal.rows();
        }
        let m = row;
        if self.jt.shape() != (dofs, m) {
            self.jt = DMatrix::zeros(dofs, m);
            self.effective = DMatrix::zeros(dofs, m);
            self.jjt = DMatrix::zeros(m, m);
            self.error = DVector::zeros(m);
            self.remaining = DVector::zeros(m);
            self.task = DVector::zeros(m);
            self.delta = DVector::zeros(dofs);
        }
    }

    /// Forward kinematics and the weighted error vector toward the aims. Returns the weighted
    /// error toward the aims, the weighted error toward the goals themselves, and whether every
    /// goal is met within tolerance.
    fn evaluate(&mut self, skeleton: &Skeleton, goals: &[Goal]) -> (f64, f32, bool) {
        skeleton.joint_frames(&mut self.frames);
        let tolerance = self.settings.tolerance;
        let mut target_error = 0.0f64;
        let mut met = true;
        for (index, (goal, task)) in goals.iter().zip(&self.tasks).enumerate() {
            let tip = skeleton.effector_frame(&self.frames, index);
            self.tips[index] = tip;
            let w = f64::from(goal.weight).sqrt();
            let to_aim = (task.aim - tip.translation).as_dvec3();
            let to_goal = goal.position.distance(tip.translation);
            set_block(&mut self.error, task.row, to_aim * w);
            let mut rotation = 0.0;
            if let Some(q) = goal.rotation {
                let turn = rotation_error(q, tip.rotation);
                rotation = turn.length() as f32;
                let r = w * f64::from(goal.rotation_weight);
                set_block(&mut self.error, task.row + 3, turn * r);
                target_error += (r * turn.length()).powi(2);
                met &= goal.weight == 0.0 || goal.rotation_met(rotation, tolerance);
            }
            target_error += (w * f64::from(to_goal)).powi(2);
            met &= goal.weight == 0.0 || to_aim.length() <= f64::from(tolerance);
            self.errors[index] = EffectorError {
                position: to_goal,
                rotation,
                reachable: task.reachable,
            };
        }
        (self.error.norm(), target_error.sqrt() as f32, met)
    }

    /// The weighted task Jacobian (transposed) at the pose [`evaluate`](Self::evaluate) left.
    fn jacobian(&mut self, skeleton: &Skeleton, goals: &[Goal]) {
        let n = skeleton.joints.len();
        self.jt.fill(0.0);
        for (j, (joint, frame)) in skeleton.joints.iter().zip(&self.frames).enumerate() {
            let pivot = frame.translation.as_dvec3();
            // A hinge's world axis; a ball's three, the axes of its turned frame.
            let local: &[Vec3] = match joint.kind {
                JointKind::Hinge => core::slice::from_ref(&joint.axis),
                JointKind::Ball { .. } => &[Vec3::X, Vec3::Y, Vec3::Z],
            };
            for (k, local) in local.iter().enumerate() {
                let axis = (frame.rotation * *local).as_dvec3();
                let d = self.dof_of[j] + k;
                for (e, ((goal, task), tip)) in
                    goals.iter().zip(&self.tasks).zip(&self.tips).enumerate()
                {
                    if !self.moves[e * n + j] {
                        continue;
                    }
                    let w = f64::from(goal.weight).sqrt();
                    let column = axis.cross(tip.translation.as_dvec3() - pivot) * w;
                    set_row_block(&mut self.jt, d, task.row, column);
                    if goal.rotation.is_some() {
                        let r = w * f64::from(goal.rotation_weight);
                        set_row_block(&mut self.jt, d, task.row + 3, axis * r);
                    }
                }
            }
        }
        // The clamp on the position error per iteration (Buss's D_max).
        self.remaining.copy_from(&self.error);
        for (goal, task) in goals.iter().zip(&self.tasks) {
            let w = f64::from(goal.weight).sqrt();
            if w == 0.0 {
                continue;
            }
            let block = self.remaining.fixed_rows::<3>(task.row);
            let e = DVec3::new(block[0], block[1], block[2]) / w;
            let length = e.length() as f32;
            let clamped = clamp_length(e.as_vec3(), length, task.max_error).as_dvec3() * w;
            set_block(&mut self.remaining, task.row, clamped);
        }
    }

    /// One update of the angles, holding joints at their limits inside the step (a ball that
    /// would leave its cone or twist range is moved onto them and held, as in the chain's
    /// step).
    fn step(&mut self, skeleton: &mut Skeleton, lambda: f32, line_search: f32, free_chain: bool) {
        let n = skeleton.joints.len();
        let dofs = self.delta.len();
        let settings = self.settings;
        for (joint, &first) in skeleton.joints.iter().zip(&self.dof_of) {
            let s = f64::from(joint.weight).sqrt();
            self.scales[first..first + joint.dofs()].fill(s);
        }
        self.held.fill(false);
        for _ in 0..=n {
            if free_chain {
                self.effective.copy_from(&self.jt);
            } else {
                for d in 0..dofs {
                    let s = if self.held[d] { 0.0 } else { self.scales[d] };
                    let mut row = self.effective.row_mut(d);
                    row.copy_from(&self.jt.row(d));
                    row *= s;
                }
            }
            dense_step(
                &settings,
                lambda,
                &self.effective,
                &self.remaining,
                &mut self.jjt,
                &mut self.task,
                &mut self.delta,
            );
            for (d, s) in self.delta.iter_mut().zip(&self.scales) {
                *d *= s;
            }
            let largest = self.delta.amax() as f32;
            let scale = if largest > settings.max_angle_step {
                line_search * settings.max_angle_step / largest
            } else {
                line_search
            };
            let mut crossed = false;
            for j in 0..n {
                let d = self.dof_of[j];
                let joint = &mut skeleton.joints[j];
                if self.held[d] || !joint.has_limits() {
                    continue;
                }
                let moved: &[f64] = match joint.kind {
                    JointKind::Hinge => {
                        let Some(limits) = joint.limits else { continue };
                        let wanted = joint.angle + self.delta[d] as f32 * scale;
                        if limits.contains(wanted) {
                            continue;
                        }
                        let at_limit = limits.clamp(wanted);
                        let moved = f64::from(at_limit - joint.angle);
                        joint.angle = at_limit;
                        &[moved]
                    }
                    JointKind::Ball { rotation, .. } => {
                        let wanted = turned(rotation, self.omega(d, scale));
                        let allowed = joint.admissible_rotation(wanted);
                        if allowed == wanted {
                            continue;
                        }
                        joint.set_rotation(allowed);
                        &log(rotation.conjugate() * allowed)
                            .as_dvec3()
                            .to_array()
                            .clone()
                    }
                };
                for (k, moved) in moved.iter().enumerate() {
                    for (r, c) in self.remaining.iter_mut().zip(self.jt.row(d + k).iter()) {
                        *r -= c * moved;
                    }
                    self.held[d + k] = true;
                }
                crossed = true;
            }
            if !crossed {
                for (j, joint) in skeleton.joints.iter_mut().enumerate() {
                    let d = self.dof_of[j];
                    if self.held[d] {
                        continue;
                    }
                    match joint.kind {
                        JointKind::Hinge => {
                            joint.angle =
                                joint.admissible_angle(joint.angle + self.delta[d] as f32 * scale);
                        }
                        JointKind::Ball { rotation, .. } => {
                            let omega = self.omega(d, scale);
                            joint.set_rotation(turned(rotation, omega));
                        }
                    }
                }
                return;
            }
        }
    }

    /// A ball's rotation vector from its three entries of the step, from `d` on.
    fn omega(&self, d: usize, scale: f32) -> Vec3 {
        DVec3::new(self.delta[d], self.delta[d + 1], self.delta[d + 2]).as_vec3() * scale
    }
}

/// A skeleton's stacked task as the solve loop's [`Objective`]: every goal's rows at once, the
/// weighted error `√Σₖ wₖ (|Δpₖ|² + rₖ² φₖ²)` toward the aims minimized, met when every goal of
/// non-zero weight is within tolerance.
struct Stacked<'a> {
    solver: &'a mut SkeletonSolver,
    skeleton: &'a mut Skeleton,
    goals: &'a [Goal],
    all_reachable: bool,
}

impl Objective for Stacked<'_> {
    type Point = ();

    fn evaluate(&mut self, _tolerance: f32) -> Sample<()> {
        let (error, target_error, met) = self.solver.evaluate(self.skeleton, self.goals);
        Sample {
            error: error as f32,
            target_error,
            arrived: met.then_some(if self.all_reachable {
                StopReason::Converged
            } else {
                StopReason::Unreachable
            }),
            point: (),
        }
    }

    fn jacobian(&mut self, _at: &Sample<()>) {
        self.solver.jacobian(self.skeleton, self.goals);
    }

    fn step(&mut self, _at: &Sample<()>, _settings: &SolverSettings, progress: &Progress) {
        self.solver.step(
            self.skeleton,
            progress.control.lambda,
            progress.control.step_scale,
            progress.free_chain,
        );
    }

    /// Out of nudges with a goal out of reach, the skeleton stretches toward it as far as the
    /// others let it.
    fn out_of_nudges(&self) -> StopReason {
        if self.all_reachable {
            StopReason::Stalled
        } else {
            StopReason::Unreachable
        }
    }
}

impl Poses for Stacked<'_> {
    // (A skeleton keeps its balls' turns whether it has balls or not: without, there are none
    // to copy.)
    fn keep_best(&mut self) {
        self.solver.poses.keep_best(&self.skeleton.joints, true);
    }

    fn restore_best(&mut self) {
        self.solver
            .poses
            .restore_best(&mut self.skeleton.joints, true);
    }

    fn stash_best(&mut self) {
        self.solver
            .poses
            .stash_best(self.skeleton.joints.len(), true);
    }

    fn restore_stash(&mut self) {
        self.solver
            .poses
            .restore_stash(&mut self.skeleton.joints, true);
    }

    fn restore_start(&mut self) {
        self.solver
            .poses
            .restore_start(&mut self.skeleton.joints, true);
    }

    fn nudge(&mut self, seed: &mut u32) {
        nudge(&mut self.skeleton.joints, seed);
    }

    fn limited(&self) -> bool {
        has_limits(&self.skeleton.joints)
    }

    fn reseed(&mut self, k: u32) -> bool {
        seed_pose(&mut self.skeleton.joints, k);
        true
    }
}
