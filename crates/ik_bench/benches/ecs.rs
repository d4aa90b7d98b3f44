//! Thousands of arms tracking moving targets in a headless Bevy app: time per fixed step of the
//! IK systems, single- and multi-threaded, against `bevy_mod_inverse_kinematics` on the same
//! arms at its tolerance (it stops at 0.0316 m, `distance² < 0.001`, which it cannot change).
//!
//! `cargo bench -p ik_bench --bench ecs [-- STEPS]`

use std::time::{Duration, Instant};

use bevy::app::{
    ScheduleRunnerPlugin, TaskPoolOptions, TaskPoolPlugin, TaskPoolThreadAssignmentPolicy,
};
use bevy::ecs::schedule::{ScheduleLabel, SingleThreadedExecutor};
use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;
use bevy_mod_inverse_kinematics::{IkConstraint, InverseKinematicsPlugin};
use ik_bench::{LENGTHS, Lcg, median, pretty};

/// The peer's fixed tolerance: it stops when `distance² < 0.001`.
const PEER_TOLERANCE: f32 = 0.031_622_78;

#[derive(Component)]
struct Mover {
    centre: Vec3,
    phase: f32,
}

#[derive(Resource, Default)]
struct Clock(f32);

/// Moves every target along its own loop, one fixed step (1/64 s) at a time. Runs outside the
/// timed schedule, and writes `GlobalTransform` too (targets have no parent) so the peer, which
/// reads it, sees the same positions.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
struct MoveTargets;

