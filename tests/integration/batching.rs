//! The plugin's batched, parallel solve against its one-by-one solve: the same scene, stepped
//! with [`IkExecution`]'s batching and chunking on and off, gives the same joint `Transform`s,
//! angles and reports, to the bit, every step. (Small chunks make several tasks whatever the
//! size of the compute pool, which is the process's and set by whichever test starts first.)

use bevy::prelude::*;
use bevy_jacobian_ik::IkExecution;
use bevy_jacobian_ik::prelude::*;

use crate::common::{LENGTHS, bits, fixed_steps, random_angles, spawn_arm};

fn app(execution: IkExecution) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, IkPlugin::default()))
        .insert_resource(execution);
    app.finish();
    app.cleanup();
    app
}

/// What the scene's targets do each step.
#[derive(Component)]
struct Orbit {
    centre: Vec3,
    radius: f32,
    phase: f32,
}

/// Arms of every kind the solve pass meets: plain arms (the lanes' kind) with other bone
/// lengths, tilted and scaled roots and random starts, arms with limits, with weights, with a
/// pole, with a transpose or a one-iteration budget, a loose tolerance, a disabled one,
/// still targets, targets under another entity, targets out of reach, a NaN target, and a
/// second effector on a shared joint (a group). (Still targets and loose tolerances are what
/// ends kept chains' steps early.)
fn scene(world: &mut World) -> Vec<Entity> {
    let mut seed = 17u64;
    let mut effectors = Vec::new();
    for i in 0..600 {
        let origin = Vec3::new((i % 25) as f32 * 4.0, 0.0, (i / 25) as f32 * 4.0);
        let settings = match i % 13 {
            5 => IkSettings::from(Method::JacobianTranspose),
            7 => IkSettings::default().with_max_iterations(1),
            _ if i % 7 == 2 => IkSettings::default().with_tolerance(0.03),
            _ => IkSettings::default(),
        };
        let arm = spawn_arm(world, origin, settings);
        if i % 4 == 1 {
            // Another frame above the arm: tilted, scaled.
            world.entity_mut(arm.root).insert(
                Transform::from_translation(origin)
                    .with_rotation(Quat::from_rotation_x(0.3 + 0.01 * i as f32))
                    .with_scale(Vec3::splat(1.5)),
            );
        }
        for (&joint, angle) in arm.joints.iter().zip(random_angles(&mut seed)) {
            world.get_mut::<Joint>(joint).unwrap().angle = 0.5 * angle;
        }
        if i % 3 == 2 {
            // Other bone lengths.
            world
                .get_mut::<Transform>(arm.joints[3])
                .unwrap()
                .translation
                .x = 0.5;
        }
        match i % 11 {
            3 => {
                let joint = Joint::new(Vec3::Z).with_limits(-0.4, 0.4);
                world.entity_mut(arm.joints[2]).insert(joint);
            }
            4 => {
                world.get_mut::<Joint>(arm.joints[1]).unwrap().weight = 0.5;
            }
            _ => {}
        }
        if i == 77 {
            world.get_mut::<IkSettings>(arm.effector).unwrap().enabled = false;
        }
        if i % 50 == 9 {
            // A second effector hanging off the elbow: the two chains share joints.
            let extra = world
                .spawn((
                    IkEffector::default(),
                    IkSettings::default(),
                    Transform::from_xyz(0.3, 0.2, 0.0),
                    ChildOf(arm.joints[2]),
                ))
                .id();
            world.spawn((
                IkTarget::new(extra),
                Transform::from_translation(origin + Vec3::new(0.5, 1.2, 0.3)),
            ));
            effectors.push(extra);
        }
        let reach: f32 = LENGTHS.iter().sum();
        let radius = match i {
            101 => f32::NAN,
            _ if i % 17 == 4 => 1.4 * reach,
            _ if i % 23 == 8 => 0.0,
            _ => 0.9,
        };
        let mut target = IkTarget::new(arm.effector);
        if i % 19 == 6 {
            let pole = world
                .spawn(Transform::from_translation(
                    origin + Vec3::new(0.0, 3.0, 2.0),
                ))
                .id();
            target = target.with_pole(pole);
        }
        let target = world
            .spawn((
                target,
                Orbit {
                    centre: origin + Vec3::new(0.3, 1.0, 0.0),
                    radius,
                    phase: i as f32,
                },
                Transform::from_translation(origin + Vec3::new(1.2, 1.2, 0.0)),
            ))
            .id();
        if i % 29 == 3 {
            // A target hung under another entity, turned and moved.
            let carrier = world
                .spawn(
                    Transform::from_xyz(0.1, 0.2, -0.1).with_rotation(Quat::from_rotation_y(0.2)),
                )
                .id();
            world.entity_mut(target).insert(ChildOf(carrier));
        }
        effectors.push(arm.effector);
    }
    effectors
}

