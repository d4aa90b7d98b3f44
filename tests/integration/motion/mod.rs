//! Motion judged over many frames, on the pose drawn after propagation: a joint the IK turns
//! must not pop (turn more than 0.3 rad in one frame while its target moved less than 1 cm),
//! and each frame's report must say what is drawn.

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_jacobian_ik::prelude::*;

use crate::common::rotation_angle;

mod humanoid;

const FRAME: Duration = Duration::from_nanos(16_666_667);
/// A pop: an IK joint turning more than this in one frame (radians)...
pub(crate) const POP_TURN: f32 = 0.3;
/// ...while its target moved less than this (metres).
pub(crate) const POP_TARGET_MOVE: f32 = 0.01;
/// The limb's tolerance (metres).
const TOLERANCE: f32 = 1e-4;

/// A limb layered over a still "animation" (a system that writes the bones' rotations every
/// frame, as an animation player does): a ball shoulder with no cone, a hinge elbow, a hand.
struct Limb {
    shoulder: Entity,
    elbow: Entity,
    hand: Entity,
    target: Entity,
}

/// The elbow's animated bend.
const ANIMATED_ELBOW: f32 = 0.6;

#[derive(Resource)]
struct Bones([Entity; 2]);

/// The "animation": the shoulder's and the elbow's rotations at a frame.
#[derive(Resource, Clone, Copy)]
struct Animation(fn(u32) -> [Quat; 2]);

/// A still pose: the shoulder at rest, the elbow at its animated bend.
fn still(_frame: u32) -> [Quat; 2] {
    [Quat::IDENTITY, Quat::from_rotation_z(ANIMATED_ELBOW)]
}

#[derive(Resource)]
struct TargetPath(fn(u32) -> Vec3);

#[derive(Resource, Default)]
struct Frame(u32);

fn animate(
    bones: Res<Bones>,
    animation: Res<Animation>,
    frame: Res<Frame>,
    mut transforms: Query<&mut Transform>,
) {
    for (bone, rotation) in bones.0.into_iter().zip((animation.0)(frame.0)) {
        if let Ok(mut t) = transforms.get_mut(bone) {
            t.rotation = rotation;
        }
    }
}

fn move_target(
    path: Res<TargetPath>,
    mut frame: ResMut<Frame>,
    mut targets: Query<&mut Transform, With<IkTarget>>,
) {
    frame.0 += 1;
    for mut transform in &mut targets {
        transform.translation = (path.0)(frame.0);
    }
}

fn limb_app(weight: f32, path: fn(u32) -> Vec3) -> (App, Limb) {
    limb_app_with(Some((weight, Animation(still))), path)
}

/// The limb, layered at `layer`'s weight over its animation, or (`None`) a fixed chain, solved
/// in the fixed pass at one step a frame, with no animation, its target moved in the step
/// before the solve.
fn limb_app_with(layer: Option<(f32, Animation)>, path: fn(u32) -> Vec3) -> (App, Limb) {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, IkPlugin::default()))
        .insert_resource(TimeUpdateStrategy::ManualDuration(FRAME))
        .insert_resource(Time::<Fixed>::from_duration(FRAME))
        .insert_resource(TargetPath(path))
        .init_resource::<Frame>();
    if let Some((_, animation)) = layer {
        app.insert_resource(animation)
            .add_systems(Update, (move_target, animate).chain());
    } else {
        // Before the solve, in the same step: met on that frame (see the README's lag table).
        app.add_systems(FixedUpdate, move_target.in_set(IkSystems::First));
    }
    app.finish();
    app.cleanup();
    let world = app.world_mut();
    let root = world.spawn(Transform::default()).id();
    let shoulder = world
        .spawn((Transform::default(), ChildOf(root), Joint::ball(Vec3::X)))
        .id();
    let elbow = world
        .spawn((
            Transform::from_xyz(0.3, 0.0, 0.0).with_rotation(Quat::from_rotation_z(ANIMATED_ELBOW)),
            ChildOf(shoulder),
            Joint::new(Vec3::Z).with_limits(0.05, 2.6),
        ))
        .id();
    let settings = IkSettings::default()
        .with_tolerance(TOLERANCE)
        .with_max_iterations(30);
    let hand = world
        .spawn((
            Transform::from_xyz(0.28, 0.0, 0.0),
            ChildOf(elbow),
            IkEffector::default(),
            settings,
        ))
        .id();
    if let Some((weight, _)) = layer {
        world.entity_mut(hand).insert(IkLayer::new(weight));
    }
    let target = world
        .spawn((Transform::from_translation(path(0)), IkTarget::new(hand)))
        .id();
    world.insert_resource(Bones([shoulder, elbow]));
    (
        app,
        Limb {
            shoulder,
            elbow,
            hand,
            target,
        },
    )
}

