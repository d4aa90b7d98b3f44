//! The arm with joint limits (the demo's: a base that cannot turn all the way round, a shoulder
//! that cannot dip far below horizontal, an elbow and a wrist that bend one way further), solving
//! targets it can reach (the effector at random angles within the limits) from random starts
//! within them, with 0 to 3 restarts out of limit traps, side by side in one run. Prints, per
//! setting: targets reached, median and p99 iterations, and median and p99 time per solve.
//!
//! `cargo bench -p jacobian_ik --bench limits [-- CASES]`

use std::hint::black_box;
use std::time::{Duration, Instant};

use jacobian_ik::{AngleLimits, Chain, Solver, SolverSettings, StopReason};

const LENGTHS: [f32; 3] = [1.0, 0.8, 0.6];

/// A deterministic stream of numbers in `[-1, 1)` (a 64-bit LCG).
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }
}

fn pretty(d: Duration) -> String {
    let ns = d.as_secs_f64() * 1e9;
    if ns < 1e3 {
        format!("{ns:.0} ns")
    } else {
        format!("{:.2} µs", ns / 1e3)
    }
}

const LIMITS: [(f32, f32); 4] = [(-2.0, 2.0), (-0.3, 1.7), (-2.3, 0.4), (-1.6, 1.2)];

fn limited_arm() -> Chain {
    let mut arm = Chain::arm(LENGTHS);
    for (joint, (min, max)) in arm.joints.iter_mut().zip(LIMITS) {
        joint.limits = Some(AngleLimits::new(min, max));
    }
    arm
}

/// Angles uniform within the limits.
fn within(rng: &mut Lcg) -> [f32; 4] {
    LIMITS.map(|(min, max)| min + (max - min) * 0.5 * (rng.uniform() + 1.0))
}

fn main() {
    let cases: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(20_000);
    let mut rng = Lcg(0x5EED_0019);
    let problems: Vec<_> = (0..cases)
        .map(|_| {
            let mut arm = limited_arm();
            arm.set_angles(&within(&mut rng));
            (arm.effector_position(), within(&mut rng))
        })
        .collect();
    let tolerance = 1e-4 * LENGTHS.iter().sum::<f32>();
    println!(
        "limited arm, {cases} reachable targets from random starts, DLS λ = 0.1, 100 iterations, tolerance {tolerance:.1e}\n"
    );
    println!("| restarts | reached | iterations (median / p99) | time per solve (median / p99) |");
    println!("|---|---|---|---|");
    for restarts in [0, 1, 3] {
        let settings = SolverSettings::default()
            .with_tolerance(tolerance)
            .with_restarts(restarts);
        let mut solver = Solver::new(settings);
        let mut times = Vec::with_capacity(cases);
        let mut iterations = Vec::with_capacity(cases);
        let mut reached = 0;
        for (target, start) in &problems {
            let mut arm = limited_arm();
            arm.set_angles(start);
            let begin = Instant::now();
            let report = black_box(solver.solve(&mut arm, *target)).expect("valid input");
            times.push(begin.elapsed());
            iterations.push(report.iterations);
            if report.stop == StopReason::Converged {
                reached += 1;
            }
        }
        iterations.sort_unstable();
        let p99 = |n: usize| n * 99 / 100;
        times.sort_unstable();
        let median_time = times[times.len() / 2];
        let p99_time: Duration = times[p99(times.len())];
        println!(
            "| {restarts} | {reached} / {cases} ({:.2} %) | {} / {} | {} / {} |",
            100.0 * reached as f64 / cases as f64,
            iterations[iterations.len() / 2],
            iterations[p99(iterations.len())],
            pretty(median_time),
            pretty(p99_time),
        );
    }
}
