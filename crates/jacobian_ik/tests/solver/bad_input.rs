//! Bad input is an error value and leaves the pose as it was; degenerate chains are handled.

use jacobian_ik::glam::{Quat, Vec3};
use jacobian_ik::{
    AngleLimits, Chain, Frame, IkError, Joint, Method, Solver, SolverSettings, StopReason,
};

fn posed_arm() -> Chain {
    let mut arm = Chain::arm([1.0, 0.8, 0.6]);
    arm.set_angles(&[0.3, 0.4, -0.5, 0.6]);
    arm
}

fn assert_rejected(mut chain: Chain, target: Vec3, settings: SolverSettings, expected: IkError) {
    let angles = |c: &Chain| {
        c.joints
            .iter()
            .map(|j| j.angle.to_bits())
            .collect::<Vec<_>>()
    };
    let before = angles(&chain);
    let result = Solver::new(settings).solve(&mut chain, target);
    assert_eq!(result, Err(expected), "target {target}");
    assert_eq!(
        angles(&chain),
        before,
        "a rejected solve must not touch the angles"
    );
}

#[test]
fn non_finite_targets_are_rejected() {
    for target in [
        Vec3::new(f32::NAN, 0.0, 0.0),
        Vec3::new(0.0, f32::INFINITY, 0.0),
        Vec3::new(0.0, 0.0, f32::NEG_INFINITY),
        Vec3::new(2e15, 0.0, 0.0),
    ] {
        assert_rejected(
            posed_arm(),
            target,
            SolverSettings::default(),
            IkError::NonFiniteTarget,
        );
    }
}

#[test]
fn non_finite_chains_are_rejected() {
    let target = Vec3::new(1.0, 1.0, 0.0);
    let settings = SolverSettings::default();

    let mut chain = posed_arm();
    chain.root.translation.y = f32::NAN;
    assert_rejected(chain, target, settings, IkError::NonFiniteRoot);

    let mut chain = posed_arm();
    chain.root.rotation = Quat::from_xyzw(f32::INFINITY, 0.0, 0.0, 1.0);
    assert_rejected(chain, target, settings, IkError::NonFiniteRoot);

    let mut chain = posed_arm();
    chain.joints[2].angle = f32::NAN;
    assert_rejected(
        chain,
        target,
        settings,
        IkError::NonFiniteJoint { index: 2 },
    );

    let mut chain = posed_arm();
    chain.joints[3].offset.x = f32::INFINITY;
    assert_rejected(
        chain,
        target,
        settings,
        IkError::NonFiniteJoint { index: 3 },
    );

    let mut chain = posed_arm();
    chain.effector.z = f32::NAN;
    assert_rejected(
        chain,
        target,
        settings,
        IkError::NonFiniteJoint { index: 3 },
    );

    // Found by the `solver` fuzz target: a finite but non-unit rest rotation overflowed
    // forward kinematics into NaN.
    let mut chain = posed_arm();
    chain.joints[0].rest = Quat::from_xyzw(0.0, 0.0, -1.7e38, 2.0);
    assert_rejected(chain, target, settings, IkError::InvalidRest { index: 0 });

    let mut chain = posed_arm();
    chain.root.rotation = Quat::from_xyzw(0.0, 0.0, 0.0, 2.0);
    assert_rejected(chain, target, settings, IkError::NonFiniteRoot);

    let mut chain = posed_arm();
    chain.joints[1].axis = Vec3::ZERO;
    assert_rejected(chain, target, settings, IkError::InvalidAxis { index: 1 });

    let mut chain = posed_arm();
    chain.joints[0].limits = Some(AngleLimits::new(0.5, -0.5));
    assert_rejected(chain, target, settings, IkError::InvalidLimits { index: 0 });

    assert_rejected(
        Chain::new(vec![], Vec3::X),
        target,
        settings,
        IkError::EmptyChain,
    );
}

#[test]
fn bad_settings_are_rejected() {
    for settings in [
        SolverSettings::damped_least_squares(-0.1),
        SolverSettings::damped_least_squares(f32::NAN),
        SolverSettings::default().with_tolerance(f32::NAN),
        SolverSettings {
            max_angle_step: 0.0,
            ..SolverSettings::default()
        },
    ] {
        assert_rejected(posed_arm(), Vec3::Y, settings, IkError::InvalidSettings);
    }
}

