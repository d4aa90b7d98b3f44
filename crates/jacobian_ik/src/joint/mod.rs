//! Joints: a pivot on the parent, a rest rotation and a turn (a hinge's angle about its axis or
//! a ball's free rotation), and what chains and skeletons share of their lists of joints.

use core::f32::consts::PI;
use core::ops::{Add, Div, Mul, Sub};

#[cfg(feature = "bevy_reflect")]
use bevy_reflect::std_traits::ReflectDefault;
use glam::{Quat, Vec3};

use crate::ball::project_into_limits;
use crate::bounds::{AngleLimits, MAX_COORDINATE, wrap_angle};
use crate::{Frame, IkError};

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
    /// rotation's angle times `weight` about its axis (a ball, `exp(weight · log q)`). At `1` it
    /// is the joint as it is; at `0`, at rest. What a blend between a pose and the IK's draws.
    ///
    /// A ball's turn is taken as its quaternion holds it, not the short way round: a turn
    /// whose quaternion has `w < 0` is one of more than π, and is scaled as such. The solver
    /// keeps a ball's quaternion continuous from one solve to the next (see
    /// [`set_rotation`](Self::set_rotation)), so a turn growing past π is blended the way it
    /// went, where the short way would flip the blend to the other side (at weight 0.5, by
    /// π/2 in one frame).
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
                        // `to_scaled_axis` takes the angle as `2 acos w`, in `[0, 2π]`.
                        Quat::from_scaled_axis(rotation.to_scaled_axis() * weight)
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
                project_into_limits(rotation, self.axis, swing, self.limits)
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
        self.set_admissible_rotation(self.admissible_rotation(turn));
    }

    /// [`set_rotation`](Self::set_rotation) of a unit `turn` already within the limits.
    pub(crate) fn set_admissible_rotation(&mut self, turn: Quat) {
        if let JointKind::Ball { rotation, .. } = &mut self.kind {
            // The same rotation with the sign nearest the last: the projection into limits
            // returns `w ≥ 0`, and a blend (see `scaled`) reads the sign.
            *rotation = turn * if turn.dot(*rotation) < 0.0 { -1.0 } else { 1.0 };
        }
    }

    /// Checks that the joint can be solved (finite values within
    /// [`MAX_COORDINATE`], unit rest rotation and axis, valid limits and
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
pub(crate) fn hinge_turn(axis: Vec3, (sin, cos): (f32, f32)) -> Quat {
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

/// `sin(2x)` and `cos(2x)` from `sin(x)` and `cos(x)` (`2·s·c` and `(c − s)(c + s)`), on `f32` or
/// on `Vec4` lanes, which agree to the bit because they are this one function: a whole angle's
/// sine and cosine from [`half_angle_sin_cos`]'s.
#[inline(always)]
pub(crate) fn doubled<T>((s, c): (T, T)) -> (T, T)
where
    T: Copy + Mul<Output = T> + Add<Output = T> + Sub<Output = T>,
    f32: Mul<T, Output = T>,
{
    (2.0 * s * c, (c - s) * (c + s))
}

/// Whether a finite quaternion is a rotation: unit length, to glam's own tolerance
/// (`Quat::is_normalized`), loose enough for rotations read from files and composed in `f32`.
#[inline]
pub(crate) fn unit(q: Quat) -> bool {
    (q.length_squared() - 1.0).abs() <= 2e-4
}

pub(crate) fn in_range(v: Vec3) -> bool {
    v.abs().max_element() <= MAX_COORDINATE
}

/// A list of joints, parent before child: what a [`Chain`](crate::Chain) and a
/// [`Skeleton`](crate::Skeleton) hold, and what the solvers save and restore poses of. The
/// rules on the list as a whole live here once.
pub(crate) trait Joints {
    /// The degrees of freedom of all the joints together (a hinge 1, a ball 3, a fixed 0).
    fn dofs(&self) -> usize;
    /// Copies the joints' angles into `out` (taken in order; as far as both go).
    fn angles_into(&self, out: &mut [f32]);
    /// Sets the joints' angles from `angles` (taken in order; extra values are ignored).
    fn set_angles(&mut self, angles: &[f32]);
    /// Copies the ball joints' rotations into `out` (a hinge's entry is left as it is).
    fn turns_into(&self, out: &mut [Quat]);
    /// Sets the ball joints' rotations from `turns`.
    fn set_turns(&mut self, turns: &[Quat]);
    /// The checks a chain and a skeleton share before each joint's own: at least one joint,
    /// and a finite `root` within range whose rotation is a rotation.
    fn validate_under(&self, root: &Frame) -> Result<(), IkError>;
}

impl Joints for [Joint] {
    fn dofs(&self) -> usize {
        self.iter().map(Joint::dofs).sum()
    }

    fn angles_into(&self, out: &mut [f32]) {
        for (o, j) in out.iter_mut().zip(self) {
            *o = j.angle;
        }
    }

    fn set_angles(&mut self, angles: &[f32]) {
        for (j, &a) in self.iter_mut().zip(angles) {
            j.angle = a;
        }
    }

    fn turns_into(&self, out: &mut [Quat]) {
        for (o, j) in out.iter_mut().zip(self) {
            if let JointKind::Ball { rotation, .. } = j.kind {
                *o = rotation;
            }
        }
    }

    fn set_turns(&mut self, turns: &[Quat]) {
        for (j, t) in self.iter_mut().zip(turns) {
            if let JointKind::Ball { rotation, .. } = &mut j.kind {
                *rotation = *t;
            }
        }
    }

    fn validate_under(&self, root: &Frame) -> Result<(), IkError> {
        if self.is_empty() {
            return Err(IkError::EmptyChain);
        }
        if !root.is_finite() || !in_range(root.translation) || !unit(root.rotation) {
            return Err(IkError::NonFiniteRoot);
        }
        Ok(())
    }
}

mod speed;
#[cfg(test)]
mod tests;
