//! Solving the prepared chains: one chunk at a time, the arms that fit the SIMD lanes four at
//! a time, each result recorded in the chain's report.

use bevy::ecs::change_detection::ContiguousMut;
use bevy::prelude::*;
use bevy::tasks::ComputeTaskPool;
use jacobian_ik::{IkError, SolveReport, StopReason};

use super::pass::Pass;
use super::tasks::{Lane, SolveJob, TaskSolvers, TaskWork, chunk_size, run_tasks};
use crate::chain::ChainProblem;
use crate::chain_state::{ChainCold, ChainState};
use crate::execution::IkExecution;
use crate::slots::JointValues;
use crate::{IkChain, IkReport, IkSettings, IkStatus};

/// The most each joint of a layered chain that resumes after the level of detail
/// ([`IkLevelOfDetail`](crate::IkLevelOfDetail)) skipped it turns per solve from its
/// kept pose toward the solved one (radians), until it has caught up: what the target and the
/// animation did meanwhile is made up over a few solves, not in a pop (a pop, in the motion
/// tests, is 0.3 rad in a frame).
pub(crate) const RESUME_TURN: f32 = 0.2;

/// Ends a kept chain's step whose target is within tolerance of where its last solve left the
/// effector: a solve would stop at once, converged, having changed nothing.
pub(crate) fn settle(
    chain: &mut IkChain,
    state: &mut ChainState,
    report: &mut IkReport,
    distance: f32,
) {
    state.solved = false;
    report.status = StopReason::Converged.into();
    report.solved = None;
    report.iterations = 0;
    report.rotation_error = f32::NAN;
    report.error = world_error(chain, state.uniform_scale, distance);
    chain.problem = None;
}

/// Which chains [`solve_chunk`] leaves for later.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Defer {
    /// None: it solves every chain with a target.
    None,
    /// Those that may be solved together with others: they may share joints, or they reach for
    /// a rotation.
    Groupable,
    /// All.
    All,
}

/// How many chains of a pass [`prepare_chains`] left for after the grouping (they may share
/// joints with others, or reach for a rotation): when none, the grouping and the second solve
/// have nothing to look at.
#[derive(Resource)]
pub(crate) struct Deferred<P: Pass>(pub(crate) usize, core::marker::PhantomData<P>);

impl<P: Pass> Default for Deferred<P> {
    fn default() -> Self {
        Self(0, core::marker::PhantomData)
    }
}

pub(crate) fn warn_once(chain: &mut IkChain, problem: ChainProblem) {
    if chain.problem != Some(problem) {
        warn!("{problem}; the chain keeps its last good pose");
        chain.problem = Some(problem);
    }
}

/// What [`solve_chains`] reads and writes on each effector.
pub(crate) type Deferrals = (
    Entity,
    &'static IkSettings,
    &'static mut IkChain,
    &'static mut ChainState,
    &'static mut ChainCold,
    &'static mut IkReport,
);

/// Solves the chains [`prepare_chains`] left for after the grouping that were not grouped, in
/// chunks like the rest (see [`prepare_chains`]).
pub(crate) fn solve_chains<P: Pass>(
    mut effectors: Query<Deferrals, P::Effectors>,
    time: Res<Time>,
    execution: Option<Res<IkExecution>>,
    mut values: ResMut<JointValues<P>>,
    deferred: Res<Deferred<P>>,
    mut solvers: Local<TaskSolvers>,
) {
    if deferred.0 == 0 {
        return;
    }
    let execution = IkExecution::or_default(execution);
    // The effectors' components as slices, table by table (as `prepare_chains` takes them); the
    // private state without marking it changed (a change tick on it is an edit from outside,
    // which the next preparation undoes), the chains and reports marked (as preparing marked
    // them already this step).
    let Ok(tables) = effectors.contiguous_iter_mut() else {
        return;
    };
    let mut jobs: Vec<SolveJob> = Vec::new();
    for (entities, settings, chains, states, colds, reports) in tables {
        let rows = entities
            .iter()
            .zip(settings)
            .zip(ContiguousMut::split(chains).0)
            .zip(ContiguousMut::bypass_change_detection_split(states).0)
            .zip(ContiguousMut::bypass_change_detection_split(colds).0)
            .zip(ContiguousMut::split(reports).0);
        jobs.extend(
            rows.filter(|(((_, state), _), _)| state.deferred && state.target_local.is_some())
                .filter(|((((_, chain), _), _), _)| !chain.grouped)
                .map(
                    |(((((&effector, settings), chain), state), cold), report)| {
                        SolveJob::new(effector, settings, chain, state, cold, report)
                    },
                ),
        );
    }
    let batching = execution.batching;
    // The step's time, for the speed limits (the fixed step in the fixed pass, the frame's in
    // the layered one).
    let seconds = time.delta_secs();
    let shared = &*values;
    let threads = ComputeTaskPool::try_get().map_or(1, |pool| pool.thread_num().max(1));
    let chunk = chunk_size(jobs.len(), threads, execution.min_chunk);
    let parallel = jobs.len().div_ceil(chunk) > 1;
    run_tasks(
        jobs.chunks_mut(chunk).collect(),
        parallel,
        &mut solvers,
        |jobs, task| solve_chunk(jobs, task, shared, batching, Defer::None, seconds),
    );
    solvers.stage_balls(&mut values);
}

