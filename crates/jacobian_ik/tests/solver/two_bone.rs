//! Limbs of a ball and a hinge with a pole or a kept bend, which `solve_preferring` solves in
//! closed form: on random limbs (arbitrary bone frames, hinge axes and effector offsets, as
//! real files have them) a reachable target is met to rounding in one pass, the knee lies on
//! the pole's side, the elbow stays within its limits, and a target out of reach gets the
//! stretch toward it.

use jacobian_ik::glam::{Quat, Vec3};
use jacobian_ik::{Chain, Frame, Joint, Preference, Solver, SolverSettings, StopReason};

use crate::rng::Rng;

pub(crate) fn random_rotation(rng: &mut Rng) -> Quat {
    Quat::from_axis_angle(rng.direction(), rng.angle())
}

/// A ball and a hinge with random frames: the upper bone 0.2–0.5 long, the lower 0.15–0.5, the
/// hinge's axis and the effector's offset random (not along the axis), limits on the elbow or
/// none.
pub(crate) fn random_limb(rng: &mut Rng) -> Chain {
    let upper = rng.direction() * rng.range(0.2, 0.5);
    let axis = rng.direction();
    let lower = (rng.direction().reject_from(axis)).normalize() * rng.range(0.15, 0.5)
        + axis * rng.range(-0.05, 0.05);
    let hinge = Joint::revolute(upper, axis).with_rest(random_rotation(rng));
    let hinge = if rng.range(0.0, 1.0) < 0.5 {
        hinge.with_limits(-3.0, 0.0)
    } else {
        hinge
    };
    Chain::new(
        vec![
            Joint::ball(Vec3::ZERO, upper.normalize()).with_rest(random_rotation(rng)),
            hinge,
        ],
        lower,
    )
    .with_root(Frame::new(rng.direction(), random_rotation(rng)))
}

/// The knee's offset from the line from the base to `target`, as a unit vector.
fn knee_side(chain: &Chain, target: Vec3) -> Vec3 {
    let mut frames = vec![Frame::IDENTITY; chain.len()];
    chain.joint_frames(&mut frames);
    let base = frames[0].translation;
    let line = (target - base).normalize();
    (frames[1].translation - base).reject_from(line).normalize()
}

#[test]
fn a_reachable_target_is_met_to_rounding_with_the_knee_toward_the_pole() {
    let mut rng = Rng::new(21);
    let mut solver = Solver::new(SolverSettings {
        tolerance: 1e-5,
        ..SolverSettings::default()
    });
    let mut worst = 0.0f32;
    for case in 0..2_000 {
        let mut chain = random_limb(&mut rng);
        // A target some pose reaches: the limb posed at random, within its limits.
        let mut posed = chain.clone();
        posed.joints[0] = posed.joints[0].with_rotation(random_rotation(&mut rng));
        posed.joints[1].angle = posed.joints[1].admissible_angle(rng.angle());
        let target = posed.effector_position();
        let base = chain.base();
        let pole = base + rng.direction();
        let report = solver
            .solve_preferring(&mut chain, target, &Preference::pole(pole))
            .unwrap();
        assert_eq!(report.iterations, 1, "case {case}: closed form, one pass");
        let error = chain.effector_position().distance(target);
        worst = worst.max(error / chain.reach());
        assert!(report.converged(), "case {case}: {report:?}");
        assert_eq!(
            chain.joints[1].admissible_angle(chain.joints[1].angle),
            chain.joints[1].angle
        );
        // The knee toward the pole, seen across the line to the target (where both are off it).
        let line = (target - base).normalize();
        let wanted = (pole - base).reject_from(line);
        let side = knee_side(&chain, target);
        if wanted.length() > 0.1 && side.is_finite() {
            assert!(
                side.angle_between(wanted) < 1e-2,
                "case {case}: the knee {} rad from the pole's side",
                side.angle_between(wanted)
            );
        }
    }
    // Measured: 7.3e-7 of the reach at worst.
    assert!(worst < 1e-5, "worst error {worst} of the reach");
}

