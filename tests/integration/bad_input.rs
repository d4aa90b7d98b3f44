//! Bad input never panics: the pose is kept, values stay finite, the report says what happened.

use std::time::Duration;

use bevy::prelude::*;
use bevy_jacobian_ik::ChainProblem;
use bevy_jacobian_ik::prelude::*;

use crate::common::*;

fn app_with_arm(target: Vec3) -> (App, Arm, Entity) {
    let mut app = create_app(Duration::from_millis(16));
    let arm = spawn_arm(app.world_mut(), Vec3::ZERO, IkSettings::default());
    let ball = app
        .world_mut()
        .spawn((
            Transform::from_translation(target),
            IkTarget::new(arm.effector),
        ))
        .id();
    (app, arm, ball)
}

fn assert_finite(world: &World, arm: &Arm) {
    for (i, q) in rotations(world, arm).iter().enumerate() {
        assert!(q.is_finite() && q.is_normalized(), "joint {i} rotation {q}");
    }
}

#[test]
fn a_despawned_target_keeps_the_last_pose() {
    let (mut app, arm, ball) = app_with_arm(Vec3::new(1.0, 1.0, 0.5));
    fixed_steps(&mut app, 5);
    let pose = rotations(app.world(), &arm);
    app.world_mut().despawn(ball);
    fixed_steps(&mut app, 5);
    assert_eq!(rotations(app.world(), &arm), pose);
    assert_eq!(report(app.world(), arm.effector).status, IkStatus::NoTarget);
}

#[test]
fn a_nan_or_infinite_target_keeps_the_last_pose() {
    let (mut app, arm, ball) = app_with_arm(Vec3::new(1.0, 1.0, 0.5));
    fixed_steps(&mut app, 5);
    let pose = rotations(app.world(), &arm);
    for bad in [
        Vec3::NAN,
        Vec3::new(f32::INFINITY, 0.0, 0.0),
        Vec3::splat(1e30),
    ] {
        app.world_mut()
            .get_mut::<Transform>(ball)
            .unwrap()
            .translation = bad;
        fixed_steps(&mut app, 3);
        assert_eq!(rotations(app.world(), &arm), pose, "target {bad}");
        assert_eq!(report(app.world(), arm.effector).status, IkStatus::Invalid);
        let problem = app.world().get::<IkChain>(arm.effector).unwrap().problem();
        assert!(
            matches!(problem, Some(ChainProblem::Solver { .. })),
            "the game can see why: {problem:?}"
        );
    }
    // A good position again: solving resumes.
    app.world_mut()
        .get_mut::<Transform>(ball)
        .unwrap()
        .translation = Vec3::new(0.5, 1.5, -0.5);
    fixed_steps(&mut app, 5);
    assert!(report(app.world(), arm.effector).converged());
    assert_eq!(
        app.world().get::<IkChain>(arm.effector).unwrap().problem(),
        None
    );
}

#[test]
fn a_target_at_the_effector_needs_no_iteration() {
    let (mut app, arm, _ball) = app_with_arm(Vec3::new(2.4, 0.0, 0.0));
    fixed_steps(&mut app, 1);
    let report = report(app.world(), arm.effector);
    assert!(report.converged() && report.iterations == 0, "{report:?}");
    assert_eq!(angles(app.world(), &arm), [0.0; 4]);
}

#[test]
fn an_unreachable_target_stretches_the_arm_toward_it() {
    let target = Vec3::new(3.0, 4.0, 0.0);
    let (mut app, arm, _ball) = app_with_arm(target);
    fixed_steps(&mut app, 20);
    let world = app.world_mut();
    assert_eq!(
        report(world, arm.effector).status,
        IkStatus::Stopped(StopReason::Unreachable)
    );
    let effector = effector_position(world, arm.effector);
    assert!(
        (effector.length() - 2.4).abs() < 2e-3,
        "not stretched: {}",
        effector.length()
    );
    assert!(effector.normalize().dot(target.normalize()) > 0.9999);
    assert_finite(world, &arm);
}

#[test]
fn removing_a_joint_from_the_middle_shortens_the_chain() {
    let (mut app, arm, _ball) = app_with_arm(Vec3::new(1.0, 1.0, 0.5));
    fixed_steps(&mut app, 2);
    app.world_mut().entity_mut(arm.joints[2]).remove::<Joint>();
    fixed_steps(&mut app, 5);
    let world = app.world();
    // Only the wrist is left below the gap.
    assert_eq!(report(world, arm.effector).joints, 1);
    assert_finite(world, &arm);
    // Despawning a middle joint takes the rest of the arm with it; the plugin shrugs.
    app.world_mut().despawn(arm.joints[1]);
    fixed_steps(&mut app, 3);
    assert!(app.world().get_entity(arm.effector).is_err());
}

