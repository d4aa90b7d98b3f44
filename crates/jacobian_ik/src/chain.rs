//! Serial chains of revolute joints: their description, forward kinematics and Jacobian.

use core::f32::consts::PI;
use core::ops::{Add, Div, Mul, Sub};

#[cfg(feature = "bevy_reflect")]
use bevy_reflect::std_traits::ReflectDefault;
use glam::{Quat, Vec3, Vec4};

use crate::{Frame, IkError};

/// Inclusive bounds on a joint's angle, in radians, measured from the joint's rest rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "bevy_reflect", derive(bevy_reflect::Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Debug, PartialEq))]
pub struct AngleLimits {
    /// The smallest angle the joint may take.
    pub min: f32,
    /// The largest angle the joint may take.
    pub max: f32,
}

impl AngleLimits {
    /// Limits from `min` to `max` (radians).
    #[inline]
    #[must_use]
    pub const fn new(min: f32, max: f32) -> Self {
        Self { min, max }
    }

    /// `angle` moved inside the limits.
    #[inline]
    #[must_use]
    pub fn clamp(&self, angle: f32) -> f32 {
        angle.clamp(self.min, self.max)
    }

    /// Whether `angle` lies inside the limits.
    #[inline]
    #[must_use]
    pub fn contains(&self, angle: f32) -> bool {
        (self.min..=self.max).contains(&angle)
    }

    fn is_valid(&self) -> bool {
        self.min.is_finite() && self.max.is_finite() && self.min <= self.max
    }
}

/// How a joint turns: about one axis, or freely like a shoulder.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "bevy_reflect", derive(bevy_reflect::Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Debug, PartialEq, Default))]
pub enum JointKind {
    /// One degree of freedom: [`angle`](Joint::angle) about [`axis`](Joint::axis), within
    /// [`limits`](Joint::limits).
    #[default]
    Hinge,
    /// Three rotational degrees of freedom (a shoulder, a hip): the joint turns by `rotation`
    /// on top of its rest rotation. [`axis`](Joint::axis) is the twist axis (the bone's
    /// direction in the rest frame), [`limits`](Joint::limits) the twist range about it, and
    /// `swing` the half-angle of the cone the twist axis stays in. The solver moves `rotation`
    /// through the exponential map, never through Euler angles; [`angle`](Joint::angle) is
    /// unused.
    Ball {
        /// The joint's turn in its rest frame: a unit quaternion, identity at rest.
        rotation: Quat,
        /// Largest angle (radians, in `[0, π]`) between the twist axis at rest and turned.
        swing: Option<f32>,
    },
}

/// One joint: a pivot on its parent, a rest rotation, and a turn, either an angle about one
/// axis (a hinge) or a free rotation (a [ball](JointKind::Ball)).
///
/// The joint's frame relative to its parent is a translation by [`offset`](Self::offset) and a
/// rotation by `rest * Quat::from_axis_angle(axis, angle)` (a ball's: `rest * rotation`). That
/// is exactly a Bevy `Transform` without scale, which is how the plugin maps bone entities onto
/// joints: `offset` is the bone's translation, `rest` its rotation when it became a joint.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "bevy_reflect", derive(bevy_reflect::Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Debug, PartialEq))]
pub struct Joint {
    /// Position of this joint's pivot in its parent's frame: the bone from the parent to here.
    /// It may be zero (two joints on one pivot, like the arm's base yaw and shoulder pitch).
    pub offset: Vec3,
    /// Rotation relative to the parent before the joint turns (the rest pose).
    pub rest: Quat,
    /// Unit rotation axis, in the joint's rest frame.
    pub axis: Vec3,
    /// Current angle about [`axis`](Self::axis), in radians.
    pub angle: f32,
    /// Optional bounds on [`angle`](Self::angle). The solver never steps past them: a joint
    /// that would is held at its limit and the step is recomputed for the others.
    pub limits: Option<AngleLimits>,
    /// How readily this joint moves, relative to the others: `1` by default, `0` frozen, `0.25`
    /// a stiff joint that takes a quarter of its share (the solve minimizes
    /// `Σ Δθᵢ² / weightᵢ`). Finite and `>= 0`.
    pub weight: f32,
    /// A hinge or a ball.
    pub kind: JointKind,
}

