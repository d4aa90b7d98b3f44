//! The report the solver leaves on every effector: [`IkReport`] and its [`IkStatus`].

use bevy::prelude::*;
use jacobian_ik::StopReason;

/// What the last solver step did for a chain; on every [`IkEffector`](crate::IkEffector).
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq)]
pub struct IkReport {
    /// The outcome, about the pose that is drawn: on a chain layered at a weight below 1
    /// ([`IkLayer`](crate::IkLayer)) the blend between the animation and the solve, on a chain with
    /// [`IkInterpolation`](crate::IkInterpolation) the pose part-way between its last two steps
    /// (judged each frame), both [`Blended`](IkStatus::Blended) unless within tolerance of the
    /// target; on a chain held back by its speed limit, the pose on its way
    /// ([`SpeedLimited`](IkStatus::SpeedLimited) unless within tolerance).
    pub status: IkStatus,
    /// What the solver's own step ended in, where the pose drawn is not the pose it solved (a
    /// blend, an interpolation, a speed limit); `None` where [`status`](Self::status) is the
    /// solve's own. See [`solve_status`](Self::solve_status).
    pub solved: Option<IkStatus>,
    /// Iterations the last step took.
    pub iterations: u32,
    /// Distance from the effector to the target after the last step (world units), in the pose
    /// that is drawn (also when the chain is [`Disabled`](IkStatus::Disabled) and not solved),
    /// or NaN when there was nothing to measure.
    pub error: f32,
    /// Angle between the effector's and the target's rotation after the last step (radians),
    /// for an orientation target ([`IkTarget::with_rotation`](crate::IkTarget::with_rotation)); NaN otherwise.
    pub rotation_error: f32,
    /// Number of joints in the chain.
    pub joints: u32,
    /// Solver steps run since the chain appeared.
    pub steps: u64,
}

impl Default for IkReport {
    fn default() -> Self {
        Self {
            status: IkStatus::NoTarget,
            solved: None,
            iterations: 0,
            error: f32::NAN,
            rotation_error: f32::NAN,
            joints: 0,
            steps: 0,
        }
    }
}

impl IkReport {
    /// Whether the effector, as drawn, is within tolerance of its target.
    #[must_use]
    pub fn converged(&self) -> bool {
        self.status == IkStatus::Stopped(StopReason::Converged)
    }

    /// What the solver's step ended in, about the pose it solved (before any blend with an
    /// animation): [`solved`](Self::solved) where the drawing differs, else
    /// [`status`](Self::status).
    #[must_use]
    pub fn solve_status(&self) -> IkStatus {
        self.solved.unwrap_or(self.status)
    }
}

/// The outcome of a chain's last solver step.
#[derive(Reflect, Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[reflect(Debug, PartialEq)]
pub enum IkStatus {
    /// The step ran the solver, which stopped for this reason, checked against the pose that is
    /// written: [`StopReason::Converged`] within tolerance, [`StopReason::IterationBudget`] still
    /// approaching (the next step continues), [`StopReason::Unreachable`] as close as the chain
    /// gets to a target out of reach, [`StopReason::Stalled`] stuck short of it (joint limits,
    /// axes that cannot reach it, an error that stopped falling).
    Stopped(StopReason),
    /// No [`IkTarget`](crate::IkTarget) names this effector (or it was despawned): the pose is kept.
    NoTarget,
    /// [`IkSettings::enabled`](crate::IkSettings::enabled) is off.
    Disabled,
    /// The chain could not be solved (no joints, a non-finite target, a broken hierarchy, bad
    /// settings): the pose is kept and a warning was logged once.
    Invalid,
    /// The chain is layered over an animation at a weight below 1 ([`IkLayer`](crate::IkLayer)), and the pose
    /// drawn, a blend of the animation and the solve, is farther than the tolerance from the
    /// target ([`IkReport::error`] says how far); the solve's own outcome is
    /// [`IkReport::solved`]. Also a chain drawn part-way between its last two steps
    /// ([`IkInterpolation`](crate::IkInterpolation)) whose drawn effector is farther than the
    /// tolerance from the target.
    Blended,
    /// The chain's speed limit ([`IkSettings::max_speed`](crate::IkSettings::max_speed)) held its joints back this step: the
    /// pose written is on its way to the solve's, farther than the tolerance from the target
    /// ([`IkReport::error`] says how far); the solve's own outcome is [`IkReport::solved`].
    /// Also a layered chain catching up after the level of detail skipped it (it turns back
    /// toward its solve at a bounded speed; see [`IkLevelOfDetail`](crate::IkLevelOfDetail)).
    SpeedLimited,
    /// The level of detail ([`IkLevelOfDetail`](crate::IkLevelOfDetail)) left this layered
    /// chain out of this frame's solves: it is drawn with its last turn over this frame's
    /// animated pose, and [`IkReport::error`] is that drawing's distance from the target.
    Skipped,
}

impl IkStatus {
    /// Why the solver stopped, when it ran.
    #[must_use]
    pub fn stop(self) -> Option<StopReason> {
        match self {
            IkStatus::Stopped(stop) => Some(stop),
            _ => None,
        }
    }
}

impl core::fmt::Display for IkStatus {
    /// A few lowercase words for logs and readouts ("converged", "no target", …).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            IkStatus::Stopped(stop) => stop.fmt(f),
            IkStatus::NoTarget => f.write_str("no target"),
            IkStatus::Disabled => f.write_str("disabled"),
            IkStatus::Invalid => f.write_str("invalid (see the log)"),
            IkStatus::Blended => f.write_str("blended"),
            IkStatus::SpeedLimited => f.write_str("speed limited"),
            IkStatus::Skipped => f.write_str("skipped (level of detail)"),
        }
    }
}

impl From<StopReason> for IkStatus {
    fn from(stop: StopReason) -> Self {
        IkStatus::Stopped(stop)
    }
}
