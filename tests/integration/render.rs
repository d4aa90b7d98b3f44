//! The skinned models rendered for real (Mesa's software Vulkan in CI) at IK poses: the arm at
//! two targets, the humanoid with its left arm rigged and reaching. Each silhouette matches the
//! CPU-skinned vertices projected through the same camera, and the arm's two frames differ
//! where it moved.
//!
//! This test needs a Vulkan adapter; `tests/run.sh` and `.ci/run` install Mesa's. Without one it
//! fails, loudly: it never passes by skipping.

use std::path::Path;

use bevy::camera::RenderTarget;
use bevy::image::Image;
use bevy::mesh::{Mesh, VertexAttributeValues};
use bevy::prelude::*;
use bevy::render::RenderPlugin;
use bevy::render::render_resource::TextureFormat;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured};
use bevy_jacobian_ik::jacobian_ik::skinning::{skin_vertices, skinning_matrices};
use bevy_jacobian_ik::prelude::*;

use crate::model::{arm_rig, assets_dir, loaded_skin, model_app, read_file_mesh, spawn_model};

const WIDTH: u32 = 480;
const HEIGHT: u32 = 360;

#[derive(Resource, Default)]
struct Captured(Option<Image>);

fn capture(app: &mut App, target: &Handle<Image>) -> Image {
    app.world_mut().resource_mut::<Captured>().0 = None;
    app.world_mut()
        .spawn(Screenshot::image(target.clone()))
        .observe(
            |shot: On<ScreenshotCaptured>, mut captured: ResMut<Captured>| {
                captured.0 = Some(shot.image.clone());
            },
        );
    // The readback needs the screenshot pipeline compiled, which happens on background threads:
    // a few frames on an idle machine, many more on a loaded one. Wait by the clock, not by a
    // frame count (a timeout, not a timing assertion).
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(180);
    while std::time::Instant::now() < deadline {
        app.update();
        if let Some(image) = app.world_mut().resource_mut::<Captured>().0.take() {
            return image;
        }
    }
    panic!("a screenshot was requested but not captured within 180 s");
}

/// Pixels that are not the background (taken from the top-left corner, which the arm never
/// reaches).
fn rendered_mask(image: &Image) -> Vec<bool> {
    let data = image.data.as_ref().expect("a captured image has its bytes");
    let background = &data[0..4];
    data.chunks_exact(4)
        .map(|p| (0..3).any(|c| p[c].abs_diff(background[c]) > 12))
        .collect()
}

/// Rasterizes triangles (already in viewport pixels) at pixel centres.
fn rasterize(points: &[Option<Vec2>], indices: &[u32]) -> Vec<bool> {
    let mut mask = vec![false; (WIDTH * HEIGHT) as usize];
    let edge = |a: Vec2, b: Vec2, p: Vec2| (b - a).perp_dot(p - a);
    for triangle in indices.chunks_exact(3) {
        let [Some(a), Some(b), Some(c)] = [0, 1, 2].map(|k| points[triangle[k] as usize]) else {
            continue;
        };
        let area = edge(a, b, c);
        if area.abs() < 1e-9 {
            continue;
        }
        let min = a.min(b).min(c).floor().max(Vec2::ZERO);
        let max = a
            .max(b)
            .max(c)
            .ceil()
            .min(Vec2::new(WIDTH as f32, HEIGHT as f32));
        for y in min.y as u32..max.y as u32 {
            for x in min.x as u32..max.x as u32 {
                let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                let (w0, w1, w2) = (edge(b, c, p), edge(c, a, p), edge(a, b, p));
                let inside = if area > 0.0 {
                    w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0
                } else {
                    w0 <= 0.0 && w1 <= 0.0 && w2 <= 0.0
                };
                if inside {
                    mask[(y * WIDTH + x) as usize] = true;
                }
            }
        }
    }
    mask
}

fn iou(a: &[bool], b: &[bool]) -> f64 {
    let both = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let either = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    both as f64 / either.max(1) as f64
}

/// The silhouette the CPU skinning formula predicts for the arm's current pose.
fn cpu_silhouette(app: &mut App, joints: &[Entity], tip: Entity, camera: Entity) -> Vec<bool> {
    let world = app.world_mut();
    let file = read_file_mesh(
        &std::fs::read(assets_dir().join("arm.glb")).expect("the asset is committed"),
    );
    // Posed joint matrices from the joints' own transforms, composed by hand (the same
    // hierarchy walk as the plugin's test helper), and the rest frames from the model constants.
    let frames: Vec<Entity> = joints.iter().copied().chain([tip]).collect();
    let posed: Vec<Mat4> = arm_model::SKIN_JOINT_FRAMES
        .iter()
        .map(|&k| crate::common::world_matrix(world, frames[k]))
        .collect();
    let rest: Vec<Mat4> = arm_model::bind_matrices().to_vec();
    let rest_inverse: Vec<Mat4> = rest.iter().map(Mat4::inverse).collect();
    let mut matrices = vec![Mat4::ZERO; posed.len()];
    skinning_matrices(&posed, &rest_inverse, &mut matrices);
    let mut skinned = vec![Vec3::ZERO; file.positions.len()];
    skin_vertices(&file.positions, &file.influences, &matrices, &mut skinned);

    project(world, &skinned, camera)
}

