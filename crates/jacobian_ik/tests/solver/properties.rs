//! Property tests: for arbitrary finite chains (1–64 joints, hinges and ball joints), angles,
//! targets and settings, and every method, nothing non-finite ever leaves the solver, limits
//! hold (a ball's swing cone and twist range too, its rotation unit), and the pose never gets
//! worse than it started. `PROPTEST_CASES` sets the number of cases (512 by default; a release
//! run of 10⁶ is recorded in RELIABILITY.md).

use jacobian_ik::glam::{Quat, Vec3};
use jacobian_ik::{
    Chain, Frame, Joint, JointKind, Method, SolveReport, Solver, SolverSettings, StopReason,
    swing_twist, wrap_angle,
};
use proptest::prelude::*;

fn vec3(range: f32) -> impl Strategy<Value = Vec3> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn rotation() -> impl Strategy<Value = Quat> {
    (vec3(1.0), -10.0f32..10.0).prop_map(|(axis, angle)| {
        Quat::from_axis_angle(axis.try_normalize().unwrap_or(Vec3::Y), angle)
    })
}

fn joint() -> impl Strategy<Value = Joint> {
    (
        prop_oneof![Just(Vec3::ZERO), vec3(2.0)],
        vec3(1.0),
        rotation(),
        -10.0f32..10.0,
        proptest::option::of((-3.0f32..3.0, 0.0f32..3.0)),
        prop_oneof![4 => Just(1.0f32), 1 => Just(0.0f32), 2 => 0.0f32..3.0],
        // One joint in five is a ball, with a swing cone or not, started anywhere.
        prop_oneof![
            4 => Just(None),
            1 => (proptest::option::of(0.0f32..3.1), rotation()).prop_map(Some),
        ],
    )
        .prop_map(|(offset, axis, rest, angle, limits, weight, ball)| {
            let axis = axis.try_normalize().unwrap_or(Vec3::X);
            let mut joint = match ball {
                Some((swing, turn)) => {
                    let joint = Joint::ball(offset, axis).with_rotation(turn);
                    match swing {
                        Some(swing) => joint.with_swing(swing),
                        None => joint,
                    }
                }
                _ => Joint::revolute(offset, axis).with_angle(angle),
            }
            .with_rest(rest)
            .with_weight(weight);
            if let Some((min, width)) = limits {
                joint = joint.with_limits(min, min + width);
                joint.angle = joint.admissible_angle(joint.angle);
            }
            let inside = joint.admissible_rotation(joint.turn());
            joint.with_rotation(inside)
        })
}

/// Whether a ball's rotation is a unit quaternion inside its swing cone and twist range (to
/// rounding); a hinge's angle inside its limits.
fn within_limits(joint: &Joint) -> bool {
    match joint.kind {
        JointKind::Hinge => joint.limits.is_none_or(|l| l.contains(joint.angle)),
        JointKind::Ball { rotation, swing } => {
            let (s, t) = swing_twist(rotation, joint.axis);
            (rotation.length() - 1.0).abs() < 1e-5
                && swing.is_none_or(|cone| s <= cone + 1e-3)
                && joint
                    .limits
                    .is_none_or(|l| (l.min - 1e-3..=l.max + 1e-3).contains(&t))
        }
    }
}

/// Chains of 1 to 64 joints.
fn chain() -> impl Strategy<Value = Chain> {
    (
        prop::collection::vec(joint(), 1..=64),
        prop_oneof![Just(Vec3::ZERO), vec3(2.0)],
        vec3(10.0),
        rotation(),
    )
        .prop_map(|(joints, effector, root, rotation)| {
            Chain::new(joints, effector).with_root(Frame::new(root, rotation))
        })
}

/// Where the target is, relative to the chain it is for.
#[derive(Clone, Debug)]
enum Target {
    /// Anywhere in a box, at this scale (up to 1e14: huge but accepted).
    Free(Vec3),
    /// On the rotation axis of joint `index % n`, `t` along it from its pivot: that joint
    /// cannot move the effector toward it.
    OnAxis { index: usize, t: f32 },
    /// Beyond the reach sphere by this factor (> 1), in this direction from the base.
    Unreachable { direction: Vec3, factor: f32 },
    /// Exactly where the effector already is.
    AtEffector,
    /// A hair away from the effector.
    NearEffector(Vec3),
}

fn target() -> impl Strategy<Value = Target> {
    prop_oneof![
        vec3(5.0).prop_map(Target::Free),
        vec3(1e6).prop_map(Target::Free),
        vec3(1e14).prop_map(Target::Free),
        Just(Target::Free(Vec3::ZERO)),
        (any::<usize>(), -3.0f32..3.0).prop_map(|(index, t)| Target::OnAxis { index, t }),
        (vec3(1.0), 1.0f32..100.0)
            .prop_map(|(direction, factor)| Target::Unreachable { direction, factor }),
        Just(Target::AtEffector),
        (vec3(1.0), 1e-7f32..1e-3).prop_map(|(v, s)| Target::NearEffector(v * s)),
    ]
}

