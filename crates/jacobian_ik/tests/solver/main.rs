//! Integration tests of `jacobian_ik` against independent oracles: the assignment's explicit
//! formulas, finite differences in `f64`, and statistics over many random cases. One test binary,
//! one module per concern.

mod arm_formula;
mod bad_input;
mod ball_joints;
mod batch;
mod bend;
mod convergence;
mod finite_differences;
mod fixed_joints;
mod limb_lanes;
mod limits_and_weights;
mod no_allocation;
mod poles;
mod properties;
mod real_arms;
mod rng;
mod skeleton;
mod stop_reasons;
mod two_bone;
