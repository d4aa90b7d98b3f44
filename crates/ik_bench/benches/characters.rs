//! Crowds of walking humanoids with IK layered over their animation: both hands, both feet
//! and the head of every character reach for moving targets (five chains each: a ball joint
//! and a hinge per limb, a ball neck and a nodding head). Per rendered frame, the time of
//! Bevy's animation systems (`AnimationSystems`, the walk clip sampled into 21 bones per
//! character) and of the IK's layered pass (`IkSystems::Layered`), measured side by side in
//! the same frames.
//!
//! The characters are `character_model`'s skeleton and walk clip, built in code (no file, no
//! mesh: neither system reads either). The schedule runs on one thread, so that the two spans
//! do not overlap; inside each span the systems' parallel queries use the compute pool.
//!
//! After the timings, the drawn motion over the same frames (after transform propagation, read
//! in `Last`, outside the timed spans): pops, frames on target, reports against the drawing and
//! the fastest IK joint turn, as MOTION.md measures them.
//!
//! Then the limbs alone (the four ball-and-hinge chains, no head) solved by ours and by
//! `bevy_skeleton_modifiers`' `TwoBoneIk` (Godot's TwoBoneIK3D ported to Bevy 0.19, running in
//! its `SkeletonModifierSystems` after the animation), side by side over the same walk.
//!
//! `cargo bench -p ik_bench --bench characters [-- FRAMES [THREADS [TABLES]]]` (`TABLES` 1: the
//! first table only; 0: that table without its run with the lanes off, for a profiler).

use std::collections::HashMap;
use std::time::{Duration, Instant};

use bevy::animation::animation_curves::AnimatableCurve;
use bevy::animation::{
    AnimatedBy, AnimationClip, AnimationPlayer, AnimationTargetId, animated_field,
    graph::{AnimationGraph, AnimationGraphHandle},
};
use bevy::app::{AnimationSystems, ScheduleRunnerPlugin, TaskPoolOptions, TaskPoolPlugin};
use bevy::ecs::schedule::SingleThreadedExecutor;
use bevy::math::curve::UnevenSampleAutoCurve;
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_jacobian_ik::IkExecution;
use bevy_jacobian_ik::prelude::*;
use bevy_skeleton_modifiers::{SkeletonModifierSystems, SkeletonModifiersPlugin, TwoBoneIk};
use character_model::{BONES, Clip, index, rest_locals};
use ik_bench::{median, pretty};

/// The humanoid's walk as a Bevy clip: the file's keys for every bone, linearly interpolated
/// (spherically for rotations), as the glTF loader would make them.
fn walk_clip(names: &[Name]) -> AnimationClip {
    let clip = Clip::Walk;
    let times = clip.key_times();
    let poses: Vec<_> = times.iter().map(|&t| clip.local_pose(t)).collect();
    let mut animation = AnimationClip::default();
    for (i, bone) in BONES.iter().enumerate() {
        let id = AnimationTargetId::from_names(path(i, names).iter());
        let rotations = times.iter().zip(&poses).map(|(t, p)| (*t, p[i].1));
        let curve = UnevenSampleAutoCurve::new(rotations).expect("increasing key times");
        animation.add_curve_to_target(
            id,
            AnimatableCurve::new(animated_field!(Transform::rotation), curve),
        );
        if bone.parent.is_none() {
            let translations = times.iter().zip(&poses).map(|(t, p)| (*t, p[i].0));
            let curve = UnevenSampleAutoCurve::new(translations).expect("increasing key times");
            animation.add_curve_to_target(
                id,
                AnimatableCurve::new(animated_field!(Transform::translation), curve),
            );
        }
    }
    animation
}

/// The names from the root bone down to bone `i`.
fn path(i: usize, names: &[Name]) -> Vec<Name> {
    let mut chain = vec![names[i].clone()];
    let mut at = i;
    while let Some(parent) = BONES[at].parent {
        chain.push(names[parent].clone());
        at = parent;
    }
    chain.reverse();
    chain
}

/// Who solves the characters' chains.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Solver {
    /// Ours: the four limbs and the head.
    Ours,
    /// Ours, the four limbs and the head, one chain at a time (`IkExecution::batching` off: no
    /// SIMD lanes).
    OursAlone,
    /// Ours: the four limbs only.
    OursLimbs,
    /// The peer's `TwoBoneIk`: the four limbs only.
    Peer,
}

