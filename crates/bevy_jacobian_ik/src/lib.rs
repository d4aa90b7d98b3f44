#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

mod chain;
mod chain_state;
mod components;
mod execution;
#[cfg(feature = "gizmos")]
mod gizmos;
mod interpolation;
mod layer;
mod lod;
mod plugin;
mod registry;
#[cfg(feature = "gltf")]
mod rig;
mod sets;
#[cfg(feature = "gltf")]
mod skinning;
mod slots;
mod solve;
mod structure;

pub use chain::{ChainProblem, IkChain};
pub use components::{
    IkEffector, IkFade, IkLayer, IkReport, IkSettings, IkStatus, IkTarget, Joint, JointLayer,
    JointPose,
};
pub use execution::IkExecution;
#[cfg(feature = "gizmos")]
pub use gizmos::{IkGizmoGroup, IkGizmos, IkGizmosPlugin};
pub use interpolation::{IkInterpolation, IkInterpolationPlugin};
/// The solver core this plugin runs, for direct use (and its `glam`).
pub use jacobian_ik;
/// The solver core's types that the components hold, under their one name.
pub use jacobian_ik::{AngleLimits, Method, SolverSettings, StopReason};
pub use layer::IkLayerPlugin;
pub use lod::{IkLevelOfDetail, IkPriority};
pub use plugin::{IkPlugin, IkPlugins};
pub use registry::IkCorePlugin;
#[cfg(feature = "gltf")]
pub use rig::{
    AxisSpace, CONVENTIONS, FootPlanting, HumanBone, HumanLimb, HumanoidBones, HumanoidError,
    IkBody, IkBodyStatus, IkFeet, IkGround, IkHumanoid, IkHumanoidStatus, IkLookAt, IkRig,
    IkRigPlugin, IkRigStatus, LimbGoal, LimbStatus, RigError, RigJoint, RigJointKind, RigLimb,
};
pub use sets::IkSystems;
#[cfg(feature = "gltf")]
pub use skinning::{SkinningSummary, skinned_mesh_from_weights};
pub use solve::IkSolvePlugin;

/// Everything a game needs: `use bevy_jacobian_ik::prelude::*;`.
pub mod prelude {
    pub use crate::{
        AngleLimits, IkChain, IkEffector, IkInterpolation, IkInterpolationPlugin, IkLayer,
        IkLevelOfDetail, IkPlugin, IkPlugins, IkPriority, IkReport, IkSettings, IkStatus,
        IkSystems, IkTarget, Joint, JointLayer, JointPose, Method, SolverSettings, StopReason,
    };
    #[cfg(feature = "gltf")]
    pub use crate::{
        FootPlanting, HumanLimb, IkBody, IkBodyStatus, IkFeet, IkGround, IkHumanoid,
        IkHumanoidStatus, IkLookAt, IkRig, IkRigStatus, RigError, RigJoint, RigLimb,
    };
    #[cfg(feature = "gizmos")]
    pub use crate::{IkGizmos, IkGizmosPlugin};
}
