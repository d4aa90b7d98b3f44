//! IK layered over an animation: the systems of the [`Layered`](crate::solve::pass::Layered) pass
//! that the fixed pass does not have (the blend weight's fade, the animated pose under each
//! joint, the blend drawn), and the hand-back when a chain stops being layered.

use core::sync::atomic::{AtomicU32, Ordering};

use bevy::app::AnimationSystems;
use bevy::prelude::*;
use bevy::transform::TransformSystems;

use crate::IkSystems;
use crate::chain_state::ChainState;
use crate::execution::IkExecution;
use crate::lod::ration_chains;
use crate::registry::ensure_core;
use crate::slots::{JointSeen, JointSlots, JointValues};
use crate::solve::pass::Layered;
use crate::solve::{groups, prepare, solving, writeback};
use crate::structure::{IkStructure, watch_joints};
use crate::{
    AngleLimits, IkChain, IkLayer, IkReport, IkSettings, IkStatus, Joint, JointLayer, JointPose,
    StopReason,
};

/// The layered pass: each frame, the chains with an [`IkLayer`] are prepared, solved over the
/// pose the animation just wrote and drawn at their blend weight, in [`IkSystems::Layered`]
/// (`PostUpdate`, after [`AnimationSystems`], before [`TransformSystems::Propagate`]). Part of
/// [`IkPlugins`](crate::IkPlugins).
pub struct IkLayerPlugin;

impl Plugin for IkLayerPlugin {
    fn build(&self, app: &mut App) {
        ensure_core(app);
        app.init_resource::<solving::Deferred<Layered>>()
            .init_resource::<AnimatedBases>()
            .init_resource::<JointValues<Layered>>()
            .init_resource::<groups::IkGroups<Layered>>()
            .add_observer(on_layer_added)
            .add_observer(on_layer_removed)
            .configure_sets(
                PostUpdate,
                IkSystems::Body
                    .after(AnimationSystems)
                    .before(IkSystems::Layered),
            )
            .configure_sets(
                PostUpdate,
                IkSystems::Layered
                    .after(AnimationSystems)
                    .after(IkSystems::Last)
                    .before(TransformSystems::Propagate),
            )
            .add_systems(
                PostUpdate,
                (
                    fade_layers,
                    watch_joints::<Layered>,
                    prepare::prepare_chains::<Layered>,
                    activate_layers,
                    take_animated_bases,
                    take_animated_pose,
                    groups::group_chains::<Layered>,
                    ration_chains,
                    solving::solve_chains::<Layered>,
                    groups::solve_groups::<Layered>,
                    draw_layers,
                    writeback::write_joints::<Layered>,
                )
                    .chain()
                    .in_set(IkSystems::Layered),
            );
    }
}

/// Moves every fading [`IkLayer`]'s weight by this frame's time.
pub(crate) fn fade_layers(time: Res<Time>, mut layers: Query<&mut IkLayer>) {
    let seconds = time.delta_secs();
    for mut layer in &mut layers {
        if layer.fade.is_some() {
            layer.advance(seconds);
        }
    }
}

/// Makes the joints of each layered chain built anew this frame layered ones: a joint's base is
/// the rotation its bone has, when someone other than the plugin wrote it since the plugin last
/// drew it, else (a joint not layered before) its rest. The joints of chains kept from the last
/// frame are layered already (a chain that stops being layered rebuilds them all).
pub(crate) fn activate_layers(
    effectors: Query<(&IkChain, &ChainState), With<IkLayer>>,
    mut joints: Query<(&Joint, &Transform, &JointPose, &mut JointLayer)>,
) {
    for (chain, state) in &effectors {
        if !state.fresh {
            continue;
        }
        for &entity in &chain.joints {
            let Ok((joint, transform, pose, mut layer)) = joints.get_mut(entity) else {
                continue;
            };
            if !layer.active {
                layer.active = true;
                layer.base = if transform.rotation != pose.current {
                    transform.rotation
                } else {
                    joint.rest
                };
            }
        }
    }
}