fn move_targets(
    mut clock: ResMut<Clock>,
    mut targets: Query<(&Mover, &mut Transform, &mut GlobalTransform)>,
) {
    clock.0 += 1.0 / 64.0;
    let t = clock.0;
    for (mover, mut transform, mut global) in &mut targets {
        let a = 0.8 * t + mover.phase;
        transform.translation =
            mover.centre + Vec3::new(1.2 * a.cos(), 0.4 * (2.0 * a).sin(), 1.2 * a.sin());
        *global = GlobalTransform::from(*transform);
    }
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Contender {
    Ours,
    Peer,
}

/// Spawns `n` arms in a grid; each reaches for its own moving target. Returns the effectors and
/// their targets.
fn spawn_arms(world: &mut World, n: usize, contender: Contender) -> Vec<(Entity, Entity)> {
    let mut rng = Lcg(5);
    let side = (n as f32).sqrt().ceil() as usize;
    (0..n)
        .map(|i| {
            let origin = Vec3::new((i % side) as f32 * 6.0, 0.0, (i / side) as f32 * 6.0);
            let root = world.spawn(Transform::from_translation(origin)).id();
            let mut parent = root;
            let offsets = [0.0, 0.0, LENGTHS[0], LENGTHS[1]];
            let axes = [Vec3::Y, Vec3::Z, Vec3::Z, Vec3::Z];
            for (offset, axis) in offsets.iter().zip(axes) {
                let transform = Transform::from_xyz(*offset, 0.0, 0.0);
                parent = match contender {
                    Contender::Ours => world
                        .spawn((Joint::new(axis), transform, ChildOf(parent)))
                        .id(),
                    Contender::Peer => world.spawn((transform, ChildOf(parent))).id(),
                };
            }
            let target = world
                .spawn((
                    Mover {
                        centre: origin + Vec3::new(0.0, 1.2, 0.0),
                        phase: rng.uniform() * 3.0,
                    },
                    Transform::from_translation(origin + Vec3::new(1.2, 1.2, 0.0)),
                ))
                .id();
            let tip = Transform::from_xyz(LENGTHS[2], 0.0, 0.0);
            let effector = match contender {
                Contender::Ours => {
                    let effector = world
                        .spawn((
                            IkEffector::default(),
                            IkSettings::default().with_tolerance(PEER_TOLERANCE),
                            tip,
                            ChildOf(parent),
                        ))
                        .id();
                    world.entity_mut(target).insert(IkTarget::new(effector));
                    effector
                }
                Contender::Peer => world
                    .spawn((
                        tip,
                        ChildOf(parent),
                        IkConstraint {
                            chain_length: 3,
                            iterations: 20,
                            target,
                            pole_target: None,
                            pole_angle: 0.0,
                            enabled: true,
                        },
                    ))
                    .id(),
            };
            (effector, target)
        })
        .collect()
}

/// Task pools with `threads` compute threads. (`TaskPoolOptions::with_num_threads(2)` gives the
/// IO and async-compute pools one thread each first and leaves compute a single one, so on two
/// cores "two threads" would have run the parallel queries on one.) Nothing here uses the IO
/// and async-compute pools, so they get no threads.
fn compute_threads(threads: usize) -> TaskPoolOptions {
    let pool = |n: usize| TaskPoolThreadAssignmentPolicy {
        min_threads: n,
        max_threads: n,
        percent: 0.0,
        on_thread_spawn: None,
        on_thread_destroy: None,
    };
    TaskPoolOptions {
        min_total_threads: threads,
        max_total_threads: threads,
        io: pool(0),
        async_compute: pool(0),
        compute: pool(threads),
    }
}

#[derive(Clone, Copy)]
struct Measurement {
    median: Duration,
    within_tolerance: f64,
}

fn measure(n: usize, contender: Contender, threads: usize, steps: usize) -> Measurement {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins
            .set(TaskPoolPlugin {
                task_pool_options: compute_threads(threads),
            })
            .set(ScheduleRunnerPlugin::run_once()),
        TransformPlugin,
    ))
    .init_resource::<Clock>()
    .add_systems(MoveTargets, move_targets);
    // The schedule that is timed holds only the contender's IK systems.
    let timed = match contender {
        Contender::Ours => {
            app.add_plugins(IkPlugin::default());
            FixedUpdate.intern()
        }
        Contender::Peer => {
            app.add_plugins(InverseKinematicsPlugin);
            Update.intern()
        }
    };
    if threads == 1 {
        app.edit_schedule(timed, |s| {
            s.set_executor(SingleThreadedExecutor::new());
        });
    }
    app.finish();
    app.cleanup();
    let arms = spawn_arms(app.world_mut(), n, contender);
    // Propagate once so every GlobalTransform is right before the peer reads them.
    app.world_mut().run_schedule(PostUpdate);

    let mut times = Vec::with_capacity(steps);
    let mut within = 0usize;
    let mut counted = 0usize;
    for step in 0..steps {
        app.world_mut().run_schedule(MoveTargets);
        let start = Instant::now();
        app.world_mut().run_schedule(timed);
        times.push(start.elapsed());
        // The peer writes GlobalTransforms itself; ours writes Transforms, so propagate.
        app.world_mut().run_schedule(PostUpdate);
        if step >= steps / 4 {
            let world = app.world();
            for &(effector, target) in &arms {
                let e = world
                    .get::<GlobalTransform>(effector)
                    .unwrap()
                    .translation();
                let t = world.get::<GlobalTransform>(target).unwrap().translation();
                counted += 1;
                if e.distance(t) <= PEER_TOLERANCE {
                    within += 1;
                }
            }
        }
    }
    Measurement {
        median: median(&mut times),
        within_tolerance: within as f64 / counted.max(1) as f64,
    }
}

fn main() {
    let steps = ik_bench::count_arg(200);
    println!(
        "\n{steps} fixed steps per row, arms tracking targets on 1.2 m loops at 0.8 rad/s; \
         tolerance {PEER_TOLERANCE} m for both (the peer's fixed one); this machine has {} cores",
        std::thread::available_parallelism().map_or(1, usize::from)
    );
    println!(
        "\n| arms | solver | threads | median per fixed step | arms within tolerance | time vs the peer |\n|---|---|---|---|---|---|"
    );
    for n in [1_000, 10_000] {
        let peer = measure(n, Contender::Peer, 1, steps);
        for (contender, threads, m) in [
            (Contender::Ours, 1, measure(n, Contender::Ours, 1, steps)),
            (Contender::Ours, 2, measure(n, Contender::Ours, 2, steps)),
            (Contender::Peer, 1, peer),
        ] {
            let name = match contender {
                Contender::Ours => "bevy_jacobian_ik (DLS, 10 it/step)",
                Contender::Peer => "bevy_mod_inverse_kinematics 0.12 (20 it)",
            };
            println!(
                "| {n} | {name} | {threads} | {} | {:.1} % | {:.2}× |",
                pretty(m.median),
                100.0 * m.within_tolerance,
                m.median.as_secs_f64() / peer.median.as_secs_f64()
            );
        }
    }
}
