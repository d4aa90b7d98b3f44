//! Entity churn: joints, targets and whole arms spawned and despawned every few steps while the
//! solver runs. Nothing panics, nothing non-finite appears, every problem is warned about once
//! (not every step), and when everything is despawned nothing is left behind.

use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;
use ik_reliability::{Rng, headless_app};

struct ChurnArm {
    root: Entity,
    bones: Vec<Entity>,
    effector: Entity,
}

/// An arm of 1–5 joints with random axes under a root at a random place.
fn spawn_arm(world: &mut World, rng: &mut Rng) -> ChurnArm {
    let origin = Vec3::new(rng.unit() * 20.0, 0.0, rng.unit() * 20.0);
    let root = world.spawn(Transform::from_translation(origin)).id();
    let mut parent = root;
    let mut bones = Vec::new();
    for k in 0..1 + rng.below(5) {
        let axis = Vec3::new(rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5);
        let offset = if k == 0 {
            Vec3::ZERO
        } else {
            Vec3::X * (0.3 + rng.unit())
        };
        parent = world
            .spawn((
                Joint::new(axis),
                Transform::from_translation(offset),
                ChildOf(parent),
            ))
            .id();
        bones.push(parent);
    }
    let effector = world
        .spawn((
            IkEffector::default(),
            Transform::from_xyz(0.5, 0.0, 0.0),
            ChildOf(parent),
        ))
        .id();
    ChurnArm {
        root,
        bones,
        effector,
    }
}

/// A new target for `arm`, somewhere around it.
fn spawn_target_near(arm: &ChurnArm, world: &mut World, rng: &mut Rng) -> Entity {
    let origin = world
        .get::<Transform>(arm.root)
        .map_or(Vec3::ZERO, |t| t.translation);
    let position = origin + Vec3::new(rng.unit() - 0.5, rng.unit(), rng.unit() - 0.5) * 3.0;
    world
        .spawn((
            Transform::from_translation(position),
            IkTarget::new(arm.effector),
        ))
        .id()
}

#[test]
fn churn_never_panics_spams_or_leaves_anything_behind() {
    let _turn = crate::serial();
    let mut app = headless_app();
    app.update();
    let baseline = app.world().entities().count_spawned();
    let mut rng = Rng(7);
    let mut arms: Vec<ChurnArm> = Vec::new();
    let mut targets: Vec<Entity> = Vec::new();
    let mut actions = [0usize; 9];
    let mut warnings = 0;

    for round in 0..400 {
        let world = app.world_mut();
        for _ in 0..1 + rng.below(3) {
            let action = rng.below(9);
            actions[action] += 1;
            match action {
                // A new arm reaching for a new target.
                0 | 1 => {
                    let arm = spawn_arm(world, &mut rng);
                    targets.push(spawn_target_near(&arm, world, &mut rng));
                    arms.push(arm);
                }
                // A whole arm despawned (its targets now name a despawned entity).
                2 if !arms.is_empty() => {
                    let arm = arms.swap_remove(rng.below(arms.len()));
                    world.despawn(arm.root);
                }
                // A joint in the middle despawned with everything below it.
                3 if !arms.is_empty() => {
                    let arm = &arms[rng.below(arms.len())];
                    let bone = arm.bones[rng.below(arm.bones.len())];
                    if let Ok(entity) = world.get_entity_mut(bone) {
                        entity.despawn();
                    }
                }
                // A joint component removed, or put back.
                4 if !arms.is_empty() => {
                    let arm = &arms[rng.below(arms.len())];
                    let bone = arm.bones[rng.below(arm.bones.len())];
                    if let Ok(mut entity) = world.get_entity_mut(bone) {
                        if entity.contains::<Joint>() {
                            entity.remove::<Joint>();
                        } else {
                            entity.insert(Joint::new(Vec3::Z));
                        }
                    }
                }
                // A target despawned.
                5 if !targets.is_empty() => {
                    let target = targets.swap_remove(rng.below(targets.len()));
                    world.despawn(target);
                }
                // A second target for an arm (one warning: two targets, lowest wins).
                6 if !arms.is_empty() => {
                    let arm = &arms[rng.below(arms.len())];
                    targets.push(spawn_target_near(arm, world, &mut rng));
                }
                // A target moved to a NaN position, or back to a good one.
                7 if !targets.is_empty() => {
                    let target = targets[rng.below(targets.len())];
                    let mut transform = world.get_mut::<Transform>(target).expect("live target");
                    transform.translation = if transform.translation.is_finite() {
                        Vec3::NAN
                    } else {
                        Vec3::new(1.0, 1.0, 0.0)
                    };
                }
                // An effector moved under another arm's last bone.
                8 if arms.len() >= 2 => {
                    let a = rng.below(arms.len());
                    let b = (a + 1 + rng.below(arms.len() - 1)) % arms.len();
                    let (effector, parent) =
                        (arms[a].effector, *arms[b].bones.last().expect("bones"));
                    if world.get_entity(effector).is_ok() && world.get_entity(parent).is_ok() {
                        world.entity_mut(effector).insert(ChildOf(parent));
                    }
                }
                _ => {}
            }
        }
        app.update();
        let first = crate::take_warnings();
        // Each warning of the step after a change is about a different problem.
        let mut distinct = first.clone();
        distinct.sort();
        distinct.dedup();
        assert_eq!(
            distinct.len(),
            first.len(),
            "round {round}: repeated {first:#?}"
        );
        warnings += first.len();
        // Nothing changes for four more steps: nothing new to warn about.
        for step in 0..4 {
            app.update();
            let again = crate::take_warnings();
            assert!(
                again.is_empty(),
                "round {round}, quiet step {step}: {again:#?}"
            );
        }
        check(app.world_mut(), round);
    }
    println!(
        "churn actions {actions:?}, {warnings} warnings, {} arms alive",
        arms.len()
    );
    assert!(
        warnings > 0,
        "the churn created problems that deserve a warning"
    );

    // Despawn everything: nothing of the plugin's is left behind.
    let world = app.world_mut();
    for arm in arms.drain(..) {
        world.despawn(arm.root);
    }
    for target in targets.drain(..) {
        if let Ok(entity) = world.get_entity_mut(target) {
            entity.despawn();
        }
    }
    for _ in 0..3 {
        app.update();
    }
    let world = app.world_mut();
    assert_eq!(world.entities().count_spawned(), baseline);
    let leftovers = world
        .query_filtered::<Entity, Or<(With<Joint>, With<IkEffector>, With<IkTarget>, With<IkChain>)>>()
        .iter(world)
        .count();
    assert_eq!(leftovers, 0);
}

/// After a step: every live chain names live joints only, and every joint's rotation is a
/// finite unit quaternion.
fn check(world: &mut World, round: usize) {
    let mut chains = world.query::<(&IkChain, &IkReport)>();
    let named: Vec<Entity> = chains
        .iter(world)
        .flat_map(|(chain, report)| {
            assert!(
                report.status != IkStatus::Stopped(StopReason::Converged)
                    || report.error.is_finite(),
                "round {round}: {report:?}"
            );
            chain.joints().to_vec()
        })
        .collect();
    for joint in named {
        assert!(
            world.get_entity(joint).is_ok(),
            "round {round}: a chain names a despawned {joint}"
        );
    }
    let mut joints = world.query_filtered::<&Transform, With<Joint>>();
    for transform in joints.iter(world) {
        let q = transform.rotation;
        assert!(
            q.is_finite() && (q.length() - 1.0).abs() < 1e-5,
            "round {round}: rotation {q}"
        );
    }
}
