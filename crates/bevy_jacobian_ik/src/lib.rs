#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

mod chain;
mod components;
#[cfg(feature = "gizmos")]
mod gizmos;
mod groups;
mod interpolation;
#[cfg(feature = "gltf")]
mod rig;
#[cfg(feature = "gltf")]
mod skinning;
mod structure;
mod systems;

use bevy::app::RunFixedMainLoopSystems;
use bevy::ecs::intern::Interned;
use bevy::ecs::schedule::ScheduleLabel;
use bevy::prelude::*;
use bevy::transform::TransformSystems;

pub use chain::{ChainProblem, IkChain};
pub use components::{
    IkEffector, IkMethod, IkReport, IkSettings, IkStatus, IkTarget, Joint, JointLimits, JointPose,
};
#[cfg(feature = "gizmos")]
pub use gizmos::{IkGizmoGroup, IkGizmos, IkGizmosPlugin};
pub use interpolation::IkInterpolation;
/// The solver core this plugin runs, for direct use (and its `glam`).
pub use jacobian_ik;
#[cfg(feature = "gltf")]
pub use rig::{IkRig, IkRigStatus, RigError, RigJoint};
#[cfg(feature = "gltf")]
pub use skinning::{SkinningSummary, skinned_mesh_from_weights};

/// Everything a game needs: `use bevy_jacobian_ik::prelude::*;`.
pub mod prelude {
    pub use crate::{
        IkChain, IkEffector, IkInterpolation, IkMethod, IkPlugin, IkReport, IkSettings, IkStatus,
        IkSystems, IkTarget, Joint, JointLimits, JointPose,
    };
    #[cfg(feature = "gizmos")]
    pub use crate::{IkGizmos, IkGizmosPlugin};
    #[cfg(feature = "gltf")]
    pub use crate::{IkRig, IkRigStatus, RigError, RigJoint};
}

/// Adds inverse kinematics: every step of its schedule (by default each [`FixedUpdate`]), each
/// [`IkEffector`] reaches for the [`IkTarget`] that names it, and the chain's [`Joint`]
/// transforms are written.
///
/// # Example
/// ```
/// use bevy::prelude::*;
/// use bevy_jacobian_ik::prelude::*;
///
/// App::new()
///     .add_plugins((MinimalPlugins, TransformPlugin, IkPlugin::default()))
///     .update();
/// ```
///
/// # See also
/// - [`IkPlugin::new`] to run the solver in another schedule.
/// - [`IkSystems`] to order your systems around the solve.
/// - [`IkInterpolation`] for smooth rendering between fixed steps.
pub struct IkPlugin {
    schedule: Interned<dyn ScheduleLabel>,
}

impl Default for IkPlugin {
    fn default() -> Self {
        Self::new(FixedUpdate)
    }
}

impl IkPlugin {
    /// The plugin solving in `schedule`, for example `FixedPostUpdate` to solve after the
    /// game's fixed-step logic, or `PostUpdate` for once per frame (then turn
    /// [`IkInterpolation`] off).
    #[must_use]
    pub fn new(schedule: impl ScheduleLabel) -> Self {
        Self {
            schedule: schedule.intern(),
        }
    }
}

/// The plugin's system sets, chained in this order in the plugin's schedule, all before
/// [`TransformSystems::Propagate`].
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum IkSystems {
    /// Empty: a hook for systems that must run before anything IK does (moving targets, say).
    First,
    /// Builds each chain from the hierarchy, reads its target, and groups the chains that share
    /// joints (or reach for a rotation) into skeletons.
    Prepare,
    /// Solves every chain, in parallel, then every group of chains as one skeleton.
    Solve,
    /// Writes solved angles into [`Joint`]s and joint rotations into `Transform`s.
    Writeback,
    /// Empty: a hook for systems that read the solved pose in the same schedule.
    Last,
}

impl Plugin for IkPlugin {
    fn build(&self, app: &mut App) {
        app.register_type::<Joint>()
            .register_type::<JointLimits>()
            .register_type::<JointPose>()
            .register_type::<IkEffector>()
            .register_type::<IkSettings>()
            .register_type::<IkMethod>()
            .register_type::<IkTarget>()
            .register_type::<IkReport>()
            .register_type::<IkStatus>()
            .register_type::<IkChain>()
            .register_type::<IkInterpolation>()
            .init_resource::<IkInterpolation>()
            .init_resource::<groups::IkGroups>()
            .add_plugins(structure::build)
            .configure_sets(
                self.schedule,
                (
                    IkSystems::First,
                    IkSystems::Prepare,
                    IkSystems::Solve,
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
                        structure::watch_joints,
                        systems::prepare_chains,
                        groups::group_chains,
                    )
                        .chain()
                        .in_set(IkSystems::Prepare),
                    (systems::solve_chains, groups::solve_groups)
                        .chain()
                        .in_set(IkSystems::Solve),
                    (systems::write_joint_angles, systems::apply_joint_rotations)
                        .chain()
                        .in_set(IkSystems::Writeback),
                ),
            );
        #[cfg(feature = "gltf")]
        app.register_type::<IkRig>()
            .register_type::<IkRigStatus>()
            .add_observer(rig::mark_spawned)
            .add_systems(PreUpdate, rig::bind_rigs);
        app.add_systems(
            RunFixedMainLoop,
            (
                interpolation::restore_solved_rotations
                    .in_set(RunFixedMainLoopSystems::BeforeFixedMainLoop),
                interpolation::interpolate_rotations
                    .in_set(RunFixedMainLoopSystems::AfterFixedMainLoop),
            )
                .run_if(interpolation::interpolation_enabled),
        );
    }
}
