//! The components on a bone: its [`Joint`], and the [`JointPose`] and [`JointLayer`] the plugin
//! keeps there.

use bevy::ecs::lifecycle::HookContext;
use bevy::ecs::world::DeferredWorld;
use bevy::prelude::*;

/// A joint on a bone entity: the bone turns about [`axis`](jacobian_ik::Joint::axis) by
/// [`angle`](jacobian_ik::Joint::angle) (a hinge, [`Joint::new`]) or freely (a ball,
/// [`Joint::ball`]), on top of the rotation it had when the joint was added (its
/// [`rest`](jacobian_ik::Joint::rest) pose).
///
/// It holds the solver's own [`jacobian_ik::Joint`] (its fields read and write through `Deref`),
/// with one difference: on an entity the bone from the parent joint to this one is the entity's
/// `Transform` translation, so the inner [`offset`](jacobian_ik::Joint::offset) is not used (the
/// offsets the solver saw are in [`IkChain::chain`](crate::IkChain::chain)).
///
/// Bones are ordinary entities in a [`ChildOf`] hierarchy. The plugin owns the rotation of a
/// joint's [`Transform`]: every step it writes `rest * Quat::from_axis_angle(axis, angle)` there
/// (a ball's: `rest * rotation`), so to pose a joint by hand (forward kinematics) set the angle,
/// not the `Transform`. The
/// translation stays the game's: changing it at run time changes the bone's length for the
/// solver too.
///
/// Joints should have unit scale (glTF rigs do); a scale on the chain's ancestors is fine.
///
/// # On a joint layered over an animation
/// While the joint's chain has an [`IkLayer`](crate::IkLayer) (its [`JointLayer`] active), the
/// bone is drawn from the animated pose, and the accessors say different things:
///
/// | accessor | what it is on a layered joint |
/// |---|---|
/// | [`angle`](jacobian_ik::Joint::angle), a ball's rotation ([`turn`](jacobian_ik::Joint::turn)) | the IK's own turn on top of the animated pose, as solved (before the blend weight) |
/// | [`rest`](jacobian_ik::Joint::rest) | the rotation the bone had when the joint was added (a rig's: the file's rest pose), not this frame's animated pose |
/// | [`limits`](jacobian_ik::Joint::limits) | a hinge's: angles from `rest`, whatever the animation has turned the bone by (the solve's range for the IK's turn is shifted by the animated rotation's twist about the axis) |
/// | [`JointLayer::base`] | this frame's animated rotation, under the IK's turn |
/// | [`Joint::rotation`] | `rest · turn`: not what is drawn |
/// | [`JointLayer::rotation`] | what is drawn: `base · turn` with the turn scaled by the blend weight; the `Transform` holds it after the layered pass |
/// | [`JointPose`] | both entries the drawn rotation (a layered joint is not interpolated) |
///
/// # Example
/// ```
/// use bevy::prelude::*;
/// use bevy_jacobian_ik::prelude::*;
///
/// let mut world = World::new();
/// // An elbow one unit along its parent's +X, bending about +Z, at most ±2 rad.
/// let elbow = world
///     .spawn((Joint::new(Vec3::Z).with_limits(-2.0, 2.0), Transform::from_xyz(1.0, 0.0, 0.0)))
///     .id();
/// assert_eq!(world.get::<Joint>(elbow).unwrap().rest, Quat::IDENTITY);
/// ```
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq, Deref, DerefMut)]
#[reflect(Component, Default, Debug, PartialEq)]
#[require(Transform, JointPose, JointLayer)]
#[component(on_add = capture_rest_pose)]
pub struct Joint(pub jacobian_ik::Joint);

impl Default for Joint {
    fn default() -> Self {
        Self::new(Vec3::Z)
    }
}

impl Joint {
    /// A joint turning about `axis` (normalized here, in `f64` so that any finite non-zero axis
    /// keeps its direction; a zero or non-finite axis becomes +Z), at angle 0 with weight 1 and
    /// no limits.
    #[must_use]
    pub fn new(axis: Vec3) -> Self {
        let axis = axis
            .as_dvec3()
            .try_normalize()
            .map_or(Vec3::Z, |a| a.as_vec3());
        Self(jacobian_ik::Joint::revolute(Vec3::ZERO, axis))
    }

    /// A ball joint (three rotational degrees of freedom: a shoulder, a hip) whose bone points
    /// along `twist_axis` in the bone's own frame (normalized here as in [`new`](Self::new)),
    /// at rest, with no limits. [`with_limits`](Self::with_limits) sets its twist range about
    /// the bone, [`with_swing`](Self::with_swing) the cone the bone stays in.
    ///
    /// # Example
    /// ```
    /// use bevy::prelude::*;
    /// use bevy_jacobian_ik::prelude::*;
    ///
    /// // A shoulder whose upper arm runs along the bone's +Y, as glTF rigs usually have it.
    /// let shoulder = Joint::ball(Vec3::Y).with_swing(1.6).with_limits(-0.8, 0.8);
    /// assert!(shoulder.is_ball());
    /// ```
    #[must_use]
    pub fn ball(twist_axis: Vec3) -> Self {
        let axis = Self::new(twist_axis).axis;
        Self(jacobian_ik::Joint::ball(Vec3::ZERO, axis))
    }

    /// This ball joint with a swing cone of half-angle `max` radians about its twist axis (a
    /// hinge is returned as it is).
    #[must_use]
    pub fn with_swing(self, max: f32) -> Self {
        Self(self.0.with_swing(max))
    }

