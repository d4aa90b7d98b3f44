//! The two passes the solve runs in, over disjoint chains: [`Fixed`], in the plugin's schedule,
//! and [`Layered`], each frame after the animation, for chains with an [`IkLayer`].

use bevy::ecs::query::{ArchetypeFilter, QueryFilter};
use bevy::prelude::*;

use crate::IkLayer;

/// Which chains a run of the systems solves.
pub(crate) trait Pass: Send + Sync + 'static {
    /// The effectors of this pass.
    type Effectors: QueryFilter + ArchetypeFilter + 'static;
    /// The chains layered over an animation (their joints' [`JointLayer`] is active).
    const LAYERED: bool;
}

/// The chains the plugin alone drives, solved in its schedule (each fixed update by default).
pub(crate) struct Fixed;

/// The chains with an [`IkLayer`], solved each frame after the animation.
pub(crate) struct Layered;

impl Pass for Fixed {
    type Effectors = Without<IkLayer>;
    const LAYERED: bool = false;
}

impl Pass for Layered {
    type Effectors = With<IkLayer>;
    const LAYERED: bool = true;
}
