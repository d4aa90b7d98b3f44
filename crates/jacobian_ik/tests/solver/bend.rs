//! A limb's bend kept over time: a ball shoulder and an elbow tracking a target round a circle,
//! warm-started solve after solve, return to the same bend at the same point of every cycle
//! (no drift in the swing round the line from the shoulder to the hand), whether the limb is
//! fixed or its rest pose is animated under it; and keeping the bend never moves the hand.

use core::f32::consts::TAU;

use jacobian_ik::glam::{Quat, Vec3};
use jacobian_ik::{Chain, Frame, Joint, Preference, Solver, SolverSettings};

/// Solves per cycle of the target's circle and of the animation.
const CYCLE: u32 = 120;
const CYCLES: u32 = 15;

/// A ball shoulder, a hinge elbow bent 0.6 rad at rest, a hand: 0.3 m and 0.28 m, with a fixed
/// wrist at the hand (three joints: the iterative solve and the closed-form swing of the bend).
fn limb() -> Chain {
    limb_bent(0.6, true)
}

/// The limb with its elbow bent `bend` at rest (0: straight, its side only the hinge's), and
/// a fixed wrist at the hand or none (two joints: the closed-form two-bone solve).
fn limb_bent(bend: f32, wrist: bool) -> Chain {
    let mut joints = vec![
        Joint::ball(Vec3::ZERO, Vec3::X),
        Joint::revolute(Vec3::X * 0.3, Vec3::Z)
            .with_rest(Quat::from_rotation_z(bend))
            .with_limits(0.05, 2.6),
    ];
    if wrist {
        joints.push(Joint::fixed(Vec3::X * 0.28, Quat::IDENTITY));
    }
    Chain::new(joints, if wrist { Vec3::ZERO } else { Vec3::X * 0.28 })
}

/// The direction from the shoulder to the elbow.
fn upper_arm(chain: &Chain) -> Vec3 {
    let mut frames = [Frame::IDENTITY; 3];
    chain.joint_frames(&mut frames);
    (frames[1].translation - frames[0].translation).normalize()
}

/// What tracking showed: the largest change of the upper arm's direction from one cycle to the
/// next and from the first cycle's end to the last's (degrees), the largest distance the kept
/// bend moved the hand, the largest turn of the upper arm in one solve after the first cycle
/// (radians).
struct Tracking {
    per_cycle: f32,
    total: f32,
    hand_moved: f32,
    largest_turn: f32,
}

/// Tracks a target circling 10 cm round a point at 0.42 m (reachable all the way round) with
/// `preference`; `animated`: the rest pose moves too, a periodic "animation" of both joints.
fn track(preference: Preference, animated: bool, rest_bend: f32, wrist: bool) -> Tracking {
    let mut chain = limb_bent(rest_bend, wrist);
    let mut solver = Solver::new(SolverSettings {
        tolerance: 1e-4,
        max_iterations: 30,
        ..SolverSettings::default()
    });
    let mut plain = Solver::new(solver.settings);
    let centre = Vec3::new(0.3, -0.25, 0.15);
    let mut at_cycle = Vec::new();
    let (mut hand_moved, mut largest_turn) = (0.0f32, 0.0f32);
    let mut last = upper_arm(&chain);
    for step in 0..=CYCLES * CYCLE {
        let phase = TAU * step as f32 / CYCLE as f32;
        if animated {
            chain.joints[0].rest = Quat::from_rotation_y(0.4 * phase.sin())
                * Quat::from_rotation_z(0.3 * (phase + 0.5).sin());
            chain.joints[1].rest = Quat::from_rotation_z(rest_bend + 0.3 * phase.cos());
        }
        let target = centre + 0.1 * (Vec3::Y * phase.cos() + Vec3::Z * phase.sin());
        // Where the plain solve leaves the hand, from the same start: the bend may not move it.
        let mut alone = chain.clone();
        plain.solve(&mut alone, target).unwrap();
        let report = solver
            .solve_preferring(&mut chain, target, &preference)
            .unwrap();
        assert!(report.converged(), "step {step}: {report:?}");
        hand_moved = hand_moved.max(report.effector.distance(alone.effector_position()));
        let arm = upper_arm(&chain);
        if step > CYCLE {
            largest_turn = largest_turn.max(arm.angle_between(last));
        }
        last = arm;
        if step % CYCLE == 0 {
            at_cycle.push(arm);
        }
    }
    let degrees = |a: Vec3, b: Vec3| a.angle_between(b).to_degrees();
    // From the end of the first cycle: a cold start settles its bend within it.
    Tracking {
        per_cycle: at_cycle[1..]
            .windows(2)
            .map(|w| degrees(w[0], w[1]))
            .fold(0.0, f32::max),
        total: degrees(at_cycle[1], at_cycle[CYCLES as usize]),
        hand_moved,
        largest_turn,
    }
}

