//! The control panel (solver, bones, target, readouts and the error plot, in sections that
//! collapse) and the view toggles in a small window of their own, top right; both fit 1280×720.

use bevy::prelude::*;
use bevy_egui::{EguiContexts, egui};
use bevy_jacobian_ik::prelude::*;
use egui_plot::{
    AxisHints, Corner, HLine, Legend, Line, LineStyle, Plot, PlotPoints, uniform_grid_spacer,
};

use crate::scene::TargetMarker;
use crate::views::{Demo, HISTORY_SECONDS};

fn method_help(method: Method) -> &'static str {
    match method {
        Method::DampedLeastSquares => {
            "Δθ = Jᵀ(JJᵀ + λ²I)⁻¹e: converges in a few iterations and stays smooth near singular poses"
        }
        Method::AdaptiveDampedLeastSquares => {
            "Damped least squares whose λ grows only when the smallest singular value of J drops below ε: exact steps where the arm is well-conditioned, damped ones near singular poses"
        }
        Method::SelectivelyDampedLeastSquares => {
            "Buss & Kim's SDLS: each singular direction is clamped by how far it would swing the effector; nothing to tune"
        }
        Method::JacobianTranspose => {
            "Δθ = αJᵀe with α = ⟨e, JJᵀe⟩ / ⟨JJᵀe, JJᵀe⟩: cheap per iteration, converges slowly"
        }
        Method::PseudoInverse => {
            "Δθ = J⁺e, undamped: fast far from singular poses, jittery near them (for comparison)"
        }
    }
}

/// What the panel shows of the world: gathered before it is drawn, so that drawing needs no
/// ECS access (and `--list-controls` can draw it without a world).
#[derive(Default)]
pub struct PanelScene {
    /// The main arm's report, then the twin's.
    pub reports: [Option<IkReport>; 2],
    /// Whether a joint or the effector of the main arm is drawn below the floor.
    pub below_floor: bool,
    /// The target's position; the panel's sliders may move it.
    pub target: Option<Vec3>,
}

pub fn panel(
    mut contexts: EguiContexts,
    mut demo: ResMut<Demo>,
    reports: Query<&IkReport>,
    globals: Query<&GlobalTransform>,
    mut targets: Query<&mut Transform, With<TargetMarker>>,
    mut warmed: Local<bool>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    if !*warmed {
        *warmed = true;
        warm_glyphs(ctx);
    }
    let demo = &mut *demo;
    let report = |arm: &Option<crate::views::ArmHandles>| {
        arm.as_ref()
            .and_then(|a| reports.get(a.effector).ok())
            .copied()
    };
    // The solver knows nothing of the floor: say so when the drawn arm goes through it.
    let below_floor = demo.main.as_ref().is_some_and(|arm| {
        arm.joints
            .iter()
            .chain([&arm.effector])
            .filter_map(|e| globals.get(*e).ok())
            .any(|g| g.translation().y < -0.01)
    });
    let mut scene = PanelScene {
        reports: [report(&demo.main), report(&demo.other)],
        below_floor,
        target: targets.single().ok().map(|t| t.translation),
    };
    draw(ctx, demo, &mut scene);
    if let (Some(position), Ok(mut target)) = (scene.target, targets.single_mut())
        && position != target.translation
    {
        target.translation = position;
    }
    Ok(())
}

/// Every character the panel can show, in every text style, laid out once so that egui puts
/// their glyphs in its font atlas on the first frame: a glyph first needed later (a new status
/// word) would otherwise be drawn before its atlas update arrives, blank for a frame.
fn warm_glyphs(ctx: &egui::Context) {
    let mut text: String = (' '..='~').collect();
    text.push_str("λεθ₀₁₂₃⁰¹²³⁴⁵⁶⁷⁸⁹⁻ᵀ⁺ΔαΣ²≤≥±·×−–—…⟨⟩→←↑↓⏷⏵⏶");
    let styles = ctx.global_style().text_styles.clone();
    ctx.fonts_mut(|fonts| {
        for font in styles.values() {
            fonts.layout_no_wrap(text.clone(), font.clone(), egui::Color32::WHITE);
        }
    });
}

