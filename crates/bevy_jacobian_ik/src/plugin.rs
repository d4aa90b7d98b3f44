//! [`IkPlugin`]: the components' registration, the solver's system sets and systems.

use bevy::app::AnimationSystems;
use bevy::ecs::intern::Interned;
use bevy::ecs::query::{IterQueryData, QueryFilter, QueryItem};
use bevy::ecs::schedule::ScheduleLabel;
use bevy::prelude::*;
use bevy::transform::TransformSystems;
use jacobian_ik::{AngleLimits, Method, SolverSettings, StopReason};

use crate::systems::{Fixed, Layered};
use crate::{
    IkChain, IkEffector, IkFade, IkInterpolationPlugin, IkLayer, IkReport, IkSettings, IkStatus,
    IkTarget, Joint, JointLayer, JointPose, groups, layer, structure, systems,
};

/// Adds inverse kinematics: every step of its schedule (by default each [`FixedUpdate`]), each
/// [`IkEffector`] reaches for the [`IkTarget`] that names it, and the chain's [`Joint`]
/// transforms are written. Chains layered over an animation ([`IkLayer`]) are solved each frame
/// instead, in `PostUpdate` after the animation ([`IkSystems::Layered`]).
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
/// - [`IkInterpolation`](crate::IkInterpolation) for smooth rendering between fixed steps.
///
/// It adds [`IkInterpolationPlugin`] and, with the `gltf` feature, `IkRigPlugin`, unless the app
/// has them already; the debug drawing, `IkGizmosPlugin`, is the game's to add.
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
    /// [`IkInterpolation`](crate::IkInterpolation) off).
    #[must_use]
    pub fn new(schedule: impl ScheduleLabel) -> Self {
        Self {
            schedule: schedule.intern(),
        }
    }
}

/// How the plugin runs its per-chain solves: a resource the plugin adds with these defaults;
/// change it at any time.
///
/// The chains that need a solve in a step are split into chunks solved in parallel on Bevy's
/// compute pool, a few chunks per thread and at least [`min_chunk`](Self::min_chunk) chains
/// each (fewer chains than that run on the calling thread, so a game with a handful pays
/// nothing for the pool). With [`batching`](Self::batching), the chains of a chunk that are
/// free yaw-pitch arms ([`Chain::fits_lanes`](jacobian_ik::Chain::fits_lanes)) with the same
/// settings are solved four at a time in SIMD lanes
/// ([`Solver::solve_many`](jacobian_ik::Solver::solve_many)), and a plain chain kept from the
/// last step (enabled, sharing no joint, reaching for one target's position, without a pole or
/// a rest pull) is prepared from its per-step record alone: the target read and mapped into the
/// chain's space, and, when it is still within tolerance of where the last solve left the
/// effector, the step ended there. Neither changes a result: batched or not, in one chunk or
/// many, every chain ends with the angles, report and `Transform`s its own solve gives, to the
/// bit. The passes over the joints (the look for edits, the write-back, the interpolation) use
/// the pool from sixteen times `min_chunk` joints (4,096 by default), and run on the calling
/// thread below that: a joint costs a few nanoseconds there, and waking the pool costs as much
/// as a few thousand of them (measured on 1,000 arms, 4,000 joints, with two threads: the
/// write-back took 26 µs on the calling thread and 38 µs on the pool).
#[derive(Resource, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Resource, Default, Debug, PartialEq)]
pub struct IkExecution {
    /// Solve the arms that fit in the solver's SIMD lanes there, and prepare the plain kept
    /// chains from their per-step records (on by default).
    pub batching: bool,
    /// The fewest chains a parallel task takes (256 by default, about 25 µs of solving on a
    /// 2020s desktop core); below twice this a pass does not use the pool. `usize::MAX` turns
    /// the parallel solve off.
    pub min_chunk: usize,
}

impl IkExecution {
    /// Runs `work` on every item of a pass over the joints: on the compute pool from sixteen
    /// times `min_chunk` of them (counted as the query's archetypes hold them, an upper bound
    /// under a change filter), else on the calling thread.
    pub(crate) fn for_each_joint<'s, D: IterQueryData, F: QueryFilter>(
        &self,
        joints: &mut Query<'_, 's, D, F>,
        work: impl for<'a> Fn(QueryItem<'a, 's, D>) + Send + Sync + Clone,
    ) {
        let count = joints.iter().size_hint().1.unwrap_or(usize::MAX);
        if count >= self.min_chunk.saturating_mul(16) {
            joints.par_iter_mut().for_each(work);
        } else {
            joints.iter_mut().for_each(work);
        }
    }

    /// The resource's value, or the defaults where the app has none.
    pub(crate) fn or_default(execution: Option<Res<Self>>) -> Self {
        execution.map_or_else(Self::default, |e| *e)
    }
}

