//! [`IkSystems`]: the system sets the plugin's systems run in.

use bevy::prelude::*;

/// The plugin's system sets, chained in this order in the plugin's schedule, all before
/// [`TransformSystems::Propagate`](bevy::transform::TransformSystems::Propagate).
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum IkSystems {
    /// Empty: a hook for systems that must run before anything IK does (moving targets, say).
    First,
    /// Reads each chain (rebuilt from the hierarchy when something it is built from changed)
    /// and its target, and solves, in the same visit, each chain that shares no joint with
    /// another and reaches for a position only; groups the chains that share joints (or reach
    /// for a rotation) into skeletons for [`SolveShared`](Self::SolveShared).
    Solve,
    /// Solves the chains [`Solve`](Self::Solve) left: each group as one skeleton, the others one
    /// by one (all in parallel).
    SolveShared,
    /// Writes solved angles into [`Joint`](crate::Joint)s and joint rotations into `Transform`s.
    Writeback,
    /// Empty: a hook for systems that read the solved pose in the same schedule.
    Last,
    /// The humanoid preset's work over the animated pose before the layered chains are solved
    /// ([`IkLookAt`](crate::IkLookAt)'s turn of the head): in `PostUpdate`, after
    /// [`AnimationSystems`](bevy::app::AnimationSystems), before [`Layered`](Self::Layered). A
    /// system that places targets from the animated pose runs before it.
    Body,
    /// The chains layered over an animation ([`IkLayer`](crate::IkLayer)), prepared, solved and written in one
    /// go each frame: in `PostUpdate`, after [`AnimationSystems`](bevy::app::AnimationSystems) (and after
    /// [`Last`](Self::Last) when the plugin's schedule is `PostUpdate` too), before
    /// [`TransformSystems::Propagate`](bevy::transform::TransformSystems::Propagate).
    Layered,
}
