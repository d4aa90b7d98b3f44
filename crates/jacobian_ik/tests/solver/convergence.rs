//! Convergence of the solve loop on the assignment's arm (l = 1, 0.8, 0.6): random reachable
//! targets (the effector of a random pose) from random starts.

use jacobian_ik::glam::Vec3;
use jacobian_ik::{Chain, Method, Solver, SolverSettings, StopReason};

use crate::rng::Rng;

const LENGTHS: [f32; 3] = [1.0, 0.8, 0.6];
const CASES: usize = 100_000;

struct Stats {
    converged: usize,
    within_50: usize,
    iterations: Vec<u32>,
    failures: Vec<String>,
}

fn run(method: Method, cases: usize, seed: u64) -> Stats {
    let mut rng = Rng::new(seed);
    let mut arm = Chain::arm(LENGTHS);
    let tolerance = 1e-4 * arm.reach();
    let settings = SolverSettings {
        method,
        ..SolverSettings::default()
    }
    .with_tolerance(tolerance)
    .with_max_iterations(if method == Method::JacobianTranspose {
        2000
    } else {
        100
    });
    let mut solver = Solver::new(settings);
    let mut stats = Stats {
        converged: 0,
        within_50: 0,
        iterations: Vec::with_capacity(cases),
        failures: Vec::new(),
    };
    for case in 0..cases {
        arm.set_angles(&rng.angles::<4>());
        let target = arm.effector_position();
        let start = rng.angles::<4>();
        arm.set_angles(&start);
        let report = solver.solve(&mut arm, target).expect("finite input");
        let effector = arm.effector_position();
        let distance = effector.distance(target);
        assert!(
            (distance - report.error).abs() <= 1e-5,
            "case {case}: the report says {} but the pose is {distance} away",
            report.error
        );
        assert!(
            report.effector.distance(effector) <= 1e-5,
            "case {case}: the report puts the effector at {}, the pose at {effector}",
            report.effector
        );
        if report.converged() {
            stats.converged += 1;
            stats.iterations.push(report.iterations);
            if report.iterations <= 50 {
                stats.within_50 += 1;
            }
        } else if stats.failures.len() < 10 {
            stats.failures.push(format!(
                "case {case}: start {start:?} target {target} -> {report:?}"
            ));
        }
    }
    stats.iterations.sort_unstable();
    stats
}

fn percentile(sorted: &[u32], p: f64) -> u32 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn summary(name: &str, s: &Stats, cases: usize) -> String {
    let mean = s.iterations.iter().map(|&i| f64::from(i)).sum::<f64>() / s.iterations.len() as f64;
    format!(
        "{name}: converged {}/{cases} ({:.3} %), within 50 iterations {:.3} %, iterations mean {mean:.1} \
         median {} p99 {} max {}",
        s.converged,
        100.0 * s.converged as f64 / cases as f64,
        100.0 * s.within_50 as f64 / cases as f64,
        percentile(&s.iterations, 0.5),
        percentile(&s.iterations, 0.99),
        s.iterations.last().copied().unwrap_or(0),
    )
}

#[test]
fn dls_reaches_every_reachable_target() {
    let stats = run(Method::DampedLeastSquares, CASES, 1);
    let line = summary("DLS", &stats, CASES);
    println!("{line}");
    assert_eq!(
        stats.converged,
        CASES,
        "{line}\n{}",
        stats.failures.join("\n")
    );
    assert!(
        stats.within_50 as f64 >= 0.999 * CASES as f64,
        "fewer than 99.9 % within 50 iterations: {line}"
    );
}

#[test]
fn jacobian_transpose_converges_too() {
    let cases = 2_000;
    let stats = run(Method::JacobianTranspose, cases, 2);
    let line = summary("JT", &stats, cases);
    println!("{line}");
    assert!(
        stats.converged as f64 >= 0.99 * cases as f64,
        "{line}\n{}",
        stats.failures.join("\n")
    );
}

#[test]
fn unreachable_target_ends_stretched_toward_it() {
    let mut rng = Rng::new(3);
    let mut arm = Chain::arm(LENGTHS);
    let mut solver = Solver::new(SolverSettings::default().with_tolerance(1e-4));
    for _ in 0..200 {
        let direction = rng.direction();
        let target = direction * rng.range(2.5, 50.0);
        arm.set_angles(&rng.angles::<4>());
        let report = solver.solve(&mut arm, target).expect("finite input");
        assert_eq!(
            report.stop,
            StopReason::Unreachable,
            "{report:?} for {target}"
        );
        let effector = arm.effector_position();
        assert!(effector.is_finite());
        assert!(report.effector.distance(effector) <= 1e-5, "{report:?}");
        // Stretched: the effector is a full reach from the base, on the line to the target.
        assert!(
            (effector.length() - 2.4).abs() < 1e-3,
            "effector at {} from the base, not stretched",
            effector.length()
        );
        assert!(
            effector.normalize().dot(direction) > 1.0 - 1e-4,
            "effector {effector} does not point at {target}"
        );
    }
}

