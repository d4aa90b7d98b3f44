//! Property tests: for arbitrary finite chains, angles, targets and settings, nothing non-finite
//! ever leaves the solver, limits hold, and the pose never gets worse than it started.

use jacobian_ik::glam::{Quat, Vec3};
use jacobian_ik::{Chain, Frame, Joint, Method, Solver, SolverSettings, StopReason};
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
    )
        .prop_map(|(offset, axis, rest, angle, limits)| {
            let mut joint = Joint::revolute(offset, axis.try_normalize().unwrap_or(Vec3::X))
                .with_rest(rest)
                .with_angle(angle);
            if let Some((min, width)) = limits {
                joint = joint.with_limits(min, min + width);
                joint.angle = joint.admissible_angle(joint.angle);
            }
            joint
        })
}

fn chain() -> impl Strategy<Value = Chain> {
    (
        prop::collection::vec(joint(), 1..16),
        vec3(2.0),
        vec3(10.0),
        rotation(),
    )
        .prop_map(|(joints, effector, root, rotation)| {
            Chain::new(joints, effector).with_root(Frame::new(root, rotation))
        })
}

fn target() -> impl Strategy<Value = Vec3> {
    prop_oneof![
        vec3(5.0),
        vec3(1e6),
        vec3(1e14),
        Just(Vec3::ZERO),
        (vec3(1.0), 1e-7f32..1e-3).prop_map(|(v, s)| v * s),
    ]
}

fn settings() -> impl Strategy<Value = SolverSettings> {
    (
        prop_oneof![
            Just(Method::DampedLeastSquares),
            Just(Method::JacobianTranspose)
        ],
        prop_oneof![Just(0.0f32), 0.0f32..2.0],
        1u32..60,
        prop_oneof![Just(0.0f32), 1e-6f32..0.1],
        prop_oneof![Just(f32::INFINITY), 0.01f32..5.0],
        0.01f32..3.0,
    )
        .prop_map(
            |(method, damping, max_iterations, tolerance, max_error_step, max_angle_step)| {
                SolverSettings {
                    method,
                    damping,
                    max_iterations,
                    tolerance,
                    max_error_step,
                    max_angle_step,
                }
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(
        std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(512)
    ))]

    #[test]
    fn solver_output_is_finite_and_never_worse(
        mut chain in chain(),
        target in target(),
        at_effector in any::<bool>(),
        settings in settings(),
    ) {
        let target = if at_effector { chain.effector_position() } else { target };
        let report = Solver::new(settings).solve(&mut chain, target).expect("finite input");
        prop_assert!(report.error.is_finite() && report.initial_error.is_finite(), "{report:?}");
        prop_assert!(report.error <= report.initial_error, "{report:?}");
        prop_assert!(report.iterations <= settings.max_iterations);
        for (i, joint) in chain.joints.iter().enumerate() {
            prop_assert!(joint.angle.is_finite(), "joint {i} angle {}", joint.angle);
            prop_assert!(
                joint.limits.is_none_or(|l| l.contains(joint.angle)),
                "joint {i} at {} outside {:?}", joint.angle, joint.limits
            );
        }
        let effector = chain.effector_position();
        prop_assert!(effector.is_finite());
        let distance = effector.distance(target);
        prop_assert!(
            (distance - report.error).abs() <= 1e-4 * (1.0 + distance),
            "report {} but the pose is {distance} away", report.error
        );
        if report.stop == StopReason::Converged {
            prop_assert!(report.error <= settings.tolerance);
        }
    }
}