impl Default for IkExecution {
    fn default() -> Self {
        Self {
            batching: true,
            min_chunk: 256,
        }
    }
}

/// The plugin's system sets, chained in this order in the plugin's schedule, all before
/// [`TransformSystems::Propagate`].
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum IkSystems {
    /// Empty: a hook for systems that must run before anything IK does (moving targets, say).
    First,
    /// Builds each chain from the hierarchy and reads its target; solves at once, in the same
    /// visit, each chain that cannot share joints with another and reaches for a position only
    /// (in the fixed pass); groups the chains that share joints (or reach for a rotation) into
    /// skeletons.
    Prepare,
    /// Solves the chains left: each group as one skeleton, the others one by one (all in
    /// parallel).
    Solve,
    /// Writes solved angles into [`Joint`]s and joint rotations into `Transform`s.
    Writeback,
    /// Empty: a hook for systems that read the solved pose in the same schedule.
    Last,
    /// The chains layered over an animation ([`IkLayer`]), prepared, solved and written in one
    /// go each frame: in `PostUpdate`, after [`AnimationSystems`] (and after
    /// [`Last`](Self::Last) when the plugin's schedule is `PostUpdate` too), before
    /// [`TransformSystems::Propagate`].
    Layered,
}

impl Plugin for IkPlugin {
    fn build(&self, app: &mut App) {
        app.register_type::<Joint>()
            .register_type::<jacobian_ik::Joint>()
            .register_type::<AngleLimits>()
            .register_type::<JointPose>()
            .register_type::<IkEffector>()
            .register_type::<IkSettings>()
            .register_type::<SolverSettings>()
            .register_type::<Method>()
            .register_type::<IkTarget>()
            .register_type::<IkReport>()
            .register_type::<IkStatus>()
            .register_type::<StopReason>()
            .register_type::<IkChain>()
            .register_type::<IkLayer>()
            .register_type::<IkFade>()
            .register_type::<JointLayer>()
            .register_type::<IkExecution>()
            .init_resource::<IkExecution>()
            .init_resource::<systems::Deferred<Fixed>>()
            .init_resource::<systems::Deferred<Layered>>()
            .init_resource::<structure::JointValues<Fixed>>()
            .init_resource::<structure::JointValues<Layered>>()
            .init_resource::<groups::IkGroups<Fixed>>()
            .init_resource::<groups::IkGroups<Layered>>()
            // What the systems keep on joints and effectors. Registered here rather than in the
            // components' `require` so that the components do not depend on the systems' files.
            .register_required_components::<Joint, structure::JointSeen>()
            .register_required_components::<IkEffector, IkChain>()
            .add_plugins(structure::build)
            .add_observer(layer::on_layer_added)
            .add_observer(layer::on_layer_removed)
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
                        structure::watch_joints::<Fixed>,
                        systems::prepare_chains::<Fixed>,
                        groups::group_chains::<Fixed>,
                    )
                        .chain()
                        .in_set(IkSystems::Prepare),
                    (
                        systems::solve_chains::<Fixed>,
                        groups::solve_groups::<Fixed>,
                    )
                        .chain()
                        .in_set(IkSystems::Solve),
                    systems::write_joints::<Fixed>.in_set(IkSystems::Writeback),
                ),
            )
            .configure_sets(
                PostUpdate,
                IkSystems::Layered
                    .after(AnimationSystems)
                    .after(IkSystems::Last)
                    .before(TransformSystems::Propagate),
            )
            .add_systems(
                PostUpdate,
                (
                    layer::fade_layers,
                    structure::watch_joints::<Layered>,
                    systems::prepare_chains::<Layered>,
                    layer::take_animated_pose,
                    groups::group_chains::<Layered>,
                    systems::solve_chains::<Layered>,
                    groups::solve_groups::<Layered>,
                    layer::draw_layers,
                    systems::write_joints::<Layered>,
                )
                    .chain()
                    .in_set(IkSystems::Layered),
            );
        if !app.is_plugin_added::<IkInterpolationPlugin>() {
            app.add_plugins(IkInterpolationPlugin);
        }
        #[cfg(feature = "gltf")]
        if !app.is_plugin_added::<crate::IkRigPlugin>() {
            app.add_plugins(crate::IkRigPlugin);
        }
    }
}
