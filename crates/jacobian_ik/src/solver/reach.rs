//! One target for a chain: the task (goal, reach sphere, stop test) and the adapter that makes a
//! joint-space [`Kernel`] an [`Objective`] of the solve loop.

use glam::Vec3;

use super::report::StopReason;
use super::settings::SolverSettings;
use super::solve_loop::{
    Objective, Poses, Progress, ReachLimits, STUCK_RATIO, Sample, clamp_length,
};

/// What one solve aims at, in the frame its kernel evaluates in.
pub(crate) struct ReachTask {
    /// The target, or for one out of reach the nearest point at full reach.
    pub(crate) goal: Vec3,
    pub(crate) target: Vec3,
    /// The chain's base (joint 0's pivot).
    pub(crate) base: Vec3,
    /// From the base to the target.
    pub(crate) distance: f32,
    pub(crate) reachable: bool,
    pub(crate) reach: f32,
    /// [`Chain::inner_reach`](crate::Chain::inner_reach).
    pub(crate) inner: f32,
    pub(crate) limits: ReachLimits,
}

impl ReachTask {
    /// How much farther from the target than the closest point of the reach sphere the
    /// effector is (`|t − p| − (|t − b| − reach)`), worked out without cancelling the two long
    /// distances: with `u = t − b` and `w = p − b`, `|u − w| − |u| = (|w|² − 2u·w) / (|u − w| +
    /// |u|)`. Exact to rounding of the chain's size however far the target is (a subtraction of
    /// distances near 10⁷ would leave whole units of rounding, enough to call a chain pointing
    /// a radian off "stretched toward it").
    #[inline]
    fn excess(&self, effector: Vec3, target_error: f32) -> f32 {
        if self.distance < self.inner {
            // In the hole round the base, no pose is nearer than its sphere.
            return target_error - (self.inner - self.distance);
        }
        let (u, w) = (self.target - self.base, effector - self.base);
        let sum = target_error + self.distance;
        if sum > 0.0 {
            (w.length_squared() - 2.0 * u.dot(w)) / sum + self.reach
        } else {
            self.reach
        }
    }

    /// Whether a pose (its effector, its distance to the target and to the goal) is as far as
    /// the solve can go: within tolerance of the target, or, out of reach, within tolerance of
    /// the closest any pose gets.
    #[inline]
    fn arrived(
        &self,
        effector: Vec3,
        target_error: f32,
        goal_error: f32,
        tolerance: f32,
    ) -> Option<StopReason> {
        if target_error <= tolerance {
            Some(StopReason::Converged)
        } else if !self.reachable
            && (goal_error <= tolerance || self.excess(effector, target_error) <= tolerance)
        {
            Some(StopReason::Unreachable)
        } else {
            None
        }
    }
}

/// The joint-space side of a one-target solve: where the angles live while it runs, how the
/// effector and the Jacobian are evaluated, and how a step moves the angles. The general kernel
/// works on a [`Chain`](crate::Chain) in place, the yaw-pitch kernel on a fixed-size copy of the
/// arm's angles; [`Reach`] makes either an [`Objective`].
pub(crate) trait Kernel: Poses {
    /// The effector for the current angles (in the kernel's frame). Whatever the Jacobian needs
    /// is kept for [`jacobian`](Self::jacobian).
    fn evaluate(&mut self) -> Vec3;
    /// The Jacobian at the pose last evaluated, whose effector was `effector`.
    fn jacobian(&mut self, effector: Vec3);
    /// [`is_stuck`](super::solve_loop::is_stuck) for the Jacobian last computed.
    fn is_stuck(&self, e: Vec3, ratio: f32) -> bool;
    /// One update of the angles toward removing `e`.
    fn step(&mut self, e: Vec3, settings: &SolverSettings, progress: &Progress);
    /// Instead of a step: turns the chain's yaw onto the goal, `e` away from the effector (not
    /// clamped), if the kernel has a free base yaw and the goal is far round it, and steps the
    /// rest of the joints with an error at most `max_error` long (see [`Planar`](super::yaw_pitch::Planar)). Whether it
    /// did.
    #[inline(always)]
    fn turn_yaw(
        &mut self,
        _e: Vec3,
        _max_error: f32,
        _settings: &SolverSettings,
        _progress: &Progress,
    ) -> bool {
        false
    }
    /// Whether the kernel can step in column-normalized joint coordinates.
    fn can_scale_columns(&self) -> bool {
        true
    }
}

