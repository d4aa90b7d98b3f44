//! The arm built as entities reaches for targets, matches the solver core, and follows a
//! gameplay entity.

use std::time::Duration;

use bevy::prelude::*;
use bevy_jacobian_ik::jacobian_ik::{Chain, Solver};
use bevy_jacobian_ik::prelude::*;

use crate::common::*;

const ORIGIN: Vec3 = Vec3::new(0.5, 0.0, -0.3);
const TARGET: Vec3 = Vec3::new(1.4, 1.2, 0.5);

fn reach_static_target(settings: IkSettings, max_steps: usize) -> usize {
    let mut app = create_app(Duration::from_millis(16));
    let arm = spawn_arm(app.world_mut(), ORIGIN, settings);
    app.world_mut().spawn((
        Transform::from_translation(TARGET),
        IkTarget::new(arm.effector),
    ));

    // The same solves done directly by the core, on the same chain: the reference.
    let mut chain = Chain::arm(LENGTHS);
    let mut solver = Solver::new(settings.solver);
    for step in 1..=max_steps {
        fixed_steps(&mut app, 1);
        solver
            .solve(&mut chain, TARGET - ORIGIN)
            .expect("finite input");
        let world = app.world_mut();
        let expected: Vec<f32> = chain.joints.iter().map(|j| j.angle).collect();
        assert_eq!(
            angles(world, &arm).to_vec(),
            expected,
            "step {step}: the plugin's joint angles differ from jacobian_ik's"
        );
        for (entity, joint) in arm.joints.iter().zip(&chain.joints) {
            let rotation = world.get::<Transform>(*entity).unwrap().rotation;
            assert!(
                same_rotation(rotation, joint.local_rotation(), 1e-6),
                "step {step}: joint Transform rotation is not rest × rotation(axis, angle)"
            );
        }
        let report = report(world, arm.effector);
        if report.converged() {
            let reached = effector_position(world, arm.effector);
            assert!(
                reached.distance(TARGET) <= settings.tolerance * 1.001,
                "converged, but the Transforms put the effector {} from the target",
                reached.distance(TARGET)
            );
            return step;
        }
        assert_eq!(
            report.status,
            IkStatus::Stopped(StopReason::IterationBudget),
            "step {step}: {report:?}"
        );
    }
    panic!(
        "{:?} did not reach the target in {max_steps} fixed steps",
        settings.method
    );
}

#[test]
fn dls_reaches_a_static_target_within_three_fixed_steps() {
    let steps = reach_static_target(IkSettings::default(), 3);
    println!("DLS (10 iterations per step): converged after {steps} fixed step(s)");
}

#[test]
fn jacobian_transpose_reaches_a_static_target_within_fifty_fixed_steps() {
    let settings = IkSettings::from(Method::JacobianTranspose);
    let steps = reach_static_target(settings, 50);
    println!("JT (10 iterations per step): converged after {steps} fixed steps");
}

#[test]
fn every_method_reaches_a_static_target_through_the_plugin() {
    for method in Method::ALL {
        let settings = IkSettings::from(method);
        let budget = if method == Method::JacobianTranspose {
            50
        } else {
            5
        };
        let steps = reach_static_target(settings, budget);
        println!(
            "{} (10 iterations per step): converged after {steps} fixed step(s)",
            method.name()
        );
    }
}

