//! The scene: the skinned arm (and its translucent twin), ground, light, an orbit camera, the
//! target and a drone, the gameplay entity the arm can follow.

use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll};
use bevy::prelude::*;
use bevy::world_serialization::WorldAssetRoot;
use bevy_egui::input::EguiWantsInput;
use bevy_jacobian_ik::prelude::*;

use crate::cli::Options;
use crate::support::{self, Headless};
use crate::views::Demo;

/// The arm the panel controls.
#[derive(Component)]
pub struct MainArm;

/// The translucent twin, solved by the other method for the same target.
#[derive(Component)]
pub struct CompareArm;

/// The red sphere the arm reaches for when it is not following the drone.
#[derive(Component)]
pub struct TargetMarker;

/// The compare arm's target: a child of whatever the main arm is reaching for.
#[derive(Component)]
pub struct CompareTarget;

#[derive(Component)]
pub struct OrbitCamera {
    pub focus: Vec3,
    pub yaw: f32,
    pub pitch: f32,
    pub distance: f32,
}

impl OrbitCamera {
    fn transform(&self) -> Transform {
        let rotation = Quat::from_euler(EulerRot::YXZ, self.yaw, self.pitch, 0.0);
        Transform::from_translation(self.focus + rotation * Vec3::Z * self.distance)
            .looking_at(self.focus, Vec3::Y)
    }
}

fn arm_rig(settings: IkSettings) -> IkRig {
    IkRig {
        settings,
        ..IkRig::new(
            [
                RigJoint::new("base", Vec3::Y),
                RigJoint::new("shoulder", Vec3::Z),
                RigJoint::new("elbow", Vec3::Z),
                RigJoint::new("wrist", Vec3::Z),
            ],
            "tip",
        )
    }
}

pub fn setup(
    mut commands: Commands,
    assets: Res<AssetServer>,
    options: Res<Options>,
    mut demo: ResMut<Demo>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    let orbit = OrbitCamera {
        focus: Vec3::new(-0.05, 0.75, 0.45),
        yaw: 0.55,
        pitch: -0.32,
        distance: 5.2,
    };
    commands.spawn((Camera3d::default(), orbit.transform(), orbit));
    support::spawn_stage(&mut commands, &mut meshes, &mut materials, 10.0);

    let arm = GltfAssetLabel::Scene(0).from_asset("arm.glb");
    // The settings the panel will keep them at, from the first step: the twin (the other
    // method) solves only while compare mode shows it.
    let settings = |method: Method, enabled: bool| IkSettings {
        enabled,
        ..IkSettings::from(method).with_damping(options.damping)
    };
    commands.spawn((
        MainArm,
        WorldAssetRoot(assets.load(arm.clone())),
        arm_rig(settings(options.method, options.ik)),
    ));
    commands.spawn((
        CompareArm,
        WorldAssetRoot(assets.load(arm)),
        arm_rig(settings(demo.other_method(), options.ik && options.compare)),
        Visibility::Hidden,
    ));

    let target = commands
        .spawn((
            TargetMarker,
            Mesh3d(meshes.add(Sphere::new(0.07).mesh().uv(24, 16))),
            MeshMaterial3d(materials.add(StandardMaterial {
                base_color: Color::srgb(0.9, 0.1, 0.1),
                emissive: LinearRgba::rgb(2.0, 0.1, 0.1),
                ..default()
            })),
            Transform::from_translation(options.target),
        ))
        .id();
    let compare_target = commands
        .spawn((CompareTarget, Transform::default(), ChildOf(target)))
        .id();

    // The gameplay entity the arm can follow.
    let drone = support::spawn_drone(
        &mut commands,
        &mut meshes,
        &mut materials,
        Color::srgb(0.12, 0.13, 0.16),
        drone_path,
    );
    demo.target = Some(target);
    demo.compare_target = Some(compare_target);
    demo.drone = Some(drone);
}