/// What a run of a limb showed, frame by frame, after propagation.
#[derive(Debug, Default)]
struct Motion {
    /// Pops: (frame, joint, turn in that frame).
    pops: Vec<(u32, &'static str, f32)>,
    /// Frames whose report's status disagrees with the drawn hand (converged or not).
    misreported: Vec<(u32, IkStatus, f32)>,
    /// Frames whose solve (before the blend) converged.
    solved: u32,
    /// The drawn upper arm's direction (shoulder to elbow), frame by frame.
    upper_arm: Vec<Vec3>,
    /// How far the shoulder and the elbow turned in each frame relative to their parents (the
    /// joints' own speed; radians, from the first solved frame).
    turns: Vec<[f32; 2]>,
    /// Each frame's report.
    reports: Vec<IkReport>,
}

/// Runs `frames` frames of `app` and measures `limb`'s drawn motion and its reports.
fn run(app: &mut App, limb: &Limb, frames: u32) -> Motion {
    let drawn = |app: &App, e: Entity| {
        app.world()
            .get::<GlobalTransform>(e)
            .expect("a bone")
            .compute_transform()
    };
    let mut motion = Motion::default();
    let local = |app: &App, e: Entity| app.world().get::<Transform>(e).expect("a bone").rotation;
    let mut last: Option<([Quat; 2], [Quat; 2], Vec3)> = None;
    for frame in 0..frames {
        app.update();
        let rotations = [limb.shoulder, limb.elbow].map(|e| drawn(app, e).rotation);
        let locals = [limb.shoulder, limb.elbow].map(|e| local(app, e));
        let target = drawn(app, limb.target).translation;
        if let Some((before, locals_before, target_before)) = last {
            motion
                .turns
                .push([0, 1].map(|k| rotation_angle(locals_before[k], locals[k])));
            let turns = [0, 1].map(|k| rotation_angle(before[k], rotations[k]));
            for (name, turn) in ["shoulder", "elbow"].into_iter().zip(turns) {
                if turn > POP_TURN && target.distance(target_before) < POP_TARGET_MOVE {
                    motion.pops.push((frame, name, turn));
                }
            }
        }
        let report = *app.world().get::<IkReport>(limb.hand).expect("a report");
        // From the first pose a step solved (the fixed pass's first step is a frame late).
        last = (report.steps > 0).then_some((rotations, locals, target));
        let [shoulder, elbow] = [limb.shoulder, limb.elbow].map(|e| drawn(app, e).translation);
        motion.upper_arm.push((elbow - shoulder).normalize());
        let off = drawn(app, limb.hand).translation.distance(target);
        if frame > 0 && report.converged() != (off <= TOLERANCE) {
            motion.misreported.push((frame, report.status, off));
        }
        motion.solved += u32::from(report.solve_status() == StopReason::Converged.into());
        motion.reports.push(report);
    }
    motion
}

/// Round the shoulder at 0.45 m, once in 600 frames (4.7 mm a frame): the arm swings all the
/// way round, so the shoulder's turn from the animated pose passes π (half-way).
fn round_the_shoulder(frame: u32) -> Vec3 {
    let a = core::f32::consts::TAU * frame as f32 / 600.0;
    Vec3::new(0.45 * a.cos(), 0.1, 0.45 * a.sin())
}

/// The CesiumMan case: a blend at weight below 1 while the shoulder's turn passes π. No joint
/// pops (the short way round would flip the blended turn by about π), and the report describes
/// the drawn hand: converged at weight 1, blended below it, the solve's own outcome beside it.
#[test]
fn a_blend_stays_continuous_when_the_turn_passes_pi_and_its_report_describes_the_drawing() {
    for weight in [1.0, 0.5, 0.25] {
        let (mut app, limb) = limb_app(weight, round_the_shoulder);
        let motion = run(&mut app, &limb, 600);
        assert!(
            motion.pops.is_empty(),
            "weight {weight}: pops {:?}",
            motion.pops
        );
        assert!(
            motion.misreported.is_empty(),
            "weight {weight}: {} frames misreported, first {:?}",
            motion.misreported.len(),
            motion.misreported.first()
        );
        assert!(motion.solved >= 595, "weight {weight}: {motion:?}");
        let report = *app.world().get::<IkReport>(limb.hand).unwrap();
        if weight == 1.0 {
            assert!(report.converged() && report.solved.is_none(), "{report:?}");
        } else {
            assert_eq!(report.status, IkStatus::Blended, "weight {weight}");
            assert_eq!(report.solved, Some(StopReason::Converged.into()));
        }
    }
}

/// Where the arm's target is after `step` fixed steps: a circle of 0.3 m at 0.2 m/s.
fn circling(step: u32) -> Vec3 {
    let a = 0.2 / 0.3 * step as f32 / 64.0;
    Vec3::new(1.2 + 0.3 * a.cos(), 1.0 + 0.3 * a.sin(), 0.3)
}

#[derive(Component)]
struct Circling;

fn circle(mut step: Local<u32>, mut targets: Query<&mut Transform, With<Circling>>) {
    *step += 1;
    for mut transform in &mut targets {
        transform.translation = circling(*step);
    }
}

/// With the fixed step equal to the frame and the target moved before the solve in the same
/// step, the drawn hand meets it on that frame: no lag by default. A chain that asks for
/// interpolation is drawn a step behind, as documented, and its report says so (`Blended`, the
/// solve converged).
#[test]
fn the_drawn_hand_meets_a_target_moved_before_the_solve_on_that_frame() {
    let misses = |interpolated: bool| {
        let mut app = crate::common::create_app(Duration::from_secs_f64(1.0 / 64.0));
        app.add_systems(FixedUpdate, circle.in_set(IkSystems::First));
        let arm = crate::common::spawn_arm(app.world_mut(), Vec3::ZERO, IkSettings::default());
        let target = app
            .world_mut()
            .spawn((
                Circling,
                Transform::from_translation(circling(0)),
                IkTarget::new(arm.effector),
            ))
            .id();
        if interpolated {
            app.world_mut()
                .entity_mut(arm.effector)
                .insert(IkInterpolation);
        }
        let position =
            |app: &App, e: Entity| app.world().get::<GlobalTransform>(e).unwrap().translation();
        let tolerance = IkSettings::default().tolerance;
        let mut gaps = Vec::new();
        for frame in 0..400 {
            app.update();
            if frame >= 64 {
                let hand = position(&app, arm.effector);
                let gap = hand.distance(position(&app, target));
                gaps.push(gap);
                // The report describes the drawn hand, interpolated or not.
                let report = app.world().get::<IkReport>(arm.effector).unwrap();
                assert_eq!(
                    report.converged(),
                    gap <= tolerance,
                    "frame {frame}, interpolated {interpolated}: {report:?}, {gap} m off"
                );
                assert!(
                    (report.error - gap).abs() < 1e-5,
                    "frame {frame}: {report:?} {gap}"
                );
                assert_eq!(report.solve_status(), StopReason::Converged.into());
            }
        }
        gaps
    };
    let tolerance = IkSettings::default().tolerance;
    let plain = misses(false);
    let on_target = plain.iter().filter(|&&g| g <= tolerance + 1e-5).count();
    assert_eq!(
        on_target,
        plain.len(),
        "{on_target} of {} frames",
        plain.len()
    );
    // Interpolated: a step behind, 0.2 m/s over 1/64 s = 3.1 mm.
    let step = 0.2 / 64.0;
    let interpolated = misses(true);
    let behind = interpolated
        .iter()
        .filter(|&&g| (g - step).abs() < tolerance)
        .count();
    assert!(
        behind * 10 >= interpolated.len() * 9,
        "{behind} of {} frames a step behind",
        interpolated.len()
    );
}

/// 8 cm beyond the limb's reach (0.58 m), circling 5 cm once in 600 frames.
fn beyond_reach(frame: u32) -> Vec3 {
    let a = core::f32::consts::TAU * frame as f32 / 600.0;
    let out = Vec3::new(0.3, -0.4, 0.5).normalize();
    let (side, up) = out.any_orthonormal_pair();
    out * 0.66 + (side * a.cos() + up * a.sin()) * 0.05
}

/// Out of reach, the limb stretches toward the target and follows it: no restart trades the
/// stretched pose for another seed's (the CesiumMan case: a shoulder flipping up to π in a frame
/// on the frames where restarts ran).
#[test]
fn an_out_of_reach_target_is_followed_by_the_stretch_without_pops() {
    let (mut app, limb) = limb_app(1.0, beyond_reach);
    let motion = run(&mut app, &limb, 600);
    assert!(motion.pops.is_empty(), "pops {:?}", motion.pops);
    // Stretched toward it: the hand as near the target as the reach allows, to a millimetre
    // (the elbow's limits are from the animated bend, so it straightens to 0.05 rad past it).
    let bend = Quat::from_rotation_z(ANIMATED_ELBOW + 0.05);
    let reach = (Vec3::X * 0.3 + bend * Vec3::X * 0.28).length();
    let hand = app.world().get::<GlobalTransform>(limb.hand).unwrap();
    let target = app.world().get::<GlobalTransform>(limb.target).unwrap();
    let off = hand.translation().distance(target.translation());
    let best = target.translation().length() - reach;
    assert!(
        off < best + 1e-3,
        "{off} m off, the stretch would be {best}"
    );
}

/// Frames in a cycle of the periodic cases: 2 s, the target at 0.5 Hz, a walk cycle.
const CYCLE: usize = 120;

/// Both joints swing under the IK, once a cycle, as a walk swings an arm.
fn swinging(frame: u32) -> [Quat; 2] {
    let phase = core::f32::consts::TAU * frame as f32 / CYCLE as f32;
    [
        Quat::from_rotation_y(0.4 * phase.sin()) * Quat::from_rotation_z(0.3 * (phase + 0.5).sin()),
        Quat::from_rotation_z(ANIMATED_ELBOW + 0.3 * phase.cos()),
    ]
}

/// Reachable all the way round: 10 cm round a point 0.42 m from the shoulder, once a cycle.
fn circling_hand(frame: u32) -> Vec3 {
    let phase = core::f32::consts::TAU * frame as f32 / CYCLE as f32;
    Vec3::new(0.3, -0.25, 0.15) + 0.1 * (Vec3::Y * phase.cos() + Vec3::Z * phase.sin())
}

fn still_hand(_frame: u32) -> Vec3 {
    Vec3::new(0.3, -0.25, 0.15)
}

/// The drawn upper arm's drift over `motion`: the largest turn from one cycle to the next at
/// the same phase, and from the first cycle's end to the last's (degrees). The first cycle is
/// left out: a limb starts from its rest pose and settles within it.
fn drift(motion: &Motion) -> (f32, f32) {
    let at_cycle: Vec<Vec3> = motion
        .upper_arm
        .iter()
        .step_by(CYCLE)
        .skip(1)
        .copied()
        .collect();
    let degrees = |a: Vec3, b: Vec3| a.angle_between(b).to_degrees();
    let per_cycle = at_cycle
        .windows(2)
        .map(|w| degrees(w[0], w[1]))
        .fold(0.0, f32::max);
    (
        per_cycle,
        degrees(at_cycle[0], at_cycle[at_cycle.len() - 1]),
    )
}

/// Over 30 s, with no pole and no rest pull (the plugin's defaults): a limb layered over a
/// swinging animation keeps the animation's bend, a fixed limb its own, at most 1° a cycle of a
/// periodic target and 2° in all with a still one, no pops. With the bend left free, the same
/// cases drift by degrees a cycle (the elbow of a walking CesiumMan drifted 42° a cycle).
#[test]
fn the_bend_does_not_drift_over_thirty_seconds() {
    type Case = (&'static str, Option<(f32, Animation)>, fn(u32) -> Vec3);
    let cases: [Case; 3] = [
        ("fixed, target circling", None, circling_hand),
        (
            "layered, still target",
            Some((1.0, Animation(swinging))),
            still_hand,
        ),
        (
            "layered, target circling",
            Some((1.0, Animation(swinging))),
            circling_hand,
        ),
    ];
    for (name, layer, path) in cases {
        let frames = 30 * 60 + 1;
        let (mut app, limb) = limb_app_with(layer, path);
        let motion = run(&mut app, &limb, frames);
        let (per_cycle, total) = drift(&motion);
        assert!(motion.pops.is_empty(), "{name}: pops {:?}", motion.pops);
        assert!(
            motion.solved as usize >= CYCLE * 15 - 5,
            "{name}: {motion:?}"
        );
        assert!(
            per_cycle <= 1.0 && total <= 2.0,
            "{name}: {per_cycle}° a cycle, {total}° in all"
        );

        let (mut app, limb) = limb_app_with(layer, path);
        app.world_mut()
            .get_mut::<IkTarget>(limb.target)
            .unwrap()
            .keep_bend = false;
        let (free, _) = drift(&run(&mut app, &limb, frames));
        assert!(
            free > 1.0,
            "{name}: the free bend drifted only {free}° a cycle"
        );
    }
}

/// Still until frame 120, then 0.6 m away at once, still again.
fn jumping(frame: u32) -> Vec3 {
    if frame < 120 {
        Vec3::new(0.3, -0.25, 0.15)
    } else {
        Vec3::new(-0.1, 0.3, 0.35)
    }
}

/// With a speed limit, a target that jumps is followed at that speed: no drawn joint turns
/// faster (over a still animation, or none), the report says `SpeedLimited` while the hand is
/// on its way and what the solve reached beside it, and the hand arrives. Without one, the limb
/// snaps across in a frame or two.
#[test]
fn a_speed_limit_turns_the_limb_toward_a_jumped_target_at_that_speed() {
    const SPEED: f32 = 2.0;
    let per_frame = SPEED * FRAME.as_secs_f32();
    for layer in [None, Some((1.0, Animation(still)))] {
        let name = if layer.is_some() { "layered" } else { "fixed" };
        let (mut app, limb) = limb_app_with(layer, jumping);
        app.world_mut()
            .get_mut::<IkSettings>(limb.hand)
            .unwrap()
            .max_speed = Some(SPEED);
        let motion = run(&mut app, &limb, 400);
        let fastest = motion.turns.iter().flatten().fold(0.0f32, |m, &t| m.max(t));
        assert!(
            fastest <= per_frame * 1.01,
            "{name}: {fastest} rad in a frame"
        );
        assert!(
            motion.misreported.is_empty(),
            "{name}: {:?}",
            motion.misreported.first()
        );
        let limited: Vec<&IkReport> = (motion.reports.iter())
            .filter(|r| r.status == IkStatus::SpeedLimited)
            .collect();
        // The shoulder turns well over a radian: at 2 rad/s, many frames on the way.
        assert!(
            limited.len() > 20,
            "{name}: {} frames limited",
            limited.len()
        );
        assert!(
            limited
                .iter()
                .all(|r| r.solved == Some(StopReason::Converged.into())),
            "{name}: {:?}",
            limited.first()
        );
        let last = motion.reports.last().unwrap();
        assert!(
            last.converged() && last.solved.is_none(),
            "{name}: {last:?}"
        );

        let (mut app, limb) = limb_app_with(layer, jumping);
        let free = run(&mut app, &limb, 400);
        let snap = free.turns.iter().flatten().fold(0.0f32, |m, &t| m.max(t));
        assert!(
            snap > 10.0 * per_frame,
            "{name}: unlimited, only {snap} rad in a frame"
        );
    }
}

/// A fade from the solve to the animation and back over the π crossing: no pop, and every
/// frame's report describes the drawn hand, whatever the weight is on that frame.
#[test]
fn a_fade_is_continuous_and_reported_as_drawn() {
    let (mut app, limb) = limb_app(1.0, round_the_shoulder);
    let mut motions = Vec::new();
    for (to, seconds) in [(0.0, 3.0), (1.0, 2.0)] {
        (app.world_mut().get_mut::<IkLayer>(limb.hand).unwrap()).fade_to(to, seconds);
        motions.push(run(&mut app, &limb, 300));
    }
    for motion in &motions {
        assert!(motion.pops.is_empty(), "pops {:?}", motion.pops);
        assert!(
            motion.misreported.is_empty(),
            "{} frames misreported, first {:?}",
            motion.misreported.len(),
            motion.misreported.first()
        );
    }
    let blended = motions[0]
        .reports
        .iter()
        .filter(|r| r.status == IkStatus::Blended);
    assert!(blended.count() > 100, "the fade out was drawn as a blend");
    let last = motions[1].reports.last().unwrap();
    assert!(last.converged() && last.solved.is_none(), "{last:?}");
}

/// Past the shoulder, 3 cm from it, at 5 mm a frame: inside the limb's inner reach for a few
/// frames, the line from the shoulder to the target turning through half a turn. The limb
/// follows without a pop.
fn past_the_base(frame: u32) -> Vec3 {
    let s = frame as f32 * 0.005 - 0.75;
    Vec3::new(0.03, s, 0.1)
}

#[test]
fn a_target_passing_the_shoulder_is_followed_without_pops() {
    for layer in [None, Some((1.0, Animation(still)))] {
        let (mut app, limb) = limb_app_with(layer, past_the_base);
        let motion = run(&mut app, &limb, 300);
        assert!(
            motion.pops.is_empty(),
            "layered {}: {:?}",
            layer.is_some(),
            motion.pops
        );
        assert!(
            motion.misreported.is_empty(),
            "{:?}",
            motion.misreported.first()
        );
    }
}

/// A limb of hinges layered over a still pose: a yaw without limits at the shoulder, a pitch
/// under it, an elbow.
/// An app whose target follows `path` and whose "animation" (of the [`Bones`] resource's
/// two bones) is `animation`, both each frame before the layered pass.
fn animated_app(path: fn(u32) -> Vec3, animation: fn(u32) -> [Quat; 2]) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, IkPlugin::default()))
        .insert_resource(TimeUpdateStrategy::ManualDuration(FRAME))
        .insert_resource(TargetPath(path))
        .insert_resource(Animation(animation))
        .init_resource::<Frame>()
        .add_systems(Update, (move_target, animate).chain());
    app.finish();
    app.cleanup();
    app
}