/// Solves one chunk of chains: the free yaw-pitch arms with the same settings through
/// `solver`'s lanes (`batching`), every other chain through its own solver; the chains `defer`
/// names are only marked, for after the grouping, as are speed-limited chains unless `defer` is
/// [`Defer::None`] (they need the step's time, `seconds`). Returns how many were.
pub(crate) fn solve_chunk<'a, J: core::borrow::BorrowMut<SolveJob<'a>>, P: Pass>(
    jobs: &mut [J],
    work: &mut TaskWork,
    values: &JointValues<P>,
    batching: bool,
    defer: Defer,
    seconds: f32,
) -> usize {
    let TaskWork {
        solver,
        order,
        solved,
        balls,
        before,
        angles,
        ..
    } = work;
    let mut waiting = 0;
    let mut deferred = 0;
    for job in jobs.iter_mut() {
        let SolveJob {
            effector,
            settings,
            chain,
            state,
            cold,
            report,
            settled,
            lane,
        } = job.borrow_mut();
        let (chain, state) = (&mut **chain, &mut **state);
        let Some(target) = state.target_local.filter(|_| !*settled) else {
            continue;
        };
        // The most a joint turns in this solve: the speed limit's share of the step, and, for
        // a layered chain resuming after the level of detail skipped it, a bounded catch-up.
        let speed_turn = settings.max_speed.map(|speed| speed * seconds);
        let limit = match (speed_turn, P::LAYERED && state.easing) {
            (Some(turn), true) => Some(turn.min(RESUME_TURN)),
            (None, true) => Some(RESUME_TURN),
            (turn, false) => turn,
        };
        if defer == Defer::All
            || (defer == Defer::Groupable && (state.groupable() || limit.is_some()))
        {
            state.deferred = true;
            deferred += 1;
            continue;
        }
        // (A plain chain has no preference: its `ChainCold` need not be read.)
        let prefers = !state.plain && !cold.preference.is_empty();
        if let Some(effector) = state.effector_local.filter(|_| !prefers) {
            // Kept since a solve that left the effector here: if the target is still within
            // tolerance of it, a solve would end at once, Converged, having changed nothing.
            let distance = effector.distance(target);
            if distance <= settings.tolerance {
                settle(chain, state, report, distance);
                continue;
            }
        }
        state.effector_local = None;
        // Over an animation, a hinge without limits keeps its angle continuous from frame to
        // frame rather than wrapped into ±π: a blend scales the angle, and a wrap would flip it.
        let unwrap = P::LAYERED && chain.chain.joints.iter().any(free_hinge);
        if batching && !prefers && state.lanes && limit.is_none() && !unwrap {
            // Solved in the lanes below.
            *lane = Lane::Arm;
            waiting += 1;
            continue;
        }
        let closed_form = prefers && chain.chain.is_closed_form_limb();
        if batching && closed_form && limit.is_none() && chain.chain.len() == 2 {
            // Two bones (a ball and a hinge, or a hinge pair): solved four at a time below.
            *lane = Lane::Limb;
            waiting += 1;
            continue;
        }
        // A limb solved in closed form needs no solver state of its own: the task's solver
        // takes it, and the chain's own (boxed, elsewhere on the heap) is not touched.
        let own = if closed_form {
            &mut *solver
        } else {
            &mut **cold.solver.get_or_insert_with(Box::default)
        };
        own.settings = settings.solver;
        if limit.is_some() || unwrap {
            before.clear();
            before.extend_from_slice(&chain.chain.joints);
        }
        let solved = if prefers {
            own.solve_preferring(&mut chain.chain, target, &cold.preference)
        } else {
            own.solve(&mut chain.chain, target)
        };
        finish_solve(*effector, chain, state, report, solved);
        if unwrap {
            unwrap_free_hinges(&mut chain.chain.joints, before.iter().map(|j| j.angle));
        }
        if let Some(max_turn) = limit
            && report.status != IkStatus::Invalid
        {
            let held = hold_back(chain, state, report, before, max_turn, settings.tolerance);
            // Caught up: the solve is drawn as it is.
            state.easing &= held;
        }
        if state.solved {
            chain.stage_shared(state, values, balls);
        }
    }
    // The lanes take one kind and one settings at a time (nearly always there is just one).
    while waiting > 0 {
        let Some((kind, settings)) = jobs
            .iter()
            .map(J::borrow)
            .find(|j| j.lane != Lane::None)
            .map(|j| (j.lane, j.settings.solver))
        else {
            break;
        };
        solver.settings = settings;
        order.clear();
        solved.clear();
        angles.clear();
        let batch = jobs
            .iter_mut()
            .map(J::borrow_mut)
            .enumerate()
            .filter(|(_, job)| job.lane == kind && job.settings.solver == settings)
            .map(|(index, job)| {
                order.push(index);
                job.lane = Lane::None;
                job
            });
        let done = |k, result| solved.push((k, result));
        if kind == Lane::Arm {
            let pairs = batch.map(|job| {
                let target = job.state.target_local.unwrap_or(Vec3::NAN);
                (&mut job.chain.chain, target)
            });
            solver.solve_many(pairs, done);
        } else {
            let triples = batch.map(|job| {
                let SolveJob {
                    chain, state, cold, ..
                } = job;
                let joints = &chain.chain.joints;
                angles.extend([joints[0].angle, joints[1].angle]);
                let target = state.target_local.unwrap_or(Vec3::NAN);
                (&mut chain.chain, target, &cold.preference)
            });
            solver.solve_many_preferring(triples, done);
        }
        waiting -= order.len();
        for &(k, result) in &*solved {
            let SolveJob {
                effector,
                chain,
                state,
                report,
                ..
            } = jobs[order[k]].borrow_mut();
            finish_solve(*effector, chain, state, report, result);
            if kind == Lane::Limb && P::LAYERED && chain.chain.joints.iter().any(free_hinge) {
                let was = angles[2 * k..2 * k + 2].iter().copied();
                unwrap_free_hinges(&mut chain.chain.joints, was);
            }
            if state.solved {
                chain.stage_shared(state, values, balls);
            }
        }
    }
    deferred
}

