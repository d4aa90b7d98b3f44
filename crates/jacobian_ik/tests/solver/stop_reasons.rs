//! Stop reasons against independent oracles, for every method: `Converged` means the drawn pose
//! is within tolerance; `Unreachable` means the pose is as close to the target as the chain can
//! get (for a free chain that can stretch in every direction, `|t − base| − reach` from it,
//! worked out in `f64`); `Stalled` means neither. Starts include the saddles (stretched straight
//! away from the target, folded back on itself) and targets go out to the largest coordinate the
//! input check accepts. A chain with limits ends within them whatever its start, and a frozen
//! joint never moves. `PROPTEST_CASES` sets the number of cases (512 by default; a release run
//! of 10⁶ is recorded in RELIABILITY.md).

use core::f32::consts::PI;

use jacobian_ik::glam::{Quat, Vec3};
use jacobian_ik::{
    Chain, Frame, Joint, MAX_COORDINATE, Method, SolveReport, Solver, SolverSettings, StopReason,
    wrap_angle,
};
use proptest::prelude::*;
use proptest::strategy::ValueTree;

use crate::rng::Rng;

/// A chain whose effector can be put anywhere within its reach sphere: a yaw and a pitch at the
/// base, then bones along +X bent by pitches about axes ⟂ X. `general` gives the base a rest
/// rotation and the bones alternating bend axes, so it takes the general path rather than the
/// closed-form arm's.
fn reaching_chain(lengths: &[f32], general: bool, root: Frame) -> Chain {
    let mut joints = vec![
        Joint::revolute(Vec3::ZERO, Vec3::Y),
        Joint::revolute(Vec3::ZERO, Vec3::Z),
    ];
    for (i, &l) in lengths[..lengths.len() - 1].iter().enumerate() {
        let axis = if general && i % 2 == 0 {
            Vec3::Y
        } else {
            Vec3::Z
        };
        joints.push(Joint::revolute(Vec3::new(l, 0.0, 0.0), axis));
    }
    if general {
        // A quarter turn about the bone: the same reach, a frame no fast path recognises.
        joints[2] = joints[2].with_rest(Quat::from_rotation_x(PI / 2.0));
    }
    Chain::new(joints, Vec3::new(lengths[lengths.len() - 1], 0.0, 0.0)).with_root(root)
}

#[derive(Clone, Copy, Debug)]
enum Start {
    Random,
    /// Straight, pointing away from the target: `Jᵀe = 0` at the farthest pose.
    StretchedAway,
    /// Straight, pointing at the target.
    StretchedToward,
    /// The second bone folded back onto the first.
    Folded,
}

#[derive(Clone, Copy, Debug)]
enum Distance {
    /// Inside the reach, at this fraction of it.
    Inside(f32),
    /// Outside, at this multiple of the reach.
    Outside(f32),
    /// At this absolute distance (up to the largest accepted coordinate).
    Far(f32),
}

fn case() -> impl Strategy<Value = (Vec<f32>, bool, Vec3, Vec3, Start, Distance, u64)> {
    (
        prop::collection::vec(0.2f32..1.5, 2..=5),
        any::<bool>(),
        prop_oneof![Just(Vec3::ZERO), (-5.0f32..5.0).prop_map(Vec3::splat)],
        (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0).prop_map(|(x, y, z)| Vec3::new(x, y, z)),
        prop_oneof![
            Just(Start::Random),
            Just(Start::StretchedAway),
            Just(Start::StretchedToward),
            Just(Start::Folded),
        ],
        prop_oneof![
            (0.05f32..0.95).prop_map(Distance::Inside),
            (1.001f32..10.0).prop_map(Distance::Outside),
            (1e3f32..1e6).prop_map(Distance::Far),
            (1e6f32..1e14).prop_map(Distance::Far),
            Just(Distance::Far(MAX_COORDINATE * 0.5)),
        ],
        any::<u64>(),
    )
}

/// The target `distance` from the chain's base, along `direction` (any vector; X if zero).
fn target_for(chain: &Chain, direction: Vec3, distance: Distance) -> Vec3 {
    let direction = direction.try_normalize().unwrap_or(Vec3::X);
    match distance {
        Distance::Inside(f) | Distance::Outside(f) => chain.base() + direction * chain.reach() * f,
        Distance::Far(d) => chain.base() + direction * d,
    }
}

/// Angles that point the (straight) chain's bones along `direction` from its base.
fn pointing(chain: &Chain, direction: Vec3) -> Vec<f32> {
    let local = chain.root.rotation.inverse() * direction;
    let yaw = f32::atan2(-local.z, local.x);
    let pitch = local.y.clamp(-1.0, 1.0).asin();
    let mut angles = vec![0.0; chain.len()];
    angles[0] = yaw;
    angles[1] = pitch;
    angles
}

