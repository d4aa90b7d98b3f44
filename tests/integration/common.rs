//! Shared set-up: the app, the assignment's arm as entities, stepping helpers.

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_jacobian_ik::prelude::*;

/// Bone lengths of the test arm.
pub const LENGTHS: [f32; 3] = [1.0, 0.8, 0.6];

/// A headless app with the plugin; each `update` advances time by `frame`.
pub fn create_app(frame: Duration) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, IkPlugin::default()))
        .insert_resource(TimeUpdateStrategy::ManualDuration(frame));
    app.finish();
    app.cleanup();
    app
}

/// The entities of one arm.
#[derive(Clone, Copy, Debug)]
pub struct Arm {
    pub root: Entity,
    pub joints: [Entity; 4],
    pub effector: Entity,
}

/// The assignment's 4-DOF arm under a root entity at `origin`: base yaw about +Y, three pitch
/// joints about +Z, bones along +X.
pub fn spawn_arm(world: &mut World, origin: Vec3, settings: IkSettings) -> Arm {
    let root = world.spawn(Transform::from_translation(origin)).id();
    let base = world.spawn((Joint::new(Vec3::Y), ChildOf(root))).id();
    let shoulder = world.spawn((Joint::new(Vec3::Z), ChildOf(base))).id();
    let elbow = world
        .spawn((
            Joint::new(Vec3::Z),
            Transform::from_xyz(LENGTHS[0], 0.0, 0.0),
            ChildOf(shoulder),
        ))
        .id();
    let wrist = world
        .spawn((
            Joint::new(Vec3::Z),
            Transform::from_xyz(LENGTHS[1], 0.0, 0.0),
            ChildOf(elbow),
        ))
        .id();
    let effector = world
        .spawn((
            IkEffector::default(),
            settings,
            Transform::from_xyz(LENGTHS[2], 0.0, 0.0),
            ChildOf(wrist),
        ))
        .id();
    Arm {
        root,
        joints: [base, shoulder, elbow, wrist],
        effector,
    }
}

/// A serial chain of joints under `parent`, each `(axis, offset)` one below the last (its offset
/// from the joint above); returns them top first.
pub fn spawn_joints(
    world: &mut World,
    parent: Entity,
    joints: impl IntoIterator<Item = (Vec3, Vec3)>,
) -> Vec<Entity> {
    let mut above = parent;
    joints
        .into_iter()
        .map(|(axis, offset)| {
            above = world
                .spawn((
                    Joint::new(axis),
                    Transform::from_translation(offset),
                    ChildOf(above),
                ))
                .id();
            above
        })
        .collect()
}

/// Runs the fixed schedule `n` times directly (no frames, no propagation).
pub fn fixed_steps(app: &mut App, n: usize) {
    for _ in 0..n {
        app.world_mut().run_schedule(FixedUpdate);
    }
}

/// An entity's world matrix composed from the `Transform`s of it and its ancestors
/// (independent of the plugin's own bookkeeping and of propagation).
pub fn world_matrix(world: &World, entity: Entity) -> Mat4 {
    let mut affine = bevy::math::Affine3A::IDENTITY;
    let mut node = Some(entity);
    while let Some(current) = node {
        let transform = world
            .get::<Transform>(current)
            .expect("every arm entity has one");
        affine = transform.compute_affine() * affine;
        node = world.get::<ChildOf>(current).map(ChildOf::parent);
    }
    Mat4::from(affine)
}

/// The effector's world position from `Transform`s.
pub fn effector_position(world: &World, entity: Entity) -> Vec3 {
    world_matrix(world, entity).w_axis.truncate()
}

pub fn report(world: &World, effector: Entity) -> IkReport {
    *world
        .get::<IkReport>(effector)
        .expect("effectors carry a report")
}

pub fn angles(world: &World, arm: &Arm) -> [f32; 4] {
    arm.joints
        .map(|j| world.get::<Joint>(j).expect("joint").angle)
}

pub fn rotations(world: &World, arm: &Arm) -> [Quat; 4] {
    arm.joints
        .map(|j| world.get::<Transform>(j).expect("joint").rotation)
}

/// Whether two unit quaternions are the same rotation to within `tolerance` per component
/// (`q` and `−q` are the same rotation). Unlike `angle_between`, it has no `acos` to amplify
/// rounding near zero.
pub fn same_rotation(a: Quat, b: Quat, tolerance: f32) -> bool {
    (a - b).length() < tolerance || (a + b).length() < tolerance
}

/// The angle between two rotations, computed with `atan2` (stable for small angles, unlike
/// `Quat::angle_between`'s `acos`).
pub fn rotation_angle(a: Quat, b: Quat) -> f32 {
    let d = a.inverse() * b;
    2.0 * d.xyz().length().atan2(d.w.abs())
}

/// Deterministic pseudo-random joint angles in `[-π, π)` (a 64-bit LCG; plenty for test poses).
pub fn random_angles(state: &mut u64) -> [f32; 4] {
    core::array::from_fn(|_| {
        *state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((*state >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * std::f32::consts::TAU
    })
}

/// A transform's bits, for comparing poses exactly (`-0.0` and `0.0` differ, as they would on
/// screen after a sign-sensitive operation).
pub fn bits(t: &Transform) -> [u32; 10] {
    let [a, b, c] = t.translation.to_array().map(f32::to_bits);
    let [d, e, f, g] = t.rotation.to_array().map(f32::to_bits);
    let [h, i, j] = t.scale.to_array().map(f32::to_bits);
    [a, b, c, d, e, f, g, h, i, j]
}
