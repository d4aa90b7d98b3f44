//! The solve loop every single-chain solve runs, whatever its kernel: the stop tests, the
//! line search, the remedies for a slow solve (less damping, column scaling, nudges), the
//! best-pose bookkeeping, and the reason it stopped.

use glam::Vec3;

use super::report::StopReason;
use super::rules::{Checkpoints, Control, improves};
use super::settings::SolverSettings;

/// Iterations without any improvement of the best error after which, with every other remedy
/// tried, the pose is nudged even if the gradient is not quite zero (a near-saddle).
pub(crate) const STAGNANT_ITERATIONS: u32 = 6;
/// The least damping a stalled solve lowers `λ` to, relative to the chain's reach.
pub(crate) const MIN_DAMPING: f32 = 1e-4;
/// A pose is stuck when `|Jᵀe|² ≤ STUCK_RATIO · |J|² |e|²`: no joint moves the effector along
/// the error by more than a hundredth of what it could (see [`is_stuck`]).
pub(crate) const STUCK_RATIO: f32 = 1e-4;
/// How often one solve may nudge a pose out of a stuck configuration.
pub(crate) const MAX_NUDGES: u32 = 8;

/// Where the solve loop stands: the [`Control`] every solve shares with the SIMD lanes (the
/// error to beat, the line search, the damping), and the remedies only a single solve has.
pub(crate) struct Progress {
    pub(crate) control: Control<f32>,
    /// Solve in column-normalized joint coordinates (each column scaled to unit length).
    pub(crate) scaled: bool,
    /// Iterations since the best error last improved at all.
    stagnant: u32,
    nudges: u32,
    seed: u32,
    /// No joint has limits or a weight other than 1: every step is the method's step as it is.
    pub(crate) free_chain: bool,
}