/// The radius of the hole round the base that the chain cannot reach: a bone longer than all
/// the others together leaves one.
fn inner_radius(lengths: &[f32]) -> f64 {
    let total: f64 = lengths.iter().map(|&l| f64::from(l)).sum();
    let longest = lengths.iter().fold(0.0f64, |m, &l| m.max(f64::from(l)));
    (2.0 * longest - total).max(0.0)
}

/// How far from `target` the closest pose can be: beyond the reach, or inside the hole.
fn closest_possible(chain: &Chain, lengths: &[f32], target: Vec3) -> f64 {
    let d = (target.as_dvec3() - chain.base().as_dvec3()).length();
    (d - f64::from(chain.reach()))
        .max(inner_radius(lengths) - d)
        .max(0.0)
}

/// How much farther from `target` than the closest pose the effector is. Beyond the reach this
/// is worked out in f64 without cancelling the long distances: with `u = t − b`, `w = p − b`,
/// `|u − w| − |u| = (|w|² − 2u·w) / (|u − w| + |u|)`.
fn excess(chain: &Chain, lengths: &[f32], target: Vec3) -> f64 {
    let u = target.as_dvec3() - chain.base().as_dvec3();
    let w = chain.effector_position().as_dvec3() - chain.base().as_dvec3();
    let reach = f64::from(chain.reach());
    if u.length() <= reach {
        return (u - w).length() - closest_possible(chain, lengths, target);
    }
    (w.length_squared() - 2.0 * u.dot(w)) / ((u - w).length() + u.length()) + reach
}

fn settings_for(method: Method) -> SolverSettings {
    SolverSettings {
        method,
        ..SolverSettings::default()
    }
    .with_tolerance(1e-3)
    .with_max_iterations(500)
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(512)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    /// Free chains: the stop reason agrees with the pose the chain is left in, from any start,
    /// for every method.
    #[test]
    fn stop_reasons_agree_with_the_pose(
        (lengths, general, root, direction, start, distance, seed) in case(),
        method in prop::sample::select(Method::ALL.to_vec()),
    ) {
        let outcome = free_case(&lengths, general, root, direction, start, distance, seed, method);
        prop_assume!(outcome.is_some(), "the target is beyond the largest coordinate");
        check_truthful(&outcome.expect("assumed"))?;
    }

    /// A chain with limits ends within them whatever its start (limited joints start anywhere,
    /// inside or out), and its frozen joints do not move.
    #[test]
    fn limits_hold_from_any_start(
        (lengths, general, root, direction, _start, distance, seed) in case(),
        method in prop::sample::select(Method::ALL.to_vec()),
        limits in prop::collection::vec(proptest::option::of((-2.0f32..1.0, 0.1f32..2.0)), 6),
        frozen in 0usize..8,
    ) {
        let mut chain = reaching_chain(&lengths, general, Frame::new(root, Quat::IDENTITY));
        let target = target_for(&chain, direction, distance);
        let mut rng = Rng::new(seed);
        for (i, joint) in chain.joints.iter_mut().enumerate() {
            joint.angle = rng.angle();
            if let Some((min, width)) = limits[i] {
                joint.limits = Some(jacobian_ik::AngleLimits::new(min, min + width));
            }
            if i == frozen {
                joint.weight = 0.0;
            }
        }
        let start = chain.clone();
        let report = Solver::new(settings_for(method)).solve(&mut chain, target).expect("finite input");
        for (i, (joint, before)) in chain.joints.iter().zip(&start.joints).enumerate() {
            if joint.weight == 0.0 {
                prop_assert!(
                    (wrap_angle(joint.angle - before.angle)).abs() < 1e-6,
                    "frozen joint {i} moved from {} to {}", before.angle, joint.angle
                );
            } else if let Some(l) = joint.limits {
                prop_assert!(l.contains(joint.angle), "joint {i} at {} outside {l:?}: {report:?}", joint.angle);
            }
        }
        let error = chain.effector_position().distance(target);
        if report.stop == StopReason::Converged {
            prop_assert!(error <= 1e-3 + 1e-6 * target.length(), "{report:?}, {error} away");
        }
    }
}

/// One free chain's solve and what the oracle says of its pose.
#[derive(Debug)]
struct FreeOutcome {
    report: SolveReport,
    /// The drawn pose's distance to the target, in f64.
    error: f64,
    /// How far the target is beyond the reach (0 inside).
    bound: f64,
    /// The drawn pose's distance to the target less `bound` (see [`excess`]).
    excess: f64,
    tolerance: f64,
    /// Rounding of the pose's f32 coordinates.
    rounding: f64,
    /// Whether the target is well inside the reach.
    inside: bool,
}