impl Joint {
    /// A joint at `offset` turning about `axis` (normalized here), at rest, angle 0, no limits.
    ///
    /// A zero or non-finite `axis` is kept as given and reported by [`Chain::validate`].
    #[must_use]
    pub fn revolute(offset: Vec3, axis: Vec3) -> Self {
        Self {
            offset,
            rest: Quat::IDENTITY,
            axis: axis.normalize_or_zero(),
            angle: 0.0,
            limits: None,
            weight: 1.0,
            kind: JointKind::Hinge,
        }
    }

    /// A ball joint at `offset` (three rotational degrees of freedom) whose bone points along
    /// `twist_axis` in its rest frame (normalized here), at rest, with no limits.
    ///
    /// # Example
    /// ```
    /// use jacobian_ik::{Chain, Joint, Solver, SolverSettings, glam::Vec3};
    ///
    /// // A shoulder and an elbow: the ball alone can point the upper arm anywhere.
    /// let mut arm = Chain::new(
    ///     vec![
    ///         Joint::ball(Vec3::ZERO, Vec3::X).with_swing(2.0).with_limits(-1.0, 1.0),
    ///         Joint::revolute(Vec3::X, Vec3::Z),
    ///     ],
    ///     Vec3::X,
    /// );
    /// let target = Vec3::new(0.4, 1.2, 0.8);
    /// let report = Solver::new(SolverSettings::default()).solve(&mut arm, target).unwrap();
    /// assert!(report.converged(), "{report:?}");
    /// ```
    #[must_use]
    pub fn ball(offset: Vec3, twist_axis: Vec3) -> Self {
        Self {
            kind: JointKind::Ball {
                rotation: Quat::IDENTITY,
                swing: None,
            },
            ..Self::revolute(offset, twist_axis)
        }
    }

    /// This ball joint with a swing cone: its twist axis stays within `max` radians of where
    /// it is at rest. A hinge is returned as it is.
    #[must_use]
    pub fn with_swing(mut self, max: f32) -> Self {
        if let JointKind::Ball { swing, .. } = &mut self.kind {
            *swing = Some(max);
        }
        self
    }

    /// This ball joint turned by `rotation` (in its rest frame). A hinge is returned as it is.
    #[must_use]
    pub fn with_rotation(mut self, turn: Quat) -> Self {
        if let JointKind::Ball { rotation, .. } = &mut self.kind {
            *rotation = turn;
        }
        self
    }

    /// Whether this is a [ball](JointKind::Ball) joint.
    #[inline]
    #[must_use]
    pub fn is_ball(&self) -> bool {
        matches!(self.kind, JointKind::Ball { .. })
    }

    /// Degrees of freedom: 1 for a hinge, 3 for a ball (Jacobian columns and step entries).
    #[inline]
    #[must_use]
    pub fn dofs(&self) -> usize {
        match self.kind {
            JointKind::Hinge => 1,
            JointKind::Ball { .. } => 3,
        }
    }

    /// Takes `solved`'s pose (its angle and, for a ball, its rotation): a solve's result copied
    /// back into the joint it was solved from.
    #[inline]
    pub fn take_pose(&mut self, solved: &Joint) {
        self.angle = solved.angle;
        self.kind = solved.kind;
    }

    /// The joint's turn in its rest frame: the rotation about the axis (a hinge), or the
    /// ball's rotation.
    #[inline]
    #[must_use]
    pub fn turn(&self) -> Quat {
        match self.kind {
            JointKind::Hinge => hinge_turn(self.axis, half_angle_sin_cos(self.angle)),
            JointKind::Ball { rotation, .. } => rotation,
        }
    }