/// The two windows.
pub fn draw(ctx: &egui::Context, demo: &mut Demo, scene: &mut PanelScene) {
    egui::Window::new("bevy_jacobian_ik")
        .default_pos([12.0, 12.0])
        .default_width(300.0)
        .resizable(false)
        .show(ctx, |ui| {
            egui::ScrollArea::vertical()
                .min_scrolled_height(650.0)
                .max_height(660.0)
                .scroll_bar_visibility(egui::scroll_area::ScrollBarVisibility::VisibleWhenNeeded)
                .show(ui, |ui| sections(ui, demo, scene));
        });
    egui::Window::new("View")
        .anchor(egui::Align2::RIGHT_TOP, [-12.0, 12.0])
        .resizable(false)
        .show(ctx, |ui| view_toggles(ui, demo));
}

fn sections(ui: &mut egui::Ui, demo: &mut Demo, scene: &mut PanelScene) {
    egui::CollapsingHeader::new("Solver")
        .default_open(true)
        .show(ui, |ui| solver_section(ui, demo));
    egui::CollapsingHeader::new("Bones")
        .default_open(true)
        .show(ui, |ui| bones_section(ui, demo));
    egui::CollapsingHeader::new("Target")
        .default_open(true)
        .show(ui, |ui| target_section(ui, demo, &mut scene.target));
    egui::CollapsingHeader::new("Readouts")
        .default_open(true)
        .show(ui, |ui| readouts_section(ui, demo, scene));
}

fn solver_section(ui: &mut egui::Ui, demo: &mut Demo) {
    egui::ComboBox::from_label("method")
        .selected_text(demo.method.name())
        .show_ui(ui, |ui| {
            for method in Method::ALL {
                ui.selectable_value(&mut demo.method, method, method.name())
                    .on_hover_text(method_help(method));
            }
        })
        .response
        .on_hover_text(method_help(demo.method));
    let damped = matches!(
        demo.method,
        Method::DampedLeastSquares | Method::AdaptiveDampedLeastSquares
    );
    ui.add_enabled(
        damped || demo.compare,
        egui::Slider::new(&mut demo.damping, 0.0..=1.0)
            .fixed_decimals(2)
            .text("damping λ"),
    )
    .on_hover_text(
        "λ of damped least squares (the most λ of the adaptive kind): larger is smoother near singular poses but slower to converge",
    )
    .on_disabled_hover_text("Only damped least squares (plain or adaptive) has a damping λ");
    ui.add_enabled(
        demo.method == Method::AdaptiveDampedLeastSquares,
        egui::Slider::new(&mut demo.singular_threshold, 0.01..=1.0)
            .fixed_decimals(2)
            .text("threshold ε"),
    )
    .on_hover_text(
        "Adaptive damping sets in when the smallest singular value of J is below ε (metres)",
    )
    .on_disabled_hover_text("Only adaptive damped least squares has a threshold ε");
    ui.add(egui::Slider::new(&mut demo.iterations, 1..=100).text("iterations / step"))
                .on_hover_text("Solver iterations per fixed update (64 per second); each step continues from the last pose");
    ui.add(
        egui::Slider::new(&mut demo.tolerance, 1e-5..=1e-1)
            .logarithmic(true)
            .text("tolerance"),
    )
    .on_hover_text("Stop iterating once the effector is this close to the target (metres)");
    ui.checkbox(&mut demo.ik, "IK on")
        .on_hover_text("Off: the θ sliders below drive the joints directly (forward kinematics)");
    if ui
        .button("Reset pose")
        .on_hover_text("All joint angles to zero, bone lengths and target back to the start")
        .clicked()
    {
        demo.reset = true;
    }
}