/// Each layered joint's base this frame and the limits on the IK's turn over it (see
/// [`limits_over`]), by the joint's slot (see `slots::JointSlots`): written by
/// [`take_animated_bases`] in its pass over the joints, read by [`take_animated_pose`] chain by
/// chain from one dense array instead of from the joints' components. Per slot the bits of the
/// base's `x, y, z, w` and of the limits' `min, max` (NaN for none).
#[derive(Resource, Default)]
pub(crate) struct AnimatedBases(Vec<[AtomicU32; 6]>);

impl AnimatedBases {
    fn store(&self, slot: u32, base: Quat, limits: Option<AngleLimits>) {
        let Some(cells) = self.0.get(slot as usize) else {
            return;
        };
        let (min, max) = limits.map_or((f32::NAN, f32::NAN), |l| (l.min, l.max));
        let values = [base.x, base.y, base.z, base.w, min, max];
        for (cell, value) in cells.iter().zip(values) {
            cell.store(value.to_bits(), Ordering::Relaxed);
        }
    }

    fn load(&self, slot: u32) -> Option<(Quat, Option<AngleLimits>)> {
        let cells = self.0.get(slot as usize)?;
        let [x, y, z, w, min, max] = cells
            .each_ref()
            .map(|c| f32::from_bits(c.load(Ordering::Relaxed)));
        let limits = (!min.is_nan()).then(|| AngleLimits::new(min, max));
        let base = Quat::from_xyzw(x, y, z, w);
        // (A slot never written this step's way holds zeros: no base.)
        (base.length_squared() > 0.5).then_some((base, limits))
    }
}

/// Takes each layered joint's base from its bone as the animation left it this frame: a
/// rotation other than the one the plugin last drew was written by someone else this frame,
/// and is the new base. A bone that nothing else wrote keeps its base, so the IK's turn is
/// never applied on top of itself. One streaming pass over the joints, which also leaves each
/// base and its limits in [`AnimatedBases`] for the chains.
pub(crate) fn take_animated_bases(
    mut joints: Query<(&Joint, &JointSeen, &Transform, &JointPose, &mut JointLayer)>,
    slots: Res<JointSlots>,
    mut bases: ResMut<AnimatedBases>,
    execution: Option<Res<IkExecution>>,
) {
    let len = slots.len() as usize;
    if bases.0.len() < len {
        bases.0.resize_with(len, Default::default);
    }
    let bases = &*bases;
    IkExecution::or_default(execution).for_each_joint(
        &mut joints,
        |(joint, seen, transform, pose, mut layer): (
            &Joint,
            &JointSeen,
            &Transform,
            &JointPose,
            Mut<JointLayer>,
        )| {
            if !layer.active {
                return;
            }
            if transform.rotation != pose.current {
                layer.base = transform.rotation;
            }
            bases.store(seen.slot, layer.base, limits_over(joint, layer.base));
        },
    );
}

/// Puts each layered joint's base under its chain's solve, in place of the joint's rest pose,
/// with its limits shifted to hold from the rest (see [`limits_over`]); the chains in parallel,
/// each reading its joints' slots of [`AnimatedBases`].
pub(crate) fn take_animated_pose(
    mut effectors: Query<(&mut IkChain, &mut ChainState), With<IkLayer>>,
    bases: Res<AnimatedBases>,
) {
    effectors.par_iter_mut().for_each(|(mut chain, mut state)| {
        let state = state.bypass_change_detection();
        for (&slot, solver_joint) in state.slots.iter().zip(&mut chain.chain.joints) {
            if let Some((base, limits)) = bases.load(slot) {
                solver_joint.rest = base;
                solver_joint.limits = limits;
            }
        }
        // The effector moved with the animation: the solve starts from this frame's pose.
        state.effector_local = None;
        state.fresh = false;
    });
}