#[test]
fn an_arm_bent_past_its_limits_recovers_when_they_are_turned_on() {
    // The arm solved without limits into a pose bent backwards, then limits turned on (as in
    // the demo): the joints are brought inside, every joint ends up held at a limit with the
    // target behind, and a restart from a seed pose gets the arm to the target within a few
    // fixed steps of 10 iterations.
    let mut app = create_app(Duration::from_secs_f64(1.0 / 64.0));
    let settings = IkSettings::default()
        .with_max_iterations(10)
        .with_tolerance(1e-3);
    let arm = spawn_arm(app.world_mut(), Vec3::new(0.0, 0.35, 0.0), settings);
    app.world_mut().spawn((
        Transform::from_xyz(1.2, 1.1, 0.5),
        IkTarget::new(arm.effector),
    ));
    let limits = [(-2.0, 2.0), (-0.3, 1.7), (-2.3, 0.4), (-1.6, 1.2)];
    let bent = [2.7468, 1.5137, 1.9585, -0.3486];
    for (k, &entity) in arm.joints.iter().enumerate() {
        let mut joint = app.world_mut().get_mut::<Joint>(entity).unwrap();
        joint.angle = bent[k];
        joint.limits = Some(AngleLimits::new(limits[k].0, limits[k].1));
    }
    let mut steps = 0;
    while report(app.world(), arm.effector).status != IkStatus::Stopped(StopReason::Converged) {
        fixed_steps(&mut app, 1);
        steps += 1;
        assert!(
            steps <= 5,
            "still {:?} after {steps} steps",
            report(app.world(), arm.effector)
        );
    }
    let drawn = effector_position(app.world(), arm.effector);
    assert!(drawn.distance(Vec3::new(1.2, 1.1, 0.5)) <= 1e-3, "{drawn}");
    for (angle, (min, max)) in angles(app.world(), &arm).into_iter().zip(limits) {
        assert!((min..=max).contains(&angle), "{angle} outside {min}..{max}");
    }
    println!("recovered in {steps} fixed steps");
}

#[test]
fn limits_hold_and_frozen_joints_stay_put_in_the_plugin() {
    let mut app = create_app(Duration::from_secs_f64(1.0 / 64.0));
    let arm = spawn_arm(app.world_mut(), Vec3::ZERO, IkSettings::default());
    let limits = [(-0.5, 0.5), (0.0, 1.0), (-1.0, 0.0), (-0.4, 0.4)];
    for (&entity, (min, max)) in arm.joints.iter().zip(limits) {
        let mut joint = app.world_mut().get_mut::<Joint>(entity).unwrap();
        joint.limits = Some(AngleLimits { min, max });
    }
    // The wrist frozen at a bend.
    {
        let mut wrist = app.world_mut().get_mut::<Joint>(arm.joints[3]).unwrap();
        wrist.angle = 0.3;
        wrist.weight = 0.0;
    }
    let target = app
        .world_mut()
        .spawn((
            Transform::from_xyz(1.5, 1.2, -0.4),
            IkTarget::new(arm.effector),
        ))
        .id();
    let mut state = 11;
    for round in 0..40 {
        // Targets all over, most beyond what the limits allow.
        let a = random_angles(&mut state);
        app.world_mut()
            .get_mut::<Transform>(target)
            .unwrap()
            .translation = Vec3::new(a[0], a[1].abs(), a[2]) * 0.8;
        fixed_steps(&mut app, 3);
        let now = angles(app.world(), &arm);
        for (k, (angle, (min, max))) in now.iter().zip(limits).enumerate() {
            assert!(
                (min..=max).contains(angle),
                "round {round}: joint {k} at {angle}"
            );
        }
        assert_eq!(now[3], 0.3, "round {round}: the frozen wrist moved");
    }
}

/// Moves its entity around a horizontal circle about the arm, one radian per second.
#[derive(Component)]
struct Circling {
    centre: Vec3,
    radius: f32,
}

fn circle(time: Res<Time>, mut movers: Query<(&Circling, &mut Transform)>) {
    let t = time.elapsed_secs();
    for (circling, mut transform) in &mut movers {
        transform.translation =
            circling.centre + circling.radius * Vec3::new(t.cos(), 0.3 * (2.0 * t).sin(), t.sin());
    }
}

