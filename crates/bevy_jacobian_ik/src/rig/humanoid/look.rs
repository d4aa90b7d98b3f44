//! [`IkLookAt`]: the head, with a share of the neck and the spine, turned toward a target over
//! the animation, clamped, eased and speed-bounded.

use bevy::platform::collections::HashMap;
use bevy::prelude::*;

use super::{IkHumanoid, IkHumanoidStatus};

/// An [`IkHumanoid`]'s head turning toward a target, each frame after the animation. The
/// direction it looks in follows the direction to the target with a time constant of
/// [`ease`](Self::ease) seconds, never faster than [`max_speed`](Self::max_speed); the head is
/// turned from where the animation points it onto that direction by the shortest arc, at most
/// [`max_angle`](Self::max_angle), the turn itself changing no faster than `max_speed` either,
/// shared between the spine, the neck and the head. So a still
/// target is looked at steadily whatever the animation does with the head, and a target that
/// jumps is turned to smoothly. The turn is closed form, not a solve; the hands' chains, solved
/// after it, reach from the turned spine.
#[derive(Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct IkLookAt {
    /// The entity looked at.
    pub target: Entity,
    /// The most the head turns from where the animation points it (radians).
    pub max_angle: f32,
    /// The time constant of the easing toward the wanted turn (seconds; `0`: none).
    pub ease: f32,
    /// The most the turn changes in a second (radians).
    pub max_speed: f32,
    /// The neck's share of the turn, and the spine's (spread over its bones); the head turns
    /// the rest.
    pub neck_share: f32,
    #[allow(missing_docs)]
    pub spine_share: f32,
    /// How much of the turn is drawn, 0 (the animation alone) to 1.
    pub weight: f32,
}

impl IkLookAt {
    /// Looking at `target`: at most 1.2 rad from the animation, eased over 0.2 s, at most 4
    /// rad/s, three tenths of the turn in the neck and a tenth in the spine.
    #[must_use]
    pub fn new(target: Entity) -> Self {
        Self {
            target,
            max_angle: 1.2,
            ease: 0.2,
            max_speed: 4.0,
            neck_share: 0.3,
            spine_share: 0.1,
            weight: 1.0,
        }
    }

    /// This look clamped to `angle` radians from the animation.
    #[must_use]
    pub fn with_max_angle(mut self, angle: f32) -> Self {
        self.max_angle = angle;
        self
    }

    /// This look eased with a time constant of `seconds` and turning at most `speed` rad/s.
    #[must_use]
    pub fn with_easing(mut self, seconds: f32, speed: f32) -> Self {
        self.ease = seconds;
        self.max_speed = speed;
        self
    }

    /// The direction looked in this frame (a unit vector): from `was`, the last frame's, toward
    /// `toward` (the direction to the target), eased and speed-bounded over `seconds`.
    #[must_use]
    pub fn next_aim(&self, was: Vec3, toward: Vec3, seconds: f32) -> Vec3 {
        let Some(toward) = toward.try_normalize() else {
            return was;
        };
        let arc = Quat::from_rotation_arc(was, toward);
        let share = if self.ease > 0.0 {
            1.0 - (-seconds / self.ease).exp()
        } else {
            1.0
        };
        let (axis, angle) = canonical(arc).to_axis_angle();
        let step = (angle * share).min(self.max_speed.max(0.0) * seconds);
        (Quat::from_axis_angle(axis, step) * was).normalize()
    }

    /// The turn drawn this frame: the one that points `forward` (the animated head's) along
    /// `aim` (the shortest arc, scaled by the weight and clamped), approached from `was` (last
    /// frame's) at most at the speed bound, so that a clamped look whose target passes behind
    /// the head swings over rather than flipping from one side to the other.
    #[must_use]
    pub fn next_turn(&self, was: Quat, forward: Vec3, aim: Vec3, seconds: f32) -> Quat {
        let arc = match forward.try_normalize() {
            Some(forward) => Quat::from_rotation_arc(forward, aim),
            None => Quat::IDENTITY,
        };
        let max = self.max_angle.max(0.0);
        let wanted = clamped(scaled(arc, self.weight.clamp(0.0, 1.0)), max);
        let step = canonical(was.inverse() * wanted).to_axis_angle().1;
        let most = self.max_speed.max(0.0) * seconds;
        let next = if step > most {
            was.slerp(wanted, most / step)
        } else {
            wanted
        };
        // A turn the clamp allows, whatever the slerp's rounding.
        clamped(next, max).normalize()
    }
}

