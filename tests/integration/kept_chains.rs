//! A chain that nothing touched is kept between steps instead of being rebuilt from the
//! hierarchy. Every kind of edit a game can make between steps must still reach the solver: each
//! test converges an arm, makes one edit, and checks the pose measured from the `Transform`s
//! (not the plugin's own view).

use std::time::Duration;

use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;

use crate::common::{Arm, create_app, effector_position, fixed_steps, report, spawn_arm};

const TOLERANCE: f32 = 1e-3;

/// An arm converged on `target` (after a few steps in which it is kept).
fn converged_arm(target: Vec3) -> (App, Arm, Entity) {
    let mut app = create_app(Duration::from_millis(16));
    let settings = IkSettings::default().with_tolerance(TOLERANCE);
    let arm = spawn_arm(app.world_mut(), Vec3::ZERO, settings);
    let goal = app
        .world_mut()
        .spawn((
            Transform::from_translation(target),
            IkTarget::new(arm.effector),
        ))
        .id();
    fixed_steps(&mut app, 6);
    assert_reached(&app, &arm, target, "before the edit");
    (app, arm, goal)
}

fn assert_reached(app: &App, arm: &Arm, target: Vec3, when: &str) {
    let world = app.world();
    let error = effector_position(world, arm.effector).distance(target);
    assert!(
        error <= TOLERANCE * 1.001,
        "{when}: the effector is {error} from the target ({:?})",
        report(world, arm.effector)
    );
}

#[test]
fn an_angle_set_by_hand_is_solved_from() {
    let target = Vec3::new(0.9, 1.1, 0.6);
    let (mut app, arm, _) = converged_arm(target);
    // Bend the elbow by hand: the arm no longer reaches, and the solver must start from there
    // (a chain that kept its own copy of the angles would think it still reached).
    app.world_mut()
        .get_mut::<Joint>(arm.joints[2])
        .unwrap()
        .angle += 1.0;
    fixed_steps(&mut app, 1);
    let iterations = report(app.world(), arm.effector).iterations;
    assert!(iterations > 0, "the hand-set angle was not seen");
    fixed_steps(&mut app, 4);
    assert_reached(&app, &arm, target, "after the angle was set");
}

#[test]
fn a_joint_frozen_later_stays_put() {
    let (mut app, arm, goal) = converged_arm(Vec3::new(0.9, 1.1, 0.6));
    let base = app.world().get::<Joint>(arm.joints[0]).unwrap().angle;
    app.world_mut()
        .get_mut::<Joint>(arm.joints[0])
        .unwrap()
        .weight = 0.0;
    // A target the arm can reach without turning its base.
    let direction = Quat::from_rotation_y(base) * Vec3::X;
    let target = direction * 1.2 + Vec3::Y * 0.8;
    app.world_mut()
        .get_mut::<Transform>(goal)
        .unwrap()
        .translation = target;
    fixed_steps(&mut app, 8);
    let after = app.world().get::<Joint>(arm.joints[0]).unwrap().angle;
    assert_eq!(after, base, "the frozen base turned");
    assert_reached(&app, &arm, target, "with the base frozen");
}

#[test]
fn a_moved_effector_is_placed_anew() {
    let target = Vec3::new(0.9, 1.1, 0.6);
    let (mut app, arm, _) = converged_arm(target);
    // A longer hand: the same angles now overshoot.
    app.world_mut()
        .get_mut::<Transform>(arm.effector)
        .unwrap()
        .translation
        .x = 0.9;
    fixed_steps(&mut app, 6);
    assert_reached(&app, &arm, target, "after the hand grew");
}

#[test]
fn a_moved_root_moves_the_goal_into_the_arm_frame() {
    let target = Vec3::new(0.9, 1.1, 0.6);
    let (mut app, arm, _) = converged_arm(target);
    app.world_mut()
        .get_mut::<Transform>(arm.root)
        .unwrap()
        .translation = Vec3::new(0.3, -0.2, 0.1);
    fixed_steps(&mut app, 6);
    assert_reached(&app, &arm, target, "after the root moved");
}

