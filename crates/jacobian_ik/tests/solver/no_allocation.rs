//! After the first solve, solving allocates nothing: counted by a global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use jacobian_ik::glam::Vec3;
use jacobian_ik::{Chain, Joint, Method, Solver, SolverSettings};

use crate::finite_differences::random_chain;
use crate::rng::Rng;

struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards every call to the system allocator unchanged; it only counts.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

#[test]
fn steady_state_solves_do_not_allocate() {
    let mut rng = Rng::new(30);
    let mut chains: Vec<Chain> = (0..20)
        .map(|i| random_chain(&mut rng, 1 + i % 16))
        .collect();
    chains.push(Chain::arm([1.0, 0.8, 0.6]));
    // Ball joints, limited and free, with a hinge between them.
    chains.push(Chain::new(
        vec![
            Joint::ball(Vec3::ZERO, Vec3::X)
                .with_swing(1.5)
                .with_limits(-0.5, 0.5),
            Joint::revolute(Vec3::X, Vec3::Z).with_limits(0.0, 2.5),
            Joint::ball(Vec3::X, Vec3::X),
        ],
        Vec3::X * 0.5,
    ));
    let targets: Vec<Vec3> = (0..200)
        .map(|_| rng.direction() * rng.range(0.0, 10.0))
        .collect();
    for method in [Method::DampedLeastSquares, Method::JacobianTranspose] {
        let mut solver = Solver::new(SolverSettings {
            method,
            ..SolverSettings::default()
        });
        // The first solve of the longest chain sizes the workspace.
        solver
            .solve(&mut chains[15], Vec3::X)
            .expect("finite input");
        solver
            .solve(&mut chains[21], Vec3::X)
            .expect("finite input");
        let before = allocations();
        for (i, target) in targets.iter().enumerate() {
            let chain = &mut chains[i % 22];
            solver.solve(chain, *target).expect("finite input");
        }
        let during = allocations() - before;
        assert_eq!(
            during, 0,
            "{method:?}: {during} allocations in 200 warm solves"
        );
    }
}

#[test]
fn warm_batches_do_not_allocate() {
    let mut rng = Rng::new(32);
    let mut chains: Vec<Chain> = (0..12)
        .map(|i| random_chain(&mut rng, 1 + i % 16))
        .collect();
    chains.extend((0..60).map(|_| {
        let mut arm = Chain::arm([1.0, 0.8, 0.6]);
        arm.set_angles(&rng.angles::<4>());
        arm
    }));
    let targets: Vec<Vec3> = (0..chains.len())
        .map(|_| rng.direction() * rng.range(0.0, 3.0))
        .collect();
    let mut solver = Solver::new(SolverSettings::damped_least_squares(0.1));
    let mut solved = 0;
    let mut batch = |solver: &mut Solver, chains: &mut [Chain]| {
        solver.solve_many(
            chains.iter_mut().zip(targets.iter().copied()),
            |_, report| {
                solved += usize::from(report.is_ok());
            },
        );
    };
    batch(&mut solver, &mut chains);
    let before = allocations();
    batch(&mut solver, &mut chains);
    let during = allocations() - before;
    assert_eq!(
        during,
        0,
        "{during} allocations in a warm batch of {}",
        chains.len()
    );
    assert_eq!(solved, 2 * chains.len());
}

#[test]
fn steady_state_skeleton_solves_do_not_allocate_with_dls_or_jt() {
    use jacobian_ik::glam::Quat;
    use jacobian_ik::{Goal, Skeleton, SkeletonSolver};

    let mut rng = Rng::new(31);
    for method in [Method::DampedLeastSquares, Method::JacobianTranspose] {
        let mut solver = SkeletonSolver::new(SolverSettings {
            method,
            max_iterations: 20,
            ..SolverSettings::default()
        });
        let mut skeleton = Skeleton::double_y_shape();
        skeleton.joints[3] = skeleton.joints[3].with_limits(-0.2, 0.2);
        let goals = |rng: &mut Rng| -> Vec<Goal> {
            (0..4)
                .map(|k| {
                    let p = rng.direction() * rng.range(0.0, 3.0);
                    if k == 0 {
                        Goal::pose(p, Quat::from_rotation_y(rng.angle()))
                    } else {
                        Goal::position(p)
                    }
                })
                .collect()
        };
        let sets: Vec<Vec<Goal>> = (0..50).map(|_| goals(&mut rng)).collect();
        solver.solve(&mut skeleton, &sets[0]).expect("finite input");
        let before = allocations();
        for goals in &sets {
            solver.solve(&mut skeleton, goals).expect("finite input");
        }
        let during = allocations() - before;
        assert_eq!(
            during, 0,
            "{method:?}: {during} allocations in 50 warm solves"
        );
    }
}

#[test]
fn steady_state_pose_solves_of_a_chain_do_not_allocate() {
    use jacobian_ik::{Chain, Goal};

    // 6D goals on the Panda, with restarts: the chain is solved as a one-effector skeleton whose
    // storage the solver keeps.
    let mut rng = Rng::new(32);
    let mut solver = Solver::new(
        SolverSettings::default()
            .with_max_iterations(20)
            .with_restarts(4),
    );
    let mut panda = Chain::panda();
    let goals: Vec<Goal> = (0..50)
        .map(|_| {
            let mut posed = Chain::panda();
            let angles: Vec<f32> = posed.joints.iter().map(|_| rng.range(-1.0, 1.0)).collect();
            posed.set_angles(&angles);
            let aim = posed.effector_frame();
            Goal::pose(aim.translation, aim.rotation).with_angle_tolerance(1e-4)
        })
        .collect();
    solver
        .solve_pose(&mut panda, &goals[0])
        .expect("finite input");
    let before = allocations();
    for goal in &goals {
        solver.solve_pose(&mut panda, goal).expect("finite input");
    }
    let during = allocations() - before;
    assert_eq!(during, 0, "{during} allocations in 50 warm pose solves");
}
