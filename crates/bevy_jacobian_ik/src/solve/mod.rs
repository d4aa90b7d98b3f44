//! The solve, a file per job: the passes it runs in, the targets' claims, each chain's
//! preparation, the split into parallel tasks, the solving, the chains that share joints solved
//! as one skeleton, and the write-back into the joints. [`IkSolvePlugin`] runs the fixed pass;
//! the layered pass is [`IkLayerPlugin`](crate::IkLayerPlugin)'s.

pub(crate) mod groups;
pub(crate) mod pass;
pub(crate) mod prepare;
pub(crate) mod solving;
pub(crate) mod targets;
pub(crate) mod tasks;
pub(crate) mod writeback;

use bevy::ecs::intern::Interned;
use bevy::ecs::schedule::ScheduleLabel;
use bevy::prelude::*;
use bevy::transform::TransformSystems;

use crate::IkSystems;
use crate::registry::ensure_core;
use crate::slots::JointValues;
use crate::structure::watch_joints;
use pass::Fixed;

/// The fixed pass: every step of its schedule (each [`FixedUpdate`] by default), each chain not
/// layered over an animation reaches for its target and its joints are written, in the sets
/// [`IkSystems::First`] to [`IkSystems::Last`]. Part of [`IkPlugins`](crate::IkPlugins).
pub struct IkSolvePlugin {
    schedule: Interned<dyn ScheduleLabel>,
}

impl Default for IkSolvePlugin {
    fn default() -> Self {
        Self::new(FixedUpdate)
    }
}

impl IkSolvePlugin {
    /// The fixed pass solving in `schedule`.
    #[must_use]
    pub fn new(schedule: impl ScheduleLabel) -> Self {
        Self {
            schedule: schedule.intern(),
        }
    }
}

impl Plugin for IkSolvePlugin {
    fn build(&self, app: &mut App) {
        ensure_core(app);
        app.init_resource::<solving::Deferred<Fixed>>()
            .init_resource::<JointValues<Fixed>>()
            .init_resource::<groups::IkGroups<Fixed>>()
            .configure_sets(
                self.schedule,
                (
                    IkSystems::First,
                    IkSystems::Solve,
                    IkSystems::SolveShared,
                    IkSystems::Writeback,
                    IkSystems::Last,
                )
                    .chain()
                    .before(TransformSystems::Propagate),
            )
            .add_systems(
                self.schedule,
                (
                    (
                        watch_joints::<Fixed>,
                        prepare::prepare_chains::<Fixed>,
                        groups::group_chains::<Fixed>,
                    )
                        .chain()
                        .in_set(IkSystems::Solve),
                    (
                        solving::solve_chains::<Fixed>,
                        groups::solve_groups::<Fixed>,
                    )
                        .chain()
                        .in_set(IkSystems::SolveShared),
                    writeback::write_joints::<Fixed>.in_set(IkSystems::Writeback),
                ),
            );
    }
}
