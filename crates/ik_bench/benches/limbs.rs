//! Two-bone limbs against `bevy_skeleton_modifiers`' `TwoBoneIk` (Godot's TwoBoneIK3D ported to
//! Bevy 0.19), side by side in one run: many limbs of 0.3 m + 0.3 m, each reaching for a target
//! that circles 10 cm once a second, the elbow toward a pole, one solve per frame, on one
//! thread.
//!
//! Ours: a ball joint at the shoulder and a hinge at the elbow, `IkTarget::with_pole`, solved in
//! the fixed pass (one fixed step per frame); the time is the plugin's sets
//! (`IkSystems::First` to `IkSystems::Last`). The peer's: the same hierarchy of plain
//! `Transform`s with a `TwoBoneIk` modifier (its pole set), solved in its
//! `SkeletonModifierSystems` in `PostUpdate`; the time is that set. Both apps run
//! single-threaded, with one compute thread. After each frame (after transform propagation) the
//! drawn hand's distance to its target: median and largest.
//!
//! `cargo bench -p ik_bench --bench limbs [-- FRAMES]`

use std::time::{Duration, Instant};

use bevy::app::{ScheduleRunnerPlugin, TaskPoolOptions, TaskPoolPlugin};
use bevy::ecs::schedule::SingleThreadedExecutor;
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy::transform::TransformSystems;
use bevy_jacobian_ik::prelude::*;
use bevy_skeleton_modifiers::{SkeletonModifierSystems, SkeletonModifiersPlugin, TwoBoneIk};
use ik_bench::{median, pretty};

/// The frame, and the fixed step (one a frame).
const FRAME: f32 = 1.0 / 60.0;
/// The bones' lengths.
const BONE: f32 = 0.3;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Solver {
    Ours,
    Peer,
}

/// A target circling its centre, once a second.
#[derive(Component)]
struct Circling {
    centre: Vec3,
    phase: f32,
}

/// A limb's drawn hand and its target, for the accuracy readout.
#[derive(Component)]
struct Hand(Entity);

#[derive(Resource, Default)]
struct Spans {
    started: Option<Instant>,
    solve: Vec<Duration>,
    /// Every measured frame's distances from drawn hands to their targets.
    errors: Vec<f32>,
    measuring: bool,
}

fn start_span(mut spans: ResMut<Spans>) {
    spans.started = Some(Instant::now());
}

fn end_span(mut spans: ResMut<Spans>) {
    if let Some(start) = spans.started.take() {
        spans.solve.push(start.elapsed());
    }
}

fn circle(time: Res<Time>, mut targets: Query<(&Circling, &mut Transform)>) {
    let t = time.elapsed_secs();
    for (circling, mut transform) in &mut targets {
        let a = core::f32::consts::TAU * t + circling.phase;
        transform.translation = circling.centre + 0.1 * Vec3::new(a.cos(), a.sin(), 0.0);
    }
}

fn read_errors(
    mut spans: ResMut<Spans>,
    hands: Query<(&Hand, &GlobalTransform)>,
    globals: Query<&GlobalTransform>,
) {
    if !spans.measuring {
        return;
    }
    for (hand, target) in &hands {
        if let Ok(drawn) = globals.get(hand.0) {
            let error = drawn.translation().distance(target.translation());
            spans.errors.push(error);
        }
    }
}

/// Spawns limb `i` for `solver`: the shoulder at a grid point, the target ahead of it, the pole
/// above.
fn spawn_limb(world: &mut World, solver: Solver, i: usize, side: usize, reachable: bool) {
    let origin = Vec3::new((i % side) as f32, 0.0, (i / side) as f32);
    // Reachable: 0.43 m from the shoulder (the reach is 0.6 m, the circle 0.1 m); or 0.85 m.
    let ahead = Vec3::new(0.3, -0.25, 0.2);
    let centre = origin + if reachable { ahead } else { 2.0 * ahead };
    let pole = world
        .spawn(Transform::from_translation(
            origin + Vec3::new(0.2, 0.4, -0.3),
        ))
        .id();
    let root = world.spawn(Transform::from_translation(origin)).id();
    let (upper, lower, hand) = match solver {
        Solver::Ours => {
            let upper = world
                .spawn((Joint::ball(Vec3::X), Transform::default(), ChildOf(root)))
                .id();
            let lower = world
                .spawn((
                    Joint::new(Vec3::Z),
                    Transform::from_xyz(BONE, 0.0, 0.0),
                    ChildOf(upper),
                ))
                .id();
            let hand = world
                .spawn((
                    IkEffector::default(),
                    Transform::from_xyz(BONE, 0.0, 0.0),
                    ChildOf(lower),
                ))
                .id();
            (upper, lower, hand)
        }
        Solver::Peer => {
            let upper = world.spawn((Transform::default(), ChildOf(root))).id();
            let lower = world
                .spawn((Transform::from_xyz(BONE, 0.0, 0.0), ChildOf(upper)))
                .id();
            let hand = world
                .spawn((Transform::from_xyz(BONE, 0.0, 0.0), ChildOf(lower)))
                .id();
            (upper, lower, hand)
        }
    };
    let target = world
        .spawn((
            Transform::from_translation(centre),
            Circling {
                centre,
                phase: i as f32 * 0.37,
            },
            Hand(hand),
        ))
        .id();
    match solver {
        Solver::Ours => {
            world
                .entity_mut(target)
                .insert(IkTarget::new(hand).with_pole(pole));
        }
        Solver::Peer => {
            let mut ik = TwoBoneIk::new(upper, lower, hand, target);
            ik.pole = Some(pole);
            world.spawn(ik);
        }
    }
}

