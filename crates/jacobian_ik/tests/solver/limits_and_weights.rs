//! Joint limits inside the step and per-joint weights, against a brute-force oracle.

use core::f32::consts::PI;

use jacobian_ik::glam::Vec3;
use jacobian_ik::{
    AngleLimits, Chain, Joint, Method, Solver, SolverSettings, StopReason, wrap_angle,
};

use crate::rng::Rng;

/// A planar two-link chain in the XY plane (both joints about +Z), limits on both.
fn planar(limits: [AngleLimits; 2]) -> Chain {
    Chain::new(
        vec![
            Joint::revolute(Vec3::ZERO, Vec3::Z).with_limits(limits[0].min, limits[0].max),
            Joint::revolute(Vec3::X, Vec3::Z).with_limits(limits[1].min, limits[1].max),
        ],
        Vec3::X * 0.8,
    )
}

/// The closest the limited chain can get to `target`: a 600 × 600 grid over the limits, then a
/// local refinement around the best cell.
fn brute_force_best(chain: &Chain, target: Vec3) -> f32 {
    let mut probe = chain.clone();
    let l: Vec<AngleLimits> = chain.joints.iter().map(|j| j.limits.unwrap()).collect();
    let mut best = (f32::INFINITY, [0.0f32; 2]);
    let n = 600;
    for i in 0..=n {
        for k in 0..=n {
            let a = [
                l[0].min + (l[0].max - l[0].min) * i as f32 / n as f32,
                l[1].min + (l[1].max - l[1].min) * k as f32 / n as f32,
            ];
            probe.set_angles(&a);
            let d = probe.effector_position().distance(target);
            if d < best.0 {
                best = (d, a);
            }
        }
    }
    let cell = [
        (l[0].max - l[0].min) / n as f32,
        (l[1].max - l[1].min) / n as f32,
    ];
    for i in -50..=50 {
        for k in -50..=50 {
            let a = [
                l[0].clamp(best.1[0] + cell[0] * i as f32 / 50.0),
                l[1].clamp(best.1[1] + cell[1] * k as f32 / 50.0),
            ];
            probe.set_angles(&a);
            best.0 = best.0.min(probe.effector_position().distance(target));
        }
    }
    best.0
}

/// The error at the constrained local minimum downhill from the chain's pose: projected
/// gradient descent with small steps (a different, simpler algorithm than the solver's).
fn local_minimum_below(chain: &Chain, target: Vec3) -> f32 {
    let mut probe = chain.clone();
    let mut frames = vec![jacobian_ik::Frame::IDENTITY; probe.len()];
    let mut columns = vec![Vec3::ZERO; probe.len()];
    for _ in 0..20_000 {
        let p = probe.joint_frames(&mut frames);
        probe.jacobian(&frames, p, &mut columns);
        let e = target - p;
        for (joint, c) in probe.joints.iter_mut().zip(&columns) {
            joint.angle = joint.limits.unwrap().clamp(joint.angle + 0.05 * c.dot(e));
        }
    }
    probe.effector_position().distance(target)
}

#[test]
fn limits_hold_and_the_effector_gets_as_close_as_they_allow() {
    // The oracles: a brute-force search over the limited joint space, and projected gradient
    // descent from where the solver stopped. Limits can make several constrained local minima;
    // a gradient method ends in one of them. So every result must be (close to) one, and most
    // must be the global one.
    let mut rng = Rng::new(21);
    let limits = [AngleLimits::new(-0.4, 1.2), AngleLimits::new(0.2, 1.5)];
    let cases = 60;
    for method in Method::ALL {
        let mut global = 0;
        let mut worst = 0.0f32;
        for case in 0..cases {
            let mut chain = planar(limits);
            chain.set_angles(&[rng.range(-0.4, 1.2), rng.range(0.2, 1.5)]);
            // Targets in the plane, mostly outside what the limits allow.
            let target = Vec3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), 0.0);
            let settings = SolverSettings {
                method,
                ..SolverSettings::default()
            }
            .with_max_iterations(if method == Method::JacobianTranspose {
                3000
            } else {
                300
            });
            let report = Solver::new(settings).solve(&mut chain, target).unwrap();
            for (joint, l) in chain.joints.iter().zip(limits) {
                assert!(
                    l.contains(joint.angle),
                    "{method:?} case {case}: {} outside {l:?}",
                    joint.angle
                );
            }
            let local = local_minimum_below(&chain, target);
            worst = worst.max(report.error - local);
            // Within 1 % (+ 2 mm): a far target leaves a large error, where the solve stops
            // once the last iterations gain almost nothing.
            assert!(
                report.error <= local * 1.01 + 2e-3,
                "{method:?} case {case}: error {} but the local minimum is at {local} ({report:?})",
                report.error
            );
            let best = brute_force_best(&chain, target);
            // The grid finds the optimum to within about 1e-3.
            assert!(
                report.error >= best - 1e-3,
                "better than the oracle? {report:?} vs {best}"
            );
            if report.error - best <= 5e-3 {
                global += 1;
            }
        }
        println!(
            "{method:?}: {global}/{cases} at the global optimum the limits allow, the rest at a \
             local one; worst gap to the local optimum {worst:.1e}"
        );
        assert!(
            global * 10 >= cases * 8,
            "{method:?}: only {global}/{cases} global"
        );
    }
}