fn move_targets(world: &mut World, step: usize) {
    let t = step as f32 / 64.0;
    let mut targets = world.query::<(&Orbit, &mut Transform)>();
    for (orbit, mut transform) in targets.iter_mut(world) {
        let a = 1.3 * t + orbit.phase;
        transform.translation =
            orbit.centre + orbit.radius * Vec3::new(a.cos(), 0.3 * (2.0 * a).sin(), a.sin());
    }
}

/// Every entity's `Transform` and `Joint` angle, and every effector's report, as bits.
fn snapshot(world: &mut World) -> Vec<(Entity, [u32; 10], Option<u32>)> {
    let mut all = world.query::<(Entity, &Transform, Option<&Joint>)>();
    let mut out: Vec<_> = all
        .iter(world)
        .map(|(e, t, j)| (e, bits(t), j.map(|j| j.angle.to_bits())))
        .collect();
    out.sort_by_key(|(e, ..)| *e);
    out
}

/// An effector's report (its status, then iterations, error and rotation error as bits, then
/// its step count) and the target its chain was given, as bits.
type ReportBits = (IkStatus, [u32; 3], u64, Option<[u32; 3]>);

/// Every effector's [`ReportBits`].
fn reports(world: &World, effectors: &[Entity]) -> Vec<ReportBits> {
    effectors
        .iter()
        .map(|&e| {
            let r = world.get::<IkReport>(e).unwrap();
            let target = world.get::<IkChain>(e).unwrap().target();
            (
                r.status,
                [r.iterations, r.error.to_bits(), r.rotation_error.to_bits()],
                r.steps,
                target.map(|t| t.to_array().map(f32::to_bits)),
            )
        })
        .collect()
}