fn hinge_limb_app(weight: f32) -> (App, Limb) {
    let mut app = animated_app(round_the_shoulder, still);
    let world = app.world_mut();
    let root = world.spawn(Transform::default()).id();
    let yaw = world
        .spawn((Transform::default(), ChildOf(root), Joint::new(Vec3::Y)))
        .id();
    let pitch = world
        .spawn((
            Transform::default(),
            ChildOf(yaw),
            Joint::new(Vec3::Z).with_limits(-1.5, 1.5),
        ))
        .id();
    let elbow = world
        .spawn((
            Transform::from_xyz(0.3, 0.0, 0.0).with_rotation(Quat::from_rotation_z(ANIMATED_ELBOW)),
            ChildOf(pitch),
            Joint::new(Vec3::Z).with_limits(0.05, 2.6),
        ))
        .id();
    let hand = world
        .spawn((
            Transform::from_xyz(0.28, 0.0, 0.0),
            ChildOf(elbow),
            IkLayer::new(weight),
            IkSettings::default()
                .with_tolerance(TOLERANCE)
                .with_max_iterations(30),
        ))
        .id();
    let target = world
        .spawn((
            Transform::from_translation(round_the_shoulder(0)),
            IkTarget::new(hand),
        ))
        .id();
    // The "animation" writes the yaw (at rest) and the elbow, as it does the ball limb's.
    world.insert_resource(Bones([yaw, elbow]));
    let limb = Limb {
        shoulder: yaw,
        elbow,
        hand,
        target,
    };
    (app, limb)
}