#[test]
fn a_target_out_of_reach_gets_the_stretch() {
    let mut rng = Rng::new(22);
    let mut solver = Solver::new(SolverSettings::default());
    for case in 0..500 {
        let mut chain = random_limb(&mut rng);
        chain.joints[1].limits = None;
        let base = chain.base();
        let target = base + rng.direction() * chain.reach() * rng.range(1.1, 3.0);
        let report = solver
            .solve_preferring(&mut chain, target, &Preference::keeping_bend())
            .unwrap();
        assert_eq!(
            report.stop,
            StopReason::Unreachable,
            "case {case}: {report:?}"
        );
        // As near as any pose gets: the longest the limb can be, toward the target.
        let mut longest = 0.0f32;
        let mut probe = chain.clone();
        for k in 0..720 {
            probe.joints[1].angle = k as f32 / 720.0 * core::f32::consts::TAU;
            let mut frames = [Frame::IDENTITY; 2];
            let effector = probe.joint_frames(&mut frames);
            longest = longest.max(effector.distance(frames[0].translation));
        }
        let best = target.distance(base) - longest;
        assert!(
            report.error <= best + 1e-4,
            "case {case}: {} off, the stretch is {best}",
            report.error
        );
    }
}

/// The closed form and the iterative kept bend agree: both put the knee on the rest pose's
/// side, so a limb solved one way and then the other does not move.
#[test]
fn the_closed_form_keeps_the_same_bend_as_the_iterative_swing() {
    let mut rng = Rng::new(23);
    let mut solver = Solver::new(SolverSettings {
        tolerance: 1e-5,
        ..SolverSettings::default()
    });
    let mut compared = 0;
    for _ in 0..300 {
        // A ball, a hinge bent at rest, and a fixed wrist: three joints, so the closed form
        // does not take it; the same limb without the wrist, which it does.
        let limb = random_limb(&mut rng);
        let mut posed = limb.clone();
        posed.joints[0] = posed.joints[0].with_rotation(random_rotation(&mut rng));
        posed.joints[1].angle = posed.joints[1].admissible_angle(rng.angle());
        let target = posed.effector_position();
        let mut closed = limb.clone();
        let mut iterative = limb.clone();
        iterative
            .joints
            .push(Joint::fixed(iterative.effector, Quat::IDENTITY));
        iterative.effector = Vec3::ZERO;
        let keep = Preference::keeping_bend();
        let a = solver.solve_preferring(&mut closed, target, &keep).unwrap();
        let mut b = solver
            .solve_preferring(&mut iterative, target, &keep)
            .unwrap();
        for _ in 0..40 {
            b = solver
                .solve_preferring(&mut iterative, target, &keep)
                .unwrap();
        }
        if !(a.converged() && b.converged()) {
            continue;
        }
        let (p, q) = (knee_side(&closed, target), knee_side(&iterative, target));
        if p.is_finite() && q.is_finite() {
            compared += 1;
            assert!(
                p.angle_between(q) < 0.02,
                "{} rad apart",
                p.angle_between(q)
            );
        }
    }
    assert!(compared > 200, "only {compared} compared");
}

