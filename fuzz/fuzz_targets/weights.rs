#![no_main]
//! `cargo fuzz run weights`: see `ik_reliability::fuzz::weights`.

libfuzzer_sys::fuzz_target!(|data: &[u8]| ik_reliability::fuzz::weights(data));