    /// This joint with an initial angle (radians).
    #[must_use]
    pub fn with_angle(self, angle: f32) -> Self {
        Self(self.0.with_angle(angle))
    }

    /// This joint limited to `min..=max` radians (a ball: its twist about the bone).
    #[must_use]
    pub fn with_limits(self, min: f32, max: f32) -> Self {
        Self(self.0.with_limits(min, max))
    }

    /// This joint with a mobility weight (`0` freezes it; see
    /// [`weight`](jacobian_ik::Joint::weight)).
    #[must_use]
    pub fn with_weight(self, weight: f32) -> Self {
        Self(self.0.with_weight(weight))
    }

    /// The joint's rest rotation times its turn at the current angle (`rest · turn`): the bone's
    /// rotation relative to its parent as the fixed pass draws it, and the rotation the solver
    /// computes, so what is shown is what was solved.
    ///
    /// On a joint layered over an animation (its [`JointLayer`] active), the bone is drawn from
    /// the animated pose instead: [`JointLayer::rotation`] gives that rotation (the animation's
    /// rotation this frame times the turn, scaled by the blend weight), and the bone's
    /// `Transform` holds it after the layered pass. This method still returns `rest · turn`
    /// there, which is not the drawn rotation.
    #[inline]
    #[must_use]
    pub fn rotation(&self) -> Quat {
        self.0.local_rotation()
    }

    /// The joint as the solver takes it, for a bone at `offset` from its parent.
    #[must_use]
    pub fn to_solver(&self, offset: Vec3) -> jacobian_ik::Joint {
        jacobian_ik::Joint { offset, ..self.0 }
    }
}

/// A joint's rotation as the plugin draws it: [`jacobian_ik::Joint::local_rotation`] made unit,
/// or `None` where it has none (a NaN angle, a zero axis set by hand).
pub(crate) fn unit_rotation(joint: &jacobian_ik::Joint) -> Option<Quat> {
    unit(joint.local_rotation())
}

/// `rotation` made unit, if the plugin may draw it (see [`drawable`]).
pub(crate) fn unit(rotation: Quat) -> Option<Quat> {
    drawable(rotation).map(|length_squared| rotation / length_squared.sqrt())
}

/// The squared length of a rotation the plugin may draw: finite and not (nearly) zero.
pub(crate) fn drawable(rotation: Quat) -> Option<f32> {
    let length_squared = rotation.length_squared();
    (length_squared.is_finite() && length_squared >= 1e-12).then_some(length_squared)
}

fn capture_rest_pose(mut world: DeferredWorld, context: HookContext) {
    let rotation = world
        .get::<Transform>(context.entity)
        .map_or(Quat::IDENTITY, |t| t.rotation);
    if let Some(mut joint) = world.get_mut::<Joint>(context.entity) {
        joint.rest = rotation;
    }
    if let Some(mut pose) = world.get_mut::<JointPose>(context.entity) {
        *pose = JointPose {
            previous: rotation,
            current: rotation,
        };
    }
    if let Some(mut layer) = world.get_mut::<JointLayer>(context.entity) {
        layer.base = rotation;
    }
}

/// The joint's rotation after the last two solver steps, which a chain with
/// [`IkInterpolation`](crate::IkInterpolation) is drawn between.
///
/// Added with every [`Joint`]; the plugin keeps it up to date.
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq)]
pub struct JointPose {
    /// Rotation after the step before the last.
    pub previous: Quat,
    /// Rotation after the last step: what the fixed schedule sees in the `Transform`.
    pub current: Quat,
}

impl Default for JointPose {
    fn default() -> Self {
        Self {
            previous: Quat::IDENTITY,
            current: Quat::IDENTITY,
        }
    }
}

/// A joint's part in a chain layered over an animation ([`IkLayer`]); on every [`Joint`], kept
/// by the plugin.
///
/// While its chain has an [`IkLayer`], the joint's rotation each frame is
/// `base * Quat::from_axis_angle(axis, weight * angle)`: the IK's turn, scaled by the blend
/// weight, on top of the rotation the animation gave the bone this frame (which replaces the
/// joint's [`rest`](jacobian_ik::Joint::rest)). For a hinge that is the slerp from the animated
/// rotation to the fully solved one by `weight`; a ball's turn is slerped from identity by
/// `weight` ([`jacobian_ik::Joint::scaled`]), the same slerp.
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq)]
pub struct JointLayer {
    /// The rotation under the IK's turn: what the animation (or anything other than the plugin)
    /// last wrote into the bone's `Transform`. A bone nothing else writes keeps the base it had.
    pub base: Quat,
    /// How much of the IK's turn is drawn, from the chain's [`IkLayer::weight`] (`0` while the
    /// chain has no target or is disabled: the animation alone).
    pub weight: f32,
    /// Whether the joint is on a layered chain (then the plugin writes its rotation every frame,
    /// after the animation, and the fixed schedule and interpolation leave it alone).
    pub active: bool,
}

impl Default for JointLayer {
    fn default() -> Self {
        Self {
            base: Quat::IDENTITY,
            weight: 0.0,
            active: false,
        }
    }
}

impl JointLayer {
    /// The rotation drawn for `joint` while layered (see the type's docs); the base itself,
    /// to the bit, at weight 0.
    #[must_use]
    pub fn rotation(&self, joint: &Joint) -> Quat {
        if self.weight == 0.0 {
            return self.base;
        }
        let turned = if self.weight == 1.0 {
            joint.0
        } else {
            joint.scaled(self.weight)
        };
        jacobian_ik::Joint {
            rest: self.base,
            ..turned
        }
        .local_rotation()
    }
}