#[test]
fn a_root_hung_under_a_moving_entity_and_taken_off_again_is_followed() {
    let target = Vec3::new(0.9, 1.1, 0.6);
    let (mut app, arm, _) = converged_arm(target);
    // The root gets a parent, neither a joint nor an effector: the chain is placed through it.
    let carrier = app
        .world_mut()
        .spawn(Transform::from_xyz(0.2, -0.1, 0.1))
        .id();
    app.world_mut()
        .entity_mut(arm.root)
        .insert(ChildOf(carrier));
    fixed_steps(&mut app, 6);
    assert_reached(
        &app,
        &arm,
        target,
        "after the root was hung under another entity",
    );
    // The parent moves; the root's own `Transform` does not.
    app.world_mut()
        .get_mut::<Transform>(carrier)
        .unwrap()
        .translation = Vec3::new(-0.2, 0.1, 0.2);
    fixed_steps(&mut app, 6);
    assert_reached(&app, &arm, target, "after the root's parent moved");
    // Taken off again: the root alone places the chain.
    app.world_mut().entity_mut(arm.root).remove::<ChildOf>();
    fixed_steps(&mut app, 6);
    assert_reached(
        &app,
        &arm,
        target,
        "after the root was taken off its parent",
    );
}

#[test]
fn a_reparented_effector_gets_a_shorter_chain() {
    let (mut app, arm, goal) = converged_arm(Vec3::new(0.9, 1.1, 0.6));
    assert_eq!(report(app.world(), arm.effector).joints, 4);
    // Hang the effector on the elbow: three joints left.
    app.world_mut()
        .entity_mut(arm.effector)
        .insert(ChildOf(arm.joints[2]));
    let target = Vec3::new(0.8, 1.0, 0.4);
    app.world_mut()
        .get_mut::<Transform>(goal)
        .unwrap()
        .translation = target;
    fixed_steps(&mut app, 8);
    assert_eq!(report(app.world(), arm.effector).joints, 3);
    assert_reached(&app, &arm, target, "on the shorter chain");
}

#[test]
fn a_joint_inserted_again_with_other_limits_is_held_by_them() {
    let target = Vec3::new(0.9, 1.1, 0.6);
    let (mut app, arm, goal) = converged_arm(target);
    // Replace the shoulder's joint: limited to a narrow band around 0.2 rad.
    let shoulder = *app.world().get::<Joint>(arm.joints[1]).unwrap();
    app.world_mut()
        .entity_mut(arm.joints[1])
        .insert(shoulder.with_angle(0.2).with_limits(0.1, 0.3));
    let moved = Vec3::new(-0.6, 1.3, 0.5);
    app.world_mut()
        .get_mut::<Transform>(goal)
        .unwrap()
        .translation = moved;
    for _ in 0..10 {
        fixed_steps(&mut app, 1);
        let angle = app.world().get::<Joint>(arm.joints[1]).unwrap().angle;
        assert!(
            (0.1..=0.3).contains(&angle),
            "the shoulder left its new limits: {angle}"
        );
    }
}

#[test]
fn a_lengthened_bone_alone_is_seen() {
    let target = Vec3::new(0.9, 1.1, 0.6);
    let (mut app, arm, _) = converged_arm(target);
    // Only a joint's translation: the effector's own `Transform` is untouched.
    app.world_mut()
        .get_mut::<Transform>(arm.joints[3])
        .unwrap()
        .translation
        .x = 0.5;
    fixed_steps(&mut app, 6);
    assert_reached(&app, &arm, target, "after the forearm shrank");
    // What the chain reports it can reach follows the bone.
    let reach = app.world().get::<IkChain>(arm.effector).unwrap().reach();
    let lengths = crate::common::LENGTHS;
    let expected = lengths[0] + 0.5 + lengths[2];
    assert!((reach - expected).abs() < 1e-6, "{reach} vs {expected}");
}

#[test]
fn an_effector_added_on_a_joint_joins_the_chain_through_it() {
    let (mut app, arm, _) = converged_arm(Vec3::new(0.9, 1.1, 0.6));
    assert!(!app.world().get::<IkChain>(arm.effector).unwrap().grouped());
    // The elbow itself becomes an effector with a target of its own: the arm's chain passes
    // through it, so the two must now be solved together.
    let elbow = arm.joints[2];
    app.world_mut()
        .entity_mut(elbow)
        .insert(IkEffector::default());
    let at = effector_position(app.world(), elbow);
    app.world_mut()
        .spawn((Transform::from_translation(at), IkTarget::new(elbow)));
    fixed_steps(&mut app, 2);
    assert!(
        app.world().get::<IkChain>(arm.effector).unwrap().grouped(),
        "the arm's chain did not notice the effector on its path"
    );
}

