//! [`IkHumanoid`]: a whole humanoid rigged from its bones' names. The hands and feet become the
//! limbs of an [`IkBody`] (a ball at the shoulder or hip, a hinge at the elbow or knee whose axis
//! comes from the bind pose), the head turns toward a target ([`IkLookAt`]), and the feet can
//! plant on the ground the game reports ([`FootPlanting`]).

use bevy::prelude::*;

use crate::{IkBodyStatus, IkLayer};

mod feet;
mod look;
mod names;
mod resolve;

pub(in crate::rig) use feet::plant_feet;
pub(in crate::rig) use look::look_at;
pub(in crate::rig) use resolve::resolve_humanoids;

pub use feet::{FootPlanting, IkFeet, IkGround};
pub use look::IkLookAt;
pub use names::{CONVENTIONS, HumanBone, normalized};

/// A hand or a foot of an [`IkHumanoid`].
#[derive(Reflect, Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[reflect(Debug, PartialEq)]
pub enum HumanLimb {
    #[allow(missing_docs)]
    LeftHand,
    #[allow(missing_docs)]
    RightHand,
    #[allow(missing_docs)]
    LeftFoot,
    #[allow(missing_docs)]
    RightFoot,
}

impl HumanLimb {
    /// The four limbs, in the order of [`IkHumanoid::limbs`].
    pub const ALL: [HumanLimb; 4] = [
        HumanLimb::LeftHand,
        HumanLimb::RightHand,
        HumanLimb::LeftFoot,
        HumanLimb::RightFoot,
    ];

    /// The limb's name in the [`IkBodyStatus`](crate::IkBodyStatus): "left hand", ….
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            HumanLimb::LeftHand => "left hand",
            HumanLimb::RightHand => "right hand",
            HumanLimb::LeftFoot => "left foot",
            HumanLimb::RightFoot => "right foot",
        }
    }

    /// The limb's bones: the ball, the hinge and the effector's.
    fn bones(self) -> [HumanBone; 3] {
        use HumanBone::*;
        match self {
            HumanLimb::LeftHand => [LeftUpperArm, LeftLowerArm, LeftHand],
            HumanLimb::RightHand => [RightUpperArm, RightLowerArm, RightHand],
            HumanLimb::LeftFoot => [LeftUpperLeg, LeftLowerLeg, LeftFoot],
            HumanLimb::RightFoot => [RightUpperLeg, RightLowerLeg, RightFoot],
        }
    }

    fn is_leg(self) -> bool {
        matches!(self, HumanLimb::LeftFoot | HumanLimb::RightFoot)
    }
}

/// What one hand or foot of an [`IkHumanoid`] reaches for.
#[derive(Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct LimbGoal {
    /// The entity the limb reaches for (it gets an [`IkTarget`](crate::IkTarget) aimed at the
    /// hand or foot bone); `None`: the limb draws the animation.
    pub target: Option<Entity>,
    /// The entity the elbow or knee points at; `None`: it keeps the side the animation bends
    /// it to.
    pub pole: Option<Entity>,
    /// The IK's blend weight over the animation, 0 to 1 (changing it later changes the limb's
    /// [`IkLayer`]).
    pub weight: f32,
    /// How far past the hand or foot bone's pivot the effector point is (world units), along
    /// the line of the bone above it at rest: `0` (default) reaches with the wrist or ankle,
    /// about a palm's length with the palm.
    pub reach_past: f32,
}

impl Default for LimbGoal {
    fn default() -> Self {
        Self {
            target: None,
            pole: None,
            weight: 1.0,
            reach_past: 0.0,
        }
    }
}