#[test]
fn a_moving_gameplay_entity_is_followed() {
    let mut app = create_app(Duration::from_secs_f64(1.0 / 64.0));
    app.add_systems(FixedUpdate, circle.in_set(IkSystems::First));
    let arm = spawn_arm(app.world_mut(), Vec3::ZERO, IkSettings::default());
    let ball = app
        .world_mut()
        .spawn((
            Circling {
                centre: Vec3::new(0.0, 1.0, 0.0),
                radius: 1.2,
            },
            Transform::default(),
            IkTarget::new(arm.effector),
        ))
        .id();
    // One second to catch up, then four seconds of tracking.
    for _ in 0..64 {
        app.update();
    }
    let mut worst = 0.0f32;
    for _ in 0..256 {
        app.update();
        let world = app.world_mut();
        let target = world.get::<Transform>(ball).unwrap().translation;
        let error = effector_position(world, arm.effector).distance(target);
        assert!(error.is_finite());
        worst = worst.max(error);
    }
    println!("tracking a target at 1.2 rad/s along its path: worst error {worst:.2e}");
    assert!(
        worst < 2e-3,
        "the effector fell {worst} behind the moving target"
    );
}

#[test]
fn many_chains_solve_independently() {
    let mut app = create_app(Duration::from_millis(16));
    let arms: Vec<(Arm, Vec3)> = (0..64)
        .map(|i| {
            let origin = Vec3::new((i % 8) as f32 * 5.0, 0.0, (i / 8) as f32 * 5.0);
            let arm = spawn_arm(app.world_mut(), origin, IkSettings::default());
            let angle = i as f32 * 0.4;
            let target = origin + Vec3::new(angle.cos(), 0.5 + (i % 5) as f32 * 0.3, angle.sin());
            app.world_mut().spawn((
                Transform::from_translation(target),
                IkTarget::new(arm.effector),
            ));
            (arm, target)
        })
        .collect();
    fixed_steps(&mut app, 10);
    for (i, (arm, target)) in arms.iter().enumerate() {
        let world = app.world_mut();
        assert!(report(world, arm.effector).converged(), "arm {i}");
        let error = effector_position(world, arm.effector).distance(*target);
        assert!(
            error <= 1e-3 * 1.001,
            "arm {i} is {error} from its own target"
        );
    }
}

#[test]
fn a_bone_length_change_is_followed() {
    let mut app = create_app(Duration::from_millis(16));
    let arm = spawn_arm(app.world_mut(), Vec3::ZERO, IkSettings::default());
    let target = Vec3::new(0.9, 1.1, 0.6);
    app.world_mut().spawn((
        Transform::from_translation(target),
        IkTarget::new(arm.effector),
    ));
    fixed_steps(&mut app, 5);
    assert!(report(app.world(), arm.effector).converged());

    // Shorten the forearm (the wrist joint's translation) and lengthen the hand.
    let world = app.world_mut();
    world
        .get_mut::<Transform>(arm.joints[3])
        .unwrap()
        .translation
        .x = 0.5;
    world
        .get_mut::<Transform>(arm.effector)
        .unwrap()
        .translation
        .x = 0.9;
    assert!(effector_position(world, arm.effector).distance(target) > 1e-2);
    fixed_steps(&mut app, 5);
    let world = app.world_mut();
    assert!(report(world, arm.effector).converged());
    let error = effector_position(world, arm.effector).distance(target);
    assert!(
        error <= 1e-3 * 1.001,
        "after the change the effector is {error} away"
    );
    let forearm = world.get::<Transform>(arm.joints[3]).unwrap().translation;
    assert_eq!(
        forearm,
        Vec3::new(0.5, 0.0, 0.0),
        "the solver must not touch translations"
    );
}

