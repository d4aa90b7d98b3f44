//! `IkRig` on hand-spawned hierarchies with arbitrary bone frames: axes given in the model's
//! frame, an effector point offset from its bone, bones that appear late.

use std::time::Duration;

use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;

use crate::common::{create_app, fixed_steps};

/// A leg whose bones have odd frames (as model files do), below a turned rig root:
/// hip → knee → ankle, each bone's rotation arbitrary.
fn spawn_leg(world: &mut World) -> (Entity, [Entity; 3]) {
    let root = world
        .spawn(Transform::from_rotation(Quat::from_euler(
            EulerRot::YXZ,
            0.7,
            -0.2,
            0.4,
        )))
        .id();
    let hip = world
        .spawn((
            Name::new("hip"),
            Transform::from_xyz(0.1, 1.0, 0.0).with_rotation(Quat::from_euler(
                EulerRot::XYZ,
                1.9,
                -0.6,
                2.3,
            )),
            ChildOf(root),
        ))
        .id();
    let knee = world
        .spawn((
            Name::new("knee"),
            Transform::from_xyz(0.0, 0.45, 0.05).with_rotation(Quat::from_euler(
                EulerRot::ZXY,
                -2.4,
                0.3,
                1.1,
            )),
            ChildOf(hip),
        ))
        .id();
    let ankle = world
        .spawn((
            Name::new("ankle"),
            Transform::from_xyz(0.02, -0.4, 0.1).with_rotation(Quat::from_euler(
                EulerRot::XZY,
                0.8,
                2.9,
                -1.7,
            )),
            ChildOf(knee),
        ))
        .id();
    (root, [hip, knee, ankle])
}

fn global(app: &App, entity: Entity) -> GlobalTransform {
    *app.world()
        .get::<GlobalTransform>(entity)
        .expect("an entity")
}

#[test]
fn axes_in_the_model_frame_and_an_offset_effector_bind_on_arbitrary_bone_frames() {
    let mut app = create_app(Duration::from_secs_f64(1.0 / 60.0));
    let (root, bones) = spawn_leg(app.world_mut());
    // The sole: ahead of and below the ankle, in the ankle bone's own (odd) frame.
    let sole = Vec3::new(0.05, -0.08, 0.12);
    // All three bend about the model's X: a leg in the plane across it.
    let rig = IkRig::new(
        ["hip", "knee", "ankle"].map(|name| RigJoint::in_model_space(name, Vec3::X)),
        "ankle",
    )
    .with_effector_offset(sole);
    app.world_mut().entity_mut(root).insert(rig);
    app.update();
    let status = app.world().get::<IkRigStatus>(root).unwrap().clone();
    let IkRigStatus::Bound { joints, effector } = status else {
        panic!("{status:?}");
    };
    assert_eq!(joints, bones);
    // The effector point is a new entity below the ankle, at the offset.
    assert_eq!(
        app.world().get::<ChildOf>(effector).unwrap().parent(),
        bones[2]
    );
    assert_eq!(
        app.world().get::<Transform>(effector).unwrap().translation,
        sole
    );
    // Each axis, in its bone's frame, is the model's X: checked against the propagated frames.
    let root_rotation = global(&app, root).rotation();
    for bone in bones {
        let in_model = root_rotation.inverse() * global(&app, bone).rotation();
        let axis = app.world().get::<Joint>(bone).unwrap().axis;
        assert!(
            (in_model * axis).abs_diff_eq(Vec3::X, 1e-5),
            "{bone}: the axis is {} in the model",
            in_model * axis
        );
    }

    // A target the leg can reach by turning the hip about the model's X.
    let model_x = root_rotation * Vec3::X;
    let hip = global(&app, bones[0]).translation();
    let start = global(&app, effector).translation();
    let target = hip + Quat::from_axis_angle(model_x, 0.4) * (start - hip);
    app.world_mut()
        .spawn((Transform::from_translation(target), IkTarget::new(effector)));
    fixed_steps(&mut app, 30);
    app.update();
    let report = *app.world().get::<IkReport>(effector).unwrap();
    assert!(report.converged(), "{report:?}");
    let reached = global(&app, effector).translation();
    assert!(reached.distance(target) <= 2e-3, "{reached} vs {target}");
    // Every joint turned about the model's X: the sole stays in its plane across X.
    assert!(
        ((reached - hip).dot(model_x) - (start - hip).dot(model_x)).abs() < 1e-4,
        "the sole left the plane across the model's X"
    );
}

#[test]
fn a_rig_waits_for_a_bone_that_appears_late_then_binds() {
    let mut app = create_app(Duration::from_secs_f64(1.0 / 60.0));
    let (root, bones) = spawn_leg(app.world_mut());
    let rig = IkRig::new(
        ["hip", "knee", "ankle"].map(|name| RigJoint::new(name, Vec3::Z)),
        "toe",
    );
    app.world_mut().entity_mut(root).insert(rig);
    for _ in 0..3 {
        app.update();
        assert_eq!(
            *app.world().get::<IkRigStatus>(root).unwrap(),
            IkRigStatus::Waiting
        );
    }
    let toe = app
        .world_mut()
        .spawn((
            Name::new("toe"),
            Transform::from_xyz(0.0, 0.1, 0.0),
            ChildOf(bones[2]),
        ))
        .id();
    app.update();
    assert_eq!(
        *app.world().get::<IkRigStatus>(root).unwrap(),
        IkRigStatus::Bound {
            joints: bones.to_vec(),
            effector: toe
        }
    );
}
