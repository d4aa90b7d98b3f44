//! Published robot arms (the UR5's and the Panda's Denavit–Hartenberg tables and limits): their
//! forward kinematics against the DH matrices multiplied out in `f64`, 6D goals on one chain
//! with their own angle tolerance, fixed joints, restarts out of limit traps for pose goals,
//! the Panda's tool point on its last joint's axis (a near-zero Jacobian column), and the stop
//! rule for `IterationBudget`: a warm call after one continues to gain.

use jacobian_ik::glam::{DMat4, DQuat, DVec3, Quat, Vec3};
use jacobian_ik::{
    Chain, DhConvention, DhRow, Frame, Goal, Joint, Method, Solver, SolverSettings, StopReason,
};

use crate::rng::Rng;

/// Angles drawn uniformly within every joint's limits (fixed joints stay).
fn within_limits(chain: &Chain, rng: &mut Rng) -> Vec<f32> {
    chain
        .joints
        .iter()
        .map(|j| match j.limits {
            _ if j.is_fixed() => j.angle,
            Some(l) => rng.range(l.min, l.max),
            None => rng.angle(),
        })
        .collect()
}

/// The tool frame of `chain` at `angles`, from the DH matrices of `rows` in `f64`.
fn dh_oracle(convention: DhConvention, rows: &[DhRow], tool: Frame, angles: &[f32]) -> DMat4 {
    let rz = |t: f64| DMat4::from_rotation_z(t);
    let rx = |t: f64| DMat4::from_rotation_x(t);
    let tz = |d: f64| DMat4::from_translation(DVec3::new(0.0, 0.0, d));
    let tx = |a: f64| DMat4::from_translation(DVec3::new(a, 0.0, 0.0));
    let mut m = DMat4::IDENTITY;
    for (row, &angle) in rows.iter().zip(angles) {
        let theta = f64::from(angle) + f64::from(row.theta_offset);
        let (a, d, alpha) = (f64::from(row.a), f64::from(row.d), f64::from(row.alpha));
        m *= match convention {
            DhConvention::Standard => rz(theta) * tz(d) * tx(a) * rx(alpha),
            DhConvention::Modified => rx(alpha) * tx(a) * rz(theta) * tz(d),
        };
    }
    m * DMat4::from_rotation_translation(tool.rotation.as_dquat(), tool.translation.as_dvec3())
}

/// The angle between two rotations, from the vector part of the relative one (`acos` of a dot
/// product cannot resolve angles below ~1e-3 rad from `f32` quaternions).
fn angle_between(a: Quat, b: DQuat) -> f64 {
    let turn = a.as_dquat().inverse() * b;
    2.0 * DVec3::new(turn.x, turn.y, turn.z)
        .length()
        .atan2(turn.w.abs())
}

/// How far the chain's tool frame is from `goal`: distance and angle, in `f64`.
fn miss(chain: &Chain, goal: &Frame) -> (f64, f64) {
    let at = chain.effector_frame();
    (
        at.translation
            .as_dvec3()
            .distance(goal.translation.as_dvec3()),
        angle_between(at.rotation, goal.rotation.as_dquat()),
    )
}

