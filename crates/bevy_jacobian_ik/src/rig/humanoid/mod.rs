//! [`IkHumanoid`]: a whole humanoid rigged from its bones' names. The hands and feet become the
//! limbs of an [`IkBody`] (a ball at the shoulder or hip, a hinge at the elbow or knee whose axis
//! comes from the bind pose), the head turns toward a target ([`IkLookAt`]), and the feet can
//! plant on the ground the game reports ([`FootPlanting`]).

use bevy::prelude::*;
use bevy::world_serialization::WorldAssetRoot;

use super::bind::{ModelView, RigSpawned, frame_below};
use super::{IkBody, IkRig, RigJoint, RigLimb};
use crate::{IkBodyStatus, IkLayer, IkSettings};

mod feet;
mod look;
pub(in crate::rig) use feet::plant_feet;
pub(in crate::rig) use look::look_at;
mod names;

pub use feet::{FootPlanting, IkFeet, IkGround};
pub use look::IkLookAt;
pub use names::{CONVENTIONS, HumanBone, normalized};

/// The most an elbow or a knee bends from straight (radians).
const MAX_BEND: f32 = 2.6;
/// A limb bent by more than this at rest (radians) takes its hinge axis from its own plane;
/// a straighter one from the character's forward.
const BENT: f32 = 0.17;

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

type Humanoids<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static IkHumanoid,
        &'static mut IkHumanoidStatus,
        Option<&'static WorldAssetRoot>,
        Has<RigSpawned>,
        Option<&'static IkFeet>,
    ),
>;

