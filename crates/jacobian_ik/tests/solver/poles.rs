//! Secondary objectives in the null space of the reach: the limb's bend follows a pole from one
//! side to the other while the effector stays on its target, and a rest pull brings redundant
//! joints home without moving it.

use jacobian_ik::glam::{Quat, Vec3};
use jacobian_ik::{Chain, Frame, IkError, Joint, Preference, Solver, SolverSettings, StopReason};

use crate::rng::Rng;

/// A shoulder of three hinges (yaw, pitch, roll about the upper arm) and an elbow.
fn hinge_arm() -> Chain {
    Chain::new(
        vec![
            Joint::revolute(Vec3::ZERO, Vec3::Y),
            Joint::revolute(Vec3::ZERO, Vec3::Z),
            Joint::revolute(Vec3::ZERO, Vec3::X),
            Joint::revolute(Vec3::new(0.3, 0.0, 0.0), Vec3::Z).with_limits(0.05, 2.6),
        ],
        Vec3::new(0.28, 0.0, 0.0),
    )
}

/// A ball shoulder (no limits) and an elbow. With a cone of 2.5 rad the same test measured 424
/// of 500: the cone cuts the swing round the line to the target short of the pole's side.
fn ball_arm() -> Chain {
    Chain::new(
        vec![
            Joint::ball(Vec3::ZERO, Vec3::X),
            Joint::revolute(Vec3::new(0.3, 0.0, 0.0), Vec3::Z).with_limits(0.05, 2.6),
        ],
        Vec3::new(0.28, 0.0, 0.0),
    )
}

/// The elbow's offset from the line from the shoulder to the target, as a unit vector.
fn bend(chain: &Chain, target: Vec3) -> Vec3 {
    let mut frames = vec![Frame::IDENTITY; chain.len()];
    chain.joint_frames(&mut frames);
    let elbow = frames[chain.len() - 1].translation;
    let base = chain.base();
    let line = (target - base).normalize();
    let out = (elbow - base) - line * (elbow - base).dot(line);
    out.normalize_or_zero()
}

/// For targets inside the reach and poles on one side of the limb and then the other: the
/// elbow's bend direction within 10° of the pole's, the effector within tolerance. Returns how
/// many of `cases` did both.
fn poles_on_either_side(arm: fn() -> Chain, cases: usize) -> usize {
    let mut rng = Rng::new(8);
    let mut solver = Solver::new(SolverSettings::default());
    let tolerance = solver.settings.tolerance;
    let mut chain = arm();
    let mut good = 0;
    for _ in 0..cases {
        // A target 0.25–0.5 from the shoulder (the bones are 0.3 and 0.28).
        let target = rng.direction() * rng.range(0.25, 0.5);
        let line = target.normalize();
        let side = line.any_orthonormal_vector();
        let side = Quat::from_axis_angle(line, rng.angle()) * side;
        let mut ok = true;
        for pole_side in [side, -side] {
            let pole = target * 0.5 + pole_side * 0.4;
            let report = solver
                .solve_preferring(&mut chain, target, &Preference::pole(pole))
                .expect("valid");
            let drawn = chain.effector_position().distance(target);
            ok &= report.stop == StopReason::Converged
                && drawn <= tolerance
                && (drawn - report.error).abs() < 1e-6
                && bend(&chain, target).dot(pole_side) > 10f32.to_radians().cos();
        }
        good += usize::from(ok);
    }
    good
}

#[test]
fn the_bend_follows_the_pole_from_side_to_side_with_the_hand_on_its_target() {
    // Measured: 498 of 500 (three hinges and an elbow), 500 of 500 (a ball and an elbow). The
    // pole jumps to the exact opposite side between the two solves, the case where a pull
    // toward it alone would leave the bend where it is.
    let cases = 500;
    let hinges = poles_on_either_side(hinge_arm, cases);
    let ball = poles_on_either_side(ball_arm, cases);
    assert!(
        hinges * 100 >= cases * 98 && ball * 100 >= cases * 98,
        "hinges {hinges}, ball {ball} of {cases}"
    );
}

#[test]
fn a_rest_pull_brings_redundant_joints_home_without_moving_the_effector() {
    // Seven hinges reaching a point: many poses do. From a random start the plain solve ends
    // wherever its steps took it; with the rest pull the angles come back toward zero.
    let mut rng = Rng::new(9);
    let axes = [
        Vec3::Y,
        Vec3::Z,
        Vec3::X,
        Vec3::Z,
        Vec3::Y,
        Vec3::Z,
        Vec3::X,
    ];
    let make = |rng: &mut Rng| {
        let joints = axes
            .iter()
            .enumerate()
            .map(|(i, &axis)| {
                let offset = if i == 0 { Vec3::ZERO } else { Vec3::X * 0.2 };
                Joint::revolute(offset, axis).with_angle(rng.range(-1.0, 1.0))
            })
            .collect();
        Chain::new(joints, Vec3::X * 0.2)
    };
    let norm = |c: &Chain| c.joints.iter().map(|j| j.angle * j.angle).sum::<f32>();
    let mut solver = Solver::new(SolverSettings::default());
    let (mut closer, cases) = (0, 200);
    for _ in 0..cases {
        let start = make(&mut rng);
        let target = rng.direction() * rng.range(0.4, 1.0);
        let mut plain = start.clone();
        let mut pulled = start.clone();
        let a = solver.solve(&mut plain, target).expect("valid");
        let preference = Preference::default().with_rest_pull(0.3);
        let b = solver
            .solve_preferring(&mut pulled, target, &preference)
            .expect("valid");
        if a.converged() {
            assert!(b.converged(), "{b:?}");
            assert!(pulled.effector_position().distance(target) <= solver.settings.tolerance);
            closer += usize::from(norm(&pulled) < 0.8 * norm(&plain));
        }
    }
    assert!(closer * 10 >= cases * 9, "{closer} of {cases} came home");
}

#[test]
fn a_bad_preference_is_refused_and_leaves_the_chain() {
    let mut chain = hinge_arm();
    let before = chain.clone();
    let mut solver = Solver::new(SolverSettings::default());
    for preference in [
        Preference::pole(Vec3::NAN),
        Preference::default().with_rest_pull(2.0),
        Preference {
            pole_joint: Some(9),
            ..Preference::pole(Vec3::Y)
        },
    ] {
        assert_eq!(
            solver.solve_preferring(&mut chain, Vec3::X * 0.4, &preference),
            Err(IkError::InvalidPreference)
        );
        assert_eq!(chain, before);
    }
}