fn bones_section(ui: &mut egui::Ui, demo: &mut Demo) {
    let names = ["θ0 base yaw", "θ1 shoulder", "θ2 elbow", "θ3 wrist"];
    for (angle, name) in demo.angles.iter_mut().zip(names) {
        ui.add_enabled(
            !demo.ik,
            egui::Slider::new(angle, -std::f32::consts::PI..=std::f32::consts::PI)
                .fixed_decimals(2)
                .text(name),
        )
        .on_hover_text("Joint angle in radians")
        .on_disabled_hover_text(
            "With IK on the solver drives the joints (this shows its live value): turn IK off to set them by hand",
        );
    }
    ui.checkbox(&mut demo.limits, "joint limits")
        .on_hover_text("Limit each joint's angle (base ±2, shoulder −0.3..1.7, elbow −2.3..0.4, wrist −1.6..1.2 rad); the solver holds a joint at its limit and lets the others make up for it. The gizmos draw the allowed arcs");
    ui.collapsing("joint weights", |ui| {
        for (weight, name) in
            demo.joint_weights
                .iter_mut()
                .zip(["w0 base", "w1 shoulder", "w2 elbow", "w3 wrist"])
        {
            ui.add(
                egui::Slider::new(weight, 0.0..=1.0)
                    .fixed_decimals(2)
                    .text(name),
            )
            .on_hover_text(
                "How readily the solver turns this joint: 1 normal, smaller stiffer, 0 frozen",
            );
        }
    });
    ui.collapsing("bone lengths", |ui| {
        for (length, name) in demo
            .lengths
            .iter_mut()
            .zip(["l0 upper arm", "l1 forearm", "l2 hand"])
        {
            ui.add(egui::Slider::new(length, 0.4..=1.5).fixed_decimals(2).text(name))
                .on_hover_text("Bone length in metres: the skeleton and the skinned mesh follow, and so does the solver");
        }
    });
}

fn target_section(ui: &mut egui::Ui, demo: &mut Demo, target: &mut Option<Vec3>) {
    ui.checkbox(&mut demo.follow, "follow the drone")
        .on_hover_text("Attach the IkTarget to the drone, a gameplay entity flying a loop");
    if let Some(target) = target {
        ui.add_enabled_ui(!demo.follow, |ui| {
                    let mut position = target.to_array();
                    for (value, axis) in position.iter_mut().zip(["x", "y", "z"]) {
                        ui.add(egui::Slider::new(value, -3.0..=3.0).fixed_decimals(2).text(axis))
                            .on_hover_text("Target position in metres; you can also drag the red sphere with the left mouse button");
                    }
                    *target = Vec3::from_array(position);
                });
    }
}

fn readouts_section(ui: &mut egui::Ui, demo: &mut Demo, scene: &PanelScene) {
    if scene.below_floor {
        ui.colored_label(
            egui::Color32::YELLOW,
            "The arm passes below the floor: the solver does not know the floor is there",
        );
    }
    let labels = [demo.method.name(), demo.other_method().name()];
    for (k, (report, label)) in scene.reports.iter().zip(labels).enumerate() {
        let Some(report) = report else {
            continue;
        };
        if k == 1 && !demo.compare {
            continue;
        }
        ui.label(crate::views::readout(label, report))
                .on_hover_text("Distance from the effector to the target after the last fixed step, iterations it took, and the solver's verdict");
    }
    let now = demo.history.back().map_or(0.0, |s| s[0]);
    let series = |index: usize| -> PlotPoints {
        demo.history
            .iter()
            .filter(|s| s[index].is_finite())
            .map(|s| [s[0] - now, s[index].max(1e-7).log10()])
            .collect()
    };
    let tolerance = demo.tolerance.max(1e-7).log10();
    Plot::new("error")
                .height(120.0)
                // Top left, above the errors that matter (headroom over 1 m).
                .legend(Legend::default().position(Corner::LeftTop).background_alpha(0.6))
                .include_x(-HISTORY_SECONDS)
                .include_x(0.0)
                .include_y(-6.0)
                .include_y(1.0)
                // A line every second and every decade, labelled every two of each: the
                // default spacing labels only "0" at this size.
                .x_grid_spacer(uniform_grid_spacer(|_| [1.0, 2.0, 6.0]))
                .y_grid_spacer(uniform_grid_spacer(|_| [1.0, 2.0, 6.0]))
                .custom_x_axes(vec![AxisHints::new_x().label("time (s)").label_spacing(30.0..=40.0)])
                .custom_y_axes(vec![
                    AxisHints::new_y().label("log₁₀ error (m)").label_spacing(14.0..=20.0),
                ])
                .allow_drag(false)
                .allow_zoom(false)
                .allow_scroll(false)
                .show(ui, |plot| {
                    plot.hline(
                        HLine::new("", tolerance)
                            .style(LineStyle::dashed_loose())
                            .color(egui::Color32::GRAY),
                    );
                    plot.line(Line::new(demo.method.name(), series(1)));
                    if demo.compare {
                        plot.line(Line::new(demo.other_method().name(), series(2)));
                    }
                })
                .response
                .on_hover_text("Effector error over the last seconds (log scale), the dashed line the tolerance: move the target and watch JT and DLS converge");
}

