//! Real serial arms: the Universal Robots UR5 and the Franka Panda from their published
//! Denavit–Hartenberg tables and limits (`Chain::ur5`, `Chain::panda`), and the left arm of the
//! `k` crate's own `urdf/sample.urdf` (6 joints), read by `k` and converted joint by joint.
//! Each arm gets random targets it can reach (the tool frame of random angles within the
//! limits) and random starts within the limits; every method of `jacobian_ik` and `k`'s
//! `JacobianIkSolver` solve the same cases in one process, position only and 6D (position and
//! orientation). Whether a case is reached is checked on the pose each solver leaves, by our
//! forward kinematics (which agrees with `k`'s, printed per arm), not on its report.
//!
//! Our rows use the default settings (100 iterations, 3 restarts) but for the last, which gives
//! damped least squares 16 restarts of 50 iterations.
//!
//! `cargo bench -p ik_bench --bench arms [-- CASES]` (5,000 cases per arm by default).

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use ik_bench::{Lcg, pretty};
use jacobian_ik::glam::{DQuat, DVec3, Vec3};
use jacobian_ik::{Chain, Frame, Goal, Joint, Method, Solver, SolverSettings};
use k::nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use k::{Constraints, InverseKinematicsSolver, JointType, NodeBuilder, SerialChain};

/// Position tolerance, as a share of the arm's reach.
const TOLERANCE: f32 = 1e-4;
/// Orientation tolerance of the 6D goals, radians.
const ANGLE_TOLERANCE: f32 = 1e-4;

struct Case {
    start: Vec<f32>,
    goal: Frame,
}

/// `count` cases: targets from random angles within the limits, starts likewise.
fn cases(chain: &Chain, count: usize, seed: u64) -> Vec<Case> {
    let mut rng = Lcg(seed);
    let mut posed = chain.clone();
    let random = |rng: &mut Lcg| -> Vec<f32> {
        chain
            .joints
            .iter()
            .map(|j| match j.limits {
                _ if j.is_fixed() => j.angle,
                Some(l) => l.min + (l.max - l.min) * 0.5 * (rng.uniform() + 1.0),
                None => rng.uniform() * core::f32::consts::PI,
            })
            .collect()
    };
    (0..count)
        .map(|_| {
            posed.set_angles(&random(&mut rng));
            let goal = posed.effector_frame();
            Case {
                start: random(&mut rng),
                goal,
            }
        })
        .collect()
}

/// How far `chain`'s tool frame is from `goal`: distance, and angle (radians), in `f64`.
fn miss(chain: &Chain, goal: &Frame) -> (f64, f64) {
    let at = chain.effector_frame();
    let distance = at
        .translation
        .as_dvec3()
        .distance(goal.translation.as_dvec3());
    // From the vector part of the relative rotation: `acos` of the dot product cannot resolve
    // angles below ~1e-3 rad from `f32` quaternions.
    let turn = at.rotation.as_dquat().inverse() * goal.rotation.as_dquat();
    let angle = 2.0
        * DVec3::new(turn.x, turn.y, turn.z)
            .length()
            .atan2(turn.w.abs());
    (distance, angle)
}

struct Row {
    solver: String,
    reached: usize,
    cases: usize,
    median: Duration,
    p99: Duration,
    iterations: f64,
}

/// Solves every case with `solve` (which leaves its angles in `chain`), timing each, and counts
/// the cases whose pose is within tolerance.
fn run(
    solver: &str,
    chain: &mut Chain,
    cases: &[Case],
    six_d: bool,
    mut solve: impl FnMut(&mut Chain, &Case) -> u32,
) -> Row {
    let tolerance = f64::from(TOLERANCE * chain.reach());
    for case in cases.iter().take(50) {
        solve(chain, case);
    }
    let mut times = Vec::with_capacity(cases.len());
    let (mut reached, mut iterations) = (0, 0u64);
    for case in cases {
        let start = Instant::now();
        iterations += u64::from(black_box(solve(chain, black_box(case))));
        times.push(start.elapsed());
        let (distance, angle) = miss(chain, &case.goal);
        if distance <= tolerance && (!six_d || angle <= f64::from(ANGLE_TOLERANCE)) {
            reached += 1;
        }
    }
    times.sort_unstable();
    Row {
        solver: solver.to_owned(),
        reached,
        cases: cases.len(),
        median: times[times.len() / 2],
        p99: times[times.len() * 99 / 100],
        iterations: iterations as f64 / cases.len() as f64,
    }
}

