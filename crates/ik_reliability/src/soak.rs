//! The soak run: many arms tracking moving targets for a long time (some out of reach, some
//! despawned and respawned, bone lengths changing), with the invariants that must hold all along.

use bevy::math::Affine3A;
use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;

use crate::alloc::live_bytes;
use crate::{Rng, headless_app};

/// What to run.
#[derive(Clone, Copy, Debug)]
pub struct SoakConfig {
    /// Arms in the app.
    pub arms: usize,
    /// Frames, each one fixed step at 64 Hz.
    pub steps: u64,
    /// Check the invariants every this many steps.
    pub check_every: u64,
}

impl Default for SoakConfig {
    /// 100 arms for one hour of fixed steps at 64 Hz.
    fn default() -> Self {
        Self {
            arms: 100,
            steps: 230_400,
            check_every: 64,
        }
    }
}

/// One look at the app during the run.
#[derive(Clone, Copy, Debug)]
pub struct SoakSample {
    /// Steps run so far.
    pub step: u64,
    /// Heap bytes in use ([`crate::alloc::live_bytes`]; 0 without the counting allocator).
    pub live_bytes: usize,
    /// Entities in the world.
    pub entities: usize,
}

/// What the run measured. The `worst_*` fields are maxima over every check.
#[derive(Clone, Debug, Default)]
pub struct SoakReport {
    /// Steps run.
    pub steps: u64,
    /// Arm solves that had a target (one per arm and step, less the despawned ones).
    pub solves: u64,
    /// Of those, solves whose arm ended within tolerance.
    pub converged: u64,
    /// Of those, solves of a target out of reach (every tenth arm's; the arm stretches toward
    /// it and reports `Unreachable` or, while it still creeps closer, `Solving`).
    pub out_of_reach: u64,
    /// Targets despawned (and respawned a few steps later).
    pub respawns: u64,
    /// Bone length changes.
    pub length_changes: u64,
    /// Largest `| |bone| − set length |` seen, world units.
    pub worst_bone_length_error: f32,
    /// Largest `| |q| − 1 |` of a joint rotation.
    pub worst_rotation_norm_error: f32,
    /// Largest `| report.error − distance from the Transforms |` of a solved reachable arm.
    pub worst_report_mismatch: f32,
    /// Largest angle between a joint's rest rotation and its rotation at angle 0, at the end.
    pub worst_rest_drift: f32,
    /// Non-finite values seen in transforms, angles or reports (must be 0).
    pub non_finite: u64,
    /// The samples, one per check.
    pub samples: Vec<SoakSample>,
}

const LENGTHS: [f32; 3] = [1.0, 0.8, 0.6];
const STEP: f64 = 1.0 / 64.0;
/// Every this many steps a tenth of the targets is despawned...
const RESPAWN_EVERY: u64 = 50;
/// ...and spawned again this many steps later.
const RESPAWN_AFTER: u64 = 7;
/// Every this many steps five arms get new bone lengths.
const RESIZE_EVERY: u64 = 200;

struct SoakArm {
    origin: Vec3,
    /// base, shoulder, elbow, wrist.
    joints: [Entity; 4],
    effector: Entity,
    target: Option<Entity>,
    rests: [Quat; 4],
    /// The translation the game set on elbow, wrist and effector: the bones.
    bones: [Vec3; 3],
    unreachable: bool,
}

