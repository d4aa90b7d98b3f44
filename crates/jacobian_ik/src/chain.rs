//! Serial chains of revolute joints: their description, forward kinematics and Jacobian.

#[cfg(feature = "bevy_reflect")]
use bevy_reflect::std_traits::ReflectDefault;
use glam::{Quat, Vec3, Vec4};

use crate::joint::{
    Joint, JointKind, Joints, half_angle_polynomials, half_angle_sin_cos, hinge_turn, in_range,
    unit,
};
use crate::{Frame, IkError};

/// A serial chain of revolute joints from a root frame to an effector.
///
/// Joints are stored parent before child; joint `i` hangs on joint `i - 1` and joint 0 on
/// [`root`](Self::root). The effector is a point fixed on the last joint's frame. The per-joint
/// arrays that the solver fills ([`joint_frames`](Self::joint_frames),
/// [`jacobian`](Self::jacobian)) are indexed like [`joints`](Self::joints), so a tree with several
/// effectors is the same arrays plus a parent index per joint.
///
/// # Example
/// ```
/// use jacobian_ik::{Chain, Joint, glam::Vec3};
///
/// // A planar two-bone arm along +X, bending about +Z.
/// let chain = Chain::new(
///     vec![
///         Joint::revolute(Vec3::ZERO, Vec3::Z),
///         Joint::revolute(Vec3::X, Vec3::Z),
///     ],
///     Vec3::X,
/// );
/// assert!((chain.effector_position() - Vec3::new(2.0, 0.0, 0.0)).length() < 1e-6);
/// assert_eq!(chain.reach(), 2.0);
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "bevy_reflect", derive(bevy_reflect::Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Debug, PartialEq, Default))]
pub struct Chain {
    /// World frame that joint 0 hangs on.
    pub root: Frame,
    /// The joints, parent before child.
    pub joints: Vec<Joint>,
    /// Effector position in the last joint's frame (the tip of the last bone, a tool point).
    pub effector: Vec3,
    /// Effector orientation in the last joint's frame (the tool frame's rotation): what a pose
    /// goal ([`Solver::solve_pose`](crate::Solver::solve_pose)) aligns with its rotation.
    /// Position solves do not use it.
    pub effector_rotation: Quat,
}

impl Chain {
    /// A chain at the world origin.
    #[must_use]
    pub fn new(joints: Vec<Joint>, effector: Vec3) -> Self {
        Self {
            root: Frame::IDENTITY,
            joints,
            effector,
            effector_rotation: Quat::IDENTITY,
        }
    }

    /// This chain with another root frame.
    #[must_use]
    pub fn with_root(mut self, root: Frame) -> Self {
        self.root = root;
        self
    }

    /// This chain with its effector turned by `rotation` in the last joint's frame (a tool
    /// frame; see [`effector_rotation`](Self::effector_rotation)).
    #[must_use]
    pub fn with_effector_rotation(mut self, rotation: Quat) -> Self {
        self.effector_rotation = rotation;
        self
    }

    /// The classic 4-DOF arm: a base yaw `θ0` about +Y at the root, then three pitch joints
    /// `θ1..θ3` about +Z, with bones of lengths `l0, l1, l2` along local +X.
    ///
    /// Its effector is at `f(θ, l) = P + (cos θ0·R, S, −sin θ0·R)` where
    /// `R = l0 cos θ1 + l1 cos(θ1+θ2) + l2 cos(θ1+θ2+θ3)` and
    /// `S = l0 sin θ1 + l1 sin(θ1+θ2) + l2 sin(θ1+θ2+θ3)`.
    ///
    /// # Example
    /// ```
    /// use jacobian_ik::{Chain, glam::Vec3};
    ///
    /// let arm = Chain::arm([1.0, 0.8, 0.6]);
    /// assert_eq!(arm.joints.len(), 4);
    /// assert!((arm.effector_position() - Vec3::new(2.4, 0.0, 0.0)).length() < 1e-6);
    /// ```
    #[must_use]
    pub fn arm(lengths: [f32; 3]) -> Self {
        let [l0, l1, l2] = lengths;
        Self::new(
            vec![
                Joint::revolute(Vec3::ZERO, Vec3::Y),
                Joint::revolute(Vec3::ZERO, Vec3::Z),
                Joint::revolute(Vec3::new(l0, 0.0, 0.0), Vec3::Z),
                Joint::revolute(Vec3::new(l1, 0.0, 0.0), Vec3::Z),
            ],
            Vec3::new(l2, 0.0, 0.0),
        )
    }