/// A yaw without limits turning the whole way round under a blend: its angle passes ±π, and
/// the blend (which scales the angle) stays continuous rather than flipping to the other side.
#[test]
fn a_blended_hinge_passing_pi_does_not_flip() {
    for weight in [0.5, 1.0] {
        let (mut app, limb) = hinge_limb_app(weight);
        let motion = run(&mut app, &limb, 600);
        assert!(motion.pops.is_empty(), "weight {weight}: {:?}", motion.pops);
        assert!(
            motion.misreported.is_empty(),
            "weight {weight}: {:?}",
            motion.misreported.first()
        );
        assert!(
            motion.solved >= 595,
            "weight {weight}: {} solved",
            motion.solved
        );
        // The yaw went round: its angle is past π, not wrapped back.
        let yaw = app.world().get::<Joint>(limb.shoulder).unwrap().angle;
        assert!(yaw.abs() > 5.0, "weight {weight}: the yaw ended at {yaw}");
    }
}

/// A planar limb's "animation": both hinges about +Z swing once a cycle, the knee bent.
fn planar_swing(frame: u32) -> [Quat; 2] {
    let phase = core::f32::consts::TAU * frame as f32 / CYCLE as f32;
    [
        Quat::from_rotation_z(0.3 * phase.sin()),
        Quat::from_rotation_z(ANIMATED_ELBOW + 0.3 * phase.cos()),
    ]
}

