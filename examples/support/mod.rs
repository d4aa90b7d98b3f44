//! What the examples share: the flags every one takes (`--method`, and `--screenshot` and
//! `--frames` for headless runs, parsed with clap) and the system that serves them, the stage
//! (ground, sun, ambient light), and the drone, a gameplay entity flying a path of its own.
//!
//! Each example includes it with `#[path = "../support/mod.rs"] mod support;` (or `"support/mod.rs"`
//! from a single-file example).

use std::path::PathBuf;

use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured, save_to_disk};
use bevy_jacobian_ik::prelude::*;

/// The solver a `--method` value names.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MethodArg {
    /// Jacobian transpose, Buss's step size α
    Jt,
    /// Damped least squares
    Dls,
    /// Damped least squares with λ only near singular poses
    Adaptive,
    /// Selectively damped least squares (Buss & Kim)
    Sdls,
    /// The pseudo-inverse, for comparison
    Pinv,
}

impl From<MethodArg> for Method {
    fn from(method: MethodArg) -> Self {
        match method {
            MethodArg::Jt => Method::JacobianTranspose,
            MethodArg::Dls => Method::DampedLeastSquares,
            MethodArg::Adaptive => Method::AdaptiveDampedLeastSquares,
            MethodArg::Sdls => Method::SelectivelyDampedLeastSquares,
            MethodArg::Pinv => Method::PseudoInverse,
        }
    }
}

/// The flags every example takes: the method, and the headless runs'.
#[derive(clap::Args, Debug, Clone)]
pub struct CommonArgs {
    /// The solver
    #[arg(long, value_enum, value_name = "M", default_value_t = MethodArg::Dls)]
    pub method: MethodArg,
    /// Once the scene is drawn, save a PNG here and exit
    #[arg(long, value_name = "FILE")]
    pub screenshot: Option<PathBuf>,
    /// Exit after N frames (a smoke run)
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub frames: Option<u32>,
}

impl CommonArgs {
    /// The headless-run settings these flags ask for (not ready yet).
    pub fn headless(&self) -> Headless {
        Headless {
            screenshot: self.screenshot.clone(),
            frames: self.frames,
            ready: false,
        }
    }
}

/// The asset plugin reading the repository's `assets/`, wherever the binary runs from.
#[allow(dead_code)] // `two_arms` loads no assets.
pub fn repository_assets() -> AssetPlugin {
    AssetPlugin {
        file_path: concat!(env!("CARGO_MANIFEST_DIR"), "/assets").into(),
        ..default()
    }
}

/// Exits with one line when there is no display to open a window on (the examples use X11).
pub fn require_display(example: &str) {
    if std::env::var_os("DISPLAY").is_none_or(|d| d.is_empty()) {
        eprintln!(
            "error: the {example} example needs a display (DISPLAY is not set); without one, run it under Xvfb: xvfb-run -a cargo run --example {example} -- --screenshot {example}.png"
        );
        std::process::exit(1);
    }
}

/// The headless-run flags, and when the scene is ready to be photographed.
#[derive(Resource, Debug, Clone, Default)]
pub struct Headless {
    /// Save a PNG here once the scene is drawn, then exit.
    pub screenshot: Option<PathBuf>,
    /// Exit after this many frames (without `--screenshot`).
    pub frames: Option<u32>,
    /// Set by the example once everything it shows is spawned (a model bound, say); the
    /// screenshot is taken [`SETTLE_FRAMES`] after.
    pub ready: bool,
}

/// Frames to wait, once the scene is ready, before a screenshot: software renderers need about
/// a hundred before every pipeline is compiled and the meshes show.
pub const SETTLE_FRAMES: u32 = 150;

/// A scene that never becomes ready would otherwise keep a headless run alive for ever.
const GIVE_UP_FRAMES: u32 = 3_000;