/// The drone's path: a slow, tilted loop that stays within the arm's reach.
fn drone_path(t: f32) -> Transform {
    Transform::from_xyz(
        1.5 * (0.45 * t).cos(),
        1.15 + 0.55 * (0.9 * t).sin(),
        1.5 * (0.45 * t).sin(),
    )
    .with_rotation(Quat::from_rotation_y(-0.45 * t))
}

/// The screenshot waits for the arm's model to be bound.
pub fn ready_when_bound(demo: Res<Demo>, mut headless: ResMut<Headless>) {
    if demo.main.is_some() && !headless.ready {
        headless.ready = true;
    }
}

/// With "follow the drone" on, the arm's target is the drone: its `IkTarget` moves there.
pub fn follow_drone(
    mut commands: Commands,
    demo: Res<Demo>,
    targets: Query<(), With<IkTarget>>,
    mut following: Local<Option<bool>>,
) {
    let (Some(main), Some(marker), Some(drone), Some(compare_target)) = (
        demo.main.as_ref(),
        demo.target,
        demo.drone,
        demo.compare_target,
    ) else {
        return;
    };
    let holder_has_target = targets.contains(if demo.follow { drone } else { marker });
    if *following == Some(demo.follow) && holder_has_target {
        return;
    }
    *following = Some(demo.follow);
    let (from, to) = if demo.follow {
        (marker, drone)
    } else {
        (drone, marker)
    };
    commands.entity(from).remove::<IkTarget>();
    commands.entity(to).insert(IkTarget::new(main.effector));
    commands.entity(compare_target).insert(ChildOf(to));
}

pub fn orbit_camera(
    mouse: Res<ButtonInput<MouseButton>>,
    motion: Res<AccumulatedMouseMotion>,
    scroll: Res<AccumulatedMouseScroll>,
    wants: Res<EguiWantsInput>,
    mut cameras: Query<(&mut OrbitCamera, &mut Transform)>,
) {
    if wants.wants_any_pointer_input() {
        return;
    }
    for (mut orbit, mut transform) in &mut cameras {
        if mouse.pressed(MouseButton::Right) || mouse.pressed(MouseButton::Middle) {
            orbit.yaw -= motion.delta.x * 0.006;
            orbit.pitch = (orbit.pitch - motion.delta.y * 0.006).clamp(-1.45, 0.3);
        }
        if scroll.delta.y != 0.0 {
            orbit.distance = (orbit.distance * (1.0 - scroll.delta.y * 0.1)).clamp(1.5, 15.0);
        }
        *transform = orbit.transform();
    }
}

/// Left-drag the target in the plane facing the camera.
pub fn drag_target(
    mouse: Res<ButtonInput<MouseButton>>,
    wants: Res<EguiWantsInput>,
    windows: Query<&Window>,
    cameras: Query<(&Camera, &GlobalTransform)>,
    mut targets: Query<&mut Transform, With<TargetMarker>>,
    mut dragging: Local<bool>,
) {
    if !mouse.pressed(MouseButton::Left) {
        *dragging = false;
        return;
    }
    let (Ok(window), Ok((camera, camera_transform)), Ok(mut target)) =
        (windows.single(), cameras.single(), targets.single_mut())
    else {
        return;
    };
    let Some(ray) = window
        .cursor_position()
        .and_then(|cursor| camera.viewport_to_world(camera_transform, cursor).ok())
    else {
        return;
    };
    if mouse.just_pressed(MouseButton::Left) && !wants.wants_any_pointer_input() {
        let to_target = target.translation - ray.origin;
        let along = to_target.dot(*ray.direction);
        *dragging = (to_target - *ray.direction * along).length() < 0.2;
    }
    if !*dragging {
        return;
    }
    let normal = camera_transform.forward();
    if let Some(distance) = ray.intersect_plane(target.translation, InfinitePlane3d::new(*normal)) {
        target.translation = ray.get_point(distance);
    }
}
