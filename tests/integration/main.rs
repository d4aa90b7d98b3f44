//! Headless integration tests of the `bevy_jacobian_ik` plugin: `MinimalPlugins`,
//! `TransformPlugin` and manual time. One binary, one module per concern.

mod bad_input;
mod common;
mod fixed_schedule;
mod model;
mod reaching;
mod render;
mod skinning;
