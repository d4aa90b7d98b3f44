#![no_main]
//! `cargo fuzz run rig`: see `ik_reliability::fuzz::rig`.

libfuzzer_sys::fuzz_target!(|data: &[u8]| ik_reliability::fuzz::rig(data));
