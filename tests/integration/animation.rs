//! IK layered over Bevy's own animation (`AnimationPlugin`, an `AnimationPlayer` playing a clip
//! on named bones): the drawn hand meets its target every frame, the report measures the drawn
//! pose, bones outside the chain are the animation's to the bit, and the blend weight goes from
//! the animation (bit for bit) to the full solve by a per-joint slerp.

use std::time::Duration;

use bevy::animation::animatable::Animatable;
use bevy::animation::animation_curves::{AnimatableCurve, AnimatableKeyframeCurve};
use bevy::animation::graph::{AnimationGraph, AnimationGraphHandle};
use bevy::animation::{
    AnimatedBy, AnimationClip, AnimationPlayer, AnimationPlugin, AnimationTargetId, animated_field,
};
use bevy::asset::AssetPlugin;
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_jacobian_ik::prelude::*;

use crate::common::bits;

const FRAME: Duration = Duration::from_nanos(16_666_667);
const TOLERANCE: f32 = 1e-3;

/// The rig's entities: an animated spine (not a joint) carrying a three-joint arm (a yaw the
/// clip does not drive, a shoulder and an elbow it swings), a hand, and a marker on the hand.
#[derive(Clone, Copy)]
struct Rig {
    spine: Entity,
    joints: [Entity; 3],
    hand: Entity,
    marker: Entity,
    target: Entity,
}

impl Rig {
    /// The animated bones: the spine, the arm's joints and the hand.
    fn bones(&self) -> [Entity; 5] {
        [
            self.spine,
            self.joints[0],
            self.joints[1],
            self.joints[2],
            self.hand,
        ]
    }
}

/// What the run puts on the hand.
#[derive(Clone, Copy, PartialEq)]
enum Ik {
    /// Nothing: the animation alone (the reference).
    None,
    /// An `IkLayer` of this weight and a target.
    Layer(f32),
    /// The same with the shoulder a ball joint.
    BallLayer(f32),
}

fn keyframes<T: Animatable>(values: [T; 3]) -> AnimatableKeyframeCurve<T> {
    let [a, b, c] = values;
    AnimatableKeyframeCurve::new([(0.0, a), (1.0, b), (2.0, c)]).expect("three ascending keys")
}

/// The clip: the spine sways and bobs, the shoulder and the elbow swing; every bone by name.
fn clip() -> AnimationClip {
    let mut clip = AnimationClip::default();
    let id = |name: &'static str| AnimationTargetId::from_name(&Name::new(name));
    let sway = [
        Quat::from_rotation_z(-0.2),
        Quat::from_rotation_z(0.2) * Quat::from_rotation_y(0.3),
        Quat::from_rotation_z(-0.2),
    ];
    clip.add_curve_to_target(
        id("spine"),
        AnimatableCurve::new(animated_field!(Transform::rotation), keyframes(sway)),
    );
    clip.add_curve_to_target(
        id("spine"),
        AnimatableCurve::new(
            animated_field!(Transform::translation),
            keyframes([Vec3::ZERO, Vec3::new(0.1, 0.15, 0.0), Vec3::ZERO]),
        ),
    );
    clip.add_curve_to_target(
        id("shoulder"),
        AnimatableCurve::new(
            animated_field!(Transform::rotation),
            keyframes([0.3, -0.4, 0.3].map(Quat::from_rotation_z)),
        ),
    );
    clip.add_curve_to_target(
        id("elbow"),
        AnimatableCurve::new(
            animated_field!(Transform::rotation),
            keyframes([0.5, 1.1, 0.5].map(Quat::from_rotation_z)),
        ),
    );
    clip
}

/// Where the target is at `seconds`: a slow loop within the arm's reach.
fn target_at(seconds: f32) -> Vec3 {
    let a = 0.7 * seconds;
    Vec3::new(
        1.0 + 0.3 * a.cos(),
        1.4 + 0.2 * a.sin(),
        0.3 + 0.2 * (0.5 * a).sin(),
    )
}

fn move_target(time: Res<Time>, mut targets: Query<&mut Transform, With<IkTarget>>) {
    for mut transform in &mut targets {
        transform.translation = target_at(time.elapsed_secs());
    }
}