/// Saves `image` as `{label}.png` for a person to look at, and checks that its silhouette
/// covers at least `least` predicted pixels and overlaps `predicted` with an IoU of 0.9 or
/// more; returns the rendered silhouette.
fn assert_silhouette(image: &Image, predicted: &[bool], label: &str, least: usize) -> Vec<bool> {
    save(image, &format!("render_{}.png", label.replace(' ', "_")));
    let rendered = rendered_mask(image);
    let overlap = iou(&rendered, predicted);
    let area = predicted.iter().filter(|&&p| p).count();
    println!("{label}: silhouette IoU {overlap:.4} over {area} predicted pixels");
    assert!(
        area > least,
        "{label}: the model should fill a good part of the frame, not {area} px"
    );
    assert!(
        overlap >= 0.9,
        "{label}: rendered silhouette vs CPU skinning IoU {overlap:.3} < 0.9 (see {})",
        env!("CARGO_TARGET_TMPDIR")
    );
    rendered
}

fn save(image: &Image, name: &str) {
    // Kept for a person to look at when the test fails.
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
    if let Ok(dynamic) = image.clone().try_into_dynamic() {
        let _ = dynamic.to_rgb8().save(dir.join(name));
    }
}

/// A headless app that renders into a `WIDTH` × `HEIGHT` image on a magenta background, seen
/// from `camera`: the image's handle and the camera entity.
fn render_app(camera: Transform) -> (App, Handle<Image>, Entity) {
    let mut app = model_app(&assets_dir(), Some(RenderPlugin::default()));
    app.init_resource::<Captured>()
        .insert_resource(ClearColor(Color::srgb(1.0, 0.0, 1.0)))
        .insert_resource(GlobalAmbientLight {
            brightness: 1_500.0,
            ..default()
        });
    let target_image =
        app.world_mut()
            .resource_mut::<Assets<Image>>()
            .add(Image::new_target_texture(
                WIDTH,
                HEIGHT,
                TextureFormat::Rgba8UnormSrgb,
                None,
            ));
    let camera = app
        .world_mut()
        .spawn((
            Camera3d::default(),
            RenderTarget::Image(target_image.clone().into()),
            Msaa::Off,
            camera,
        ))
        .id();
    (app, target_image, camera)
}

/// A frame once the model shows: software renderers compile pipelines for a while before the
/// mesh appears, so wait for it to appear at all, then a few frames more.
fn settled_capture(app: &mut App, target: &Handle<Image>, what: &str) -> Image {
    let mut image = capture(app, target);
    let mut frames = 0;
    while rendered_mask(&image).iter().filter(|&&p| p).count() < 200 {
        frames += 1;
        assert!(frames < 60, "the {what} never appeared in the render");
        for _ in 0..10 {
            app.update();
        }
        image = capture(app, target);
    }
    for _ in 0..10 {
        app.update();
    }
    capture(app, target)
}

/// Projects skinned vertices through the camera and rasterizes the loaded mesh's triangles.
fn project(world: &mut World, skinned: &[Vec3], camera: Entity) -> Vec<bool> {
    let (_, mesh) = loaded_skin(world);
    let indices: Vec<u32> = mesh
        .indices()
        .expect("indexed")
        .iter()
        .map(|i| i as u32)
        .collect();
    assert!(matches!(
        mesh.attribute(Mesh::ATTRIBUTE_POSITION),
        Some(VertexAttributeValues::Float32x3(p)) if p.len() == skinned.len()
    ));
    let (camera, camera_transform) = world
        .query::<(&Camera, &GlobalTransform)>()
        .get(world, camera)
        .expect("the camera");
    let points: Vec<Option<Vec2>> = skinned
        .iter()
        .map(|&p| camera.world_to_viewport(camera_transform, p).ok())
        .collect();
    rasterize(&points, &indices)
}

