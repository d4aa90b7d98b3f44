//! Shared pieces of the benchmark programs: the test arm, deterministic cases, and statistics.
//!
//! - `cargo bench -p ik_bench --bench peers`: the arm against the `k` crate's Jacobian solver.
//! - `cargo bench -p ik_bench --bench ecs`: thousands of arms in a headless Bevy app, against
//!   `bevy_mod_inverse_kinematics`.

use std::time::Duration;

use jacobian_ik::Chain;
use jacobian_ik::glam::Vec3;

/// The benchmarks' arm: l = 1, 0.8, 0.6.
pub const LENGTHS: [f32; 3] = [1.0, 0.8, 0.6];

/// A deterministic stream of numbers in `[-1, 1)` (a 64-bit LCG).
pub struct Lcg(pub u64);

impl Lcg {
    /// The next number in `[-1, 1)`.
    pub fn uniform(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }

    /// Four random angles in `[-π, π)`.
    pub fn angles(&mut self) -> [f32; 4] {
        core::array::from_fn(|_| self.uniform() * core::f32::consts::PI)
    }
}

/// One benchmark case: where the arm starts and a reachable target (the effector of a random
/// pose).
#[derive(Clone, Copy, Debug)]
pub struct Case {
    /// Start angles θ0..θ3.
    pub start: [f32; 4],
    /// The target, in the arm's root frame.
    pub target: Vec3,
}

/// `count` cases from `seed`.
#[must_use]
pub fn cases(count: usize, seed: u64) -> Vec<Case> {
    let mut rng = Lcg(seed);
    let mut arm = Chain::arm(LENGTHS);
    (0..count)
        .map(|_| {
            arm.set_angles(&rng.angles());
            let target = arm.effector_position();
            Case {
                start: rng.angles(),
                target,
            }
        })
        .collect()
}

/// How far the joints turned since `previous` (Σ|Δθ|, each the short way round), which then
/// becomes their current angles: the jitter measure of the `methods` and `shapes` benches.
pub fn turned(joints: &[jacobian_ik::Joint], previous: &mut [f32]) -> f64 {
    joints
        .iter()
        .zip(previous.iter_mut())
        .map(|(j, p)| {
            let change = jacobian_ik::wrap_angle(j.angle - *p).abs();
            *p = j.angle;
            f64::from(change)
        })
        .sum()
}

/// The first command-line argument that is a number (how many cases, updates or steps a bench
/// program runs), or `default`. Other arguments (cargo's `--bench`) are skipped.
#[must_use]
pub fn count_arg(default: usize) -> usize {
    std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(default)
}

/// The median of `samples` (which it sorts).
#[must_use]
pub fn median(samples: &mut [Duration]) -> Duration {
    samples.sort_unstable();
    samples[samples.len() / 2]
}

/// Formats a duration with a unit that fits it.
#[must_use]
pub fn pretty(d: Duration) -> String {
    let ns = d.as_secs_f64() * 1e9;
    if ns < 1e3 {
        format!("{ns:.0} ns")
    } else if ns < 1e6 {
        format!("{:.2} µs", ns / 1e3)
    } else {
        format!("{:.2} ms", ns / 1e6)
    }
}