fn spawn_arm(world: &mut World, origin: Vec3, rest_yaw: f32) -> SoakArm {
    let root = world.spawn(Transform::from_translation(origin)).id();
    let rest = Quat::from_rotation_y(rest_yaw);
    let base = world
        .spawn((
            Joint::new(Vec3::Y),
            Transform::from_rotation(rest),
            ChildOf(root),
        ))
        .id();
    let shoulder = world
        .spawn((
            Joint::new(Vec3::Z).with_limits(-1.6, 1.6),
            Transform::from_xyz(0.0, 0.35, 0.0),
            ChildOf(base),
        ))
        .id();
    // Elbow and wrist joints, then the effector, each one bone along +X from the one before.
    let bones = LENGTHS.map(|l| Vec3::new(l, 0.0, 0.0));
    let mut ends = [shoulder; 3];
    for (k, bone) in bones.iter().enumerate() {
        let parent = if k == 0 { shoulder } else { ends[k - 1] };
        let mut entity = world.spawn((Transform::from_translation(*bone), ChildOf(parent)));
        if k < 2 {
            entity.insert(Joint::new(Vec3::Z));
        } else {
            entity.insert(IkEffector::default());
        }
        ends[k] = entity.id();
    }
    let [elbow, wrist, effector] = ends;
    SoakArm {
        origin,
        joints: [base, shoulder, elbow, wrist],
        effector,
        target: None,
        rests: [rest, Quat::IDENTITY, Quat::IDENTITY, Quat::IDENTITY],
        bones,
        unreachable: false,
    }
}

/// Spawns a target for `arm` at `position` and remembers it.
fn spawn_target(world: &mut World, arm: &mut SoakArm, position: Vec3) {
    let target = world.spawn((
        Transform::from_translation(position),
        IkTarget::new(arm.effector),
    ));
    arm.target = Some(target.id());
}

/// Where arm `i`'s target is at `time`: a slow loop around the arm, out of reach for every
/// tenth arm.
fn target_position(arm: &SoakArm, i: usize, time: f32) -> Vec3 {
    let phase = i as f32 * 0.7;
    let radius = if arm.unreachable {
        3.4
    } else {
        1.1 + 0.3 * (phase).sin()
    };
    let w = 0.6 + 0.05 * (i % 7) as f32;
    arm.origin
        + Vec3::new(
            radius * (w * time + phase).cos(),
            0.9 + 0.5 * (1.3 * w * time).sin(),
            radius * (w * time + phase).sin(),
        )
}

/// Runs the soak, calling `on_sample` at every check.
///
/// # Panics
/// Never on purpose: violations are counted in the report for the caller to judge.
pub fn run(config: SoakConfig, mut on_sample: impl FnMut(&SoakSample)) -> SoakReport {
    let mut app = headless_app();

    let side = (config.arms as f32).sqrt().ceil() as usize;
    let mut arms: Vec<SoakArm> = (0..config.arms)
        .map(|i| {
            let origin = Vec3::new((i % side) as f32 * 8.0, 0.0, (i / side) as f32 * 8.0);
            let mut arm = spawn_arm(app.world_mut(), origin, i as f32 * 0.37);
            arm.unreachable = i % 10 == 3;
            arm
        })
        .collect();
    for (i, arm) in arms.iter_mut().enumerate() {
        let position = target_position(arm, i, 0.0);
        spawn_target(app.world_mut(), arm, position);
    }

    // The samples are allocated up front, so the harness's own bookkeeping does not show up
    // as heap growth.
    let mut report = SoakReport {
        samples: Vec::with_capacity((config.steps / config.check_every.max(1) + 2) as usize),
        ..SoakReport::default()
    };
    let mut rng = Rng(0x5eed);
    for step in 1..=config.steps {
        let time = (step as f64 * STEP) as f32;
        // Despawn a tenth of the targets; bring back the ones despawned a few steps ago.
        if step % RESPAWN_EVERY == 0 {
            let group = (step / RESPAWN_EVERY) as usize % 10;
            for arm in arms.iter_mut().skip(group).step_by(10) {
                if let Some(target) = arm.target.take() {
                    app.world_mut().despawn(target);
                    report.respawns += 1;
                }
            }
        }
        if step % RESPAWN_EVERY == RESPAWN_AFTER {
            for (i, arm) in arms.iter_mut().enumerate() {
                if arm.target.is_none() {
                    let position = target_position(arm, i, time);
                    spawn_target(app.world_mut(), arm, position);
                }
            }
        }
        if step % RESIZE_EVERY == 0 {
            for k in 0..5 {
                let i = ((step / RESIZE_EVERY) as usize * 5 + k * 17) % arms.len();
                let arm = &mut arms[i];
                let bone = (step as usize + k) % 3;
                arm.bones[bone].x = 0.4 + 0.8 * rng.unit();
                let entity = [arm.joints[2], arm.joints[3], arm.effector][bone];
                app.world_mut()
                    .get_mut::<Transform>(entity)
                    .expect("bones are not despawned")
                    .translation = arm.bones[bone];
                report.length_changes += 1;
            }
        }
        for (i, arm) in arms.iter().enumerate() {
            if let Some(target) = arm.target {
                let position = target_position(arm, i, time);
                app.world_mut()
                    .get_mut::<Transform>(target)
                    .expect("live target")
                    .translation = position;
            }
        }

        app.update();

        for arm in &arms {
            let ik = *app.world().get::<IkReport>(arm.effector).expect("a report");
            if arm.target.is_some() {
                report.solves += 1;
                report.converged +=
                    u64::from(ik.status == IkStatus::Stopped(StopReason::Converged));
                report.out_of_reach += u64::from(arm.unreachable);
            }
        }
        if step % config.check_every == 0 || step == config.steps {
            check(app.world(), &arms, &mut report);
            let sample = SoakSample {
                step,
                live_bytes: live_bytes(),
                entities: app.world().entities().count_spawned() as usize,
            };
            report.samples.push(sample);
            on_sample(&sample);
        }
    }
    report.steps = config.steps;

    // The rest pose has not drifted: at angle 0, every joint is back at its rest rotation.
    for arm in &arms {
        if let Some(target) = arm.target {
            app.world_mut().despawn(target);
        }
        for &joint in &arm.joints {
            app.world_mut()
                .get_mut::<Joint>(joint)
                .expect("joint")
                .angle = 0.0;
        }
    }
    for _ in 0..3 {
        app.update();
    }
    for arm in &arms {
        for (joint, rest) in arm.joints.iter().zip(arm.rests) {
            let rotation = app
                .world()
                .get::<Transform>(*joint)
                .expect("joint")
                .rotation;
            let kept = app.world().get::<Joint>(*joint).expect("joint").rest;
            let drift = angle(rotation, rest).max(angle(kept, rest));
            report.worst_rest_drift = report.worst_rest_drift.max(drift);
        }
    }
    report
}

