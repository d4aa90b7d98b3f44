//! Smooth rendering between fixed steps: joint rotations are interpolated between the results of
//! the last two solver steps.

use bevy::app::RunFixedMainLoopSystems;
use bevy::prelude::*;

use crate::execution::IkExecution;
use crate::{JointLayer, JointPose};

/// Interpolates rendered joint rotations between the last two solver steps (see
/// [`IkInterpolation`]); [`IkPlugin`](crate::IkPlugin) adds it.
pub struct IkInterpolationPlugin;

impl Plugin for IkInterpolationPlugin {
    fn build(&self, app: &mut App) {
        app.register_type::<IkInterpolation>()
            .init_resource::<IkInterpolation>()
            .add_systems(
                RunFixedMainLoop,
                (
                    restore_solved_rotations.in_set(RunFixedMainLoopSystems::BeforeFixedMainLoop),
                    interpolate_rotations.in_set(RunFixedMainLoopSystems::AfterFixedMainLoop),
                )
                    .run_if(interpolation_enabled),
            );
    }
}

/// Whether rendered joint rotations are interpolated between the last two solver steps.
///
/// The solver runs at the fixed rate (64 Hz by default) while frames come at the display's rate;
/// without interpolation a 60 Hz display shows the arm stepping. With it, every frame shows
/// `slerp(previous, current, Time<Fixed>::overstep_fraction())`, and the fixed schedule still
/// sees the solved rotation in the `Transform`. On by default; it only makes sense when
/// [`IkPlugin`](crate::IkPlugin) runs in a fixed schedule.
#[derive(Resource, Reflect, Debug, Clone, Copy, PartialEq, Eq)]
#[reflect(Resource, Default, Debug, PartialEq)]
pub struct IkInterpolation {
    /// Interpolate rendered rotations.
    pub enabled: bool,
}

impl Default for IkInterpolation {
    fn default() -> Self {
        Self { enabled: true }
    }
}

fn interpolation_enabled(interpolation: Res<IkInterpolation>) -> bool {
    interpolation.enabled
}

/// Before the fixed steps: put the solved rotation back, so fixed-schedule code sees it.
/// (Joints layered over an animation are drawn once per frame, not interpolated.)
fn restore_solved_rotations(
    mut joints: Query<(&JointPose, &JointLayer, &mut Transform)>,
    execution: Option<Res<IkExecution>>,
) {
    let restore = |(pose, layer, mut transform): (&JointPose, &JointLayer, Mut<Transform>)| {
        if !layer.active && transform.rotation != pose.current {
            transform.rotation = pose.current;
        }
    };
    IkExecution::or_default(execution).for_each_joint(&mut joints, restore);
}

/// After the fixed steps: show the rotation part-way between the last two solver steps.
fn interpolate_rotations(
    time: Res<Time<Fixed>>,
    mut joints: Query<(&JointPose, &JointLayer, &mut Transform)>,
    execution: Option<Res<IkExecution>>,
) {
    let t = time.overstep_fraction();
    let show = |(pose, layer, mut transform): (&JointPose, &JointLayer, Mut<Transform>)| {
        if layer.active {
            return;
        }
        let rotation = pose.previous.slerp(pose.current, t);
        if transform.rotation != rotation {
            transform.rotation = rotation;
        }
    };
    IkExecution::or_default(execution).for_each_joint(&mut joints, show);
}
