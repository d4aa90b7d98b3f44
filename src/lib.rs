//! The workspace's root package: it owns the top-level `examples/` and `tests/` and publishes
//! nothing. Its documentation is the project README, so the README's code is compiled and run as
//! a doctest.
#![doc = include_str!("../README.md")]