/// Finds the bones of every waiting humanoid whose model has them, and gives it the
/// [`IkBody`] of its limbs.
pub(in crate::rig) fn resolve_humanoids(
    mut commands: Commands,
    mut humanoids: Humanoids,
    model: ModelView,
    roots: Query<&GlobalTransform>,
) {
    for (entity, humanoid, mut status, root, spawned, placed) in &mut humanoids {
        if !matches!(*status, IkHumanoidStatus::Waiting) {
            continue;
        }
        let scale = roots.get(entity).map_or(1.0, |t| t.scale().x.abs());
        match find_bones(&model, entity, root, humanoid, scale) {
            Ok((bones, mut body)) => {
                if humanoid.feet.is_some() {
                    // The feet the game gives no target: targets the planting places.
                    let mut feet = IkFeet {
                        targets: [Entity::PLACEHOLDER; 2],
                        placed: [false; 2],
                        locks: [None; 2],
                        pelvis_drop: 0.0,
                    };
                    for (k, limb) in [HumanLimb::LeftFoot, HumanLimb::RightFoot]
                        .into_iter()
                        .enumerate()
                    {
                        let rig_limb = &mut body.limbs[limb as usize];
                        let target = match rig_limb.target {
                            Some(target) => target,
                            None => {
                                feet.placed[k] = true;
                                // A child of the humanoid, so that it goes with it; the one it
                                // had, when the model was spawned again.
                                let spawned = placed.filter(|p| p.placed[k]).map_or_else(
                                    || {
                                        let name = Name::new(format!("{} target", limb.name()));
                                        (commands.spawn((
                                            name,
                                            Transform::default(),
                                            ChildOf(entity),
                                        )))
                                        .id()
                                    },
                                    |p| p.targets[k],
                                );
                                rig_limb.target = Some(spawned);
                                spawned
                            }
                        };
                        feet.targets[k] = target;
                    }
                    commands.entity(entity).insert(feet);
                }
                commands.entity(entity).insert(body);
                *status = IkHumanoidStatus::Bound(bones);
            }
            // Bones can only be declared missing once the model is fully spawned.
            Err(error) if spawned => {
                warn!("IkHumanoid on {entity}: {error}; the app goes on without this rig");
                *status = IkHumanoidStatus::Failed(error);
            }
            Err(_) => {}
        }
    }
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

/// The humanoid's bones and limbs, or why there are none (yet: the model may be spawning).
fn find_bones(
    model: &ModelView,
    entity: Entity,
    root: Option<&WorldAssetRoot>,
    humanoid: &IkHumanoid,
    scale: f32,
) -> Result<(HumanoidBones, IkBody), HumanoidError> {
    let named: Vec<(Entity, &str)> = model.named_below(entity).collect();
    let mut found = Vec::with_capacity(HumanBone::ALL.len());
    for bone in HumanBone::ALL {
        let mut matches = named.iter().filter(|(_, n)| bone.is_named(n));
        let first = matches.next().copied();
        // Of several (a rig's deform bone and a copy of it), one the skin uses.
        let chosen = first.map(|first| {
            std::iter::once(first)
                .chain(matches.copied())
                .find(|(e, _)| model.skins_bone(entity, *e))
                .unwrap_or(first)
        });
        match chosen {
            Some(found_bone) => found.push(Some(found_bone)),
            None if bone == HumanBone::Neck => found.push(None),
            None => {
                return Err(HumanoidError::MissingBone {
                    bone,
                    tried: bone.tried(),
                    closest: nearest(bone, named.iter().map(|(_, n)| *n)),
                });
            }
        }
    }
    let of = |bone: HumanBone| found[HumanBone::ALL.iter().position(|&b| b == bone).unwrap()];
    let entity_of = |bone: HumanBone| of(bone).map(|(e, _)| e);
    let name_of = |bone: HumanBone| of(bone).map_or(String::new(), |(_, n)| n.to_owned());
    let parents = &model.parents;
    let head = entity_of(HumanBone::Head).expect("required");
    let neck = entity_of(HumanBone::Neck)
        .or_else(|| parents.get(head).ok().map(ChildOf::parent))
        .ok_or_else(|| HumanoidError::NotHumanoid("the head has no parent".into()))?;
    let [left_leg, right_leg] = [HumanBone::LeftUpperLeg, HumanBone::RightUpperLeg]
        .map(|b| entity_of(b).expect("required"));
    let hips = parents
        .iter_ancestors(left_leg)
        .find(|&a| parents.iter_ancestors(right_leg).any(|b| b == a))
        .ok_or_else(|| HumanoidError::NotHumanoid("the legs hang from no common bone".into()))?;
    let spine: Vec<Entity> = {
        let mut above: Vec<Entity> = parents
            .iter_ancestors(neck)
            .take_while(|&a| a != hips)
            .collect();
        if !parents.iter_ancestors(neck).any(|a| a == hips) {
            above.clear();
        }
        above.reverse();
        above
    };
    let rest = model.rest_pose(root);
    let at = |bone: Entity| frame_below(entity, bone, parents, &rest).translation;
    let hips_at = at(hips);
    let up = (at(head) - hips_at)
        .try_normalize()
        .ok_or_else(|| HumanoidError::NotHumanoid("the head is on the hips".into()))?;
    let across = |l: HumanBone, r: HumanBone| at(entity_of(l).unwrap()) - at(entity_of(r).unwrap());
    let left = (across(HumanBone::LeftUpperLeg, HumanBone::RightUpperLeg)
        + across(HumanBone::LeftUpperArm, HumanBone::RightUpperArm))
    .reject_from(up)
    .try_normalize()
    .ok_or_else(|| HumanoidError::NotHumanoid("its left and right limbs coincide".into()))?;
    let forward = left.cross(up);
    let head_rest = frame_below(entity, head, parents, &rest).rotation;
    let mut limbs = [[Entity::PLACEHOLDER; 3]; 4];
    let mut body = Vec::new();
    for (k, limb) in HumanLimb::ALL.into_iter().enumerate() {
        let bones = limb.bones().map(|b| entity_of(b).expect("required"));
        limbs[k] = bones;
        let [upper, lower, end] = bones.map(at);
        // The way the lower bone moves as the joint bends from straight.
        let fold = if limb.is_leg() { -forward } else { forward };
        let (axis, bent) = hinge_axis(lower - upper, end - lower, fold);
        let names = limb.bones().map(name_of);
        // The chain's parent's scale: the tolerance is in its units.
        let parent_scale = parents.get(bones[0]).map_or(1.0, |p| {
            frame_below(entity, p.parent(), parents, &rest)
                .scale
                .x
                .abs()
        }) * scale;
        let goal = humanoid.limb(limb);
        let cone = if limb.is_leg() { 2.0 } else { 2.2 };
        let mut rig = IkRig::new(
            [
                RigJoint::ball(names[0].clone()).with_swing(cone),
                RigJoint::in_model_space(names[1].clone(), axis)
                    .with_limits(-bent, MAX_BEND - bent),
            ],
            names[2].clone(),
        )
        .over_animation(goal.weight);
        if goal.reach_past != 0.0 {
            // The forearm's or shin's line continued, in the hand or foot bone's frame and units.
            let frame = frame_below(entity, bones[2], parents, &rest);
            let along = frame.rotation.inverse() * (end - lower).normalize_or_zero();
            let units = frame.scale.x.abs() * scale;
            rig = rig.with_effector_offset(along * goal.reach_past / units.max(f32::MIN_POSITIVE));
        }
        rig.settings = IkSettings::default()
            .with_tolerance(humanoid.tolerance / parent_scale.max(f32::MIN_POSITIVE))
            .with_max_iterations(30);
        let mut limb_rig = RigLimb::new(limb.name(), rig);
        limb_rig.target = goal.target;
        limb_rig.pole = goal.pole;
        body.push(limb_rig);
    }
    let legs = [HumanLimb::LeftFoot, HumanLimb::RightFoot].map(|limb| {
        let [upper, lower, end] = limbs[limb as usize].map(at);
        (upper.distance(lower) + lower.distance(end), (end).dot(up))
    });
    let bones = HumanoidBones {
        hips,
        spine,
        neck,
        head,
        limbs,
        forward,
        up,
        left,
        head_forward: head_rest.inverse() * forward,
        leg_lengths: legs.map(|(length, _)| length),
        ankle_heights: legs.map(|(_, height)| height),
    };
    Ok((bones, IkBody::new(body)))
}

/// An elbow's or knee's hinge axis (in the frame `upper` and `lower`, the bones, are given in)
/// and how far it is bent at rest: bent by more than [`BENT`], the axis of its own bend (a
/// positive angle bends it more); straighter, the axis that folds `lower` toward `fold`.
fn hinge_axis(upper: Vec3, lower: Vec3, fold: Vec3) -> (Vec3, f32) {
    let bend = upper.angle_between(lower);
    let own = upper.cross(lower).try_normalize();
    match own {
        Some(axis) if bend > BENT => (axis, bend),
        _ => {
            let axis = upper
                .cross(fold.reject_from(upper))
                .try_normalize()
                .unwrap_or_else(|| upper.any_orthonormal_vector());
            // Signed: a straight limb slightly bent the other way starts below zero.
            let signed = own.map_or(0.0, |own| bend * own.dot(axis).signum());
            (axis, signed)
        }
    }
}

/// The (at most three) names in the model nearest to any of `bone`'s spellings, compared
/// normalized.
fn nearest<'a>(bone: HumanBone, names: impl Iterator<Item = &'a str>) -> Vec<String> {
    let spellings: Vec<String> = bone.normalized_spellings().collect();
    let mut scored: Vec<(usize, &str)> = names
        .map(|n| {
            let key = normalized(n);
            let distance = (spellings.iter())
                .map(|s| strsim::levenshtein(s, &key))
                .min()
                .unwrap_or(usize::MAX);
            (distance, n)
        })
        .collect();
    scored.sort_unstable();
    scored.dedup_by(|a, b| a.1 == b.1);
    scored
        .into_iter()
        .take(3)
        .map(|(_, n)| n.to_owned())
        .collect()
}
