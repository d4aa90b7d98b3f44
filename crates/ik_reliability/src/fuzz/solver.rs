//! The solver on chains, targets and settings made of raw float bits.

use arbitrary::Unstructured;
use bevy_jacobian_ik::jacobian_ik::{
    self, AngleLimits, Chain, Frame, Joint, JointKind, Method, Solver, SolverSettings, StopReason,
};

use super::{float, quat, vec3};

/// Fuzzes [`Solver::solve`].
///
/// # Panics
/// When an error changed the chain, or a solve left a non-finite angle, an angle outside its
/// limits, a final error above the initial one, or a report that does not match the pose.
pub fn solver(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let n = usize::from(u.int_in_range(0u8..=64).unwrap_or(0));
    let joints = (0..n)
        .map(|_| {
            let offset = if u.ratio(1u8, 6).unwrap_or(false) {
                bevy::math::Vec3::ZERO
            } else {
                vec3(&mut u, 2.0)
            };
            let axis = vec3(&mut u, 1.0);
            // Mostly unit axes (as `Joint::revolute` makes them), sometimes whatever came.
            let axis = if u.ratio(1u8, 8).unwrap_or(false) {
                axis
            } else {
                axis.try_normalize().unwrap_or(bevy::math::Vec3::X)
            };
            let limits = u
                .ratio(1u8, 3)
                .unwrap_or(false)
                .then(|| AngleLimits::new(float(&mut u, 4.0), float(&mut u, 4.0)));
            Joint {
                offset,
                rest: quat(&mut u),
                axis,
                angle: float(&mut u, 7.0),
                limits,
                weight: 1.0,
                kind: JointKind::Hinge,
            }
        })
        .collect();
    let mut chain = Chain::new(joints, vec3(&mut u, 2.0))
        .with_root(Frame::new(vec3(&mut u, 10.0), quat(&mut u)));
    let target = if u.ratio(1u8, 8).unwrap_or(false) {
        chain.effector_position()
    } else {
        vec3(&mut u, 5.0)
    };
    let mut settings = SolverSettings {
        method: Method::ALL[usize::from(
            u.int_in_range(0u8..=Method::ALL.len() as u8 - 1)
                .unwrap_or(0),
        )],
        damping: float(&mut u, 1.0).abs(),
        max_iterations: u32::from(u.int_in_range(0u8..=80).unwrap_or(0)),
        tolerance: float(&mut u, 0.01).abs(),
        max_error_step: if u.ratio(1u8, 2).unwrap_or(false) {
            f32::INFINITY
        } else {
            float(&mut u, 3.0)
        },
        max_angle_step: float(&mut u, 2.0),
        singular_threshold: 0.25,
        restarts: SolverSettings::default().restarts,
    };
    // Read last, so that inputs written before these existed decode as they did then.
    for joint in &mut chain.joints {
        if !u.is_empty() && u.ratio(1u8, 4).unwrap_or(false) {
            joint.weight = float(&mut u, 2.0);
        }
    }
    if !u.is_empty() {
        settings.singular_threshold = float(&mut u, 0.5).abs();
    }
    if !u.is_empty() {
        settings.restarts = u32::from(u.int_in_range(0u8..=4).unwrap_or(0));
    }
    // One joint in five a ball, at whatever rotation came, with or without a cone.
    for joint in &mut chain.joints {
        if !u.is_empty() && u.ratio(1u8, 5).unwrap_or(false) {
            joint.kind = JointKind::Ball {
                rotation: quat(&mut u),
                swing: u.ratio(1u8, 2).unwrap_or(false).then(|| float(&mut u, 4.0)),
            };
        }
    }

    let before = chain.clone();
    if std::env::var_os("IK_FUZZ_DEBUG").is_some() {
        eprintln!("{before:?}\ntarget {target}\n{settings:?}");
    }
    let mut solver = Solver::new(settings);
    let report = match solver.solve(&mut chain, target) {
        Err(error) => {
            assert!(!error.to_string().is_empty());
            let same = before.joints.iter().zip(&chain.joints).all(|(a, b)| {
                a.angle.to_bits() == b.angle.to_bits()
                    && format!("{:?}", a.kind) == format!("{:?}", b.kind)
            });
            assert!(same, "{error} but the chain changed");
            return;
        }
        Ok(report) => report,
    };
    // Each restart out of a limit trap has a budget of its own.
    assert!(
        report.iterations <= (1 + settings.restarts) * settings.max_iterations,
        "{report:?}"
    );
    assert!(
        report.error.is_finite() && report.initial_error.is_finite(),
        "{report:?}"
    );
    assert!(report.error <= report.initial_error, "{report:?}");
    for (i, joint) in chain.joints.iter().enumerate() {
        assert!(joint.angle.is_finite(), "joint {i}: angle {}", joint.angle);
        if let JointKind::Ball { rotation, swing } = joint.kind {
            assert!(
                (rotation.length() - 1.0).abs() < 1e-4,
                "joint {i}: rotation {rotation}"
            );
            let (s, _) = jacobian_ik::swing_twist(rotation, joint.axis);
            assert!(
                swing.is_none_or(|cone| s <= cone + 1e-3) || joint.kind == before.joints[i].kind,
                "joint {i}: swing {s} outside {swing:?}"
            );
            continue;
        }
        if let Some(limits) = joint.limits {
            let start = before.joints[i].angle;
            // A joint that started outside its limits is brought inside; one inside stays.
            assert!(
                limits.contains(joint.angle) || joint.angle == start,
                "joint {i}: {} outside {limits:?}",
                joint.angle
            );
        }
    }
    let effector = chain.effector_position();
    assert!(effector.is_finite(), "effector {effector}");
    let distance = effector.distance(target);
    // Far from the origin, f32 positions are only good to a few ulps of their magnitude.
    // (Coordinates may be up to 1e15, where one f32 ulp is 1e8.)
    let magnitude = target
        .abs()
        .max_element()
        .max(effector.abs().max_element())
        .max(chain.root.translation.abs().max_element() + chain.reach());
    let slack = 1e-4 * (1.0 + distance) + 1e-5 * magnitude;
    assert!(
        (distance - report.error).abs() <= slack,
        "report {report:?} but the effector is {distance} away"
    );
    if report.stop == StopReason::Converged {
        assert!(report.error <= settings.tolerance, "{report:?}");
    }
}
