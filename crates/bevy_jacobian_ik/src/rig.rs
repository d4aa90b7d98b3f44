//! Rigs from model files: bind an IK chain to named bones of a spawned glTF scene.

use bevy::asset::LoadState;
use bevy::ecs::system::SystemParam;
use bevy::mesh::skinning::SkinnedMesh;
use bevy::prelude::*;
use bevy::world_serialization::{WorldAssetRoot, WorldInstanceReady};

use crate::{AngleLimits, IkEffector, IkLayer, IkSettings, Joint};

/// One bone of an [`IkRig`]: the name of its node in the model, and how it turns.
#[derive(Reflect, Debug, Clone, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct RigJoint {
    /// The bone's [`Name`] (the glTF node name).
    pub name: String,
    /// Rotation axis in the bone's rest frame.
    pub axis: Vec3,
    /// Optional angle limits, radians from the rest pose.
    pub limits: Option<AngleLimits>,
}

impl RigJoint {
    /// A bone named `name` turning about `axis`.
    #[must_use]
    pub fn new(name: impl Into<String>, axis: Vec3) -> Self {
        Self {
            name: name.into(),
            axis,
            limits: None,
        }
    }

    /// This bone limited to `min..=max` radians.
    #[must_use]
    pub fn with_limits(mut self, min: f32, max: f32) -> Self {
        self.limits = Some(AngleLimits::new(min, max));
        self
    }

    /// What is wrong with this bone's description, if anything: a zero or non-finite axis, or
    /// limits that are not finite with `min <= max`.
    fn problem(&self) -> Option<&'static str> {
        // In f64: a finite axis with huge components still has a direction.
        if self.axis.as_dvec3().try_normalize().is_none() {
            return Some("its axis is zero or not finite");
        }
        match self.limits {
            Some(l) if !(l.min.is_finite() && l.max.is_finite() && l.min <= l.max) => {
                Some("its limits are not finite with min <= max")
            }
            _ => None,
        }
    }
}

/// Turns named bones below this entity into an IK chain once they exist: each one in
/// [`joints`](Self::joints) gets a [`Joint`], the node named [`effector`](Self::effector) gets an
/// [`IkEffector`] with [`settings`](Self::settings). Put it next to the [`WorldAssetRoot`] that
/// spawns the model; the skinned mesh then follows the IK through Bevy's own GPU skinning.
///
/// What happened is in [`IkRigStatus`]; problems (a missing or broken file, a model without a
/// skin, names that are not there) are logged once and the app keeps running.
///
/// # Example
/// ```no_run
/// use bevy::prelude::*;
/// use bevy::world_serialization::WorldAssetRoot;
/// use bevy_jacobian_ik::prelude::*;
///
/// fn spawn(mut commands: Commands, assets: Res<AssetServer>) {
///     commands.spawn((
///         WorldAssetRoot(assets.load(GltfAssetLabel::Scene(0).from_asset("arm.glb"))),
///         IkRig::new(
///             [
///                 RigJoint::new("base", Vec3::Y),
///                 RigJoint::new("shoulder", Vec3::Z),
///                 RigJoint::new("elbow", Vec3::Z),
///                 RigJoint::new("wrist", Vec3::Z),
///             ],
///             "tip",
///         ),
///     ));
/// }
/// ```
#[derive(Component, Reflect, Debug, Clone, PartialEq, Default)]
#[reflect(Component, Default, Debug, PartialEq)]
#[require(IkRigStatus)]
pub struct IkRig {
    /// The chain's bones, from the top of the chain to the last one.
    pub joints: Vec<RigJoint>,
    /// The node at the tip of the last bone.
    pub effector: String,
    /// Solver settings for the chain.
    pub settings: IkSettings,
    /// Layer the chain over the model's animation, with this [`IkLayer`] (see there): the
    /// effector gets it when the rig binds.
    pub layer: Option<IkLayer>,
}

impl IkRig {
    /// A rig with default settings.
    #[must_use]
    pub fn new(joints: impl IntoIterator<Item = RigJoint>, effector: impl Into<String>) -> Self {
        Self {
            joints: joints.into_iter().collect(),
            effector: effector.into(),
            settings: IkSettings::default(),
            layer: None,
        }
    }

    /// This rig layered over the model's animation at blend weight `weight` (an animated
    /// character: see [`IkLayer`]).
    #[must_use]
    pub fn over_animation(mut self, weight: f32) -> Self {
        self.layer = Some(IkLayer::new(weight));
        self
    }
}

