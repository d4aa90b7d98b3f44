//! A closed-form fast path for the assignment's kind of chain: a base yaw about +Y, then pitch
//! joints about +Z on bones along +X. Forward kinematics and the Jacobian come out of one pass
//! over cumulative pitch angles, `f = P + (cos θ0·R, S, −sin θ0·R)`, instead of a quaternion
//! product per joint; the solver uses it whenever a chain has exactly this shape.

use glam::{Quat, Vec3};

use crate::chain::half_angle_sin_cos;
use crate::{Chain, wrap_angle};

/// Most pitch joints the fast path handles (the arm has three).
const MAX_PITCH: usize = 15;

/// A yaw-pitch chain in its own frame: origin at joint 0's pivot, axes of the root.
#[derive(Clone, Copy, Debug)]
pub(crate) struct YawPitch {
    /// World rotation of the root; the chain's frame turns with it.
    rotation: Quat,
    /// World position of joint 0's pivot.
    pivot: Vec3,
    /// Bone length after each pitch joint (to the next joint, the last one to the effector).
    lengths: [f32; MAX_PITCH],
    pitches: usize,
}

impl YawPitch {
    /// The fast path for `chain`, if it has the yaw-then-pitch shape exactly. Its angles must
    /// also pass [`angles_fit`](Self::angles_fit) on each solve.
    pub(crate) fn detect(chain: &Chain) -> Option<Self> {
        let joints = &chain.joints;
        let pitches = joints.len().checked_sub(1)?;
        if !(1..=MAX_PITCH).contains(&pitches)
            || joints[0].axis != Vec3::Y
            || joints[1].offset != Vec3::ZERO
            || joints.iter().any(|j| j.rest != Quat::IDENTITY)
            || joints[1..].iter().any(|j| j.axis != Vec3::Z)
            // Its sum-of-angles form wraps angles, which agrees with composing rotations only
            // for angles of ordinary size (found by the `solver` fuzz target: a start at 1e30
            // rad, and limits at 1e15 rad that clamp an angle there). Those solve on the general
            // path; a start far out is fast again from the next solve, once wrapped.
            // It maps targets into the root frame with the inverse rotation, which matches the
            // general path's forward rotation only for a unit quaternion (fuzzing found a
            // 2e-4 gap for |q|² = 0.9998); any root the solver accepts solves correctly on the
            // general path.
            || (chain.root.rotation.length_squared() - 1.0).abs() > 1e-6
            || joints
                .iter()
                .any(|j| j.limits.is_some_and(|l| big(l.min) || big(l.max)))
        {
            return None;
        }
        let along_x = |v: Vec3| (v.y == 0.0 && v.z == 0.0).then_some(v.x);
        let mut lengths = [0.0; MAX_PITCH];
        for (k, length) in lengths.iter_mut().enumerate().take(pitches) {
            let next = joints.get(k + 2).map_or(chain.effector, |j| j.offset);
            *length = along_x(next)?;
        }
        Some(Self {
            rotation: chain.root.rotation,
            pivot: chain.root.transform_point(joints[0].offset),
            lengths,
            pitches,
        })
    }

    /// Whether the chain's angles are of ordinary size, where the sum-of-angles form agrees with
    /// composing rotations (the part of [`detect`](Self::detect) that changes from solve to
    /// solve).
    #[inline]
    pub(crate) fn angles_fit(chain: &Chain) -> bool {
        !chain.joints.iter().any(|j| big(j.angle))
    }

    /// A world point in the chain's frame.
    #[inline]
    pub(crate) fn local_point(&self, world: Vec3) -> Vec3 {
        self.rotation.inverse() * (world - self.pivot)
    }

    /// The effector in the chain's frame, and the Jacobian's columns in that frame.
    #[inline]
    pub(crate) fn evaluate(&self, chain: &Chain, columns: &mut [Vec3]) -> Vec3 {
        let n = self.pitches;
        let (s0, c0) = sin_cos(chain.joints[0].angle);
        let mut sines = [0.0f32; MAX_PITCH];
        let mut cosines = [0.0f32; MAX_PITCH];
        let mut phi = 0.0;
        for k in 0..n {
            phi = wrap_angle(phi + chain.joints[k + 1].angle);
            let (s, c) = sin_cos(phi);
            sines[k] = self.lengths[k] * s;
            cosines[k] = self.lengths[k] * c;
        }
        // Suffix sums: joint k moves every bone from k on.
        let (mut dr, mut ds) = (0.0, 0.0);
        for k in (0..n).rev() {
            dr -= sines[k];
            ds += cosines[k];
            columns[k + 1] = Vec3::new(c0 * dr, ds, -s0 * dr);
        }
        // After the loop, -dr = S and ds = R over all bones.
        let (r, s) = (ds, -dr);
        columns[0] = Vec3::new(-s0 * r, 0.0, -c0 * r);
        Vec3::new(c0 * r, s, -s0 * r)
    }
}

/// An angle too large for the fast path (see [`YawPitch::detect`]).
#[inline]
fn big(angle: f32) -> bool {
    angle.abs() > 4.0 * core::f32::consts::TAU
}

/// `sin` and `cos` of an angle in `[-π, π]`, from the half-angle polynomials.
#[inline]
fn sin_cos(angle: f32) -> (f32, f32) {
    let (s, c) = half_angle_sin_cos(angle);
    (2.0 * s * c, (c - s) * (c + s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Frame, Joint};

    #[test]
    fn matches_the_general_path_on_the_arm() {
        let mut arm = Chain::arm([1.0, 0.8, 0.6]).with_root(Frame::new(
            Vec3::new(0.3, -1.0, 2.0),
            Quat::from_rotation_x(0.4),
        ));
        let fast = YawPitch::detect(&arm).expect("the arm has the yaw-pitch shape");
        let mut frames = [Frame::IDENTITY; 4];
        let mut general = [Vec3::ZERO; 4];
        let mut closed = [Vec3::ZERO; 4];
        for (i, angles) in [[0.3, -0.4, 1.2, -2.0], [3.0, 2.5, 2.9, -3.1], [0.0; 4]]
            .iter()
            .enumerate()
        {
            arm.set_angles(angles);
            let effector = arm.joint_frames(&mut frames);
            arm.jacobian(&frames, effector, &mut general);
            let local = fast.evaluate(&arm, &mut closed);
            assert!(
                (fast.local_point(effector) - local).length() < 1e-5,
                "case {i}: effector {} vs {local}",
                fast.local_point(effector)
            );
            for k in 0..4 {
                let expected = fast.rotation.inverse() * general[k];
                assert!(
                    (expected - closed[k]).length() < 1e-5,
                    "case {i}, column {k}"
                );
            }
        }
    }

    #[test]
    fn other_shapes_take_the_general_path() {
        let mut arm = Chain::arm([1.0, 0.8, 0.6]);
        arm.joints[2].offset.y = 0.1;
        assert!(YawPitch::detect(&arm).is_none());
        let chain = Chain::new(vec![Joint::revolute(Vec3::ZERO, Vec3::Z); 3], Vec3::X);
        assert!(YawPitch::detect(&chain).is_none());
    }
}
