//! [`FootPlanting`]: an [`IkHumanoid`]'s feet held where they touched down while the animation
//! has them planted, on the ground the game reports ([`IkGround`]), the pelvis lowered so that
//! both feet reach.

use std::sync::Arc;

use bevy::platform::collections::HashMap;
use bevy::prelude::*;

use super::{HumanLimb, IkHumanoid, IkHumanoidStatus};

/// How an [`IkHumanoid`]'s feet plant ([`IkHumanoid::feet`]). Each frame, after the animation:
/// a foot whose animated ankle is within [`plant_height`](Self::plant_height) of its rest
/// height above the character's floor and moves slower than [`plant_speed`](Self::plant_speed)
/// (in the world, horizontally: the character's own motion counts) locks where it is; it
/// releases when the animation lifts it above [`release_height`](Self::release_height) or
/// moves it faster than [`release_speed`](Self::release_speed), and its target then blends
/// back to the animated foot over [`blend`](Self::blend) seconds. A foot not locked stands on
/// the ground: the animated ankle raised or lowered by the [`IkGround`]'s height under it
/// above the character's floor. The hips drop as far as needed for both feet's targets to lie
/// within [`reach`](Self::reach) of each leg's length, scaled by the larger of the feet's blend
/// weights ([`LimbGoal::weight`](super::LimbGoal::weight)).
///
/// Feet the game gives targets to are its own: they are not planted, but the hips still drop
/// for them.
#[derive(Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct FootPlanting {
    /// Metres above its rest height below which an animated ankle may plant.
    pub plant_height: f32,
    /// Metres a second below which an animated ankle may plant.
    pub plant_speed: f32,
    /// Metres above its rest height above which a planted foot releases.
    pub release_height: f32,
    /// Metres a second above which a planted foot releases.
    pub release_speed: f32,
    /// Seconds a released foot takes to blend back to the animation (smoothstep).
    pub blend: f32,
    /// The share of each leg's length its target is kept within by lowering the hips.
    pub reach: f32,
}

impl Default for FootPlanting {
    fn default() -> Self {
        Self {
            plant_height: 0.035,
            plant_speed: 1.2,
            release_height: 0.05,
            release_speed: 2.5,
            blend: 0.15,
            reach: 0.995,
        }
    }
}

impl FootPlanting {
    /// Feet on the ground and the hips lowered for them, never locked: for a character that
    /// walks in place (its stance feet slide at walking speed, so a lock would drag them).
    #[must_use]
    pub fn grounding_only() -> Self {
        Self {
            plant_speed: 0.0,
            ..Self::default()
        }
    }
}

/// The ground under an [`IkHumanoid`]'s feet, as the game knows it (its ray casts, its
/// terrain): the ground's world height (`y`) under a world point. Put it beside the humanoid;
/// without one the ground is the character's floor (where its animation puts the soles).
#[derive(Component, Clone)]
pub struct IkGround(pub Arc<dyn Fn(Vec3) -> f32 + Send + Sync>);

impl IkGround {
    /// The ground `height` gives under each point.
    pub fn new(height: impl Fn(Vec3) -> f32 + Send + Sync + 'static) -> Self {
        Self(Arc::new(height))
    }

    /// A flat ground at world height `y`.
    #[must_use]
    pub fn flat(y: f32) -> Self {
        Self::new(move |_| y)
    }
}

impl std::fmt::Debug for IkGround {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("IkGround(..)")
    }
}

/// What an [`IkHumanoid`]'s feet are doing, each frame (beside a humanoid with
/// [`FootPlanting`], once bound).
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq)]
pub struct IkFeet {
    /// Each foot's target entity, left then right (the game's, or one the humanoid spawned as
    /// its child).
    pub targets: [Entity; 2],
    /// Whether the humanoid places the foot's target (it spawned it): planted and grounded.
    pub placed: [bool; 2],
    /// Where each planted foot is locked (world), `None` while it is not planted.
    pub locks: [Option<Vec3>; 2],
    /// How far the hips were lowered this frame (world units).
    pub pelvis_drop: f32,
}

impl Default for IkFeet {
    fn default() -> Self {
        Self {
            targets: [Entity::PLACEHOLDER; 2],
            placed: [false; 2],
            locks: [None; 2],
            pelvis_drop: 0.0,
        }
    }
}

/// Each humanoid's feet between frames.
#[derive(Default)]
pub(in crate::rig) struct Strides {
    feet: HashMap<Entity, [Stride; 2]>,
    /// The hips' translation under the drop and the one drawn, to tell a frame the animation
    /// wrote it from one it left.
    hips: HashMap<Entity, (Vec3, Vec3)>,
}

#[derive(Default, Clone, Copy)]
struct Stride {
    /// The animated ankle last frame (world).
    last: Option<Vec3>,
    /// Where the target was released from, and for how long it has blended since.
    release: Option<(Vec3, f32)>,
    /// The target last frame.
    target: Option<Vec3>,
}

