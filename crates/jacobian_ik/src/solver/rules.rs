//! The solve loop's rules, written once for one solve (`f32`) and for four side by side (`Vec4`,
//! the SIMD lanes): what counts as progress, as an overshoot, how the line search and the
//! damping move, and the [`Control`] state they move. The loop in
//! [`solve_loop`](super::solve_loop) and the lanes in [`batch`](super::batch) both run their
//! iterations through [`Control`], so a lane decides exactly as its single solve would.

use super::report::StopReason;

/// An iteration "makes progress" when it removes at least this fraction of the error.
const PROGRESS: f32 = 0.3;
/// Iterations of too little progress before the solver reacts (lower `λ`, or another remedy).
const STALL_ITERATIONS: u32 = 2;
/// What a stalled damped solve multiplies its `λ` by.
const DAMPING_DECAY: f32 = 0.1;
/// What the line search multiplies the step by after an overshoot (and divides it by, up to a
/// full step, after an accepted one).
const BACKTRACK: f32 = 0.5;
/// A change of the error smaller than this fraction of it (plus the reach's rounding noise)
/// is neither an improvement nor a worse pose.
const SIGNIFICANT: f32 = 1e-4;

/// A Jacobian column shorter than this share of the longest is treated as zero where the step
/// normalizes columns.
pub(crate) const NEGLIGIBLE_COLUMN: f32 = 1e-5;

/// The loop's arithmetic, for one solve (`f32`, with `bool` tests) or for four side by side
/// (`Vec4` and its masks, the SIMD lanes): the rules below are written once for both, so a lane
/// decides exactly as its single solve would.
pub(crate) trait LaneMath:
    Copy
    + core::ops::Add<Output = Self>
    + core::ops::Sub<Output = Self>
    + core::ops::Mul<f32, Output = Self>
    + core::ops::Div<f32, Output = Self>
{
    /// The outcome of a comparison: one `bool`, or one per lane (`Default` is all false).
    type Mask: Copy
        + Default
        + core::ops::BitAnd<Output = Self::Mask>
        + core::ops::BitOr<Output = Self::Mask>
        + core::ops::Not<Output = Self::Mask>;
    /// `self < other`.
    fn lt(self, other: Self) -> Self::Mask;
    /// `self > other`.
    fn gt(self, other: Self) -> Self::Mask;
    /// `self >= other`.
    fn ge(self, other: Self) -> Self::Mask;
    /// The smaller of the two.
    fn min(self, other: Self) -> Self;
    /// The larger of the two.
    fn max(self, other: Self) -> Self;
    /// `value` in every lane.
    fn splat(value: f32) -> Self;
    /// `if mask { a } else { b }`, lane by lane.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;
    /// Whether the mask holds in any lane (the rules skip work no lane needs).
    fn any(mask: Self::Mask) -> bool;
}

impl LaneMath for f32 {
    type Mask = bool;
    #[inline(always)]
    fn lt(self, other: Self) -> bool {
        self < other
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn ge(self, other: Self) -> bool {
        self >= other
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        f32::min(self, other)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f32::max(self, other)
    }
    #[inline(always)]
    fn splat(value: f32) -> Self {
        value
    }
    #[inline(always)]
    fn select(mask: bool, a: Self, b: Self) -> Self {
        if mask { a } else { b }
    }
    #[inline(always)]
    fn any(mask: bool) -> bool {
        mask
    }
}

impl LaneMath for glam::Vec4 {
    type Mask = glam::BVec4A;
    #[inline(always)]
    fn lt(self, other: Self) -> glam::BVec4A {
        self.cmplt(other)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> glam::BVec4A {
        self.cmpgt(other)
    }
    #[inline(always)]
    fn ge(self, other: Self) -> glam::BVec4A {
        self.cmpge(other)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        glam::Vec4::min(self, other)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        glam::Vec4::max(self, other)
    }
    #[inline(always)]
    fn splat(value: f32) -> Self {
        glam::Vec4::splat(value)
    }
    #[inline(always)]
    fn select(mask: glam::BVec4A, a: Self, b: Self) -> Self {
        glam::Vec4::select(mask, a, b)
    }
    #[inline(always)]
    fn any(mask: glam::BVec4A) -> bool {
        mask.any()
    }
}

/// Whether `error` improves on `on` by more than rounding.
#[inline(always)]
pub(crate) fn improves<L: LaneMath>(error: L, on: L, noise: L) -> L::Mask {
    error.lt(on * (1.0 - SIGNIFICANT) - noise)
}

/// Whether an iteration made progress: removed at least [`PROGRESS`] of the best error.
#[inline(always)]
pub(crate) fn progressed<L: LaneMath>(error: L, best: L) -> L::Mask {
    error.lt(best * (1.0 - PROGRESS))
}

/// Whether the linearisation overshot: the error grew past rounding since the last iteration.
#[inline(always)]
pub(crate) fn overshot<L: LaneMath>(error: L, previous: L, noise: L) -> L::Mask {
    error.gt(previous * (1.0 + SIGNIFICANT) + noise)
}

/// The line search's step after an overshoot.
#[inline(always)]
pub(crate) fn shortened<L: LaneMath>(step_scale: L) -> L {
    step_scale * BACKTRACK
}

/// The line search's step after an accepted iteration: longer again, up to a full step.
#[inline(always)]
pub(crate) fn lengthened<L: LaneMath>(step_scale: L) -> L {
    (step_scale / BACKTRACK).min(L::splat(1.0))
}

/// A stalled damped solve's next `λ`, not below `min`.
#[inline(always)]
pub(crate) fn decayed<L: LaneMath>(lambda: L, min: L) -> L {
    (lambda * DAMPING_DECAY).max(min)
}

/// The state the loop's control moves from iteration to iteration, for one solve or one per
/// lane: the error to beat, the line search, the damping schedule.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Control<L: LaneMath> {
    /// The smallest error seen since the start or the last nudge.
    pub(crate) best_error: L,
    /// The error of the last pose accepted (the line search's reference).
    pub(crate) previous_error: L,
    /// The damping `λ` of the next step.
    pub(crate) lambda: L,
    /// The line search's fraction of a full step.
    pub(crate) step_scale: L,
    /// Accepted iterations in a row that made too little progress (a count, held as `L`).
    slow: L,
    /// The last iteration was undone; this one starts again from the best pose.
    retrying: L::Mask,
}

/// What one evaluation of a pose means to the control (see [`Control::record`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Record<M> {
    /// The pose is the new best: the solve keeps it.
    pub(crate) kept: M,
    /// It removed at least [`PROGRESS`] of the best error.
    pub(crate) progressed: M,
}

