//! The interactive demo: the assignment's 4-DOF arm, skinned from `assets/arm.glb` with its
//! predefined vertex weights, reaching for a target with Jacobian transpose or damped least
//! squares, and a bevy_egui panel to control the bones and the solver.
//!
//! ```sh
//! cargo run --example arm
//! cargo run --example arm -- --method jt --target 1.2,1.0,0.4 --screenshot arm.png
//! ```
//!
//! Controls: drag the red target with the left mouse button; orbit with the right button (or
//! the middle one), zoom with the wheel. Every control in the panel explains itself on hover.

mod cli;
mod panel;
mod scene;
#[path = "../support/mod.rs"]
mod support;
mod views;

use bevy::prelude::*;
use bevy::window::{PresentMode, WindowResolution};
use bevy_egui::{EguiPlugin, EguiPrimaryContextPass};
use bevy_jacobian_ik::prelude::*;

fn main() {
    let options = cli::Options::from_cli(<cli::Cli as clap::Parser>::parse());
    support::require_display("arm");
    let mut app = App::new();
    app.add_plugins(
        DefaultPlugins
            .set(WindowPlugin {
                primary_window: Some(Window {
                    title: "bevy_jacobian_ik — 4-DOF arm".into(),
                    resolution: WindowResolution::new(1280, 720),
                    present_mode: PresentMode::AutoVsync,
                    ..default()
                }),
                ..default()
            })
            .set(AssetPlugin {
                file_path: concat!(env!("CARGO_MANIFEST_DIR"), "/assets").into(),
                ..default()
            }),
    )
    .add_plugins((EguiPlugin::default(), IkPlugin::default(), IkGizmosPlugin))
    .insert_resource(views::Demo::from_options(&options))
    .insert_resource(options.headless.clone())
    .insert_resource(options)
    .add_systems(Startup, scene::setup)
    .add_systems(
        FixedUpdate,
        (support::fly_drones, scene::follow_drone)
            .chain()
            .in_set(IkSystems::First),
    )
    .add_systems(
        Update,
        (
            scene::orbit_camera,
            scene::drag_target,
            views::on_rig_bound,
            views::apply_demo_settings,
            views::record_error,
            views::draw_manipulability,
            scene::ready_when_bound,
            support::screenshot_and_exit,
        ),
    )
    .add_systems(EguiPrimaryContextPass, panel::panel);
    app.run();
}
