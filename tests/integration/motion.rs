//! Motion judged over many frames, on the pose drawn after propagation: a joint the IK turns
//! must not pop (turn more than 0.3 rad in one frame while its target moved less than 1 cm),
//! and each frame's report must say what is drawn.

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_jacobian_ik::prelude::*;

use crate::common::rotation_angle;

const FRAME: Duration = Duration::from_nanos(16_666_667);
/// A pop: an IK joint turning more than this in one frame (radians)...
const POP_TURN: f32 = 0.3;
/// ...while its target moved less than this (metres).
const POP_TARGET_MOVE: f32 = 0.01;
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

#[derive(Resource)]
struct TargetPath(fn(u32) -> Vec3);

#[derive(Resource, Default)]
struct Frame(u32);

fn animate(bones: Res<Bones>, mut transforms: Query<&mut Transform>) {
    let [shoulder, elbow] = bones.0;
    if let Ok(mut t) = transforms.get_mut(shoulder) {
        t.rotation = Quat::IDENTITY;
    }
    if let Ok(mut t) = transforms.get_mut(elbow) {
        t.rotation = Quat::from_rotation_z(ANIMATED_ELBOW);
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
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, IkPlugin::default()))
        .insert_resource(TimeUpdateStrategy::ManualDuration(FRAME))
        .insert_resource(TargetPath(path))
        .init_resource::<Frame>()
        .add_systems(Update, (animate, move_target));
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
    let mut last: Option<([Quat; 2], Vec3)> = None;
    for frame in 0..frames {
        app.update();
        let rotations = [limb.shoulder, limb.elbow].map(|e| drawn(app, e).rotation);
        let target = drawn(app, limb.target).translation;
        if let Some((before, target_before)) = last
            && target.distance(target_before) < POP_TARGET_MOVE
        {
            for (k, name) in ["shoulder", "elbow"].into_iter().enumerate() {
                let turn = rotation_angle(before[k], rotations[k]);
                if turn > POP_TURN {
                    motion.pops.push((frame, name, turn));
                }
            }
        }
        last = Some((rotations, target));
        let report = *app.world().get::<IkReport>(limb.hand).expect("a report");
        let off = drawn(app, limb.hand).translation.distance(target);
        if frame > 0 && report.converged() != (off <= TOLERANCE) {
            motion.misreported.push((frame, report.status, off));
        }
        motion.solved += u32::from(report.solve_status() == StopReason::Converged.into());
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
/// interpolation is drawn a step behind, as documented.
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
        let mut gaps = Vec::new();
        for frame in 0..400 {
            app.update();
            if frame >= 64 {
                let hand = position(&app, arm.effector);
                gaps.push(hand.distance(position(&app, target)));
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