/// A limb the peer solves, for the motion readout: its two joints, its tip and its target.
#[derive(Component)]
struct PeerLimb {
    joints: [Entity; 2],
    tip: Entity,
    target: Entity,
}

/// Moves a target round a small loop about its centre, relative to the character's root.
#[derive(Component)]
struct Mover {
    centre: Vec3,
    phase: f32,
}

fn move_targets(time: Res<Time>, mut targets: Query<(&Mover, &mut Transform)>) {
    let t = time.elapsed_secs();
    for (mover, mut transform) in &mut targets {
        let a = 2.0 * t + mover.phase;
        transform.translation = mover.centre + Vec3::new(0.04 * a.cos(), 0.04 * a.sin(), 0.0);
    }
}

/// The chains' tolerance (metres; the characters are unscaled, so world and chain space agree).
const TOLERANCE: f32 = 1e-3;

/// The drawn motion of every chain over the measured frames: a pop is an IK joint turning more
/// than 0.3 rad in a frame while its target moved less than 1 cm.
#[derive(Resource, Default)]
struct MotionReadout {
    measuring: bool,
    rotations: HashMap<Entity, Quat>,
    targets: HashMap<Entity, Vec3>,
    pops: usize,
    chain_frames: usize,
    on_target: usize,
    misreported: usize,
    fastest: f32,
    /// Every measured chain-frame's distance from the drawn effector to its target.
    errors: Vec<f32>,
}

/// The peer's limbs' drawn motion, as [`read_motion`] reads ours (the peer has no report).
fn read_peer_motion(
    mut readout: ResMut<MotionReadout>,
    limbs: Query<&PeerLimb>,
    globals: Query<&GlobalTransform>,
    joints: Query<&Transform>,
) {
    let readout = &mut *readout;
    for limb in &limbs {
        let (Ok(drawn), Ok(target)) = (globals.get(limb.tip), globals.get(limb.target)) else {
            continue;
        };
        let target = target.translation();
        let moved = (readout.targets.insert(limb.tip, target))
            .map_or(f32::INFINITY, |was| was.distance(target));
        let mut turned = 0.0f32;
        for &joint in &limb.joints {
            if let Ok(transform) = joints.get(joint)
                && let Some(was) = readout.rotations.insert(joint, transform.rotation)
            {
                turned = turned.max(was.angle_between(transform.rotation));
            }
        }
        if !readout.measuring {
            continue;
        }
        let off = drawn.translation().distance(target);
        readout.errors.push(off);
        readout.chain_frames += 1;
        readout.on_target += usize::from(off <= TOLERANCE * 1.001);
        if moved < 0.01 {
            readout.fastest = readout.fastest.max(turned);
            readout.pops += usize::from(turned > 0.3);
        }
    }
}

fn read_motion(
    mut readout: ResMut<MotionReadout>,
    effectors: Query<(Entity, &IkChain, &IkReport, &GlobalTransform)>,
    joints: Query<&Transform>,
) {
    let readout = &mut *readout;
    for (effector, chain, report, drawn) in &effectors {
        let Some(target) = chain.target() else {
            continue;
        };
        let moved = (readout.targets.insert(effector, target))
            .map_or(f32::INFINITY, |was| was.distance(target));
        let mut turned = 0.0f32;
        for &joint in chain.joints() {
            let Ok(transform) = joints.get(joint) else {
                continue;
            };
            if let Some(was) = readout.rotations.insert(joint, transform.rotation) {
                turned = turned.max(was.angle_between(transform.rotation));
            }
        }
        if !readout.measuring {
            continue;
        }
        let off = drawn.translation().distance(target);
        readout.errors.push(off);
        let on = off <= TOLERANCE * 1.001;
        readout.chain_frames += 1;
        readout.on_target += usize::from(on);
        // Within 10 µm of the tolerance either answer is rounding (the crowd stands up to 64 m
        // from the origin, where an f32 position holds about 4 µm).
        let clear = (off - TOLERANCE).abs() > 1e-5;
        readout.misreported += usize::from(if report.status == IkStatus::Skipped {
            // Left out by the level of detail: its error is the drawing's (worked out in the
            // chain's space and scaled, up to 64 m from the origin: a few ulps apart).
            (report.error - off).abs() > 5e-5
        } else {
            clear && report.converged() != on
        });
        if moved < 0.01 {
            readout.fastest = readout.fastest.max(turned);
            readout.pops += usize::from(turned > 0.3);
        }
    }
}

