//! Ball joints: their three Jacobian columns against central finite differences of the
//! exponential-map update in `f64`, reaching with a shoulder ball and an elbow hinge, limits
//! held, bad balls refused, and balls on the skeleton path (pose goals, two effectors).

use jacobian_ik::glam::{DQuat, DVec3, Quat, Vec3};
use jacobian_ik::{
    Chain, Effector, Frame, Goal, IkError, Joint, JointKind, Skeleton, SkeletonSolver, Solver,
    SolverSettings, StopReason, swing_twist,
};

use crate::rng::Rng;

/// A chain of `n` joints with random axes, offsets, rest rotations and root, about one in three
/// a ball joint at a random rotation.
fn random_mixed_chain(rng: &mut Rng, n: usize) -> Chain {
    let joints = (0..n)
        .map(|_| {
            let offset = rng.direction() * rng.range(0.05, 1.0);
            let rest = Quat::from_axis_angle(rng.direction(), rng.angle());
            if rng.range(0.0, 1.0) < 0.35 {
                Joint::ball(offset, rng.direction())
                    .with_rest(rest)
                    .with_rotation(Quat::from_axis_angle(rng.direction(), rng.angle()))
            } else {
                Joint::revolute(offset, rng.direction())
                    .with_rest(rest)
                    .with_angle(rng.angle())
            }
        })
        .collect();
    Chain::new(joints, rng.direction() * rng.range(0.05, 1.0)).with_root(Frame::new(
        rng.direction() * rng.range(0.0, 3.0),
        Quat::from_axis_angle(rng.direction(), rng.angle()),
    ))
}

/// Forward kinematics in `f64` from the joint definitions, with joint `turned`'s rotation
/// followed by `exp(ω)` (a ball) or its angle moved by `ω.x` (a hinge).
fn effector_f64(chain: &Chain, turned: usize, omega: DVec3) -> DVec3 {
    let mut rotation = chain.root.rotation.as_dquat();
    let mut position = chain.root.translation.as_dvec3();
    for (i, joint) in chain.joints.iter().enumerate() {
        position += rotation * joint.offset.as_dvec3();
        let turn = match joint.kind {
            JointKind::Hinge => {
                let extra = if i == turned { omega.x } else { 0.0 };
                DQuat::from_axis_angle(
                    joint.axis.as_dvec3().normalize(),
                    f64::from(joint.angle) + extra,
                )
            }
            JointKind::Ball { rotation: q, .. } => {
                let q = q.as_dquat();
                if i == turned {
                    q * DQuat::from_scaled_axis(omega)
                } else {
                    q
                }
            }
        };
        rotation = rotation * joint.rest.as_dquat() * turn;
    }
    position + rotation * chain.effector.as_dvec3()
}

#[test]
fn ball_columns_match_central_differences_of_the_exponential_map() {
    let mut rng = Rng::new(31);
    let h = 1e-6;
    let mut balls = 0;
    for case in 0..300 {
        let n = 1 + (rng.next_u64() % 12) as usize;
        let chain = random_mixed_chain(&mut rng, n);
        let mut frames = vec![Frame::IDENTITY; n];
        let mut columns = vec![Vec3::ZERO; chain.dofs()];
        let effector = chain.joint_frames(&mut frames);
        chain.jacobian(&frames, effector, &mut columns);
        let fk_error =
            (effector.as_dvec3() - effector_f64(&chain, usize::MAX, DVec3::ZERO)).length();
        assert!(fk_error < 1e-4, "case {case}: FK off by {fk_error:e}");
        let scale = 1.0 + f64::from(chain.reach());
        let mut column = 0;
        for (i, joint) in chain.joints.iter().enumerate() {
            let axes: &[DVec3] = if joint.is_ball() {
                balls += 1;
                &[DVec3::X, DVec3::Y, DVec3::Z]
            } else {
                &[DVec3::X]
            };
            for &axis in axes {
                let numeric = (effector_f64(&chain, i, axis * h)
                    - effector_f64(&chain, i, -axis * h))
                    / (2.0 * h);
                let error = (columns[column].as_dvec3() - numeric).length();
                assert!(
                    error < 2e-5 * scale,
                    "case {case}, joint {i} ({:?}), column {column}: analytic {} vs numeric {numeric}",
                    joint.kind,
                    columns[column]
                );
                column += 1;
            }
        }
        assert_eq!(column, chain.dofs());
    }
    assert!(balls > 300, "only {balls} ball joints were checked");
}

/// A shoulder (ball, cone 1.7 rad round the bone, twist ±1) and an elbow (hinge, 0 to 2.6) on
/// bones of 0.3 and 0.28, the humanoid arm's proportions, the upper arm along +X.
fn shoulder_and_elbow() -> Chain {
    Chain::new(
        vec![
            Joint::ball(Vec3::ZERO, Vec3::X)
                .with_swing(1.7)
                .with_limits(-1.0, 1.0),
            Joint::revolute(Vec3::new(0.3, 0.0, 0.0), Vec3::Z).with_limits(0.0, 2.6),
        ],
        Vec3::new(0.28, 0.0, 0.0),
    )
}

