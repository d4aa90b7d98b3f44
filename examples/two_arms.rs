//! Two effectors on one skeleton: a torso (yaw and lean) carrying two arms of five joints
//! (shoulder, twist, elbow, wrist, roll), each hand reaching for its own drone. Both hands' chains reach down into the torso, so the plugin solves them
//! together with one stacked Jacobian: the torso turns and leans to serve both hands instead of
//! the last chain solved winning. The right hand can also match its drone's rotation.
//!
//! ```sh
//! cargo run --example two_arms
//! cargo run --example two_arms -- --method sdls --screenshot two_arms.png
//! ```
//!
//! The panel sets the method, each hand's weight (who wins when both cannot be reached), and
//! whether the right hand matches its drone's orientation; it shows each hand's report.

#[path = "support/mod.rs"]
mod support;

use bevy::prelude::*;
use bevy::window::WindowResolution;
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};
use bevy_jacobian_ik::prelude::*;
use support::Headless;

/// Two arms on one torso, each hand reaching for its own drone.
#[derive(clap::Parser, Debug)]
#[command(
    name = "two_arms",
    about = "bevy_jacobian_ik: two effectors on one skeleton, solved together",
    after_help = "No mouse controls: the drones fly on their own; the panel sets the method, \
                  each hand's weight and the right hand's orientation goal.\n\n\
                  Without a display, run it under Xvfb: \
                  xvfb-run -a cargo run --example two_arms -- --screenshot two_arms.png"
)]
struct Cli {
    #[command(flatten)]
    common: support::CommonArgs,
}

#[derive(Resource, Default)]
struct Options {
    method: Method,
    headless: Headless,
}

impl Options {
    fn from_cli(cli: &Cli) -> Self {
        let mut headless = cli.common.headless();
        // Nothing to wait for: the scene is built by hand at startup.
        headless.ready = true;
        Self {
            method: cli.common.method.into(),
            headless,
        }
    }
}

/// A hand (an effector) and the drone it reaches for.
#[derive(Component)]
struct Hand {
    side: usize,
    drone: Entity,
}

fn main() {
    let options = Options::from_cli(&<Cli as clap::Parser>::parse());
    support::require_display("two_arms");
    App::new()
        .add_plugins(DefaultPlugins.set(WindowPlugin {
            primary_window: Some(Window {
                title: "bevy_jacobian_ik — two arms, one torso".into(),
                resolution: WindowResolution::new(1280, 720),
                ..default()
            }),
            ..default()
        }))
        .add_plugins((EguiPlugin::default(), IkPlugin::default(), IkGizmosPlugin))
        .insert_resource(options.headless.clone())
        .insert_resource(options)
        .add_systems(Startup, setup)
        .add_systems(FixedUpdate, support::fly_drones.in_set(IkSystems::First))
        .add_systems(Update, support::screenshot_and_exit)
        .add_systems(EguiPrimaryContextPass, panel)
        .run();
}

