//! The solve loop every single-chain solve runs, whatever its kernel: the stop tests, the
//! line search, the remedies for a slow solve (less damping, column scaling, nudges), the
//! best-pose bookkeeping, and the reason it stopped.

use glam::Vec3;

use super::report::StopReason;
use super::settings::SolverSettings;
use crate::wrap_angle;

/// Iterations of too little progress before the solver reacts (lower `λ`, or nudge the pose).
pub(crate) const STALL_ITERATIONS: u32 = 2;
/// An iteration "makes progress" when it removes at least this fraction of the error.
pub(crate) const PROGRESS: f32 = 0.3;
/// Iterations without any improvement of the best error after which, with every other remedy
/// tried, the pose is nudged even if the gradient is not quite zero (a near-saddle).
pub(crate) const STAGNANT_ITERATIONS: u32 = 6;
/// The least damping a stalled solve lowers `λ` to, relative to the chain's reach.
pub(crate) const MIN_DAMPING: f32 = 1e-4;
/// How often one solve may nudge a pose out of a stuck configuration.
pub(crate) const MAX_NUDGES: u32 = 8;
/// Largest nudge per joint, radians.
const NUDGE: f32 = 0.3;

/// Where the solve loop stands: the error it must beat and how it adapts.
pub(crate) struct Progress {
    best_error: f32,
    previous_error: f32,
    pub(crate) lambda: f32,
    pub(crate) step_scale: f32,
    /// Solve in column-normalized joint coordinates (each column scaled to unit length).
    pub(crate) scaled: bool,
    slow: u32,
    /// Iterations since the best error last improved at all.
    stagnant: u32,
    /// The last iteration was undone; this one starts again from the best pose.
    retrying: bool,
    nudges: u32,
    seed: u32,
    /// No joint has limits or a weight other than 1: every step is the method's step as it is.
    pub(crate) free_chain: bool,
}

impl Progress {
    /// A solve's start: damping `λ`, a full step, no remedies tried yet.
    pub(crate) fn new(lambda: f32, free_chain: bool) -> Self {
        Self {
            best_error: f32::INFINITY,
            previous_error: f32::INFINITY,
            lambda,
            step_scale: 1.0,
            scaled: false,
            slow: 0,
            stagnant: 0,
            retrying: false,
            nudges: 0,
            seed: 0x9E37_79B9,
            free_chain,
        }
    }
}