/// The invariants, checked on every arm.
fn check(world: &World, arms: &[SoakArm], report: &mut SoakReport) {
    for arm in arms {
        for &joint in &arm.joints {
            let transform = world.get::<Transform>(joint).expect("joint");
            let angle = world.get::<Joint>(joint).expect("joint").angle;
            if !transform.translation.is_finite()
                || !transform.rotation.is_finite()
                || !angle.is_finite()
            {
                report.non_finite += 1;
            }
            let norm_error = (transform.rotation.length() - 1.0).abs();
            report.worst_rotation_norm_error = report.worst_rotation_norm_error.max(norm_error);
        }
        for (entity, bone) in [arm.joints[2], arm.joints[3], arm.effector]
            .iter()
            .zip(arm.bones)
        {
            let translation = world.get::<Transform>(*entity).expect("bone").translation;
            let error = (translation.length() - bone.length()).abs();
            report.worst_bone_length_error = report.worst_bone_length_error.max(error);
        }
        let ik = world.get::<IkReport>(arm.effector).expect("report");
        let chain = world.get::<IkChain>(arm.effector).expect("chain");
        if let (Some(target), Some(_)) = (chain.target(), arm.target) {
            if !ik.error.is_finite() {
                report.non_finite += 1;
            }
            if !arm.unreachable && ik.status == IkStatus::Stopped(StopReason::Converged) {
                // The solved pose, from the Transforms (the fixed step's, not the interpolated
                // frame's, which `JointPose::current` holds).
                let mut affine = Affine3A::from_translation(arm.origin);
                for &joint in &arm.joints {
                    let transform = world.get::<Transform>(joint).expect("joint");
                    let pose = world.get::<JointPose>(joint).expect("pose").current;
                    affine *= Affine3A::from_rotation_translation(pose, transform.translation);
                }
                let tip = affine.transform_point3(arm.bones[2]);
                let mismatch = (tip.distance(target) - ik.error).abs();
                report.worst_report_mismatch = report.worst_report_mismatch.max(mismatch);
            }
        }
    }
}

