//! Several effectors on one skeleton, and orientation targets, through the plugin: chains that
//! share joints are solved together; a target can ask for its rotation too.

use std::time::Duration;

use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;

use crate::common::{
    create_app, effector_position, fixed_steps, report, spawn_joints, world_matrix,
};

/// A torso (yaw and lean) with two arms (shoulder pitch and yaw, elbow), each arm's effector
/// reaching down into the torso: 8 joints, two effectors sharing 2 of them.
struct Body {
    joints: Vec<Entity>,
    hands: [Entity; 2],
}

fn spawn_body(world: &mut World, hand_weights: [f32; 2]) -> Body {
    let root = world.spawn(Transform::default()).id();
    let yaw = world.spawn((Joint::new(Vec3::Y), ChildOf(root))).id();
    let lean = world
        .spawn((
            Joint::new(Vec3::X).with_limits(-0.8, 0.8),
            Transform::from_xyz(0.0, 0.2, 0.0),
            ChildOf(yaw),
        ))
        .id();
    let mut joints = vec![yaw, lean];
    let mut hands = [Entity::PLACEHOLDER; 2];
    for (side, x) in [(0, -0.3f32), (1, 0.3)] {
        let shoulder = world
            .spawn((
                Joint::new(Vec3::Z),
                Transform::from_xyz(x, 0.6, 0.0),
                ChildOf(lean),
            ))
            .id();
        let twist = world.spawn((Joint::new(Vec3::Y), ChildOf(shoulder))).id();
        let elbow = world
            .spawn((
                Joint::new(Vec3::Z),
                Transform::from_xyz(x.signum() * 0.45, 0.0, 0.0),
                ChildOf(twist),
            ))
            .id();
        hands[side] = world
            .spawn((
                IkEffector::default()
                    .with_max_joints(5)
                    .with_weight(hand_weights[side]),
                IkSettings::default().with_max_iterations(20),
                Transform::from_xyz(x.signum() * 0.4, 0.0, 0.0),
                ChildOf(elbow),
            ))
            .id();
        joints.extend([shoulder, twist, elbow]);
    }
    Body { joints, hands }
}

/// Poses `joints` at `angles`, reads where `effectors` are, and puts the joints back at 0.
fn effectors_at<const N: usize>(
    world: &mut World,
    joints: &[Entity],
    effectors: [Entity; N],
    angles: &[f32],
) -> [Vec3; N] {
    for (&joint, &angle) in joints.iter().zip(angles) {
        let mut j = world.get_mut::<Joint>(joint).unwrap();
        j.angle = angle;
        let rotation = j.rotation();
        world.get_mut::<Transform>(joint).unwrap().rotation = rotation;
    }
    let positions = effectors.map(|e| effector_position(world, e));
    for &joint in joints {
        world.get_mut::<Joint>(joint).unwrap().angle = 0.0;
        let rest = world.get::<Joint>(joint).unwrap().rest;
        world.get_mut::<Transform>(joint).unwrap().rotation = rest;
    }
    positions
}

/// Where the hands are with the body's joints at `angles` (the joints are left at 0).
fn hands_at(app: &mut App, body: &Body, angles: &[f32]) -> [Vec3; 2] {
    effectors_at(app.world_mut(), &body.joints, body.hands, angles)
}

/// A target entity at each goal for each effector.
fn spawn_targets(world: &mut World, effectors: &[Entity], goals: &[Vec3]) {
    for (&effector, &goal) in effectors.iter().zip(goals) {
        world.spawn((IkTarget::new(effector), Transform::from_translation(goal)));
    }
}

/// The effector converged and is within the plugin's tolerance (1e-3) of `goal`, measured from
/// the `Transform`s.
fn assert_reached(world: &World, effector: Entity, goal: Vec3, context: &str) {
    let r = report(world, effector);
    let measured = effector_position(world, effector).distance(goal);
    assert!(
        r.converged() && measured <= 1.01e-3,
        "{context}: {r:?}, measured {measured}"
    );
}