impl Progress {
    /// A solve's start: damping `λ`, a full step, no remedies tried yet.
    pub(crate) fn new(lambda: f32, free_chain: bool) -> Self {
        Self {
            control: Control::new(lambda),
            scaled: false,
            stagnant: 0,
            nudges: 0,
            seed: 0x9E37_79B9,
            free_chain,
        }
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
pub(crate) struct Outcome<P> {
    pub(crate) stop: StopReason,
    pub(crate) iterations: u32,
    pub(crate) initial_error: f32,
    pub(crate) error: f32,
    /// What the objective reports of the pose it ended in (the effector, for one target).
    pub(crate) point: P,
}

/// Where a solve keeps the poses it may go back to (the best so far, one stashed aside before a
/// nudge, the start), and how it nudges the current one. Both sides of a solve have them: an
/// [`Objective`] and a joint-space [`Kernel`](super::reach::Kernel).
pub(crate) trait Poses {
    /// Remembers the current angles as the best so far.
    fn keep_best(&mut self);
    /// Goes back to the best angles.
    fn restore_best(&mut self);
    /// Remembers the best angles aside, before a nudge leaves them.
    fn stash_best(&mut self);
    /// Goes back to the angles stashed aside.
    fn restore_stash(&mut self);
    /// Goes back to the angles the solve started from.
    fn restore_start(&mut self);
    /// [`nudge`]s the angles.
    fn nudge(&mut self, seed: &mut u32);
    /// Whether a stuck pose may be nudged at all: not where the pose to leave is one the solve
    /// must keep (a pass that only moves within the poses reaching the target).
    fn can_nudge(&self) -> bool {
        true
    }
    /// Whether a joint that may move has limits: then a stall short of the goal may be the
    /// limits' doing (a limit in the way, or a basin they close off), and a restart from
    /// another seed can get round it.
    fn limited(&self) -> bool {
        false
    }
    /// Moves the angles to restart seed `k` (see [`seed_pose`]); whether it could.
    fn reseed(&mut self, _k: u32) -> bool {
        false
    }
}

/// One evaluation of a pose against the task.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Sample<P> {
    /// What the loop minimizes: the (weighted) distance to the goal, which out of reach is the
    /// nearest point the chain can get to.
    pub(crate) error: f32,
    /// What a report calls the error: the distance to the target itself.
    pub(crate) target_error: f32,
    /// Whether the pose is as far as the solve can go, and why.
    pub(crate) arrived: Option<StopReason>,
    /// What the objective reports of this pose.
    pub(crate) point: P,
}

/// The task-space side of a solve: what the loop in [`run`] minimizes and how it tells that it
/// has arrived. One target for a chain ([`Reach`](super::reach::Reach), over a [`Kernel`](super::reach::Kernel)); several goals, positions
/// and rotations, for a skeleton. The loop's control (progress, line search, damping schedule,
/// nudges, best pose, stop reasons) is the same for all of them.
///
/// A task with more rows (a ball joint's three columns, secondary objectives projected into
/// the null space of the task) is another implementation; the loop does not change.
pub(crate) trait Objective: Poses {
    /// What a report carries of a pose (the effector for one target, nothing for a skeleton).
    type Point: Copy;
    /// Evaluates the current pose. Whatever the Jacobian and the step need beyond the sample
    /// is kept.
    fn evaluate(&mut self, tolerance: f32) -> Sample<Self::Point>;
    /// The Jacobian at the pose last evaluated, whose sample is `at`.
    fn jacobian(&mut self, at: &Sample<Self::Point>);
    /// Out of reach, no joint can bring the effector nearer the target to first order, with
    /// the misalignment left worth less than `tolerance` (a stationary pose: the closest, the
    /// farthest, or a saddle; a nudge tells them apart).
    fn stationary_out_of_reach(&self, _at: &Sample<Self::Point>, _tolerance: f32) -> bool {
        false
    }
    /// No joint can move the effector along the (clamped) error at all (`Jᵀe ≈ 0`).
    fn stuck(&self, _at: &Sample<Self::Point>) -> bool {
        false
    }
    /// Whether the steps can be taken in column-normalized joint coordinates (a remedy for a
    /// slow solve).
    fn can_scale_columns(&self) -> bool {
        false
    }
    /// One update of the angles toward the goal, from the pose last evaluated (sample `at`).
    fn step(&mut self, at: &Sample<Self::Point>, settings: &SolverSettings, progress: &Progress);
    /// Whether pose `a` is farther from the target than pose `b` (beyond rounding).
    fn worse(&self, a: &Sample<Self::Point>, b: &Sample<Self::Point>) -> bool {
        a.target_error > b.target_error
    }
    /// Why the solve stopped when its nudges ran out.
    fn out_of_nudges(&self) -> StopReason {
        StopReason::Stalled
    }
}

/// The solve loop every solve runs (see [`Solver::solve`](crate::Solver::solve)): error, stop
/// tests, line search, the remedies for a slow solve, the step; the objective ends in the best
/// pose seen, and the stop reason is checked against that pose.
#[inline]
pub(crate) fn run<O: Objective>(
    objective: &mut O,
    settings: &SolverSettings,
    limits: &ReachLimits,
    progress: &mut Progress,
) -> Outcome<O::Point> {
    let tolerance = settings.tolerance;
    let mut initial: Option<Sample<O::Point>> = None;
    let mut best: Option<Sample<O::Point>> = None;
    // The best pose before the last nudge left it, when it is better than any since.
    let mut stashed: Option<Sample<O::Point>> = None;
    let mut iterations = 0;
    let mut attempts = Attempts::new(settings);
    // The best error when the loop last nudged a pose stuck out of reach (see below).
    let mut probed = f32::INFINITY;
    let noise = limits.noise;
    // Stops the loop with `stop`, unless the attempt fell short in a way a restart may get out
    // of: a stall, or a budget spent (a slow attempt is outrun by one from a better seed).
    macro_rules! stop_or_restart {
        ($stop:expr) => {{
            let stop = $stop;
            if matches!(stop, StopReason::Stalled | StopReason::IterationBudget)
                && restart(
                    objective,
                    settings,
                    progress,
                    (&mut best, &mut stashed),
                    (&mut attempts, iterations),
                )
            {
                probed = f32::INFINITY;
                continue;
            }
            break stop;
        }};
    }
    let stop = loop {
        let sample = objective.evaluate(tolerance);
        let error = sample.error;
        if initial.is_none() {
            initial = Some(sample);
        }
        if improves(error, progress.control.best_error, noise) {
            progress.stagnant = 0;
        } else {
            progress.stagnant += 1;
        }
        let arrived = sample.arrived.is_some();
        let record = progress.control.record(error, arrived, true);
        if record.kept {
            best = Some(sample);
            objective.keep_best();
        }
        attempts.mark(iterations, progress.control.best_error);
        // Out of reach, the best any pose can do is `|t − base| − reach` from the target;
        // within tolerance of that is as close as such a target gets (waiting for the goal
        // itself would spend every iteration creeping along the singular, fully stretched
        // pose). The pose that met the stop test is the one to leave, even where another has
        // as small an error (out of reach, the pose nearest the goal need not be the one at
        // the reach sphere's closest point; a skeleton's weighted error can tie or beat a pose
        // that misses one goal): `record` keeps it.
        if let Some(stop) = sample.arrived {
            break stop;
        }
        if iterations >= attempts.budget {
            let start = initial.map_or(f32::NAN, |s| s.error);
            // Stalled where no longer falling at a rate that makes another call worth it: it
            // would creep (along a limit, out of a narrow basin, toward a pose it cannot
            // reach), not arrive.
            let best = progress.control.best_error;
            stop_or_restart!(attempts.budget_stop(iterations, start, best, noise, settings));
        }
        iterations += 1;
        if progress.control.search(error, &record, true, noise) {
            // The linearisation overshot: undo, and retry a shorter step from the best pose
            // (a backtracking line search).
            objective.restore_best();
            continue;
        }

        objective.jacobian(&sample);
        // A stationary pose out of reach is the closest, the farthest (the chain stretched
        // straight away from the target) or a saddle (folded back): first order cannot tell
        // them apart, a nudge can. The pose is the closest once a nudge from it finds nothing
        // better.
        if objective.stationary_out_of_reach(&sample, tolerance) {
            if probed.is_finite() && !improves(progress.control.best_error, probed, noise) {
                break StopReason::Unreachable;
            }
            probed = progress.control.best_error;
            attempts.nudged(progress.control.best_error);
            let kept = (&mut best, &mut stashed, attempts.restarted());
            if !nudge_out(objective, settings, progress, kept) {
                break objective.out_of_nudges();
            }
            continue;
        }
        let damped = settings.method.is_damped();
        let remedy = progress.control.stall(true, damped, limits.min_lambda);
        if remedy {
            if !progress.scaled && objective.can_scale_columns() {
                progress.scaled = true;
            } else if objective.stuck(&sample) || progress.stagnant >= STAGNANT_ITERATIONS {
                attempts.nudged(progress.control.best_error);
                let kept = (&mut best, &mut stashed, attempts.restarted());
                if !nudge_out(objective, settings, progress, kept) {
                    stop_or_restart!(objective.out_of_nudges());
                }
                continue;
            }
        }
        objective.step(&sample, settings, progress);
    };
    let start = initial.expect("the loop evaluates the start before it stops");
    let mut end = match best {
        Some(best) => {
            objective.restore_best();
            best
        }
        None => start,
    };
    // A pose that a nudge or a restart left and nothing since has beaten. A pose that met the
    // stop test stays: a skeleton's weighted error can favour a pose that misses one goal.
    let mut stop = stop;
    // After restarts that did not arrive, back to the first attempt's best, however their
    // errors compare: a restart trades the pose for one from another seed only to reach the
    // target, never for a pose a little nearer it but far from the one it started from.
    if let Some(stash) = stashed
        && end.arrived.is_none()
        && (stash.arrived.is_some() || attempts.restarted() || objective.worse(&end, &stash))
    {
        objective.restore_stash();
        end = stash;
        // The pose was left because it had stopped improving: calling again from it would
        // not continue.
        if stop == StopReason::IterationBudget {
            stop = StopReason::Stalled;
        }
    }
    // Only possible out of reach: the best pose for the goal can be a hair farther from the
    // target itself than the start was.
    if end.arrived.is_none() && objective.worse(&end, &start) {
        objective.restore_start();
        end = start;
    } else {
        end.target_error = end.target_error.min(start.target_error);
    }
    // The reason is the pose's: the one the chain is left in, which is the best seen rather
    // than the last.
    let stop = match end.arrived {
        Some(arrived) => arrived,
        None if stop == StopReason::Converged => StopReason::Stalled,
        None => stop,
    };
    Outcome {
        stop,
        iterations,
        initial_error: start.target_error,
        error: end.target_error,
        point: end.point,
    }
}

/// Nudges the pose out of a stuck configuration and starts the solve's remedies afresh, unless
/// the solve has used its nudges (then `false`). The line search starts again from the nudged
/// pose: were the best pose kept as its anchor, the first step from the nudged pose that
/// overshot would go back to the stuck one (a saddle is the best pose seen until the solve gets
/// past it). The best pose so far is stashed aside, and the solve ends in it if nothing after
/// the nudge does better.
fn nudge_out<O: Objective>(
    objective: &mut O,
    settings: &SolverSettings,
    progress: &mut Progress,
    (best, stashed, restarted): (&mut Kept<O::Point>, &mut Kept<O::Point>, bool),
) -> bool {
    if progress.nudges == MAX_NUDGES || !objective.can_nudge() {
        return false;
    }
    progress.nudges += 1;
    // In a restart's attempt nothing is set aside: unless the attempt arrives, the solve goes
    // back to the first attempt's pose.
    if !restarted {
        set_aside(objective, best, stashed);
    }
    objective.nudge(&mut progress.seed);
    progress.control.restart(settings.damping);
    progress.scaled = false;
    true
}

/// The budget of a solve and its restarts: `max_iterations`, and as much again for each
/// restart; and the attempt's best error (over its nudges) at two recent checkpoints a quarter
/// of that apart, which tell whether the error is still falling at a rate that makes more
/// iterations worthwhile.
struct Attempts {
    budget: u32,
    restarts: u32,
    /// The best error of this attempt before its last nudge (a nudge starts the control's
    /// best afresh).
    before_nudge: f32,
    checkpoints: Checkpoints<f32>,
}

impl Attempts {
    fn new(settings: &SolverSettings) -> Self {
        Self {
            budget: settings.max_iterations,
            restarts: 0,
            before_nudge: f32::INFINITY,
            checkpoints: Checkpoints::new(settings.max_iterations),
        }
    }

