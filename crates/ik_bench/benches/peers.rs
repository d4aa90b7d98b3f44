//! The 4-DOF arm solved by `jacobian_ik` and by the `k` crate's `JacobianIkSolver`, on the same
//! random starts and reachable targets, to the same tolerance, in one process. Prints a table:
//! median time per solve, success rate, mean final error, and the ratio to ours. The batched
//! row solves the same cases 256 at a time with `Solver::solve_many`.
//!
//! `cargo bench -p ik_bench --bench peers [-- CASES]`

use std::hint::black_box;
use std::time::{Duration, Instant};

use ik_bench::{Case, LENGTHS, cases, median, pretty};
use jacobian_ik::{Chain, Method, Solver, SolverSettings};
use k::nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use k::{Constraints, InverseKinematicsSolver, JointType, NodeBuilder, SerialChain, connect};

struct Row {
    name: String,
    median: Duration,
    solved: usize,
    cases: usize,
    mean_error: f64,
}

impl Row {
    /// A row from one time per case, how many were solved and their summed final errors.
    fn new(name: &str, times: &mut [Duration], solved: usize, total_error: f64) -> Self {
        Self {
            name: name.to_owned(),
            median: median(times),
            solved,
            cases: times.len(),
            mean_error: total_error / times.len() as f64,
        }
    }
}

/// Times each solve on its own; the timer's own cost is measured and reported separately.
fn run(name: &str, cases: &[Case], tolerance: f32, mut solve: impl FnMut(&Case) -> f32) -> Row {
    // Warm up caches and the workspace.
    for case in cases.iter().take(100) {
        solve(case);
    }
    let mut times = Vec::with_capacity(cases.len());
    let mut solved = 0;
    let mut total_error = 0.0f64;
    for case in cases {
        let start = Instant::now();
        let error = black_box(solve(black_box(case)));
        times.push(start.elapsed());
        total_error += f64::from(error);
        if error <= tolerance {
            solved += 1;
        }
    }
    Row::new(name, &mut times, solved, total_error)
}

/// Arms solved together by `Solver::solve_many`, [`BATCH`] at a time; each batch is timed as a
/// whole (setting the starts included, as for single solves) and its time split evenly among its
/// arms, so the median is per solve within a batch, not of solves on their own.
fn run_many(name: &str, cases: &[Case], tolerance: f32, mut solver: Solver) -> Row {
    let mut arms = vec![Chain::arm(LENGTHS); BATCH];
    let mut errors = vec![f32::INFINITY; BATCH];
    let mut solve = |batch: &[Case], errors: &mut [f32]| {
        for (arm, case) in arms.iter_mut().zip(batch) {
            arm.set_angles(&case.start);
        }
        let jobs = arms.iter_mut().zip(batch.iter().map(|case| case.target));
        solver.solve_many(jobs, |index, report| {
            errors[index] = report.map_or(f32::INFINITY, |r| r.error);
        });
    };
    solve(&cases[..BATCH.min(cases.len())], &mut errors);
    let mut times = Vec::with_capacity(cases.len());
    let (mut solved, mut total_error) = (0, 0.0f64);
    for batch in cases.chunks(BATCH) {
        let start = Instant::now();
        solve(black_box(batch), &mut errors);
        let each = start.elapsed() / batch.len() as u32;
        times.extend(std::iter::repeat_n(each, batch.len()));
        for &error in &errors[..batch.len()] {
            total_error += f64::from(error);
            solved += usize::from(error <= tolerance);
        }
    }
    Row::new(name, &mut times, solved, total_error)
}

/// Arms per `solve_many` call in the batched row.
const BATCH: usize = 256;

