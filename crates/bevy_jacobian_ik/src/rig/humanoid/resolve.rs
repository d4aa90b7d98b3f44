//! Finding an [`IkHumanoid`]'s bones in its model, and making its limbs.

use bevy::prelude::*;
use bevy::world_serialization::WorldAssetRoot;

use super::{
    HumanBone, HumanLimb, HumanoidBones, HumanoidError, IkFeet, IkHumanoid, IkHumanoidStatus,
    normalized,
};
use crate::IkSettings;
use crate::rig::bind::{ModelView, RigSpawned, frame_below};
use crate::rig::{IkBody, IkRig, RigJoint, RigLimb};

/// The most an elbow or a knee bends from straight (radians).
const MAX_BEND: f32 = 2.6;
/// A limb bent by more than this at rest (radians) takes its hinge axis from its own plane;
/// a straighter one from the character's forward.
const BENT: f32 = 0.17;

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
                    let mut feet = IkFeet::default();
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
    crate::rig::fewest_edits(names, |n| {
        let key = normalized(n);
        (spellings.iter())
            .map(|s| strsim::levenshtein(s, &key))
            .min()
            .unwrap_or(usize::MAX)
    })
}