impl Target {
    fn resolve(&self, chain: &Chain) -> Vec3 {
        match *self {
            Target::Free(p) => p,
            Target::OnAxis { index, t } => {
                let mut frames = vec![Frame::IDENTITY; chain.len()];
                chain.joint_frames(&mut frames);
                let i = index % chain.len();
                let frame = frames[i];
                frame.translation + frame.rotation * chain.joints[i].axis * t
            }
            Target::Unreachable { direction, factor } => {
                let direction = direction.try_normalize().unwrap_or(Vec3::X);
                chain.base() + direction * chain.reach().max(1e-3) * factor
            }
            Target::AtEffector => chain.effector_position(),
            Target::NearEffector(offset) => chain.effector_position() + offset,
        }
    }
}

fn settings() -> impl Strategy<Value = SolverSettings> {
    (
        prop::sample::select(Method::ALL.to_vec()),
        prop_oneof![Just(0.0f32), 0.0f32..2.0],
        1u32..60,
        prop_oneof![Just(0.0f32), 1e-6f32..0.1],
        prop_oneof![Just(f32::INFINITY), 0.01f32..5.0],
        0.01f32..3.0,
        0u32..4,
    )
        .prop_map(
            |(
                method,
                damping,
                max_iterations,
                tolerance,
                max_error_step,
                max_angle_step,
                restarts,
            )| {
                SolverSettings {
                    method,
                    damping,
                    max_iterations,
                    tolerance,
                    max_error_step,
                    max_angle_step,
                    singular_threshold: 0.25,
                    restarts,
                }
            },
        )
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(512)
}

/// Checks one solve's outcome: finite, within limits, never worse than the start, and a report
/// (error and effector) that matches the pose.
fn check(
    chain: &Chain,
    target: Vec3,
    settings: &SolverSettings,
    report: &SolveReport,
) -> Result<(), TestCaseError> {
    prop_assert!(
        report.error.is_finite() && report.initial_error.is_finite(),
        "{report:?}"
    );
    // The documented bound: the solver keeps the best pose it saw, so the final error never
    // exceeds the initial one (the clamp is zero).
    prop_assert!(report.error <= report.initial_error, "{report:?}");
    // Each restart (a chain held at a limit short of the target) has a budget of its own.
    prop_assert!(report.iterations <= (1 + settings.restarts) * settings.max_iterations);
    for (i, joint) in chain.joints.iter().enumerate() {
        prop_assert!(joint.angle.is_finite(), "joint {i} angle {}", joint.angle);
        prop_assert!(
            within_limits(joint),
            "joint {i} at {} / {:?} outside {:?}",
            joint.angle,
            joint.kind,
            joint.limits
        );
    }
    let effector = chain.effector_position();
    prop_assert!(effector.is_finite());
    let distance = effector.distance(target);
    prop_assert!(
        (distance - report.error).abs() <= 1e-4 * (1.0 + distance),
        "report {} but the pose is {distance} away",
        report.error
    );
    // The reported effector is the pose's (to rounding of the chain's size and position).
    let scale = 1.0 + effector.abs().max_element() + chain.reach();
    prop_assert!(
        report.effector.distance(effector) <= 1e-4 * scale,
        "reported effector {} but the pose has it at {effector}",
        report.effector
    );
    if report.stop == StopReason::Converged {
        prop_assert!(report.error <= settings.tolerance);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    /// Every method, on chains of 1–64 joints with random axes, offsets (zero-length bones
    /// included), rest rotations, angles, limits and weights (frozen joints stay put), towards free, huge, on-axis, unreachable
    /// and at-the-effector targets. A second, warm solve from the result is never worse.
    #[test]
    fn solver_output_is_finite_within_limits_and_never_worse(
        mut chain in chain(),
        target in target(),
        settings in settings(),
    ) {
        let target = target.resolve(&chain);
        prop_assume!(target.is_finite());
        let start: Vec<Joint> = chain.joints.clone();
        let mut solver = Solver::new(settings);
        let first = solver.solve(&mut chain, target).expect("finite input");
        check(&chain, target, &settings, &first)?;
        for (joint, start) in chain.joints.iter().zip(start) {
            if joint.weight == 0.0 {
                // Frozen: the same rotation (an unlimited angle may come back wrapped).
                prop_assert!(
                    (wrap_angle(joint.angle) - wrap_angle(start.angle)).abs() < 1e-5
                        && joint.kind == start.kind,
                    "a frozen joint moved from {start:?} to {joint:?}"
                );
            }
        }
        let again = solver.solve(&mut chain, target).expect("finite input");
        check(&chain, target, &settings, &again)?;
        prop_assert!(
            (again.initial_error - first.error).abs() <= 1e-4 * (1.0 + first.error),
            "the warm solve starts where the first ended: {first:?} then {again:?}"
        );
    }
}