#[test]
fn every_iteration_stays_within_limits_and_never_flips() {
    // One iteration at a time, on the arm with tight limits: the angles never leave them, and a
    // joint never jumps from one limit to the other (the flip that clamping after an unlimited
    // step causes).
    let mut rng = Rng::new(22);
    let mut arm = Chain::arm([1.0, 0.8, 0.6]);
    let limits = [(-1.0, 1.0), (-0.3, 1.2), (-1.8, 0.0), (-1.0, 1.0)];
    for (joint, (min, max)) in arm.joints.iter_mut().zip(limits) {
        joint.limits = Some(AngleLimits::new(min, max));
    }
    for method in Method::ALL {
        // The steps, not the restarts (a restart leaves for a seed pose on purpose).
        let mut solver = Solver::new(SolverSettings {
            method,
            ..SolverSettings::default()
                .with_max_iterations(1)
                .with_restarts(0)
        });
        for _ in 0..50 {
            let target = rng.direction() * rng.range(0.5, 2.6);
            for joint in &mut arm.joints {
                joint.angle = joint.limits.unwrap().clamp(rng.angle());
            }
            for _ in 0..60 {
                let before: Vec<f32> = arm.joints.iter().map(|j| j.angle).collect();
                solver.solve(&mut arm, target).unwrap();
                for (joint, b) in arm.joints.iter().zip(before) {
                    let l = joint.limits.unwrap();
                    assert!(
                        l.contains(joint.angle),
                        "{method:?}: {} outside {l:?}",
                        joint.angle
                    );
                    assert!(
                        (joint.angle - b).abs() <= 0.5 + 1e-5,
                        "{method:?}: a jump of {} in one iteration",
                        joint.angle - b
                    );
                }
            }
        }
    }
}

#[test]
fn frozen_joints_never_move_and_light_ones_move_less() {
    let mut rng = Rng::new(23);
    for method in Method::ALL {
        for _ in 0..100 {
            let start = rng.angles::<4>();
            let target = rng.direction() * rng.range(0.5, 2.3) + Vec3::Y * 0.2;
            let mut arm = Chain::arm([1.0, 0.8, 0.6]);
            arm.set_angles(&start);
            arm.joints[2].weight = 0.0;
            Solver::new(SolverSettings {
                method,
                ..SolverSettings::default()
            })
            .solve(&mut arm, target)
            .unwrap();
            assert_eq!(
                wrap_angle(arm.joints[2].angle),
                wrap_angle(start[2]),
                "{method:?}: the frozen elbow moved"
            );
        }
    }
    // A light shoulder (weight 0.1) turns less than a normal one in the same first step.
    let mut moved = [0.0f32; 2];
    for (k, weight) in [1.0, 0.1].into_iter().enumerate() {
        let mut arm = Chain::arm([1.0, 0.8, 0.6]);
        arm.set_angles(&[0.3, 0.2, -0.6, 0.4]);
        arm.joints[1].weight = weight;
        let mut solver = Solver::new(SolverSettings::default().with_max_iterations(1));
        solver.solve(&mut arm, Vec3::new(1.0, 1.6, 0.5)).unwrap();
        moved[k] = (arm.joints[1].angle - 0.2).abs();
    }
    assert!(
        moved[1] < 0.5 * moved[0],
        "shoulder moved {moved:?} with weights 1 and 0.1"
    );
}

#[test]
fn every_method_is_finite_at_singular_poses() {
    // Stretched, folded, and a target on the base axis: singular Jacobians.
    let poses = [
        [0.0; 4],
        [0.0, 0.0, PI, 0.0],
        [0.0, PI / 2.0, 0.0, 0.0],
        [1.0, 0.0, PI, PI],
    ];
    let targets = [
        Vec3::X * 2.4,
        Vec3::X * 1.0,
        Vec3::Y * 1.5,
        Vec3::ZERO,
        Vec3::X * 5.0,
        Vec3::new(-2.0, 0.0, 0.0),
    ];
    for method in Method::ALL {
        for damping in [0.0, 0.1] {
            for pose in poses {
                for target in targets {
                    let mut arm = Chain::arm([1.0, 0.8, 0.6]);
                    arm.set_angles(&pose);
                    let settings = SolverSettings {
                        method,
                        damping,
                        ..SolverSettings::default()
                    };
                    let report = Solver::new(settings).solve(&mut arm, target).unwrap();
                    assert!(
                        report.error.is_finite(),
                        "{method:?} {pose:?} {target}: {report:?}"
                    );
                    assert!(
                        arm.joints.iter().all(|j| j.angle.is_finite()),
                        "{method:?} {pose:?}"
                    );
                    assert!(report.error <= report.initial_error);
                }
            }
        }
    }
}