/// The arm in `k`: yaw about +Y, pitch about +Z, bones along +X, a fixed tip link.
fn k_arm() -> SerialChain<f64> {
    let [l0, l1, l2] = LENGTHS.map(f64::from);
    let joint = |name: &str, axis, x: f64| -> k::Node<f64> {
        NodeBuilder::new()
            .name(name)
            .joint_type(JointType::Rotational { axis })
            .translation(Translation3::new(x, 0.0, 0.0))
            .finalize()
            .into()
    };
    let base = joint("base", Vector3::y_axis(), 0.0);
    let shoulder = joint("shoulder", Vector3::z_axis(), 0.0);
    let elbow = joint("elbow", Vector3::z_axis(), l0);
    let wrist = joint("wrist", Vector3::z_axis(), l1);
    let tip: k::Node<f64> = NodeBuilder::new()
        .name("tip")
        .joint_type(JointType::Fixed)
        .translation(Translation3::new(l2, 0.0, 0.0))
        .finalize()
        .into();
    connect![base => shoulder => elbow => wrist => tip];
    SerialChain::new_unchecked(k::Chain::from_root(base))
}

fn main() {
    let count = ik_bench::count_arg(20_000);
    let cases = cases(count, 11);
    let reach: f32 = LENGTHS.iter().sum();
    let tolerance = 1e-4 * reach;

    let timer = {
        let mut samples: Vec<Duration> = (0..10_000)
            .map(|_| {
                let start = Instant::now();
                start.elapsed()
            })
            .collect();
        median(&mut samples)
    };

    let mut rows = Vec::new();
    for (name, settings) in [
        (
            "jacobian_ik DLS (λ = 0.1)",
            SolverSettings::damped_least_squares(0.1),
        ),
        (
            "jacobian_ik JT",
            SolverSettings {
                method: Method::JacobianTranspose,
                ..SolverSettings::default()
            }
            .with_max_iterations(2_000),
        ),
    ] {
        let mut arm = Chain::arm(LENGTHS);
        let mut solver = Solver::new(settings.with_tolerance(tolerance));
        rows.push(run(name, &cases, tolerance, |case| {
            arm.set_angles(&case.start);
            match solver.solve(&mut arm, case.target) {
                Ok(report) => report.error,
                Err(_) => f32::INFINITY,
            }
        }));
    }

    rows.push(run_many(
        "jacobian_ik DLS, solve_many (4 lanes)",
        &cases,
        tolerance,
        Solver::new(SolverSettings::damped_least_squares(0.1).with_tolerance(tolerance)),
    ));

    let arm = k_arm();
    let solver = k::JacobianIkSolver::new(f64::from(tolerance), 1.0, 1.0, 100);
    let constraints = Constraints {
        rotation_x: false,
        rotation_y: false,
        rotation_z: false,
        ..Constraints::default()
    };
    rows.push(run(
        "k 0.32 JacobianIkSolver (f64)",
        &cases,
        tolerance,
        |case| {
            let start: Vec<f64> = case.start.iter().map(|&a| f64::from(a)).collect();
            arm.set_joint_positions_clamped(&start);
            let t = case.target.as_dvec3();
            let target =
                Isometry3::from_parts(Translation3::new(t.x, t.y, t.z), UnitQuaternion::identity());
            let _ = solver.solve_with_constraints(&arm, &target, &constraints);
            let end = arm.end_transform().translation.vector;
            ((end - Vector3::new(t.x, t.y, t.z)).norm()) as f32
        },
    ));

    println!(
        "\n4-DOF arm (l = 1, 0.8, 0.6), {count} random starts and reachable targets, tolerance {tolerance:.1e} (1e-4 × reach)"
    );
    println!(
        "timer overhead per measurement (median, included below): {}",
        pretty(timer)
    );
    println!(
        "\n| solver | median per solve | solved | mean final error | time vs jacobian_ik DLS |\n|---|---|---|---|---|"
    );
    let ours = rows[0].median.as_secs_f64();
    for row in &rows {
        println!(
            "| {} | {} | {:.2} % ({}/{}) | {:.2e} | {:.2}× |",
            row.name,
            pretty(row.median),
            100.0 * row.solved as f64 / row.cases as f64,
            row.solved,
            row.cases,
            row.mean_error,
            row.median.as_secs_f64() / ours
        );
    }
}