/// The angle between two rotations, with `atan2` (stable near zero, unlike an `acos`).
fn angle(a: Quat, b: Quat) -> f32 {
    let d = a.inverse() * b;
    2.0 * d.xyz().length().atan2(d.w.abs())
}

/// The bounds a soak must stay within (RELIABILITY.md's, plus the plugin's own consistency).
pub mod bounds {
    /// Bone lengths are what the game set, to this (world units).
    pub const BONE_LENGTH: f32 = 1e-5;
    /// Joint rotations are unit quaternions to this.
    pub const ROTATION_NORM: f32 = 1e-6;
    /// At angle 0 a joint is at its rest rotation to this (radians).
    pub const REST_DRIFT: f32 = 1e-6;
    /// A converged arm's reported error matches the pose built from its transforms to this.
    pub const REPORT_MISMATCH: f32 = 1e-4;
    /// Heap growth allowed from the first quarter of the run to its end, bytes: memory is flat
    /// when a run of any length stays under it.
    pub const MEMORY_GROWTH: usize = 256 * 1024;
}

/// Every invariant the report breaks, in words; `Ok` when all held.
///
/// # Errors
/// The list of broken invariants.
pub fn judge(report: &SoakReport) -> Result<(), Vec<String>> {
    let mut problems = Vec::new();
    if report.non_finite > 0 {
        problems.push(format!("{} non-finite values", report.non_finite));
    }
    if report.worst_bone_length_error > bounds::BONE_LENGTH {
        problems.push(format!(
            "bone length off by {}",
            report.worst_bone_length_error
        ));
    }
    if report.worst_rotation_norm_error > bounds::ROTATION_NORM {
        problems.push(format!(
            "rotation norm off by {}",
            report.worst_rotation_norm_error
        ));
    }
    if report.worst_rest_drift > bounds::REST_DRIFT {
        problems.push(format!(
            "rest pose drifted by {} rad",
            report.worst_rest_drift
        ));
    }
    if report.worst_report_mismatch > bounds::REPORT_MISMATCH {
        problems.push(format!(
            "reported error off the pose by {}",
            report.worst_report_mismatch
        ));
    }
    if let Some(growth) = memory_growth(report)
        && growth > bounds::MEMORY_GROWTH as i64
    {
        problems.push(format!(
            "heap grew by {growth} bytes after the first quarter"
        ));
    }
    let most = report.samples.iter().map(|s| s.entities).max().unwrap_or(0);
    let first = report.samples.first().map_or(0, |s| s.entities);
    if most > first {
        problems.push(format!("entities grew from {first} to {most}"));
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems)
    }
}

/// Heap bytes at the end minus the most at any check in the first quarter of the run (after
/// the warm-up, when buffers have found their size); `None` without the counting allocator.
#[must_use]
pub fn memory_growth(report: &SoakReport) -> Option<i64> {
    let quarter = report.samples.len().div_ceil(4).max(1);
    let early = report.samples[..quarter.min(report.samples.len())]
        .iter()
        .map(|s| s.live_bytes)
        .max()?;
    let last = report.samples.last()?.live_bytes;
    (early > 0).then(|| last as i64 - early as i64)
}

/// The report as a short table.
#[must_use]
pub fn summary(report: &SoakReport) -> String {
    let growth = memory_growth(report).map_or("n/a".into(), |g| format!("{g} bytes"));
    format!(
        "steps {}\nsolves {} (converged {}, out of reach {})\ntarget respawns {}\n\
         bone length changes {}\nworst bone length error {:e}\nworst |q| - 1 {:e}\n\
         worst report mismatch {:e}\nworst rest drift {:e} rad\nnon-finite values {}\n\
         heap growth after the first quarter {growth}",
        report.steps,
        report.solves,
        report.converged,
        report.out_of_reach,
        report.respawns,
        report.length_changes,
        report.worst_bone_length_error,
        report.worst_rotation_norm_error,
        report.worst_report_mismatch,
        report.worst_rest_drift,
        report.non_finite,
    )
}