/// When each span of the frame began and how long the spans took.
#[derive(Resource, Default)]
struct Spans {
    started: Option<Instant>,
    animation: Vec<Duration>,
    ik: Vec<Duration>,
}

fn start_span(mut spans: ResMut<Spans>) {
    spans.started = Some(Instant::now());
}

fn end_animation(mut spans: ResMut<Spans>) {
    let now = Instant::now();
    if let Some(start) = spans.started.replace(now) {
        spans.animation.push(now - start);
    }
}

fn end_ik(mut spans: ResMut<Spans>) {
    if let Some(start) = spans.started.take() {
        spans.ik.push(start.elapsed());
    }
}

/// Spawns one character at `origin`: its bones, its player playing `graph`'s walk, its five
/// chains and their targets. The world rotation of every bone at rest, to turn model-space
/// axes and offsets into bone frames.
fn spawn_character(
    world: &mut World,
    origin: Vec3,
    names: &[Name],
    graph: &(
        Handle<AnimationGraph>,
        bevy::animation::graph::AnimationNodeIndex,
    ),
    phase: f32,
    solver: Solver,
) {
    let locals = rest_locals();
    let mut player = AnimationPlayer::default();
    // Each character a little further into its walk, as a crowd is.
    player.play(graph.1).repeat().seek_to(phase);
    let root = world
        .spawn((
            Transform::from_translation(origin),
            player,
            AnimationGraphHandle(graph.0.clone()),
        ))
        .id();
    let mut bones = Vec::with_capacity(BONES.len());
    let mut rest_world = Vec::with_capacity(BONES.len());
    for (i, bone) in BONES.iter().enumerate() {
        let parent = bone.parent.map_or(root, |p| bones[p]);
        let rotation = bone.parent.map_or(Quat::IDENTITY, |p| rest_world[p]) * locals[i].1;
        rest_world.push(rotation);
        let id = AnimationTargetId::from_names(path(i, names).iter());
        bones.push(
            world
                .spawn((
                    names[i].clone(),
                    Transform::from_translation(locals[i].0).with_rotation(locals[i].1),
                    ChildOf(parent),
                    id,
                    AnimatedBy(root),
                ))
                .id(),
        );
    }
    // A hinge about a model-space axis, converted into the bone's frame.
    let hinge = |bone: usize, axis: Vec3, min: f32, max: f32| {
        Joint::new(rest_world[bone].inverse() * axis).with_limits(min, max)
    };
    let ball = Joint::ball(Vec3::Y).with_swing(2.0);
    let limbs = [
        (
            index::UPPER_ARM_L,
            index::LOWER_ARM_L,
            Vec3::Y,
            (-2.6, 0.0),
            index::HAND_L,
        ),
        (
            index::UPPER_ARM_R,
            index::LOWER_ARM_R,
            Vec3::Y,
            (0.0, 2.6),
            index::HAND_R,
        ),
        (
            index::UPPER_LEG_L,
            index::LOWER_LEG_L,
            Vec3::X,
            (0.0, 2.6),
            index::FOOT_L,
        ),
        (
            index::UPPER_LEG_R,
            index::LOWER_LEG_R,
            Vec3::X,
            (0.0, 2.6),
            index::FOOT_R,
        ),
    ];
    let settings = IkSettings::default()
        .with_tolerance(1e-3)
        .with_max_iterations(30);
    let reach = |world: &mut World, effector: Entity, joints: u32, centre: Vec3, k: f32| {
        world.entity_mut(effector).insert((
            IkEffector::default().with_max_joints(joints),
            IkLayer::new(1.0),
            settings,
        ));
        world.spawn((
            Transform::from_translation(origin + centre),
            IkTarget::new(effector),
            Mover {
                centre: origin + centre,
                phase: phase + k,
            },
        ));
    };
    for (k, (upper, lower, axis, (min, max), tip)) in limbs.into_iter().enumerate() {
        // Hands a little forward and down of where they hang; feet lifted a little, forward.
        let rest = BONES[tip].head;
        let centre = if tip == index::HAND_L || tip == index::HAND_R {
            rest * Vec3::new(0.7, 1.0, 1.0) + Vec3::new(0.0, -0.1, 0.25)
        } else {
            rest + Vec3::new(0.0, 0.08, 0.1)
        };
        if solver == Solver::Peer {
            let target = world
                .spawn((
                    Transform::from_translation(origin + centre),
                    Mover {
                        centre: origin + centre,
                        phase: phase + k as f32,
                    },
                ))
                .id();
            // Its bend plane from a pole that moves with the body, where ours keeps the
            // animated bend on its own: ahead of the knee, behind and outside the elbow.
            let (carrier, point) = if tip == index::HAND_L || tip == index::HAND_R {
                (index::CHEST, BONES[lower].head + Vec3::new(0.0, -0.1, -0.5))
            } else {
                (index::HIPS, BONES[lower].head + Vec3::new(0.0, 0.0, 0.5))
            };
            let local = rest_world[carrier].inverse() * (point - BONES[carrier].head);
            let pole = world
                .spawn((Transform::from_translation(local), ChildOf(bones[carrier])))
                .id();
            let mut ik = TwoBoneIk::new(bones[upper], bones[lower], bones[tip], target);
            ik.pole = Some(pole);
            world.spawn((
                ik,
                PeerLimb {
                    joints: [bones[upper], bones[lower]],
                    tip: bones[tip],
                    target,
                },
            ));
            continue;
        }
        world.entity_mut(bones[upper]).insert(ball);
        world
            .entity_mut(bones[lower])
            .insert(hinge(lower, axis, min, max));
        reach(world, bones[tip], 2, centre, k as f32);
    }
    if !matches!(solver, Solver::Ours | Solver::OursAlone) {
        return;
    }
    // The head: the neck a ball in a cone, the head nodding; the effector a point 30 cm in
    // front of the face, its target moving in front of the character at that distance from
    // the neck, where the gaze point can be.
    world
        .entity_mut(bones[index::NECK])
        .insert(Joint::ball(Vec3::Y).with_swing(0.8));
    world
        .entity_mut(bones[index::HEAD])
        .insert(hinge(index::HEAD, Vec3::X, -0.6, 0.6));
    let ahead = Vec3::new(0.0, 0.05, 0.3);
    let gaze = world
        .spawn((
            Transform::from_translation(rest_world[index::HEAD].inverse() * ahead),
            ChildOf(bones[index::HEAD]),
        ))
        .id();
    let neck = BONES[index::NECK].head;
    let rest_gaze = BONES[index::HEAD].head + ahead;
    let look = Quat::from_rotation_y(0.3) * Quat::from_rotation_x(-0.15);
    reach(world, gaze, 2, neck + look * (rest_gaze - neck), 4.0);
}