    /// Number of joints (degrees of freedom).
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// Whether the chain has no joints.
    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// Degrees of freedom: the number of Jacobian columns, one per hinge and three per ball.
    #[must_use]
    pub fn dofs(&self) -> usize {
        self.joints.dofs()
    }

    /// Whether any joint is a [ball](JointKind::Ball).
    #[must_use]
    pub fn has_balls(&self) -> bool {
        self.joints.iter().any(Joint::is_ball)
    }

    /// Whether every joint is a free hinge: no limits, unit weight, no ball (the shape the
    /// fast paths take).
    pub(crate) fn is_free(&self) -> bool {
        self.joints
            .iter()
            .all(|j| j.limits.is_none() && j.weight == 1.0 && !j.is_ball())
    }

    /// Copies the joint angles into `out` (which must have [`len`](Self::len) elements).
    pub fn angles_into(&self, out: &mut [f32]) {
        self.joints.angles_into(out);
    }

    /// Sets the joint angles from `angles` (taken in order; extra values are ignored).
    pub fn set_angles(&mut self, angles: &[f32]) {
        self.joints.set_angles(angles);
    }

    /// Checks that the chain can be solved: at least one joint, unit axes, unit rotations,
    /// finite values, valid limits, no coordinate beyond [`MAX_COORDINATE`].
    ///
    /// # Errors
    /// The first problem found, naming the joint.
    pub fn validate(&self) -> Result<(), IkError> {
        self.joints.validate_under(&self.root)?;
        for (index, joint) in self.joints.iter().enumerate() {
            joint.validate(index)?;
        }
        if !self.effector.is_finite()
            || !in_range(self.effector)
            || !self.effector_rotation.is_finite()
            || !unit(self.effector_rotation)
        {
            return Err(IkError::NonFiniteJoint {
                index: self.joints.len() - 1,
            });
        }
        Ok(())
    }

    /// Longest distance the effector can be from [`base`](Self::base), the first moving joint's
    /// pivot: the sum of the rigid links after it, a link running from one moving joint's pivot
    /// to the next one's (or to the effector) through any fixed or frozen joints between, at
    /// their current angles. A target farther than this from the base cannot be reached.
    /// (Without fixed joints, the sum of the bone lengths after joint 0.)
    #[must_use]
    pub fn reach(&self) -> f32 {
        if !self.joints.iter().any(Joint::is_fixed) {
            return self
                .joints
                .iter()
                .skip(1)
                .map(|j| j.offset.length())
                .sum::<f32>()
                + self.effector.length();
        }
        let mut sum = 0.0;
        self.for_each_link(|link| sum += link.length());
        sum
    }

    /// Shortest distance the effector can be from [`base`](Self::base), whatever the angles: a
    /// link longer than all the others together leaves a hole round the base (`2·longest −
    /// sum`, or 0). A target nearer the base than this cannot be reached either.
    #[must_use]
    pub fn inner_reach(&self) -> f32 {
        let longest = if self.joints.iter().any(Joint::is_fixed) {
            let mut longest = 0.0f32;
            self.for_each_link(|link| longest = longest.max(link.length()));
            longest
        } else {
            (self.joints.iter().skip(1))
                .map(|j| j.offset.length())
                .fold(self.effector.length(), f32::max)
        };
        (2.0 * longest - self.reach()).max(0.0)
    }

    /// World position of the first moving joint's pivot (joint 0's, unless fixed or frozen
    /// joints lead the chain), the point the chain reaches out from.
    #[must_use]
    pub fn base(&self) -> Vec3 {
        if self.joints.is_empty() {
            return self.root.translation;
        }
        let mut frame = self.root;
        for joint in &self.joints {
            if !joint.is_fixed() {
                return frame.transform_point(joint.offset);
            }
            frame = frame * joint.local_frame();
        }
        // Nothing moves: the effector is where the chain reaches from and to.
        frame.transform_point(self.effector)
    }

    /// Calls `f` with each rigid link from the first moving joint's pivot on, in the frame of
    /// the moving joint it hangs on: from one moving joint's pivot to the next one's, through
    /// the fixed joints between at their current angles, and the last to the effector. No link
    /// when no joint moves.
    fn for_each_link(&self, mut f: impl FnMut(Vec3)) {
        let Some(first) = self.joints.iter().position(|j| !j.is_fixed()) else {
            return;
        };
        let (mut link, mut turn) = (Vec3::ZERO, Quat::IDENTITY);
        for joint in &self.joints[first + 1..] {
            let step = link + turn * joint.offset;
            if joint.is_fixed() {
                link = step;
                turn *= joint.local_rotation();
            } else {
                f(step);
                (link, turn) = (Vec3::ZERO, Quat::IDENTITY);
            }
        }
        f(link + turn * self.effector);
    }