#[test]
fn a_target_still_within_tolerance_costs_no_solve_and_is_reported_as_measured() {
    let target = Vec3::new(0.9, 1.1, 0.6);
    let (mut app, arm, goal) = converged_arm(target);
    let angles = crate::common::angles(app.world(), &arm);
    // Move the target by less than the tolerance: still converged, nothing moves, and the
    // report is the distance measured from the `Transform`s.
    let nudged = target + Vec3::new(0.4, -0.3, 0.2) * TOLERANCE;
    app.world_mut()
        .get_mut::<Transform>(goal)
        .unwrap()
        .translation = nudged;
    for step in 0..3 {
        fixed_steps(&mut app, 1);
        let world = app.world();
        let report = report(world, arm.effector);
        let measured = effector_position(world, arm.effector).distance(nudged);
        assert_eq!(
            report.status,
            IkStatus::Stopped(StopReason::Converged),
            "step {step}"
        );
        assert_eq!(report.iterations, 0, "step {step}");
        assert!(
            (report.error - measured).abs() <= 1e-6,
            "step {step}: report {} but measured {measured}",
            report.error
        );
        assert_eq!(crate::common::angles(world, &arm), angles, "step {step}");
    }
    // Farther than the tolerance: solved again.
    let moved = target + Vec3::new(0.0, 0.0, 5.0 * TOLERANCE);
    app.world_mut()
        .get_mut::<Transform>(goal)
        .unwrap()
        .translation = moved;
    fixed_steps(&mut app, 1);
    assert!(report(app.world(), arm.effector).iterations > 0);
    assert_reached(&app, &arm, moved, "after the target moved on");
}

#[test]
fn a_target_just_out_of_reach_but_next_to_the_effector_is_converged() {
    // A target beyond the reach but within tolerance of the stretched effector is Converged
    // (the effector is on it), never Unreachable; a kept chain says the same as a solve.
    let reach = crate::common::LENGTHS.iter().sum::<f32>();
    let mut checked = 0;
    for direction in [
        Vec3::X,
        Vec3::new(0.6, 0.8, 0.0),
        Vec3::new(-0.3, 0.4, 0.866),
    ] {
        let direction = direction.normalize();
        let (mut app, arm, goal) = converged_arm(Vec3::new(0.9, 1.1, 0.6));
        app.world_mut()
            .get_mut::<Transform>(goal)
            .unwrap()
            .translation = direction * 10.0;
        fixed_steps(&mut app, 20);
        assert_eq!(
            report(app.world(), arm.effector).status,
            IkStatus::Stopped(StopReason::Unreachable)
        );
        let effector = effector_position(app.world(), arm.effector);
        let beyond = effector.normalize() * (reach + 0.05 * TOLERANCE);
        if beyond.distance(effector) > 0.9 * TOLERANCE {
            continue; // not stretched closely enough for this case to say anything
        }
        checked += 1;
        app.world_mut()
            .get_mut::<Transform>(goal)
            .unwrap()
            .translation = beyond;
        fixed_steps(&mut app, 1);
        let after = report(app.world(), arm.effector);
        assert!(after.error <= TOLERANCE, "{after:?}");
        assert_eq!(
            after.status,
            IkStatus::Stopped(StopReason::Converged),
            "a target {} beyond the reach, {} from the effector",
            beyond.length() - reach,
            beyond.distance(effector)
        );
    }
    assert!(checked > 0, "no case was stretched close enough to test");
}

#[test]
fn a_target_pointed_at_another_effector_is_followed_by_that_one() {
    let target = Vec3::new(0.9, 1.1, 0.6);
    let (mut app, first, goal) = converged_arm(target);
    let settings = IkSettings::default().with_tolerance(TOLERANCE);
    let second = spawn_arm(app.world_mut(), Vec3::new(0.5, 0.0, 0.0), settings);
    fixed_steps(&mut app, 3);
    assert_eq!(
        report(app.world(), second.effector).status,
        IkStatus::NoTarget
    );
    // Point the existing target at the second arm (a change of `IkTarget`, not a new one).
    app.world_mut().get_mut::<IkTarget>(goal).unwrap().effector = second.effector;
    fixed_steps(&mut app, 8);
    assert_eq!(
        report(app.world(), first.effector).status,
        IkStatus::NoTarget
    );
    assert_reached(&app, &second, target, "the second arm");
}

#[test]
fn a_target_component_removed_from_its_entity_stops_the_chain() {
    let (mut app, arm, goal) = converged_arm(Vec3::new(0.9, 1.1, 0.6));
    // The entity stays (and moves on), but it is no longer a target.
    app.world_mut().entity_mut(goal).remove::<IkTarget>();
    app.world_mut()
        .get_mut::<Transform>(goal)
        .unwrap()
        .translation = Vec3::new(-1.0, 0.5, 0.5);
    let angles = crate::common::angles(app.world(), &arm);
    fixed_steps(&mut app, 3);
    assert_eq!(report(app.world(), arm.effector).status, IkStatus::NoTarget);
    assert_eq!(
        crate::common::angles(app.world(), &arm),
        angles,
        "the arm followed"
    );
}

