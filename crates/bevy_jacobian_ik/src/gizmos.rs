//! Debug drawing: joints, their limits, bones, effectors, targets and the error line.

use bevy::gizmos::AppGizmoBuilder;
use bevy::gizmos::config::{GizmoConfig, GizmoConfigGroup};
use bevy::prelude::*;

use crate::chain_state::ChainCold;
use crate::{IkChain, IkEffector, Joint};

/// The gizmo group the IK drawing uses. By default it draws on top of meshes (the bones run
/// inside the model); change that with `GizmoConfigStore::config_mut::<IkGizmoGroup>()`.
#[derive(Default, Reflect, GizmoConfigGroup)]
#[reflect(Default)]
pub struct IkGizmoGroup;

/// Draws every chain with [`Gizmos`]: add it next to [`IkPlugin`](crate::IkPlugin) (it needs
/// Bevy's gizmo rendering, which `DefaultPlugins` brings). Configure it with [`IkGizmos`]. A
/// chain whose effector is hidden (its `InheritedVisibility`, from a hidden model, say) is not
/// drawn.
pub struct IkGizmosPlugin;

impl Plugin for IkGizmosPlugin {
    fn build(&self, app: &mut App) {
        app.register_type::<IkGizmos>()
            .init_resource::<IkGizmos>()
            .insert_gizmo_config(
                IkGizmoGroup,
                GizmoConfig {
                    depth_bias: -1.0,
                    ..default()
                },
            )
            .add_systems(
                PostUpdate,
                draw_chains
                    .after(bevy::transform::TransformSystems::Propagate)
                    .run_if(|gizmos: Res<IkGizmos>| gizmos.enabled),
            );
    }
}

/// What [`IkGizmosPlugin`] draws.
#[derive(Resource, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Resource, Default, Debug, PartialEq)]
pub struct IkGizmos {
    /// Draw anything at all.
    pub enabled: bool,
    /// A small sphere at each joint pivot, and its axis.
    pub joints: bool,
    /// A line along each bone, from pivot to pivot and on to the effector.
    pub bones: bool,
    /// A sphere at each effector.
    pub effector: bool,
    /// A sphere at each target.
    pub target: bool,
    /// A line from each effector to its target.
    pub error: bool,
    /// For each joint with limits, the arc of angles it may take and a spoke at its angle (red
    /// while it is held at a limit).
    pub limits: bool,
    /// For an orientation target ([`IkTarget::with_rotation`](crate::IkTarget::with_rotation)),
    /// the axes of the target's frame and of the effector's, to see them line up.
    pub orientation: bool,
    /// Radius of the joint spheres, world units.
    pub radius: f32,
}

impl Default for IkGizmos {
    fn default() -> Self {
        Self {
            enabled: true,
            joints: true,
            bones: true,
            effector: true,
            target: true,
            error: true,
            limits: true,
            orientation: true,
            radius: 0.04,
        }
    }
}