#[test]
fn errors_explain_themselves() {
    let message = IkError::NonFiniteTarget.to_string();
    assert!(
        message.contains("NaN") && message.contains("unchanged"),
        "{message}"
    );
    assert!(
        IkError::EmptyChain
            .to_string()
            .contains("add at least one joint")
    );
}

#[test]
fn target_at_the_effector_is_converged_without_iterating() {
    let mut arm = posed_arm();
    let before = arm.clone();
    let target = arm.effector_position();
    let report = Solver::default()
        .solve(&mut arm, target)
        .expect("finite input");
    assert_eq!(report.stop, StopReason::Converged);
    assert_eq!(report.iterations, 0);
    assert_eq!(arm, before);
}

#[test]
fn zero_length_chain_stays_put() {
    // Every bone has zero length: the effector is pinned to the base, whatever the angles.
    let mut chain = Chain::new(
        vec![
            Joint::revolute(Vec3::ZERO, Vec3::Y),
            Joint::revolute(Vec3::ZERO, Vec3::Z),
        ],
        Vec3::ZERO,
    )
    .with_root(Frame::from_translation(Vec3::new(1.0, 2.0, 3.0)));
    for method in [Method::DampedLeastSquares, Method::JacobianTranspose] {
        let settings = SolverSettings {
            method,
            damping: 0.0,
            ..SolverSettings::default()
        };
        let report = Solver::new(settings)
            .solve(&mut chain, Vec3::ZERO)
            .expect("finite input");
        assert_eq!(report.stop, StopReason::Unreachable, "{report:?}");
        assert!((report.error - Vec3::new(1.0, 2.0, 3.0).length()).abs() < 1e-5);
        assert!(chain.joints.iter().all(|j| j.angle.is_finite()));
    }
}

#[test]
fn zero_length_bone_in_the_middle_is_fine() {
    let mut chain = Chain::new(
        vec![
            Joint::revolute(Vec3::ZERO, Vec3::Z),
            Joint::revolute(Vec3::X, Vec3::Y),
            Joint::revolute(Vec3::ZERO, Vec3::Z), // on the same pivot as its parent
            Joint::revolute(Vec3::X, Vec3::Z),
        ],
        Vec3::X,
    );
    let target = Vec3::new(1.5, 1.0, 0.5);
    let report = Solver::default()
        .solve(&mut chain, target)
        .expect("finite input");
    assert!(report.converged(), "{report:?}");
}

#[test]
fn undamped_dls_at_a_singular_pose_stays_finite_and_converges() {
    // λ = 0 on the stretched arm, target on its own axis (inside reach) and beyond it.
    for target in [Vec3::X * 1.2, Vec3::X * 2.4, Vec3::X * 3.0, Vec3::Y * 2.4] {
        let mut arm = Chain::arm([1.0, 0.8, 0.6]);
        let settings = SolverSettings::damped_least_squares(0.0).with_max_iterations(200);
        let report = Solver::new(settings)
            .solve(&mut arm, target)
            .expect("finite input");
        assert!(
            matches!(report.stop, StopReason::Converged | StopReason::Unreachable),
            "{target}: {report:?}"
        );
        assert!(report.error.is_finite() && arm.effector_position().is_finite());
    }
}

#[test]
fn limits_are_respected() {
    // The elbow may bend only between 0 and 0.5 rad: the target needs more, so the solver stops
    // at the limit and reports how close it got.
    let mut arm = Chain::arm([1.0, 0.8, 0.6]);
    for joint in &mut arm.joints[1..] {
        joint.limits = Some(AngleLimits::new(0.0, 0.5));
    }
    let target = Vec3::new(0.3, 0.2, 0.0);
    let report = Solver::default()
        .solve(&mut arm, target)
        .expect("finite input");
    for (i, joint) in arm.joints.iter().enumerate() {
        assert!(
            joint.limits.is_none_or(|l| l.contains(joint.angle)),
            "joint {i} at {} outside {:?}",
            joint.angle,
            joint.limits
        );
    }
    assert!(
        !report.converged(),
        "the target needs more bend than allowed: {report:?}"
    );
    assert!(report.error < report.initial_error);
}