#[test]
fn a_scaled_parent_scales_the_arm_and_the_report_is_in_world_units() {
    for scale in [Vec3::splat(2.0), Vec3::new(1.0, 2.0, 1.5)] {
        let mut app = create_app(Duration::from_millis(16));
        let arm = spawn_arm(app.world_mut(), Vec3::ZERO, IkSettings::default());
        app.world_mut()
            .get_mut::<Transform>(arm.root)
            .unwrap()
            .scale = scale;
        let target = Vec3::new(1.5, 2.5, 1.0);
        app.world_mut().spawn((
            Transform::from_translation(target),
            IkTarget::new(arm.effector),
        ));
        fixed_steps(&mut app, 3);
        let world = app.world_mut();
        let report = report(world, arm.effector);
        let distance = effector_position(world, arm.effector).distance(target);
        assert!(
            (report.error - distance).abs() < 1e-4,
            "scale {scale}: the report says {} but the effector is {distance} away",
            report.error
        );
        if scale == Vec3::splat(2.0) {
            assert!(
                report.converged() && distance < 2.0 * 1e-3 * 1.01,
                "{report:?}"
            );
        }
    }
}

#[test]
fn an_arm_that_cannot_get_closer_reports_stalled_every_step() {
    // The base and shoulder held by tight limits, the elbow and wrist frozen: the target is
    // within the bones' reach but not the joints'. Once the first steps have done what they
    // can, the error stays where it is, and the report must say so (`Stalled`), not "still
    // approaching" for ever; the joints stay inside their limits.
    let mut app = create_app(Duration::from_millis(16));
    let settings = IkSettings::default();
    let arm = spawn_arm(app.world_mut(), ORIGIN, settings);
    for (k, &entity) in arm.joints.iter().enumerate() {
        let mut joint = app.world_mut().get_mut::<Joint>(entity).unwrap();
        if k < 2 {
            joint.limits = Some(AngleLimits::new(-0.1, 0.1));
        } else {
            joint.weight = 0.0;
        }
    }
    app.world_mut().spawn((
        Transform::from_translation(TARGET),
        IkTarget::new(arm.effector),
    ));
    fixed_steps(&mut app, 5);
    let mut last = None;
    for step in 0..10 {
        fixed_steps(&mut app, 1);
        let world = app.world();
        let report = report(world, arm.effector);
        assert_eq!(
            report.status,
            IkStatus::Stopped(StopReason::Stalled),
            "step {step}: {report:?}"
        );
        assert!(report.error > settings.tolerance, "{report:?}");
        if let Some(last) = last {
            assert_eq!(report.error, last, "step {step}: the pose moved");
        }
        last = Some(report.error);
        for (k, angle) in angles(world, &arm).into_iter().enumerate().take(2) {
            assert!((-0.1..=0.1).contains(&angle), "joint {k} at {angle}");
        }
    }
}

#[test]
fn a_disabled_chain_reports_the_distance_of_the_pose_it_is_drawn_in() {
    let mut app = create_app(Duration::from_millis(16));
    let arm = spawn_arm(app.world_mut(), ORIGIN, IkSettings::default());
    let target = app
        .world_mut()
        .spawn((
            Transform::from_translation(TARGET),
            IkTarget::new(arm.effector),
        ))
        .id();
    fixed_steps(&mut app, 5);
    assert!(report(app.world(), arm.effector).converged());
    // IK off, the target moves away, a joint is posed by hand: nothing is solved, and the
    // report says how far the drawn hand is.
    app.world_mut()
        .get_mut::<IkSettings>(arm.effector)
        .unwrap()
        .enabled = false;
    app.world_mut()
        .get_mut::<Transform>(target)
        .unwrap()
        .translation = Vec3::new(-1.0, 0.4, 1.0);
    app.world_mut()
        .get_mut::<Joint>(arm.joints[2])
        .unwrap()
        .angle = 0.7;
    fixed_steps(&mut app, 2);
    let report = report(app.world(), arm.effector);
    assert_eq!(report.status, IkStatus::Disabled);
    assert_eq!(report.iterations, 0);
    let drawn = effector_position(app.world(), arm.effector);
    let distance = drawn.distance(Vec3::new(-1.0, 0.4, 1.0));
    assert!(
        distance > 1.0,
        "the hand stayed where IK left it, far from the new target"
    );
    assert!(
        (report.error - distance).abs() < 1e-5,
        "report {} vs drawn {distance}",
        report.error
    );
}
