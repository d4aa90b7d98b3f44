//! Binding each [`IkRig`] to its model's bones once the model has spawned.

use bevy::asset::LoadState;
use bevy::ecs::system::SystemParam;
use bevy::gltf::{Gltf, GltfNode};
use bevy::mesh::skinning::SkinnedMesh;
use bevy::prelude::*;
use bevy::world_serialization::WorldAssetRoot;

use super::{
    AxisSpace, IkRig, IkRigStatus, RigError, RigJointKind, nearest_names, without_backtrace,
};

use crate::{IkEffector, Joint};

/// Marks rigs whose model has finished spawning (so missing names are final).
#[derive(Component)]
pub(super) struct RigSpawned;

/// The parts of the spawned model that binding reads.
#[derive(SystemParam)]
pub(super) struct ModelView<'w, 's> {
    descendants: Query<'w, 's, &'static Children>,
    names: Query<'w, 's, &'static Name>,
    pub(super) parents: Query<'w, 's, &'static ChildOf>,
    pub(super) transforms: Query<'w, 's, &'static Transform>,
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
pub(super) struct RestPose<'a, 'w, 's> {
    file: Option<(&'a Gltf, &'a Assets<GltfNode>)>,
    names: &'a Query<'w, 's, &'static Name>,
    transforms: &'a Query<'w, 's, &'static Transform>,
}

impl RestPose<'_, '_, '_> {
    pub(super) fn of(&self, entity: Entity) -> Option<Transform> {
        let from_file = self.file.and_then(|(file, nodes)| {
            let name = self.names.get(entity).ok()?;
            nodes
                .get(file.named_nodes.get(name.as_str())?)
                .map(|node| node.transform)
        });
        from_file.or_else(|| self.transforms.get(entity).ok().copied())
    }
}

pub(super) type Rigs<'w, 's> = Query<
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
pub(super) fn bind_rigs(mut commands: Commands, mut rigs: Rigs, model: ModelView) {
    for (rig_entity, rig, mut status, root, spawned) in &mut rigs {
        if !matches!(*status, IkRigStatus::Waiting) {
            continue;
        }
        let bound = model.bind(&mut commands, rig_entity, rig, root, spawned);
        if let IkRigStatus::Failed(error) = &bound {
            warn!("IkRig on {rig_entity}: {error}; the app goes on without this rig");
        }
        *status = bound;
    }
}

impl ModelView<'_, '_> {
    /// Binds `rig` to the bones below `rig_entity` (the model spawned by `root`, if any; fully
    /// spawned when `spawned`), inserting its joints and effector: what came of it (`Waiting`
    /// while bones are still missing from a model that is spawning). Failures are not logged
    /// here.
    pub(super) fn bind(
        &self,
        commands: &mut Commands,
        rig_entity: Entity,
        rig: &IkRig,
        root: Option<&WorldAssetRoot>,
        spawned: bool,
    ) -> IkRigStatus {
        let ModelView {
            descendants,
            names,
            parents,
            skins,
            assets,
            ..
        } = self;
        // The rig's own description first: it is wrong whatever the model holds.
        if rig.joints.is_empty() {
            return IkRigStatus::Failed(RigError::NoJoints);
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
            return IkRigStatus::Failed(error);
        }
        if let Some(repeated) = rig.joints.iter().enumerate().find_map(|(i, j)| {
            rig.joints[..i]
                .iter()
                .any(|k| k.name == j.name)
                .then_some(j)
        }) {
            let error = RigError::RepeatedBone(repeated.name.clone());
            return IkRigStatus::Failed(error);
        }
        if let (Some(root), Some(assets)) = (root, &assets)
            && let LoadState::Failed(error) = assets.load_state(root.id())
        {
            return IkRigStatus::Failed(RigError::LoadFailed(without_backtrace(
                &error.to_string(),
            )));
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
                return IkRigStatus::Failed(RigError::MissingBone { name, closest });
            }
            return IkRigStatus::Waiting;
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
            return IkRigStatus::Failed(RigError::NotAChain {
                parent: pair[0].0.to_owned(),
                child: pair[1].0.to_owned(),
            });
        }
        if root.is_some() {
            let skinned = descendants
                .iter_descendants(rig_entity)
                .filter_map(|e| skins.get(e).ok())
                .any(|skin| skin.joints.iter().any(|j| joints.contains(j)));
            if !skinned {
                return IkRigStatus::Failed(RigError::NoSkin);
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
            return IkRigStatus::Failed(error);
        }
        let rest = self.rest_pose(root);
        for (i, (joint, &entity)) in rig.joints.iter().zip(&joints).enumerate() {
            let given = match joint.space {
                AxisSpace::Bone => joint.axis,
                AxisSpace::Model => {
                    rotation_below(rig_entity, entity, parents, &rest).inverse() * joint.axis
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
            // The joint's rest (what its limits are measured from) is the file's rest pose, not
            // whatever frame of a clip the bone shows as the rig binds.
            let rest_rotation = rest.of(entity).map(|t| t.rotation);
            commands
                .entity(entity)
                .insert(component)
                .queue(move |mut bone: EntityWorldMut| {
                    if let (Some(rotation), Some(mut joint)) =
                        (rest_rotation, bone.get_mut::<Joint>())
                    {
                        joint.rest = rotation;
                    }
                });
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
        IkRigStatus::Bound { joints, effector }
    }
}

impl<'w, 's> ModelView<'w, 's> {
    /// The rest pose of the model `root` spawned (or of a hierarchy spawned by hand).
    pub(super) fn rest_pose(&self, root: Option<&WorldAssetRoot>) -> RestPose<'_, 'w, 's> {
        // The file the model was spawned from, if it is one.
        let file = root.zip(self.files.as_deref()).and_then(|(root, files)| {
            let id = root.0.id();
            files
                .iter()
                .find(|(_, file)| file.scenes.iter().any(|scene| scene.id() == id))
                .map(|(_, file)| file)
        });
        RestPose {
            file: file.zip(self.nodes.as_deref()),
            names: &self.names,
            transforms: &self.transforms,
        }
    }

    /// The named entities below `root`, in hierarchy order.
    pub(super) fn named_below(&self, root: Entity) -> impl Iterator<Item = (Entity, &str)> {
        self.descendants
            .iter_descendants(root)
            .filter_map(|e| self.names.get(e).ok().map(|n| (e, n.as_str())))
    }

    /// Whether a skinned mesh below `root` is deformed by `bone`.
    pub(super) fn skins_bone(&self, root: Entity, bone: Entity) -> bool {
        self.descendants
            .iter_descendants(root)
            .filter_map(|e| self.skins.get(e).ok())
            .any(|skin| skin.joints.contains(&bone))
    }
}

/// `bone`'s frame in the frame of `root` (an ancestor) at the rest pose, scale included.
pub(super) fn frame_below(
    root: Entity,
    bone: Entity,
    parents: &Query<&ChildOf>,
    rest: &RestPose,
) -> Transform {
    let mut frame = Transform::IDENTITY;
    let mut node = bone;
    while node != root {
        if let Some(transform) = rest.of(node) {
            frame = transform * frame;
        }
        match parents.get(node) {
            Ok(parent) => node = parent.parent(),
            Err(_) => break,
        }
    }
    frame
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
