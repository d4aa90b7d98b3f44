//! Buss's test shapes, the "Y" (7 joints, 2 effectors) and the "double Y" (25 joints, 4
//! effectors), with targets on the smooth paths of his IK demo, solved together with the stacked
//! Jacobian by every method. Prints, per shape, iterations budget and method: the mean distance
//! of an effector from its target after each update, the mean and max error beyond what the
//! reach allows (a target farther than its effector's reach from the top joint of its path
//! counts only what is left beyond that), iterations per update, median time per update, and
//! jitter: the mean Σ|Δθ| between consecutive updates while the shape is near a
//! singular pose (smallest singular value of the stacked positional Jacobian under 0.1).
//!
//! `cargo bench -p ik_bench --bench shapes [-- UPDATES]`

use std::hint::black_box;
use std::time::{Duration, Instant};

use ik_bench::{median, pretty};
use jacobian_ik::glam::Vec3;
use jacobian_ik::{Frame, Goal, Method, Skeleton, SkeletonSolver, SolverSettings};
use nalgebra::DMatrix;

/// Buss's demo advances its clock by this much per update.
const T_STEP: f64 = 0.002;
/// "Near a singular pose": the smallest singular value of J below this.
const NEAR_SINGULAR: f64 = 0.1;

/// The targets of Buss's demo (`UpdateTargets`) at time `t`.
fn targets(shape: Shape, t: f64) -> Vec<Vec3> {
    let s = |k: f64| (k * t).sin();
    let v = |x: f64, y: f64, z: f64| Vec3::new(x as f32, y as f32, z as f32);
    match shape {
        Shape::Y => vec![
            v(
                2.0 + 1.5 * s(6.0),
                -0.5 + 1.7 + 0.2 * s(7.0),
                0.3 + 0.2 * s(8.0),
            ),
            v(
                -0.7 + 0.4 * s(4.0),
                -0.5 + 1.3 + 0.3 * s(4.0),
                -0.2 + 0.2 * s(3.0),
            ),
        ],
        Shape::DoubleY => vec![
            v(
                2.0 + 3.0 * s(3.0),
                -0.5 + 1.0 + 0.4 * s(7.0),
                0.3 + 1.4 * s(5.0),
            ),
            v(
                0.5 + 0.8 * s(4.0),
                -0.5 + 0.9 + 0.6 * s(4.0),
                -0.2 + 2.0 * s(3.0),
            ),
            v(
                -0.5 + 1.6 * s(6.0),
                -0.5 + 1.1 + 0.4 * s(7.0),
                0.3 + 1.0 * s(8.0),
            ),
            v(
                -1.6 + 1.6 * s(4.0),
                -0.5 + 0.8 + 0.6 * s(4.0),
                -0.2 + 0.6 * s(3.0),
            ),
        ],
    }
}

#[derive(Clone, Copy, Debug)]
enum Shape {
    Y,
    DoubleY,
}

impl Shape {
    fn skeleton(self) -> Skeleton {
        match self {
            Shape::Y => Skeleton::y_shape(),
            Shape::DoubleY => Skeleton::double_y_shape(),
        }
    }
}

/// The smallest singular value of the stacked positional Jacobian at the pose in `frames`.
fn smallest_singular_value(skeleton: &Skeleton, frames: &[Frame]) -> f64 {
    let (n, k) = (skeleton.joints.len(), skeleton.effectors.len());
    let j = DMatrix::from_fn(3 * k, n, |row, joint| {
        f64::from(skeleton.velocity(frames, joint, row / 3).0[row % 3])
    });
    j.singular_values().min()
}

struct Row {
    mean_raw: f64,
    mean_error: f64,
    max_error: f32,
    iterations: f64,
    median: Duration,
    jitter: f64,
    near: usize,
}

fn run(shape: Shape, method: Method, iterations: u32, updates: usize) -> Row {
    let mut solver = SkeletonSolver::new(SolverSettings {
        method,
        max_iterations: iterations,
        tolerance: 1e-3,
        ..SolverSettings::default()
    });
    let mut skeleton = shape.skeleton();
    let mut frames = vec![Frame::IDENTITY; skeleton.joints.len()];
    let mut goals: Vec<Goal> = targets(shape, 0.0)
        .into_iter()
        .map(Goal::position)
        .collect();
    let mut times = Vec::with_capacity(updates);
    let (mut total_error, mut max_error, mut total_iterations) = (0.0f64, 0.0f32, 0u64);
    let mut total_raw = 0.0f64;
    let (mut jitter, mut near) = (0.0f64, 0usize);
    let mut previous: Vec<f32> = skeleton.joints.iter().map(|j| j.angle).collect();
    for step in 1..=updates {
        for (goal, target) in goals.iter_mut().zip(targets(shape, step as f64 * T_STEP)) {
            goal.position = target;
        }
        let start = Instant::now();
        let report = black_box(
            solver
                .solve(&mut skeleton, black_box(&goals))
                .expect("finite"),
        );
        times.push(start.elapsed());
        total_iterations += u64::from(report.iterations);
        skeleton.joint_frames(&mut frames);
        for (k, (e, goal)) in solver.errors().iter().zip(&goals).enumerate() {
            // What no pose can remove: how far the target lies beyond the effector's reach.
            let (top, reach) = skeleton.reach(k);
            let floor = (goal.position.distance(frames[top].translation) - reach).max(0.0);
            total_raw += f64::from(e.position);
            let beyond = (e.position - floor).max(0.0);
            total_error += f64::from(beyond);
            max_error = max_error.max(beyond);
        }
        let turned = ik_bench::turned(&skeleton.joints, &mut previous);
        if smallest_singular_value(&skeleton, &frames) < NEAR_SINGULAR {
            near += 1;
            jitter += turned;
        }
    }
    Row {
        mean_raw: total_raw / (updates * goals.len()) as f64,
        mean_error: total_error / (updates * goals.len()) as f64,
        max_error,
        iterations: total_iterations as f64 / updates as f64,
        median: median(&mut times),
        jitter: jitter / near.max(1) as f64,
        near,
    }
}

fn main() {
    let updates = ik_bench::count_arg(5_000);
    println!(
        "Buss's shapes, {updates} updates (T += {T_STEP} per update), tolerance 1e-3; distance = an \
         effector's from its target (some targets are out of reach), error = the part of it beyond \
         what the reach allows"
    );
    println!(
        "| shape | iterations budget | method | mean distance | mean error | max error | iterations / update | \
         time / update (median) | jitter near singular (mean Σ|Δθ| per update) | updates near singular |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for shape in [Shape::Y, Shape::DoubleY] {
        for iterations in [1, 10] {
            for method in Method::ALL {
                let row = run(shape, method, iterations, updates);
                println!(
                    "| {shape:?} | {iterations} | {method:?} | {:.4} | {:.2e} | {:.4} | {:.2} | {} | {:.4} rad | {} |",
                    row.mean_raw,
                    row.mean_error,
                    row.max_error,
                    row.iterations,
                    pretty(row.median),
                    row.jitter,
                    row.near
                );
            }
        }
    }
}