/// A joint translation to set in the fixed step, after the plugin has looked at the joints and
/// before it writes them back.
#[derive(Resource, Default)]
struct EditInStep(Option<(Entity, f32)>);

fn edit_in_step(mut edit: ResMut<EditInStep>, mut transforms: Query<&mut Transform>) {
    if let Some((joint, x)) = edit.0.take()
        && let Ok(mut transform) = transforms.get_mut(joint)
    {
        transform.translation.x = x;
    }
}

#[test]
fn a_bone_lengthened_between_the_look_and_the_write_back_is_seen() {
    let target = Vec3::new(0.9, 1.1, 0.6);
    let (mut app, arm, goal) = converged_arm(target);
    app.init_resource::<EditInStep>().add_systems(
        FixedUpdate,
        edit_in_step
            .after(IkSystems::Solve)
            .before(IkSystems::Writeback),
    );
    // In one step: the target moves, so the write-back turns the wrist and writes its
    // `Transform` after the edit (its tick then is the plugin's own).
    let moved = Vec3::new(0.7, 1.2, 0.8);
    app.world_mut()
        .get_mut::<Transform>(goal)
        .unwrap()
        .translation = moved;
    app.world_mut().resource_mut::<EditInStep>().0 = Some((arm.joints[3], 0.5));
    let before = *app.world().get::<Transform>(arm.joints[3]).unwrap();
    fixed_steps(&mut app, 1);
    let after = *app.world().get::<Transform>(arm.joints[3]).unwrap();
    assert_eq!(after.translation.x, 0.5, "the edit did not happen");
    assert_ne!(
        after.rotation, before.rotation,
        "the write-back did not turn the wrist in the edit's step"
    );
    fixed_steps(&mut app, 6);
    assert_reached(&app, &arm, moved, "after the forearm shrank mid-step");
    let reach = app.world().get::<IkChain>(arm.effector).unwrap().reach();
    let lengths = crate::common::LENGTHS;
    let expected = lengths[0] + 0.5 + lengths[2];
    assert!((reach - expected).abs() < 1e-6, "{reach} vs {expected}");
}

/// A joint's rest rotation to set in the fixed step, after the plugin has solved and before it
/// writes the joints back.
#[derive(Resource, Default)]
struct TurnRestInStep(Option<(Entity, Quat)>);

fn turn_rest_in_step(mut edit: ResMut<TurnRestInStep>, mut joints: Query<&mut Joint>) {
    if let Some((entity, rest)) = edit.0.take()
        && let Ok(mut joint) = joints.get_mut(entity)
    {
        joint.rest = rest;
    }
}

#[test]
fn a_joint_turned_at_rest_between_the_solve_and_the_write_back_is_drawn_turned() {
    let target = Vec3::new(0.9, 1.1, 0.6);
    let (mut app, arm, goal) = converged_arm(target);
    app.init_resource::<TurnRestInStep>().add_systems(
        FixedUpdate,
        turn_rest_in_step
            .after(IkSystems::SolveShared)
            .before(IkSystems::Writeback),
    );
    // In one step: the target moves, so the solve works out the elbow's new rotation, and then
    // the elbow's rest turns before the write-back draws it.
    app.world_mut()
        .get_mut::<Transform>(goal)
        .unwrap()
        .translation = Vec3::new(0.7, 1.2, 0.8);
    let rest = Quat::from_rotation_x(0.4);
    app.world_mut().resource_mut::<TurnRestInStep>().0 = Some((arm.joints[2], rest));
    let before = app.world().get::<Joint>(arm.joints[2]).unwrap().angle;
    fixed_steps(&mut app, 1);
    let joint = *app.world().get::<Joint>(arm.joints[2]).unwrap();
    assert_eq!(joint.rest, rest, "the edit did not happen");
    assert_ne!(
        joint.angle, before,
        "the solve did not turn the elbow in the edit's step"
    );
    let rotation = joint.rotation();
    let drawn = app
        .world()
        .get::<Transform>(arm.joints[2])
        .unwrap()
        .rotation;
    assert_eq!(
        drawn,
        rotation / rotation.length_squared().sqrt(),
        "the elbow is drawn without its new rest"
    );
}
