//! `Solver::solve_many_preferring` against `Solver::solve_preferring` one limb at a time: the
//! same poses and reports to the bit, for the limbs its SIMD lanes take (a ball and a hinge in
//! closed form) and for everything they hand back or never take, over several solves in a row
//! (a ball's sign and an elbow's angle are carried from one solve to the next).

use jacobian_ik::glam::{Quat, Vec3};
use jacobian_ik::{Chain, IkError, Joint, Preference, SolveReport, Solver, SolverSettings};

use crate::batch::same_report;
use crate::rng::Rng;
use crate::two_bone::{random_hinge_pair, random_limb, random_rotation};

/// A case's chain, target and preference.
type Case = (Chain, Vec3, Preference);

/// Limbs of every kind the lanes meet: random ball-and-hinge limbs and hinge pairs (arbitrary
/// frames, limits or none) to reachable targets with a pole or a kept bend, most of which the
/// lanes take; and, for the lanes to hand back or never take: targets out of reach or inside the
/// inner reach, on the base, on the limb's line; balls with a swing cone their turn may pass,
/// with a twist range; elbows whose limits bind; poles on the line; other shapes (a lone ball,
/// a hinge pair, three joints), other preferences, and bad input.
fn cases(count: usize, seed: u64) -> Vec<Case> {
    let mut rng = Rng::new(seed);
    (0..count)
        .map(|case| {
            // Every fourth a hinge pair (the other kernel), the rest a ball and a hinge.
            let pair = case % 4 == 3;
            let mut chain = if pair {
                random_hinge_pair(&mut rng)
            } else {
                random_limb(&mut rng)
            };
            let mut pose = |chain: &mut Chain| {
                chain.joints[0] = chain.joints[0].with_rotation(random_rotation(&mut rng));
                for joint in &mut chain.joints {
                    joint.angle = joint.admissible_angle(rng.angle());
                }
            };
            pose(&mut chain);
            let mut posed = chain.clone();
            pose(&mut posed);
            let base = chain.base();
            let mut target = posed.effector_position();
            let mut preference = if case % 2 == 0 {
                Preference::pole(base + rng.direction())
            } else {
                Preference::keeping_bend()
            };
            match case % 29 {
                3 => target = base + rng.direction() * chain.reach() * rng.range(1.05, 2.0),
                5 => target = base + rng.direction() * chain.inner_reach() * 0.5,
                7 => target = base,
                9 => chain.joints[0] = chain.joints[0].with_swing(rng.range(0.2, 1.5)),
                11 => chain.joints[0] = chain.joints[0].with_limits(-0.5, 0.5),
                13 => chain.joints[1] = chain.joints[1].with_limits(-0.3, -0.1),
                15 => preference = Preference::pole(target + (target - base) * 0.5),
                17 => chain = Chain::new(vec![Joint::ball(Vec3::ZERO, Vec3::Y)], Vec3::Y * 0.3),
                19 => {
                    let hinge = Joint::revolute(Vec3::Y * 0.4, Vec3::Z);
                    chain = Chain::new(vec![Joint::revolute(Vec3::ZERO, Vec3::Z), hinge], Vec3::Y);
                }
                21 => {
                    let wrist = Joint::revolute(chain.effector, rng.direction());
                    chain.joints.push(wrist);
                    chain.effector = Vec3::X * 0.1;
                }
                23 => preference = Preference::keeping_bend().with_rest_pull(0.5),
                25 => target = Vec3::new(f32::NAN, 0.0, 0.0),
                27 => chain.joints[1].angle = f32::INFINITY,
                28 => preference = Preference::pole(Vec3::splat(f32::NAN)),
                _ => {}
            }
            if case % 31 == 4 && chain.len() == 2 {
                // A straight limb reaching along its own line.
                chain.joints[1].angle = 0.0;
                target = chain.effector_position();
            }
            (chain, target, preference)
        })
        .collect()
}

/// Every joint's angle and rotation, as bits.
fn pose_bits(chain: &Chain) -> Vec<[u32; 5]> {
    chain
        .joints
        .iter()
        .map(|j| {
            let q = j.turn().to_array().map(f32::to_bits);
            [j.angle.to_bits(), q[0], q[1], q[2], q[3]]
        })
        .collect()
}

