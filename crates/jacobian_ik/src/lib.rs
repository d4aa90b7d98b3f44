#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

mod ball;
mod bounds;
mod chain;
mod dh;
mod error;
mod frame;
mod joint;
mod manipulability;
mod skeleton;
pub mod skinning;
mod solver;
mod step;
mod svd;

pub use ball::{project_into_limits, swing_twist};
pub use bounds::{AngleLimits, MAX_COORDINATE, wrap_angle};
pub use chain::Chain;
pub use dh::{DhConvention, DhRow};
pub use error::IkError;
pub use frame::Frame;
pub use joint::{Joint, JointKind, half_angle_sin_cos};
pub use manipulability::Manipulability;
pub use skeleton::{Effector, EffectorError, Goal, Skeleton, SkeletonSolver};
pub use solver::{Method, Preference, SolveReport, Solver, SolverSettings, StopReason};
pub use step::{DAMPING_FLOOR, damped_least_squares_step, jacobian_transpose_step};
pub use svd::{
    SDLS_MAX_ANGLE, SINGULAR_CUTOFF, TaskSvd, adaptive_damped_step, pseudo_inverse_step,
    selectively_damped_step,
};

/// The glam this crate is built on (the one Bevy 0.19 uses), so users need not pin it themselves.
pub use glam;

/// Everything a typical user needs: `use jacobian_ik::prelude::*;`.
pub mod prelude {
    pub use crate::{
        AngleLimits, Chain, DhConvention, DhRow, Effector, Frame, Goal, IkError, Joint, JointKind,
        Method, Preference, Skeleton, SkeletonSolver, SolveReport, Solver, SolverSettings,
        StopReason,
    };
}