/// Serves [`Headless`]: exits after `--frames`, or photographs the window [`SETTLE_FRAMES`]
/// after the scene is ready and exits once the PNG is written.
pub fn screenshot_and_exit(
    mut commands: Commands,
    headless: Res<Headless>,
    mut frames: Local<u32>,
    mut ready_at: Local<Option<u32>>,
    mut requested: Local<bool>,
    mut exit: MessageWriter<AppExit>,
) {
    *frames += 1;
    if headless.ready && ready_at.is_none() {
        *ready_at = Some(*frames);
    }
    if let Some(limit) = headless.frames
        && *frames >= limit
        && headless.screenshot.is_none()
    {
        info!("--frames {limit} reached; exiting");
        exit.write(AppExit::Success);
    }
    let Some(path) = headless.screenshot.clone() else {
        return;
    };
    if !*requested && ready_at.is_some_and(|at| *frames >= at + SETTLE_FRAMES) {
        *requested = true;
        commands
            .spawn(Screenshot::primary_window())
            .observe(save_to_disk(path))
            .observe(
                |_: On<ScreenshotCaptured>, mut exit: MessageWriter<AppExit>| {
                    exit.write(AppExit::Success);
                },
            );
    }
    if *frames > GIVE_UP_FRAMES && !*requested {
        error!("the scene never became ready; exiting without a screenshot");
        exit.write(AppExit::from_code(1));
    }
}

/// The ground (a `size` × `size` plane), a shadow-casting sun and ambient light.
pub fn spawn_stage(
    commands: &mut Commands,
    meshes: &mut Assets<Mesh>,
    materials: &mut Assets<StandardMaterial>,
    size: f32,
) {
    commands.spawn((
        DirectionalLight {
            illuminance: 9_000.0,
            shadow_maps_enabled: true,
            ..default()
        },
        Transform::from_xyz(3.0, 6.0, 4.0).looking_at(Vec3::ZERO, Vec3::Y),
    ));
    commands.insert_resource(GlobalAmbientLight {
        brightness: 400.0,
        ..default()
    });
    commands.spawn((
        Mesh3d(meshes.add(Plane3d::default().mesh().size(size, size))),
        MeshMaterial3d(materials.add(StandardMaterial {
            base_color: Color::srgb(0.42, 0.45, 0.48),
            perceptual_roughness: 0.9,
            ..default()
        })),
    ));
}

/// A drone: a gameplay entity flying its own path, `path(seconds)` (place it in the fixed
/// schedule's time, so that the solver sees it move every step).
#[derive(Component)]
pub struct Drone {
    /// Where the drone is, and how it is turned, this many seconds in.
    pub path: fn(f32) -> Transform,
}

/// A quadcopter of `color` flying `path`: a body and four translucent rotors.
pub fn spawn_drone(
    commands: &mut Commands,
    meshes: &mut Assets<Mesh>,
    materials: &mut Assets<StandardMaterial>,
    color: Color,
    path: fn(f32) -> Transform,
) -> Entity {
    let body = materials.add(StandardMaterial {
        base_color: color,
        metallic: 0.6,
        perceptual_roughness: 0.4,
        ..default()
    });
    let rotor = materials.add(StandardMaterial {
        base_color: Color::srgba(0.6, 0.8, 1.0, 0.6),
        alpha_mode: AlphaMode::Blend,
        ..default()
    });
    let rotor_mesh = meshes.add(Cylinder::new(0.07, 0.01));
    commands
        .spawn((
            Drone { path },
            Name::new("drone"),
            Mesh3d(meshes.add(Cuboid::new(0.16, 0.05, 0.16))),
            MeshMaterial3d(body),
            path(0.0),
        ))
        .with_children(|drone| {
            for (x, z) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                drone.spawn((
                    Mesh3d(rotor_mesh.clone()),
                    MeshMaterial3d(rotor.clone()),
                    Transform::from_xyz(0.11 * x, 0.03, 0.11 * z),
                ));
            }
        })
        .id()
}

/// Moves every [`Drone`] along its path.
pub fn fly_drones(time: Res<Time>, mut drones: Query<(&Drone, &mut Transform)>) {
    let t = time.elapsed_secs();
    for (drone, mut transform) in &mut drones {
        *transform = (drone.path)(t);
    }
}
