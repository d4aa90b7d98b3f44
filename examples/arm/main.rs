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
    if options.list_controls {
        for line in list_controls(&options) {
            println!("{line}");
        }
        return;
    }
    support::require_display("arm");
    // A screenshot's controls go beside it, so that a test can tell when the panel in a
    // committed screenshot is no longer the code's.
    if let Some(path) = &options.headless.screenshot {
        let flags: Vec<String> = std::env::args()
            .skip(1)
            .scan(false, |skip, arg| {
                let keep = !*skip && arg != "--screenshot";
                *skip = arg == "--screenshot";
                Some(keep.then_some(arg))
            })
            .flatten()
            .collect();
        let mut text = format!("# arm {}\n", flags.join(" "));
        for line in list_controls(&options) {
            text.push_str(&line);
            text.push('\n');
        }
        if let Err(error) = std::fs::write(path.with_extension("controls"), text) {
            warn!("could not write the screenshot's controls: {error}");
        }
    }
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
            .set(support::repository_assets()),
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
    .add_systems(EguiPrimaryContextPass, panel::panel)
    .add_systems(Last, views::print_readouts_on_exit);
    app.run();
}

/// The panel's controls as `options` set it up (see [`panel::controls`]).
fn list_controls(options: &cli::Options) -> Vec<String> {
    let mut demo = views::Demo::from_options(options);
    let mut scene = panel::PanelScene {
        target: Some(options.target),
        ..Default::default()
    };
    panel::controls(&mut demo, &mut scene)
}