#[test]
fn singular_starts_are_escaped() {
    // Stretched straight along +X (every Jacobian column ⟂ the arm) with targets on that axis,
    // inside the reach and behind the base: Jᵀe = 0, the classic saddle.
    for method in [Method::DampedLeastSquares, Method::JacobianTranspose] {
        for target in [
            Vec3::X * 1.0,
            Vec3::X * 2.0,
            Vec3::X * -1.5,
            Vec3::Y * 2.0,
            Vec3::ZERO,
        ] {
            let mut arm = Chain::arm(LENGTHS);
            let settings = SolverSettings {
                method,
                ..SolverSettings::default()
            }
            .with_tolerance(2.4e-4)
            .with_max_iterations(1000);
            let report = Solver::new(settings)
                .solve(&mut arm, target)
                .expect("finite input");
            assert!(
                report.converged(),
                "{method:?} from the stretched pose to {target}: {report:?}"
            );
            assert!(arm.joints.iter().all(|j| j.angle.is_finite()));
        }
    }
}

#[test]
fn the_svd_methods_reach_reachable_targets() {
    let cases = 20_000;
    for (method, seed) in [
        (Method::AdaptiveDampedLeastSquares, 11),
        (Method::SelectivelyDampedLeastSquares, 12),
        (Method::PseudoInverse, 13),
    ] {
        let stats = run(method, cases, seed);
        let line = summary(&format!("{method:?}"), &stats, cases);
        println!("{line}");
        assert!(
            stats.converged as f64 >= 0.999 * cases as f64,
            "{line}\n{}",
            stats.failures.join("\n")
        );
    }
}

/// A 5-joint arm whose last joint rolls about the bone the tool point lies on, under a turned
/// root: that joint's Jacobian column is rounding noise (about 1e-8), not zero. With `roll`
/// false the same arm without that joint.
fn arm_with_roll(roll: bool) -> Chain {
    use jacobian_ik::{Frame, Joint};
    let mut joints = vec![
        Joint::revolute(Vec3::ZERO, Vec3::Y),
        Joint::revolute(Vec3::ZERO, Vec3::Z),
        Joint::revolute(Vec3::X, Vec3::Z),
        Joint::revolute(Vec3::X * 0.8, Vec3::Z),
    ];
    let mut effector = Vec3::X * 0.9;
    if roll {
        joints.push(Joint::revolute(Vec3::X * 0.6, Vec3::X));
        effector = Vec3::X * 0.3;
    }
    let root = Frame::new(
        Vec3::new(0.3, -0.2, 0.7),
        jacobian_ik::glam::Quat::from_euler(jacobian_ik::glam::EulerRot::XYZ, 0.7, -0.4, 1.1),
    );
    Chain::new(joints, effector).with_root(root)
}

#[test]
fn a_joint_whose_axis_holds_the_effector_costs_nothing() {
    // Its column is noise: a method that normalizes columns must treat it as zero, so every
    // method reaches as many targets with it as without it.
    let mut rng = Rng::new(57);
    let cases = 300;
    for method in Method::ALL {
        let mut reached = [0usize; 2];
        for _ in 0..cases {
            let goal: [f32; 4] = rng.angles();
            let start: [f32; 4] = rng.angles();
            let roll_start = rng.angle();
            for (k, roll) in [false, true].into_iter().enumerate() {
                let mut arm = arm_with_roll(roll);
                let extra = if roll { vec![0.4] } else { vec![] };
                arm.set_angles(&[goal.as_slice(), &extra].concat());
                let target = arm.effector_position();
                let extra = if roll { vec![roll_start] } else { vec![] };
                arm.set_angles(&[start.as_slice(), &extra].concat());
                let settings = SolverSettings {
                    method,
                    ..SolverSettings::default().with_tolerance(1e-4)
                };
                let report = Solver::new(settings).solve(&mut arm, target).unwrap();
                if report.stop == StopReason::Converged {
                    reached[k] += 1;
                }
            }
        }
        println!(
            "{method:?}: {} of {cases} reached without the roll joint, {} with it",
            reached[0], reached[1]
        );
        assert!(
            reached[1] + cases / 50 >= reached[0],
            "{method:?}: {reached:?}"
        );
    }
}