/// Solves `cases` one by one and four at a time, `rounds` times in a row (each round's targets
/// moved a little), checks both ways agree to the bit, and returns the reports.
fn check_against_one_by_one(cases: &[Case], rounds: usize) -> Vec<SolveReport> {
    let settings = SolverSettings {
        tolerance: 1e-5,
        ..SolverSettings::default()
    };
    let mut alone: Vec<Chain> = cases.iter().map(|(c, ..)| c.clone()).collect();
    let mut together = alone.clone();
    let (mut one, mut many) = (Solver::new(settings), Solver::new(settings));
    let mut ok = Vec::new();
    for round in 0..rounds {
        let shift = Vec3::new(0.01, -0.02, 0.015) * round as f32;
        let targets: Vec<Vec3> = cases.iter().map(|(_, t, _)| *t + shift).collect();
        let expected: Vec<_> = alone
            .iter_mut()
            .zip(cases.iter().zip(&targets))
            .map(|(chain, ((_, _, preference), &target))| {
                one.solve_preferring(chain, target, preference)
            })
            .collect();
        let mut reports: Vec<Option<Result<SolveReport, IkError>>> = vec![None; cases.len()];
        let triples = together
            .iter_mut()
            .zip(cases.iter().zip(&targets))
            .map(|(chain, ((_, _, preference), &target))| (chain, target, preference));
        many.solve_many_preferring(triples, |index, report| {
            assert!(reports[index].is_none(), "limb {index} reported twice");
            reports[index] = Some(report);
        });
        for (index, (report, expected)) in reports.iter().zip(&expected).enumerate() {
            let report = report
                .as_ref()
                .unwrap_or_else(|| panic!("round {round}, limb {index}: never reported"));
            assert!(
                same_report(report, expected),
                "round {round}, limb {index}: four at a time {report:?}, alone {expected:?}"
            );
            assert_eq!(
                pose_bits(&together[index]),
                pose_bits(&alone[index]),
                "round {round}, limb {index}: the poses differ"
            );
            if let Ok(report) = report {
                ok.push(*report);
            }
        }
    }
    ok
}

#[test]
fn limbs_four_at_a_time_end_as_they_do_alone() {
    let cases = cases(2_000, 61);
    let reports = check_against_one_by_one(&cases, 4);
    // What the comparison covers: closed-form passes that converge (the lanes' work), limbs out
    // of reach, iterative solves (shapes and limbs the closed form hands on), and errors.
    let one_pass = reports
        .iter()
        .filter(|r| r.iterations == 1 && r.converged())
        .count();
    let unreachable = reports
        .iter()
        .filter(|r| r.stop == jacobian_ik::StopReason::Unreachable)
        .count();
    let iterative = reports.iter().filter(|r| r.iterations > 1).count();
    // Measured: 3,835 one-pass convergences, 1,268 out of reach, 924 iterative solves in 7,192
    // reports of 8,000 solves (the targets' shifts carry some out of reach).
    assert!(one_pass > 3_000, "{one_pass} converged in one pass");
    assert!(unreachable > 200, "{unreachable} out of reach");
    assert!(iterative > 200, "{iterative} iterative solves");
    assert!(reports.len() < 4 * cases.len(), "bad input is reported");
}

#[test]
fn a_batch_of_fewer_than_four_and_a_single_limb_agree_too() {
    for count in 1..=7 {
        let cases = cases(count, 70 + count as u64);
        check_against_one_by_one(&cases, 3);
    }
}

/// The lanes' limbs turned the same, however many solves they come back for: a limb tracking a
/// target round a circle, in lanes with three others, comes back to the same pose each lap
/// (to rounding) and keeps its ball's quaternion on one side (no sign flip from one solve to the
/// next).
#[test]
fn a_tracking_limb_in_lanes_comes_back_to_its_pose_each_lap() {
    let mut rng = Rng::new(90);
    let mut limbs: Vec<Chain> = (0..4)
        .map(|_| {
            let mut limb = random_limb(&mut rng);
            limb.joints[1].limits = None;
            limb
        })
        .collect();
    let centres: Vec<Vec3> = limbs.iter().map(Chain::base).collect();
    let radius: Vec<f32> = limbs.iter().map(|l| 0.6 * l.reach()).collect();
    let keep = Preference::keeping_bend();
    let mut solver = Solver::default();
    let mut laps: Vec<Vec<Quat>> = vec![Vec::new(); 4];
    for step in 0..=240 {
        let phase = step as f32 / 60.0 * core::f32::consts::TAU;
        let targets: Vec<Vec3> = (0..4)
            .map(|i| centres[i] + Vec3::new(phase.cos(), 0.4, phase.sin()) * radius[i])
            .collect();
        let before: Vec<Quat> = limbs.iter().map(|l| l.joints[0].turn()).collect();
        solver.solve_many_preferring(
            limbs.iter_mut().zip(&targets).map(|(l, &t)| (l, t, &keep)),
            |index, report| assert!(report.unwrap().converged(), "limb {index}, step {step}"),
        );
        for (i, limb) in limbs.iter().enumerate() {
            let now = limb.joints[0].turn();
            assert!(
                now.dot(before[i]) > 0.0,
                "limb {i}, step {step}: the sign flipped"
            );
            if step % 60 == 0 {
                laps[i].push(now);
            }
        }
    }
    for (i, lap) in laps.iter().enumerate() {
        for &q in &lap[1..] {
            // By components (`angle_between` reads one rounding of the dot product as 7e-4 rad),
            // either sign: a lap of the line round the cone may take the quaternion's path from
            // `q` to `-q` (the same rotation), one step at a time without a flip.
            let drift = (q - lap[0]).length().min((q + lap[0]).length());
            assert!(drift < 1e-5, "limb {i} drifted {drift}");
        }
    }
}
