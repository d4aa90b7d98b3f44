//! Smooth drawing between fixed steps, for the chains that ask for it: their joint rotations are
//! interpolated between the results of the last two solver steps.

use bevy::app::RunFixedMainLoopSystems;
use bevy::prelude::*;

use jacobian_ik::{Frame, StopReason};

use crate::chain_state::ChainState;
use crate::{IkChain, IkReport, IkSettings, IkStatus, JointLayer, JointPose};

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

/// After the fixed steps: show the rotation part-way between the last two solver steps, and
/// judge the pose so drawn in the chain's report (see [`judge_drawn`]).
fn interpolate_rotations(
    time: Res<Time<Fixed>>,
    mut chains: Query<(&IkChain, &ChainState, &IkSettings, &mut IkReport), With<IkInterpolation>>,
    mut joints: Query<(&JointPose, &JointLayer, &mut Transform)>,
) {
    let t = time.overstep_fraction();
    for (chain, state, settings, mut report) in &mut chains {
        let mut frame = chain.chain.root;
        let mut drawn_whole = true;
        for (&joint, solved) in chain.joints.iter().zip(&chain.chain.joints) {
            let Ok((pose, layer, mut transform)) = joints.get_mut(joint) else {
                drawn_whole = false;
                continue;
            };
            if layer.active {
                drawn_whole = false;
                continue;
            }
            let rotation = pose.previous.slerp(pose.current, t);
            if transform.rotation != rotation {
                transform.rotation = rotation;
            }
            frame = frame.mul_frame(&Frame::new(solved.offset, rotation));
        }
        if drawn_whole && let Some(target) = state.target_local {
            let drawn = frame.transform_point(chain.chain.effector);
            judge_drawn(chain, state, settings, &mut report, drawn, target);
        }
    }
}

/// The report of a chain drawn part-way between its last two steps describes that pose: its
/// error is the drawn effector's, and a solve that converged is [`IkStatus::Blended`] while
/// the drawn effector (`drawn`, in the chain parent's space) is farther than the tolerance from
/// the `target` (a speed-limited one stays [`IkStatus::SpeedLimited`]); the solve's own outcome
/// is then `solved`. Judged every frame, from the step's own outcome (kept in `solved` once
/// judged).
fn judge_drawn(
    chain: &IkChain,
    state: &ChainState,
    settings: &IkSettings,
    report: &mut Mut<IkReport>,
    drawn: Vec3,
    target: Vec3,
) {
    let solve = report.solved.unwrap_or(report.status);
    let IkStatus::Stopped(_) = solve else {
        return;
    };
    let miss = drawn.distance(target);
    let error = match state.uniform_scale {
        Some(scale) => scale * miss,
        None => (chain.parent_to_world.transform_point3(drawn))
            .distance(chain.parent_to_world.transform_point3(target)),
    };
    let (status, solved) = if miss <= settings.tolerance {
        (
            StopReason::Converged.into(),
            (solve != StopReason::Converged.into()).then_some(solve),
        )
    } else if report.status == IkStatus::SpeedLimited {
        (IkStatus::SpeedLimited, Some(solve))
    } else {
        (IkStatus::Blended, Some(solve))
    };
    if report.status != status || report.solved != solved || report.error != error {
        let report = report.as_mut();
        report.status = status;
        report.solved = solved;
        report.error = error;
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