/// The same arm in `k`: a node per joint (its offset, rest rotation, axis and limits), then a
/// fixed node for the tool frame.
fn to_k(chain: &Chain) -> SerialChain<f64> {
    let iso = |f: Frame| {
        let (t, q) = (f.translation.as_dvec3(), f.rotation.as_dquat());
        (
            Translation3::new(t.x, t.y, t.z),
            UnitQuaternion::from_quaternion(k::nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)),
        )
    };
    let mut nodes: Vec<k::Node<f64>> = Vec::new();
    for (i, joint) in chain.joints.iter().enumerate() {
        let (t, r) = iso(Frame::new(joint.offset, joint.rest));
        let a = joint.axis.as_dvec3();
        let mut builder = NodeBuilder::new()
            .name(&format!("j{i}"))
            .translation(t)
            .rotation(r)
            .joint_type(JointType::Rotational {
                axis: k::nalgebra::Unit::new_normalize(Vector3::new(a.x, a.y, a.z)),
            });
        if let Some(l) = joint.limits {
            builder = builder.limits(Some(k::joint::Range::new(
                f64::from(l.min),
                f64::from(l.max),
            )));
        }
        nodes.push(builder.finalize().into());
    }
    let (t, r) = iso(Frame::new(chain.effector, chain.effector_rotation));
    let tip: k::Node<f64> = NodeBuilder::new()
        .name("tool")
        .translation(t)
        .rotation(r)
        .joint_type(JointType::Fixed)
        .finalize()
        .into();
    nodes.push(tip);
    for pair in nodes.windows(2) {
        pair[1].set_parent(&pair[0]);
    }
    let root = Isometry3::from_parts(iso(chain.root).0, iso(chain.root).1);
    nodes[0].set_origin(root * nodes[0].origin());
    SerialChain::new_unchecked(k::Chain::from_root(nodes[0].clone()))
}

/// Where `k`'s sample robot description is: in its package, in Cargo's registry.
fn sample_urdf() -> Option<PathBuf> {
    let home = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")))?;
    let registry = std::fs::read_dir(home.join("registry/src")).ok()?;
    registry
        .filter_map(Result::ok)
        .map(|dir| dir.path().join("k-0.32.0/urdf/sample.urdf"))
        .find(|p| p.is_file())
}

/// The left arm of `k`'s sample robot as `k` reads it, and the same joints as our chain (a
/// fixed joint where `k` has one): offsets, rotations, axes and limits from `k`'s nodes.
fn k_sample_arm(path: &PathBuf) -> (Chain, SerialChain<f64>) {
    let robot = k::Chain::<f64>::from_urdf_file(path).expect("k reads its own sample");
    let end = robot
        .find("l_wrist_pitch")
        .expect("the sample's left wrist");
    let arm = SerialChain::from_end(end);
    let mut joints = Vec::new();
    for node in arm.iter() {
        let joint = node.joint();
        let origin = joint.origin();
        let t = origin.translation.vector;
        let q = origin.rotation.quaternion();
        let offset = DVec3::new(t.x, t.y, t.z).as_vec3();
        let rest = DQuat::from_xyzw(q.i, q.j, q.k, q.w).as_quat();
        match joint.joint_type {
            JointType::Rotational { axis } => {
                let mut ours =
                    Joint::revolute(offset, DVec3::new(axis.x, axis.y, axis.z).as_vec3())
                        .with_rest(rest);
                if let Some(l) = &joint.limits {
                    ours = ours.with_limits(l.min as f32, l.max as f32);
                }
                joints.push(ours);
            }
            JointType::Fixed => joints.push(Joint::fixed(offset, rest)),
            JointType::Linear { .. } => panic!("the sample's left arm has no prismatic joints"),
        }
    }
    // The effector is the last joint's frame itself, as `k`'s `end_transform`.
    (Chain::new(joints, Vec3::ZERO), arm)
}

/// The angles of the joints `k` moves (ours but the fixed ones), as `k` takes them.
fn movable(chain: &Chain) -> Vec<f64> {
    (chain.joints.iter())
        .filter(|j| !j.is_fixed())
        .map(|j| f64::from(j.angle))
        .collect()
}

/// Largest tool-frame difference between our forward kinematics and `k`'s over random poses.
fn fk_agreement(chain: &Chain, arm: &SerialChain<f64>, cases: &[Case]) -> f64 {
    let mut ours = chain.clone();
    let mut worst = 0.0f64;
    for case in cases.iter().take(200) {
        ours.set_angles(&case.start);
        arm.set_joint_positions_unchecked(&movable(&ours));
        let end = arm.end_transform().translation.vector;
        let p = ours.effector_position().as_dvec3();
        worst = worst.max((DVec3::new(end.x, end.y, end.z) - p).length());
    }
    worst
}