impl<L: LaneMath> Control<L> {
    /// A solve's start: nothing seen, a full step, damping `lambda`.
    #[inline(always)]
    pub(crate) fn new(lambda: L) -> Self {
        Self {
            best_error: L::splat(f32::INFINITY),
            previous_error: L::splat(f32::INFINITY),
            lambda,
            step_scale: L::splat(1.0),
            slow: L::splat(0.0),
            retrying: L::Mask::default(),
        }
    }

    /// Takes in the error of the pose just evaluated, for the solves in `active`: a pose that
    /// beats the best one, or that `arrived` (met a stop test), is kept.
    #[inline(always)]
    pub(crate) fn record(
        &mut self,
        error: L,
        arrived: L::Mask,
        active: L::Mask,
    ) -> Record<L::Mask> {
        let progressed = progressed(error, self.best_error);
        let kept = active & (error.lt(self.best_error) | arrived);
        self.best_error = L::select(kept, error, self.best_error);
        Record { kept, progressed }
    }

    /// The backtracking line search, for the solves in `going` (not stopped): an error grown
    /// past rounding since the last accepted pose is an overshoot (the solve goes back to its
    /// best pose and halves the step; returned), any other pose is accepted (and, unless it is
    /// the retry after an overshoot, lets the next step be longer and counts toward a stall
    /// when it made too little progress).
    #[inline(always)]
    pub(crate) fn search(
        &mut self,
        error: L,
        record: &Record<L::Mask>,
        going: L::Mask,
        noise: L,
    ) -> L::Mask {
        let overshoot = going & overshot(error, self.previous_error, noise);
        if L::any(overshoot) {
            self.step_scale = L::select(overshoot, shortened(self.step_scale), self.step_scale);
            self.previous_error = L::select(overshoot, self.best_error, self.previous_error);
        }
        let accepted = going & !overshoot;
        let fresh = accepted & !self.retrying;
        if L::any(fresh) {
            self.step_scale = L::select(fresh, lengthened(self.step_scale), self.step_scale);
            let slow = L::select(record.progressed, L::splat(0.0), self.slow + L::splat(1.0));
            self.slow = L::select(fresh, slow, self.slow);
        }
        self.retrying = overshoot | (self.retrying & !accepted);
        self.previous_error = L::select(accepted, error, self.previous_error);
        overshoot
    }

    /// The stall test, for the solves in `accepted`: after [`STALL_ITERATIONS`] slow ones, a
    /// solve that is `damped` with `λ` above `min_lambda` lowers it. Returns the stalled solves
    /// that did not lower `λ`: they need another remedy.
    #[inline(always)]
    pub(crate) fn stall(&mut self, accepted: L::Mask, damped: L::Mask, min_lambda: L) -> L::Mask {
        let stalled = accepted & self.slow.ge(L::splat(STALL_ITERATIONS as f32));
        if !L::any(stalled) {
            return stalled;
        }
        self.slow = L::select(stalled, L::splat(0.0), self.slow);
        let lowered = stalled & damped & self.lambda.gt(min_lambda);
        self.lambda = L::select(lowered, decayed(self.lambda, min_lambda), self.lambda);
        stalled & !lowered
    }

    /// A fresh start from a nudged pose: damping `lambda`, a full step, nothing seen.
    #[inline(always)]
    pub(crate) fn restart(&mut self, lambda: L) {
        self.lambda = lambda;
        self.step_scale = L::splat(1.0);
        self.previous_error = L::splat(f32::INFINITY);
        self.best_error = L::splat(f32::INFINITY);
    }
}