/// Keeps the angle of each hinge without limits within half a turn of what it `was` before the
/// solve (which wraps it into `[-π, π]`).
fn unwrap_free_hinges(joints: &mut [jacobian_ik::Joint], was: impl Iterator<Item = f32>) {
    for (joint, was) in joints.iter_mut().zip(was) {
        if free_hinge(joint) {
            joint.angle = was + jacobian_ik::wrap_angle(joint.angle - was);
        }
    }
}

/// Records a chain's solve: where it left the effector, the report, a problem.
pub(crate) fn finish_solve(
    effector: Entity,
    chain: &mut IkChain,
    state: &mut ChainState,
    report: &mut IkReport,
    solved: Result<SolveReport, IkError>,
) {
    match solved {
        Ok(solve) => {
            state.effector_local = Some(solve.effector);
            // A solve that took no iteration left the angles as they were read: there is
            // nothing to write back (most steps of a tracking arm at a loose tolerance).
            state.solved = solve.iterations > 0;
            report.status = solve.stop.into();
            report.solved = None;
            report.iterations = solve.iterations;
            report.rotation_error = f32::NAN;
            report.error = world_error(chain, state.uniform_scale, solve.error);
            chain.problem = None;
        }
        Err(error) => {
            report.status = IkStatus::Invalid;
            report.iterations = 0;
            warn_once(chain, ChainProblem::Solver { effector, error });
        }
    }
}

/// A hinge without limits, whose angle the solver wraps into `[-π, π]`.
fn free_hinge(joint: &jacobian_ik::Joint) -> bool {
    !joint.is_ball() && !joint.is_fixed() && joint.limits.is_none()
}

/// Holds a speed-limited chain back: each joint turned from where it was `before` the solve
/// toward the solved pose by at most `max_turn` radians; returns whether that held any back.
/// The report then describes the pose written: [`IkStatus::SpeedLimited`], with the solve's
/// outcome in `solved`, while it is farther than `tolerance` from the target.
fn hold_back(
    chain: &mut IkChain,
    state: &mut ChainState,
    report: &mut IkReport,
    before: &[jacobian_ik::Joint],
    max_turn: f32,
    tolerance: f32,
) -> bool {
    let mut held = false;
    for (joint, from) in chain.chain.joints.iter_mut().zip(before) {
        let toward = from.turned_toward(joint, max_turn);
        held |= toward != *joint;
        *joint = toward;
    }
    if !held {
        return false;
    }
    let effector = chain.chain.effector_position();
    state.effector_local = Some(effector);
    state.solved = true;
    let distance = state
        .target_local
        .map_or(f32::NAN, |t| effector.distance(t));
    report.error = world_error(chain, state.uniform_scale, distance);
    if distance > tolerance || distance.is_nan() {
        report.solved = Some(report.status);
        report.status = IkStatus::SpeedLimited;
    }
    true
}

/// A solve's error (chain parent space) in world units: the chain's parent may be scaled
/// (`uniform_scale` when it is uniformly). A uniform scale just scales the distance; anything
/// else needs the effector in the world.
pub(crate) fn world_error(chain: &IkChain, uniform_scale: Option<f32>, error: f32) -> f32 {
    match uniform_scale {
        Some(scale) => scale * error,
        None => chain
            .target
            .map_or(f32::NAN, |t| chain.effector_world().distance(t)),
    }
}
