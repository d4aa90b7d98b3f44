//! [`IkPlugin`] and [`IkPlugins`]: the plugin a game adds, and the group of one plugin per
//! concern it is made of.

use bevy::app::PluginGroupBuilder;
use bevy::ecs::intern::Interned;
use bevy::ecs::schedule::ScheduleLabel;
use bevy::prelude::*;

use crate::interpolation::IkInterpolationPlugin;
use crate::layer::IkLayerPlugin;
use crate::registry::IkCorePlugin;
use crate::solve::IkSolvePlugin;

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
/// - [`IkInterpolation`](crate::IkInterpolation) on an effector, to draw its chain part-way
///   between fixed steps (smoother, a step behind).
///
/// It adds each plugin of [`IkPlugins`] the app does not have yet; the debug drawing,
/// `IkGizmosPlugin`, is the game's to add.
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
    /// game's fixed-step logic, or `PostUpdate` for once per frame (where
    /// [`IkInterpolation`](crate::IkInterpolation) has nothing to do).
    #[must_use]
    pub fn new(schedule: impl ScheduleLabel) -> Self {
        Self {
            schedule: schedule.intern(),
        }
    }
}

impl Plugin for IkPlugin {
    fn build(&self, app: &mut App) {
        let mut group = IkPlugins::new(self.schedule).build();
        if app.is_plugin_added::<IkCorePlugin>() {
            group = group.disable::<IkCorePlugin>();
        }
        if app.is_plugin_added::<IkInterpolationPlugin>() {
            group = group.disable::<IkInterpolationPlugin>();
        }
        #[cfg(feature = "gltf")]
        if app.is_plugin_added::<crate::IkRigPlugin>() {
            group = group.disable::<crate::IkRigPlugin>();
        }
        app.add_plugins(group);
    }
}

/// The plugins [`IkPlugin`] is made of, one per concern, for a game that wants to leave one
/// out or put its own in its place:
/// - [`IkCorePlugin`]: the registration and the edit tracking both passes share;
/// - [`IkSolvePlugin`]: the fixed pass, in [`IkSystems::First`](crate::IkSystems::First) to
///   [`IkSystems::Last`](crate::IkSystems::Last);
/// - [`IkLayerPlugin`]: the layered pass, in [`IkSystems::Layered`](crate::IkSystems::Layered);
/// - [`IkInterpolationPlugin`]: smooth drawing between fixed steps;
/// - `IkRigPlugin` (with the `gltf` feature): rigs bound to a model file's bones.
///
/// # Example
/// ```
/// use bevy::prelude::*;
/// use bevy_jacobian_ik::prelude::*;
///
/// // Solved once a frame: no interpolation to run.
/// App::new()
///     .add_plugins((
///         MinimalPlugins,
///         TransformPlugin,
///         IkPlugins::new(PostUpdate)
///             .build()
///             .disable::<IkInterpolationPlugin>(),
///     ))
///     .update();
/// ```
pub struct IkPlugins {
    schedule: Interned<dyn ScheduleLabel>,
}

impl Default for IkPlugins {
    fn default() -> Self {
        Self::new(FixedUpdate)
    }
}

impl IkPlugins {
    /// The group with the fixed pass solving in `schedule` (see [`IkPlugin::new`]).
    #[must_use]
    pub fn new(schedule: impl ScheduleLabel) -> Self {
        Self {
            schedule: schedule.intern(),
        }
    }
}

impl PluginGroup for IkPlugins {
    fn build(self) -> PluginGroupBuilder {
        let group = PluginGroupBuilder::start::<Self>()
            .add(IkCorePlugin)
            .add(IkSolvePlugin::new(self.schedule))
            .add(IkLayerPlugin)
            .add(IkInterpolationPlugin);
        #[cfg(feature = "gltf")]
        let group = group.add(crate::IkRigPlugin);
        group
    }
}
