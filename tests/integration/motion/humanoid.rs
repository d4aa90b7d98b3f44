//! The motion-quality suite on the in-repo humanoid, with Bevy's animation: the left hand (a ball
//! shoulder and an elbow hinge), the left foot (a ball hip and a knee hinge) and the face (a ball
//! neck and a ball head) layered over the walk and the idle, on the committed file and on a copy
//! whose bone frames are rolled at random and whose skeleton hangs under an armature scaled by
//! 0.01 (as a file exported in centimetres is). Each chain's target is still, circling, out of
//! reach, crossing the reach's boundary or jumping. Every frame, after transform propagation:
//! pops, drift from one cycle to the next, the drawn effector's distance from its target (lag),
//! the IK joints' own speed against the animation's, and the report against the drawn pose.
//!
//! `cargo test --test integration motion::humanoid -- --nocapture` prints the table in
//! MOTION.md.

use std::path::PathBuf;
use std::sync::OnceLock;

use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;
use character_model::{BONES, Clip, Variant, index};

use super::{POP_TARGET_MOVE, POP_TURN};
use crate::character::{play, spawn_character};
use crate::common::rotation_angle;
use crate::model::{assets_dir, model_app};

/// The frame (the test apps' manual time step).
const FRAME: f32 = 1.0 / 64.0;
/// How near the drawn effector must be to count as on its target (metres).
const TOLERANCE: f32 = 1e-3;
/// A target moving farther than this in a frame jumped (metres).
const JUMP: f32 = 0.05;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Model {
    /// `assets/character.glb`.
    Ours,
    /// The same figure, frames rolled at random, under an armature scaled by 0.01.
    Rolled,
}

impl Model {
    fn variant(self) -> Variant {
        match self {
            Model::Ours => Variant::NONE,
            Model::Rolled => Variant::random(11, 0.01),
        }
    }