    /// A fixed joint: a rigid offset with a rotation (a flange, a tool mount, a bone the rig
    /// does not move), placed in the chain like any joint. It has weight 0, so no solve ever
    /// turns it, and its Jacobian column counts for nothing.
    ///
    /// # Example
    /// ```
    /// use jacobian_ik::{Chain, Joint, glam::{Quat, Vec3}};
    ///
    /// // A hinge, then a mount turned a quarter round +Z, then a second hinge.
    /// let chain = Chain::new(
    ///     vec![
    ///         Joint::revolute(Vec3::ZERO, Vec3::Z),
    ///         Joint::fixed(Vec3::X, Quat::from_rotation_z(core::f32::consts::FRAC_PI_2)),
    ///         Joint::revolute(Vec3::ZERO, Vec3::Z),
    ///     ],
    ///     Vec3::X,
    /// );
    /// assert!(chain.joints[1].is_fixed());
    /// assert!((chain.effector_position() - Vec3::new(1.0, 1.0, 0.0)).length() < 1e-6);
    /// ```
    #[must_use]
    pub fn fixed(offset: Vec3, rotation: Quat) -> Self {
        Self {
            rest: rotation,
            weight: 0.0,
            ..Self::revolute(offset, Vec3::X)
        }
    }

    /// Whether no solve turns this joint: its [`weight`](Self::weight) is 0 (a
    /// [`fixed`](Self::fixed) joint, or a frozen one).
    #[inline]
    #[must_use]
    pub fn is_fixed(&self) -> bool {
        self.weight == 0.0
    }

    /// This joint with its rest rotation set.
    #[must_use]
    pub fn with_rest(mut self, rest: Quat) -> Self {
        self.rest = rest;
        self
    }

    /// This joint with its angle set.
    #[must_use]
    pub fn with_angle(mut self, angle: f32) -> Self {
        self.angle = angle;
        self
    }

    /// This joint with angle limits (radians).
    #[must_use]
    pub fn with_limits(mut self, min: f32, max: f32) -> Self {
        self.limits = Some(AngleLimits::new(min, max));
        self
    }

    /// This joint with a mobility weight (`0` freezes it; see [`weight`](Self::weight)).
    #[must_use]
    pub fn with_weight(mut self, weight: f32) -> Self {
        self.weight = weight;
        self
    }

    /// The joint's rotation relative to its parent: rest, then the turn about the axis.
    #[inline]
    #[must_use]
    pub fn local_rotation(&self) -> Quat {
        self.rest * self.turn()
    }

    /// This joint with its turn scaled by `weight`: the angle times `weight` (a hinge), or the
    /// rotation slerped from identity by `weight` (a ball, `exp(weight · log q)`). At `1` it is
    /// the joint as it is; at `0`, at rest. What a blend between a pose and the IK's draws.
    #[must_use]
    pub fn scaled(&self, weight: f32) -> Self {
        match self.kind {
            JointKind::Hinge => Self {
                angle: self.angle * weight,
                ..*self
            },
            JointKind::Ball { rotation, swing } => Self {
                kind: JointKind::Ball {
                    rotation: if weight == 1.0 {
                        rotation
                    } else {
                        Quat::IDENTITY.slerp(rotation, weight)
                    },
                    swing,
                },
                ..*self
            },
        }
    }

    /// The joint's frame relative to its parent.
    #[inline]
    #[must_use]
    pub fn local_frame(&self) -> Frame {
        Frame::new(self.offset, self.local_rotation())
    }

    /// `angle` brought inside the limits, or wrapped into `[-π, π]` when the joint has none (so
    /// that warm-started angles never grow without bound).
    #[inline]
    #[must_use]
    pub fn admissible_angle(&self, angle: f32) -> f32 {
        match self.limits {
            Some(limits) => limits.clamp(angle),
            None => wrap_angle(angle),
        }
    }

    /// A ball's `rotation` brought inside its swing cone and twist range
    /// ([`project_into_limits`](crate::project_into_limits)); a hinge's turn as it is.
    #[inline]
    #[must_use]
    pub fn admissible_rotation(&self, rotation: Quat) -> Quat {
        match self.kind {
            JointKind::Ball { swing, .. } if swing.is_some() || self.limits.is_some() => {
                crate::ball::project_into_limits(rotation, self.axis, swing, self.limits)
            }
            _ => rotation,
        }
    }

    /// Whether the joint has limits of any kind: angle limits (a hinge's), a swing cone or a
    /// twist range (a ball's).
    #[inline]
    #[must_use]
    pub fn has_limits(&self) -> bool {
        self.limits.is_some() || matches!(self.kind, JointKind::Ball { swing: Some(_), .. })
    }

