//! Every method on the arm tracking a target that moves along a smooth path through singular
//! regions: the stretched arm (out to full reach and beyond) and the base axis (passing right
//! over the base, where the yaw column vanishes). Prints, per method: mean and
//! max error after each update, iterations per update, median time per update, and jitter: the
//! mean |Δθ| between consecutive updates while the arm is near a singular pose (smallest singular
//! value of J under 0.1), against the target's own motion there.
//!
//! `cargo bench -p ik_bench --bench methods [-- UPDATES]`

use std::hint::black_box;
use std::time::{Duration, Instant};

use ik_bench::{LENGTHS, median, pretty};
use jacobian_ik::glam::Vec3;
use jacobian_ik::{Chain, Frame, Method, Solver, SolverSettings, TaskSvd};

/// Iterations per update, as the plugin's default.
const ITERATIONS: u32 = 10;
/// Seconds per update (64 Hz).
const DT: f32 = 1.0 / 64.0;
/// "Near a singular pose": the smallest singular value of J below this (metres per radian).
const NEAR_SINGULAR: f32 = 0.1;

/// The target at time `t`: one smooth path whose distance from the base axis swings from 5 cm
/// (over the base, where the yaw column vanishes) to beyond full reach (the stretched arm), while
/// it circles the base.
fn path(t: f32) -> Vec3 {
    let r = 1.25 + 1.2 * (0.5 * t).sin();
    let h = 0.8 + 0.4 * (0.37 * t).sin();
    let a = 0.3 * t;
    Vec3::new(r * a.cos(), h, r * a.sin())
}

struct Row {
    method: Method,
    mean_error: f64,
    max_error: f32,
    iterations: f64,
    median: Duration,
    jitter: f64,
    target_motion: f64,
    near: usize,
}

fn run(method: Method, updates: usize) -> Row {
    let settings = SolverSettings {
        method,
        max_iterations: ITERATIONS,
        tolerance: 1e-3,
        ..SolverSettings::default()
    };
    let mut solver = Solver::new(settings);
    let mut arm = Chain::arm(LENGTHS);
    arm.set_angles(&[0.0, 0.6, -0.9, -0.5]);
    let mut frames = vec![Frame::IDENTITY; arm.len()];
    let mut columns = vec![Vec3::ZERO; arm.len()];
    let mut times = Vec::with_capacity(updates);
    let (mut total_error, mut max_error, mut total_iterations) = (0.0f64, 0.0f32, 0u64);
    let (mut jitter, mut target_motion, mut near) = (0.0f64, 0.0f64, 0usize);
    let mut previous: Vec<f32> = arm.joints.iter().map(|j| j.angle).collect();
    let mut previous_target = path(0.0);
    for step in 0..updates {
        let target = path(step as f32 * DT);
        let start = Instant::now();
        let report = black_box(solver.solve(&mut arm, black_box(target)).expect("finite"));
        times.push(start.elapsed());
        // Out of reach the best possible error is the distance to the reach sphere.
        let floor = (target.distance(arm.base()) - arm.reach()).max(0.0);
        let error = report.error - floor;
        total_error += f64::from(error);
        max_error = max_error.max(error);
        total_iterations += u64::from(report.iterations);
        let p = arm.joint_frames(&mut frames);
        arm.jacobian(&frames, p, &mut columns);
        let turned = ik_bench::turned(&arm.joints, &mut previous);
        if TaskSvd::new(&columns).sigma[2] < NEAR_SINGULAR {
            near += 1;
            jitter += turned;
            target_motion += f64::from(target.distance(previous_target));
        }
        previous_target = target;
    }
    Row {
        method,
        mean_error: total_error / updates as f64,
        max_error,
        iterations: total_iterations as f64 / updates as f64,
        median: median(&mut times),
        jitter: jitter / near.max(1) as f64,
        target_motion: target_motion / near.max(1) as f64,
        near,
    }
}

fn main() {
    let updates = ik_bench::count_arg(64 * 120);
    println!(
        "arm l = {LENGTHS:?}, {updates} updates at 64 Hz ({} s), {ITERATIONS} iterations per update, \
         tolerance 1e-3; errors beyond what the reach allows",
        updates / 64
    );
    println!(
        "| method | mean error | max error | iterations / update | time / update (median) | \
         jitter near singular (mean Σ|Δθ| per update) | updates near singular |"
    );
    println!("|---|---|---|---|---|---|---|");
    let mut motion = 0.0;
    for method in Method::ALL {
        let row = run(method, updates);
        motion = row.target_motion;
        println!(
            "| {:?} | {:.2e} | {:.2e} | {:.2} | {} | {:.4} rad | {} |",
            row.method,
            row.mean_error,
            row.max_error,
            row.iterations,
            pretty(row.median),
            row.jitter,
            row.near
        );
    }
    println!("(the target moves {motion:.4} m per update there)");
}