struct Row {
    limbs: usize,
    per_limb: Duration,
    median_error: f32,
    worst_error: f32,
}

fn measure(solver: Solver, limbs: usize, frames: usize, reachable: bool) -> Row {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins
            .set(TaskPoolPlugin {
                task_pool_options: TaskPoolOptions::with_num_threads(1),
            })
            .set(ScheduleRunnerPlugin::run_once()),
        TransformPlugin,
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f32(
        FRAME,
    )))
    .insert_resource(Time::<Fixed>::from_seconds(f64::from(FRAME)))
    .init_resource::<Spans>()
    .add_systems(Last, read_errors);
    // Each target moves before its solver reads it, in the same frame (for the fixed pass, in
    // the fixed step before the solve: the README's table of lags).
    match solver {
        Solver::Ours => {
            app.add_plugins(IkPlugin::default()).add_systems(
                FixedUpdate,
                (
                    circle.before(IkSystems::First),
                    start_span.after(circle).before(IkSystems::First),
                    end_span.after(IkSystems::Last),
                ),
            );
        }
        Solver::Peer => {
            app.add_plugins(SkeletonModifiersPlugin).add_systems(
                PostUpdate,
                (
                    circle.before(SkeletonModifierSystems),
                    start_span.after(circle).before(SkeletonModifierSystems),
                    end_span
                        .after(SkeletonModifierSystems)
                        .before(TransformSystems::Propagate),
                ),
            );
        }
    }
    app.edit_schedule(FixedUpdate, |s| {
        s.set_executor(SingleThreadedExecutor::new());
    });
    app.edit_schedule(PostUpdate, |s| {
        s.set_executor(SingleThreadedExecutor::new());
    });
    app.finish();
    app.cleanup();
    let side = (limbs as f32).sqrt().ceil() as usize;
    for i in 0..limbs {
        spawn_limb(app.world_mut(), solver, i, side, reachable);
    }
    // The first frames bind and settle; the rest are measured.
    let skip = frames / 5;
    for frame in 0..frames {
        app.world_mut().resource_mut::<Spans>().measuring = frame >= skip;
        app.update();
    }
    let mut spans = app.world_mut().resource_mut::<Spans>();
    let measured = spans.solve.len().min(frames - skip);
    let start = spans.solve.len() - measured;
    let per_frame = median(&mut spans.solve[start..]);
    let errors = &mut spans.errors;
    errors.sort_unstable_by(f32::total_cmp);
    Row {
        limbs,
        per_limb: per_frame / limbs as u32,
        median_error: errors[errors.len() / 2],
        worst_error: errors.last().copied().unwrap_or(f32::NAN),
    }
}

fn main() {
    let frames: usize = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .and_then(|a| a.parse().ok())
        .unwrap_or(300);
    println!(
        "Two-bone limbs (0.3 m + 0.3 m, targets circling 10 cm, a pole), one solve a frame, one thread, {frames} frames (the first fifth not measured): the median frame's solve time per limb, and the drawn hands' distance to their targets over every measured frame."
    );
    println!();
    println!(
        "| limbs | ours, per limb | bevy_skeleton_modifiers TwoBoneIk, per limb | peer / ours | ours: median / worst error | peer: median / worst error |"
    );
    println!("|---|---|---|---|---|---|");
    for limbs in [100, 1_000, 5_000] {
        let ours = measure(Solver::Ours, limbs, frames, true);
        let peer = measure(Solver::Peer, limbs, frames, true);
        let ratio = peer.per_limb.as_secs_f64() / ours.per_limb.as_secs_f64();
        println!(
            "| {} | {} | {} | {ratio:.2} | {:.4} / {:.4} mm | {:.4} / {:.4} mm |",
            ours.limbs,
            pretty(ours.per_limb),
            pretty(peer.per_limb),
            ours.median_error * 1e3,
            ours.worst_error * 1e3,
            peer.median_error * 1e3,
            peer.worst_error * 1e3,
        );
    }
    println!();
    println!(
        "Targets out of reach (0.85 m from the shoulder, the limb 0.6 m): the cost of a limb that stretches toward its target, against one that reaches it, side by side."
    );
    println!();
    println!(
        "| limbs | ours, reachable | ours, out of reach | ratio | TwoBoneIk, reachable | TwoBoneIk, out of reach | ratio |"
    );
    println!("|---|---|---|---|---|---|---|");
    for limbs in [1_000, 5_000] {
        let [ours_in, ours_out, peer_in, peer_out] = [
            (Solver::Ours, true),
            (Solver::Ours, false),
            (Solver::Peer, true),
            (Solver::Peer, false),
        ]
        .map(|(solver, reachable)| measure(solver, limbs, frames, reachable).per_limb);
        let ratio = |a: Duration, b: Duration| b.as_secs_f64() / a.as_secs_f64();
        println!(
            "| {limbs} | {} | {} | {:.2} | {} | {} | {:.2} |",
            pretty(ours_in),
            pretty(ours_out),
            ratio(ours_in, ours_out),
            pretty(peer_in),
            pretty(peer_out),
            ratio(peer_in, peer_out),
        );
    }
}