#[test]
fn a_shoulder_ball_and_an_elbow_reach_targets_the_limits_allow() {
    // Targets drawn from poses inside the limits (random turns of up to 2.5 rad projected into
    // them, so many on the cone), so every one is reachable; the solves start from where the
    // last one ended (tracking) or from rest.
    let mut rng = Rng::new(5);
    let mut chain = shoulder_and_elbow();
    let mut solver = Solver::new(SolverSettings::default());
    let (mut converged, cases) = (0, 1000);
    for case in 0..cases {
        let mut posed = shoulder_and_elbow();
        let turn = Quat::from_axis_angle(rng.direction(), rng.range(0.0, 2.5));
        posed.joints[0] = posed.joints[0].with_rotation(posed.joints[0].admissible_rotation(turn));
        posed.joints[1].angle = rng.range(0.1, 2.5);
        let target = posed.effector_position();
        if case % 2 == 0 {
            chain = shoulder_and_elbow();
        }
        let report = solver.solve(&mut chain, target).expect("valid chain");
        assert!(report.error <= report.initial_error);
        let drawn = chain.effector_position().distance(target);
        assert!((drawn - report.error).abs() < 1e-5, "{report:?} vs {drawn}");
        let JointKind::Ball { rotation, .. } = chain.joints[0].kind else {
            unreachable!()
        };
        let (swing, twist) = swing_twist(rotation, Vec3::X);
        assert!(
            swing <= 1.7 + 1e-4 && twist.abs() <= 1.0 + 1e-4,
            "{swing} {twist}"
        );
        assert!((rotation.length() - 1.0).abs() < 1e-6);
        assert!((0.0..=2.6).contains(&chain.joints[1].angle));
        converged += usize::from(report.stop == StopReason::Converged);
    }
    // Measured 992 of 1000. The rest are targets that need the ball on its cone and at an end
    // of its twist range at once, behind the shoulder, where every restart stalls a few
    // millimetres to centimetres short in the corner of the two limits.
    assert!(
        converged * 100 >= cases * 99,
        "{converged} of {cases} converged"
    );
}

#[test]
fn a_ball_turns_only_as_far_as_its_cone() {
    // The target straight up needs the bone 90° off its rest direction; the cone allows 0.5.
    let mut chain = Chain::new(
        vec![Joint::ball(Vec3::ZERO, Vec3::X).with_swing(0.5)],
        Vec3::X,
    );
    let report = Solver::new(SolverSettings::default())
        .solve(&mut chain, Vec3::Y)
        .expect("valid chain");
    assert_ne!(report.stop, StopReason::Converged);
    let tip = chain.effector_position();
    let lean = tip.angle_between(Vec3::X);
    assert!(
        (lean - 0.5).abs() < 1e-3,
        "the bone leans {lean}, the cone is 0.5"
    );
    // It leans toward the target: the closest point the cone allows.
    assert!(tip.z.abs() < 1e-3 && tip.y > 0.0, "{tip}");
}

#[test]
fn bad_balls_are_refused_and_leave_the_chain_as_it_was() {
    let ball = |joint: Joint| Chain::new(vec![joint], Vec3::X);
    let mut solver = Solver::new(SolverSettings::default());
    let nan = Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0);
    let cases = [
        (
            ball(Joint::ball(Vec3::ZERO, Vec3::X).with_rotation(nan)),
            IkError::NonFiniteJoint { index: 0 },
        ),
        (
            ball(
                Joint::ball(Vec3::ZERO, Vec3::X).with_rotation(Quat::from_xyzw(0.0, 0.0, 0.0, 2.0)),
            ),
            IkError::InvalidRest { index: 0 },
        ),
        (
            ball(Joint::ball(Vec3::ZERO, Vec3::X).with_swing(4.0)),
            IkError::InvalidLimits { index: 0 },
        ),
    ];
    for (mut chain, expected) in cases {
        let before = chain.clone();
        assert_eq!(solver.solve(&mut chain, Vec3::Y), Err(expected));
        // (By its printout: a NaN is not equal to itself.)
        assert_eq!(
            format!("{chain:?}"),
            format!("{before:?}"),
            "a refused chain is not touched"
        );
    }
    // A ball that was valid and then broke is caught too, though its shape is known.
    let mut chain = ball(Joint::ball(Vec3::ZERO, Vec3::X));
    solver.solve(&mut chain, Vec3::Y).expect("valid");
    chain.joints[0] = chain.joints[0].with_rotation(nan);
    assert_eq!(
        solver.solve(&mut chain, Vec3::Y),
        Err(IkError::NonFiniteJoint { index: 0 })
    );
}