/// Whatever the limb and the target (zero-length bones, a hinge along its bone, the target on
/// the base or far away, limits anywhere): finite angles within the limits, and never farther
/// from the target than the start (the closed form takes the best admissible length, or the
/// iterative solve runs).
#[test]
fn degenerate_limbs_and_targets_are_handled() {
    let mut rng = Rng::new(24);
    let mut solver = Solver::new(SolverSettings::default());
    for case in 0..3_000 {
        let mut chain = random_limb(&mut rng);
        match case % 6 {
            0 => chain.joints[1].offset = Vec3::ZERO,
            1 => chain.effector = Vec3::ZERO,
            2 => chain.effector = chain.joints[1].axis * 0.3,
            _ => {}
        }
        if case % 5 == 0 {
            let a = rng.range(-3.0, 3.0);
            chain.joints[1] = chain.joints[1].with_limits(a, a + rng.range(0.0, 2.0));
            // Started inside them, so that the start is a pose the limb may take.
            chain.joints[1].angle = chain.joints[1].admissible_angle(chain.joints[1].angle);
        }
        let base = chain.base();
        let target = match case % 4 {
            0 => base,
            1 => base + rng.direction() * 1e6,
            _ => base + rng.direction() * rng.range(0.0, 3.0 * chain.reach().max(0.1)),
        };
        let preference = if case % 2 == 0 {
            Preference::keeping_bend()
        } else {
            Preference::pole(base + rng.direction())
        };
        let before = chain.effector_position().distance(target);
        let report = solver
            .solve_preferring(&mut chain, target, &preference)
            .unwrap();
        let hinge = &chain.joints[1];
        assert!(hinge.angle.is_finite(), "case {case}: {report:?}");
        assert_eq!(
            hinge.admissible_angle(hinge.angle),
            hinge.angle,
            "case {case}"
        );
        assert!(chain.effector_position().is_finite(), "case {case}");
        assert!(
            report.error <= before + 1e-4 * before.max(1.0),
            "case {case}: {} from {before}",
            report.error
        );
    }
}

/// Two hinges about parallel axes, with random frames: the first's rest and the second's are
/// random, the second's axis the first's as its frame sees it (either way round); bones with a
/// part along the axis, as real files have them; limits on the second or none.
pub(crate) fn random_hinge_pair(rng: &mut Rng) -> Chain {
    let axis = rng.direction();
    let second_rest = random_rotation(rng);
    let sign = if rng.range(0.0, 1.0) < 0.5 { 1.0 } else { -1.0 };
    let upper = rng.direction().reject_from(axis).normalize() * rng.range(0.2, 0.5)
        + axis * rng.range(-0.1, 0.1);
    let lower = rng.direction() * rng.range(0.15, 0.5);
    let second =
        Joint::revolute(upper, second_rest.inverse() * (sign * axis)).with_rest(second_rest);
    let second = if rng.range(0.0, 1.0) < 0.5 {
        second.with_limits(0.0, 3.0)
    } else {
        second
    };
    Chain::new(
        vec![
            Joint::revolute(Vec3::ZERO, axis).with_rest(random_rotation(rng)),
            second,
        ],
        lower,
    )
    .with_root(Frame::new(rng.direction(), random_rotation(rng)))
}

/// The knee's side of the line from the pivot to the effector, about the first hinge's world
/// axis (+1 or −1).
fn hinge_knee_side(chain: &Chain) -> f32 {
    let mut frames = vec![Frame::IDENTITY; chain.len()];
    let effector = chain.joint_frames(&mut frames);
    let axis = frames[0].rotation * chain.joints[0].axis;
    let pivot = frames[0].translation;
    axis.dot((effector - pivot).cross(frames[1].translation - pivot))
        .signum()
}