    /// Forward kinematics: writes each joint's world frame into `frames` (translation = the
    /// joint's pivot, rotation = including its own angle) and returns the effector's world
    /// position.
    ///
    /// # Panics
    /// If `frames` is shorter than [`len`](Self::len).
    pub fn joint_frames(&self, frames: &mut [Frame]) -> Vec3 {
        assert!(
            frames.len() >= self.joints.len(),
            "joint_frames needs one frame per joint ({} < {})",
            frames.len(),
            self.joints.len()
        );
        let mut parent = self.root;
        for (joint, frame) in self.joints.iter().zip(frames.iter_mut()) {
            parent = parent.mul_frame(&joint.local_frame());
            *frame = parent;
        }
        parent.transform_point(self.effector)
    }

    /// Hands `f` each joint's index and [`local_rotation`](Joint::local_rotation), to the bit,
    /// from the top joint down: the hinges' half-angle sines and cosines are worked out four
    /// joints at a time in SIMD lanes, by the same polynomials [`half_angle_sin_cos`] runs on
    /// one (a group with a half angle beyond `±π/2`, or a NaN, takes the one-by-one path).
    /// For a caller that needs every joint's rotation after a solve (to draw them): the same
    /// results as `local_rotation` joint by joint, in fewer instructions.
    ///
    /// ```
    /// use jacobian_ik::Chain;
    ///
    /// let mut arm = Chain::arm([1.0, 0.8, 0.6]);
    /// arm.set_angles(&[0.3, -1.2, 2.5, 0.7]);
    /// arm.for_each_local_rotation(|index, rotation| {
    ///     assert_eq!(rotation, arm.joints[index].local_rotation());
    /// });
    /// ```
    pub fn for_each_local_rotation(&self, mut f: impl FnMut(usize, Quat)) {
        for (group, joints) in self.joints.chunks(4).enumerate() {
            let mut angles = [0.0; 4];
            for (angle, joint) in angles.iter_mut().zip(joints) {
                *angle = joint.angle;
            }
            let x = 0.5 * Vec4::from_array(angles);
            let (sin, cos) = if x
                .abs()
                .cmple(Vec4::splat(core::f32::consts::FRAC_PI_2))
                .all()
            {
                half_angle_polynomials(x)
            } else {
                let pairs = angles.map(half_angle_sin_cos);
                (
                    Vec4::from_array(pairs.map(|(s, _)| s)),
                    Vec4::from_array(pairs.map(|(_, c)| c)),
                )
            };
            for (k, joint) in joints.iter().enumerate() {
                let turn = match joint.kind {
                    JointKind::Hinge => hinge_turn(joint.axis, (sin[k], cos[k])),
                    JointKind::Ball { rotation, .. } => rotation,
                };
                f(4 * group + k, joint.rest * turn);
            }
        }
    }

    /// The effector's world position (forward kinematics without keeping the frames).
    #[must_use]
    pub fn effector_position(&self) -> Vec3 {
        self.last_frame().transform_point(self.effector)
    }

    /// The effector's world frame: its position, and the last joint's rotation turned by
    /// [`effector_rotation`](Self::effector_rotation).
    #[must_use]
    pub fn effector_frame(&self) -> Frame {
        self.last_frame()
            .mul_frame(&Frame::new(self.effector, self.effector_rotation))
    }

    /// The last joint's world frame.
    fn last_frame(&self) -> Frame {
        let mut parent = self.root;
        for joint in &self.joints {
            parent = parent.mul_frame(&joint.local_frame());
        }
        parent
    }

    /// The positional Jacobian `∂effector/∂θ`, one column per degree of freedom: `aᵢ × (p − pᵢ)`
    /// with `aᵢ` the joint's world axis, `pᵢ` its pivot and `p` the effector, all from
    /// [`joint_frames`](Self::joint_frames). A ball joint has three columns, for the three axes
    /// of its own (turned) frame: its rotation `q` moves as `q · exp(ω)`, and the columns are
    /// `∂p/∂ω` at `ω = 0`.
    ///
    /// # Panics
    /// If `frames` is shorter than [`len`](Self::len) or `columns` than [`dofs`](Self::dofs).
    pub fn jacobian(&self, frames: &[Frame], effector: Vec3, columns: &mut [Vec3]) {
        let n = self.joints.len();
        assert!(frames.len() >= n, "jacobian needs one frame per joint");
        if !self.has_balls() {
            self.hinge_jacobian(frames, effector, columns);
            return;
        }
        assert!(
            columns.len() >= self.dofs(),
            "jacobian needs one column per degree of freedom"
        );
        let mut d = 0;
        for (joint, frame) in self.joints.iter().zip(frames) {
            let lever = effector - frame.translation;
            match joint.kind {
                JointKind::Hinge => {
                    columns[d] = (frame.rotation * joint.axis).cross(lever);
                    d += 1;
                }
                JointKind::Ball { .. } => {
                    for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
                        columns[d] = (frame.rotation * axis).cross(lever);
                        d += 1;
                    }
                }
            }
        }
    }
}