/// Round a point in the limb's plane, 8 cm, once a cycle, and 2 cm off the plane.
fn circling_in_plane(frame: u32) -> Vec3 {
    let phase = core::f32::consts::TAU * frame as f32 / CYCLE as f32;
    Vec3::new(0.38, 0.2, 0.02) + 0.08 * Vec3::new(phase.cos(), phase.sin(), 0.0)
}

/// Two hinges about parallel axes layered over an animation that swings both: solved in closed
/// form every frame (one pass, on the target's projection into the plane, to rounding), the
/// knee on the animation's side, no pops, every report as drawn.
#[test]
fn a_planar_limb_over_an_animation_is_solved_in_closed_form_without_pops() {
    let mut app = animated_app(circling_in_plane, planar_swing);
    let world = app.world_mut();
    let root = world.spawn(Transform::default()).id();
    let hip = world
        .spawn((Transform::default(), ChildOf(root), Joint::new(Vec3::Z)))
        .id();
    let knee = world
        .spawn((
            Transform::from_xyz(0.3, 0.0, 0.0).with_rotation(Quat::from_rotation_z(ANIMATED_ELBOW)),
            ChildOf(hip),
            Joint::new(Vec3::Z),
        ))
        .id();
    let foot = world
        .spawn((
            Transform::from_xyz(0.28, 0.0, 0.0),
            ChildOf(knee),
            IkLayer::new(1.0),
            IkSettings::default().with_tolerance(TOLERANCE),
        ))
        .id();
    let target = world
        .spawn((
            Transform::from_translation(circling_in_plane(0)),
            IkTarget::new(foot),
        ))
        .id();
    world.insert_resource(Bones([hip, knee]));
    // The report is judged against the tolerance, which the 2 cm off the plane exceeds: the
    // drawn foot is measured against the target's projection instead, below.
    let mut worst = 0.0f32;
    let mut pops = Vec::new();
    let mut last: Option<[Quat; 2]> = None;
    for frame in 0..(3 * CYCLE as u32) {
        app.update();
        let world = app.world();
        let report = *world.get::<IkReport>(foot).unwrap();
        assert_eq!(report.iterations, 1, "frame {frame}: {report:?}");
        let drawn = world.get::<GlobalTransform>(foot).unwrap().translation();
        let goal = world.get::<GlobalTransform>(target).unwrap().translation();
        let in_plane = drawn.distance(goal.with_z(0.0));
        worst = worst.max(in_plane);
        assert!(
            (report.error - drawn.distance(goal)).abs() < 1e-6,
            "frame {frame}"
        );
        // The knee bends the animation's way: the knee hinge's drawn angle stays positive.
        let local = world.get::<Transform>(knee).unwrap().rotation;
        let (axis, angle) = local.to_axis_angle();
        assert!(
            axis.z * angle > 0.05,
            "frame {frame}: the knee at {}",
            axis.z * angle
        );
        let locals = [hip, knee].map(|e| world.get::<Transform>(e).unwrap().rotation);
        if let Some(was) = last {
            let turn = rotation_angle(was[0], locals[0]).max(rotation_angle(was[1], locals[1]));
            if turn > POP_TURN {
                pops.push((frame, turn));
            }
        }
        last = Some(locals);
    }
    assert!(pops.is_empty(), "{pops:?}");
    // Measured: 9.5e-8 m from the target's projection at worst.
    assert!(worst < 1e-5, "{worst}");
}