#[test]
fn dh_tables_give_the_published_forward_kinematics() {
    use core::f32::consts::{FRAC_PI_2, FRAC_PI_4};
    // The rows as the makers publish them, multiplied out as 4×4 matrices.
    let ur5 = [
        DhRow::new(0.0, 0.089_159, FRAC_PI_2),
        DhRow::new(-0.425, 0.0, 0.0),
        DhRow::new(-0.392_25, 0.0, 0.0),
        DhRow::new(0.0, 0.109_15, FRAC_PI_2),
        DhRow::new(0.0, 0.094_65, -FRAC_PI_2),
        DhRow::new(0.0, 0.082_3, 0.0),
    ];
    let panda = [
        DhRow::new(0.0, 0.333, 0.0),
        DhRow::new(0.0, 0.0, -FRAC_PI_2),
        DhRow::new(0.0, 0.316, FRAC_PI_2),
        DhRow::new(0.0825, 0.0, FRAC_PI_2),
        DhRow::new(-0.0825, 0.384, -FRAC_PI_2),
        DhRow::new(0.0, 0.0, FRAC_PI_2),
        DhRow::new(0.088, 0.0, FRAC_PI_2),
    ];
    let hand = Frame::new(
        Vec3::new(0.0, 0.0, 0.2104),
        Quat::from_rotation_z(-FRAC_PI_4),
    );
    // Zero pose, by hand: the UR5's flange at (a₂ + a₃, −d₄ − d₆, d₁ − d₅); the Panda's hand
    // 0.088 out, pointing down from the flange at 0.333 + 0.316 + 0.384 − 0.107.
    let zero_ur5 = Chain::ur5().effector_position();
    assert!(
        zero_ur5.distance(Vec3::new(-0.817_25, -0.191_45, 0.089_159 - 0.094_65)) < 1e-6,
        "{zero_ur5}"
    );
    let zero_panda = Chain::panda().effector_position();
    assert!(
        zero_panda.distance(Vec3::new(0.088, 0.0, 0.926 - 0.1034)) < 1e-6,
        "{zero_panda}"
    );
    // A row with a joint-angle offset, for both conventions.
    let mut shifted = ur5;
    shifted[2].theta_offset = 0.7;
    let arms = [
        (
            DhConvention::Standard,
            &ur5[..],
            Frame::IDENTITY,
            Chain::ur5(),
        ),
        (DhConvention::Modified, &panda[..], hand, Chain::panda()),
        (
            DhConvention::Standard,
            &shifted[..],
            hand,
            Chain::from_dh(DhConvention::Standard, &shifted, hand),
        ),
        (
            DhConvention::Modified,
            &shifted[..],
            hand,
            Chain::from_dh(DhConvention::Modified, &shifted, hand),
        ),
    ];
    let mut rng = Rng::new(3);
    for (convention, rows, tool, mut chain) in arms {
        for _ in 0..200 {
            let angles: Vec<f32> = (0..rows.len()).map(|_| rng.angle() * 2.0).collect();
            chain.set_angles(&angles);
            let (_, rotation, translation) =
                dh_oracle(convention, rows, tool, &angles).to_scale_rotation_translation();
            let frame = chain.effector_frame();
            assert!(
                frame.translation.as_dvec3().distance(translation) < 2e-6,
                "{convention:?} {angles:?}: {} against {translation}",
                frame.translation
            );
            assert!(
                angle_between(frame.rotation, rotation) < 2e-6,
                "{convention:?} {angles:?}"
            );
        }
    }
}

#[test]
fn fixed_joints_are_rigid_offsets_that_never_turn() {
    // The UR5 with every bone split: a fixed joint carrying the bone and its twist, then the
    // revolute joint at the end of it. Same tool frame at every pose; solves reach the same
    // goals; the fixed joints never turn.
    let ur5 = Chain::ur5();
    let mut joints = Vec::new();
    for joint in &ur5.joints {
        joints.push(Joint::fixed(joint.offset, joint.rest));
        joints.push(Joint {
            offset: Vec3::ZERO,
            rest: Quat::IDENTITY,
            ..*joint
        });
    }
    let mut split = Chain::new(joints, ur5.effector).with_effector_rotation(ur5.effector_rotation);
    let mut rng = Rng::new(12);
    let mut solver = Solver::new(
        SolverSettings::default()
            .with_tolerance(1e-5)
            .with_max_iterations(50)
            .with_restarts(16),
    );
    let mut whole = ur5.clone();
    let mut converged = 0;
    for case in 0..100 {
        let angles = within_limits(&ur5, &mut rng);
        whole.set_angles(&angles);
        let doubled: Vec<f32> = angles.iter().flat_map(|&a| [0.0, a]).collect();
        split.set_angles(&doubled);
        let (a, b) = (whole.effector_frame(), split.effector_frame());
        let gap = a.translation.distance(b.translation);
        assert!(gap < 1e-6, "case {case}: {gap}");
        assert!(
            angle_between(a.rotation, b.rotation.as_dquat()) < 1e-5,
            "case {case}"
        );

        let start: Vec<f32> = within_limits(&ur5, &mut rng)
            .iter()
            .flat_map(|&a| [0.0, a])
            .collect();
        split.set_angles(&start);
        let goal = Goal::pose(a.translation, a.rotation).with_angle_tolerance(1e-4);
        let report = solver.solve_pose(&mut split, &goal).expect("valid");
        let (distance, angle) = miss(&split, &a);
        if report.converged() {
            converged += 1;
            assert!(
                distance <= 1e-5 * 1.001 && angle <= 1e-4 * 1.001,
                "case {case}: {report:?}, {distance} {angle}"
            );
        }
        for (i, joint) in split.joints.iter().enumerate().step_by(2) {
            assert_eq!(joint.angle, 0.0, "case {case}: fixed joint {i} turned");
        }
    }
    assert!(converged >= 98, "{converged} of 100 converged");
}