/// Places each planting humanoid's feet targets and lowers its hips, over the pose the
/// animation has just written.
pub(in crate::rig) fn plant_feet(
    time: Res<Time>,
    mut humanoids: Query<(
        Entity,
        &IkHumanoid,
        &IkHumanoidStatus,
        &mut IkFeet,
        Option<&IkGround>,
    )>,
    mut transforms: Query<&mut Transform>,
    parents: Query<&ChildOf>,
    mut strides: Local<Strides>,
) {
    let seconds = time.delta_secs();
    let Strides { feet, hips } = &mut *strides;
    for (entity, humanoid, status, mut state, ground) in &mut humanoids {
        let (Some(planting), Some(bones)) = (humanoid.feet, status.bones()) else {
            continue;
        };
        // The hips as the animation left them (or as they were before the drop).
        if let Ok(mut transform) = transforms.get_mut(bones.hips)
            && let Some(&(under, over)) = hips.get(&bones.hips)
            && transform.translation == over
        {
            transform.bypass_change_detection().translation = under;
        }
        let world = |transforms: &Query<&mut Transform>, bone: Entity| {
            super::world_frame(transforms, &parents, bone)
        };
        let root = world(&transforms, entity);
        let scale = root.scale.x.abs();
        let up = root.rotation * bones.up;
        let floor = root.translation;
        let strides = feet.entry(entity).or_default();
        let mut goals = [Vec3::ZERO; 2];
        let state = &mut *state;
        for k in 0..2 {
            let ankle = bones.limbs[2 + k][2];
            let animated = world(&transforms, ankle).translation;
            let stride = &mut strides[k];
            let velocity = stride
                .last
                .map_or(Vec3::ZERO, |last| (animated - last) / seconds.max(1e-6));
            stride.last = Some(animated);
            let target = state.targets[k];
            if !state.placed[k] {
                goals[k] = world(&transforms, target).translation;
                continue;
            }
            let lift = (animated - floor).dot(up) - bones.ankle_heights[k] * scale;
            let speed = velocity.reject_from(up).length();
            let grounded = match ground {
                Some(IkGround(height)) => animated + Vec3::Y * (height(animated) - floor.y),
                None => animated,
            };
            let was = stride.target.unwrap_or(grounded);
            let locked = match state.locks[k] {
                Some(lock) if lift > planting.release_height || speed > planting.release_speed => {
                    stride.release = Some((lock, 0.0));
                    None
                }
                Some(lock) => Some(lock),
                None if lift < planting.plant_height && speed < planting.plant_speed => {
                    stride.release = None;
                    Some(was)
                }
                None => None,
            };
            state.locks[k] = locked;
            let goal = match (locked, stride.release) {
                (Some(lock), _) => lock,
                (None, Some((from, blended))) if blended < planting.blend => {
                    let blended = blended + seconds;
                    stride.release = Some((from, blended));
                    let u = (blended / planting.blend.max(1e-6)).clamp(0.0, 1.0);
                    from.lerp(grounded, u * u * (3.0 - 2.0 * u))
                }
                _ => {
                    stride.release = None;
                    grounded
                }
            };
            stride.target = Some(goal);
            goals[k] = goal;
            // (The target is the humanoid's child.)
            if let Ok(mut transform) = transforms.get_mut(target) {
                transform.translation = root.compute_affine().inverse().transform_point3(goal);
            }
        }
        // The hips lowered along the character's up until both legs reach their targets.
        let mut drop = 0.0f32;
        for (k, goal) in goals.iter().enumerate() {
            let hip = world(&transforms, bones.limbs[2 + k][0]).translation;
            let length = bones.leg_lengths[k] * scale * planting.reach;
            let r = hip - *goal;
            let along = r.dot(up);
            let excess = r.length_squared() - length * length;
            if excess > 0.0 {
                let room = along * along - excess;
                let needed = if room >= 0.0 {
                    along - room.sqrt()
                } else {
                    along
                };
                drop = drop.max(needed.clamp(0.0, 0.5 * length));
            }
        }
        // Only as far as the legs' IK is drawn: at weight 0 the feet are the animation's, and so
        // are the hips.
        let weight = [HumanLimb::LeftFoot, HumanLimb::RightFoot]
            .map(|limb| humanoid.limb(limb).weight.clamp(0.0, 1.0))
            .into_iter()
            .fold(0.0, f32::max);
        let drop = drop * weight;
        state.pelvis_drop = drop;
        let parent = parents
            .get(bones.hips)
            .map_or(Transform::IDENTITY, |p| world(&transforms, p.parent()));
        if let Ok(mut transform) = transforms.get_mut(bones.hips) {
            let under = transform.translation;
            let over = if drop > 0.0 {
                let local = parent.rotation.inverse() * (-up * drop) / parent.scale.x.abs();
                under + local
            } else {
                under
            };
            if over != transform.translation {
                transform.translation = over;
            }
            hips.insert(bones.hips, (under, over));
        }
    }
}