#[test]
fn batched_parallel_solves_write_what_one_by_one_solves_write() {
    let batched = IkExecution {
        batching: true,
        min_chunk: 16,
    };
    let alone = IkExecution {
        batching: false,
        min_chunk: usize::MAX,
    };
    let mut apps = [app(batched), app(alone)];
    let effectors: Vec<Vec<Entity>> = apps.iter_mut().map(|a| scene(a.world_mut())).collect();
    assert_eq!(effectors[0], effectors[1], "the same scene in both");
    let mut lane_solves = 0;
    let mut solved_in_lanes_kind = 0;
    let mut ended_at_once = 0;
    for step in 0..40 {
        for app in &mut apps {
            move_targets(app.world_mut(), step);
            fixed_steps(app, 1);
        }
        let [a, b] = &mut apps;
        assert!(
            snapshot(a.world_mut()) == snapshot(b.world_mut()),
            "step {step}: a Transform or an angle differs"
        );
        assert_eq!(
            reports(a.world(), &effectors[0]),
            reports(b.world(), &effectors[1]),
            "step {step}: a report differs"
        );
        // And what both draw is each joint's own rotation at its angle, to the bit (the solves
        // work the rotations out from their copies of the joints).
        let mut joints = a.world_mut().query::<(Entity, &Joint, &Transform)>();
        for (entity, joint, transform) in joints.iter(a.world()) {
            let rotation = joint.rotation();
            let drawn = rotation / rotation.length_squared().sqrt();
            assert_eq!(
                transform.rotation.to_array().map(f32::to_bits),
                drawn.to_array().map(f32::to_bits),
                "step {step}: joint {entity} is drawn at another rotation than its angle's"
            );
        }
        for &effector in &effectors[0] {
            let world = a.world();
            let chain = world.get::<IkChain>(effector).unwrap();
            let report = world.get::<IkReport>(effector).unwrap();
            if report.status == IkStatus::Stopped(StopReason::Converged) && report.iterations == 0 {
                ended_at_once += 1;
            }
            if chain.chain().fits_lanes() && report.iterations > 0 {
                lane_solves += 1;
                if !chain.grouped() {
                    solved_in_lanes_kind += 1;
                }
            }
        }
    }
    // What the comparison covers: most steps solve hundreds of lane-shaped arms, and the other
    // kinds (limits, weights, poles, groups, other methods, bad input) are in the scene.
    assert!(
        solved_in_lanes_kind > 5_000,
        "{solved_in_lanes_kind} solves of lane-shaped arms ({lane_solves} with grouped ones)"
    );
    // And kept chains whose step ended at once, their target still within tolerance.
    assert!(ended_at_once > 1_500, "{ended_at_once} steps ended at once");
    let world = apps[0].world();
    let kinds = |f: &dyn Fn(&IkReport, &IkChain) -> bool| {
        effectors[0]
            .iter()
            .filter(|&&e| f(world.get(e).unwrap(), world.get(e).unwrap()))
            .count()
    };
    assert!(kinds(&|_, c| c.grouped()) >= 24, "grouped chains");
    assert!(kinds(&|r, _| r.status == IkStatus::Disabled) == 1);
    assert!(kinds(&|_, c| !c.chain().fits_lanes() && !c.joints().is_empty()) > 100);
}

/// What the limbs' "animation" does each frame: the shoulder swings, the elbow bends.
#[derive(Component)]
struct Swing {
    rest: Quat,
    axis: Vec3,
    phase: f32,
}

fn swing(time: Res<Time>, mut bones: Query<(&Swing, &mut Transform)>) {
    let t = time.elapsed_secs();
    for (swing, mut transform) in &mut bones {
        let angle = 0.4 * (2.0 * t + swing.phase).sin();
        transform.rotation = swing.rest * Quat::from_axis_angle(swing.axis, angle);
    }
}