#[test]
fn the_angle_tolerance_holds_whatever_the_rotation_weight() {
    // A light rotation weight makes orientation count for little in the task, but a goal with
    // its own angle tolerance is met only within it; without one, within tolerance / weight.
    let panda = Chain::panda();
    let mut rng = Rng::new(8);
    let tolerance = 1e-4;
    let mut solver = Solver::new(
        SolverSettings::default()
            .with_tolerance(tolerance)
            .with_max_iterations(50)
            .with_restarts(16),
    );
    let (mut own, mut derived) = (0, 0);
    for case in 0..100 {
        let mut posed = panda.clone();
        posed.set_angles(&within_limits(&panda, &mut rng));
        let aim = posed.effector_frame();
        let start = within_limits(&panda, &mut rng);
        for angle_tolerance in [Some(1e-4), None] {
            let mut chain = panda.clone();
            chain.set_angles(&start);
            let mut goal = Goal::pose(aim.translation, aim.rotation).with_rotation_weight(0.01);
            goal.angle_tolerance = angle_tolerance;
            let report = solver.solve_pose(&mut chain, &goal).expect("valid");
            let (distance, angle) = miss(&chain, &aim);
            if !report.converged() {
                continue;
            }
            assert!(distance <= f64::from(tolerance) * 1.001, "case {case}");
            assert!(
                (f64::from(report.rotation_error) - angle).abs() < 1e-5,
                "case {case}: the report's angle {} against {angle}",
                report.rotation_error
            );
            match angle_tolerance {
                Some(limit) => {
                    assert!(angle <= f64::from(limit) * 1.001, "case {case}: {angle}");
                    own += 1;
                }
                None => {
                    assert!(angle <= f64::from(tolerance / 0.01) * 1.001, "case {case}");
                    derived += 1;
                }
            }
        }
    }
    assert!(
        own >= 95 && derived >= 95,
        "{own} and {derived} of 100 converged"
    );
}

/// Reachable 6D goals on an arm from random starts within the limits: how many the pose is
/// within tolerance of (checked on the pose), and that no report claims more.
fn pose_goals_reached(chain: &Chain, settings: SolverSettings, cases: usize, seed: u64) -> usize {
    let mut rng = Rng::new(seed);
    let mut solver = Solver::new(settings);
    let mut reached = 0;
    for case in 0..cases {
        let mut posed = chain.clone();
        posed.set_angles(&within_limits(chain, &mut rng));
        let aim = posed.effector_frame();
        let mut arm = chain.clone();
        arm.set_angles(&within_limits(chain, &mut rng));
        let goal = Goal::pose(aim.translation, aim.rotation)
            .with_rotation_weight(chain.reach())
            .with_angle_tolerance(1e-4);
        let report = solver.solve_pose(&mut arm, &goal).expect("valid");
        let (distance, angle) = miss(&arm, &aim);
        let met = distance <= f64::from(settings.tolerance) && angle <= 1e-4;
        let nearly = distance <= f64::from(settings.tolerance) * 1.001 && angle <= 1e-4 * 1.001;
        assert!(
            !report.converged() || nearly,
            "case {case}: {report:?}, {distance} {angle}"
        );
        for (i, joint) in arm.joints.iter().enumerate() {
            let l = joint.limits.expect("limited arm");
            assert!(l.contains(joint.angle), "case {case}: joint {i}");
        }
        reached += usize::from(met);
    }
    reached
}

#[test]
fn restarts_reach_pose_goals_on_real_arms() {
    // Random 6D goals within reach of the UR5 and the Panda. Without restarts about half of
    // the solves end in a limit trap or a slow basin (measured: 114 and 100 of 200 reached);
    // 16 restarts of 50 iterations reach all (200 and 200).
    for (name, chain) in [("UR5", Chain::ur5()), ("Panda", Chain::panda())] {
        let settings = SolverSettings::default().with_tolerance(1e-4 * chain.reach());
        let without = pose_goals_reached(&chain, settings.with_restarts(0), 200, 21);
        let with = pose_goals_reached(
            &chain,
            settings.with_max_iterations(50).with_restarts(16),
            200,
            21,
        );
        println!("{name}: {without} of 200 6D goals reached without restarts, {with} with 16");
        assert!(
            with >= 196 && with > without + 20,
            "{name}: {without} of 200 without restarts, {with} with"
        );
    }
}

