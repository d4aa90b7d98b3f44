//! Smooth drawing between fixed steps, for the chains that ask for it: their joint rotations are
//! interpolated between the results of the last two solver steps.

use bevy::app::RunFixedMainLoopSystems;
use bevy::prelude::*;

use crate::{IkChain, JointLayer, JointPose};

/// Interpolates the drawn joint rotations of the chains with an [`IkInterpolation`] between
/// their last two solver steps; part of [`IkPlugins`](crate::IkPlugins).
pub struct IkInterpolationPlugin;

impl Plugin for IkInterpolationPlugin {
    fn build(&self, app: &mut App) {
        app.register_type::<IkInterpolation>()
            .add_observer(on_interpolation_removed)
            .add_systems(
                RunFixedMainLoop,
                (
                    restore_solved_rotations.in_set(RunFixedMainLoopSystems::BeforeFixedMainLoop),
                    interpolate_rotations.in_set(RunFixedMainLoopSystems::AfterFixedMainLoop),
                ),
            );
    }
}

/// Put on an [`IkEffector`](crate::IkEffector): its chain is drawn part-way between its last
/// two solver steps, as avian's `TransformInterpolation` draws a body.
///
/// The solver runs at the fixed rate (64 Hz by default) while frames come at the display's rate;
/// without interpolation a 60 Hz display shows the arm stepping now and then. With it, every
/// frame shows `slerp(previous, current, Time<Fixed>::overstep_fraction())`, and the fixed
/// schedule still sees the solved rotation in the `Transform`. The price is lag: the drawn pose
/// is between the last two steps, so it trails the solved one by up to a step (with the step
/// equal to the frame, by exactly one). Off unless asked for; it only makes sense for a chain
/// solved in a fixed schedule (a chain layered over an animation is drawn once a frame and never
/// interpolated).
#[derive(Component, Reflect, Debug, Clone, Copy, Default, PartialEq, Eq)]
#[reflect(Component, Default, Debug, PartialEq)]
pub struct IkInterpolation;

/// Before the fixed steps: put the solved rotation back, so fixed-schedule code sees it.
/// (Joints layered over an animation are drawn once per frame, not interpolated.)
fn restore_solved_rotations(
    chains: Query<&IkChain, With<IkInterpolation>>,
    mut joints: Query<(&JointPose, &JointLayer, &mut Transform)>,
) {
    for chain in &chains {
        for &joint in &chain.joints {
            if let Ok((pose, layer, transform)) = joints.get_mut(joint) {
                restore(pose, layer, transform);
            }
        }
    }
}

fn restore(pose: &JointPose, layer: &JointLayer, mut transform: Mut<Transform>) {
    if !layer.active && transform.rotation != pose.current {
        transform.rotation = pose.current;
    }
}

/// After the fixed steps: show the rotation part-way between the last two solver steps.
fn interpolate_rotations(
    time: Res<Time<Fixed>>,
    chains: Query<&IkChain, With<IkInterpolation>>,
    mut joints: Query<(&JointPose, &JointLayer, &mut Transform)>,
) {
    let t = time.overstep_fraction();
    for chain in &chains {
        for &joint in &chain.joints {
            let Ok((pose, layer, mut transform)) = joints.get_mut(joint) else {
                continue;
            };
            if layer.active {
                continue;
            }
            let rotation = pose.previous.slerp(pose.current, t);
            if transform.rotation != rotation {
                transform.rotation = rotation;
            }
        }
    }
}

/// A chain stops interpolating: its joints show the solved rotation again at once.
fn on_interpolation_removed(
    event: On<Remove, IkInterpolation>,
    chains: Query<&IkChain>,
    mut joints: Query<(&JointPose, &JointLayer, &mut Transform)>,
) {
    let Ok(chain) = chains.get(event.entity) else {
        return;
    };
    for &joint in &chain.joints {
        if let Ok((pose, layer, transform)) = joints.get_mut(joint) {
            restore(pose, layer, transform);
        }
    }
}
