//! The solver runs in the fixed schedule, rendering interpolates between its results, runs are
//! deterministic, and the plugin's systems have no ordering ambiguities.

use std::time::Duration;

use bevy::ecs::schedule::{LogLevel, ScheduleBuildSettings, ScheduleLabel};
use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;

use crate::common::*;

#[derive(Resource, Default)]
struct FixedRuns(u64);

fn count_fixed_runs(mut runs: ResMut<FixedRuns>) {
    runs.0 += 1;
}

/// An entity that moves every fixed step, so the arm keeps turning.
#[derive(Component)]
struct Swinging;

fn swing(time: Res<Time>, mut movers: Query<&mut Transform, With<Swinging>>) {
    let t = time.elapsed_secs();
    for mut transform in &mut movers {
        transform.translation = Vec3::new(1.2 * t.cos(), 1.0 + 0.5 * t.sin(), 1.2 * t.sin());
    }
}

fn swinging_app(frame: Duration) -> (App, Arm) {
    let mut app = create_app(frame);
    app.add_systems(FixedUpdate, swing.in_set(IkSystems::First));
    let arm = spawn_arm(app.world_mut(), Vec3::ZERO, IkSettings::default());
    app.world_mut()
        .spawn((Swinging, Transform::default(), IkTarget::new(arm.effector)));
    (app, arm)
}

#[test]
fn the_solver_runs_once_per_fixed_step_not_per_frame() {
    // 60 frames a second against the default 64 Hz fixed clock.
    let (mut app, arm) = swinging_app(Duration::from_secs_f64(1.0 / 60.0));
    app.init_resource::<FixedRuns>()
        .add_systems(FixedUpdate, count_fixed_runs);
    for _ in 0..120 {
        app.update();
    }
    let fixed_runs = app.world().resource::<FixedRuns>().0;
    let steps = report(app.world(), arm.effector).steps;
    assert_eq!(steps, fixed_runs, "one solver step per fixed run");
    assert!(
        (126..=128).contains(&steps),
        "two seconds at 64 Hz is about 128 fixed steps, got {steps} (over 120 frames)"
    );
}

#[test]
fn rendered_rotations_are_interpolated_between_the_last_two_steps() {
    // Several frames per fixed step, so most frames land between two steps.
    let (mut app, arm) = swinging_app(Duration::from_secs_f64(1.0 / 200.0));
    app.world_mut()
        .entity_mut(arm.effector)
        .insert(IkInterpolation);
    let mut strictly_between = 0;
    for _ in 0..400 {
        app.update();
        let world = app.world();
        let fraction = world.resource::<Time<Fixed>>().overstep_fraction();
        for &joint in &arm.joints {
            let pose = world.get::<JointPose>(joint).unwrap();
            let shown = world.get::<Transform>(joint).unwrap().rotation;
            let expected = pose.previous.slerp(pose.current, fraction);
            assert!(
                same_rotation(shown, expected, 1e-5),
                "the rendered rotation {shown} is not slerp({}, {}, {fraction})",
                pose.previous,
                pose.current
            );
            let step = rotation_angle(pose.previous, pose.current);
            if step > 1e-4 && fraction > 0.05 && fraction < 0.95 {
                let from_previous = rotation_angle(pose.previous, shown);
                assert!(
                    (from_previous - fraction * step).abs() < 1e-5 + 1e-3 * step,
                    "{from_previous} from the previous rotation, expected {fraction} × {step}"
                );
                strictly_between += 1;
            }
        }
    }
    assert!(
        strictly_between > 100,
        "only {strictly_between} frames between two steps"
    );

    // Switched off, the rendered rotation is the solved one, from that frame on.
    app.world_mut()
        .entity_mut(arm.effector)
        .remove::<IkInterpolation>();
    for _ in 0..10 {
        app.update();
        for &joint in &arm.joints {
            let world = app.world();
            let pose = world.get::<JointPose>(joint).unwrap();
            assert_eq!(
                world.get::<Transform>(joint).unwrap().rotation,
                pose.current
            );
        }
    }
}

#[test]
fn the_interpolation_pair_holds_the_last_two_steps_rotations_also_once_the_arm_stops() {
    let mut app = create_app(Duration::from_millis(16));
    let arm = spawn_arm(app.world_mut(), Vec3::ZERO, IkSettings::default());
    let target = app
        .world_mut()
        .spawn((
            Transform::from_xyz(1.2, 1.0, 0.3),
            IkTarget::new(arm.effector),
        ))
        .id();
    let drawn = |world: &World| {
        arm.joints
            .map(|j| world.get::<Transform>(j).unwrap().rotation)
    };
    let mut last = drawn(app.world());
    let mut moved = 0;
    for step in 0..40 {
        // The target moves for a while, then stands still: the arm settles and stops.
        if step < 15 {
            let t = step as f32 * 0.1;
            app.world_mut()
                .get_mut::<Transform>(target)
                .unwrap()
                .translation = Vec3::new(1.2 * t.cos(), 1.0 + 0.3 * t.sin(), 1.2 * t.sin());
        }
        fixed_steps(&mut app, 1);
        let world = app.world();
        let now = drawn(world);
        for (k, &joint) in arm.joints.iter().enumerate() {
            let pose = world.get::<JointPose>(joint).unwrap();
            assert_eq!(
                pose.current, now[k],
                "step {step}: joint {k}'s current rotation"
            );
            assert_eq!(
                pose.previous, last[k],
                "step {step}: joint {k}'s previous rotation"
            );
            moved += usize::from(now[k] != last[k]);
        }
        last = now;
    }
    assert!(moved > 20, "the arm hardly moved ({moved} joint turns)");
}

#[test]
fn inside_the_fixed_schedule_transforms_hold_the_solved_rotation() {
    #[derive(Resource, Default)]
    struct Mismatches(u32);
    let (mut app, arm) = swinging_app(Duration::from_secs_f64(1.0 / 200.0));
    let joints = arm.joints;
    app.init_resource::<Mismatches>().add_systems(
        FixedUpdate,
        (move |query: Query<(&Transform, &JointPose)>, mut bad: ResMut<Mismatches>| {
            for joint in joints {
                let (transform, pose) = query.get(joint).unwrap();
                if transform.rotation != pose.current {
                    bad.0 += 1;
                }
            }
        })
        .in_set(IkSystems::First),
    );
    for _ in 0..200 {
        app.update();
    }
    assert_eq!(app.world().resource::<Mismatches>().0, 0);
}

#[test]
fn two_identical_runs_are_bit_identical() {
    let run = || {
        let (mut app, arm) = swinging_app(Duration::from_secs_f64(1.0 / 60.0));
        let mut trace = Vec::new();
        for _ in 0..300 {
            app.update();
            trace.extend(
                rotations(app.world(), &arm)
                    .iter()
                    .flat_map(|q| q.to_array())
                    .map(f32::to_bits),
            );
        }
        trace
    };
    assert!(run() == run(), "two identical runs diverged");
}

#[test]
fn the_plugin_schedules_have_no_ambiguities() {
    let (mut app, _arm) = swinging_app(Duration::from_secs_f64(1.0 / 60.0));
    for label in [FixedUpdate.intern(), RunFixedMainLoop.intern()] {
        app.edit_schedule(label, |schedule| {
            schedule.set_build_settings(ScheduleBuildSettings {
                ambiguity_detection: LogLevel::Error,
                ..default()
            });
        });
    }
    // Building a schedule with an ambiguity under `LogLevel::Error` panics.
    for _ in 0..5 {
        app.update();
    }
}
