//! Runs fuzz inputs through their target on stable Rust, without `cargo fuzz`:
//! `cargo run --release -p ik_reliability --example replay -- TARGET FILE...`
//! (`IK_FUZZ_DEBUG=1` prints what the `solver` target built from the bytes).

use ik_reliability::fuzz::TARGETS;

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_default();
    let Some((_, target)) = TARGETS.iter().find(|(n, _)| *n == name) else {
        let names: Vec<_> = TARGETS.iter().map(|(n, _)| *n).collect();
        eprintln!("usage: replay TARGET FILE...; targets: {names:?}");
        std::process::exit(2);
    };
    for file in args {
        let data = std::fs::read(&file).unwrap_or_else(|e| panic!("{file}: {e}"));
        target(&data);
        println!("{file}: ok");
    }
}