fn main() {
    let count = ik_bench::count_arg(5_000);
    let mut arms: Vec<(&str, Chain, SerialChain<f64>)> = Vec::new();
    match sample_urdf() {
        Some(path) => {
            let (chain, arm) = k_sample_arm(&path);
            arms.push(("k sample arm (left, 6)", chain, arm));
        }
        None => println!("k's urdf/sample.urdf not found in Cargo's registry: its arm is left out"),
    }
    for (name, chain) in [("UR5 (6)", Chain::ur5()), ("Panda (7)", Chain::panda())] {
        let arm = to_k(&chain);
        arms.push((name, chain, arm));
    }

    println!(
        "\n{count} random reachable targets and starts within the limits per arm; tolerance {TOLERANCE:.0e} × reach, 6D also {ANGLE_TOLERANCE:.0e} rad\n"
    );
    let mut table = Vec::new();
    for (seed, (name, chain, arm)) in arms.iter().enumerate() {
        let cases = cases(chain, count, 17 + seed as u64);
        println!(
            "{name}: reach {:.3} m, forward kinematics agree with k's to {:.1e} m",
            chain.reach(),
            fk_agreement(chain, arm, &cases)
        );
        let tolerance = TOLERANCE * chain.reach();
        for six_d in [false, true] {
            let mut rows = Vec::new();
            let defaults = Method::ALL.map(|method| {
                let settings = SolverSettings {
                    method,
                    ..SolverSettings::default()
                };
                (method.name().to_owned(), settings)
            });
            let many_restarts = (
                "damped least squares, 50 iterations × 17 attempts".to_owned(),
                SolverSettings::default()
                    .with_max_iterations(50)
                    .with_restarts(16),
            );
            for (label, settings) in defaults.into_iter().chain([many_restarts]) {
                let mut solver = Solver::new(settings.with_tolerance(tolerance));
                let mut ours = chain.clone();
                rows.push(run(&label, &mut ours, &cases, six_d, |c, case| {
                    c.set_angles(&case.start);
                    let goal = if six_d {
                        Goal::pose(case.goal.translation, case.goal.rotation)
                            .with_rotation_weight(chain.reach())
                            .with_angle_tolerance(ANGLE_TOLERANCE)
                    } else {
                        Goal::position(case.goal.translation)
                    };
                    solver.solve_pose(c, &goal).map_or(0, |r| r.iterations)
                }));
            }
            let solver = k::JacobianIkSolver::new(
                f64::from(tolerance),
                f64::from(ANGLE_TOLERANCE),
                1.0,
                100,
            );
            let constraints = if six_d {
                Constraints::default()
            } else {
                Constraints {
                    rotation_x: false,
                    rotation_y: false,
                    rotation_z: false,
                    ..Constraints::default()
                }
            };
            let mut ours = chain.clone();
            rows.push(run("k 0.32", &mut ours, &cases, six_d, |c, case| {
                c.set_angles(&case.start);
                arm.set_joint_positions_clamped(&movable(c));
                let (t, q) = (
                    case.goal.translation.as_dvec3(),
                    case.goal.rotation.as_dquat(),
                );
                let target = Isometry3::from_parts(
                    Translation3::new(t.x, t.y, t.z),
                    UnitQuaternion::from_quaternion(k::nalgebra::Quaternion::new(
                        q.w, q.x, q.y, q.z,
                    )),
                );
                let _ = solver.solve_with_constraints(arm, &target, &constraints);
                let solved = arm.joint_positions();
                let mut it = solved.iter();
                for joint in &mut c.joints {
                    if !joint.is_fixed()
                        && let Some(&a) = it.next()
                    {
                        joint.angle = a as f32;
                    }
                }
                0
            }));
            table.push((name, six_d, rows));
        }
    }

    println!(
        "\n| arm | goal | solver | reached | median | p99 | mean iterations | median vs k |\n|---|---|---|---|---|---|---|---|"
    );
    for (name, six_d, rows) in &table {
        let k = rows.last().expect("k's row").median.as_secs_f64();
        for row in rows {
            println!(
                "| {name} | {} | {} | {:.2} % ({}/{}) | {} | {} | {} | {:.2}× |",
                if *six_d { "6D" } else { "position" },
                row.solver,
                100.0 * row.reached as f64 / row.cases as f64,
                row.reached,
                row.cases,
                pretty(row.median),
                pretty(row.p99),
                if row.solver.starts_with('k') {
                    "–".to_owned()
                } else {
                    format!("{:.1}", row.iterations)
                },
                row.median.as_secs_f64() / k
            );
        }
    }
}
