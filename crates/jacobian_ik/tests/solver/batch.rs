//! `Solver::solve_many` against `Solver::solve` one pair at a time: the same poses and reports to
//! the bit, for arms that run in SIMD lanes and for everything that does not.

use jacobian_ik::glam::{Quat, Vec3};
use jacobian_ik::{
    Chain, Frame, IkError, Joint, Method, SolveReport, Solver, SolverSettings, StopReason,
};

use crate::rng::Rng;

/// A yaw about +Y, then a pitch about +Z per bone in `lengths`, bones along +X: the shape the
/// lanes take (the assignment's arm for three bones).
fn yaw_pitch_arm(lengths: &[f32], root: Frame) -> Chain {
    let mut joints = vec![Joint::revolute(Vec3::ZERO, Vec3::Y)];
    joints.push(Joint::revolute(Vec3::ZERO, Vec3::Z));
    for length in &lengths[..lengths.len() - 1] {
        joints.push(Joint::revolute(Vec3::new(*length, 0.0, 0.0), Vec3::Z));
    }
    let mut chain = Chain::new(joints, Vec3::new(lengths[lengths.len() - 1], 0.0, 0.0));
    chain.root = root;
    chain
}

/// A reachable target: the effector of a random pose.
fn reachable(chain: &mut Chain, rng: &mut Rng) -> Vec3 {
    let start: Vec<f32> = chain.joints.iter().map(|j| j.angle).collect();
    let pose: Vec<f32> = (0..chain.len()).map(|_| rng.angle()).collect();
    chain.set_angles(&pose);
    let target = chain.effector_position();
    chain.set_angles(&start);
    target
}

/// Pairs of every kind: arms of 2–5 joints with random bones and roots from random starts, the
/// assignment's arm tracking (already at its target), general chains, limited and weighted arms,
/// targets out of reach, starts outside `[-π, π]`, and bad input.
fn mixed_cases(count: usize, seed: u64) -> Vec<(Chain, Vec3)> {
    let mut rng = Rng::new(seed);
    (0..count)
        .map(|case| {
            let bones = 1 + case % 4;
            let lengths: Vec<f32> = (0..bones).map(|_| rng.range(0.2, 1.5)).collect();
            let root = Frame::new(
                Vec3::new(
                    rng.range(-3.0, 3.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-3.0, 3.0),
                ),
                Quat::from_axis_angle(rng.direction(), rng.angle()),
            );
            let mut chain = yaw_pitch_arm(&lengths, root);
            let start: Vec<f32> = (0..chain.len()).map(|_| rng.angle()).collect();
            chain.set_angles(&start);
            let mut target = reachable(&mut chain, &mut rng);
            match case % 23 {
                // Tracking: the target where the effector already is.
                3 => target = chain.effector_position(),
                // Out of reach.
                5 => {
                    target = root.transform_point(Vec3::new(0.0, 0.0, 0.0)) + rng.direction() * 9.0
                }
                // General chains: random axes.
                7 => {
                    for joint in &mut chain.joints {
                        joint.axis = rng.direction();
                    }
                }
                // Limits and weights.
                11 => chain.joints[1] = chain.joints[1].with_limits(-1.0, 1.0),
                13 => chain.joints[0] = chain.joints[0].with_weight(0.5),
                // A start far outside [-π, π].
                17 => chain.joints[0].angle = 9.0,
                // Bad input: a NaN target, a NaN angle, a zero axis.
                19 => target = Vec3::new(f32::NAN, 0.0, 0.0),
                20 => chain.joints[1].angle = f32::NAN,
                21 => {
                    let last = chain.len() - 1;
                    chain.joints[last].axis = Vec3::ZERO;
                }
                _ => {}
            }
            (chain, target)
        })
        .collect()
}

/// Whether two solves ended the same, to the bit (errors alike).
pub(crate) fn same_report(
    a: &Result<SolveReport, IkError>,
    b: &Result<SolveReport, IkError>,
) -> bool {
    match (a, b) {
        (Ok(a), Ok(b)) => {
            a.iterations == b.iterations
                && a.stop == b.stop
                && a.error.to_bits() == b.error.to_bits()
                && a.initial_error.to_bits() == b.initial_error.to_bits()
                && a.effector.to_array().map(f32::to_bits)
                    == b.effector.to_array().map(f32::to_bits)
        }
        (Err(a), Err(b)) => a == b,
        _ => false,
    }
}

fn angle_bits(chain: &Chain) -> Vec<u32> {
    chain.joints.iter().map(|j| j.angle.to_bits()).collect()
}

