//! Thousands of arms tracking moving targets in a headless Bevy app: time per fixed step of the
//! IK systems, single- and multi-threaded, against `bevy_mod_inverse_kinematics` on the same
//! arms at its tolerance (it stops at 0.0316 m, `distance² < 0.001`, which it cannot change).
//!
//! `cargo bench -p ik_bench --bench ecs [-- STEPS [THREADS [ARMS]]]`: THREADS a comma-separated
//! list of compute-thread counts (by default `1,2`), ARMS one of arm counts (by default
//! `1,10,1000,10000,100000`). With `IK_PHASES` set, each row also prints (on stderr) the median
//! time of the plugin's `Solve`, `SolveShared` and `Writeback` sets; `IK_MIN_CHUNK=N` sets
//! `IkExecution::min_chunk`. The rows are measured in `IK_ROUNDS` rounds (3 by default), every
//! row of every size once a round, each in a process of its own; the table gives each row's
//! median over the rounds, and the goals' ratios with their spread over the rounds (each
//! round's rows compared with each other).

use std::time::{Duration, Instant};

use bevy::app::{
    ScheduleRunnerPlugin, TaskPoolOptions, TaskPoolPlugin, TaskPoolThreadAssignmentPolicy,
};
use bevy::ecs::schedule::{ScheduleLabel, SingleThreadedExecutor};
use bevy::prelude::*;
use bevy_jacobian_ik::IkExecution;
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

/// When the bench runs with `IK_PHASES` set: the time at the start of each of the plugin's
/// system sets, in the timed schedule, for a table of where a step's time goes.
#[derive(Resource, Default)]
struct Phases {
    stamps: Vec<(usize, Instant)>,
    spans: Vec<Vec<Duration>>,
}

fn stamp<const K: usize>(mut phases: ResMut<Phases>) {
    phases.stamps.push((K, Instant::now()));
}

/// What a row of ours runs.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Variant {
    /// The defaults: batching on.
    Batched,
    /// `IkExecution::batching` off.
    Alone,
    /// Batching on, the arms in three sizes in turn (bones ×1, ×0.9, ×1.15): neighbouring chains
    /// differ in shape, as in a crowd of several rigs.
    ThreeSizes,
}

impl Variant {
    const ALL: [Self; 3] = [Self::Batched, Self::Alone, Self::ThreeSizes];