#[test]
fn two_arms_sharing_a_torso_both_reach_their_targets() {
    let mut converged = 0;
    let cases = 20;
    for case in 0..cases {
        let mut app = create_app(Duration::from_millis(16));
        let body = spawn_body(app.world_mut(), [1.0, 1.0]);
        // Both targets from one pose of the whole body: reachable together, and only with the
        // torso turned and leaning (each arm alone could not get there).
        let t = case as f32;
        let angles = [
            0.9 * (t * 0.7).sin(),
            0.5 * (t * 1.3).cos(),
            0.8 * (t * 0.9).sin(),
            0.6 * (t * 0.4).cos(),
            0.9 + 0.3 * t.sin(),
            -0.7 * (t * 1.1).cos(),
            0.5 * (t * 0.6).sin(),
            -0.9 - 0.2 * t.cos(),
        ];
        let goals = hands_at(&mut app, &body, &angles);
        spawn_targets(app.world_mut(), &body.hands, &goals);
        fixed_steps(&mut app, 40);
        let world = app.world();
        let reports = body.hands.map(|h| report(world, h));
        let errors: Vec<f32> = body
            .hands
            .iter()
            .zip(goals)
            .map(|(h, g)| effector_position(world, *h).distance(g))
            .collect();
        if reports.iter().all(IkReport::converged) {
            converged += 1;
            for (r, e) in reports.iter().zip(&errors) {
                assert!(*e <= 1.01e-3, "case {case}: {r:?}, measured {e}");
                assert!(
                    (r.error - e).abs() < 1e-4,
                    "case {case}: report {r:?} vs {e}"
                );
            }
        }
        // The torso joints are one set of angles: what both hands were solved with.
        let chains: Vec<Vec<Entity>> = body
            .hands
            .iter()
            .map(|h| world.get::<IkChain>(*h).unwrap().joints().to_vec())
            .collect();
        assert_eq!(
            chains[0][..2],
            chains[1][..2],
            "both chains hang on the torso"
        );
        assert!(
            body.hands
                .iter()
                .all(|h| world.get::<IkChain>(*h).unwrap().grouped())
        );
    }
    assert!(converged >= cases * 9 / 10, "{converged}/{cases} converged");
}

#[test]
fn a_heavier_hand_wins_when_both_cannot_be_reached() {
    // Targets far apart on either side, beyond what the arms span together: the torso has to
    // choose. The heavier hand gets closer.
    let mut errors = Vec::new();
    for weights in [[1.0, 1.0], [10.0, 1.0], [1.0, 10.0]] {
        let mut app = create_app(Duration::from_millis(16));
        let body = spawn_body(app.world_mut(), weights);
        let goals = [Vec3::new(-1.6, 0.9, 0.6), Vec3::new(1.6, 0.9, -0.6)];
        spawn_targets(app.world_mut(), &body.hands, &goals);
        fixed_steps(&mut app, 60);
        let world = app.world();
        errors.push(body.hands.map(|h| report(world, h).error));
    }
    let [equal, left, right] = [errors[0], errors[1], errors[2]];
    assert!(
        equal.iter().all(|e| e.is_finite() && *e > 0.05),
        "{errors:?}"
    );
    assert!(left[0] < equal[0] && left[1] > equal[1], "{errors:?}");
    assert!(right[1] < equal[1] && right[0] > equal[0], "{errors:?}");
}

/// A 6-joint arm (yaw, two pitches, a roll, a pitch and a roll at the wrist) and its hand, an
/// effector with a hand frame of its own.
fn six_joint_hand(world: &mut World) -> Entity {
    let root = world.spawn(Transform::default()).id();
    let joints = spawn_joints(
        world,
        root,
        [
            (Vec3::Y, Vec3::ZERO),
            (Vec3::Z, Vec3::new(0.0, 0.3, 0.0)),
            (Vec3::Z, Vec3::new(1.0, 0.0, 0.0)),
            (Vec3::X, Vec3::new(0.4, 0.0, 0.0)),
            (Vec3::Z, Vec3::new(0.4, 0.0, 0.0)),
            (Vec3::X, Vec3::new(0.2, 0.0, 0.0)),
        ],
    );
    world
        .spawn((
            IkEffector::default(),
            // The hand frame: the effector's own rotation, a quarter turn about the bone.
            Transform::from_xyz(0.15, 0.0, 0.0).with_rotation(Quat::from_rotation_x(0.5)),
            ChildOf(joints[5]),
        ))
        .id()
}

