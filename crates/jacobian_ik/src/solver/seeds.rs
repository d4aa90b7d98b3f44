//! What the solve loop does to the joints outside its steps: the small pseudo-random nudge off
//! a stuck pose, the restart seeds inside the limits, and the clamp into the limits at the
//! start. Fixed and frozen joints take no part in any of them.

use glam::{Quat, Vec3};

use crate::JointKind;
use crate::bounds::wrap_angle;

/// Largest nudge per joint, radians.
const NUDGE: f32 = 0.3;

/// Turns every joint by a deterministic pseudo-random angle in `[-NUDGE, NUDGE]` (scaled by its
/// weight when that is below 1; frozen and fixed joints stay put and draw nothing, so they do
/// not change the other joints' turns).
pub(crate) fn nudge(joints: &mut [crate::Joint], seed: &mut u32) {
    for joint in joints {
        if joint.weight > 0.0 {
            let unit = nudge_unit(seed);
            let size = NUDGE * joint.weight.min(1.0);
            match joint.kind {
                JointKind::Hinge => joint.angle = joint.admissible_angle(joint.angle + unit * size),
                JointKind::Ball { rotation, .. } => {
                    // A turn about a pseudo-random direction: two more draws for a ball.
                    let omega = Vec3::new(unit, nudge_unit(seed), nudge_unit(seed)) * size;
                    joint.set_rotation(crate::ball::turned(rotation, omega));
                }
            }
        }
    }
}

/// Brings every limited joint that may move inside its limits (a start from before the limits
/// were turned on); frozen joints (weight 0) stay where they are. A solve's best pose must be
/// one the limits allow.
pub(crate) fn clamp_into_limits(joints: &mut [crate::Joint]) {
    for joint in joints {
        if joint.weight <= 0.0 {
            continue;
        }
        match joint.kind {
            JointKind::Hinge => {
                if let Some(limits) = joint.limits {
                    joint.angle = limits.clamp(joint.angle);
                }
            }
            JointKind::Ball { rotation, .. } => joint.set_rotation(rotation),
        }
    }
}

/// Whether a joint of `joints` that may move has limits.
pub(crate) fn has_limits(joints: &[crate::Joint]) -> bool {
    joints
        .iter()
        .any(|joint| joint.weight > 0.0 && joint.has_limits())
}

/// Restart seed `k` for the joints that may move: point `k` of a Halton sequence over their
/// ranges (a prime base per moving joint, shifted so that seed 0 is the middle of every range),
/// kept a tenth of the range away from the limits; a joint without limits ranges over `[-π, π]`.
/// Frozen and fixed joints stay where they are and take no base, so a chain written with fixed
/// joints between its moving ones gets the seeds it would get without them.
pub(crate) fn seed_pose(joints: &mut [crate::Joint], k: u32) {
    const BASES: [u32; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];
    let moving = joints.iter_mut().filter(|joint| joint.weight > 0.0);
    for (i, joint) in moving.enumerate() {
        let u = (0.5 + radical_inverse(k, BASES[i % BASES.len()])).fract();
        let within = |range: Option<crate::AngleLimits>, u: f32| match range {
            Some(l) => l.min + (l.max - l.min) * (0.1 + 0.8 * u),
            None => wrap_angle(core::f32::consts::TAU * u),
        };
        match joint.kind {
            JointKind::Hinge => joint.angle = within(joint.limits, u),
            JointKind::Ball { swing, .. } => {
                // Seed 0 is the rest pose, the middle of the cone and of the twist range; the
                // others lean the bone by a Halton share of the cone (or up to a right angle
                // without one), toward a Halton direction round it, then twist it.
                let lean = (0.5 + radical_inverse(k, BASES[(i + 5) % BASES.len()])).fract();
                let round = radical_inverse(k, BASES[(i + 9) % BASES.len()]);
                let lean = if k == 0 {
                    0.0
                } else {
                    0.8 * swing.unwrap_or(core::f32::consts::FRAC_PI_2) * (lean - 0.5).abs() * 2.0
                };
                let normal = joint.axis.any_orthonormal_vector();
                let direction =
                    Quat::from_axis_angle(joint.axis, core::f32::consts::TAU * round) * normal;
                let twist = match joint.limits {
                    Some(_) => within(joint.limits, u),
                    None => wrap_angle(core::f32::consts::TAU * (u - 0.5)),
                };
                let twist = Quat::from_axis_angle(joint.axis, twist);
                joint.set_rotation(Quat::from_axis_angle(direction, lean) * twist);
            }
        }
    }
}

/// `k`'s digits in base `base` mirrored about the point: the van der Corput sequence.
fn radical_inverse(mut k: u32, base: u32) -> f32 {
    let (mut value, mut scale) = (0.0f64, 1.0f64);
    while k > 0 {
        scale /= f64::from(base);
        value += f64::from(k % base) * scale;
        k /= base;
    }
    value as f32
}

/// [`nudge`] for free joints (no limits, weight 1) given as their angles.
pub(crate) fn nudge_free(angles: &mut [f32], seed: &mut u32) {
    for angle in angles {
        *angle = wrap_angle(*angle + nudge_unit(seed) * NUDGE);
    }
}

/// The next pseudo-random number in `[-1, 1]`: xorshift32, reproducible, no dependency, plenty
/// for a nudge.
#[inline]
fn nudge_unit(seed: &mut u32) -> f32 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 17;
    *seed ^= *seed << 5;
    (*seed as f32 / u32::MAX as f32) * 2.0 - 1.0
}