/// Where an [`IkRig`] stands.
#[derive(Component, Reflect, Debug, Clone, PartialEq, Default)]
#[reflect(Component, Default, Debug, PartialEq)]
pub enum IkRigStatus {
    /// The model is still loading or spawning.
    #[default]
    Waiting,
    /// The bones are joints now.
    Bound {
        /// The joint entities, in the rig's order.
        joints: Vec<Entity>,
        /// The effector entity: point an [`IkTarget`](crate::IkTarget) at it.
        effector: Entity,
    },
    /// The rig cannot be bound; the message says why (it was also logged).
    Failed(RigError),
}

impl IkRigStatus {
    /// The effector entity once the rig is bound.
    #[must_use]
    pub fn effector(&self) -> Option<Entity> {
        match self {
            IkRigStatus::Bound { effector, .. } => Some(*effector),
            _ => None,
        }
    }
}

/// Why an [`IkRig`] could not be bound.
#[derive(Reflect, Debug, Clone, PartialEq, thiserror::Error)]
#[reflect(Debug, PartialEq)]
pub enum RigError {
    /// The model file could not be loaded: missing, not glTF, or broken.
    #[error("the model could not be loaded: {0}")]
    LoadFailed(String),
    /// The model has no bone (node) of this name.
    #[error(
        "the model has no node named {0:?}; to fix this, use the names of its bones (as they appear in Blender's outliner)"
    )]
    MissingBone(String),
    /// The named bones do not form one chain, parent before child.
    #[error(
        "{child:?} is not below {parent:?}; list the rig's bones from the top of the chain down"
    )]
    NotAChain {
        /// The bone that should be the ancestor.
        parent: String,
        /// The bone that should be below it.
        child: String,
    },
    /// A bone of the rig has an unusable description.
    #[error("the rig's bone {name:?} is unusable: {reason}")]
    InvalidJoint {
        /// The bone's name.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The rig lists no bones, so nothing could move.
    #[error("the rig lists no bones; give it at least one RigJoint")]
    NoJoints,
    /// No skinned mesh in the model uses these bones, so IK would move nothing visible.
    #[error("the model has no skin over the rig's bones (a glTF without a skin, or other bones)")]
    NoSkin,
}

/// Binds [`IkRig`]s to the bones of their spawned models, each `PreUpdate`;
/// [`IkPlugin`](crate::IkPlugin) adds it (with the `gltf` feature).
pub struct IkRigPlugin;

impl Plugin for IkRigPlugin {
    fn build(&self, app: &mut App) {
        app.register_type::<IkRig>()
            .register_type::<IkRigStatus>()
            .register_type::<RigJoint>()
            .add_observer(mark_spawned)
            .add_systems(PreUpdate, bind_rigs);
    }
}

/// Marks rigs whose model has finished spawning (so missing names are final).
#[derive(Component)]
struct RigSpawned;

fn mark_spawned(ready: On<WorldInstanceReady>, mut commands: Commands) {
    if let Ok(mut entity) = commands.get_entity(ready.entity) {
        entity.try_insert(RigSpawned);
    }
}

/// The parts of the spawned model that binding reads.
#[derive(SystemParam)]
struct ModelView<'w, 's> {
    descendants: Query<'w, 's, &'static Children>,
    names: Query<'w, 's, &'static Name>,
    parents: Query<'w, 's, &'static ChildOf>,
    skins: Query<'w, 's, &'static SkinnedMesh>,
    /// Absent in apps without `AssetPlugin`; rigs then bind hierarchies spawned by hand.
    assets: Option<Res<'w, AssetServer>>,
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
        skins,
        assets,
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
        if let (Some(root), Some(assets)) = (root, &assets)
            && let LoadState::Failed(error) = assets.load_state(root.id())
        {
            fail(
                &mut status,
                rig_entity,
                RigError::LoadFailed(error.to_string()),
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
                fail(&mut status, rig_entity, RigError::MissingBone(name));
            }
            continue;
        };
        // Parent before child, all the way to the effector.
        let chain: Vec<(&str, Entity)> = rig
            .joints
            .iter()
            .map(|j| j.name.as_str())
            .zip(joints.iter().copied())
            .chain([(rig.effector.as_str(), effector)])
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
        for (joint, &entity) in rig.joints.iter().zip(&joints) {
            let mut component = Joint::new(joint.axis);
            component.limits = joint.limits;
            commands.entity(entity).insert(component);
        }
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

fn fail(status: &mut IkRigStatus, rig: Entity, error: RigError) {
    warn!("IkRig on {rig}: {error}; the app goes on without this rig");
    *status = IkRigStatus::Failed(error);
}
