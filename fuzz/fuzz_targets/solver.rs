#![no_main]
//! `cargo fuzz run solver`: see `ik_reliability::fuzz::solver`.

libfuzzer_sys::fuzz_target!(|data: &[u8]| ik_reliability::fuzz::solver(data));
