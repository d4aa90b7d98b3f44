//! The workspace's root package: it owns the top-level `examples/` and `tests/` and publishes
//! nothing. Its documentation is the project README, so the README's code is compiled and run as
//! a doctest, and so is the code of the guides under `docs/`.
#![doc = include_str!("../README.md")]

/// The guides under `docs/`, whose code blocks run as doctests.
#[cfg(doctest)]
pub mod guides {
    #[doc = include_str!("../docs/plugin.md")]
    pub mod plugin {}
    #[doc = include_str!("../docs/characters.md")]
    pub mod characters {}
    #[doc = include_str!("../docs/solver.md")]
    pub mod solver {}
    #[doc = include_str!("../docs/robot-arms.md")]
    pub mod robot_arms {}
}
