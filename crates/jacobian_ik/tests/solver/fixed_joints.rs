//! Fixed joints are part of the geometry, not of the solve: a chain written with fixed joints
//! between its moving ones (as robot descriptions write their frames) reaches as far, from the
//! same base, and restarts from the same seeds as the same chain written without them. Also what
//! [`StopReason::IterationBudget`] says of the error.

use core::f32::consts::FRAC_PI_2;

use jacobian_ik::glam::{Quat, Vec3};
use jacobian_ik::{AngleLimits, Chain, Joint, Method, Solver, SolverSettings, StopReason};

use crate::rng::Rng;

/// A yaw and three hinges with limits (limited so that restarts matter), bones along +X.
fn arm(lengths: [f32; 3]) -> Chain {
    let limits = [(-2.5, 2.5), (-0.3, 1.6), (-2.0, 0.2), (-1.5, 1.5)];
    let mut joints = vec![
        Joint::revolute(Vec3::new(0.0, 0.4, 0.0), Vec3::Y),
        Joint::revolute(Vec3::ZERO, Vec3::Z),
        Joint::revolute(Vec3::new(lengths[0], 0.0, 0.0), Vec3::Z),
        Joint::revolute(Vec3::new(lengths[1], 0.0, 0.0), Vec3::Z),
    ];
    for (joint, (min, max)) in joints.iter_mut().zip(limits) {
        joint.limits = Some(AngleLimits::new(min, max));
    }
    // A quarter turn about the first bone: the same reach, a frame no fast path recognises, so
    // that the arm with and without fixed frames takes the same (general) path.
    joints[2] = joints[2].with_rest(Quat::from_rotation_x(FRAC_PI_2));
    Chain::new(joints, Vec3::new(lengths[2], 0.0, 0.0))
}

/// The same arm with fixed joints of identity rotation and no offset after every moving joint
/// and in front of the first: the same frames to the bit, as a URDF's fixed links give them.
fn with_fixed_frames(chain: &Chain) -> Chain {
    let mut joints = vec![Joint::fixed(Vec3::ZERO, Quat::IDENTITY)];
    for joint in &chain.joints {
        joints.push(*joint);
        joints.push(Joint::fixed(Vec3::ZERO, Quat::IDENTITY));
    }
    Chain::new(joints, chain.effector).with_root(chain.root)
}

/// The moving joints' angles.
fn moving_angles(chain: &Chain) -> Vec<f32> {
    (chain.joints.iter().filter(|j| !j.is_fixed()))
        .map(|j| j.angle)
        .collect()
}

#[test]
fn fixed_frames_leave_reach_and_base_as_they_are() {
    let plain = arm([0.5, 0.4, 0.3]);
    let fixed = with_fixed_frames(&plain);
    assert_eq!(fixed.reach(), plain.reach(), "reach with fixed frames");
    assert_eq!(fixed.inner_reach(), plain.inner_reach(), "inner reach");
    assert_eq!(fixed.base(), plain.base(), "base");
    assert_eq!(fixed.effector_position(), plain.effector_position());
}

#[test]
fn a_fixed_bend_is_one_rigid_link() {
    // Base yaw at 0.4 up, then a fixed quarter turn about Z after a 1 m bone, then a hinge 1 m
    // along the turned bone (straight up) and a 0.5 m effector: the link from the base to the
    // hinge is the diagonal, √2, not 2 m of bones.
    let chain = Chain::new(
        vec![
            Joint::revolute(Vec3::new(0.0, 0.4, 0.0), Vec3::Y),
            Joint::fixed(Vec3::new(1.0, 0.0, 0.0), Quat::from_rotation_z(FRAC_PI_2)),
            Joint::revolute(Vec3::new(1.0, 0.0, 0.0), Vec3::Z),
        ],
        Vec3::new(0.5, 0.0, 0.0),
    );
    // The link is longer than the rest, so it also leaves a hole round the base: √2 − 0.5.
    let (reach, inner) = (2f32.sqrt() + 0.5, 2f32.sqrt() - 0.5);
    assert!(
        (chain.reach() - reach).abs() < 1e-6,
        "reach {}",
        chain.reach()
    );
    assert!(
        (chain.inner_reach() - inner).abs() < 1e-6,
        "inner {}",
        chain.inner_reach()
    );
    // The farthest and nearest the effector gets from the base, sampled.
    let (mut farthest, mut nearest) = (0.0f32, f32::INFINITY);
    let mut probe = chain.clone();
    for i in 0..360 {
        probe.joints[2].angle = (i as f32).to_radians();
        let distance = probe.effector_position().distance(chain.base());
        farthest = farthest.max(distance);
        nearest = nearest.min(distance);
    }
    assert!(
        (farthest - reach).abs() < 1e-3,
        "sampled {farthest}, reach {reach}"
    );
    assert!(
        (nearest - inner).abs() < 1e-3,
        "sampled {nearest}, inner reach {inner}"
    );

    // A fixed joint in front of the first moving one moves the base, not the reach.
    let led = Chain::new(
        vec![
            Joint::fixed(Vec3::new(0.0, 0.7, 0.0), Quat::from_rotation_x(0.3)),
            Joint::revolute(Vec3::new(0.2, 0.0, 0.0), Vec3::Z),
        ],
        Vec3::new(0.6, 0.0, 0.0),
    );
    let base = Vec3::new(0.0, 0.7, 0.0) + Quat::from_rotation_x(0.3) * Vec3::new(0.2, 0.0, 0.0);
    assert!(led.base().distance(base) < 1e-6, "base {}", led.base());
    assert!((led.reach() - 0.6).abs() < 1e-6, "reach {}", led.reach());
}