#[test]
fn two_parallel_hinges_meet_a_target_in_their_plane_in_one_pass_bending_as_asked() {
    let mut rng = Rng::new(31);
    let mut solver = Solver::new(SolverSettings {
        tolerance: 1e-5,
        ..SolverSettings::default()
    });
    let (mut worst, mut sides) = (0.0f32, 0);
    for case in 0..2_000 {
        let mut chain = random_hinge_pair(&mut rng);
        // A target some pose reaches, and that pose's own knee side.
        let mut posed = chain.clone();
        posed.joints[0].angle = rng.angle();
        posed.joints[1].angle = posed.joints[1].admissible_angle(rng.angle());
        let target = posed.effector_position();
        // The pole on the posed knee's side (half the cases), or the rest pose's side kept.
        let with_pole = case % 2 == 0;
        let preference = if with_pole {
            let mut frames = vec![Frame::IDENTITY; 2];
            posed.joint_frames(&mut frames);
            let pivot = frames[0].translation;
            let off = (frames[1].translation - pivot).reject_from((target - pivot).normalize());
            Preference::pole(pivot + off * 3.0)
        } else {
            Preference::keeping_bend()
        };
        let wanted = if with_pole {
            hinge_knee_side(&posed)
        } else {
            let mut rest = chain.clone();
            rest.joints[1].angle = 0.0;
            hinge_knee_side(&rest)
        };
        let report = solver
            .solve_preferring(&mut chain, target, &preference)
            .unwrap();
        assert_eq!(report.iterations, 1, "case {case}: closed form, one pass");
        let error = chain.effector_position().distance(target);
        worst = worst.max(error / chain.reach());
        assert!(report.converged(), "case {case}: {report:?}");
        assert_eq!(
            chain.joints[1].admissible_angle(chain.joints[1].angle),
            chain.joints[1].angle,
            "case {case}: within its limits"
        );
        // The asked side wherever the limits allow it (a limited knee bends one way only).
        if chain.joints[1].limits.is_none() && hinge_knee_side(&chain) == wanted {
            sides += 1;
        } else if chain.joints[1].limits.is_none() {
            panic!("case {case}: the knee on the other side");
        }
    }
    // Measured: 9.5e-7 of the reach at worst, 1,021 unlimited knees on the asked side.
    assert!(worst < 1e-5, "worst error {worst} of the reach");
    assert!(sides > 800, "{sides}");
}

/// Off the limbs' plane, or out of reach: the closed form lands at least as near the target as
/// the iterative solve does given every iteration it wants.
#[test]
fn two_parallel_hinges_off_their_plane_or_out_of_reach_get_the_nearest_pose() {
    let mut rng = Rng::new(32);
    let mut closed_solver = Solver::new(SolverSettings::default());
    let mut iterative = Solver::new(SolverSettings {
        max_iterations: 500,
        tolerance: 1e-7,
        ..SolverSettings::default()
    });
    for case in 0..1_000 {
        let mut chain = random_hinge_pair(&mut rng);
        let base = chain.base();
        let target = base + rng.direction() * chain.reach() * rng.range(0.2, 2.5);
        let mut other = chain.clone();
        let report = closed_solver
            .solve_preferring(&mut chain, target, &Preference::keeping_bend())
            .unwrap();
        assert_eq!(report.iterations, 1, "case {case}");
        let best = iterative.solve(&mut other, target).unwrap();
        assert!(
            report.error <= best.error + 1e-4,
            "case {case}: {} against the iterative {}",
            report.error,
            best.error
        );
        assert!(
            !report.converged() || report.error <= 1e-3,
            "case {case}: {report:?}"
        );
    }
}

/// A first hinge whose limits would cut the turn: the iterative solve runs, inside the limits.
#[test]
fn a_limited_first_hinge_falls_back_to_the_iterative_solve() {
    let mut rng = Rng::new(33);
    let mut solver = Solver::new(SolverSettings::default());
    let mut fell_back = 0;
    for case in 0..500 {
        let mut chain = random_hinge_pair(&mut rng);
        chain.joints[0] = chain.joints[0].with_limits(-0.3, 0.3);
        let target = chain.base() + rng.direction() * chain.reach() * 0.7;
        let report = solver
            .solve_preferring(&mut chain, target, &Preference::keeping_bend())
            .unwrap();
        assert!((-0.3..=0.3).contains(&chain.joints[0].angle), "case {case}");
        fell_back += usize::from(report.iterations != 1);
    }
    assert!(fell_back > 100, "{fell_back}");
}

