//! Shared set-up for tests that load the arm model: a headless app with Bevy's asset, scene and
//! glTF plugins, and the model's data read independently of Bevy with the `gltf` crate.

use std::path::{Path, PathBuf};
use std::time::Duration;

use bevy::log::LogPlugin;
use bevy::prelude::*;
use bevy::render::RenderPlugin;
use bevy::render::settings::{RenderCreation, WgpuSettings};
use bevy::time::TimeUpdateStrategy;
use bevy::window::ExitCondition;
use bevy::winit::WinitPlugin;
use bevy::world_serialization::WorldAssetRoot;
use bevy_jacobian_ik::jacobian_ik::skinning::VertexInfluences;
use bevy_jacobian_ik::prelude::*;

/// The repository's `assets/` folder.
pub fn assets_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets")
}

/// A headless app that loads models from `assets`; `render` asks for a real (software) GPU,
/// otherwise no renderer is created at all.
pub fn model_app(assets: &Path, render: Option<RenderPlugin>) -> App {
    let render = render.unwrap_or(RenderPlugin {
        render_creation: RenderCreation::Automatic(Box::new(WgpuSettings {
            backends: None,
            ..default()
        })),
        ..default()
    });
    let mut app = App::new();
    app.add_plugins(
        DefaultPlugins
            .set(WindowPlugin {
                primary_window: None,
                exit_condition: ExitCondition::DontExit,
                close_when_requested: false,
                ..default()
            })
            .set(AssetPlugin {
                file_path: assets.to_string_lossy().into_owned(),
                ..default()
            })
            .set(render)
            .disable::<WinitPlugin>()
            .disable::<LogPlugin>(),
    )
    .add_plugins(IkPlugin::default())
    .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
        1.0 / 64.0,
    )));
    app.finish();
    app.cleanup();
    app
}

/// The arm's rig, as the demo and a game would write it.
pub fn arm_rig() -> IkRig {
    IkRig::new(
        arm_model::JOINT_NAMES
            .iter()
            .zip(arm_model::JOINT_AXES)
            .map(|(name, axis)| RigJoint::new(*name, axis)),
        arm_model::TIP_NAME,
    )
}

/// Spawns `file` with `rig` and updates until the rig is bound or has failed.
pub fn spawn_model(app: &mut App, file: &str, rig: IkRig) -> (Entity, IkRigStatus) {
    let handle = app
        .world()
        .resource::<AssetServer>()
        .load(GltfAssetLabel::Scene(0).from_asset(file.to_owned()));
    let root = app.world_mut().spawn((WorldAssetRoot(handle), rig)).id();
    for _ in 0..3_000 {
        app.update();
        let status = app
            .world()
            .get::<IkRigStatus>(root)
            .expect("rigs carry a status");
        if !matches!(status, IkRigStatus::Waiting) {
            return (root, status.clone());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    panic!("{file} neither bound nor failed in 3,000 frames");
}

/// The model's rest vertices and weights, read from the file with the `gltf` crate (not Bevy).
pub struct FileMesh {
    pub positions: Vec<Vec3>,
    pub influences: Vec<VertexInfluences>,
    pub inverse_binds: Vec<Mat4>,
    pub joint_names: Vec<String>,
}

pub fn read_file_mesh(bytes: &[u8]) -> FileMesh {
    let gltf = gltf::Gltf::from_slice(bytes).expect("the asset is valid glTF");
    let blob = gltf
        .blob
        .as_deref()
        .expect("a .glb carries its binary chunk");
    let mesh = gltf.meshes().next().expect("one mesh");
    let primitive = mesh.primitives().next().expect("one primitive");
    let reader = primitive.reader(|_| Some(blob));
    let positions: Vec<Vec3> = reader
        .read_positions()
        .expect("positions")
        .map(Vec3::from_array)
        .collect();
    let joints: Vec<[u16; 4]> = reader
        .read_joints(0)
        .expect("JOINTS_0")
        .into_u16()
        .collect();
    let weights: Vec<[f32; 4]> = reader
        .read_weights(0)
        .expect("WEIGHTS_0")
        .into_f32()
        .collect();
    let influences = joints
        .into_iter()
        .zip(weights)
        .map(|(joints, weights)| VertexInfluences { joints, weights })
        .collect();
    let skin = gltf.skins().next().expect("one skin");
    let inverse_binds = skin
        .reader(|_| Some(blob))
        .read_inverse_bind_matrices()
        .expect("inverse bind matrices")
        .map(|m| Mat4::from_cols_array_2d(&m))
        .collect();
    let joint_names = skin
        .joints()
        .map(|j| j.name().unwrap_or_default().to_owned())
        .collect();
    FileMesh {
        positions,
        influences,
        inverse_binds,
        joint_names,
    }
}

/// The spawned model's skinned mesh: its `SkinnedMesh` component and its mesh as Bevy loaded it.
pub fn loaded_skin(world: &mut World) -> (bevy::mesh::skinning::SkinnedMesh, Mesh) {
    let mut skins = world.query::<(&bevy::mesh::skinning::SkinnedMesh, &Mesh3d)>();
    let (skin, mesh) = skins
        .iter(world)
        .next()
        .expect("the model spawned a skinned mesh");
    let (skin, mesh) = (skin.clone(), mesh.0.clone());
    let mesh = world
        .resource::<Assets<Mesh>>()
        .get(&mesh)
        .expect("the mesh is kept on the CPU")
        .clone();
    (skin, mesh)
}