#[test]
fn a_tool_point_on_the_last_axis_leaves_every_method_working() {
    // The Panda's tool point lies on joint 7's axis: its position column is rounding noise,
    // which column normalization must not blow up. Position goals, every method.
    let panda = Chain::panda();
    let mut frames = vec![Frame::IDENTITY; 7];
    let mut columns = vec![Vec3::ZERO; 7];
    let mut rng = Rng::new(4);
    let mut posed = panda.clone();
    posed.set_angles(&within_limits(&panda, &mut rng));
    let tip = posed.joint_frames(&mut frames);
    posed.jacobian(&frames, tip, &mut columns);
    assert!(columns[6].length() < 1e-6, "{:?}", columns[6]);
    let tolerance = 1e-4 * panda.reach();
    for method in Method::ALL {
        let settings = SolverSettings {
            method,
            ..SolverSettings::default()
        }
        .with_tolerance(tolerance);
        let mut solver = Solver::new(settings);
        let mut reached = 0;
        for _ in 0..200 {
            posed.set_angles(&within_limits(&panda, &mut rng));
            let target = posed.effector_position();
            let mut arm = panda.clone();
            arm.set_angles(&within_limits(&panda, &mut rng));
            let report = solver.solve(&mut arm, target).expect("valid");
            reached += usize::from(arm.effector_position().distance(target) <= tolerance);
            assert!(
                !report.converged()
                    || arm.effector_position().distance(target) <= tolerance * 1.001
            );
        }
        let least = if method == Method::JacobianTranspose {
            140
        } else {
            194
        };
        assert!(reached >= least, "{method:?}: {reached} of 200");
    }
}

/// An arm for the stop-rule property: the UR5, the Panda, or a random chain with limits.
fn arm(kind: u8, rng: &mut Rng) -> Chain {
    match kind {
        0 => Chain::ur5(),
        1 => Chain::panda(),
        _ => {
            let n = 3 + (rng.next_u64() % 5) as usize;
            let joints = (0..n)
                .map(|i| {
                    let offset = if i == 0 {
                        Vec3::ZERO
                    } else {
                        rng.direction() * rng.range(0.2, 1.0)
                    };
                    let joint = Joint::revolute(offset, rng.direction());
                    if rng.next_u64().is_multiple_of(2) {
                        let (a, b) = (rng.range(-2.5, -0.2), rng.range(0.2, 2.5));
                        joint.with_limits(a, b)
                    } else {
                        joint
                    }
                })
                .collect();
            Chain::new(joints, rng.direction() * 0.5)
        }
    }
}

#[test]
fn iteration_budget_means_a_warm_call_gains() {
    // `IterationBudget` says that calling again continues: a warm re-solve with the same
    // settings ends nearer the goal. Real arms and random chains, with and without limits,
    // position and 6D goals, every method, budgets of 3 to 40 iterations, 0 to 3 restarts.
    // The rule extrapolates the recent fall of the error, so an attempt that ends on the last
    // approach to a local minimum can still be called `IterationBudget`: measured, 4 of 942
    // (0.4 %).
    let mut rng = Rng::new(1);
    let (mut claimed, mut gained) = (0, 0);
    for case in 0..7_000 {
        let mut chain = arm((case % 3) as u8, &mut rng);
        let mut posed = chain.clone();
        posed.set_angles(&within_limits(&chain, &mut rng));
        let aim = posed.effector_frame();
        chain.set_angles(&within_limits(&chain, &mut rng));
        let goal = if rng.next_u64().is_multiple_of(2) {
            Goal::pose(aim.translation, aim.rotation).with_rotation_weight(chain.reach())
        } else {
            Goal::position(aim.translation)
        };
        let settings = SolverSettings {
            method: Method::ALL[(rng.next_u64() % 5) as usize],
            ..SolverSettings::default()
        }
        .with_tolerance(1e-4 * chain.reach())
        .with_max_iterations(3 + (rng.next_u64() % 38) as u32)
        .with_restarts((rng.next_u64() % 4) as u32);
        let mut solver = Solver::new(settings);
        let first = solver.solve_pose(&mut chain, &goal).expect("valid");
        if first.stop != StopReason::IterationBudget {
            continue;
        }
        claimed += 1;
        let again = solver.solve_pose(&mut chain, &goal).expect("valid");
        gained += usize::from(again.converged() || again.error < first.error);
    }
    assert!(claimed >= 500, "only {claimed} budget stops");
    assert!(
        gained * 100 >= claimed * 99,
        "{gained} of {claimed} warm calls after IterationBudget gained"
    );
}