#[derive(Clone)]
struct Row {
    characters: usize,
    animation: Duration,
    ik: Duration,
    converged: f64,
    pops: usize,
    chain_frames: usize,
    on_target: usize,
    misreported: usize,
    fastest: f32,
    /// The median and the 95th percentile of the distance from a drawn effector to its target
    /// over the measured chain-frames.
    median_error: f32,
    p95_error: f32,
}

fn measure(characters: usize, frames: usize, threads: usize, solver: Solver) -> Row {
    measure_within(characters, frames, threads, solver, None)
}

/// [`measure`], with at most `budget` chains solved a frame ([`IkLevelOfDetail`]), ranked by the
/// distance from a camera at one corner of the crowd.
fn measure_within(
    characters: usize,
    frames: usize,
    threads: usize,
    solver: Solver,
    budget: Option<u32>,
) -> Row {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins
            .set(TaskPoolPlugin {
                task_pool_options: TaskPoolOptions::with_num_threads(threads),
            })
            .set(ScheduleRunnerPlugin::run_once()),
        TransformPlugin,
        AssetPlugin::default(),
        bevy::animation::AnimationPlugin,
    ))
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f32(
        1.0 / 60.0,
    )))
    .init_resource::<Spans>()
    .init_resource::<MotionReadout>()
    .add_systems(Update, move_targets)
    .add_systems(
        PostUpdate,
        (
            start_span.before(AnimationSystems),
            end_animation
                .after(AnimationSystems)
                .before(IkSystems::Layered)
                .before(SkeletonModifierSystems),
            end_ik
                .after(IkSystems::Layered)
                .after(SkeletonModifierSystems)
                .before(TransformSystems::Propagate),
        ),
    );
    // Each app has one solver's plugin only, so that the other's systems cost nothing.
    if solver == Solver::Peer {
        app.add_plugins(SkeletonModifiersPlugin)
            .add_systems(Last, read_peer_motion);
    } else {
        app.add_plugins(IkPlugin::default())
            .add_systems(Last, read_motion);
        if solver == Solver::OursAlone {
            app.insert_resource(IkExecution {
                batching: false,
                ..default()
            });
        }
    }
    app.edit_schedule(PostUpdate, |s| {
        s.set_executor(SingleThreadedExecutor::new());
    });
    app.finish();
    app.cleanup();
    let names: Vec<Name> = BONES.iter().map(|b| Name::new(b.name)).collect();
    let clip = app
        .world_mut()
        .resource_mut::<Assets<AnimationClip>>()
        .add(walk_clip(&names));
    let (graph, node) = AnimationGraph::from_clip(clip);
    let graph = (
        app.world_mut()
            .resource_mut::<Assets<AnimationGraph>>()
            .add(graph),
        node,
    );
    if let Some(budget) = budget {
        let camera = app
            .world_mut()
            .spawn(Transform::from_xyz(-4.0, 1.7, -4.0))
            .id();
        app.insert_resource(IkLevelOfDetail::new(budget).with_focus(camera));
    }
    let side = (characters as f32).sqrt().ceil() as usize;
    for i in 0..characters {
        let origin = Vec3::new((i % side) as f32 * 2.0, 0.0, (i / side) as f32 * 2.0);
        spawn_character(
            app.world_mut(),
            origin,
            &names,
            &graph,
            i as f32 * 0.137,
            solver,
        );
    }
    // The first frames bind and settle; the rest are measured.
    let skip = frames / 5;
    for frame in 0..frames {
        app.world_mut().resource_mut::<MotionReadout>().measuring = frame >= skip;
        app.update();
    }
    let world = app.world_mut();
    let mut reports = world.query::<&IkReport>();
    let (converged, chains) = reports.iter(world).fold((0usize, 0usize), |(c, n), r| {
        (c + usize::from(r.converged()), n + 1)
    });
    let expected = match solver {
        Solver::Ours | Solver::OursAlone => 5 * characters,
        Solver::OursLimbs => 4 * characters,
        Solver::Peer => 0,
    };
    assert_eq!(chains, expected, "every chain has a report");
    // Per limb, on stderr: how many converged in the last frame, and their iterations.
    let mut limbs = std::collections::BTreeMap::<String, (usize, usize, u64)>::new();
    let mut named = world.query::<(Option<&Name>, &IkReport)>();
    for (name, report) in named.iter(world) {
        let limb = limbs
            .entry(name.map_or("head (gaze point)".into(), |n| n.to_string()))
            .or_default();
        limb.0 += usize::from(report.converged());
        limb.1 += 1;
        limb.2 += u64::from(report.iterations);
    }
    for (limb, (converged, n, iterations)) in limbs {
        eprintln!(
            "  {characters} characters, {limb}: {converged}/{n} converged, {:.1} iterations on average",
            iterations as f64 / n as f64
        );
    }
    let mut motion = world.resource_mut::<MotionReadout>();
    motion.errors.sort_unstable_by(f32::total_cmp);
    let quantile = |q: f64| {
        let at = ((motion.errors.len() as f64 * q) as usize).min(motion.errors.len() - 1);
        motion.errors.get(at).copied().unwrap_or(f32::NAN)
    };
    let (median_error, p95_error) = (quantile(0.5), quantile(0.95));
    let (pops, chain_frames, on_target, misreported, fastest) = (
        motion.pops,
        motion.chain_frames,
        motion.on_target,
        motion.misreported,
        motion.fastest,
    );
    let mut spans = world.resource_mut::<Spans>();
    Row {
        characters,
        animation: median(&mut spans.animation[skip..]),
        ik: median(&mut spans.ik[skip..]),
        converged: converged as f64 / chains as f64,
        pops,
        chain_frames,
        on_target,
        misreported,
        fastest,
        median_error,
        p95_error,
    }
}

