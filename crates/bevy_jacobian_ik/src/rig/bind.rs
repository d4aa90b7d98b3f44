//! [`IkRigPlugin`]: binding each [`IkRig`] to its model's bones once the model has spawned.

use bevy::asset::LoadState;
use bevy::ecs::system::SystemParam;
use bevy::gltf::{Gltf, GltfNode};
use bevy::mesh::skinning::SkinnedMesh;
use bevy::prelude::*;
use bevy::world_serialization::{WorldAssetRoot, WorldInstanceReady};

use super::{
    AxisSpace, IkRig, IkRigStatus, RigError, RigJoint, RigJointKind, nearest_names,
    without_backtrace,
};
use crate::{IkEffector, Joint};

/// Binds [`IkRig`]s to the bones of their spawned models, each `PreUpdate`;
/// [`IkPlugin`](crate::IkPlugin) adds it (with the `gltf` feature).
pub struct IkRigPlugin;

impl Plugin for IkRigPlugin {
    fn build(&self, app: &mut App) {
        app.register_type::<IkRig>()
            .register_type::<IkRigStatus>()
            .register_type::<RigJoint>()
            .register_type::<AxisSpace>()
            .add_observer(mark_spawned)
            .add_systems(PreUpdate, bind_rigs);
    }
}

/// Marks rigs whose model has finished spawning (so missing names are final).
#[derive(Component)]
struct RigSpawned;

///
/// A model spawned again (Bevy respawns a scene whose asset is modified, which a glTF whose parts
/// were requested separately can be, bevyengine/bevy#12756) has new bone entities: a rig bound
/// to the old ones binds again.
fn mark_spawned(
    ready: On<WorldInstanceReady>,
    mut commands: Commands,
    mut statuses: Query<&mut IkRigStatus>,
) {
    if let Ok(mut entity) = commands.get_entity(ready.entity) {
        entity.try_insert(RigSpawned);
    }
    if let Ok(mut status) = statuses.get_mut(ready.entity)
        && matches!(*status, IkRigStatus::Bound { .. })
    {
        *status = IkRigStatus::Waiting;
    }
}

/// The parts of the spawned model that binding reads.
#[derive(SystemParam)]
struct ModelView<'w, 's> {
    descendants: Query<'w, 's, &'static Children>,
    names: Query<'w, 's, &'static Name>,
    parents: Query<'w, 's, &'static ChildOf>,
    transforms: Query<'w, 's, &'static Transform>,
    skins: Query<'w, 's, &'static SkinnedMesh>,
    /// Absent in apps without `AssetPlugin`; rigs then bind hierarchies spawned by hand.
    assets: Option<Res<'w, AssetServer>>,
    /// The loaded model files and their nodes, whose transforms are the bones' rest pose.
    files: Option<Res<'w, Assets<Gltf>>>,
    nodes: Option<Res<'w, Assets<GltfNode>>>,
}

/// The bones' rest pose, which a rig's model-space axes and ball axes are read from: each node's
/// transform in the model file (which an animation playing since the model spawned has not
/// moved), found by the node's name; where there is no file (a hierarchy spawned by hand) or no
/// node of that name, the `Transform` as it is.
struct RestPose<'a, 'w, 's> {
    file: Option<(&'a Gltf, &'a Assets<GltfNode>)>,
    names: &'a Query<'w, 's, &'static Name>,
    transforms: &'a Query<'w, 's, &'static Transform>,
}

impl RestPose<'_, '_, '_> {
    fn of(&self, entity: Entity) -> Option<Transform> {
        let from_file = self.file.and_then(|(file, nodes)| {
            let name = self.names.get(entity).ok()?;
            nodes
                .get(file.named_nodes.get(name.as_str())?)
                .map(|node| node.transform)
        });
        from_file.or_else(|| self.transforms.get(entity).ok().copied())
    }
}

type Rigs<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static IkRig,
        &'static mut IkRigStatus,
        Option<&'static WorldAssetRoot>,
        Has<RigSpawned>,
    ),
>;