/// A whole humanoid, rigged from its bones' names: put it next to the [`WorldAssetRoot`] that
/// spawns the model.
///
/// Once the model has spawned, the bones are found by name in any of the common conventions
/// ([`CONVENTIONS`]: Mixamo's `mixamorig:LeftForeArm`, Blender and Rigify's `forearm.L`, VRM
/// 1.0's `leftLowerArm`, the Unreal mannequin's `lowerarm_l`, and a few other spellings), and
/// each hand and foot becomes a limb of an [`IkBody`] layered over the model's animation: a
/// ball at the shoulder or hip (in a cone of 2.2 or 2 rad round the animated direction), a hinge
/// at the elbow or knee bending 0 to 2.6 rad from straight, its axis from the bind pose (the
/// limb's own plane where it is bent, else the character's forward, from its hips, legs and
/// head, for a straight one: elbows fold forward, knees back). The hand or foot bone is the
/// effector. The head turns toward [`look_at`](Self::look_at)'s target.
///
/// What was found is in [`IkHumanoidStatus`]; each limb's binding and report in the
/// [`IkBodyStatus`](crate::IkBodyStatus) beside it, under [`HumanLimb::name`].
///
/// ```no_run
/// use bevy::prelude::*;
/// use bevy::world_serialization::WorldAssetRoot;
/// use bevy_jacobian_ik::prelude::*;
///
/// fn spawn(mut commands: Commands, assets: Res<AssetServer>, orb: Single<Entity, With<Name>>) {
///     commands.spawn((
///         WorldAssetRoot(assets.load(GltfAssetLabel::Scene(0).from_asset("character.glb"))),
///         IkHumanoid::default()
///             .with_target(HumanLimb::LeftHand, *orb)
///             .looking_at(*orb),
///     ));
/// }
/// ```
#[derive(Component, Reflect, Debug, Clone, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq)]
#[require(IkHumanoidStatus)]
pub struct IkHumanoid {
    /// The hands' and feet's goals, in [`HumanLimb::ALL`]'s order.
    pub limbs: [LimbGoal; 4],
    /// The head's look, if it looks at something.
    pub look_at: Option<IkLookAt>,
    /// How the feet plant, if they do: the humanoid then places the targets of the feet the
    /// game gives none (see [`IkFeet`]).
    pub feet: Option<FootPlanting>,
    /// How near a hand or foot must come to its target (world units, whatever the scale of the
    /// model's armature).
    pub tolerance: f32,
}

impl Default for IkHumanoid {
    fn default() -> Self {
        Self {
            limbs: [LimbGoal::default(); 4],
            look_at: None,
            feet: None,
            tolerance: 1e-3,
        }
    }
}

impl IkHumanoid {
    /// This humanoid with `limb` reaching for `target`.
    #[must_use]
    pub fn with_target(mut self, limb: HumanLimb, target: Entity) -> Self {
        self.limbs[limb as usize].target = Some(target);
        self
    }

    /// This humanoid with `limb`'s elbow or knee pointing at `pole`.
    #[must_use]
    pub fn with_pole(mut self, limb: HumanLimb, pole: Entity) -> Self {
        self.limbs[limb as usize].pole = Some(pole);
        self
    }

    /// This humanoid with `limb` blended over the animation at `weight`.
    #[must_use]
    pub fn with_weight(mut self, limb: HumanLimb, weight: f32) -> Self {
        self.limbs[limb as usize].weight = weight;
        self
    }

    /// This humanoid with `limb`'s effector point `distance` past its hand or foot bone
    /// ([`LimbGoal::reach_past`]).
    #[must_use]
    pub fn with_reach_past(mut self, limb: HumanLimb, distance: f32) -> Self {
        self.limbs[limb as usize].reach_past = distance;
        self
    }

    /// This humanoid's head turning toward `target` with [`IkLookAt`]'s defaults.
    #[must_use]
    pub fn looking_at(mut self, target: Entity) -> Self {
        self.look_at = Some(IkLookAt::new(target));
        self
    }

    /// This humanoid's feet planting as `planting` says, on the ground an [`IkGround`] beside it
    /// reports.
    #[must_use]
    pub fn with_foot_planting(mut self, planting: FootPlanting) -> Self {
        self.feet = Some(planting);
        self
    }

    /// The goal of `limb`.
    #[must_use]
    pub fn limb(&self, limb: HumanLimb) -> &LimbGoal {
        &self.limbs[limb as usize]
    }
}