#[test]
fn a_solver_that_solved_a_chain_still_checks_it_after_every_change() {
    // The solver keeps the last chain's validated shape; any change of structure must be
    // validated again, and a NaN angle is caught whatever the shape.
    let mut solver = Solver::new(SolverSettings::default());
    let target = Vec3::new(1.0, 1.0, 0.5);
    type Breakage = (fn(&mut Chain), IkError);
    let breakages: [Breakage; 6] = [
        (
            |c| c.joints[1].axis = Vec3::ZERO,
            IkError::InvalidAxis { index: 1 },
        ),
        (
            |c| c.joints[2].rest = Quat::from_xyzw(0.0, 0.0, 0.0, 3.0),
            IkError::InvalidRest { index: 2 },
        ),
        (
            |c| c.joints[3].limits = Some(AngleLimits::new(1.0, -1.0)),
            IkError::InvalidLimits { index: 3 },
        ),
        (
            |c| c.joints[0].weight = -1.0,
            IkError::InvalidWeight { index: 0 },
        ),
        (
            |c| c.joints[2].angle = f32::NAN,
            IkError::NonFiniteJoint { index: 2 },
        ),
        (
            |c| c.effector = Vec3::INFINITY,
            IkError::NonFiniteJoint { index: 3 },
        ),
    ];
    for (break_it, expected) in breakages {
        let mut arm = posed_arm();
        assert!(solver.solve(&mut arm, target).unwrap().converged());
        let mut broken = arm.clone();
        break_it(&mut broken);
        let before = broken.clone();
        assert_eq!(solver.solve(&mut broken, target), Err(expected));
        assert_eq!(format!("{broken:?}"), format!("{before:?}"));
        // And the good chain solves again with the same solver.
        assert!(solver.solve(&mut arm, target).unwrap().converged());
    }
}

#[test]
fn a_solver_taking_turns_among_shapes_solves_each_as_a_fresh_solver_would() {
    // The solver keeps a few validated shapes besides the last one. Taking turns among chains
    // (arms of three sizes and a random chain, which it can keep all of; then three random
    // chains more, which it cannot; a broken one), by single solves and in batches, every
    // result must be a fresh solver's, to the bit, and the broken chain an error every time.
    let mut rng = crate::rng::Rng::new(41);
    let mut chains: Vec<Chain> = [1.0, 0.9, 1.15]
        .iter()
        .map(|s| Chain::arm([1.0 * s, 0.8 * s, 0.6 * s]))
        .collect();
    chains.push(crate::finite_differences::random_chain(&mut rng, 3));
    let mut broken = posed_arm();
    broken.joints[1].axis = Vec3::ZERO;
    chains.push(broken);
    let settings = SolverSettings::damped_least_squares(0.1);
    let mut solver = Solver::new(settings);
    let fresh = |chain: &Chain, target: Vec3| {
        let mut chain = chain.clone();
        let report = Solver::new(settings).solve(&mut chain, target);
        (chain, report)
    };
    for round in 0..12 {
        if round == 6 {
            let more = (0..3).map(|i| crate::finite_differences::random_chain(&mut rng, 4 + i));
            chains.splice(0..0, more);
        }
        let targets: Vec<Vec3> = chains
            .iter()
            .map(|_| rng.direction() * rng.range(0.2, 2.2))
            .collect();
        let expected: Vec<_> = chains
            .iter()
            .zip(&targets)
            .map(|(chain, &target)| fresh(chain, target))
            .collect();
        let mut reports = vec![None; chains.len()];
        if round % 2 == 0 {
            for (k, (chain, &target)) in chains.iter_mut().zip(&targets).enumerate() {
                reports[k] = Some(solver.solve(chain, target));
            }
        } else {
            solver.solve_many(
                chains.iter_mut().zip(targets.iter().copied()),
                |k, report| {
                    reports[k] = Some(report);
                },
            );
        }
        for (k, ((chain, report), (want_chain, want_report))) in
            chains.iter().zip(&reports).zip(&expected).enumerate()
        {
            assert_eq!(
                report.as_ref(),
                Some(want_report),
                "round {round}, chain {k}"
            );
            assert_eq!(
                format!("{chain:?}"),
                format!("{want_chain:?}"),
                "round {round}, chain {k}"
            );
        }
        assert_eq!(
            reports.last(),
            Some(&Some(Err(IkError::InvalidAxis { index: 1 })))
        );
    }
}