/// `turn`'s angle scaled by `share`, about the same axis.
fn scaled(turn: Quat, share: f32) -> Quat {
    let (axis, angle) = canonical(turn).to_axis_angle();
    Quat::from_axis_angle(axis, angle * share)
}

/// `turn` with its angle at most `max`.
fn clamped(turn: Quat, max: f32) -> Quat {
    let (axis, angle) = canonical(turn).to_axis_angle();
    if angle > max {
        Quat::from_axis_angle(axis, max)
    } else {
        turn
    }
}

fn canonical(turn: Quat) -> Quat {
    if turn.w < 0.0 { -turn } else { turn }
}

/// Each humanoid's look: the direction it looked in last frame, and the bones' rotations it
/// drew over and under them (to tell a bone the animation wrote this frame from one it left).
#[derive(Default)]
pub(in crate::rig) struct Looks {
    aims: HashMap<Entity, (Vec3, Quat)>,
    /// bone → (the rotation under the look, the rotation drawn).
    drawn: HashMap<Entity, (Quat, Quat)>,
}

/// Turns each looking humanoid's head, neck and spine toward its target, over the pose the
/// animation has just written.
pub(in crate::rig) fn look_at(
    time: Res<Time>,
    humanoids: Query<(Entity, &IkHumanoid, &IkHumanoidStatus)>,
    mut transforms: Query<&mut Transform>,
    parents: Query<&ChildOf>,
    mut looks: Local<Looks>,
) {
    let seconds = time.delta_secs();
    let Looks { aims, drawn } = &mut *looks;
    for (entity, humanoid, status) in &humanoids {
        let (Some(look), Some(bones)) = (humanoid.look_at, status.bones()) else {
            aims.remove(&entity);
            continue;
        };
        // The bones under the look, as the animation left them (or as they were before the
        // look, where nothing wrote them since).
        let shared: Vec<(Entity, f32)> = {
            let spine = bones.spine.len().max(1) as f32;
            let spine_share = look.spine_share.clamp(0.0, 1.0);
            let neck_share = look.neck_share.clamp(0.0, 1.0 - spine_share);
            let head_share = 1.0 - spine_share - neck_share;
            (bones.spine.iter().map(|&b| (b, spine_share / spine)))
                .chain([(bones.neck, neck_share), (bones.head, head_share)])
                .filter(|&(_, share)| share > 0.0)
                .collect()
        };
        for &(bone, _) in &shared {
            if let Ok(mut transform) = transforms.get_mut(bone)
                && let Some(&(under, over)) = drawn.get(&bone)
                && transform.rotation == over
            {
                transform.bypass_change_detection().rotation = under;
            }
        }
        let world = |transforms: &Query<&mut Transform>, bone: Entity| {
            super::world_frame(transforms, &parents, bone)
        };
        let head = world(&transforms, bones.head);
        let target = world(&transforms, look.target).translation;
        let forward = (head.rotation * bones.head_forward).normalize_or(Vec3::Z);
        // A new look starts from where the animation points the head.
        let (was, turned) = (aims.get(&entity).copied()).unwrap_or((forward, Quat::IDENTITY));
        let aim = look.next_aim(was, target - head.translation, seconds);
        let turn = look.next_turn(turned, forward, aim, seconds);
        aims.insert(entity, (aim, turn));
        // Each bone turned by its share about the same world axis: ancestors first, so the
        // shares add up to the whole turn at the head. A bone's new local rotation is its
        // animated one times its animated world rotation's view of the share.
        let animated: Vec<Quat> = (shared.iter())
            .map(|&(bone, _)| world(&transforms, bone).rotation)
            .collect();
        for (&(bone, share), w) in shared.iter().zip(animated) {
            if let Ok(mut transform) = transforms.get_mut(bone) {
                let under = transform.rotation;
                let over = (under * (w.inverse() * scaled(turn, share) * w)).normalize();
                transform.rotation = over;
                drawn.insert(bone, (under, over));
            }
        }
    }
}