fn app_with(ik: Ik) -> (App, Rig) {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        AssetPlugin::default(),
        AnimationPlugin,
        TransformPlugin,
        IkPlugin::default(),
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(FRAME))
    .add_systems(Update, move_target);
    app.finish();
    app.cleanup();

    let clip = app
        .world_mut()
        .resource_mut::<Assets<AnimationClip>>()
        .add(clip());
    let (graph, node) = AnimationGraph::from_clip(clip);
    let graph = app
        .world_mut()
        .resource_mut::<Assets<AnimationGraph>>()
        .add(graph);
    let mut player = AnimationPlayer::default();
    player.play(node).repeat();

    let world = app.world_mut();
    let root = world
        .spawn((
            Name::new("rig"),
            Transform::default(),
            player,
            AnimationGraphHandle(graph),
        ))
        .id();
    let bone = |world: &mut World, name: &'static str, parent: Entity, offset: Vec3| {
        let name = Name::new(name);
        world
            .spawn((
                AnimationTargetId::from_name(&name),
                AnimatedBy(root),
                name,
                Transform::from_translation(offset),
                ChildOf(parent),
            ))
            .id()
    };
    let spine = bone(world, "spine", root, Vec3::ZERO);
    let yaw = bone(world, "yaw", spine, Vec3::new(0.0, 1.0, 0.0));
    let shoulder = bone(world, "shoulder", yaw, Vec3::ZERO);
    let elbow = bone(world, "elbow", shoulder, Vec3::new(1.0, 0.0, 0.0));
    let hand = bone(world, "hand", elbow, Vec3::new(0.8, 0.0, 0.0));
    let marker = bone(world, "marker", hand, Vec3::new(0.1, 0.0, 0.0));
    let target = world
        .spawn(Transform::from_translation(target_at(0.0)))
        .id();
    if let Ik::Layer(weight) | Ik::BallLayer(weight) = ik {
        world.entity_mut(yaw).insert(Joint::new(Vec3::Y));
        let shoulder_joint = match ik {
            // A ball about the upper arm (+X), in a cone: the shoulder turns any way.
            Ik::BallLayer(_) => Joint::ball(Vec3::X).with_swing(2.5),
            _ => Joint::new(Vec3::Z),
        };
        world.entity_mut(shoulder).insert(shoulder_joint);
        world.entity_mut(elbow).insert(Joint::new(Vec3::Z));
        world.entity_mut(hand).insert((
            IkLayer::new(weight),
            IkSettings::default()
                .with_tolerance(TOLERANCE)
                .with_max_iterations(30),
        ));
        world.entity_mut(target).insert(IkTarget::new(hand));
    }
    let rig = Rig {
        spine,
        joints: [yaw, shoulder, elbow],
        hand,
        marker,
        target,
    };
    (app, rig)
}

fn transform(app: &App, entity: Entity) -> Transform {
    *app.world().get::<Transform>(entity).expect("a bone")
}

fn world_position(app: &App, entity: Entity) -> Vec3 {
    app.world()
        .get::<GlobalTransform>(entity)
        .expect("a bone")
        .translation()
}

/// The distance between two rotations, whichever sign each has.
fn rotation_distance(a: Quat, b: Quat) -> f32 {
    let b = if a.dot(b) < 0.0 { -b } else { b };
    (a - b).length()
}

#[test]
fn the_drawn_hand_meets_a_moving_target_every_frame_over_a_playing_animation() {
    let (mut reference, plain) = app_with(Ik::None);
    let (mut app, rig) = app_with(Ik::Layer(1.0));
    let mut worst: f32 = 0.0;
    for frame in 0..600 {
        reference.update();
        app.update();
        // Bones outside the chain (the spine above it, the marker below) are the animation's.
        for (ours, theirs) in [(rig.spine, plain.spine), (rig.marker, plain.marker)] {
            assert_eq!(
                bits(&transform(&app, ours)),
                bits(&transform(&reference, theirs)),
                "frame {frame}: a bone outside the chain differs from the animation"
            );
        }
        // The joint the clip does not drive keeps its rest under the IK's turn: no drift.
        let yaw = app.world().get::<JointLayer>(rig.joints[0]).unwrap();
        assert!(yaw.active);
        assert_eq!(
            yaw.base,
            Quat::IDENTITY,
            "frame {frame}: the undriven base drifted"
        );
        // The animated joints' bases are this frame's animated rotations.
        for (joint, plain_joint) in rig.joints[1..].iter().zip(&plain.joints[1..]) {
            let layer = app.world().get::<JointLayer>(*joint).unwrap();
            assert_eq!(layer.base, transform(&reference, *plain_joint).rotation);
        }
        let drawn = world_position(&app, rig.hand).distance(world_position(&app, rig.target));
        let report = *app.world().get::<IkReport>(rig.hand).unwrap();
        // The report is about the drawn (propagated) pose.
        assert!(
            (report.error - drawn).abs() <= 1e-5,
            "frame {frame}: report {} vs drawn {drawn}",
            report.error
        );
        if report.converged() {
            assert!(
                drawn <= TOLERANCE + 1e-5,
                "frame {frame}: converged at {drawn}"
            );
        }
        if frame >= 5 {
            assert!(report.converged(), "frame {frame}: {}", report.status);
            worst = worst.max(drawn);
        }
    }
    assert!(worst <= TOLERANCE + 1e-5, "worst drawn error {worst}");
    // The animation really moves the arm: without IK the hand is far from the target.
    let unsolved = world_position(&reference, plain.hand).distance(target_at(600.0 / 60.0));
    assert!(
        unsolved > 0.1,
        "the reference hand is {unsolved} from the target"
    );
}

#[test]
fn weight_zero_is_the_animation_to_the_bit_and_a_half_weight_is_the_slerp() {
    blends_are_slerps(Ik::Layer);
}

