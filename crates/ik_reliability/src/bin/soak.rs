//! The soak run: `cargo run --release -p ik_reliability --bin soak [-- STEPS [ARMS]]`.
//! Defaults: 230,400 steps (one hour at 64 Hz), 100 arms. Prints samples as it goes and a summary;
//! exits non-zero if an invariant broke.

use std::process::ExitCode;
use std::time::Instant;

use ik_reliability::alloc::CountingAllocator;
use ik_reliability::soak::{self, SoakConfig};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let mut config = SoakConfig::default();
    if let Some(steps) = args.next() {
        config.steps = steps.parse().expect("STEPS is a number of fixed steps");
    }
    if let Some(arms) = args.next() {
        config.arms = arms.parse().expect("ARMS is a number of arms");
    }
    let report_every = (config.steps / 16).max(config.check_every);
    println!(
        "soak: {} arms, {} fixed steps at 64 Hz ({:.1} simulated minutes)",
        config.arms,
        config.steps,
        config.steps as f64 / 64.0 / 60.0
    );
    println!(
        "{:>8} {:>12} {:>9} {:>9}",
        "step", "live bytes", "entities", "wall s"
    );
    let start = Instant::now();
    let report = soak::run(config, |sample| {
        if sample.step % report_every < config.check_every || sample.step == config.steps {
            println!(
                "{:>8} {:>12} {:>9} {:>9.1}",
                sample.step,
                sample.live_bytes,
                sample.entities,
                start.elapsed().as_secs_f64()
            );
        }
    });
    let verdict = soak::judge(&report);
    println!("{}", soak::summary(&report));
    match verdict {
        Ok(()) => {
            println!("soak: every invariant held");
            ExitCode::SUCCESS
        }
        Err(problems) => {
            for problem in problems {
                println!("soak: FAILED: {problem}");
            }
            ExitCode::FAILURE
        }
    }
}