#[test]
fn an_effector_without_joints_is_reported() {
    let mut app = create_app(Duration::from_millis(16));
    let lonely = app.world_mut().spawn(IkEffector::default()).id();
    app.world_mut()
        .spawn((Transform::from_xyz(1.0, 0.0, 0.0), IkTarget::new(lonely)));
    fixed_steps(&mut app, 3);
    assert_eq!(report(app.world(), lonely).status, IkStatus::Invalid);
}

#[test]
fn a_target_naming_a_non_effector_is_ignored() {
    let mut app = create_app(Duration::from_millis(16));
    let arm = spawn_arm(app.world_mut(), Vec3::ZERO, IkSettings::default());
    let not_an_effector = app.world_mut().spawn(Transform::default()).id();
    app.world_mut().spawn((
        Transform::from_xyz(1.0, 1.0, 0.0),
        IkTarget::new(not_an_effector),
    ));
    app.world_mut().despawn(not_an_effector);
    fixed_steps(&mut app, 3);
    assert_eq!(report(app.world(), arm.effector).status, IkStatus::NoTarget);
}

#[test]
fn a_childof_cycle_is_reported_not_followed() {
    let mut app = create_app(Duration::from_millis(16));
    let arm = spawn_arm(app.world_mut(), Vec3::ZERO, IkSettings::default());
    app.world_mut().spawn((
        Transform::from_xyz(1.0, 1.0, 0.0),
        IkTarget::new(arm.effector),
    ));
    // Close the loop: the root becomes a child of the effector.
    app.world_mut()
        .entity_mut(arm.root)
        .insert(ChildOf(arm.effector));
    let pose = rotations(app.world(), &arm);
    fixed_steps(&mut app, 3);
    let world = app.world();
    assert_eq!(report(world, arm.effector).status, IkStatus::Invalid);
    assert_eq!(rotations(world, &arm), pose);
}

#[test]
fn two_targets_on_one_chain_use_the_lowest_entity() {
    let (mut app, arm, first) = app_with_arm(Vec3::new(1.0, 1.0, 0.5));
    let second = app
        .world_mut()
        .spawn((
            Transform::from_xyz(-1.0, 1.0, 0.5),
            IkTarget::new(arm.effector),
        ))
        .id();
    let used = first.min(second);
    fixed_steps(&mut app, 5);
    let world = app.world_mut();
    let expected = world.get::<Transform>(used).unwrap().translation;
    let chain = world.get::<IkChain>(arm.effector).unwrap();
    assert_eq!(chain.target(), Some(expected));
    assert!(report(world, arm.effector).converged());
}

#[test]
fn a_nan_angle_set_by_hand_keeps_the_last_rotation() {
    let (mut app, arm, _ball) = app_with_arm(Vec3::new(1.0, 1.0, 0.5));
    fixed_steps(&mut app, 3);
    let pose = rotations(app.world(), &arm);
    app.world_mut()
        .get_mut::<Joint>(arm.joints[2])
        .unwrap()
        .angle = f32::NAN;
    fixed_steps(&mut app, 3);
    let world = app.world();
    assert_eq!(report(world, arm.effector).status, IkStatus::Invalid);
    assert_eq!(rotations(world, &arm), pose);
    assert_finite(world, &arm);
}

#[test]
fn a_disabled_chain_follows_hand_set_angles() {
    let (mut app, arm, _ball) = app_with_arm(Vec3::new(1.0, 1.0, 0.5));
    app.world_mut()
        .get_mut::<IkSettings>(arm.effector)
        .unwrap()
        .enabled = false;
    app.world_mut()
        .get_mut::<Joint>(arm.joints[1])
        .unwrap()
        .angle = 0.5;
    fixed_steps(&mut app, 2);
    let world = app.world_mut();
    assert_eq!(report(world, arm.effector).status, IkStatus::Disabled);
    assert_eq!(angles(world, &arm), [0.0, 0.5, 0.0, 0.0]);
    let rotation = world.get::<Transform>(arm.joints[1]).unwrap().rotation;
    assert!(same_rotation(rotation, Quat::from_rotation_z(0.5), 1e-6));
}