/// A neck's "animation": a nod and a turn, once a cycle.
fn nodding(frame: u32) -> [Quat; 2] {
    let phase = core::f32::consts::TAU * frame as f32 / CYCLE as f32;
    [
        Quat::from_rotation_y(0.3 * phase.sin()) * Quat::from_rotation_x(0.2 * phase.cos()),
        Quat::IDENTITY,
    ]
}

/// A gaze point 0.3 m ahead of the neck circling 10 cm, once a cycle: on the sphere the gaze
/// point can reach, within the neck's cone.
fn looked_at(frame: u32) -> Vec3 {
    let phase = core::f32::consts::TAU * frame as f32 / CYCLE as f32;
    let direction = Vec3::new(0.1 * phase.cos(), 0.1 * phase.sin() + 0.05, 0.3).normalize();
    Vec3::new(0.0, 1.5, 0.0) + 0.3 * direction
}

/// A lone ball neck layered over a nodding animation, its gaze point reaching for a target
/// circling in front: aimed in closed form every frame, on target, no pops, and the same drawn
/// neck at the same phase of every cycle (the roll about the line of sight does not wander).
#[test]
fn a_lone_ball_neck_is_aimed_every_frame_and_its_roll_does_not_wander() {
    let mut app = animated_app(looked_at, nodding);
    let world = app.world_mut();
    let root = world.spawn(Transform::from_xyz(0.0, 1.5, 0.0)).id();
    let neck = world
        .spawn((
            Transform::default(),
            ChildOf(root),
            Joint::ball(Vec3::Y).with_swing(1.0),
        ))
        .id();
    let gaze = world
        .spawn((
            Transform::from_xyz(0.0, 0.0, 0.3),
            ChildOf(neck),
            IkLayer::new(1.0),
            IkSettings::default().with_tolerance(TOLERANCE),
        ))
        .id();
    let target = world
        .spawn((
            Transform::from_translation(looked_at(0)),
            IkTarget::new(gaze),
        ))
        .id();
    let spare = world.spawn(Transform::default()).id();
    world.insert_resource(Bones([neck, spare]));
    let mut at_phase = Vec::new();
    let mut last: Option<Quat> = None;
    let mut worst = 0.0f32;
    for frame in 0..(4 * CYCLE as u32) {
        app.update();
        let world = app.world();
        let report = *world.get::<IkReport>(gaze).unwrap();
        assert_eq!(report.iterations, 1, "frame {frame}: {report:?}");
        let drawn = world.get::<GlobalTransform>(gaze).unwrap().translation();
        let goal = world.get::<GlobalTransform>(target).unwrap().translation();
        worst = worst.max(drawn.distance(goal));
        let local = world.get::<Transform>(neck).unwrap().rotation;
        if let Some(was) = last {
            assert!(rotation_angle(was, local) < POP_TURN, "frame {frame}");
        }
        last = Some(local);
        if frame % CYCLE as u32 == 7 {
            at_phase.push(local);
        }
    }
    // Measured: 6.1e-8 m from the target at worst; the neck's drawn rotation the same at every
    // cycle's phase to 8.6e-8 rad.
    assert!(worst < 1e-5, "{worst}");
    for pair in at_phase.windows(2) {
        assert!(rotation_angle(pair[0], pair[1]) < 1e-4, "{at_phase:?}");
    }
}
