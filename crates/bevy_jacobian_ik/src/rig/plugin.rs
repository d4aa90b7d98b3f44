//! [`IkRigPlugin`]: the rigs', bodies' and humanoids' systems.

use bevy::prelude::*;
use bevy::transform::TransformSystems;
use bevy::world_serialization::WorldInstanceReady;

use super::bind::{self, RigSpawned};
use super::body::{self, IkBody, IkBodyStatus};
use super::humanoid::{self, IkHumanoid, IkHumanoidStatus};
use super::{AxisSpace, IkRig, IkRigStatus, RigJoint};
use crate::IkSystems;

/// Binds [`IkRig`]s, [`IkBody`]s and [`IkHumanoid`]s to the bones of their spawned models, each
/// `PreUpdate`, turns humanoids' heads toward what they look at in [`IkSystems::Body`], and
/// copies the limbs' reports into their bodies' status after the layered pass;
/// [`IkPlugin`](crate::IkPlugin) adds it (with the `gltf` feature).
pub struct IkRigPlugin;

impl Plugin for IkRigPlugin {
    fn build(&self, app: &mut App) {
        app.register_type::<IkRig>()
            .register_type::<IkRigStatus>()
            .register_type::<RigJoint>()
            .register_type::<AxisSpace>()
            .register_type::<IkBody>()
            .register_type::<IkBodyStatus>()
            .add_observer(mark_spawned)
            .register_type::<IkHumanoid>()
            .register_type::<IkHumanoidStatus>()
            .register_type::<humanoid::IkFeet>()
            .add_systems(
                PreUpdate,
                (
                    bind::bind_rigs,
                    humanoid::resolve_humanoids,
                    body::bind_bodies,
                    humanoid::sync_weights,
                )
                    .chain(),
            )
            .add_systems(
                PostUpdate,
                (
                    (humanoid::plant_feet, humanoid::look_at)
                        .chain()
                        .in_set(IkSystems::Body),
                    body::report_bodies
                        .after(IkSystems::Layered)
                        .before(TransformSystems::Propagate),
                ),
            );
    }
}

/// Marks rigs whose model has finished spawning (so missing names are final).
///
/// A model spawned again (Bevy respawns a scene whose asset is modified, which a glTF whose parts
/// were requested separately can be, bevyengine/bevy#12756) has new bone entities: a rig bound
/// to the old ones binds again.
fn mark_spawned(
    ready: On<WorldInstanceReady>,
    mut commands: Commands,
    mut statuses: Query<&mut IkRigStatus>,
    mut bodies: Query<&mut IkBodyStatus>,
    mut humanoids: Query<&mut IkHumanoidStatus>,
) {
    if let Ok(mut entity) = commands.get_entity(ready.entity) {
        entity.try_insert(RigSpawned);
    }
    if let Ok(mut status) = statuses.get_mut(ready.entity)
        && matches!(*status, IkRigStatus::Bound { .. })
    {
        *status = IkRigStatus::Waiting;
    }
    if let Ok(mut status) = bodies.get_mut(ready.entity) {
        body::rebind_limbs(&mut status);
    }
    if let Ok(mut status) = humanoids.get_mut(ready.entity)
        && matches!(*status, IkHumanoidStatus::Bound(_))
    {
        *status = IkHumanoidStatus::Waiting;
    }
}