/// The arm with the demo's limits: a base that cannot turn all the way round, a shoulder that
/// cannot dip far below horizontal, an elbow and a wrist that bend one way further.
fn limited_arm() -> Chain {
    let mut arm = Chain::arm([1.0, 0.8, 0.6]);
    let limits = [(-2.0, 2.0), (-0.3, 1.7), (-2.3, 0.4), (-1.6, 1.2)];
    for (joint, (min, max)) in arm.joints.iter_mut().zip(limits) {
        joint.limits = Some(AngleLimits::new(min, max));
    }
    arm
}

#[test]
fn restarts_lead_out_of_a_limit_trap() {
    // The pose a free solve finds from a start bent backwards, then clamped when the limits are
    // turned on: every joint at its upper limit, the target (reachable within the limits)
    // behind. The steps alone stay there; a restart from a seed pose reaches it.
    let target = Vec3::new(1.2, 0.75, 0.5);
    let trapped = [2.0, 1.7, 0.4, 1.2];
    let solve = |restarts: u32| {
        let mut arm = limited_arm();
        arm.set_angles(&trapped);
        let settings = SolverSettings::default()
            .with_max_iterations(10)
            .with_tolerance(1e-3)
            .with_restarts(restarts);
        let mut solver = Solver::new(settings);
        let reports: Vec<_> = (0..5)
            .map(|_| solver.solve(&mut arm, target).unwrap())
            .collect();
        (arm, reports)
    };
    let (_, stuck) = solve(0);
    let last = stuck.last().unwrap();
    assert!(
        last.error > 0.5 && last.stop == StopReason::Stalled,
        "without restarts the limits hold the arm: {last:?}"
    );
    let (arm, reports) = solve(3);
    let last = reports.last().unwrap();
    assert_eq!(last.stop, StopReason::Converged, "{reports:#?}");
    assert!(arm.effector_position().distance(target) <= 1e-3);
    for joint in &arm.joints {
        assert!(joint.limits.unwrap().contains(joint.angle), "{joint:?}");
    }
    // A restart's budget is its own, and the first solve that restarts says so.
    assert!(reports.iter().all(|r| r.iterations <= 4 * 10));
    assert!(reports.iter().any(|r| r.iterations > 10), "{reports:#?}");
    // Deterministic: the same inputs give the same pose, bit for bit.
    let (again, _) = solve(3);
    for (a, b) in arm.joints.iter().zip(&again.joints) {
        assert_eq!(a.angle.to_bits(), b.angle.to_bits());
    }
}

#[test]
fn restarts_reach_more_of_what_the_limits_allow() {
    // Targets the limited arm reaches (the effector at random angles within the limits), from
    // random starts within the limits: the share reached with and without restarts.
    let mut rng = Rng::new(31);
    let cases = 400;
    let mut reached = [0usize; 2];
    let mut restarted_free = 0;
    for _ in 0..cases {
        let mut arm = limited_arm();
        let mut within_limits = |arm: &Chain| -> Vec<f32> {
            arm.joints
                .iter()
                .map(|j| {
                    let l = j.limits.unwrap();
                    rng.range(l.min, l.max)
                })
                .collect()
        };
        let goal = within_limits(&arm);
        let start = within_limits(&arm);
        arm.set_angles(&goal);
        let target = arm.effector_position();
        for (k, restarts) in [0, 3].into_iter().enumerate() {
            arm.set_angles(&start);
            let settings = SolverSettings::default()
                .with_max_iterations(30)
                .with_tolerance(1e-4)
                .with_restarts(restarts);
            let report = Solver::new(settings).solve(&mut arm, target).unwrap();
            if report.stop == StopReason::Converged {
                reached[k] += 1;
            }
        }
        // The same start and target without limits: a free chain never restarts.
        let mut free = Chain::arm([1.0, 0.8, 0.6]);
        free.set_angles(&start);
        let report = Solver::new(SolverSettings::default().with_max_iterations(30))
            .solve(&mut free, target)
            .unwrap();
        if report.iterations > 30 {
            restarted_free += 1;
        }
    }
    println!(
        "limited arm, {cases} reachable targets: {} reached without restarts, {} with 3",
        reached[0], reached[1]
    );
    assert_eq!(restarted_free, 0);
    assert!(reached[1] > reached[0], "{reached:?}");
    assert!(reached[1] * 100 >= cases * 97, "{reached:?}");
}