fn setup(
    mut commands: Commands,
    options: Res<Options>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut gizmos: ResMut<IkGizmos>,
) {
    gizmos.enabled = true;
    commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(0.6, 1.9, 4.2).looking_at(Vec3::new(0.0, 0.9, 0.0), Vec3::Y),
    ));
    support::spawn_stage(&mut commands, &mut meshes, &mut materials, 8.0);
    let skin = materials.add(Color::srgb(0.85, 0.62, 0.35));
    let [torso_mesh, upper_mesh, fore_mesh] =
        [0.7, 0.5, 0.45].map(|length| meshes.add(Capsule3d::new(0.06, length).mesh().build()));
    // A bone's mesh: a capsule from the joint to the next one, along `dir`.
    let bone_mesh =
        |commands: &mut Commands, mesh: &Handle<Mesh>, parent: Entity, dir: Vec3, length: f32| {
            commands.spawn((
                Mesh3d(mesh.clone()),
                MeshMaterial3d(skin.clone()),
                Transform::from_translation(dir * length * 0.5)
                    .with_rotation(Quat::from_rotation_arc(Vec3::Y, dir)),
                ChildOf(parent),
            ));
        };

    let settings = IkSettings::from(options.method).with_max_iterations(20);
    let hips = commands
        .spawn((Transform::from_xyz(0.0, 0.6, 0.0), Visibility::default()))
        .id();
    // A pedestal from the ground to the hips.
    commands.spawn((
        Mesh3d(meshes.add(Cylinder::new(0.1, 0.6))),
        MeshMaterial3d(materials.add(Color::srgb(0.3, 0.3, 0.33))),
        Transform::from_xyz(0.0, -0.3, 0.0),
        ChildOf(hips),
    ));
    let yaw = commands
        .spawn((Joint::new(Vec3::Y), Visibility::default(), ChildOf(hips)))
        .id();
    let lean = commands
        .spawn((
            Joint::new(Vec3::X).with_limits(-0.6, 0.6),
            Transform::from_xyz(0.0, 0.1, 0.0),
            Visibility::default(),
            ChildOf(yaw),
        ))
        .id();
    bone_mesh(&mut commands, &torso_mesh, lean, Vec3::Y, 0.7);
    let colors = [Color::srgb(0.9, 0.2, 0.2), Color::srgb(0.2, 0.4, 0.95)];
    for (side, x) in [(0, -1.0f32), (1, 1.0)] {
        let shoulder = commands
            .spawn((
                Joint::new(Vec3::Z),
                Transform::from_xyz(0.22 * x, 0.7, 0.0),
                Visibility::default(),
                ChildOf(lean),
            ))
            .id();
        let twist = commands
            .spawn((
                Joint::new(Vec3::Y),
                Visibility::default(),
                ChildOf(shoulder),
            ))
            .id();
        bone_mesh(&mut commands, &upper_mesh, twist, Vec3::X * x, 0.5);
        let elbow = commands
            .spawn((
                Joint::new(Vec3::Z),
                Transform::from_xyz(0.5 * x, 0.0, 0.0),
                Visibility::default(),
                ChildOf(twist),
            ))
            .id();
        let wrist = commands
            .spawn((Joint::new(Vec3::Y), Visibility::default(), ChildOf(elbow)))
            .id();
        bone_mesh(&mut commands, &fore_mesh, wrist, Vec3::X * x, 0.45);
        // A roll about the forearm at the hand: with it each arm has five joints, enough (with
        // the torso's two) to place a hand and turn it any way.
        let roll = commands
            .spawn((
                Joint::new(Vec3::X),
                Transform::from_xyz(0.45 * x, 0.0, 0.0),
                Visibility::default(),
                ChildOf(wrist),
            ))
            .id();
        let drone = support::spawn_drone(
            &mut commands,
            &mut meshes,
            &mut materials,
            colors[side],
            [left_drone, right_drone][side],
        );
        let hand = commands
            .spawn((
                Hand { side, drone },
                // Both chains reach seven joints up: through the arm into the torso.
                IkEffector::default().with_max_joints(7),
                settings,
                Mesh3d(meshes.add(Cuboid::new(0.12, 0.04, 0.12))),
                MeshMaterial3d(materials.add(colors[side].darker(0.2))),
                Transform::from_xyz(0.08 * x, 0.0, 0.0),
                ChildOf(roll),
            ))
            .id();
        let target = IkTarget::new(hand);
        commands.entity(drone).insert(if side == 1 {
            target.with_rotation(0.5)
        } else {
            target
        });
    }
}

/// The drones fly slow loops, some of the time farther apart than the arms span.
fn drone_path(t: f32, side: f32) -> Transform {
    let phase = if side > 0.0 { 1.7 } else { 0.0 };
    Transform::from_xyz(
        side * (0.8 + 0.35 * (0.6 * t + phase).sin()),
        1.35 + 0.3 * (0.9 * t + phase).sin(),
        0.35 + 0.35 * (0.5 * t + 2.0 * phase).cos(),
    )
    .with_rotation(Quat::from_euler(
        EulerRot::YXZ,
        0.8 * (0.4 * t).sin(),
        0.6 * (0.7 * t).cos(),
        0.0,
    ))
}

fn left_drone(t: f32) -> Transform {
    drone_path(t, -1.0)
}

fn right_drone(t: f32) -> Transform {
    drone_path(t, 1.0)
}

fn panel(
    mut contexts: EguiContexts,
    mut hands: Query<(&Hand, &mut IkEffector, &mut IkSettings, &IkReport)>,
    mut targets: Query<&mut IkTarget>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    egui::Window::new("two arms, one torso")
        .default_pos([12.0, 12.0])
        .resizable(false)
        .show(ctx, |ui| {
            let mut rows: Vec<_> = hands.iter_mut().collect();
            rows.sort_by_key(|(hand, ..)| hand.side);
            // The group solves with the settings of its lowest effector; keep both the same.
            let mut method = rows[0].2.method;
            egui::ComboBox::from_label("method")
                .selected_text(method.name())
                .show_ui(ui, |ui| {
                    for m in Method::ALL {
                        ui.selectable_value(&mut method, m, m.name());
                    }
                });
            for (hand, mut effector, mut settings, report) in rows {
                settings.method = method;
                let name = ["left hand", "right hand"][hand.side];
                ui.separator();
                ui.label(name);
                ui.add(egui::Slider::new(&mut effector.weight, 0.0..=10.0).text("weight"))
                    .on_hover_text("how much this hand counts when both drones cannot be reached at once");
                if let Ok(mut target) = targets.get_mut(hand.drone) {
                    let mut rotation = target.rotation_weight > 0.0;
                    ui.checkbox(&mut rotation, "match the drone's rotation")
                        .on_hover_text("a 6-row task: position and orientation, one radian weighing like 0.5 m");
                    target.rotation_weight = if rotation { 0.5 } else { 0.0 };
                }
                ui.monospace(format!(
                    "{}, {} it, error {:.1} mm{}",
                    report.status,
                    report.iterations,
                    report.error * 1000.0,
                    if report.rotation_error.is_nan() {
                        String::new()
                    } else {
                        format!(", {:.2}°", report.rotation_error.to_degrees())
                    }
                ));
            }
        });
    Ok(())
}