#[test]
fn fixed_frames_do_not_move_the_restart_seeds() {
    // Targets all round the arm within its reach, many behind its limits, from one start: with
    // restarts, every solve must end where the same arm without fixed frames ends. (Out of
    // reach nothing restarts: the stretch toward the target is the answer.)
    let mut rng = Rng::new(0x5EED_F1ED);
    let plain = arm([0.5, 0.4, 0.3]);
    let mut restarted = 0;
    for method in [Method::DampedLeastSquares, Method::JacobianTranspose] {
        let settings = SolverSettings {
            method,
            max_iterations: 40,
            restarts: 3,
            ..SolverSettings::default()
        };
        let (mut a, mut b) = (Solver::new(settings), Solver::new(settings));
        for case in 0..200 {
            let target = Vec3::new(
                rng.range(-1.2, 1.2),
                rng.range(-0.5, 1.6),
                rng.range(-1.2, 1.2),
            );
            if target.distance(plain.base()) > plain.reach() {
                continue;
            }
            let mut one = plain.clone();
            let mut two = with_fixed_frames(&plain);
            let r1 = a.solve(&mut one, target).expect("valid arm");
            let r2 = b.solve(&mut two, target).expect("valid arm");
            assert_eq!(
                (r1.stop, r1.iterations),
                (r2.stop, r2.iterations),
                "{method:?} case {case}: the solves went different ways toward {target}"
            );
            assert_eq!(
                moving_angles(&one),
                moving_angles(&two),
                "{method:?} case {case}: different poses toward {target}"
            );
            // A solve that took more iterations than one attempt's budget restarted.
            restarted += u32::from(r1.iterations > settings.max_iterations);
        }
    }
    assert!(
        restarted > 20,
        "only {restarted} solves restarted: the test would not see seeds"
    );
}

#[test]
fn iteration_budget_means_the_error_was_still_falling() {
    // Jacobian transpose on a long reach with a small budget: it runs out on the way. Each
    // such report's error is below its start (the rule), and the next call, warm-started,
    // goes on from there (never ends worse).
    let mut rng = Rng::new(0x00B0_D6E7);
    let settings = SolverSettings {
        method: Method::JacobianTranspose,
        max_iterations: 6,
        restarts: 0,
        tolerance: 1e-5,
        ..SolverSettings::default()
    };
    let mut solver = Solver::new(settings);
    let mut budgets = 0;
    for case in 0..300 {
        let mut chain = arm([0.5, 0.4, 0.3]);
        for joint in &mut chain.joints {
            joint.limits = None;
        }
        let target = Vec3::new(
            rng.range(-1.0, 1.0),
            rng.range(-0.4, 1.4),
            rng.range(-1.0, 1.0),
        );
        let first = solver.solve(&mut chain, target).expect("valid arm");
        if first.stop != StopReason::IterationBudget {
            continue;
        }
        budgets += 1;
        assert!(
            first.error < first.initial_error,
            "case {case}: IterationBudget without progress: {first:?}"
        );
        let again = solver.solve(&mut chain, target).expect("valid arm");
        assert!(
            again.error <= first.error,
            "case {case}: the next call ended worse: {first:?} then {again:?}"
        );
    }
    assert!(budgets > 30, "only {budgets} solves ran out of budget");
}