#[allow(clippy::too_many_arguments)]
fn free_case(
    lengths: &[f32],
    general: bool,
    root: Vec3,
    direction: Vec3,
    start: Start,
    distance: Distance,
    seed: u64,
    method: Method,
) -> Option<FreeOutcome> {
    let root = Frame::new(root, Quat::from_rotation_y(seed as f32 % 7.0));
    let mut chain = reaching_chain(lengths, general, root);
    let reach = chain.reach();
    let base = chain.base();
    let target = target_for(&chain, direction, distance);
    if target.abs().max_element() > MAX_COORDINATE {
        return None;
    }
    let angles: Vec<f32> = match start {
        Start::Random => {
            let mut rng = Rng::new(seed);
            (0..chain.len()).map(|_| rng.angle()).collect()
        }
        Start::StretchedAway => pointing(&chain, -(target - base).normalize()),
        Start::StretchedToward => pointing(&chain, (target - base).normalize()),
        Start::Folded => {
            let mut a = pointing(&chain, (target - base).normalize());
            a[2] = PI;
            a
        }
    };
    chain.set_angles(&angles);
    let settings = settings_for(method);
    let report = Solver::new(settings)
        .solve(&mut chain, target)
        .expect("finite input");
    let effector = chain.effector_position().as_dvec3();
    Some(FreeOutcome {
        report,
        error: (target.as_dvec3() - effector).length(),
        bound: closest_possible(&chain, lengths, target),
        excess: excess(&chain, lengths, target),
        tolerance: f64::from(settings.tolerance),
        rounding: 1e-5 * f64::from(1.0 + reach + base.abs().max_element()),
        inside: {
            let d = f64::from((target - base).length());
            d < f64::from(reach) * 0.999 && d > inner_radius(lengths) + 1e-3 * f64::from(reach)
        },
    })
}

/// The stop reason tells the truth about the pose. A pose within rounding of a threshold may
/// be called either side of it: "possibly" allows the rounding, "surely" takes it away.
fn check_truthful(o: &FreeOutcome) -> Result<(), TestCaseError> {
    let possibly_within = o.error <= o.tolerance + o.rounding;
    let surely_within = o.error <= o.tolerance - o.rounding;
    let possibly_closest = o.excess <= o.tolerance + o.rounding;
    let surely_closest = o.excess <= o.tolerance - o.rounding;
    match o.report.stop {
        StopReason::Converged => prop_assert!(possibly_within, "Converged but {o:?}"),
        StopReason::Unreachable => {
            prop_assert!(!surely_within, "Unreachable within tolerance: {o:?}");
            prop_assert!(possibly_closest, "Unreachable, not the closest pose: {o:?}");
        }
        StopReason::Stalled | StopReason::IterationBudget => {
            prop_assert!(
                !surely_within && !surely_closest,
                "{:?} at a pose that is there: {o:?}",
                o.report.stop
            );
        }
    }
    Ok(())
}

/// The solve got there: a reachable target converged, an unreachable one ends at the closest
/// pose.
fn check_arrived(o: &FreeOutcome) -> Result<(), TestCaseError> {
    if o.bound > o.tolerance {
        prop_assert_eq!(o.report.stop, StopReason::Unreachable, "{:?}", o);
    } else if o.bound == 0.0 && o.inside {
        prop_assert_eq!(o.report.stop, StopReason::Converged, "{:?}", o);
    }
    Ok(())
}

/// How often a free chain gets there (a reachable target converged, an unreachable one at the
/// closest pose) within 500 iterations, over the same 1,000 deterministic cases each run: the
/// closed-form arm solved by damped least squares nearly always does.
/// How many of the same 1,000 deterministic cases a method gets there on one kind of chain.
fn arrival_rate(general: bool, method: Method) -> (u32, u32) {
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let (mut arrived, mut total) = (0, 0);
    while total < 1_000 {
        let (lengths, _, root, direction, start, distance, seed) =
            case().new_tree(&mut runner).expect("a case").current();
        let outcome = free_case(
            &lengths, general, root, direction, start, distance, seed, method,
        );
        let Some(outcome) = outcome else { continue };
        total += 1;
        check_truthful(&outcome).expect("the stop reason tells the truth");
        arrived += u32::from(check_arrived(&outcome).is_ok());
    }
    (arrived, total)
}

#[test]
fn damped_least_squares_gets_the_arm_there() {
    let (arrived, total) = arrival_rate(false, Method::DampedLeastSquares);
    assert!(arrived >= 990, "{arrived} of {total} got there");
}

/// The rates RELIABILITY.md records, for every method on both kinds of chain (printed; run with
/// `--nocapture` to see them). Each stop reason is checked as it goes; no rate is asserted but
/// the arm's above.
#[test]
fn arrival_rates_of_every_method() {
    for general in [false, true] {
        for method in Method::ALL {
            let (arrived, total) = arrival_rate(general, method);
            let chain = if general {
                "general chain"
            } else {
                "closed-form arm"
            };
            println!(
                "{chain:16} {:34} {arrived:5} of {total} got there",
                method.name()
            );
            assert!(arrived > 0, "{chain} {method:?}: none of {total} got there");
        }
    }
}
