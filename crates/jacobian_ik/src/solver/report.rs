//! What a solve did: why it stopped, and where it left the effector.

use glam::Vec3;

/// Why a solve stopped. The reason is checked against the pose the chain is left in (the best
/// one the solve saw), not the last one it tried.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "bevy_reflect", derive(bevy_reflect::Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Debug, PartialEq))]
pub enum StopReason {
    /// The effector is within the tolerance of the target (whether or not the target is within
    /// the reach sphere).
    Converged,
    /// The iteration budget ran out while the error was still falling: the best error is below
    /// the start's, and at the rate it fell over the last quarter of the budget (or more), it
    /// would fall by at least a quarter in another call of the same budget. That rate is
    /// extrapolated, not promised: calling again (next frame, warm-started) goes on from the
    /// pose reached and never ends worse, but where the remaining error is harder to remove (a
    /// rotation goal near a limit, say) it may remove less than a quarter. A solve that used its
    /// budget without improving on its start is [`Stalled`](Self::Stalled) instead.
    IterationBudget,
    /// Neither within tolerance nor as close as the chain can get: the error stopped falling
    /// short of the target, and nudging the pose out of the stuck configuration did not help (a
    /// joint limit in the way, axes that cannot reach it).
    Stalled,
    /// The target is out of the chain's reach (farther from its base than [`Chain::reach`](crate::Chain::reach), or
    /// nearer than [`Chain::inner_reach`](crate::Chain::inner_reach)) and the effector is within the tolerance of the
    /// closest any pose gets (`|t − base| − reach` from it for a chain that can stretch toward
    /// it), or, for a chain whose bones cannot all line up toward it, at a pose no joint can
    /// improve to first order and a nudge from which found nothing nearer.
    Unreachable,
}

impl core::fmt::Display for StopReason {
    /// A few lowercase words for logs and readouts ("converged", "out of reach", …).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            StopReason::Converged => "converged",
            StopReason::IterationBudget => "still approaching",
            StopReason::Stalled => "stalled",
            StopReason::Unreachable => "out of reach",
        })
    }
}

/// What a solve did: of one chain ([`Solver::solve`](crate::Solver::solve),
/// [`Solver::solve_pose`](crate::Solver::solve_pose)) or of a skeleton's goals together
/// ([`SkeletonSolver::solve`](crate::SkeletonSolver::solve), whose
/// [`errors`](crate::SkeletonSolver::errors) has each effector's).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "bevy_reflect", derive(bevy_reflect::Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Debug, PartialEq))]
pub struct SolveReport {
    /// Iterations taken (Jacobian evaluations); 0 when the chain started within tolerance.
    pub iterations: u32,
    /// Distance from the effector to the target at the start. For a pose goal or a skeleton,
    /// the weighted task error `√Σₖ wₖ (|Δpₖ|² + rₖ² φₖ²)` over the goals (weight `w`, rotation
    /// weight `r`, angle `φ`), which for one position goal of weight 1 is that distance.
    pub initial_error: f32,
    /// The same at the end. Never larger than [`initial_error`](Self::initial_error): the solver
    /// keeps the best pose it saw. For an unreachable target it is at least the distance from
    /// the target to the reach sphere.
    pub error: f32,
    /// Why it stopped.
    pub stop: StopReason,
    /// Where the effector ended (world space, like the target): the position in the pose the
    /// chain was left in, as the solve computed it, so a caller need not run forward
    /// kinematics again. For a skeleton, its first effector's.
    pub effector: Vec3,
    /// The angle (radians) between the effector's frame and the goal rotation at the end; 0 for
    /// a position goal. For a skeleton, its first effector's.
    pub rotation_error: f32,
}

impl SolveReport {
    /// Whether the effector ended within tolerance.
    #[inline]
    #[must_use]
    pub fn converged(&self) -> bool {
        self.stop == StopReason::Converged
    }
}