#[test]
fn a_kept_bend_does_not_drift_round_a_periodic_path() {
    // Fixed, animated, and fixed with a straight rest pose (the side is the hinge's); solved
    // iteratively and swung (with a wrist), and in closed form (without).
    let cases = [(false, 0.6), (true, 0.6), (false, 0.0)];
    for ((animated, rest_bend), wrist) in cases.into_iter().flat_map(|c| [(c, true), (c, false)]) {
        // The fixture drifts without it (measured: 5.6° a cycle fixed, 6.5° animated).
        let free = track(Preference::default(), animated, rest_bend, wrist);
        assert!(
            free.per_cycle > 2.0,
            "animated {animated}: {}",
            free.per_cycle
        );
        let kept = track(Preference::keeping_bend(), animated, rest_bend, wrist);
        // Measured: below 0.001° a cycle, 0.03° in 15 cycles.
        assert!(
            kept.per_cycle < 0.1,
            "animated {animated}: {}°/cycle",
            kept.per_cycle
        );
        assert!(
            kept.total < 0.5,
            "animated {animated}: {}° in all",
            kept.total
        );
        // The swing turns round the line through the hand: it stays where the solve put it (the
        // closed form puts it on the target, the plain solve within the tolerance of it).
        let allowed = if wrist { 1e-5 } else { 1.1e-4 };
        assert!(
            kept.hand_moved < allowed,
            "animated {animated}: {} m",
            kept.hand_moved
        );
        assert!(
            kept.largest_turn < 0.05,
            "animated {animated}: {} rad",
            kept.largest_turn
        );
    }
}

/// The kept bend lies on the side the rest pose's elbow bends to (its offset from the rest
/// pose's own line from the shoulder to the hand), and a limb started with its elbow on the far
/// side comes round at most 0.2 rad a solve.
#[test]
fn a_kept_bend_comes_back_to_the_rest_side_at_a_bounded_rate() {
    let mut solver = Solver::new(SolverSettings::default());
    let target = Vec3::new(0.35, -0.2, 0.1);
    let mut chain = limb();
    let keep = Preference::keeping_bend();
    for _ in 0..40 {
        solver.solve_preferring(&mut chain, target, &keep).unwrap();
    }
    // Swung half a turn round the line to the hand: the same hand, the elbow opposite.
    let line = (chain.effector_position() - chain.base()).normalize();
    let jacobian_ik::JointKind::Ball { rotation, .. } = chain.joints[0].kind else {
        unreachable!()
    };
    chain.joints[0] = chain.joints[0].with_rotation(Quat::from_axis_angle(line, 3.0) * rotation);
    // The rest pose's side: its elbow's offset from its own line from the shoulder to the
    // hand, seen across the line to the target.
    let rest = limb();
    let rest_hand = rest.effector_position().normalize();
    let rest_elbow = Vec3::X * 0.3;
    let rest_side = rest_elbow - rest_hand * rest_elbow.dot(rest_hand);
    let off = |p: Vec3| p - line * p.dot(line);
    let side = |chain: &Chain| off(upper_arm(chain)).angle_between(off(rest_side));
    let mut last = upper_arm(&chain);
    let start = side(&chain);
    assert!(start > 2.5, "{start}");
    for solve in 0..40 {
        let report = solver.solve_preferring(&mut chain, target, &keep).unwrap();
        assert!(report.converged(), "solve {solve}: {report:?}");
        let arm = upper_arm(&chain);
        assert!(arm.angle_between(last) <= 0.2 + 1e-4, "solve {solve}");
        last = arm;
    }
    assert!(
        side(&chain) < 1e-3,
        "{} rad from the rest side",
        side(&chain)
    );
}