/// An arm of seven degrees of freedom: a ball shoulder, an elbow hinge and a ball wrist.
fn seven_dof_arm() -> Chain {
    Chain::new(
        vec![
            Joint::ball(Vec3::ZERO, Vec3::X).with_swing(2.0),
            Joint::revolute(Vec3::new(0.3, 0.0, 0.0), Vec3::Z).with_limits(0.0, 2.6),
            Joint::ball(Vec3::new(0.28, 0.0, 0.0), Vec3::X).with_swing(1.2),
        ],
        Vec3::new(0.08, 0.0, 0.0),
    )
}

#[test]
fn ball_joints_meet_pose_goals_through_the_skeleton_path() {
    // 6D goals from poses inside the limits; the chain solves them as a one-effector skeleton.
    let mut rng = Rng::new(14);
    let settings = SolverSettings::default()
        .with_tolerance(1e-4)
        .with_max_iterations(50)
        .with_restarts(8);
    let mut solver = Solver::new(settings);
    let (mut converged, cases) = (0, 300);
    for _ in 0..cases {
        let mut posed = seven_dof_arm();
        for joint in &mut posed.joints {
            if joint.is_ball() {
                let turn = Quat::from_axis_angle(rng.direction(), rng.range(0.0, 2.0));
                *joint = joint.with_rotation(joint.admissible_rotation(turn));
            } else {
                joint.angle = rng.range(0.2, 2.4);
            }
        }
        let aim = posed.effector_frame();
        let goal = Goal::pose(aim.translation, aim.rotation)
            .with_rotation_weight(0.5)
            .with_angle_tolerance(1e-3);
        let mut chain = seven_dof_arm();
        let report = solver.solve_pose(&mut chain, &goal).expect("valid");
        let drawn = chain.effector_frame();
        if report.converged() {
            assert!(drawn.translation.distance(aim.translation) <= 1e-4 + 1e-6);
            let turn = drawn.rotation.conjugate() * aim.rotation;
            let angle = 2.0 * Vec3::new(turn.x, turn.y, turn.z).length().asin();
            assert!(angle <= 1e-3 + 1e-5, "{angle}");
            converged += 1;
        }
        for joint in &chain.joints {
            if let JointKind::Ball { rotation, swing } = joint.kind {
                let (s, _) = swing_twist(rotation, joint.axis);
                assert!(s <= swing.unwrap() + 1e-4 && (rotation.length() - 1.0).abs() < 1e-5);
            }
        }
    }
    // Measured 295 of 300.
    assert!(
        converged * 100 >= cases * 95,
        "{converged} of {cases} pose goals met"
    );
}

#[test]
fn a_skeleton_with_a_ball_reaches_two_goals_at_once() {
    // A ball "spine" carrying two arms of a hinge each: both hands reach targets drawn from
    // poses of the same skeleton.
    let build = || {
        let mut body = Skeleton::default();
        let spine = body.add_joint(None, Joint::ball(Vec3::ZERO, Vec3::Y).with_swing(1.0));
        let left = body.add_joint(
            Some(spine),
            Joint::revolute(Vec3::new(-0.3, 0.5, 0.0), Vec3::Z),
        );
        let right = body.add_joint(
            Some(spine),
            Joint::revolute(Vec3::new(0.3, 0.5, 0.0), Vec3::Z),
        );
        body.effectors
            .push(Effector::new(left, Vec3::new(-0.4, 0.0, 0.0)));
        body.effectors
            .push(Effector::new(right, Vec3::new(0.4, 0.0, 0.0)));
        body
    };
    let mut rng = Rng::new(15);
    let mut solver = SkeletonSolver::new(SolverSettings::default().with_restarts(4));
    let (mut converged, cases) = (0, 300);
    for _ in 0..cases {
        let mut posed = build();
        let turn = Quat::from_axis_angle(rng.direction(), rng.range(0.0, 0.9));
        posed.joints[0] = posed.joints[0].with_rotation(turn);
        posed.joints[1].angle = rng.angle();
        posed.joints[2].angle = rng.angle();
        let aims = posed.effector_frames();
        let goals = [
            Goal::position(aims[0].translation),
            Goal::position(aims[1].translation),
        ];
        let mut body = build();
        let report = solver.solve(&mut body, &goals).expect("valid");
        let drawn = body.effector_frames();
        if report.converged() {
            for (d, g) in drawn.iter().zip(&goals) {
                assert!(d.translation.distance(g.position) <= 1e-4 + 1e-6);
            }
            converged += 1;
        }
    }
    // Measured 293 of 300.
    assert!(
        converged * 100 >= cases * 95,
        "{converged} of {cases} pairs of goals met"
    );
}