/// Solves `cases` both ways and checks they agree to the bit; returns the reports.
fn check_against_one_by_one(settings: SolverSettings, cases: &[(Chain, Vec3)]) -> Vec<SolveReport> {
    let mut alone: Vec<(Chain, Result<SolveReport, IkError>)> = Vec::new();
    let mut solver = Solver::new(settings);
    for (chain, target) in cases {
        let mut chain = chain.clone();
        let report = solver.solve(&mut chain, *target);
        alone.push((chain, report));
    }

    let mut together: Vec<Chain> = cases.iter().map(|(c, _)| c.clone()).collect();
    let mut reports: Vec<Option<Result<SolveReport, IkError>>> = vec![None; cases.len()];
    let mut solver = Solver::new(settings);
    solver.solve_many(
        together.iter_mut().zip(cases.iter().map(|(_, t)| *t)),
        |index, report| {
            assert!(reports[index].is_none(), "pair {index} reported twice");
            reports[index] = Some(report);
        },
    );
    let mut ok = Vec::new();
    for (index, ((chain, expected), report)) in alone.iter().zip(&reports).enumerate() {
        let report = report
            .as_ref()
            .unwrap_or_else(|| panic!("pair {index} never reported"));
        assert!(
            same_report(report, expected),
            "pair {index}: together {report:?}, alone {expected:?}"
        );
        assert_eq!(
            angle_bits(&together[index]),
            angle_bits(chain),
            "pair {index}: the poses differ"
        );
        if let Ok(report) = report {
            ok.push(*report);
        }
    }
    ok
}

#[test]
fn solve_many_gives_what_solving_one_by_one_gives() {
    let cases = mixed_cases(3_000, 41);
    let reports = check_against_one_by_one(SolverSettings::damped_least_squares(0.1), &cases);
    // The comparison covers what it should: most pairs solve and converge, some do not.
    let converged = reports.iter().filter(|r| r.converged()).count();
    let unreachable = reports
        .iter()
        .filter(|r| r.stop == StopReason::Unreachable)
        .count();
    // Measured: 2,199 of the 2,609 that are not bad input converge, 116 run out of iterations
    // (general chains, arms of one bone), the rest are out of reach.
    assert!(converged > 2_000, "{converged} converged");
    assert!(unreachable > 100, "{unreachable} out of reach");
    assert!(
        reports.len() < cases.len(),
        "the bad input is reported as errors"
    );
}

#[test]
fn the_arm_from_random_starts_converges_in_lanes_as_alone() {
    let mut rng = Rng::new(7);
    let cases: Vec<(Chain, Vec3)> = (0..4_000)
        .map(|_| {
            let mut arm = Chain::arm([1.0, 0.8, 0.6]);
            arm.set_angles(&rng.angles::<4>());
            let target = reachable(&mut arm, &mut rng);
            (arm, target)
        })
        .collect();
    let settings = SolverSettings::damped_least_squares(0.1).with_tolerance(2.4e-4);
    let reports = check_against_one_by_one(settings, &cases);
    assert_eq!(reports.len(), cases.len());
    assert!(reports.iter().all(SolveReport::converged));
}

#[test]
fn budgets_other_methods_and_settings_agree_too() {
    let cases = mixed_cases(600, 5);
    let one_iteration = SolverSettings::damped_least_squares(0.1).with_max_iterations(1);
    let reports = check_against_one_by_one(one_iteration, &cases);
    assert!(
        reports
            .iter()
            .any(|r| r.stop == StopReason::IterationBudget)
    );
    let none = SolverSettings::damped_least_squares(0.1).with_max_iterations(0);
    check_against_one_by_one(none, &cases);
    // Not in lanes: the transpose, a step clamp beyond π, a clamped error.
    check_against_one_by_one(SolverSettings::jacobian_transpose(), &cases);
    let wide = SolverSettings {
        max_angle_step: 4.0,
        ..SolverSettings::damped_least_squares(0.05)
    };
    check_against_one_by_one(wide, &cases);
    let short = SolverSettings {
        max_error_step: 0.2,
        method: Method::DampedLeastSquares,
        ..SolverSettings::default()
    };
    check_against_one_by_one(short, &cases);
}

#[test]
fn bad_settings_are_an_error_for_every_pair() {
    let mut cases = mixed_cases(8, 3);
    // A pair with a problem of its own too, which is reported before the settings' (as alone).
    cases[2].1 = Vec3::NAN;
    let bad = SolverSettings {
        damping: -1.0,
        ..SolverSettings::default()
    };
    let mut solver = Solver::new(bad);
    let before: Vec<Vec<u32>> = cases.iter().map(|(c, _)| angle_bits(c)).collect();
    let targets: Vec<Vec3> = cases.iter().map(|(_, t)| *t).collect();
    let alone: Vec<IkError> = cases
        .iter()
        .map(|(c, t)| {
            Solver::new(bad)
                .solve(&mut c.clone(), *t)
                .expect_err("bad settings")
        })
        .collect();
    assert_eq!(alone[2], IkError::NonFiniteTarget);
    assert_eq!(alone[0], IkError::InvalidSettings);
    let mut errors = 0;
    solver.solve_many(
        cases.iter_mut().map(|(c, _)| c).zip(targets),
        |k, report| {
            assert_eq!(report.expect_err("bad settings"), alone[k], "pair {k}");
            errors += 1;
        },
    );
    assert_eq!(errors, 8);
    let after: Vec<Vec<u32>> = cases.iter().map(|(c, _)| angle_bits(c)).collect();
    assert_eq!(before, after, "nothing was touched");
}
