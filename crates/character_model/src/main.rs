//! Writes the humanoid: `cargo run -p character_model --bin generate_character [PATH]` (default
//! `assets/character.glb`, relative to the workspace root).

use std::path::PathBuf;

fn main() {
    let path = std::env::args_os().nth(1).map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/character.glb"),
        PathBuf::from,
    );
    let bytes = character_model::character_glb();
    if let Err(error) = std::fs::write(&path, &bytes) {
        eprintln!("cannot write {}: {error}", path.display());
        std::process::exit(1);
    }
    println!("wrote {} ({} bytes)", path.display(), bytes.len());
}