    /// Sets a ball's rotation (brought inside its limits); a hinge is left as it is.
    #[inline]
    pub(crate) fn set_rotation(&mut self, turn: Quat) {
        let turn = self.admissible_rotation(turn);
        if let JointKind::Ball { rotation, .. } = &mut self.kind {
            *rotation = turn;
        }
    }

    /// Checks that the joint can be solved (finite values within
    /// [`MAX_COORDINATE`](crate::MAX_COORDINATE), unit rest rotation and axis, valid limits and
    /// weight); `index` names it in the error.
    pub(crate) fn validate(&self, index: usize) -> Result<(), IkError> {
        if !self.offset.is_finite()
            || !in_range(self.offset)
            || !self.rest.is_finite()
            || !self.angle.is_finite()
        {
            return Err(IkError::NonFiniteJoint { index });
        }
        if !unit(self.rest) {
            return Err(IkError::InvalidRest { index });
        }
        if !self.axis.is_finite() || (self.axis.length_squared() - 1.0).abs() > 1e-3 {
            return Err(IkError::InvalidAxis { index });
        }
        if self.limits.is_some_and(|l| !l.is_valid()) {
            return Err(IkError::InvalidLimits { index });
        }
        if let JointKind::Ball { rotation, swing } = self.kind {
            if !rotation.is_finite() {
                return Err(IkError::NonFiniteJoint { index });
            }
            if !unit(rotation) {
                return Err(IkError::InvalidRest { index });
            }
            if swing.is_some_and(|s| !(0.0..=PI).contains(&s)) {
                return Err(IkError::InvalidLimits { index });
            }
        }
        if !(self.weight.is_finite() && self.weight >= 0.0) {
            return Err(IkError::InvalidWeight { index });
        }
        Ok(())
    }
}

/// A hinge's turn about `axis`, from the sine and cosine of its half angle: the one formula of
/// [`Joint::turn`] and [`Chain::for_each_local_rotation`], which agree to the bit.
#[inline]
fn hinge_turn(axis: Vec3, (sin, cos): (f32, f32)) -> Quat {
    Quat::from_xyzw(axis.x * sin, axis.y * sin, axis.z * sin, cos)
}

/// `sin(angle / 2)` and `cos(angle / 2)`: what a rotation quaternion needs. The solver keeps
/// angles in `[-π, π]` (or within limits), so the half angle is within `±π/2`, where two short
/// minimax polynomials are accurate to a few ulp of `f32`; that is several times faster than
/// `f32::sin_cos` in the innermost loop. Other angles take the exact path.
#[inline]
#[must_use]
pub fn half_angle_sin_cos(angle: f32) -> (f32, f32) {
    let x = 0.5 * angle;
    if x.abs() > core::f32::consts::FRAC_PI_2 {
        return x.sin_cos();
    }
    half_angle_polynomials(x)
}

/// The polynomials of [`half_angle_sin_cos`] for `|x| ≤ π/2`, on `f32` or on `Vec4` lanes
/// (`solve_many`), which agree to the bit because they are this one function.
#[inline(always)]
pub(crate) fn half_angle_polynomials<T>(x: T) -> (T, T)
where
    T: Copy + Mul<Output = T> + Div<f32, Output = T>,
    f32: Add<T, Output = T> + Sub<T, Output = T>,
{
    let x2 = x * x;
    // sin: odd polynomial to x⁹; cos: even polynomial to x¹⁰ (Taylor coefficients, whose
    // truncation error below π/2 is under 4e-8 for sin and 5e-9 for cos).
    let sin = x
        * (1.0
            + x2 * (-1.0 / 6.0
                + x2 * (1.0 / 120.0
                    + x2 * (-1.0 / 5_040.0 + x2 * (1.0 / 362_880.0 - x2 / 39_916_800.0)))));
    let cos = 1.0
        + x2 * (-0.5
            + x2 * (1.0 / 24.0
                + x2 * (-1.0 / 720.0
                    + x2 * (1.0 / 40_320.0 + x2 * (-1.0 / 3_628_800.0 + x2 / 479_001_600.0)))));
    (sin, cos)
}