/// One target for a [`Kernel`]: the effector reaches for [`ReachTask::goal`], and out of reach stops
/// at the closest point of the reach sphere.
pub(crate) struct Reach<'k, 't, K> {
    pub(crate) kernel: &'k mut K,
    pub(crate) task: &'t ReachTask,
}

impl<'k, 't, K: Kernel> Reach<'k, 't, K> {
    pub(crate) fn new(kernel: &'k mut K, task: &'t ReachTask) -> Self {
        Self { kernel, task }
    }

    /// The error vector toward the goal at a pose, and the same clamped for a step.
    #[inline(always)]
    fn errors(&self, at: &Sample<Vec3>) -> (Vec3, Vec3) {
        let e = self.task.goal - at.point;
        (e, clamp_length(e, at.error, self.task.limits.max_error))
    }
}

impl<K: Kernel> Objective for Reach<'_, '_, K> {
    type Point = Vec3;

    #[inline(always)]
    fn evaluate(&mut self, tolerance: f32) -> Sample<Vec3> {
        let task = self.task;
        let effector = self.kernel.evaluate();
        let error = (task.goal - effector).length();
        let target_error = if task.reachable {
            error
        } else {
            task.target.distance(effector)
        };
        Sample {
            error,
            target_error,
            arrived: task.arrived(effector, target_error, error, tolerance),
            point: effector,
        }
    }

    #[inline(always)]
    fn jacobian(&mut self, at: &Sample<Vec3>) {
        self.kernel.jacobian(at.point);
    }

    // Out of reach, a pose where no joint can bring the effector nearer the target to first
    // order: every column's share along the error, relative to the columns' size, below
    // `tolerance / reach`. (A first-order test is loose along soft directions such as an arm
    // bent into a shallow Z, hence the square of the ratio, not the ratio: bends left behind are
    // then far below the tolerance.)
    #[inline(always)]
    fn stationary_out_of_reach(&self, at: &Sample<Vec3>, tolerance: f32) -> bool {
        let task = self.task;
        !task.reachable
            && self
                .kernel
                .is_stuck(task.target - at.point, (tolerance / task.reach).powi(2))
    }

    fn stuck(&self, at: &Sample<Vec3>) -> bool {
        self.kernel.is_stuck(self.errors(at).1, STUCK_RATIO)
    }

    fn can_scale_columns(&self) -> bool {
        self.kernel.can_scale_columns()
    }

    #[inline(always)]
    fn step(&mut self, at: &Sample<Vec3>, settings: &SolverSettings, progress: &Progress) {
        let (e, clamped) = self.errors(at);
        if !self
            .kernel
            .turn_yaw(e, self.task.limits.max_error, settings, progress)
        {
            self.kernel.step(clamped, settings, progress);
        }
    }

    // Out of reach, the pose nearest the goal can be a hair farther from the target itself
    // than another. Far away the distances themselves round by more than that (a unit at 10⁷),
    // so out of reach poses are compared by their excess over the reach sphere.
    fn worse(&self, a: &Sample<Vec3>, b: &Sample<Vec3>) -> bool {
        let task = self.task;
        if task.reachable {
            a.target_error > b.target_error
        } else {
            task.excess(a.point, a.target_error) > task.excess(b.point, b.target_error)
        }
    }
}

impl<K: Kernel> Poses for Reach<'_, '_, K> {
    #[inline(always)]
    fn keep_best(&mut self) {
        self.kernel.keep_best();
    }

    #[inline(always)]
    fn restore_best(&mut self) {
        self.kernel.restore_best();
    }

    fn stash_best(&mut self) {
        self.kernel.stash_best();
    }

    fn restore_stash(&mut self) {
        self.kernel.restore_stash();
    }

    fn restore_start(&mut self) {
        self.kernel.restore_start();
    }

    fn nudge(&mut self, seed: &mut u32) {
        self.kernel.nudge(seed);
    }

    /// Only toward a target within reach: one out of reach is met by the stretch toward it,
    /// which the first attempt finds, and a restart would only trade that pose for another
    /// seed's, a little nearer the target perhaps and far from where the chain was.
    fn limited(&self) -> bool {
        self.task.reachable && self.kernel.limited()
    }

    fn reseed(&mut self, k: u32) -> bool {
        self.kernel.reseed(k)
    }
}
