//! Writes the arm model: `cargo run -p arm_model --bin generate_arm [PATH]` (default
//! `assets/arm.glb`, relative to the workspace root).

use std::path::PathBuf;

fn main() {
    let path = std::env::args_os().nth(1).map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/arm.glb"),
        PathBuf::from,
    );
    let bytes = arm_model::arm_glb();
    if let Err(error) = std::fs::write(&path, &bytes) {
        eprintln!("cannot write {}: {error}", path.display());
        std::process::exit(1);
    }
    println!("wrote {} ({} bytes)", path.display(), bytes.len());
}
