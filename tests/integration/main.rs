//! Integration tests of the `bevy_jacobian_ik` plugin, one binary with one module per concern.
//! Most run headless on `MinimalPlugins`, `TransformPlugin` and manual time; `animation` adds
//! Bevy's animation and asset plugins, `skinning` loads the arm model with Bevy's asset and glTF
//! plugins (no renderer), and `render` draws it on a real Vulkan adapter (Mesa's software one in
//! CI); `flags` runs the built examples' command lines.

mod animation;
mod bad_input;
mod batching;
mod character;
mod common;
mod fixed_schedule;
mod flags;
mod humanoid;
mod kept_chains;
mod lod;
mod model;
mod motion;
mod reaching;
mod reflection;
mod render;
mod rigs;
mod skeletons;
mod skinning;