/// Binds every waiting rig whose bones exist; fails the ones that cannot be.
fn bind_rigs(mut commands: Commands, mut rigs: Rigs, model: ModelView) {
    let ModelView {
        descendants,
        names,
        parents,
        transforms,
        skins,
        assets,
        files,
        nodes,
    } = model;
    for (rig_entity, rig, mut status, root, spawned) in &mut rigs {
        if !matches!(*status, IkRigStatus::Waiting) {
            continue;
        }
        // The rig's own description first: it is wrong whatever the model holds.
        if rig.joints.is_empty() {
            fail(&mut status, rig_entity, RigError::NoJoints);
            continue;
        }
        if let Some((joint, reason)) = rig
            .joints
            .iter()
            .find_map(|j| j.problem().map(|reason| (j, reason)))
        {
            let error = RigError::InvalidJoint {
                name: joint.name.clone(),
                reason: reason.to_owned(),
            };
            fail(&mut status, rig_entity, error);
            continue;
        }
        if let Some(repeated) = rig.joints.iter().enumerate().find_map(|(i, j)| {
            rig.joints[..i]
                .iter()
                .any(|k| k.name == j.name)
                .then_some(j)
        }) {
            let error = RigError::RepeatedBone(repeated.name.clone());
            fail(&mut status, rig_entity, error);
            continue;
        }
        if let (Some(root), Some(assets)) = (root, &assets)
            && let LoadState::Failed(error) = assets.load_state(root.id())
        {
            fail(
                &mut status,
                rig_entity,
                RigError::LoadFailed(without_backtrace(&error.to_string())),
            );
            continue;
        }
        let lookup = |name: &str| {
            descendants
                .iter_descendants(rig_entity)
                .find(|&e| names.get(e).is_ok_and(|n| n.as_str() == name))
        };
        let mut joints = Vec::with_capacity(rig.joints.len());
        let mut missing = None;
        for joint in &rig.joints {
            match lookup(&joint.name) {
                Some(entity) => joints.push(entity),
                None => {
                    missing = Some(joint.name.clone());
                    break;
                }
            }
        }
        let effector = if missing.is_none() {
            let effector = lookup(&rig.effector);
            if effector.is_none() {
                missing = Some(rig.effector.clone());
            }
            effector
        } else {
            None
        };
        let (Some(effector), None) = (effector, missing.clone()) else {
            // Names can only be declared missing once the model is fully spawned.
            if spawned && let Some(name) = missing {
                let here = descendants
                    .iter_descendants(rig_entity)
                    .filter_map(|e| names.get(e).ok())
                    .map(Name::as_str);
                let closest = nearest_names(&name, here);
                fail(
                    &mut status,
                    rig_entity,
                    RigError::MissingBone { name, closest },
                );
            }
            continue;
        };
        // Parent before child, all the way to the effector (which may be the last joint's own
        // node, when the effector point is a child entity made below).
        let own_node = joints.contains(&effector);
        let chain: Vec<(&str, Entity)> = rig
            .joints
            .iter()
            .map(|j| j.name.as_str())
            .zip(joints.iter().copied())
            .chain((!own_node).then_some((rig.effector.as_str(), effector)))
            .collect();
        if let Some(pair) = chain
            .windows(2)
            .find(|pair| !parents.iter_ancestors(pair[1].1).any(|a| a == pair[0].1))
        {
            fail(
                &mut status,
                rig_entity,
                RigError::NotAChain {
                    parent: pair[0].0.to_owned(),
                    child: pair[1].0.to_owned(),
                },
            );
            continue;
        }
        if root.is_some() {
            let skinned = descendants
                .iter_descendants(rig_entity)
                .filter_map(|e| skins.get(e).ok())
                .any(|skin| skin.joints.iter().any(|j| joints.contains(j)));
            if !skinned {
                fail(&mut status, rig_entity, RigError::NoSkin);
                continue;
            }
        }
        if own_node && joints.last() != Some(&effector) {
            let error = RigError::NotAChain {
                parent: rig
                    .joints
                    .last()
                    .map_or_else(String::new, |j| j.name.clone()),
                child: rig.effector.clone(),
            };
            fail(&mut status, rig_entity, error);
            continue;
        }
        // The file the model was spawned from, if it is one.
        let file = root.zip(files.as_deref()).and_then(|(root, files)| {
            let id = root.0.id();
            files
                .iter()
                .find(|(_, file)| file.scenes.iter().any(|scene| scene.id() == id))
                .map(|(_, file)| file)
        });
        let rest = RestPose {
            file: file.zip(nodes.as_deref()),
            names: &names,
            transforms: &transforms,
        };
        for (i, (joint, &entity)) in rig.joints.iter().zip(&joints).enumerate() {
            let given = match joint.space {
                AxisSpace::Bone => joint.axis,
                AxisSpace::Model => {
                    rotation_below(rig_entity, entity, &parents, &rest).inverse() * joint.axis
                }
            };
            let mut component = match joint.kind {
                RigJointKind::Hinge => Joint::new(given),
                RigJointKind::Ball { swing } => {
                    // The bone's direction: toward the next node of the chain, in its frame.
                    let next = joints.get(i + 1).copied().unwrap_or(effector);
                    let along = rest.of(next).map_or(Vec3::ZERO, |t| t.translation);
                    let axis = if given == Vec3::ZERO { along } else { given };
                    let axis = if axis.length_squared() > 0.0 {
                        axis
                    } else {
                        Vec3::Y
                    };
                    let ball = Joint::ball(axis);
                    match swing {
                        Some(cone) => ball.with_swing(cone),
                        None => ball,
                    }
                }
            };
            component.limits = joint.limits;
            commands.entity(entity).insert(component);
        }
        let effector = if own_node || rig.effector_offset != Vec3::ZERO {
            commands
                .spawn((
                    Name::new(format!("{} (IK effector)", rig.effector)),
                    Transform::from_translation(rig.effector_offset),
                    ChildOf(effector),
                ))
                .id()
        } else {
            effector
        };
        commands.entity(effector).insert((
            IkEffector::default().with_max_joints(joints.len() as u32),
            rig.settings,
        ));
        if let Some(layer) = rig.layer {
            commands.entity(effector).insert(layer);
        }
        *status = IkRigStatus::Bound { joints, effector };
    }
}

/// The rotation of `bone`'s frame in the frame of `root` (an ancestor), at the rest pose:
/// what turns a vector in the bone's frame into the model's.
fn rotation_below(root: Entity, bone: Entity, parents: &Query<&ChildOf>, rest: &RestPose) -> Quat {
    let mut rotation = Quat::IDENTITY;
    let mut node = bone;
    while node != root {
        if let Some(transform) = rest.of(node) {
            rotation = transform.rotation * rotation;
        }
        match parents.get(node) {
            Ok(parent) => node = parent.parent(),
            Err(_) => break,
        }
    }
    rotation.normalize()
}

fn fail(status: &mut IkRigStatus, rig: Entity, error: RigError) {
    warn!("IkRig on {rig}: {error}; the app goes on without this rig");
    *status = IkRigStatus::Failed(error);
}