    /// Takes in the control's best error after `iterations`: a checkpoint when one is due.
    #[inline]
    fn mark(&mut self, iterations: u32, best: f32) {
        (self.checkpoints).mark(true, iterations as f32, self.before_nudge.min(best));
    }

    /// Before a nudge starts the control's best afresh: keeps the attempt's best.
    fn nudged(&mut self, best: f32) {
        self.before_nudge = self.before_nudge.min(best);
    }

    /// Why the attempt stopped when its budget ran out after `iterations`, from its first
    /// error `initial` and the control's `best` (see [`Checkpoints::budget_stop`]).
    fn budget_stop(
        &self,
        iterations: u32,
        initial: f32,
        best: f32,
        noise: f32,
        settings: &SolverSettings,
    ) -> StopReason {
        let attempt = self.before_nudge.min(best);
        (self.checkpoints).budget_stop(
            iterations,
            initial,
            best,
            attempt,
            noise,
            settings.max_iterations,
        )
    }

    fn left(&self, settings: &SolverSettings) -> bool {
        self.restarts < settings.restarts
    }

    /// Whether the attempt under way is a restart's (not the first).
    fn restarted(&self) -> bool {
        self.restarts > 0
    }

    /// A restart after `iterations`: a budget of its own, and no history.
    fn begin(&mut self, iterations: u32, settings: &SolverSettings) {
        self.restarts += 1;
        self.budget = iterations + settings.max_iterations;
        self.before_nudge = f32::INFINITY;
        self.checkpoints.begin(true, iterations as f32);
    }
}

/// A pose the loop may end in: the best one, or one stashed aside.
type Kept<P> = Option<Sample<P>>;

/// An attempt of a chain with limits that stopped short of the target (stalled, or out of
/// budget): a limit may be what is in the way, or the basin it started in a slow one.
/// Starts again from the next seed pose (the best pose so far kept aside, as before a
/// nudge) with the remedies afresh and a budget of its own, while restarts are left; whether
/// it did.
fn restart<O: Objective>(
    objective: &mut O,
    settings: &SolverSettings,
    progress: &mut Progress,
    (best, stashed): (&mut Kept<O::Point>, &mut Kept<O::Point>),
    (attempts, iterations): (&mut Attempts, u32),
) -> bool {
    let short = best.is_some_and(|b| b.target_error > settings.tolerance);
    if !attempts.left(settings) || !short || !objective.limited() {
        return false;
    }
    // The first attempt's best is what the solve returns to unless a restart arrives.
    if !attempts.restarted() {
        set_aside(objective, best, stashed);
    }
    if !objective.reseed(attempts.restarts) {
        return false;
    }
    attempts.begin(iterations, settings);
    progress.control.restart(settings.damping);
    progress.scaled = false;
    progress.nudges = 0;
    progress.stagnant = 0;
    true
}

/// Before the pose leaves the best one (a nudge, a restart): the best pose is stashed aside
/// unless the stash already holds a better one.
fn set_aside<O: Objective>(
    objective: &mut O,
    best: &mut Option<Sample<O::Point>>,
    stashed: &mut Option<Sample<O::Point>>,
) {
    if let Some(b) = best.take()
        && stashed.is_none_or(|s| objective.worse(&s, &b))
    {
        objective.stash_best();
        *stashed = Some(b);
    }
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