fn main() {
    let mut args = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .filter_map(|a| a.parse::<usize>().ok());
    let frames = args.next().unwrap_or(120);
    let threads = args.next().unwrap_or(2);
    let tables = args.next().unwrap_or(usize::MAX);
    println!(
        "walking humanoids, 5 IK chains each (a ball and a hinge per limb, a ball neck and a nodding head), \
         {frames} frames, {threads} compute threads; medians per frame"
    );
    println!(
        "| characters | chains | animation | IK (layered pass) | IK / animation | chains converged in the last frame | IK, no SIMD lanes | IK / animation, no lanes |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut rows = Vec::new();
    for characters in [100, 1_000] {
        let row = measure(characters, frames, threads, Solver::Ours);
        // (`TABLES` 0: without it, for a profiler.)
        let alone = if tables == 0 {
            row.clone()
        } else {
            measure(characters, frames, threads, Solver::OursAlone)
        };
        println!(
            "| {} | {} | {} | {} | {:.2} | {:.1} % | {} | {:.2} |",
            row.characters,
            5 * row.characters,
            pretty(row.animation),
            pretty(row.ik),
            row.ik.as_secs_f64() / row.animation.as_secs_f64(),
            100.0 * row.converged,
            pretty(alone.ik),
            alone.ik.as_secs_f64() / alone.animation.as_secs_f64(),
        );
        rows.push(row);
    }
    if tables <= 1 {
        return;
    }
    println!();
    println!("the drawn motion over the measured frames (MOTION.md's measures)");
    println!(
        "| characters | chain-frames | pops | drawn within 1 mm | median drawn error | reports disagreeing with the drawing | fastest IK joint turn in a frame |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|");
    for row in rows {
        println!(
            "| {} | {} | {} | {:.1} % | {:.1e} m | {} | {:.3} rad |",
            row.characters,
            row.chain_frames,
            row.pops,
            100.0 * row.on_target as f64 / row.chain_frames.max(1) as f64,
            row.median_error,
            row.misreported,
            row.fastest
        );
    }
    println!();
    println!(
        "the level of detail (IkLevelOfDetail): at most so many of the 5,000 chains solved a frame, nearest a camera at one corner first"
    );
    println!(
        "| characters | chains solved a frame | IK (layered pass) | IK / animation | median drawn error | 95th percentile | pops | reports disagreeing with the drawing |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|");
    for budget in [None, Some(2_500), Some(1_000), Some(500)] {
        let row = measure_within(1_000, frames, threads, Solver::Ours, budget);
        println!(
            "| {} | {} | {} | {:.2} | {:.1e} m | {:.1e} m | {} | {} |",
            row.characters,
            budget.map_or("all".to_owned(), |b| b.to_string()),
            pretty(row.ik),
            row.ik.as_secs_f64() / row.animation.as_secs_f64(),
            row.median_error,
            row.p95_error,
            row.pops,
            row.misreported
        );
    }
    println!();
    println!(
        "the limbs alone (4 ball-and-hinge chains a character, no head), ours and bevy_skeleton_modifiers' TwoBoneIk, over the same walk"
    );
    println!(
        "| characters | limbs | animation | ours | TwoBoneIk | TwoBoneIk / ours | ours drawn within 1 mm | TwoBoneIk drawn within 1 mm | pops (ours, TwoBoneIk) |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for characters in [100, 1_000] {
        let ours = measure(characters, frames, threads, Solver::OursLimbs);
        let peer = measure(characters, frames, threads, Solver::Peer);
        let share = |row: &Row| 100.0 * row.on_target as f64 / row.chain_frames.max(1) as f64;
        println!(
            "| {characters} | {} | {} | {} | {} | {:.2} | {:.1} % | {:.1} % | {}, {} |",
            4 * characters,
            pretty(ours.animation),
            pretty(ours.ik),
            pretty(peer.ik),
            peer.ik.as_secs_f64() / ours.ik.as_secs_f64(),
            share(&ours),
            share(&peer),
            ours.pops,
            peer.pops,
        );
    }
}