    /// A folder holding the model as `character.glb`.
    fn dir(self) -> PathBuf {
        static ROLLED: OnceLock<PathBuf> = OnceLock::new();
        match self {
            Model::Ours => assets_dir(),
            Model::Rolled => ROLLED
                .get_or_init(|| {
                    let dir = std::env::temp_dir()
                        .join(format!("bevy_jacobian_ik-rolled-{}", std::process::id()));
                    std::fs::create_dir_all(&dir).unwrap();
                    std::fs::write(dir.join("character.glb"), self.variant().glb()).unwrap();
                    dir
                })
                .clone(),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Limb {
    Hand,
    Foot,
    Face,
}

impl Limb {
    const ALL: [Limb; 3] = [Limb::Hand, Limb::Foot, Limb::Face];

    /// The two joints' bones.
    fn joints(self) -> [usize; 2] {
        match self {
            Limb::Hand => [index::UPPER_ARM_L, index::LOWER_ARM_L],
            Limb::Foot => [index::UPPER_LEG_L, index::LOWER_LEG_L],
            Limb::Face => [index::NECK, index::HEAD],
        }
    }

    /// The effector in the model's frame at rest: the wrist, the ankle, a point on the face.
    fn effector(self) -> Vec3 {
        match self {
            Limb::Hand => BONES[index::HAND_L].head,
            Limb::Foot => BONES[index::FOOT_L].head,
            Limb::Face => BONES[index::HEAD].head + Vec3::new(0.0, 0.1, 0.12),
        }
    }

    /// The chain's base at rest, its reach (the bones' lengths) and the direction from the base
    /// its targets lie in.
    fn geometry(self) -> (Vec3, f32, Vec3) {
        let [upper, lower] = self.joints().map(|b| BONES[b].head);
        let reach = upper.distance(lower) + lower.distance(self.effector());
        let home = match self {
            Limb::Hand => Vec3::new(0.2, -0.6, 0.6),
            Limb::Foot => Vec3::new(0.0, -1.0, 0.25),
            Limb::Face => Vec3::new(0.0, 0.2, 0.12),
        };
        (upper, reach, home.normalize())
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Path {
    Still,
    Circling,
    OutOfReach,
    Crossing,
    Jumping,
}

impl Path {
    /// Where `limb`'s target is at `frame`, for a cycle of `period` frames.
    fn at(self, limb: Limb, frame: u32, period: u32) -> Vec3 {
        let (base, reach, home) = limb.geometry();
        let phase = core::f32::consts::TAU * (frame % period) as f32 / period as f32;
        let (u, v) = home.any_orthonormal_pair();
        let round = u * phase.cos() + v * phase.sin();
        match self {
            Path::Still => base + 0.75 * reach * home,
            Path::Circling => base + reach * (0.75 * home + 0.15 * round),
            Path::OutOfReach => base + reach * (1.25 * home + 0.1 * round),
            Path::Crossing => base + reach * (1.0 + 0.2 * phase.sin()) * home,
            Path::Jumping => {
                let side = if (frame % period) < period / 2 {
                    0.4
                } else {
                    -0.4
                };
                base + 0.75 * reach * (Quat::from_axis_angle(u, side) * home)
            }
        }
    }

    /// Whether the whole path is inside the reach (with the walk's few centimetres to spare).
    fn reachable(self) -> bool {
        matches!(self, Path::Still | Path::Circling | Path::Jumping)
    }
}

/// One chain's metrics over a run.
#[derive(Debug, Default)]
struct Metrics {
    /// Frames with a pop: an IK joint turning more than [`POP_TURN`] in one frame while its
    /// target moved less than [`POP_TARGET_MOVE`].
    pops: usize,
    /// The largest change of an IK joint's drawn local rotation from one cycle to the next at
    /// the same phase, after the first cycle (degrees), and from the first cycle's end to the
    /// last's.
    drift_per_cycle: f32,
    drift_total: f32,
    /// Frames (after the first cycle) whose drawn effector is within [`TOLERANCE`], of those
    /// counted, and the largest distance (metres).
    on_target: (usize, usize),
    worst: f32,
    /// The fastest an IK joint turned in one frame after the first cycle, but on a frame its
    /// target jumped (radians), and the fastest the animation alone turns the same bones.
    fastest: f32,
    animation_fastest: f32,
    /// Frames whose report disagrees with the drawn effector (converged or not; for a chain the
    /// level of detail skipped, its error against the drawn one).
    misreported: usize,
    /// Frames the level of detail skipped the chain, and the most in a row.
    skipped: usize,
    longest_wait: usize,
    /// The drawn effector's distance from its target on every frame after the first cycle.
    errors: Vec<f32>,
    /// The largest angle (degrees, after the first cycle, a hand or a foot on a reachable
    /// target) between the side the drawn elbow or knee lies on and the side the animation's
    /// lies on, both seen across the drawn line from the shoulder or hip to the effector.
    bend_off: f32,
}

struct Rigged {
    limb: Limb,
    joints: [Entity; 2],
    effector: Entity,
    target: Entity,
}

/// Rigs `limb` on the spawned model by hand, from the file's rest pose (the generator's): a
/// ball at the first joint (its twist axis toward the second), a hinge at the second about the
/// model's axis that bends the limb (a ball for the face), the effector on the last bone.
fn rig(app: &mut App, model: Model, limb: Limb, path: Path, period: u32) -> Rigged {
    let variant = model.variant();
    let world_rest = variant.rest_rotations();
    let locals = variant.rest_locals();
    let world = app.world_mut();
    let named: Vec<(Entity, String)> = (world.query::<(Entity, &Name)>().iter(world))
        .map(|(e, n)| (e, n.as_str().to_owned()))
        .collect();
    let find = |_: &World, bone: usize| {
        (named.iter())
            .find(|(_, n)| n == BONES[bone].name)
            .map(|(e, _)| *e)
            .expect("every bone spawned")
    };
    let [upper, lower] = limb.joints();
    let (upper_e, lower_e) = (find(world, upper), find(world, lower));
    // The direction to the next bone in the bone's own frame: its child's rest translation.
    let next = |bone: usize| {
        let child = (0..BONES.len()).find(|&c| BONES[c].parent == Some(bone));
        child.map_or(Vec3::Y, |c| locals[c].0.normalize())
    };
    world
        .entity_mut(upper_e)
        .insert(Joint::ball(next(upper)).with_swing(2.0));
    let second = match limb {
        Limb::Hand => Joint::new(world_rest[lower].inverse() * Vec3::Y).with_limits(-2.6, 0.0),
        Limb::Foot => Joint::new(world_rest[lower].inverse() * Vec3::X).with_limits(0.0, 2.6),
        Limb::Face => Joint::ball(Vec3::Y).with_swing(1.0),
    };
    world.entity_mut(lower_e).insert(second);
    // The effector: the next bone's entity, or a point on the head (in the head's frame, its
    // units the armature's).
    let effector = match limb {
        Limb::Hand => find(world, index::HAND_L),
        Limb::Foot => find(world, index::FOOT_L),
        Limb::Face => {
            let offset = world_rest[lower].inverse() * (limb.effector() - BONES[lower].head);
            world
                .spawn((
                    Transform::from_translation(offset / variant.scale),
                    ChildOf(lower_e),
                ))
                .id()
        }
    };
    // The tolerance is in the chain parent's units, which the armature scales.
    let settings = IkSettings::default().with_tolerance(TOLERANCE / variant.scale);
    world.entity_mut(effector).insert((
        IkEffector::default().with_max_joints(2),
        IkLayer::new(1.0),
        settings,
    ));
    let target = world
        .spawn((
            Transform::from_translation(path.at(limb, 0, period)),
            IkTarget::new(effector),
        ))
        .id();
    Rigged {
        limb,
        joints: [upper_e, lower_e],
        effector,
        target,
    }
}

/// Runs `clip` on `model` for `cycles` of it with all three limbs reaching along `path`; returns
/// each limb's metrics.
fn run(model: Model, clip: Clip, path: Path, cycles: u32) -> Vec<(Limb, Metrics)> {
    run_within(model, clip, path, cycles, None)
}

/// [`run`], with at most `budget` chains solved a frame ([`IkLevelOfDetail`]).
fn run_within(
    model: Model,
    clip: Clip,
    path: Path,
    cycles: u32,
    budget: Option<u32>,
) -> Vec<(Limb, Metrics)> {
    let mut app = model_app(&model.dir(), None);
    if let Some(budget) = budget {
        app.insert_resource(IkLevelOfDetail::new(budget));
    }
    let handle = spawn_character(&mut app, None);
    let period = (clip.duration() / FRAME).round() as u32;
    let rigs: Vec<Rigged> = Limb::ALL
        .map(|limb| rig(&mut app, model, limb, path, period))
        .into();
    play(&mut app, &handle, clip);
    let variant = model.variant();
    let frames = cycles * period;
    let mut metrics: Vec<Metrics> = rigs.iter().map(|_| Metrics::default()).collect();
    let mut last: Vec<Option<([Quat; 2], Vec3)>> = vec![None; rigs.len()];
    let mut at_cycle: Vec<Vec<[Quat; 2]>> = vec![Vec::new(); rigs.len()];
    let mut started = vec![false; rigs.len()];
    let mut waiting = vec![0; rigs.len()];
    for frame in 0..frames {
        for rig in &rigs {
            let mut t = app.world_mut().get_mut::<Transform>(rig.target).unwrap();
            t.translation = path.at(rig.limb, frame, period);
        }
        app.update();
        // The animation alone, this frame and the last (the clip plays from frame 0).
        let [before, now] = [frame.saturating_sub(1), frame]
            .map(|f| variant.local_pose(clip, (f as f32 * FRAME) % clip.duration()));
        let animated = model_positions(&now, variant.scale);
        for (k, rig) in rigs.iter().enumerate() {
            let m = &mut metrics[k];
            let world = app.world();
            let locals = rig
                .joints
                .map(|j| world.get::<Transform>(j).unwrap().rotation);
            let target = world
                .get::<GlobalTransform>(rig.target)
                .unwrap()
                .translation();
            let hand = world
                .get::<GlobalTransform>(rig.effector)
                .unwrap()
                .translation();
            let report = world.get::<IkReport>(rig.effector).unwrap();
            // From the first pose the solve settled (a cold start from the T-pose may take a
            // few frames' budgets), once the clip has started (the first frame draws the rest
            // pose; the second, the clip's first, lowers the arms by 1.25 rad).
            // (A chain the level of detail skipped has not settled yet.)
            let settled = frame >= 1
                && !matches!(
                    report.solve_status(),
                    IkStatus::Stopped(StopReason::IterationBudget) | IkStatus::Skipped
                );
            if let Some((was, target_was)) = last[k].filter(|_| started[k]) {
                let turns = [0, 1].map(|i| rotation_angle(was[i], locals[i]));
                let turn = turns[0].max(turns[1]);
                if turn > POP_TURN && target.distance(target_was) < POP_TARGET_MOVE {
                    m.pops += 1;
                    eprintln!("{:?} {path:?}: a pop at frame {frame}: {turns:?}", rig.limb);
                }
                // After the first cycle (a cold start's bend settles at 0.2 rad a frame), on
                // every frame but a jump's.
                if frame >= period && target.distance(target_was) < JUMP {
                    m.fastest = m.fastest.max(turn);
                }
                for bone in rig.limb.joints() {
                    let own = rotation_angle(before[bone].1, now[bone].1);
                    m.animation_fastest = m.animation_fastest.max(own);
                }
            }
            last[k] = Some((locals, target));
            started[k] |= settled;
            let off = hand.distance(target);
            if report.status == IkStatus::Skipped {
                // The kept turn over this frame's animation, measured as drawn (to the
                // rounding of positions up to a few metres from the origin).
                m.misreported += usize::from((report.error - off).abs() > 2e-6);
                m.skipped += 1;
                waiting[k] += 1;
                m.longest_wait = m.longest_wait.max(waiting[k]);
            } else {
                m.misreported += usize::from(report.converged() != (off <= TOLERANCE * 1.001));
                waiting[k] = 0;
            }
            if frame >= period {
                m.errors.push(off);
                m.on_target.1 += 1;
                m.on_target.0 += usize::from(off <= TOLERANCE * 1.001);
                m.worst = m.worst.max(off);
            }
            if frame % period == 0 {
                at_cycle[k].push(locals);
            }
            let [upper, lower] = rig.limb.joints();
            if rig.limb != Limb::Face && path.reachable() && frame >= period {
                let [base, knee] = rig
                    .joints
                    .map(|j| world.get::<GlobalTransform>(j).unwrap().translation());
                let tip = match rig.limb {
                    Limb::Hand => index::HAND_L,
                    _ => index::FOOT_L,
                };
                let line = (hand - base).normalize();
                let across = |v: Vec3| v.reject_from(line);
                let animated_line = (animated[tip] - animated[upper]).normalize();
                let animated_side = (animated[lower] - animated[upper]).reject_from(animated_line);
                let (drawn, wanted) = (across(knee - base), across(animated_side));
                if drawn.length() > 0.02 && wanted.length() > 0.02 {
                    m.bend_off = m.bend_off.max(drawn.angle_between(wanted).to_degrees());
                }
            }
        }
    }
    for (k, cycles) in at_cycle.iter().enumerate() {
        let turn = |a: &[Quat; 2], b: &[Quat; 2]| {
            let t = rotation_angle(a[0], b[0]).max(rotation_angle(a[1], b[1]));
            t.to_degrees()
        };
        let after_first = &cycles[1..];
        metrics[k].drift_per_cycle = (after_first.windows(2))
            .map(|w| turn(&w[0], &w[1]))
            .fold(0.0, f32::max);
        metrics[k].drift_total = turn(&after_first[0], &after_first[after_first.len() - 1]);
    }
    rigs.iter().map(|r| r.limb).zip(metrics).collect()
}

/// Every bone's model-space position in a pose of local transforms (translations in the
/// armature's units, scaled by `scale`).
fn model_positions(pose: &[(Vec3, Quat); 21], scale: f32) -> [Vec3; 21] {
    let mut frames = [(Vec3::ZERO, Quat::IDENTITY); 21];
    for (i, bone) in BONES.iter().enumerate() {
        let (t, r) = pose[i];
        frames[i] = match bone.parent {
            None => (t, r),
            Some(p) => (frames[p].0 + frames[p].1 * t, frames[p].1 * r),
        };
    }
    frames.map(|(t, _)| t * scale)
}

/// One row of the table per limb, and the suite's thresholds asserted.
fn check(model: Model, clip: Clip, path: Path, cycles: u32) {
    let results = run(model, clip, path, cycles);
    for (limb, m) in &results {
        println!(
            "| {model:?} | {clip:?} | {limb:?} | {path:?} | {} | {:.3}° / {:.3}° | {}/{} | {:.1} mm | {:.3} ({:.3}) | {} | {} |",
            m.pops,
            m.drift_per_cycle,
            m.drift_total,
            m.on_target.0,
            m.on_target.1,
            m.worst * 1e3,
            m.fastest,
            m.animation_fastest,
            m.misreported,
            if *limb != Limb::Face && path.reachable() {
                format!("{:.1}°", m.bend_off)
            } else {
                "–".to_owned()
            },
        );
    }
    for (limb, m) in results {
        let case = format!("{model:?} {clip:?} {limb:?} {path:?}");
        assert_eq!(m.pops, 0, "{case}: {m:?}");
        assert_eq!(m.misreported, 0, "{case}: {m:?}");
        if path.reachable() && path != Path::Jumping {
            assert_eq!(m.on_target.0, m.on_target.1, "{case}: lag {m:?}");
        }
        if path == Path::Still {
            assert!(m.drift_total <= 2.0, "{case}: {m:?}");
        }
        assert!(m.drift_per_cycle <= 1.0, "{case}: {m:?}");
        // The animation's bend: measured at most 2.1° (the clip's time read a frame apart).
        assert!(m.bend_off <= 5.0, "{case}: {m:?}");
    }
}

#[test]
fn the_humanoid_walking_still_target() {
    // 30 s of the walk (a cycle is 1 s).
    for model in [Model::Ours, Model::Rolled] {
        check(model, Clip::Walk, Path::Still, 30);
    }
}

#[test]
fn the_humanoid_walking_circling_target() {
    for model in [Model::Ours, Model::Rolled] {
        check(model, Clip::Walk, Path::Circling, 10);
    }
}

#[test]
fn the_humanoid_idle_circling_target() {
    for model in [Model::Ours, Model::Rolled] {
        check(model, Clip::Idle, Path::Circling, 5);
    }
}

#[test]
fn the_humanoid_walking_out_of_reach_and_across_the_boundary() {
    for model in [Model::Ours, Model::Rolled] {
        check(model, Clip::Walk, Path::OutOfReach, 10);
        check(model, Clip::Walk, Path::Crossing, 10);
    }
}

#[test]
fn the_humanoid_walking_jumping_target() {
    for model in [Model::Ours, Model::Rolled] {
        check(model, Clip::Walk, Path::Jumping, 10);
    }
}

/// The median of a run's drawn errors (metres).
fn median(errors: &[f32]) -> f32 {
    let mut errors = errors.to_vec();
    errors.sort_unstable_by(f32::total_cmp);
    errors[errors.len() / 2]
}

/// The level of detail: one chain of the three solved a frame. The skipped chains keep their
/// turn over the walk and resume without a pop; every report says what is drawn.
#[test]
fn a_budget_of_one_chain_a_frame_takes_turns_without_pops() {
    for model in [Model::Ours, Model::Rolled] {
        let all = run(model, Clip::Walk, Path::Circling, 4);
        let rationed = run_within(model, Clip::Walk, Path::Circling, 4, Some(1));
        for ((limb, m), (_, full)) in rationed.iter().zip(&all) {
            println!(
                "| {model:?} | {limb:?} | {} | {} | {:.2} mm ({:.3} mm) | {:.1} mm ({:.3} mm) | {} |",
                m.skipped,
                m.longest_wait,
                median(&m.errors) * 1e3,
                median(&full.errors) * 1e3,
                m.worst * 1e3,
                full.worst * 1e3,
                m.pops
            );
        }
        for (limb, m) in &rationed {
            let case = format!("{model:?} {limb:?}");
            assert_eq!(m.pops, 0, "{case}: {m:?}");
            assert_eq!(m.misreported, 0, "{case}: {m:?}");
            // Three chains, one solved a frame, equal rank: each waits two frames.
            assert_eq!(m.longest_wait, 2, "{case}: {m:?}");
            // Two frames of the walk and the target's motion behind, at most (a foot swings
            // at up to 1.6 m/s).
            assert!(median(&m.errors) < 0.02 && m.worst < 0.1, "{case}: {m:?}");
        }
    }
}