#[test]
fn a_ball_shoulder_blends_by_the_same_slerp() {
    blends_are_slerps(Ik::BallLayer);
}

/// Weight 0 draws the animation to the bit, weight 1 reaches, weight 0.5 draws every joint's
/// slerp between the two, for the rig `layer` makes.
fn blends_are_slerps(layer: fn(f32) -> Ik) {
    let (mut reference, plain) = app_with(Ik::None);
    let (mut zero, rig0) = app_with(layer(0.0));
    let (mut full, rig1) = app_with(layer(1.0));
    let (mut half, rig_half) = app_with(layer(0.5));
    for frame in 0..240 {
        for app in [&mut reference, &mut zero, &mut full, &mut half] {
            app.update();
        }
        for (ours, theirs) in rig0.bones().into_iter().zip(plain.bones()) {
            assert_eq!(
                bits(&transform(&zero, ours)),
                bits(&transform(&reference, theirs)),
                "frame {frame}: weight 0 differs from the animation"
            );
        }
        for k in 0..3 {
            let animated = transform(&reference, plain.joints[k]).rotation;
            let solved = transform(&full, rig1.joints[k]).rotation;
            let blended = transform(&half, rig_half.joints[k]).rotation;
            let slerp = animated.slerp(solved, 0.5);
            assert!(
                rotation_distance(blended, slerp) <= 1e-5,
                "frame {frame}, joint {k}: {blended} vs slerp {slerp}"
            );
        }
        if frame >= 5 {
            let report = full.world().get::<IkReport>(rig1.hand).unwrap();
            assert!(
                report.converged(),
                "frame {frame}: weight 1 {}",
                report.status
            );
            let drawn =
                world_position(&full, rig1.hand).distance(world_position(&full, rig1.target));
            assert!(drawn <= TOLERANCE + 1e-5);
        }
        // The half-weight report measures the blended pose it draws.
        let report = half.world().get::<IkReport>(rig_half.hand).unwrap();
        let drawn =
            world_position(&half, rig_half.hand).distance(world_position(&half, rig_half.target));
        assert!((report.error - drawn).abs() <= 1e-5, "frame {frame}");
    }
}

#[test]
fn fading_out_or_disabling_hands_the_bones_back_to_the_animation() {
    let (mut reference, plain) = app_with(Ik::None);
    let (mut fading, rig) = app_with(Ik::Layer(1.0));
    let (mut disabled, rig_off) = app_with(Ik::Layer(1.0));
    for frame in 0..200 {
        if frame == 60 {
            let mut layer = fading.world_mut().get_mut::<IkLayer>(rig.hand).unwrap();
            layer.fade_to(0.0, 0.5);
            let mut settings = disabled
                .world_mut()
                .get_mut::<IkSettings>(rig_off.hand)
                .unwrap();
            settings.enabled = false;
        }
        for app in [&mut reference, &mut fading, &mut disabled] {
            app.update();
        }
        let weight = fading.world().get::<IkLayer>(rig.hand).unwrap().weight;
        if frame < 60 {
            assert_eq!(weight, 1.0);
        } else if frame < 60 + 29 {
            // Half a second at 60 frames a second, linearly.
            assert!(
                weight > 0.0 && weight < 1.0,
                "frame {frame}: weight {weight}"
            );
        } else if frame >= 60 + 31 {
            assert_eq!(weight, 0.0, "frame {frame}");
            for (ours, theirs) in rig.bones().into_iter().zip(plain.bones()) {
                assert_eq!(
                    bits(&transform(&fading, ours)),
                    bits(&transform(&reference, theirs)),
                    "frame {frame}: faded out but not the animation"
                );
            }
        }
        if frame >= 60 {
            let report = disabled.world().get::<IkReport>(rig_off.hand).unwrap();
            assert_eq!(report.status, IkStatus::Disabled);
            // Not solved, but measured on the pose drawn: the animation's.
            let drawn = world_position(&disabled, rig_off.hand)
                .distance(world_position(&disabled, rig_off.target));
            assert!(
                (report.error - drawn).abs() <= 1e-5,
                "frame {frame}: {} vs {drawn}",
                report.error
            );
            for (ours, theirs) in rig_off.bones().into_iter().zip(plain.bones()) {
                assert_eq!(
                    bits(&transform(&disabled, ours)),
                    bits(&transform(&reference, theirs)),
                    "frame {frame}: disabled but not the animation"
                );
            }
        }
    }
}

#[test]
fn the_layered_pass_has_no_ambiguities_in_post_update() {
    use bevy::ecs::schedule::{LogLevel, ScheduleBuildSettings};
    let (mut app, _rig) = app_with(Ik::Layer(1.0));
    app.edit_schedule(PostUpdate, |schedule| {
        schedule.set_build_settings(ScheduleBuildSettings {
            ambiguity_detection: LogLevel::Error,
            ..default()
        });
    });
    // Building a schedule with an ambiguity under `LogLevel::Error` panics.
    for _ in 0..3 {
        app.update();
    }
}