fn draw_chains(
    config: Res<IkGizmos>,
    chains: Query<
        (
            &IkChain,
            &ChainCold,
            &GlobalTransform,
            Option<&InheritedVisibility>,
        ),
        With<IkEffector>,
    >,
    joints: Query<(&GlobalTransform, &Joint)>,
    mut gizmos: Gizmos<IkGizmoGroup>,
) {
    let joint_color = Color::srgb(0.95, 0.75, 0.2);
    let bone_color = Color::srgb(0.3, 0.8, 1.0);
    let effector_color = Color::srgb(0.2, 1.0, 0.4);
    let target_color = Color::srgb(1.0, 0.3, 0.3);
    for (chain, cold, effector_global, visibility) in &chains {
        // A hidden arm (its effector's visibility, inherited from the model) draws no gizmos.
        if visibility.is_some_and(|v| !v.get()) {
            continue;
        }
        let effector = effector_global.translation();
        let mut previous: Option<Vec3> = None;
        for &entity in chain.joints() {
            let Ok((global, joint)) = joints.get(entity) else {
                continue;
            };
            let pivot = global.translation();
            if config.joints {
                gizmos.sphere(
                    Isometry3d::from_translation(pivot),
                    config.radius,
                    joint_color,
                );
                let axis = global.rotation() * joint.axis;
                gizmos.line(pivot, pivot + axis * config.radius * 3.0, joint_color);
            }
            if config.bones
                && let Some(previous) = previous
            {
                gizmos.line(previous, pivot, bone_color);
            }
            if config.limits {
                draw_limits(&mut gizmos, global, joint, config.radius * 4.0);
            }
            previous = Some(pivot);
        }
        if config.bones
            && let Some(previous) = previous
        {
            gizmos.line(previous, effector, bone_color);
        }
        if config.effector {
            gizmos.sphere(
                Isometry3d::from_translation(effector),
                config.radius,
                effector_color,
            );
        }
        if let Some(target) = chain.target() {
            if config.target {
                gizmos.sphere(
                    Isometry3d::from_translation(target),
                    config.radius * 1.5,
                    target_color,
                );
            }
            if config.error {
                gizmos.line(effector, target, target_color);
            }
            if config.orientation
                && let Some(rotation) = cold.target_rotation
            {
                let length = config.radius * 5.0;
                gizmos.axes(
                    Transform::from_translation(target).with_rotation(rotation),
                    length,
                );
                gizmos.axes(*effector_global, length * 0.8);
            }
        }
    }
}

/// The arc of a limited joint's allowed angles around its axis, from its rest orientation, and
/// a spoke at its current angle (a ball joint's cone and its bone).
fn draw_limits(
    gizmos: &mut Gizmos<IkGizmoGroup>,
    global: &GlobalTransform,
    joint: &Joint,
    radius: f32,
) {
    let allowed = Color::srgb(1.0, 0.55, 0.1);
    let held = Color::srgb(1.0, 0.15, 0.15);
    let pivot = global.translation();
    if let jacobian_ik::JointKind::Ball { rotation, swing } = joint.kind {
        // A ball: the rim of its swing cone round the bone's rest direction, and the bone's
        // direction now.
        let Some(cone) = swing else { return };
        let rest = global.rotation() * rotation.conjugate();
        let (s, _) = jacobian_ik::swing_twist(rotation, joint.axis);
        let tilt = Quat::from_axis_angle(joint.axis.any_orthonormal_vector(), cone);
        let segments = 32;
        gizmos.linestrip(
            (0..=segments).map(|k| {
                let round = Quat::from_axis_angle(
                    joint.axis,
                    std::f32::consts::TAU * k as f32 / segments as f32,
                );
                pivot + rest * (round * tilt * joint.axis) * radius
            }),
            allowed,
        );
        gizmos.line(
            pivot,
            pivot + global.rotation() * joint.axis * radius,
            if s >= cone - 1e-3 { held } else { allowed },
        );
        return;
    }
    let Some(limits) = joint.limits else {
        return;
    };
    // The joint's frame at angle 0: its world rotation without its own turn.
    let rest = global.rotation() * Quat::from_axis_angle(joint.axis, -joint.angle);
    let spoke = joint.axis.any_orthonormal_vector();
    let at =
        |angle: f32| pivot + rest * (Quat::from_axis_angle(joint.axis, angle) * spoke) * radius;
    let (min, max) = (
        limits.min.max(-std::f32::consts::PI),
        limits.max.min(std::f32::consts::PI),
    );
    let segments = 24;
    gizmos.linestrip(
        (0..=segments).map(|k| at(min + (max - min) * k as f32 / segments as f32)),
        allowed,
    );
    gizmos.line(pivot, at(min), allowed);
    gizmos.line(pivot, at(max), allowed);
    let at_limit = joint.angle <= limits.min + 1e-4 || joint.angle >= limits.max - 1e-4;
    gizmos.line(
        pivot,
        at(joint.angle),
        if at_limit { held } else { allowed },
    );
}
