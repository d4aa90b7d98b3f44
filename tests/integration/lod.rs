//! The IK's level of detail ([`IkLevelOfDetail`]): a budget of layered chains a frame, ranked by
//! the distance to a focus, the priority and the wait; the chains left out drawn with their
//! last turn and reported as [`IkStatus::Skipped`].

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_jacobian_ik::prelude::*;

use crate::common::bits;

/// Limbs layered over no animation (their bones are the rest pose), `distances` along +X from
/// the focus at the origin; each target circles 5 cm in front of its limb, at its own phase.
struct Crowd {
    app: App,
    hands: Vec<Entity>,
    elbows: Vec<Entity>,
}

#[derive(Component)]
struct Circling(Vec3, f32);

fn circle(time: Res<Time>, mut targets: Query<(&Circling, &mut Transform)>) {
    let t = time.elapsed_secs();
    for (Circling(centre, phase), mut transform) in &mut targets {
        let a = 3.0 * t + phase;
        transform.translation = *centre + 0.05 * Vec3::new(0.0, a.cos(), a.sin());
    }
}

fn crowd(distances: &[f32]) -> Crowd {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, IkPlugin::default()))
        .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f32(
            1.0 / 60.0,
        )))
        .add_systems(Update, circle);
    app.finish();
    app.cleanup();
    let world = app.world_mut();
    let focus = world.spawn(Transform::default()).id();
    world.insert_resource(IkLevelOfDetail::new(1).with_focus(focus));
    let (mut hands, mut elbows) = (Vec::new(), Vec::new());
    for (k, &distance) in distances.iter().enumerate() {
        let root = world.spawn(Transform::from_xyz(distance, 0.0, 0.0)).id();
        let shoulder = world
            .spawn((Transform::default(), ChildOf(root), Joint::ball(Vec3::Y)))
            .id();
        let elbow = world
            .spawn((
                Transform::from_xyz(0.0, 0.3, 0.0).with_rotation(Quat::from_rotation_x(0.5)),
                ChildOf(shoulder),
                Joint::new(Vec3::X).with_limits(0.0, 2.6),
            ))
            .id();
        let hand = world
            .spawn((
                Transform::from_xyz(0.0, 0.3, 0.0),
                ChildOf(elbow),
                IkEffector::default(),
                IkLayer::new(1.0),
                IkSettings::default().with_tolerance(1e-4),
            ))
            .id();
        let centre = Vec3::new(distance, 0.35, 0.25);
        world.spawn((
            Transform::from_translation(centre),
            IkTarget::new(hand),
            Circling(centre, k as f32),
        ));
        hands.push(hand);
        elbows.push(elbow);
    }
    Crowd { app, hands, elbows }
}

/// Runs `frames` frames; how many frames each chain was solved in (not skipped), after the
/// first 20.
fn solves(crowd: &mut Crowd, frames: usize) -> Vec<usize> {
    let mut solved = vec![0; crowd.hands.len()];
    for frame in 0..frames {
        crowd.app.update();
        for (k, &hand) in crowd.hands.iter().enumerate() {
            let report = crowd.app.world().get::<IkReport>(hand).unwrap();
            if frame >= 20 && report.status != IkStatus::Skipped {
                solved[k] += 1;
            }
        }
    }
    solved
}

#[test]
fn nearer_chains_are_solved_more_often_and_every_chain_takes_its_turn() {
    let mut crowd = crowd(&[1.0, 2.0, 4.0, 8.0]);
    let solved = solves(&mut crowd, 260);
    // One chain a frame, 240 frames counted, the nearer more often (measured: 120, 60, 30,
    // 30: whole frames of waiting make the two far ones' turns every eighth frame).
    assert_eq!(solved.iter().sum::<usize>(), 240, "{solved:?}");
    assert!(solved.windows(2).all(|w| w[0] >= w[1]), "{solved:?}");
    assert!(solved[0] > solved[1] && solved[1] > solved[2], "{solved:?}");
    assert!(
        solved[3] >= 16,
        "the farthest still takes turns: {solved:?}"
    );
}

#[test]
fn a_priority_ranks_a_far_chain_with_the_near_ones() {
    let mut crowd = crowd(&[1.0, 1.0, 8.0]);
    let far = crowd.hands[2];
    crowd
        .app
        .world_mut()
        .entity_mut(far)
        .insert(IkPriority(8.0));
    let solved = solves(&mut crowd, 260);
    assert_eq!(solved.iter().sum::<usize>(), 240, "{solved:?}");
    // Priority 8 at distance 8 ranks as priority 1 at distance 1: a third each.
    for &count in &solved {
        assert!((75..=85).contains(&count), "{solved:?}");
    }
}

#[test]
fn a_skipped_chain_keeps_its_turn_reports_its_drawn_error_and_a_lifted_budget_solves_all() {
    let mut crowd = crowd(&[1.0, 3.0]);
    solves(&mut crowd, 30);
    // Find a frame where the far chain is skipped; its elbow is drawn as the last solve left it.
    let (far, elbow) = (crowd.hands[1], crowd.elbows[1]);
    let mut checked = 0;
    for _ in 0..30 {
        let before = *crowd.app.world().get::<Transform>(elbow).unwrap();
        crowd.app.update();
        let world = crowd.app.world();
        let report = *world.get::<IkReport>(far).unwrap();
        if report.status != IkStatus::Skipped {
            continue;
        }
        let after = world.get::<Transform>(elbow).unwrap();
        assert_eq!(bits(&before), bits(after), "the kept turn, to the bit");
        let chain = world.get::<IkChain>(far).unwrap();
        let drawn = world.get::<GlobalTransform>(far).unwrap().translation();
        let off = drawn.distance(chain.target().unwrap());
        assert!(
            (report.error - off).abs() < 1e-6,
            "{report:?} against {off}"
        );
        assert!(report.error > 1e-4, "the target moved on: {report:?}");
        assert_eq!(report.iterations, 0);
        checked += 1;
    }
    assert!(checked >= 10, "{checked}");
    // Without a budget every chain is solved every frame.
    crowd.app.world_mut().remove_resource::<IkLevelOfDetail>();
    let solved = solves(&mut crowd, 40);
    assert_eq!(solved, [20, 20]);
    // A budget of as many chains as there are: the same.
    crowd.app.insert_resource(IkLevelOfDetail::new(2));
    assert_eq!(solves(&mut crowd, 40), [20, 20]);
}