/// Two-bone limbs of every kind the limbs' lanes meet (a ball and a hinge, and some hinge
/// pairs), half in the fixed pass and
/// half layered over the swinging bones (at weight 1 or 0.6): with a pole or the kept bend,
/// elbows with limits or free (a free elbow's angle is kept continuous over the animation),
/// cones on some shoulders, a twist range on others, a speed limit, targets out of reach or
/// inside the inner reach, a NaN target. Returns the effectors.
fn limb_scene(world: &mut World) -> Vec<Entity> {
    let mut effectors = Vec::new();
    for i in 0..240 {
        let origin = Vec3::new((i % 16) as f32, 0.0, (i / 16) as f32);
        let layered = i % 2 == 1;
        let root = world.spawn(Transform::from_translation(origin)).id();
        let mut ball = Joint::ball(Vec3::Y);
        match i % 9 {
            2 => ball = ball.with_swing(0.6),
            4 => ball = ball.with_limits(-0.3, 0.3),
            // A hinge pair: the shoulder a hinge about the elbow's axis.
            6 => ball = Joint::new(Vec3::X),
            _ => {}
        }
        let tilt = Quat::from_rotation_z(0.05 * (i % 7) as f32);
        let shoulder = world
            .spawn((Transform::from_rotation(tilt), ChildOf(root), ball))
            .id();
        let mut hinge = Joint::new(Vec3::X);
        if i % 3 != 0 {
            hinge = hinge.with_limits(0.0, 2.6);
        }
        let bent = Quat::from_rotation_x(0.5);
        let elbow = world
            .spawn((
                Transform::from_xyz(0.0, 0.3, 0.0).with_rotation(bent),
                ChildOf(shoulder),
                hinge,
            ))
            .id();
        let mut settings = IkSettings::default().with_tolerance(1e-4);
        if i % 11 == 5 {
            settings = settings.with_max_speed(2.0);
        }
        let hand = world
            .spawn((
                Transform::from_xyz(0.0, 0.25 + 0.001 * i as f32, 0.0),
                ChildOf(elbow),
                IkEffector::default(),
                settings,
            ))
            .id();
        if layered {
            let weight = if i % 4 == 1 { 1.0 } else { 0.6 };
            world.entity_mut(hand).insert(IkLayer::new(weight));
            world.entity_mut(shoulder).insert(Swing {
                rest: tilt,
                axis: Vec3::Z,
                phase: i as f32,
            });
            world.entity_mut(elbow).insert(Swing {
                rest: bent,
                axis: Vec3::X,
                phase: 0.5 * i as f32,
            });
        }
        let radius = match i % 13 {
            3 => 1.2,
            7 => 0.0,
            _ => 0.08,
        };
        let centre = match i % 13 {
            7 => origin + Vec3::new(0.0, 0.02, 0.0),
            _ => origin + Vec3::new(0.0, 0.35, 0.25),
        };
        let mut target = IkTarget::new(hand);
        if i % 5 == 0 {
            let pole = world
                .spawn(Transform::from_translation(
                    origin + Vec3::new(0.0, 0.3, -1.0),
                ))
                .id();
            target = target.with_pole(pole);
        }
        world.spawn((
            target,
            Orbit {
                centre,
                radius: if i == 101 { f32::NAN } else { radius },
                phase: i as f32,
            },
            Transform::from_translation(centre),
        ));
        effectors.push(hand);
    }
    effectors
}

#[test]
fn limbs_solved_four_at_a_time_write_what_one_by_one_solves_write() {
    let build = |execution: IkExecution| {
        let mut app = app(execution);
        app.insert_resource(bevy::time::TimeUpdateStrategy::ManualDuration(
            core::time::Duration::from_secs_f32(1.0 / 60.0),
        ))
        .add_systems(Update, swing);
        app
    };
    let mut apps = [
        build(IkExecution {
            batching: true,
            min_chunk: 16,
        }),
        build(IkExecution {
            batching: false,
            min_chunk: usize::MAX,
        }),
    ];
    let effectors: Vec<Vec<Entity>> = apps.iter_mut().map(|a| limb_scene(a.world_mut())).collect();
    assert_eq!(effectors[0], effectors[1], "the same scene in both");
    let (mut one_pass, mut others) = (0, 0);
    for frame in 0..90 {
        for app in &mut apps {
            move_targets(app.world_mut(), frame);
            app.update();
        }
        let [a, b] = &mut apps;
        assert!(
            snapshot(a.world_mut()) == snapshot(b.world_mut()),
            "frame {frame}: a Transform or an angle differs"
        );
        assert_eq!(
            reports(a.world(), &effectors[0]),
            reports(b.world(), &effectors[1]),
            "frame {frame}: a report differs"
        );
        for &effector in &effectors[0] {
            let report = a.world().get::<IkReport>(effector).unwrap();
            if report.iterations == 1 && report.status == IkStatus::Stopped(StopReason::Converged) {
                one_pass += 1;
            } else {
                others += 1;
            }
        }
    }
    // What the comparison covers: most chain-frames are closed-form solves (the lanes' work),
    // and the others (out of reach, limits, speed limits, bad input) are there too.
    // Measured: 12,766 one-pass convergences and 8,834 others in 21,600 chain-frames.
    assert!(one_pass > 10_000, "{one_pass} one-pass solves");
    assert!(others > 2_000, "{others} other chain-frames");
}
