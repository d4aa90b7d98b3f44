//! What can go wrong before a solve starts.

/// Why a chain or a target cannot be solved. When a solver returns one of these, the chain's
/// angles are exactly what they were before the call.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[cfg_attr(feature = "bevy_reflect", derive(bevy_reflect::Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Debug, PartialEq))]
pub enum IkError {
    /// The chain has no joints, so nothing can move.
    ///
    /// To fix this error, give the chain at least one [`Joint`](crate::Joint).
    #[error("the chain has no joints; add at least one joint before solving")]
    EmptyChain,
    /// The target has a NaN or infinite coordinate, or one beyond
    /// [`MAX_COORDINATE`](crate::MAX_COORDINATE).
    ///
    /// To fix this error, check where the target position comes from (a division by zero, an
    /// uninitialised transform, an entity far outside the world).
    #[error("the target position is NaN, infinite or beyond ±1e15; the pose was left unchanged")]
    NonFiniteTarget,
    /// The root frame has a NaN or infinite value, a coordinate beyond
    /// [`MAX_COORDINATE`](crate::MAX_COORDINATE), or a rotation that is not a unit quaternion.
    #[error(
        "the chain's root frame is NaN, infinite, beyond ±1e15 or not a rotation; the pose was left unchanged"
    )]
    NonFiniteRoot,
    /// A joint's offset, rest rotation or angle (or the effector offset, reported on the last
    /// joint) is NaN, infinite or beyond [`MAX_COORDINATE`](crate::MAX_COORDINATE).
    #[error(
        "joint {index} has a NaN or infinite offset, rotation or angle; the pose was left unchanged"
    )]
    NonFiniteJoint {
        /// Index of the joint in the chain.
        index: usize,
    },
    /// A joint's rest rotation is not a unit quaternion (beyond rounding), so it is not a
    /// rotation at all.
    ///
    /// To fix this error, normalize the rotation where it is made (`Quat::normalize`).
    #[error("joint {index} has a rest rotation that is not a unit quaternion")]
    InvalidRest {
        /// Index of the joint in the chain.
        index: usize,
    },
    /// A joint's axis is not a unit vector (zero, NaN, or not normalized).
    ///
    /// To fix this error, build joints with [`Joint::revolute`](crate::Joint::revolute), which
    /// normalizes the axis, and give it a non-zero axis.
    #[error("joint {index} has a zero, non-finite or non-unit rotation axis")]
    InvalidAxis {
        /// Index of the joint in the chain.
        index: usize,
    },
    /// A joint's limits are not finite or have `min > max`.
    #[error("joint {index} has angle limits with min > max or a non-finite bound")]
    InvalidLimits {
        /// Index of the joint in the chain.
        index: usize,
    },
    /// A joint's weight is negative, NaN or infinite.
    #[error("joint {index} has a negative or non-finite weight")]
    InvalidWeight {
        /// Index of the joint in the chain.
        index: usize,
    },
    /// A skeleton joint names a parent that does not come before it (parents must be listed
    /// first, so that index order is a valid forward-kinematics order and there are no cycles).
    #[error("joint {index} names a parent that is not an earlier joint")]
    InvalidParent {
        /// Index of the joint in the skeleton.
        index: usize,
    },
    /// A skeleton has no effectors, or an effector hangs on a joint that does not exist or has a
    /// non-finite (or unit-less) offset or rotation.
    #[error("effector {index} hangs on a missing joint or has a non-finite offset or rotation")]
    InvalidEffector {
        /// Index of the effector in the skeleton.
        index: usize,
    },
    /// The goals do not match the skeleton's effectors one for one, or a goal has a NaN or
    /// negative weight, or a rotation that is not a unit quaternion.
    ///
    /// To fix this error, pass exactly one [`Goal`](crate::Goal) per effector, in the same order.
    #[error(
        "goal {index} is missing, or has a negative or NaN weight or a rotation that is not a unit quaternion"
    )]
    InvalidGoal {
        /// Index of the goal (the effector it is for).
        index: usize,
    },
    /// A [`Preference`](crate::Preference) has a non-finite pole, a pole joint past the end of
    /// the chain, or a rest pull outside `[0, 1]`.
    #[error(
        "the preference has a non-finite pole, a pole joint past the chain or a rest pull outside [0, 1]"
    )]
    InvalidPreference,
    /// The solver's settings are unusable: a negative or NaN damping, tolerance or step clamp.
    #[error("the solver settings have a negative or NaN damping, tolerance or step clamp")]
    InvalidSettings,
}