impl Control<glam::Vec4> {
    /// A new solve in lane `lane`: nothing seen, a full step, damping `lambda`.
    #[inline(always)]
    pub(crate) fn start(&mut self, lane: usize, lambda: f32) {
        self.best_error[lane] = f32::INFINITY;
        self.previous_error[lane] = f32::INFINITY;
        self.lambda[lane] = lambda;
        self.step_scale[lane] = 1.0;
        self.slow[lane] = 0.0;
        self.retrying.set(lane, false);
    }
}

/// A limited chain whose error, falling at its recent rate for another `max_iterations`, would
/// stay above this share of what it is now has stalled: another call would not be worth it.
const FALLING: f32 = 0.75;

/// Two recent checkpoints of a solve's best error, for one solve or one per lane, a quarter of
/// the budget apart (see [`falling_window`]): whether the error is still falling when the budget
/// runs out is read from them ([`Checkpoints::falling`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Checkpoints<L: LaneMath> {
    /// Iterations between checkpoints.
    window: L,
    /// When the next checkpoint is due.
    next: L,
    /// The older and the newer checkpoint's iteration.
    at: [L; 2],
    /// The older and the newer checkpoint's best error.
    best: [L; 2],
}

impl<L: LaneMath> Checkpoints<L> {
    /// No checkpoint yet, for a budget of `max_iterations`.
    #[inline(always)]
    pub(crate) fn new(max_iterations: u32) -> Self {
        Self {
            window: L::splat(falling_window(max_iterations) as f32),
            next: L::splat(0.0),
            at: [L::splat(0.0); 2],
            best: [L::splat(f32::INFINITY); 2],
        }
    }

    /// Takes in the best error after `iterations`, for the solves in `active`: a checkpoint
    /// where one is due (a single comparison otherwise, every iteration).
    #[inline(always)]
    pub(crate) fn mark(&mut self, active: L::Mask, iterations: L, best: L) {
        let due = active & iterations.ge(self.next);
        if L::any(due) {
            self.at[0] = L::select(due, self.at[1], self.at[0]);
            self.best[0] = L::select(due, self.best[1], self.best[0]);
            self.at[1] = L::select(due, iterations, self.at[1]);
            self.best[1] = L::select(due, best, self.best[1]);
            self.next = L::select(due, iterations + self.window, self.next);
        }
    }

    /// A fresh history from `iterations` on, for the solves in `starting` (a new solve, or a
    /// restart with a budget of its own).
    #[inline(always)]
    pub(crate) fn begin(&mut self, starting: L::Mask, iterations: L) {
        let none = L::splat(f32::INFINITY);
        self.next = L::select(starting, iterations, self.next);
        for (at, best) in self.at.iter_mut().zip(&mut self.best) {
            *at = L::select(starting, iterations, *at);
            *best = L::select(starting, none, *best);
        }
    }
}

impl Checkpoints<glam::Vec4> {
    /// Lane `lane`'s checkpoints.
    #[inline]
    pub(crate) fn lane(&self, lane: usize) -> Checkpoints<f32> {
        Checkpoints {
            window: self.window[lane],
            next: self.next[lane],
            at: self.at.map(|at| at[lane]),
            best: self.best.map(|best| best[lane]),
        }
    }
}

impl Checkpoints<f32> {
    /// Whether `best`, falling for another `max_iterations` at its rate since the checkpoint at
    /// least a window before `iterations` (the newer one if it is, else the older), would fall
    /// below [`FALLING`] of what it is: another call would be worth it. Without a checkpoint to
    /// compare with, it is.
    #[inline]
    pub(crate) fn falling(&self, iterations: u32, best: f32, max_iterations: u32) -> bool {
        let mark = |k: usize| (self.at[k] as u32, self.best[k]);
        let (at, reference) = if iterations >= mark(1).0 + self.window as u32 {
            mark(1)
        } else {
            mark(0)
        };
        if iterations <= at || !reference.is_finite() {
            return true;
        }
        let span = (iterations - at) as f32 / max_iterations.max(1) as f32;
        best <= reference * FALLING.powf(span)
    }

    /// Why a solve that used its `iterations` budget stopped (`initial` its first error, `best`
    /// its best since its last nudge, `attempt` its attempt's best over its nudges):
    /// [`StopReason::IterationBudget`] while its best improved on its start and the attempt is
    /// still [`falling`](Self::falling), else [`StopReason::Stalled`], however many iterations
    /// it was given.
    #[inline]
    pub(crate) fn budget_stop(
        &self,
        iterations: u32,
        initial: f32,
        best: f32,
        attempt: f32,
        noise: f32,
        max_iterations: u32,
    ) -> StopReason {
        let improved = iterations == 0 || improves(best, initial, noise);
        if improved && self.falling(iterations, attempt, max_iterations) {
            StopReason::IterationBudget
        } else {
            StopReason::Stalled
        }
    }
}

/// The window of [`Checkpoints`] for a budget of `max_iterations`: a quarter of it.
#[inline]
pub(crate) fn falling_window(max_iterations: u32) -> u32 {
    (max_iterations / 4).max(1)
}
