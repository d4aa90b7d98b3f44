//! Every committed fuzz corpus input, replayed through its target on stable Rust.

use std::path::Path;

use bevy_jacobian_ik::prelude::*;
use ik_reliability::fuzz::TARGETS;

#[test]
fn every_corpus_input_passes_its_target() {
    let _turn = crate::serial();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus");
    let mut total = 0;
    for (name, target) in TARGETS {
        let dir = root.join(name);
        let mut inputs: Vec<_> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|entry| entry.expect("a readable corpus entry").path())
            .collect();
        inputs.sort();
        assert!(
            inputs.len() >= 8,
            "{name}: only {} corpus inputs; run the fuzzer (RELIABILITY.md)",
            inputs.len()
        );
        for input in &inputs {
            let data = std::fs::read(input).expect("a readable corpus file");
            // A failure names the file: `cargo fuzz run NAME FILE` reproduces it.
            let outcome = std::panic::catch_unwind(|| target(&data));
            assert!(outcome.is_ok(), "{name}: {} fails", input.display());
        }
        total += inputs.len();
    }
    assert!(total > 0);
}

/// The glTF target really binds rigs: its seeds end the way their names say.
#[test]
fn gltf_seeds_bind_or_fail_for_the_right_reason() {
    let _turn = crate::serial();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/gltf");
    let seed = |name: &str| {
        let data = std::fs::read(dir.join(name)).expect("a committed seed");
        ik_reliability::fuzz::load_and_bind(&data)
    };
    for bound in ["seed-tiny-arm.glb", "seed-tiny-arm.gltf"] {
        assert!(matches!(seed(bound), IkRigStatus::Bound { .. }), "{bound}");
    }
    assert_eq!(
        seed("seed-unskinned.gltf"),
        IkRigStatus::Failed(RigError::NoSkin)
    );
    assert!(
        matches!(
            seed("seed-renamed.gltf"),
            IkRigStatus::Failed(RigError::MissingBone { name, .. }) if name == "elbow"
        ),
        "{:?}",
        seed("seed-renamed.gltf")
    );
    for broken in [
        "seed-garbage.glb",
        "seed-bad-number.gltf",
        "seed-cycle.gltf",
        "seed-empty.gltf",
    ] {
        assert!(
            matches!(seed(broken), IkRigStatus::Failed(RigError::LoadFailed(_))),
            "{broken}: {:?}",
            seed(broken)
        );
    }
}

/// Files that make Bevy 0.19.1's glTF loader panic (found by the `gltf` target): Bevy catches
/// the panic and fails the load, so the rig reports a clear `LoadFailed` and the app goes on.
/// When this test fails, Bevy handles them differently now (fixed upstream, perhaps:
/// bevyengine/bevy#15252), and the panic allowance in `fuzz/fuzz_targets/gltf.rs` may go.
#[test]
fn files_that_panic_inside_bevys_loader_are_a_clear_rig_error() {
    let _turn = crate::serial();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reliability/upstream");
    for name in [
        "bevy-15252-skin-joint-outside-scene.gltf",
        "bevy-mesh-index-out-of-bounds.glb",
    ] {
        let data = std::fs::read(dir.join(name)).expect("a committed file");
        let status = ik_reliability::fuzz::load_and_bind(&data);
        assert!(
            matches!(&status, IkRigStatus::Failed(RigError::LoadFailed(m))
                if m.contains("panicked") && !m.to_lowercase().contains("backtrace")),
            "{name}: {status:?}"
        );
    }
}
