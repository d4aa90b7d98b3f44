//! The write-back: the angles the solves staged into their [`Joint`]s, and each changed joint's
//! rotation into its `Transform`.

use bevy::ecs::system::SystemChangeTick;
use bevy::prelude::*;

use super::pass::Pass;
use crate::components::{drawable, unit_rotation};
use crate::execution::IkExecution;
use crate::slots::{JointSeen, JointValues, Staged};
use crate::structure::IkStructure;
use crate::{Joint, JointLayer, JointPose};

/// Writes a staged angle (and a ball's turn) into its joint; returns whether it changed it
/// (unchanged values stay unchanged for change detection).
pub(crate) fn stage_into(joint: &mut Mut<Joint>, staged: &Staged) -> bool {
    let mut moved = false;
    if joint.angle != staged.angle {
        joint.angle = staged.angle;
        moved = true;
    }
    if let Some(kind) = staged.kind
        && joint.kind != *kind
    {
        joint.kind = *kind;
        moved = true;
    }
    moved
}

/// The one pass over the joints that writes them: the angles this step's solves staged (see
/// `JointValues`) into their [`Joint`]s, every changed joint's rotation into its `Transform`
/// (the one the solve staged with the angle; worked out here from the [`Joint`] when someone
/// else changed it since), and the interpolation pair shifted. The layered pass writes the
/// rotation of every joint of a layered chain, every frame (the animation wrote the bone since);
/// the fixed pass leaves those joints alone.
///
/// Joints are written here, after every chain was solved, rather than by the tasks that solve
/// them: a target or a chain's parent may hang below another chain's joint, and every solve
/// reads the world as the step found it. Streaming past every joint in table order is also
/// cheaper than finding only the moved chains' joints by entity.
pub(crate) fn write_joints<P: Pass>(
    mut joints: Query<(
        &mut Joint,
        &JointSeen,
        &JointLayer,
        &mut Transform,
        &mut JointPose,
    )>,
    values: Res<JointValues<P>>,
    ticks: SystemChangeTick,
    execution: Option<Res<IkExecution>>,
    mut structure: ResMut<IkStructure>,
) {
    // The tick the joints written here carry, which is not someone else's edit.
    structure.note_angles_written(P::LAYERED, &ticks);
    let write = |(mut joint, seen, layer, mut transform, mut pose): (
        Mut<Joint>,
        &JointSeen,
        &JointLayer,
        Mut<Transform>,
        Mut<JointPose>,
    )| {
        let staged = values.staged(seen.slot);
        if P::LAYERED {
            if !layer.active {
                return;
            }
            if let Some(staged) = staged {
                stage_into(&mut joint, &staged);
            }
            let rotation = layer.rotation(&joint);
            if drawable(rotation).is_none() {
                return;
            }
            // Unit already, to rounding (the base is a unit rotation, the turn too); the
            // base itself at weight 0, to the bit.
            pose.previous = rotation;
            pose.current = rotation;
            if transform.rotation != rotation {
                transform.rotation = rotation;
            }
            return;
        }
        // Changed since this pass last wrote it: by someone else.
        let foreign = joint.is_changed();
        // Nothing to do (neither solved this step nor moved the step before): whichever pass
        // the joint belongs to, the layer need not be read.
        if staged.is_none() && !foreign && pose.previous == pose.current {
            return;
        }
        if layer.active {
            return;
        }
        let moved = staged
            .as_ref()
            .is_some_and(|staged| stage_into(&mut joint, staged));
        if pose.previous != pose.current {
            pose.previous = pose.current;
        }
        let rotation = match staged {
            // Same angle as last step: the rotation is the one already there.
            _ if !moved && !foreign => return,
            // Worked out by the solve from its copy of this joint.
            Some(staged) if !foreign => staged.rotation,
            _ => unit_rotation(&joint),
        };
        // None: a NaN angle or a zero axis set by hand; the last good rotation stays.
        if let Some(rotation) = rotation {
            pose.current = rotation;
            if transform.rotation != rotation {
                transform.rotation = rotation;
            }
        }
    };
    IkExecution::or_default(execution).for_each_joint(&mut joints, write);
}