    fn name(self) -> &'static str {
        match self {
            Self::Batched => "batched",
            Self::Alone => "alone",
            Self::ThreeSizes => "three-sizes",
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Contender {
    Ours,
    Peer,
}

/// Spawns `n` arms in a grid; each reaches for its own moving target. Returns the effectors and
/// their targets.
fn spawn_arms(
    world: &mut World,
    n: usize,
    contender: Contender,
    variant: Variant,
) -> Vec<(Entity, Entity)> {
    let mut rng = Lcg(5);
    let side = (n as f32).sqrt().ceil() as usize;
    (0..n)
        .map(|i| {
            let origin = Vec3::new((i % side) as f32 * 6.0, 0.0, (i / side) as f32 * 6.0);
            let root = world.spawn(Transform::from_translation(origin)).id();
            let mut parent = root;
            let scale = match variant {
                Variant::ThreeSizes => [1.0, 0.9, 1.15][i % 3],
                Variant::Batched | Variant::Alone => 1.0,
            };
            let offsets = [0.0, 0.0, LENGTHS[0] * scale, LENGTHS[1] * scale];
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
            let tip = Transform::from_xyz(LENGTHS[2] * scale, 0.0, 0.0);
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

/// Task pools with `threads` compute threads, for a process pinned to `threads` cores (see
/// [`row`]): one thread means one core. The thread that runs the schedule helps run the tasks
/// it starts, beside them. (A pool of one thread runs Bevy's parallel queries on the calling
/// thread alone.) Nothing here uses the IO and async-compute pools, so they get no threads.
/// (Bevy's pools are global, made once per process: each row is measured in a process of its
/// own.)
fn pools(threads: usize) -> TaskPoolOptions {
    let pool = |n: usize| TaskPoolThreadAssignmentPolicy {
        min_threads: n,
        max_threads: n,
        percent: 0.0,
        on_thread_spawn: None,
        on_thread_destroy: None,
    };
    let compute = threads.max(1);
    TaskPoolOptions {
        min_total_threads: compute,
        max_total_threads: compute,
        io: pool(0),
        async_compute: pool(0),
        compute: pool(compute),
    }
}

#[derive(Clone, Copy)]
struct Measurement {
    median: Duration,
    within_tolerance: f64,
}

fn measure(
    n: usize,
    contender: Contender,
    threads: usize,
    variant: Variant,
    steps: usize,
) -> Measurement {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins
            .set(TaskPoolPlugin {
                task_pool_options: pools(threads),
            })
            .set(ScheduleRunnerPlugin::run_once()),
        TransformPlugin,
    ))
    .init_resource::<Clock>()
    .add_systems(MoveTargets, move_targets);
    // The schedule that is timed holds only the contender's IK systems.
    let timed = match contender {
        Contender::Ours => {
            app.add_plugins(IkPlugin::default())
                .insert_resource(IkExecution {
                    batching: variant != Variant::Alone,
                    min_chunk: std::env::var("IK_MIN_CHUNK")
                        .ok()
                        .and_then(|n| n.parse().ok())
                        .unwrap_or(IkExecution::default().min_chunk),
                });
            if std::env::var_os("IK_PHASES").is_some() {
                app.init_resource::<Phases>().add_systems(
                    FixedUpdate,
                    (
                        stamp::<0>.in_set(IkSystems::First),
                        stamp::<1>
                            .after(IkSystems::Solve)
                            .before(IkSystems::SolveShared),
                        stamp::<2>
                            .after(IkSystems::SolveShared)
                            .before(IkSystems::Writeback),
                        stamp::<3>.in_set(IkSystems::Last),
                    ),
                );
            }
            FixedUpdate.intern()
        }
        Contender::Peer => {
            app.add_plugins(InverseKinematicsPlugin);
            Update.intern()
        }
    };
    // The systems of either run one after the other (ours are chained): the threads are for
    // the work inside them.
    {
        app.edit_schedule(timed, |s| {
            s.set_executor(SingleThreadedExecutor::new());
        });
    }
    app.finish();
    app.cleanup();
    let arms = spawn_arms(app.world_mut(), n, contender, variant);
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
        if let Some(mut phases) = app.world_mut().get_resource_mut::<Phases>() {
            let stamps = std::mem::take(&mut phases.stamps);
            phases
                .spans
                .resize(stamps.len().saturating_sub(1), Vec::new());
            for (k, pair) in stamps.windows(2).enumerate() {
                phases.spans[k].push(pair[1].1 - pair[0].1);
            }
        }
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
    if let Some(mut phases) = app.world_mut().remove_resource::<Phases>() {
        let names = ["prepare", "solve", "write back"];
        for (name, spans) in names.iter().zip(&mut phases.spans) {
            eprintln!("{n} arms, {name}: {}", pretty(median(spans)));
        }
    }
    Measurement {
        median: median(&mut times),
        within_tolerance: within as f64 / counted.max(1) as f64,
    }
}

/// The `k`-th argument (cargo's `--bench` skipped) as a comma-separated list of counts
/// (`1,2,4,8,16`), or `default`.
fn list_arg(k: usize, default: &[usize]) -> Vec<usize> {
    std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .nth(k)
        .map_or_else(
            || default.to_vec(),
            |list| {
                list.split(',')
                    .map(|n| n.trim().parse().expect("a comma-separated list of counts"))
                    .collect()
            },
        )
}

/// One row, measured in this process: `row CONTENDER THREADS ARMS STEPS VARIANT` (VARIANT
/// `batched`, `alone` or `three-sizes`); prints the median in nanoseconds and the share within
/// tolerance.
fn child(args: &[String]) {
    let contender = if args[0] == "ours" {
        Contender::Ours
    } else {
        Contender::Peer
    };
    let [threads, n, steps] = [1, 2, 3].map(|i| args[i].parse::<usize>().expect("a count"));
    let variant = Variant::ALL
        .into_iter()
        .find(|v| v.name() == args[4])
        .expect("batched, alone or three-sizes");
    // The first measurement in a process runs slower (see BENCHMARKS.md): a short one first.
    measure(n.min(1_000), contender, threads, variant, 20);
    let m = measure(n, contender, threads, variant, steps);
    println!("{} {}", m.median.as_nanos(), m.within_tolerance);
}

/// Measures a row in a process of its own (the task pools are per process), pinned to the
/// first `threads` cores with `taskset` (util-linux).
fn row(
    contender: Contender,
    threads: usize,
    n: usize,
    steps: usize,
    variant: Variant,
) -> Measurement {
    let name = match contender {
        Contender::Ours => "ours",
        Contender::Peer => "peer",
    };
    let output = std::process::Command::new("taskset")
        .args(["-c", &format!("0-{}", threads - 1)])
        .arg(std::env::current_exe().expect("this program"))
        .args(["row", name])
        .args([threads, n, steps].map(|c| c.to_string()))
        .arg(variant.name())
        .output()
        .expect("the row's process runs");
    let text = String::from_utf8_lossy(&output.stdout);
    let mut fields = text.split_whitespace();
    let (Some(median), Some(within)) = (fields.next(), fields.next()) else {
        panic!(
            "the row's process printed {text:?} ({})",
            String::from_utf8_lossy(&output.stderr)
        );
    };
    Measurement {
        median: Duration::from_nanos(median.parse().expect("nanoseconds")),
        within_tolerance: within.parse().expect("a share"),
    }
}

/// How many rounds the table runs (`IK_ROUNDS`, 3 by default).
fn rounds() -> usize {
    std::env::var("IK_ROUNDS")
        .ok()
        .and_then(|n| n.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or(3)
}

/// A row of the table: what it measures, and its measurement in each round.
struct Row {
    name: &'static str,
    contender: Contender,
    threads: usize,
    variant: Variant,
    rounds: Vec<Measurement>,
}

impl Row {
    fn new(name: &'static str, contender: Contender, threads: usize, variant: Variant) -> Self {
        Self {
            name,
            contender,
            threads,
            variant,
            rounds: Vec::new(),
        }
    }

    /// The median over the rounds of each round's median step.
    fn median(&self) -> Duration {
        median(&mut self.rounds.iter().map(|m| m.median).collect::<Vec<_>>())
    }

    /// The fastest and the slowest round.
    fn spread(&self) -> (Duration, Duration) {
        let steps = self.rounds.iter().map(|m| m.median);
        (
            steps.clone().min().unwrap_or_default(),
            steps.max().unwrap_or_default(),
        )
    }
}

/// The rows of one size, not yet measured.
fn rows_of_size(threads: &[usize]) -> Vec<Row> {
    let mut rows: Vec<Row> = threads
        .iter()
        .map(|&t| {
            Row::new(
                "bevy_jacobian_ik (DLS, 10 it/step)",
                Contender::Ours,
                t,
                Variant::Batched,
            )
        })
        .collect();
    rows.push(Row::new(
        "bevy_jacobian_ik, lanes off",
        Contender::Ours,
        1,
        Variant::Alone,
    ));
    rows.push(Row::new(
        "bevy_jacobian_ik, arms of three sizes",
        Contender::Ours,
        1,
        Variant::ThreeSizes,
    ));
    rows.push(Row::new(
        "bevy_mod_inverse_kinematics 0.12 (20 it)",
        Contender::Peer,
        1,
        Variant::Batched,
    ));
    rows
}

/// The peer's row among one size's rows.
fn peer_row(rows: &[Row]) -> Option<&Row> {
    rows.iter().find(|r| r.contender == Contender::Peer)
}

/// The ratio `a / b` of the two rows' medians, with its lowest and highest in a round (`a` and
/// `b` measured in the same round), as "ratio (per round lowest–highest)".
fn paired_ratio(a: &Row, b: &Row) -> String {
    let mut ratios: Vec<f64> = a
        .rounds
        .iter()
        .zip(&b.rounds)
        .map(|(a, b)| a.median.as_secs_f64() / b.median.as_secs_f64())
        .collect();
    ratios.sort_by(f64::total_cmp);
    let ratio = a.median().as_secs_f64() / b.median().as_secs_f64();
    format!(
        "{ratio:.2}× (per round {:.2}–{:.2}×)",
        ratios[0],
        ratios[ratios.len() - 1]
    )
}

/// The speed goals BENCHMARKS.md reports, from the table's medians, where the table has the
/// rows they need.
fn print_goals(sizes: &[(usize, Vec<Row>)]) {
    let rows = |n: usize| {
        sizes
            .iter()
            .find(|(s, _)| *s == n)
            .map(|(_, rows)| rows.as_slice())
    };
    let ours = |n: usize, threads: usize| {
        rows(n)?.iter().find(|r| {
            r.contender == Contender::Ours && r.variant == Variant::Batched && r.threads == threads
        })
    };
    let peer = |n: usize| peer_row(rows(n)?);
    println!("\nFrom the medians above:");
    if let (Some(small), Some(large)) = (ours(1_000, 1), ours(10_000, 1)) {
        println!(
            "- the 10,000-arm step is {} the 1,000-arm step on one thread (goal: at most 10.5×)",
            paired_ratio(large, small)
        );
    }
    if let (Some(ours), Some(peer)) = (ours(10_000, 1), peer(10_000)) {
        println!(
            "- at 10,000 arms on one thread the peer takes {} as long as ours (goal: at least 3×)",
            paired_ratio(peer, ours)
        );
    }
    if let (Some(one), Some(two)) = (ours(10_000, 1), ours(10_000, 2)) {
        println!(
            "- at 10,000 arms one thread takes {} as long as two (goal: at least 1.6×)",
            paired_ratio(one, two)
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(at) = args.iter().position(|a| a == "row") {
        return child(&args[at + 1..]);
    }
    let steps = ik_bench::count_arg(200);
    let threads = list_arg(1, &[1, 2]);
    let sizes = list_arg(2, &[1, 10, 1_000, 10_000, 100_000]);
    let rounds = rounds();
    println!(
        "\n{steps} fixed steps per row, arms tracking targets on 1.2 m loops at 0.8 rad/s; \
         tolerance {PEER_TOLERANCE} m for both (the peer's fixed one); this machine has {} cores; \
         {rounds} rounds, each row once a round",
        std::thread::available_parallelism().map_or(1, usize::from)
    );
    println!(
        "\n| arms | solver | threads | median per fixed step | fastest–slowest round | per arm | arms within tolerance | time vs the peer |\n|---|---|---|---|---|---|---|---|"
    );
    // Round after round, every row of every size once: each round's rows see the machine as
    // the others did in the same minutes, and a slow minute costs one round, not one row.
    let mut measured: Vec<(usize, Vec<Row>)> =
        sizes.iter().map(|&n| (n, rows_of_size(&threads))).collect();
    for _ in 0..rounds {
        for (n, rows) in &mut measured {
            for r in rows {
                let m = row(r.contender, r.threads, *n, steps, r.variant);
                r.rounds.push(m);
            }
        }
    }
    for (n, rows) in &measured {
        let n = *n;
        let peer = peer_row(rows).map_or(Duration::MAX, Row::median);
        for r in rows {
            let (fastest, slowest) = r.spread();
            let within = r
                .rounds
                .iter()
                .map(|m| m.within_tolerance)
                .fold(f64::INFINITY, f64::min);
            println!(
                "| {n} | {} | {} | {} | {}–{} | {} | {:.1} % | {:.2}× |",
                r.name,
                r.threads,
                pretty(r.median()),
                pretty(fastest),
                pretty(slowest),
                pretty(r.median() / n as u32),
                100.0 * within,
                r.median().as_secs_f64() / peer.as_secs_f64()
            );
        }
    }
    print_goals(&measured);
}