#[test]
fn an_orientation_target_turns_the_hand() {
    let mut app = create_app(Duration::from_millis(16));
    let world = app.world_mut();
    let hand = six_joint_hand(world);
    let goal_rotation = Quat::from_euler(EulerRot::YXZ, 0.7, -0.4, 0.9);
    let goal = Vec3::new(1.1, 0.9, -0.6);
    let target = world
        .spawn((
            IkTarget::new(hand).with_rotation(1.0),
            Transform::from_translation(goal).with_rotation(goal_rotation),
        ))
        .id();
    fixed_steps(&mut app, 30);
    let world = app.world();
    let r = report(world, hand);
    let (_, rotation, position) = world_matrix(world, hand).to_scale_rotation_translation();
    let angle = rotation.angle_between(goal_rotation);
    assert!(r.converged(), "{r:?}");
    assert!(position.distance(goal) <= 1.01e-3, "{r:?}");
    assert!(angle <= 1.01e-3, "measured {angle} rad, {r:?}");
    assert!((r.rotation_error - angle).abs() < 1e-4, "{r:?} vs {angle}");

    // Position-only (the default) reaches the same point with the hand any way round.
    let mut app2 = app;
    app2.world_mut()
        .get_mut::<IkTarget>(target)
        .unwrap()
        .rotation_weight = 0.0;
    app2.world_mut()
        .get_mut::<Transform>(target)
        .unwrap()
        .translation = goal + Vec3::new(-0.2, 0.1, 0.1);
    fixed_steps(&mut app2, 10);
    let r = report(app2.world(), hand);
    assert!(r.converged() && r.rotation_error.is_nan(), "{r:?}");
}

#[test]
fn an_angle_tolerance_holds_whatever_the_rotation_weight() {
    // A light rotation weight: without an angle tolerance of its own the goal is met within
    // tolerance / weight (0.02 rad here); with one, within it.
    let goal_rotation = Quat::from_euler(EulerRot::YXZ, 0.7, -0.4, 0.9);
    let goal = Vec3::new(1.1, 0.9, -0.6);
    for angle_tolerance in [None, Some(2e-4)] {
        let mut app = create_app(Duration::from_millis(16));
        let world = app.world_mut();
        let hand = six_joint_hand(world);
        let mut target = IkTarget::new(hand).with_rotation(0.05);
        target.angle_tolerance = angle_tolerance;
        world.spawn((
            target,
            Transform::from_translation(goal).with_rotation(goal_rotation),
        ));
        fixed_steps(&mut app, 40);
        let world = app.world();
        let r = report(world, hand);
        let (_, rotation, _) = world_matrix(world, hand).to_scale_rotation_translation();
        let angle = rotation.angle_between(goal_rotation);
        assert!(r.converged(), "{angle_tolerance:?}: {r:?}");
        let limit = angle_tolerance.unwrap_or(1e-3 / 0.05);
        // `angle_between` of f32 rotations resolves about 1e-3 rad: compare the report's angle
        // (the solver's own, from the relative rotation) with the limit, and the drawn one
        // with the limit plus that resolution.
        assert!(
            r.rotation_error <= limit * 1.001,
            "{angle_tolerance:?}: {r:?}"
        );
        assert!(
            angle <= limit + 1e-3,
            "{angle_tolerance:?}: drawn {angle} rad"
        );
    }
}

#[test]
fn groups_with_bad_goals_warn_and_keep_their_pose() {
    let mut app = create_app(Duration::from_millis(16));
    let body = spawn_body(app.world_mut(), [1.0, 1.0]);
    let world = app.world_mut();
    world.spawn((
        IkTarget::new(body.hands[0]),
        Transform::from_xyz(0.5, 1.0, 0.3),
    ));
    world.spawn((
        IkTarget::new(body.hands[1]).with_rotation(f32::NAN),
        Transform::from_xyz(-0.5, 1.0, 0.3),
    ));
    let before: Vec<f32> = body
        .joints
        .iter()
        .map(|j| app.world().get::<Joint>(*j).unwrap().angle)
        .collect();
    fixed_steps(&mut app, 3);
    let world = app.world();
    for hand in body.hands {
        assert_eq!(report(world, hand).status, IkStatus::Invalid);
        assert!(world.get::<IkChain>(hand).unwrap().problem().is_some());
    }
    let after: Vec<f32> = body
        .joints
        .iter()
        .map(|j| world.get::<Joint>(*j).unwrap().angle)
        .collect();
    assert_eq!(before, after);
}

