//! The yaw-pitch kernel against the general path, in `f64`.

use super::*;
use crate::{Frame, Joint};

#[test]
fn matches_the_general_path_on_the_arm() {
    let mut arm = Chain::arm([1.0, 0.8, 0.6]).with_root(Frame::new(
        Vec3::new(0.3, -1.0, 2.0),
        Quat::from_rotation_x(0.4),
    ));
    let fast = YawPitch::detect(&arm).expect("the arm has the yaw-pitch shape");
    let mut frames = [Frame::IDENTITY; 4];
    let mut general = [Vec3::ZERO; 4];
    let mut closed = [Vec3::ZERO; 4];
    for (i, angles) in [[0.3, -0.4, 1.2, -2.0], [3.0, 2.5, 2.9, -3.1], [0.0; 4]]
        .iter()
        .enumerate()
    {
        arm.set_angles(angles);
        let effector = arm.joint_frames(&mut frames);
        arm.jacobian(&frames, effector, &mut general);
        let local = fast.evaluate(&arm, &mut closed);
        assert!(
            (fast.local_point(effector) - local).length() < 1e-5,
            "case {i}: effector {} vs {local}",
            fast.local_point(effector)
        );
        for k in 0..4 {
            let expected = fast.to_local * general[k];
            assert!(
                (expected - closed[k]).length() < 1e-5,
                "case {i}, column {k}"
            );
        }
    }
}