/// A lone ball with random frames, its effector off the pivot, a swing cone about its axis or
/// none.
fn random_neck(rng: &mut Rng) -> Chain {
    let axis = rng.direction();
    let ball = Joint::ball(Vec3::ZERO, axis).with_rest(random_rotation(rng));
    let ball = if rng.range(0.0, 1.0) < 0.5 {
        ball.with_swing(rng.range(0.3, 2.5))
    } else {
        ball
    };
    // The effector ahead of the face: along the axis and off it.
    let effector = axis * rng.range(0.1, 0.3) + rng.direction() * rng.range(0.0, 0.1);
    Chain::new(vec![ball], effector).with_root(Frame::new(rng.direction(), random_rotation(rng)))
}

#[test]
fn a_lone_ball_is_aimed_in_one_pass_and_its_roll_does_not_wander() {
    let mut rng = Rng::new(41);
    let mut solver = Solver::new(SolverSettings {
        tolerance: 1e-5,
        ..SolverSettings::default()
    });
    let keep = Preference::keeping_bend();
    let (mut worst, mut aimed, mut fallbacks) = (0.0f32, 0, 0);
    for case in 0..2_000 {
        let mut chain = random_neck(&mut rng);
        // A target some admissible turn reaches.
        let mut posed = chain.clone();
        let turn = random_rotation(&mut rng);
        posed.joints[0] = posed.joints[0].with_rotation(posed.joints[0].admissible_rotation(turn));
        let target = posed.effector_position();
        let report = solver.solve_preferring(&mut chain, target, &keep).unwrap();
        if report.iterations != 1 {
            // The arc would leave the cone with the effector off the axis: iterative.
            fallbacks += 1;
            continue;
        }
        aimed += 1;
        worst = worst.max(report.error / chain.reach());
        // Round a loop of targets and back: the same turn (it depends on the target only).
        let first = chain.joints[0].turn();
        for k in 0..20 {
            let pivot = chain.base();
            let round = Quat::from_rotation_y(0.05 * k as f32) * (target - pivot);
            solver
                .solve_preferring(&mut chain, pivot + round, &keep)
                .unwrap();
        }
        solver.solve_preferring(&mut chain, target, &keep).unwrap();
        let now = chain.joints[0].turn();
        assert!(
            (now - first).length().min((now + first).length()) < 1e-6,
            "case {case}: the roll wandered from {first} to {now}"
        );
    }
    // Measured: 1,801 aimed to 9.2e-7 of the reach at worst; 199 left to the iterative solve.
    assert!(worst < 1e-5, "worst error {worst} of the reach");
    assert!(
        aimed > 1_500 && fallbacks > 0,
        "{aimed} aimed, {fallbacks} iterative"
    );
}

/// Anywhere (beyond the cone, nearer or farther than the effector): never farther from the
/// target than 300 iterations of DLS get.
#[test]
fn a_lone_ball_aimed_anywhere_gets_as_near_as_the_iterative_solve() {
    let mut rng = Rng::new(42);
    let mut closed = Solver::new(SolverSettings::default());
    let mut iterative = Solver::new(SolverSettings {
        max_iterations: 300,
        tolerance: 1e-7,
        ..SolverSettings::default()
    });
    let (mut nearer, mut aimed) = (0, 0);
    for case in 0..1_000 {
        let mut chain = random_neck(&mut rng);
        let target = chain.base() + rng.direction() * chain.reach() * rng.range(0.3, 3.0);
        let mut other = chain.clone();
        let report = closed
            .solve_preferring(&mut chain, target, &Preference::keeping_bend())
            .unwrap();
        let best = iterative.solve(&mut other, target).unwrap();
        if report.iterations != 1 {
            // Left to the iterative solve (the limits bind with the effector off the axis).
            continue;
        }
        aimed += 1;
        assert!(
            report.error <= best.error + 1e-5,
            "case {case}: {} against the iterative {}",
            report.error,
            best.error
        );
        nearer += usize::from(report.error < best.error - 1e-4);
    }
    // Measured: 751 aimed, none nearer than 300 iterations of DLS by more than 0.1 mm (the
    // iterative solve meets the same nearest point).
    assert!(aimed > 500, "{aimed} aimed, {nearer} nearer");
}