fn view_toggles(ui: &mut egui::Ui, demo: &mut Demo) {
    ui.checkbox(&mut demo.compare, "compare methods")
        .on_hover_text("A translucent second arm solved by the other method for the same target");
    ui.checkbox(&mut demo.gizmos, "skeleton gizmos")
        .on_hover_text("Joints, bones, effector, target and the error line");
    ui.checkbox(&mut demo.interpolation, "interpolation")
        .on_hover_text(
            "Draw the arms part-way between their last two fixed steps (smooth, a step behind); \
             off draws each step as solved",
        );
    ui.checkbox(&mut demo.weights, "weight view")
                .on_hover_text("Colour the mesh by the model's predefined bone weights: grey base, red shoulder, green elbow, blue wrist");
    ui.checkbox(&mut demo.manipulability, "manipulability ellipsoid")
        .on_hover_text(
            "The ellipsoid of JJᵀ at the effector: it flattens as the arm nears a singular pose",
        );
}

/// The panel's controls as `role: label` lines, in the order they are drawn: the panel drawn
/// off screen (an egui context of its own at 1280×720, no window, no GPU) and its AccessKit
/// tree read back. Plain text is left out (the readouts change every frame); what a user can
/// click, drag or open stays, with its label.
pub fn controls(demo: &mut Demo, scene: &mut PanelScene) -> Vec<String> {
    use egui::accesskit::{Node, NodeId, Role};
    let ctx = egui::Context::default();
    ctx.enable_accesskit();
    let input = egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(1280.0, 720.0),
        )),
        ..Default::default()
    };
    // Windows settle their size over the first passes.
    let mut update = None;
    for _ in 0..3 {
        let mut output = ctx.run_ui(input.clone(), |ui| draw(ui.ctx(), demo, scene));
        // Nothing is rendered: the font atlas uploads are dropped.
        output.textures_delta.clear();
        update = output.platform_output.accesskit_update;
    }
    let Some(update) = update else {
        return Vec::new();
    };
    let nodes: std::collections::HashMap<NodeId, &Node> =
        update.nodes.iter().map(|(id, node)| (*id, node)).collect();
    let mut lines = Vec::new();
    let mut stack = update
        .tree
        .as_ref()
        .map(|t| t.root)
        .into_iter()
        .collect::<Vec<_>>();
    while let Some(id) = stack.pop() {
        let Some(node) = nodes.get(&id) else { continue };
        // A label of its own, or that of the text it is labelled by (a combo box's).
        let label = node.label().map(str::to_owned).unwrap_or_else(|| {
            node.labelled_by()
                .iter()
                .filter_map(|by| nodes.get(by).and_then(|n| n.label().or(n.value())))
                .collect::<Vec<_>>()
                .join(" ")
        });
        if !label.is_empty() && !matches!(node.role(), Role::Label | Role::Unknown) {
            lines.push(format!("{:?}: {label}", node.role()));
        }
        stack.extend(node.children().iter().rev());
    }
    lines
}