/// The fixed-size kernel's closed-form steps against the general ones (the 3×3 solve on the
/// 3-D columns), for both methods, plain and column-normalized, and its stuck test.
#[test]
fn planar_steps_match_the_general_steps() {
    use crate::solver::reach::Kernel;
    use crate::solver::solve_loop::{Progress, is_stuck};
    use crate::{damped_least_squares_step, jacobian_transpose_step};

    let mut arm = Chain::arm([1.0, 0.8, 0.6]);
    let shape = YawPitch::detect(&arm).expect("the arm has the yaw-pitch shape");
    let settings = SolverSettings {
        max_angle_step: f32::INFINITY,
        ..SolverSettings::default()
    };
    let mut seed = 7u32;
    let mut random = || {
        seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (seed >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
    };
    let mut columns = [Vec3::ZERO; 4];
    for case in 0..2_000 {
        let angles = [0; 4].map(|_| random() * 3.1);
        let e = Vec3::new(random(), random(), random()) * 0.5;
        let lambda = [0.0, 0.01, 0.1, 1.0][case % 4];
        arm.set_angles(&angles);
        for (dls, scaled) in [(true, false), (true, true), (false, false), (false, true)] {
            let method = if dls {
                Method::DampedLeastSquares
            } else {
                Method::JacobianTranspose
            };
            let mut planar = Planar::<4>::new(&shape, &arm);
            let effector = planar.evaluate();
            let general_effector = shape.evaluate(&arm, &mut columns);
            assert!((effector - general_effector).length() < 1e-6, "case {case}");
            let mut progress = Progress::new(lambda, true);
            progress.scaled = scaled;
            planar.step(e, &SolverSettings { method, ..settings }, &progress);
            // The general step on the same columns, normalized when `scaled`.
            let scales = columns.map(|c| if scaled { 1.0 / c.length() } else { 1.0 });
            let effective: Vec<Vec3> = columns.iter().zip(scales).map(|(c, s)| *c * s).collect();
            let mut delta = [0.0; 4];
            if dls {
                damped_least_squares_step(&effective, e, lambda, &mut delta);
            } else {
                jacobian_transpose_step(&effective, e, &mut delta);
            }
            // The same step in f64: the general f32 step is itself rounded, badly so near a
            // singular pose, so both are held to the exact one.
            let exact = exact_step(&effective, e, lambda, dls);
            for k in 0..4 {
                let turn = exact[k] * f64::from(scales[k]);
                let exact = f64::from(angles[k]) + turn;
                let gap = |angle: f32| {
                    let d = (f64::from(angle) - exact).rem_euclid(std::f64::consts::TAU);
                    d.min(std::f64::consts::TAU - d)
                };
                let general = gap(wrap_angle(angles[k] + delta[k] * scales[k]));
                let got = gap(planar.angles[k]);
                assert!(
                    got <= 2.0 * general + 1e-5 * (1.0 + turn.abs()),
                    "case {case}, dls {dls}, scaled {scaled}, joint {k}: off by {got:e}, \
                     the general step by {general:e}, the turn {turn}"
                );
            }
            for ratio in [1e-4, 1e-2, 0.5] {
                let mut planar = Planar::<4>::new(&shape, &arm);
                planar.evaluate();
                let general = is_stuck(&columns, e, ratio);
                // Equal but where the test sits on its boundary (to rounding).
                let (g, n) = columns.iter().fold((0.0f32, 0.0f32), |(g, n), c| {
                    (g + c.dot(e).powi(2), n + c.length_squared())
                });
                let margin = (g - ratio * n * e.length_squared()).abs();
                if margin > 1e-4 * g.max(1e-12) {
                    assert_eq!(planar.is_stuck(e, ratio), general, "case {case}");
                }
            }
        }
    }
}

/// DLS (with the step's floor on `λ²`) or the transpose step, in f64.
fn exact_step(columns: &[Vec3], e: Vec3, lambda: f32, dls: bool) -> Vec<f64> {
    use nalgebra::{Matrix3, Vector3};
    let c: Vec<Vector3<f64>> = columns
        .iter()
        .map(|c| Vector3::new(c.x, c.y, c.z).cast())
        .collect();
    let e = Vector3::new(e.x, e.y, e.z).cast::<f64>();
    let jjt: Matrix3<f64> = c.iter().map(|c| c * c.transpose()).sum();
    if dls {
        let floor = f64::from(crate::DAMPING_FLOOR) * jjt.trace() / 3.0;
        let lambda2 = f64::from(lambda * lambda).max(floor);
        let y = (jjt + Matrix3::identity() * lambda2)
            .try_inverse()
            .expect("damped, so invertible")
            * e;
        c.iter().map(|c| c.dot(&y)).collect()
    } else {
        let g: Vec<f64> = c.iter().map(|c| c.dot(&e)).collect();
        let jjte = jjt * e;
        let alpha = e.dot(&jjte) / jjte.norm_squared();
        g.iter().map(|g| g * alpha).collect()
    }
}

/// A goal far round the yaw axis: the step turns the yaw to the best angle any yaw has for
/// it (checked against a scan of the general path's forward kinematics over yaw angles),
/// with the pitches stepping as the plain step does once the goal lies in the turned plane;
/// a goal close round the axis, or the transpose, take the plain step.
#[test]
fn a_goal_far_round_the_axis_turns_the_yaw_onto_it() {
    use crate::solver::reach::Kernel;
    use crate::solver::solve_loop::Progress;

    let mut arm = Chain::arm([1.0, 0.8, 0.6]);
    let shape = YawPitch::detect(&arm).expect("the arm has the yaw-pitch shape");
    let settings = SolverSettings::default();
    let mut seed = 11u32;
    let mut random = || {
        seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (seed >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
    };
    let (mut turned, mut plain) = (0, 0);
    for case in 0..500 {
        let start = [0; 4].map(|_| random() * 3.1);
        arm.set_angles(&[0; 4].map(|_| random() * 3.1));
        let goal = arm.effector_position();
        arm.set_angles(&start);
        let progress = Progress::new(0.1, true);
        let mut planar = Planar::<4>::new(&shape, &arm);
        let e = goal - planar.evaluate();
        if !planar.turn_yaw(e, f32::INFINITY, &settings, &progress) {
            plain += 1;
            assert_eq!(
                planar.angles, start,
                "case {case}: a plain step is the caller's"
            );
            // The goal is then within `max_angle_step` round the axis from the effector.
            let effector = arm.effector_position();
            let azimuth = |p: Vec3| (-p.z).atan2(p.x);
            let gap = wrap_angle(azimuth(goal) - azimuth(effector)).abs();
            // (or one of them is within `λ` of the axis, where the damping decides)
            let off_axis = |p: Vec3| p.x.hypot(p.z);
            let near = off_axis(goal).min(off_axis(effector)) <= 0.1 + 1e-4;
            assert!(
                gap <= settings.max_angle_step + 1e-4 || near,
                "case {case}: gap {gap}"
            );
            continue;
        }
        turned += 1;
        // The yaw alone: no yaw of a 3,600-step scan is nearer the goal.
        let yaw = planar.angles[0];
        let mut distance = |yaw: f32| {
            arm.set_angles(&[yaw, start[1], start[2], start[3]]);
            arm.effector_position().distance(goal)
        };
        let best = (0..3_600)
            .map(|i| distance(i as f32 * (core::f32::consts::TAU / 3_600.0)))
            .fold(f32::INFINITY, f32::min);
        assert!(
            distance(yaw) <= best + 1e-5,
            "case {case}: {} vs {best}",
            distance(yaw)
        );
        // The pitches: the plain step from the turned pose, where the goal lies in the
        // arm's plane.
        arm.set_angles(&[yaw, start[1], start[2], start[3]]);
        let mut after = Planar::<4>::new(&shape, &arm);
        let e = goal - after.evaluate();
        assert!(
            after.plane.split(e).2.abs() < 1e-5,
            "case {case}: the goal is in the plane"
        );
        after.step(e, &settings, &progress);
        for k in 1..4 {
            assert!(
                (wrap_angle(after.angles[k] - planar.angles[k])).abs() < 1e-4,
                "case {case}, joint {k}: {} vs {}",
                planar.angles[k],
                after.angles[k]
            );
        }
    }
    assert!(turned > 100 && plain > 50, "{turned} turned, {plain} plain");
    // Near the yaw axis the damped step decides: a goal behind the arm but within `λ` of the
    // axis, or an effector that close to it, is no reason to spin the base round.
    let lambda = 0.1;
    let near = |arm: &mut Chain, angles: [f32; 4], goal: Vec3| {
        arm.set_angles(&angles);
        let mut planar = Planar::<4>::new(&shape, arm);
        let e = goal - planar.evaluate();
        planar.turn_yaw(e, f32::INFINITY, &settings, &Progress::new(lambda, true))
    };
    let bent = [0.0, 0.3, 0.4, 0.2];
    assert!(
        near(&mut arm, bent, Vec3::new(-1.0, 0.5, 0.0)),
        "a goal behind, far from the axis"
    );
    assert!(
        !near(&mut arm, bent, Vec3::new(-0.05, 0.5, 0.0)),
        "a goal behind, near the axis"
    );
    // Straight up: the effector on the axis (the goal a quarter turn round it).
    let up = [0.0, core::f32::consts::FRAC_PI_2, 0.0, 0.0];
    assert!(
        !near(&mut arm, up, Vec3::new(0.0, 0.5, 1.0)),
        "the effector on the axis"
    );
    // The transpose never turns.
    let transpose = SolverSettings::jacobian_transpose();
    arm.set_angles(&[0.0; 4]);
    let mut planar = Planar::<4>::new(&shape, &arm);
    let e = Vec3::new(-2.0, 0.0, 0.0) - planar.evaluate();
    assert!(!planar.turn_yaw(e, f32::INFINITY, &transpose, &Progress::new(0.1, true)));
}

#[test]
fn other_shapes_take_the_general_path() {
    let mut arm = Chain::arm([1.0, 0.8, 0.6]);
    arm.joints[2].offset.y = 0.1;
    assert!(YawPitch::detect(&arm).is_none());
    let chain = Chain::new(vec![Joint::revolute(Vec3::ZERO, Vec3::Z); 3], Vec3::X);
    assert!(YawPitch::detect(&chain).is_none());
}

/// The rules that read singular values take the planar kernel's columns as `Vec3`s in the
/// plane's basis: the same step as the general path's on the world columns (the rules do not
/// change under a rotation of the task space).
#[test]
fn planar_singular_value_rules_match_the_general_ones() {
    use crate::solver::reach::Kernel;
    use crate::solver::solve_loop::Progress;
    use crate::solver::update::{Columns, update};

    let mut arm = Chain::arm([1.0, 0.8, 0.6]);
    let shape = YawPitch::detect(&arm).expect("the arm has the yaw-pitch shape");
    let mut seed = 11u32;
    let mut random = || {
        seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (seed >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
    };
    let mut columns = [Vec3::ZERO; 4];
    let mut compared = 0;
    for case in 0..500 {
        let angles = [0; 4].map(|_| random() * 3.1);
        let e = Vec3::new(random(), random(), random()) * 0.05;
        arm.set_angles(&angles);
        // Away from singular poses: near one, the f32 columns' rounding (the yaw's column is
        // tiny with the effector near the yaw axis) decides the step, in either basis.
        shape.evaluate(&arm, &mut columns);
        if crate::svd::TaskSvd::new(&columns).sigma[2] < 0.05 {
            continue;
        }
        for method in [
            Method::AdaptiveDampedLeastSquares,
            Method::SelectivelyDampedLeastSquares,
            Method::PseudoInverse,
        ] {
            let settings = SolverSettings {
                method,
                max_angle_step: f32::INFINITY,
                ..SolverSettings::damped_least_squares(0.1)
            };
            let mut planar = Planar::<4>::new(&shape, &arm);
            planar.evaluate();
            planar.step(e, &settings, &Progress::new(0.1, true));
            let mut delta = [0.0; 4];
            update(
                &mut Columns {
                    columns: &columns,
                    e,
                    delta: &mut delta,
                },
                &settings,
                0.1,
            );
            for k in 0..4 {
                let general = wrap_angle(angles[k] + delta[k]);
                let gap = wrap_angle(planar.angles[k] - general).abs();
                assert!(
                    gap <= 1e-3 * (1.0 + delta[k].abs()),
                    "case {case}, {}, joint {k}: planar {} against general {general}",
                    method.name(),
                    planar.angles[k]
                );
            }
            compared += 1;
        }
    }
    assert!(compared > 1_000, "{compared} poses compared");
}