impl Chain {
    /// [`jacobian`](Self::jacobian) for a chain known to have no ball joints.
    #[inline]
    pub(crate) fn hinge_jacobian(&self, frames: &[Frame], effector: Vec3, columns: &mut [Vec3]) {
        assert!(
            frames.len() >= self.joints.len() && columns.len() >= self.joints.len(),
            "jacobian needs one frame and one column per joint"
        );
        for ((joint, frame), column) in self.joints.iter().zip(frames).zip(columns.iter_mut()) {
            // Turning about its own axis leaves the axis where it is, so the world axis is the
            // joint's full world rotation applied to the local axis.
            let axis = frame.rotation * joint.axis;
            *column = axis.cross(effector - frame.translation);
        }
    }
}

#[cfg(test)]
mod tests {
    use core::f32::consts::PI;

    use super::*;
    use crate::AngleLimits;

    /// `for_each_local_rotation` against `local_rotation`, bit for bit: chains of 1 to 9 joints
    /// (a partial group of four at the end), hinges about arbitrary axes with angles within and
    /// beyond `±π` (so a group takes either path), rests, balls, a NaN angle.
    #[test]
    fn local_rotations_four_at_a_time_are_the_joints_own() {
        let mut seed = 7u32;
        let mut uniform = move || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32
        };
        let mut seen = 0;
        for round in 0..400 {
            let len = 1 + round % 9;
            let mut joints = Vec::new();
            for k in 0..len {
                let axis =
                    Vec3::new(uniform() - 0.5, uniform() - 0.5, uniform() - 0.5 + 1e-3).normalize();
                let rest = Quat::from_axis_angle(
                    Vec3::new(uniform(), uniform() - 0.5, 1.0).normalize(),
                    uniform() * 6.0 - 3.0,
                );
                // Most rounds within ±π; every fifth may reach ±3π (the exact path).
                let span = if round % 5 == 0 { 3.0 * PI } else { PI };
                let mut joint = Joint::revolute(Vec3::X, axis);
                joint.rest = rest;
                joint.angle = (2.0 * uniform() - 1.0) * span;
                if (round + k) % 7 == 3 {
                    joint.kind = JointKind::Ball {
                        rotation: Quat::from_axis_angle(axis, uniform() * 2.0),
                        swing: None,
                    };
                }
                if round % 37 == 5 && k == len / 2 {
                    joint.angle = f32::NAN;
                }
                joints.push(joint);
            }
            let chain = Chain::new(joints, Vec3::X);
            let mut next = 0;
            chain.for_each_local_rotation(|index, rotation| {
                assert_eq!(index, next, "in order");
                next += 1;
                let own = chain.joints[index].local_rotation();
                let same =
                    rotation.to_array().map(f32::to_bits) == own.to_array().map(f32::to_bits);
                assert!(
                    same,
                    "round {round}, joint {index}: {rotation:?} against {own:?}"
                );
                seen += 1;
            });
            assert_eq!(next, len);
        }
        assert!(seen > 1_500);
    }

    #[test]
    fn validate_names_the_broken_joint() {
        let mut arm = Chain::arm([1.0, 1.0, 1.0]);
        assert_eq!(arm.validate(), Ok(()));
        arm.joints[2].angle = f32::NAN;
        assert_eq!(arm.validate(), Err(IkError::NonFiniteJoint { index: 2 }));
        arm.joints[2].angle = 0.0;
        arm.joints[1].axis = Vec3::ZERO;
        assert_eq!(arm.validate(), Err(IkError::InvalidAxis { index: 1 }));
        arm.joints[1].axis = Vec3::Z;
        arm.joints[3].limits = Some(AngleLimits::new(1.0, -1.0));
        assert_eq!(arm.validate(), Err(IkError::InvalidLimits { index: 3 }));
        assert_eq!(
            Chain::new(vec![], Vec3::X).validate(),
            Err(IkError::EmptyChain)
        );
    }

    #[test]
    fn reach_of_the_arm_is_the_sum_of_its_bones() {
        let arm = Chain::arm([1.0, 0.8, 0.6]);
        assert!((arm.reach() - 2.4).abs() < 1e-6, "reach {}", arm.reach());
    }
}
