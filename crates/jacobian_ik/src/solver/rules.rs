//! The solve loop's rules, written once for one solve (`f32`) and for four side by side (`Vec4`,
//! the SIMD lanes): what counts as progress, as an overshoot, how the line search and the
//! damping move.

/// An iteration "makes progress" when it removes at least this fraction of the error.
const PROGRESS: f32 = 0.3;
/// What a stalled damped solve multiplies its `λ` by.
const DAMPING_DECAY: f32 = 0.1;
/// What the line search multiplies the step by after an overshoot (and divides it by, up to a
/// full step, after an accepted one).
const BACKTRACK: f32 = 0.5;
/// A change of the error smaller than this fraction of it (plus the reach's rounding noise)
/// is neither an improvement nor a worse pose.
const SIGNIFICANT: f32 = 1e-4;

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
    /// The outcome of a comparison: one `bool`, or one per lane.
    type Mask;
    /// `self < other`.
    fn lt(self, other: Self) -> Self::Mask;
    /// `self > other`.
    fn gt(self, other: Self) -> Self::Mask;
    /// The smaller of the two.
    fn min(self, other: Self) -> Self;
    /// The larger of the two.
    fn max(self, other: Self) -> Self;
    /// `value` in every lane.
    fn splat(value: f32) -> Self;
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