/// What one solve aims at, in the frame its kernel evaluates in.
pub(crate) struct Task {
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

impl Task {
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

/// A change of the error smaller than this fraction of it (plus the reach's rounding noise)
/// is neither an improvement nor a worse pose.
pub(crate) const SIGNIFICANT: f32 = 1e-4;

/// Whether `error` improves on `on` by more than rounding.
#[inline]
pub(crate) fn improves(error: f32, on: f32, noise: f32) -> bool {
    error < on * (1.0 - SIGNIFICANT) - noise
}

/// Why a solve that used its `iterations` budget stopped: [`StopReason::IterationBudget`] while
/// its best error improved on its initial one, else [`StopReason::Stalled`], however many
/// iterations it was given.
#[inline]
pub(crate) fn budget_stop(iterations: u32, initial: f32, best: f32, noise: f32) -> StopReason {
    if iterations == 0 || improves(best, initial, noise) {
        StopReason::IterationBudget
    } else {
        StopReason::Stalled
    }
}

/// What a solve's loop derives from the chain's reach (the same for single solves and lanes).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ReachLimits {
    /// Longest error vector a step sees.
    pub(crate) max_error: f32,
    /// The least damping a stalled solve lowers `λ` to.
    pub(crate) min_lambda: f32,
    /// Changes of the error smaller than this are rounding, not a worse pose.
    pub(crate) noise: f32,
}

impl ReachLimits {
    #[inline]
    pub(crate) fn new(settings: &SolverSettings, reach: f32) -> Self {
        Self {
            max_error: settings
                .max_error_step
                .min(2.0 * reach.max(f32::MIN_POSITIVE)),
            min_lambda: settings.damping.min(MIN_DAMPING * reach),
            noise: 1e-7 * reach,
        }
    }
}

/// How a solve loop ended.
pub(crate) struct Outcome {
    pub(crate) stop: StopReason,
    pub(crate) iterations: u32,
    pub(crate) initial_error: f32,
    pub(crate) error: f32,
    /// The effector in the pose the kernel ended in (its frame).
    pub(crate) effector: Vec3,
}

/// The joint-space side of a solve: where the angles live while it runs, how the effector and
/// the Jacobian are evaluated, and how a step moves the angles. The loop in [`run`] is the same
/// for all of them; the general kernel works on a [`Chain`](crate::Chain) in place, the yaw-pitch kernel on a
/// fixed-size copy of the arm's angles.
pub(crate) trait Kernel {
    /// The effector for the current angles (in the kernel's frame). Whatever the Jacobian needs
    /// is kept for [`jacobian`](Self::jacobian).
    fn evaluate(&mut self) -> Vec3;
    /// The Jacobian at the pose last evaluated, whose effector was `effector`.
    fn jacobian(&mut self, effector: Vec3);
    /// [`is_stuck`] for the Jacobian last computed.
    fn is_stuck(&self, e: Vec3, ratio: f32) -> bool;
    /// One update of the angles toward removing `e`.
    fn step(&mut self, e: Vec3, settings: &SolverSettings, progress: &Progress);
    /// Remembers the current angles as the best so far.
    fn keep_best(&mut self);
    /// Goes back to the best angles.
    fn restore_best(&mut self);
    /// Goes back to the angles the solve started from.
    fn restore_start(&mut self);
    /// [`nudge`]s the angles.
    fn nudge(&mut self, seed: &mut u32);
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
}

/// The solve loop (see [`Solver::solve`](crate::Solver::solve)): error, stop tests, line search, the remedies for a
/// slow solve, the step; the kernel ends in the best pose seen, and the stop reason is checked
/// against that pose.
#[inline]
pub(crate) fn run<K: Kernel>(
    kernel: &mut K,
    settings: &SolverSettings,
    task: &Task,
    progress: &mut Progress,
) -> Outcome {
    let mut initial_error = f32::NAN;
    let mut initial_goal_error = f32::NAN;
    let mut best_target_error = f32::INFINITY;
    let (mut initial_effector, mut best_effector) = (Vec3::NAN, Vec3::NAN);
    let mut iterations = 0;
    // The best error when the loop last nudged a pose stuck out of reach (see below).
    let mut probed = f32::INFINITY;
    let noise = task.limits.noise;
    let stop = loop {
        let effector = kernel.evaluate();
        let e = task.goal - effector;
        let error = e.length();
        let target_error = if task.reachable {
            error
        } else {
            task.target.distance(effector)
        };
        if initial_error.is_nan() {
            initial_error = target_error;
            initial_goal_error = error;
            initial_effector = effector;
        }
        let improved = error < progress.best_error * (1.0 - PROGRESS);
        if improves(error, progress.best_error, noise) {
            progress.stagnant = 0;
        } else {
            progress.stagnant += 1;
        }
        if error < progress.best_error {
            progress.best_error = error;
            best_target_error = target_error;
            best_effector = effector;
            kernel.keep_best();
        }
        // Out of reach, the best any pose can do is `|t − base| − reach` from the target;
        // within tolerance of that is as close as such a target gets (waiting for the goal
        // itself would spend every iteration creeping along the singular, fully stretched
        // pose).
        if let Some(stop) = task.arrived(effector, target_error, error, settings.tolerance) {
            if error > progress.best_error {
                // Out of reach, the pose nearest the goal need not be the one at the reach
                // sphere's closest point: the pose that got there is the one to leave.
                progress.best_error = error;
                best_target_error = target_error;
                best_effector = effector;
                kernel.keep_best();
            }
            break stop;
        }
        if iterations >= settings.max_iterations {
            break budget_stop(iterations, initial_goal_error, progress.best_error, noise);
        }
        iterations += 1;
        if error > progress.previous_error * (1.0 + SIGNIFICANT) + noise {
            // The linearisation overshot: undo, and retry a shorter step from the best pose
            // (a backtracking line search).
            progress.step_scale *= 0.5;
            kernel.restore_best();
            progress.previous_error = progress.best_error;
            progress.retrying = true;
            continue;
        }
        if progress.retrying {
            // Back at the best pose after an overshoot: not a sign of a stall.
            progress.retrying = false;
        } else {
            // The last step was accepted: let the next one be longer again.
            progress.step_scale = (progress.step_scale * 2.0).min(1.0);
            progress.slow = if improved { 0 } else { progress.slow + 1 };
        }
        progress.previous_error = error;

        kernel.jacobian(effector);
        // Out of reach, a pose where no joint can bring the effector nearer the target to
        // first order: every column's share along the error, relative to the columns' size,
        // below `tolerance / reach`. (A first-order test is loose along soft directions such
        // as an arm bent into a shallow Z, hence the square of the ratio, not the ratio: bends
        // left behind are then far below the tolerance.) That holds at the closest pose, but
        // also at the farthest (the chain stretched straight away from the target) and at
        // saddles (folded back): first order cannot tell them apart, a nudge can. The pose
        // is the closest once a nudge from it finds nothing better.
        if !task.reachable
            && kernel.is_stuck(
                task.target - effector,
                (settings.tolerance / task.reach).powi(2),
            )
        {
            if probed.is_finite() && !improves(progress.best_error, probed, noise) {
                break StopReason::Unreachable;
            }
            probed = progress.best_error;
            if !nudge_out(kernel, settings, progress) {
                break StopReason::Stalled;
            }
            continue;
        }
        let clamped = clamp_length(e, error, task.limits.max_error);
        if progress.slow >= STALL_ITERATIONS {
            progress.slow = 0;
            if settings.method.is_damped() && progress.lambda > task.limits.min_lambda {
                progress.lambda = (progress.lambda * 0.1).max(task.limits.min_lambda);
            } else if !progress.scaled {
                progress.scaled = true;
            } else if kernel.is_stuck(clamped, 1e-4) || progress.stagnant >= STAGNANT_ITERATIONS {
                if !nudge_out(kernel, settings, progress) {
                    break StopReason::Stalled;
                }
                continue;
            }
        }
        if !kernel.turn_yaw(e, task.limits.max_error, settings, progress) {
            kernel.step(clamped, settings, progress);
        }
    };
    kernel.restore_best();
    let (mut error, mut goal_error, mut effector) =
        (best_target_error, progress.best_error, best_effector);
    // Only possible out of reach: the best pose for the goal can be a hair farther from the
    // target itself than the start was. Far away the distances themselves round by more than
    // that (a unit at 10⁷), so the poses are compared by their excess over the reach sphere,
    // and a pose kept for it reports no more than the start's distance.
    let worse = if task.reachable {
        error > initial_error
    } else {
        task.excess(effector, error) > task.excess(initial_effector, initial_error)
    };
    if worse {
        kernel.restore_start();
        (error, goal_error, effector) = (initial_error, initial_goal_error, initial_effector);
    } else {
        error = error.min(initial_error);
    }
    // The reason is the pose's: the one the chain is left in, which is the best seen rather
    // than the last.
    let stop = match task.arrived(effector, error, goal_error, settings.tolerance) {
        Some(arrived) => arrived,
        None if stop == StopReason::Converged => StopReason::Stalled,
        None => stop,
    };
    Outcome {
        stop,
        iterations,
        initial_error,
        error,
        effector,
    }
}

/// Nudges the pose out of a stuck configuration and starts the solve's remedies afresh, unless
/// the solve has used its nudges (then `false`). The line search starts again from the nudged
/// pose: were the best pose kept as its anchor, the first step from the nudged pose that
/// overshot would go back to the stuck one (a saddle is the best pose seen until the solve gets
/// past it). The solve still ends no worse than it started.
fn nudge_out<K: Kernel>(
    kernel: &mut K,
    settings: &SolverSettings,
    progress: &mut Progress,
) -> bool {
    if progress.nudges == MAX_NUDGES {
        return false;
    }
    progress.nudges += 1;
    kernel.nudge(&mut progress.seed);
    progress.lambda = settings.damping;
    progress.scaled = false;
    progress.step_scale = 1.0;
    progress.previous_error = f32::INFINITY;
    progress.best_error = f32::INFINITY;
    true
}

/// The factor that applies the line search's `step_scale` and keeps every joint's turn within
/// `max_angle`.
#[inline]
pub(crate) fn step_scale(delta: &[f32], step_scale: f32, max_angle: f32) -> f32 {
    let largest = delta.iter().fold(0.0f32, |m, d| m.max(d.abs()));
    if largest > max_angle {
        step_scale * max_angle / largest
    } else {
        step_scale
    }
}

/// `e` shortened to at most `max`, given its length (which may be large but is finite).
#[inline]
pub(crate) fn clamp_length(e: Vec3, length: f32, max: f32) -> Vec3 {
    if length > max { e * (max / length) } else { e }
}

/// Whether no joint can move the effector along `e` to first order: `|Jᵀe|²` is at most
/// `ratio · |J|² |e|²` (a saddle or minimum of the error, as at a stretched or folded singular
/// pose; `ratio` is the squared sine of the misalignment allowed).
pub(crate) fn is_stuck(columns: &[Vec3], e: Vec3, ratio: f32) -> bool {
    let (gradient, norm) = columns.iter().fold((0.0f32, 0.0f32), |(g, n), c| {
        let d = c.dot(e);
        (g + d * d, n + c.length_squared())
    });
    gradient <= ratio * norm * e.length_squared()
}

/// Turns every joint by a deterministic pseudo-random angle in `[-NUDGE, NUDGE]` (scaled by its
/// weight when that is below 1; frozen joints stay put).
pub(crate) fn nudge(joints: &mut [crate::Joint], seed: &mut u32) {
    for joint in joints {
        let unit = nudge_unit(seed);
        if joint.weight > 0.0 {
            let turn = unit * NUDGE * joint.weight.min(1.0);
            joint.angle = joint.admissible_angle(joint.angle + turn);
        }
    }
}

/// [`nudge`] for free joints (no limits, weight 1) given as their angles.
pub(crate) fn nudge_free(angles: &mut [f32], seed: &mut u32) {
    for angle in angles {
        *angle = wrap_angle(*angle + nudge_unit(seed) * NUDGE);
    }
}

/// The next pseudo-random number in `[-1, 1]`: xorshift32, reproducible, no dependency, plenty
/// for a nudge.
#[inline]
fn nudge_unit(seed: &mut u32) -> f32 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 17;
    *seed ^= *seed << 5;
    (*seed as f32 / u32::MAX as f32) * 2.0 - 1.0
}
