//! Model files through Bevy's glTF loader and `IkRig`, as a game loads them.

use std::cell::RefCell;
use std::path::Path;
use std::time::Duration;

use bevy::asset::io::memory::{Dir, MemoryAssetReader};
use bevy::asset::io::{AssetSourceBuilder, AssetSourceId};
use bevy::gltf::GltfPlugin;
use bevy::mesh::MeshPlugin;
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy::world_serialization::{WorldAssetRoot, WorldSerializationPlugin};
use bevy_jacobian_ik::prelude::*;

/// Time a model gets to load, spawn and bind (the arm takes about ten updates, a few
/// milliseconds); generous, since a loader that panics spends a while printing its backtrace on
/// another thread before the load is failed.
const MAX_WAIT: std::time::Duration = std::time::Duration::from_secs(20);

/// An app that loads models from an in-memory folder, with no renderer.
struct Loader {
    app: App,
    dir: Dir,
    files: u64,
}

impl Loader {
    fn new() -> Self {
        let dir = Dir::default();
        let reader = MemoryAssetReader { root: dir.clone() };
        let mut app = App::new();
        app.register_asset_source(
            AssetSourceId::Default,
            AssetSourceBuilder::new(move || Box::new(reader.clone())),
        )
        .add_plugins((
            MinimalPlugins,
            TransformPlugin,
            AssetPlugin::default(),
            WorldSerializationPlugin,
            MeshPlugin,
            GltfPlugin::default(),
            IkPlugin::default(),
        ))
        .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
            1.0 / 64.0,
        )));
        app.finish();
        app.cleanup();
        Self { app, dir, files: 0 }
    }
}

thread_local! {
    // One app for all inputs of a run (building one per input would dominate the time); each
    // input gets a file name of its own, and its entities are despawned afterwards.
    static LOADER: RefCell<Option<Loader>> = const { RefCell::new(None) };
}

/// The arm's rig, as a game writes it.
fn arm_rig() -> IkRig {
    IkRig::new(
        [
            RigJoint::new("base", Vec3::Y),
            RigJoint::new("shoulder", Vec3::Z),
            RigJoint::new("elbow", Vec3::Z),
            RigJoint::new("wrist", Vec3::Z),
        ],
        "tip",
    )
}

/// Loads `data` as a model file (GLB when it starts with `glTF`, JSON glTF otherwise), spawns
/// its first scene with the arm's rig, and returns how binding ended; a bound rig is then solved
/// for a few steps.
///
/// # Panics
/// When the rig is neither bound nor failed after [`MAX_WAIT`], or a bound rig's
/// solve produces non-finite rotations from finite ones.
pub fn load_and_bind(data: &[u8]) -> IkRigStatus {
    LOADER.with(|cell| {
        let mut cell = cell.borrow_mut();
        let loader = cell.get_or_insert_with(Loader::new);
        loader.files += 1;
        let extension = if data.starts_with(b"glTF") {
            "glb"
        } else {
            "gltf"
        };
        let file = format!("case{}.{extension}", loader.files);
        loader.dir.insert_asset(Path::new(&file), data.to_vec());

        let app = &mut loader.app;
        let scene = app
            .world()
            .resource::<AssetServer>()
            .load(GltfAssetLabel::Scene(0).from_asset(file.clone()));
        let root = app
            .world_mut()
            .spawn((WorldAssetRoot(scene), arm_rig()))
            .id();
        let mut status = IkRigStatus::Waiting;
        let start = std::time::Instant::now();
        while start.elapsed() < MAX_WAIT {
            app.update();
            status = app
                .world()
                .get::<IkRigStatus>(root)
                .expect("the rig's status")
                .clone();
            if status != IkRigStatus::Waiting {
                break;
            }
        }
        match &status {
            IkRigStatus::Waiting => panic!("{file}: still waiting after {MAX_WAIT:?}"),
            IkRigStatus::Failed(error) => assert!(!error.to_string().is_empty()),
            IkRigStatus::Bound { joints, effector } => {
                let starts: Vec<Quat> = joints
                    .iter()
                    .map(|&j| {
                        app.world()
                            .get::<Transform>(j)
                            .map_or(Quat::NAN, |t| t.rotation)
                    })
                    .collect();
                let target = app
                    .world_mut()
                    .spawn((Transform::from_xyz(0.8, 1.2, 0.4), IkTarget::new(*effector)))
                    .id();
                for _ in 0..3 {
                    app.update();
                }
                for (&joint, start) in joints.iter().zip(starts) {
                    let Some(rotation) = app.world().get::<Transform>(joint).map(|t| t.rotation)
                    else {
                        continue;
                    };
                    if start.is_finite() && start.is_normalized() {
                        assert!(
                            rotation.is_finite() && rotation.is_normalized(),
                            "{file}: a good rotation {start} became {rotation}"
                        );
                    }
                }
                app.world_mut().despawn(target);
            }
        }
        app.world_mut().despawn(root);
        app.update();
        loader.dir.remove_asset(Path::new(&file));
        status
    })
}

/// Fuzzes [`load_and_bind`]: any bytes, as a model file.
///
/// # Panics
/// As [`load_and_bind`].
pub fn gltf(data: &[u8]) {
    let _ = load_and_bind(data);
}
