#![no_main]
//! `cargo fuzz run gltf`: see `ik_reliability::fuzz::gltf`.
//!
//! libFuzzer aborts on every panic, even one the program catches. Bevy's asset server catches a
//! panicking loader on its IO threads and fails that load ("asset loader panicked"), which the
//! rig reports as `RigError::LoadFailed`: for a game that is a clear error, not a crash. So
//! panics on those threads are let through (logged in one line); every other panic still aborts
//! and is a finding. Bevy 0.19.1's glTF loader has such panics (bevyengine/bevy#15252 and an
//! index out of bounds in `bevy_mesh`); `tests/reliability/upstream/` keeps one file of each.

libfuzzer_sys::fuzz_target!(
    init: {
        let abort = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let thread = std::thread::current();
            if thread.name().is_some_and(|n| n.starts_with("IO Task Pool")) {
                eprintln!("caught by Bevy's asset server: a loader panicked: {info}");
            } else {
                abort(info);
            }
        }));
    },
    |data: &[u8]| ik_reliability::fuzz::gltf(data)
);
