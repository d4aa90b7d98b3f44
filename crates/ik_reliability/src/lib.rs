//! Reliability harnesses of `bevy_jacobian_ik`, kept out of the published crates:
//!
//! - [`fuzz`]: the bodies of the fuzz targets. `fuzz/` (a `cargo fuzz` package outside the
//!   workspace) wraps each one in `fuzz_target!`; this crate's tests replay the committed corpus
//!   through the same functions on stable Rust, so CI checks every corpus input on every run.
//! - [`soak`]: many arms tracking moving, vanishing and unreachable targets for a long time, with
//!   the checks that must hold all along (`cargo run --release -p ik_reliability --bin soak`).
//! - [`alloc`]: a global allocator that counts live bytes, to show that memory stays flat.
//!
//! Every check here panics with a message on a violation: that is what a fuzzer and a test
//! catch.

pub mod alloc;
pub mod fuzz;
pub mod soak;

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_jacobian_ik::IkPlugin;

/// A headless app with the plugin in which every `update` is one fixed step at 64 Hz:
/// `MinimalPlugins`, `TransformPlugin`, [`IkPlugin`], manual time.
pub fn headless_app() -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, IkPlugin::default()))
        .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
            1.0 / 64.0,
        )));
    app.finish();
    app.cleanup();
    app
}

/// A tiny deterministic generator (a 64-bit LCG) for the harnesses' random choices.
pub struct Rng(pub u64);

impl Rng {
    fn step(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        self.0
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f32 {
        (self.step() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in `0..n` (`0` when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.step() >> 33) as usize) % n.max(1)
    }
}