#[test]
fn an_effector_in_the_middle_of_another_chain_is_solved_with_it() {
    // A 5-joint chain with its tip effector, and a second effector hanging on joint 2: the second
    // chain is a prefix of the first. Targets from one pose of the chain: both can be met only
    // if the shared joints serve both.
    let mut app = create_app(Duration::from_millis(16));
    let world = app.world_mut();
    let root = world.spawn(Transform::default()).id();
    let bone = Vec3::new(0.5, 0.0, 0.0);
    let joints = spawn_joints(
        world,
        root,
        [
            (Vec3::Y, Vec3::ZERO),
            (Vec3::Z, bone),
            (Vec3::X, bone),
            (Vec3::Z, bone),
            (Vec3::Y, bone),
        ],
    );
    let parent = joints[4];
    let settings = IkSettings::default().with_max_iterations(30);
    let tip = world
        .spawn((
            IkEffector::default(),
            settings,
            Transform::from_xyz(0.5, 0.0, 0.0),
            ChildOf(parent),
        ))
        .id();
    let middle = world
        .spawn((
            IkEffector::default(),
            settings,
            Transform::from_xyz(0.0, 0.3, 0.0),
            ChildOf(joints[2]),
        ))
        .id();
    // Where the two effectors are with the joints at these angles.
    let goals = effectors_at(world, &joints, [tip, middle], &[0.6, -0.5, 0.4, 0.9, -0.3]);
    spawn_targets(world, &[tip, middle], &goals);
    fixed_steps(&mut app, 20);
    for (effector, goal) in [tip, middle].into_iter().zip(goals) {
        assert_reached(app.world(), effector, goal, "tip and middle");
    }
}

#[test]
fn many_bodies_are_solved_side_by_side() {
    // Six torsos with two arms each: six groups, solved in parallel, each converging on its own
    // targets.
    let mut app = create_app(Duration::from_millis(16));
    let mut all = Vec::new();
    for b in 0..6 {
        let body = spawn_body(app.world_mut(), [1.0, 1.0]);
        let t = b as f32;
        let angles = [0.4 * t.sin(), 0.3, 0.5, 0.2 * t.cos(), 1.0, -0.6, 0.3, -1.0];
        let goals = hands_at(&mut app, &body, &angles);
        spawn_targets(app.world_mut(), &body.hands, &goals);
        all.push((body, goals));
    }
    fixed_steps(&mut app, 40);
    let world = app.world();
    for (b, (body, goals)) in all.iter().enumerate() {
        for (hand, goal) in body.hands.iter().zip(goals) {
            assert_reached(world, *hand, *goal, &format!("body {b}"));
        }
    }
}

#[test]
fn a_hand_whose_target_is_out_of_reach_reports_it() {
    let mut app = create_app(Duration::from_millis(16));
    // The left hand's weight is 0: it does not pull on the torso at all, but still reports.
    let body = spawn_body(app.world_mut(), [0.0, 1.0]);
    let far = Vec3::new(-12.0, 1.0, 3.0);
    let goals = hands_at(&mut app, &body, &[0.2, 0.1, 0.4, 0.3, 0.9, -0.5, 0.2, -1.0]);
    spawn_targets(app.world_mut(), &body.hands, &[far, goals[1]]);
    fixed_steps(&mut app, 40);
    let world = app.world();
    let [left, right] = body.hands.map(|h| report(world, h));
    assert_eq!(
        left.status,
        IkStatus::Stopped(StopReason::Unreachable),
        "{left:?}"
    );
    assert!(left.error.is_finite() && left.error > 10.0, "{left:?}");
    assert!(right.converged() && right.error <= 1e-3, "{right:?}");
}

#[test]
fn a_plain_arm_is_solved_on_its_own() {
    // No entity on its path branches and no other effector is on it: the group search leaves it
    // to the single-chain solver.
    let mut app = create_app(Duration::from_millis(16));
    let arm = crate::common::spawn_arm(app.world_mut(), Vec3::ZERO, IkSettings::default());
    app.world_mut().spawn((
        IkTarget::new(arm.effector),
        Transform::from_xyz(1.0, 1.0, 0.5),
    ));
    fixed_steps(&mut app, 3);
    let world = app.world();
    assert!(report(world, arm.effector).converged());
    assert!(!world.get::<IkChain>(arm.effector).unwrap().grouped());
}