/// `angle` wrapped into `[-π, π]`.
#[inline]
#[must_use]
pub fn wrap_angle(angle: f32) -> f32 {
    if (-PI..=PI).contains(&angle) {
        angle
    } else if (-3.0 * PI..=3.0 * PI).contains(&angle) {
        // One turn off, as a sum of two wrapped angles is: no division needed.
        if angle > 0.0 {
            angle - 2.0 * PI
        } else {
            angle + 2.0 * PI
        }
    } else {
        (angle + PI).rem_euclid(2.0 * PI) - PI
    }
}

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
        self.joints.iter().map(Joint::dofs).sum()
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
        for (o, j) in out.iter_mut().zip(&self.joints) {
            *o = j.angle;
        }
    }

    /// Sets the joint angles from `angles` (taken in order; extra values are ignored).
    pub fn set_angles(&mut self, angles: &[f32]) {
        for (j, &a) in self.joints.iter_mut().zip(angles) {
            j.angle = a;
        }
    }

    /// Checks that the chain can be solved: at least one joint, unit axes, unit rotations,
    /// finite values, valid limits, no coordinate beyond [`MAX_COORDINATE`](crate::MAX_COORDINATE).
    ///
    /// # Errors
    /// The first problem found, naming the joint.
    pub fn validate(&self) -> Result<(), IkError> {
        if self.joints.is_empty() {
            return Err(IkError::EmptyChain);
        }
        if !self.root.is_finite() || !in_range(self.root.translation) || !unit(self.root.rotation) {
            return Err(IkError::NonFiniteRoot);
        }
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

    /// Longest distance the effector can be from joint 0's pivot: the sum of the bone lengths
    /// after it. A target farther than this from [`base`](Self::base) cannot be reached.
    #[must_use]
    pub fn reach(&self) -> f32 {
        self.joints
            .iter()
            .skip(1)
            .map(|j| j.offset.length())
            .sum::<f32>()
            + self.effector.length()
    }

    /// Shortest distance the effector can be from joint 0's pivot, whatever the angles: a bone
    /// longer than all the others together leaves a hole round the base (`2·longest − sum`, or
    /// 0). A target nearer the base than this cannot be reached either.
    #[must_use]
    pub fn inner_reach(&self) -> f32 {
        let longest = (self.joints.iter().skip(1))
            .map(|j| j.offset.length())
            .fold(self.effector.length(), f32::max);
        (2.0 * longest - self.reach()).max(0.0)
    }

    /// World position of joint 0's pivot, the point the chain reaches out from.
    #[must_use]
    pub fn base(&self) -> Vec3 {
        match self.joints.first() {
            Some(j) => self.root.transform_point(j.offset),
            None => self.root.translation,
        }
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

/// Whether a finite quaternion is a rotation: unit length, to glam's own tolerance
/// (`Quat::is_normalized`), loose enough for rotations read from files and composed in `f32`.
#[inline]
pub(crate) fn unit(q: Quat) -> bool {
    (q.length_squared() - 1.0).abs() <= 2e-4
}

pub(crate) fn in_range(v: Vec3) -> bool {
    v.abs().max_element() <= crate::MAX_COORDINATE
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_keeps_the_turn_and_bounds_the_value() {
        for &a in &[
            0.0f32, 1.0, -3.0, 3.5, -3.5, 6.0, -9.0, 9.42, -9.42, -7.0, 100.0, -1000.25,
        ] {
            let w = wrap_angle(a);
            assert!(
                (-PI..=PI).contains(&w),
                "wrap_angle({a}) = {w} is outside [-π, π]"
            );
            let (s0, c0) = a.sin_cos();
            let (s1, c1) = w.sin_cos();
            assert!(
                (s0 - s1).abs() < 1e-3 && (c0 - c1).abs() < 1e-3,
                "wrap_angle({a}) = {w} is another turn"
            );
        }
    }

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
    fn half_angle_sin_cos_matches_the_library() {
        let mut worst = 0.0f64;
        for i in -20_000..=20_000 {
            let angle = i as f32 * (PI / 20_000.0) * 1.2; // a little past ±π too
            let (s, c) = half_angle_sin_cos(angle);
            let (es, ec) = (0.5 * f64::from(angle)).sin_cos();
            worst = worst
                .max((f64::from(s) - es).abs())
                .max((f64::from(c) - ec).abs());
        }
        assert!(worst < 2e-7, "worst error {worst:e}");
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