/// What an [`IkHumanoid`] found in its model.
#[derive(Component, Reflect, Debug, Clone, PartialEq, Default)]
#[reflect(Component, Default, Debug, PartialEq)]
pub enum IkHumanoidStatus {
    /// The model is still loading or spawning.
    #[default]
    Waiting,
    /// The bones were found; the limbs are in the [`IkBody`] beside it.
    Bound(HumanoidBones),
    /// The model is not a humanoid the preset can rig; the message says why (also logged).
    Failed(HumanoidError),
}

impl IkHumanoidStatus {
    /// The bones, once found.
    #[must_use]
    pub fn bones(&self) -> Option<&HumanoidBones> {
        match self {
            IkHumanoidStatus::Bound(bones) => Some(bones),
            _ => None,
        }
    }
}

/// The bones an [`IkHumanoid`] found, and the character's axes at rest.
#[derive(Reflect, Debug, Clone, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct HumanoidBones {
    /// The bone both legs hang from.
    pub hips: Entity,
    /// The bones from the hips (not included) up to the neck (not included), lowest first.
    pub spine: Vec<Entity>,
    /// The neck (the head's parent where no bone is named so).
    pub neck: Entity,
    #[allow(missing_docs)]
    pub head: Entity,
    /// Each limb's ball, hinge and effector bones, in [`HumanLimb::ALL`]'s order.
    pub limbs: [[Entity; 3]; 4],
    /// The character's forward, up and left at rest, in the model's frame (the frame of the
    /// entity holding the [`IkHumanoid`]).
    pub forward: Vec3,
    #[allow(missing_docs)]
    pub up: Vec3,
    #[allow(missing_docs)]
    pub left: Vec3,
    /// The head's forward in the head bone's own frame.
    pub head_forward: Vec3,
    /// Each leg's length, hip to ankle, and each ankle's height above the model's origin along
    /// [`up`](Self::up), at rest, left then right (in the model's units).
    pub leg_lengths: [f32; 2],
    #[allow(missing_docs)]
    pub ankle_heights: [f32; 2],
}

/// Why an [`IkHumanoid`] could not be rigged.
#[derive(Reflect, Debug, Clone, PartialEq, thiserror::Error)]
#[reflect(Debug, PartialEq)]
pub enum HumanoidError {
    /// No node has any of the bone's names.
    #[error(
        "the model has no {bone:?} bone: tried {tried}{}",
        super::closest_names(.closest)
    )]
    MissingBone {
        /// The bone.
        bone: HumanBone,
        /// The names tried, by convention.
        tried: String,
        /// The model's names nearest to those, best first, at most three.
        closest: Vec<String>,
    },
    /// The named bones are not arranged as a humanoid's.
    #[error("the model's bones are not a humanoid's: {0}")]
    NotHumanoid(String),
}

/// Hands each bound humanoid's limb weights, when the game changes them, to its limbs'
/// [`IkLayer`](crate::IkLayer)s (the look's weight is read every frame).
pub(in crate::rig) fn sync_weights(
    humanoids: Query<(&IkHumanoid, &IkBodyStatus), Changed<IkHumanoid>>,
    mut layers: Query<&mut IkLayer>,
) {
    for (humanoid, body) in &humanoids {
        for limb in HumanLimb::ALL {
            let weight = humanoid.limb(limb).weight;
            if let Some(effector) = body.effector(limb.name())
                && let Ok(mut layer) = layers.get_mut(effector)
                && layer.weight != weight
            {
                layer.weight = weight;
            }
        }
    }
}

/// `entity`'s world frame composed from the `Transform`s up its hierarchy, as they are now (after
/// the animation wrote them this frame; `GlobalTransform`s are last frame's until propagation).
fn world_frame(
    transforms: &Query<&mut Transform>,
    parents: &Query<&ChildOf>,
    entity: Entity,
) -> Transform {
    let mut frame = Transform::IDENTITY;
    let mut at = Some(entity);
    while let Some(e) = at {
        if let Ok(t) = transforms.get(e) {
            frame = *t * frame;
        }
        at = parents.get(e).ok().map(ChildOf::parent);
    }
    frame
}
