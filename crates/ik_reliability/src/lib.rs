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