/// A layered hinge's limits on the IK's turn over the animated rotation `base`: its limits are
/// angles from its rest pose (the file's rest, for a rig), and the animation has already turned
/// it by the twist of `rest⁻¹ · base` about its axis, so the turn's range is shifted back by
/// that much. A knee limited to `0..2.6` from straight stays so whatever the walk bends it by.
/// A ball's cone and twist range stay about its animated rotation.
fn limits_over(joint: &Joint, base: Quat) -> Option<AngleLimits> {
    let limits = joint.limits?;
    if joint.is_ball() || joint.is_fixed() {
        return Some(limits);
    }
    let axis = joint.axis.try_normalize()?;
    let (_, animated) = jacobian_ik::swing_twist(joint.rest.inverse() * base, axis);
    Some(AngleLimits::new(
        limits.min - animated,
        limits.max - animated,
    ))
}

/// Hands each layered chain's blend weight to its joints, and, when it is a blend (weight
/// below 1), measures the pose that will be drawn rather than the solved one: the report's
/// error and status describe the drawing, the solve's own status moves to
/// [`IkReport::solved`].
pub(crate) fn draw_layers(
    mut effectors: Query<(&IkChain, &IkLayer, &IkSettings, &ChainState, &mut IkReport)>,
    mut joints: Query<&mut JointLayer>,
) {
    for (chain, layer, settings, state, mut report) in &mut effectors {
        // No target, disabled: the animation alone. A chain that could not be solved keeps
        // its last good turn over the animation.
        let weight = match report.status {
            IkStatus::Stopped(_)
            | IkStatus::SpeedLimited
            | IkStatus::Invalid
            | IkStatus::Skipped => layer.drawn_weight(),
            IkStatus::NoTarget | IkStatus::Disabled | IkStatus::Blended => 0.0,
        };
        for &entity in &chain.joints {
            if let Ok(mut joint) = joints.get_mut(entity)
                && joint.weight != weight
            {
                joint.weight = weight;
            }
        }
        let report = &mut *report;
        // A speed limit's hold-back has set `solved` already (this frame's solve).
        if report.status != IkStatus::SpeedLimited {
            report.solved = None;
        }
        if weight < 1.0
            && matches!(
                report.status,
                IkStatus::Stopped(_)
                    | IkStatus::SpeedLimited
                    | IkStatus::Disabled
                    | IkStatus::Skipped
            )
            && let Some(target) = chain.target
        {
            let drawn = chain.blended_effector_world(weight);
            report.error = drawn.distance(target);
            if let IkStatus::Stopped(_) | IkStatus::SpeedLimited = report.status {
                // Judged as the solve judges its pose: in the chain parent's space.
                let miss = state.target_local.map_or(f32::INFINITY, |local| {
                    state
                        .world_to_parent
                        .transform_point3(drawn)
                        .distance(local)
                });
                report.solved = Some(report.solved.unwrap_or(report.status));
                report.status = if miss <= settings.tolerance {
                    StopReason::Converged.into()
                } else {
                    IkStatus::Blended
                };
            }
        }
    }
}

/// A chain stops being layered: its joints go back to the fixed-schedule solve, which rebuilds
/// the chain with the joints' rest poses and writes their rotations at the next step.
pub(crate) fn on_layer_removed(
    event: On<Remove, IkLayer>,
    mut chains: Query<(&IkChain, &mut IkReport)>,
    mut joints: Query<(&mut Joint, &mut JointLayer)>,
    mut structure: ResMut<IkStructure>,
) {
    structure.bump();
    let Ok((chain, mut report)) = chains.get_mut(event.entity) else {
        return;
    };
    // What the fixed pass draws is what it solves.
    report.solved = None;
    for &entity in &chain.joints {
        if let Ok((mut joint, mut layer)) = joints.get_mut(entity) {
            layer.active = false;
            layer.weight = 0.0;
            joint.set_changed();
        }
    }
}

/// A chain becomes layered: rebuilt, so that nothing of the fixed pass's is kept.
pub(crate) fn on_layer_added(_event: On<Insert, IkLayer>, mut structure: ResMut<IkStructure>) {
    structure.bump();
}