#[test]
fn the_rendered_arm_matches_cpu_skinning_at_two_targets() {
    let (mut app, target_image, camera) = render_app(
        Transform::from_xyz(0.7, 1.3, 3.9).looking_at(Vec3::new(0.6, 1.1, 0.0), Vec3::Y),
    );
    let (_, status) = spawn_model(&mut app, "arm.glb", arm_rig());
    let IkRigStatus::Bound { joints, effector } = status else {
        panic!("the arm did not bind: {status:?}");
    };
    let target = app
        .world_mut()
        .spawn((Transform::from_xyz(1.4, 1.5, 0.3), IkTarget::new(effector)))
        .id();

    let mut shots = Vec::new();
    for (k, position) in [Vec3::new(1.4, 1.5, 0.3), Vec3::new(0.3, 2.1, -0.9)]
        .into_iter()
        .enumerate()
    {
        app.world_mut()
            .get_mut::<Transform>(target)
            .unwrap()
            .translation = position;
        for _ in 0..20 {
            app.update();
        }
        let report = *app.world().get::<IkReport>(effector).unwrap();
        assert!(report.converged(), "target {k}: {report:?}");
        let image = settled_capture(&mut app, &target_image, "arm");
        let predicted = cpu_silhouette(&mut app, &joints, effector, camera);
        let rendered = assert_silhouette(&image, &predicted, &format!("target {k}"), 2_000);
        shots.push((rendered, image));
    }
    let (a, b) = (&shots[0].0, &shots[1].0);
    let moved = a.iter().zip(b).filter(|(x, y)| x != y).count();
    let union = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    println!("pixels that changed between the two targets: {moved} of {union}");
    assert!(
        moved as f64 > 0.3 * union as f64,
        "the two renders barely differ ({moved} of {union} pixels): the arm did not move"
    );
}

/// The silhouette the CPU skinning formula predicts for the humanoid's current pose: every
/// bone's world matrix composed from the entities' transforms, times the file's inverse binds.
fn character_silhouette(app: &mut App, camera: Entity) -> Vec<bool> {
    let world = app.world_mut();
    let file = read_file_mesh(
        &std::fs::read(assets_dir().join("character.glb")).expect("the asset is committed"),
    );
    let mut named = world.query::<(Entity, &Name)>();
    let bones: Vec<Entity> = file
        .joint_names
        .iter()
        .map(|bone| {
            named
                .iter(world)
                .find(|(_, n)| n.as_str() == bone)
                .map(|(e, _)| e)
                .expect("every skin joint spawned")
        })
        .collect();
    let posed: Vec<Mat4> = bones
        .iter()
        .map(|&b| crate::common::world_matrix(world, b))
        .collect();
    let mut matrices = vec![Mat4::ZERO; posed.len()];
    skinning_matrices(&posed, &file.inverse_binds, &mut matrices);
    let mut skinned = vec![Vec3::ZERO; file.positions.len()];
    skin_vertices(&file.positions, &file.influences, &matrices, &mut skinned);
    project(world, &skinned, camera)
}

#[test]
fn the_rendered_character_matches_cpu_skinning_at_an_ik_pose() {
    // The humanoid with its left arm rigged as three hinges (shoulder about the model's up,
    // upper arm about its forward axis, elbow about up: axes given in model space), the hand
    // reaching a target in front of the chest.
    let (mut app, target_image, camera) = render_app(
        Transform::from_xyz(0.9, 1.5, 2.6).looking_at(Vec3::new(0.1, 1.1, 0.0), Vec3::Y),
    );
    let rig = IkRig::new(
        [
            RigJoint::in_model_space("shoulder.L", Vec3::Y),
            RigJoint::in_model_space("upper_arm.L", Vec3::Z),
            RigJoint::in_model_space("lower_arm.L", Vec3::Y),
        ],
        "hand.L",
    )
    .with_effector_offset(Vec3::new(0.0, 0.17, 0.0));
    let (_, status) = spawn_model(&mut app, "character.glb", rig);
    let IkRigStatus::Bound { effector, .. } = status else {
        panic!("the character's arm did not bind: {status:?}");
    };
    let goal = Vec3::new(0.35, 1.15, 0.4);
    app.world_mut()
        .spawn((Transform::from_translation(goal), IkTarget::new(effector)));
    for _ in 0..30 {
        app.update();
    }
    let report = *app.world().get::<IkReport>(effector).unwrap();
    assert!(report.converged(), "{report:?}");
    let hand = crate::common::world_matrix(app.world(), effector)
        .w_axis
        .truncate();
    assert!(hand.distance(goal) < 2e-3, "the drawn hand is at {hand}");

    let image = settled_capture(&mut app, &target_image, "character");
    let predicted = character_silhouette(&mut app, camera);
    assert_silhouette(&image, &predicted, "character", 5_000);
}
