//! Micro-benchmarks of the solver core: forward kinematics, the Jacobian, one Jacobian-transpose
//! and one damped-least-squares iteration, and a full solve, on the assignment's arm and on
//! general chains of 4, 16, 64 and 256 joints.
//!
//! `cargo bench -p jacobian_ik --bench solver`

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use jacobian_ik::glam::{Quat, Vec3};
use jacobian_ik::{
    Chain, Frame, Joint, Solver, SolverSettings, damped_least_squares_step, jacobian_transpose_step,
};

/// A deterministic stream of numbers in `[-1, 1)`.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }

    fn direction(&mut self) -> Vec3 {
        Vec3::new(self.next(), self.next(), self.next()).normalize_or(Vec3::Y)
    }
}

/// A chain of `n` joints with random axes and bone lengths summing to about 2.4.
fn general_chain(n: usize, rng: &mut Lcg) -> Chain {
    let bone = 2.4 / n as f32;
    let joints = (0..n)
        .map(|i| {
            let offset = if i == 0 {
                Vec3::ZERO
            } else {
                rng.direction() * bone
            };
            Joint::revolute(offset, rng.direction())
                .with_rest(Quat::from_axis_angle(rng.direction(), rng.next()))
        })
        .collect();
    Chain::new(joints, rng.direction() * bone)
}

/// `count` (start angles, reachable target) pairs: each target is the effector of a random pose.
fn cases(chain: &Chain, count: usize, rng: &mut Lcg) -> Vec<(Vec<f32>, Vec3)> {
    let mut chain = chain.clone();
    (0..count)
        .map(|_| {
            let pose: Vec<f32> = (0..chain.len()).map(|_| rng.next() * 3.1).collect();
            chain.set_angles(&pose);
            let target = chain.effector_position();
            let start: Vec<f32> = (0..chain.len()).map(|_| rng.next() * 3.1).collect();
            (start, target)
        })
        .collect()
}

fn iteration(
    chain: &mut Chain,
    frames: &mut [Frame],
    columns: &mut [Vec3],
    delta: &mut [f32],
    target: Vec3,
    dls: bool,
) {
    let effector = chain.joint_frames(frames);
    chain.jacobian(frames, effector, columns);
    let e = target - effector;
    if dls {
        damped_least_squares_step(columns, e, 0.1, delta);
    } else {
        jacobian_transpose_step(columns, e, delta);
    }
    for (joint, d) in chain.joints.iter_mut().zip(delta.iter()) {
        joint.angle += d;
    }
}

fn bench_chain(c: &mut Criterion, name: &str, chain: Chain, rng: &mut Lcg) {
    let n = chain.len();
    let mut group = c.benchmark_group(name);
    let mut frames = vec![Frame::IDENTITY; n];
    let mut columns = vec![Vec3::ZERO; n];
    let mut delta = vec![0.0; n];
    let cases = cases(&chain, 1024, rng);
    let mut posed = chain.clone();
    posed.set_angles(&cases[0].0);

    group.bench_function("forward_kinematics", |b| {
        b.iter(|| black_box(&posed).joint_frames(black_box(&mut frames)))
    });
    let effector = posed.joint_frames(&mut frames);
    group.bench_function("jacobian", |b| {
        b.iter(|| black_box(&posed).jacobian(black_box(&frames), effector, black_box(&mut columns)))
    });
    for (label, dls) in [("jt_iteration", false), ("dls_iteration", true)] {
        group.bench_function(label, |b| {
            let mut working = posed.clone();
            b.iter(|| {
                working.set_angles(&cases[0].0);
                iteration(
                    &mut working,
                    &mut frames,
                    &mut columns,
                    &mut delta,
                    black_box(cases[0].1),
                    dls,
                );
            })
        });
    }
    // One iteration as the solver runs it (with its fast path for yaw-pitch chains such as the
    // arm): a solve capped at one iteration, from a start far from the target.
    // The same capped at five: (five − one) / 4 is what one more iteration costs inside the
    // solver, its per-solve set-up taken out. Tolerance 0, so neither stops early.
    for (label, iterations) in [("dls_solver_iteration", 1), ("dls_solver_5_iterations", 5)] {
        group.bench_function(label, |b| {
            let mut working = chain.clone();
            let mut capped = Solver::new(
                SolverSettings::damped_least_squares(0.1)
                    .with_tolerance(0.0)
                    .with_max_iterations(iterations),
            );
            b.iter(|| {
                working.set_angles(&cases[0].0);
                black_box(capped.solve(&mut working, black_box(cases[0].1)).ok())
            })
        });
    }
    let reach = chain.reach();
    let mut solver = Solver::new(
        SolverSettings::damped_least_squares(0.1)
            .with_tolerance(1e-4 * reach)
            .with_max_iterations(100),
    );
    group.bench_function(BenchmarkId::new("dls_solve", "random reachable"), |b| {
        let mut working = chain.clone();
        let mut k = 0;
        b.iter(|| {
            let (start, target) = &cases[k % cases.len()];
            k += 1;
            working.set_angles(start);
            black_box(solver.solve(&mut working, *target).ok())
        })
    });
    if name == "arm" {
        // Capped solves of 256 arms from random starts in `solve_many`'s lanes, as for single
        // solves above: (five − one) / 4 / 256 is what one more iteration of one arm costs there.
        for (label, iterations) in [
            ("dls_solve_many_1_iteration", 1),
            ("dls_solve_many_5_iterations", 5),
        ] {
            let mut capped = Solver::new(
                SolverSettings::damped_least_squares(0.1)
                    .with_tolerance(0.0)
                    .with_max_iterations(iterations),
            );
            let mut arms = vec![chain.clone(); 256];
            group.bench_function(BenchmarkId::new(label, "256 random"), |b| {
                b.iter(|| {
                    for (arm, (start, _)) in arms.iter_mut().zip(&cases) {
                        arm.set_angles(start);
                    }
                    let jobs = arms.iter_mut().zip(cases.iter().map(|(_, target)| *target));
                    capped.solve_many(jobs, |_, report| {
                        black_box(report.ok());
                    });
                })
            });
        }
        // The same solves 256 at a time (`solve_many`; the arm takes its SIMD lanes): time per
        // call, so per solve it is a 256th of it.
        let mut arms = vec![chain.clone(); 256];
        let mut k = 0;
        group.bench_function(
            BenchmarkId::new("dls_solve_many", "256 random reachable"),
            |b| {
                b.iter(|| {
                    for arm in &mut arms {
                        arm.set_angles(&cases[k % cases.len()].0);
                        k += 1;
                    }
                    let first = k - arms.len();
                    let jobs = arms
                        .iter_mut()
                        .enumerate()
                        .map(|(i, arm)| (arm, cases[(first + i) % cases.len()].1));
                    solver.solve_many(jobs, |_, report| {
                        black_box(report.ok());
                    });
                })
            },
        );
    }
    group.finish();
}

fn benches(c: &mut Criterion) {
    let mut rng = Lcg(7);
    bench_chain(c, "arm", Chain::arm([1.0, 0.8, 0.6]), &mut rng);
    for n in [4, 16, 64, 256] {
        let chain = general_chain(n, &mut rng);
        bench_chain(c, &format!("chain_{n}"), chain, &mut rng);
    }
}

criterion_group!(solver, benches);
criterion_main!(solver);
