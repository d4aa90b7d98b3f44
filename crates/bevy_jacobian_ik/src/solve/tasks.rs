//! The solve's work split into tasks: the effectors' rows as slices of their tables, the jobs
//! made of them, the buffers each task keeps from step to step, and the run on the compute
//! pool.

use bevy::ecs::change_detection::{ContiguousMut, ContiguousRef, Tick};
use bevy::prelude::*;
use bevy::tasks::ComputeTaskPool;
use jacobian_ik::{IkError, SolveReport, Solver};

use super::pass::Pass;
use crate::chain_state::{ChainCold, ChainState};
use crate::slots::JointValues;
use crate::{IkChain, IkEffector, IkReport, IkSettings};

/// What `prepare_chains` reads and writes on each effector.
pub(crate) type Effectors = (
    Entity,
    Ref<'static, IkEffector>,
    Ref<'static, Transform>,
    &'static IkSettings,
    &'static mut IkChain,
    &'static mut ChainState,
    &'static mut ChainCold,
    &'static mut IkReport,
);

/// Rows of effectors from one table, as slices of their components: a task's share of
/// [`prepare_chains`].
pub(crate) struct EffectorRows<'w> {
    pub(crate) entities: &'w [Entity],
    pub(crate) settings: &'w [IkEffector],
    /// The change ticks of `settings`, and the ticks to read them against.
    pub(crate) settings_changed: &'w [Tick],
    pub(crate) last_run: Tick,
    pub(crate) this_run: Tick,
    pub(crate) tips: &'w [Transform],
    /// The change ticks of `tips`.
    pub(crate) tips_changed: &'w [Tick],
    pub(crate) configs: &'w [IkSettings],
    pub(crate) chains: &'w mut [IkChain],
    pub(crate) states: &'w mut [ChainState],
    pub(crate) colds: &'w mut [ChainCold],
    pub(crate) reports: &'w mut [IkReport],
}

/// One table's slices of [`Effectors`].
pub(crate) type EffectorSlices<'w> = (
    &'w [Entity],
    ContiguousRef<'w, IkEffector>,
    ContiguousRef<'w, Transform>,
    &'w [IkSettings],
    ContiguousMut<'w, IkChain>,
    ContiguousMut<'w, ChainState>,
    ContiguousMut<'w, ChainCold>,
    ContiguousMut<'w, IkReport>,
);

impl<'w> EffectorRows<'w> {
    /// A table's rows; its chains and reports are marked changed (every prepared chain writes
    /// them). (The private state is not: nothing watches it.)
    pub(crate) fn new(
        (entities, settings, tips, configs, chains, states, colds, reports): EffectorSlices<'w>,
    ) -> Self {
        Self {
            entities,
            settings_changed: settings.changed_ticks_slice(),
            last_run: settings.last_run_tick(),
            this_run: settings.this_run_tick(),
            settings: settings.into_inner(),
            tips_changed: tips.changed_ticks_slice(),
            tips: tips.into_inner(),
            configs,
            chains: ContiguousMut::split(chains).0,
            states: ContiguousMut::bypass_change_detection_split(states).0,
            colds: ContiguousMut::bypass_change_detection_split(colds).0,
            reports: ContiguousMut::split(reports).0,
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.entities.len()
    }

    /// The first `n` rows (all, if fewer), taken off these.
    pub(crate) fn take_front(&mut self, n: usize) -> Self {
        let n = n.min(self.len());
        let (entities, rest) = self.entities.split_at(n);
        self.entities = rest;
        let (settings, rest) = self.settings.split_at(n);
        self.settings = rest;
        let (settings_changed, rest) = self.settings_changed.split_at(n);
        self.settings_changed = rest;
        let (tips, rest) = self.tips.split_at(n);
        self.tips = rest;
        let (tips_changed, rest) = self.tips_changed.split_at(n);
        self.tips_changed = rest;
        let (configs, rest) = self.configs.split_at(n);
        self.configs = rest;
        let (chains, rest) = core::mem::take(&mut self.chains).split_at_mut(n);
        self.chains = rest;
        let (states, rest) = core::mem::take(&mut self.states).split_at_mut(n);
        self.states = rest;
        let (colds, rest) = core::mem::take(&mut self.colds).split_at_mut(n);
        self.colds = rest;
        let (reports, rest) = core::mem::take(&mut self.reports).split_at_mut(n);
        self.reports = rest;
        Self {
            entities,
            settings,
            settings_changed,
            last_run: self.last_run,
            this_run: self.this_run,
            tips,
            tips_changed,
            configs,
            chains,
            states,
            colds,
            reports,
        }
    }

    /// The rows as jobs.
    pub(crate) fn into_jobs(self) -> impl Iterator<Item = PrepareJob<'w>> {
        let (last_run, this_run) = (self.last_run, self.this_run);
        self.entities
            .iter()
            .zip(self.settings)
            .zip(self.settings_changed)
            .zip(self.tips.iter().zip(self.tips_changed))
            .zip(self.configs)
            .zip(self.chains)
            .zip(self.states.iter_mut().zip(self.colds))
            .zip(self.reports)
            .map(
                move |(
                    (
                        (((((&effector, settings), changed), (tip, tip_changed)), config), chain),
                        (state, cold),
                    ),
                    report,
                )| {
                    PrepareJob {
                        settings,
                        settings_changed: changed.is_newer_than(last_run, this_run),
                        tip,
                        tip_changed: tip_changed.is_newer_than(last_run, this_run),
                        job: SolveJob::new(effector, config, chain, state, cold, report),
                    }
                },
            )
    }
}

/// An effector as [`prepare_chains`] takes it: what it reads to build the chain, then the solve.
pub(crate) struct PrepareJob<'a> {
    pub(crate) settings: &'a IkEffector,
    /// Whether `settings` changed since the last step.
    pub(crate) settings_changed: bool,
    pub(crate) tip: &'a Transform,
    /// Whether `tip` may have changed since the last step.
    pub(crate) tip_changed: bool,
    pub(crate) job: SolveJob<'a>,
}

impl<'a> core::borrow::BorrowMut<SolveJob<'a>> for PrepareJob<'a> {
    fn borrow_mut(&mut self) -> &mut SolveJob<'a> {
        &mut self.job
    }
}

impl<'a> core::borrow::Borrow<SolveJob<'a>> for PrepareJob<'a> {
    fn borrow(&self) -> &SolveJob<'a> {
        &self.job
    }
}

/// Runs `work` on each piece of work, in parallel on the compute pool when `parallel` (see
/// [`chunk_size`]), each piece with a [`TaskWork`] of its own; returns the sum of what the pieces
/// return.
pub(crate) fn run_tasks<T: Send>(
    pieces: Vec<T>,
    parallel: bool,
    solvers: &mut TaskSolvers,
    work: impl Fn(T, &mut TaskWork) -> usize + Sync,
) -> usize {
    let solvers = &mut solvers.0;
    if solvers.len() < pieces.len() {
        solvers.resize_with(pieces.len(), TaskWork::default);
    }
    match ComputeTaskPool::try_get() {
        Some(pool) if parallel && pieces.len() > 1 => {
            let work = &work;
            pool.scope(|scope| {
                for (piece, task) in pieces.into_iter().zip(solvers.iter_mut()) {
                    scope.spawn(async move { work(piece, task) });
                }
            })
            .into_iter()
            .sum()
        }
        _ => pieces
            .into_iter()
            .zip(solvers.iter_mut())
            .map(|(piece, task)| work(piece, task))
            .sum(),
    }
}

/// One chain this step's solve pass looks at: plain references, which every job writes (so
/// they are taken marked changed), small so that the jobs of many chains stay in cache.
pub(crate) struct SolveJob<'a> {
    pub(crate) effector: Entity,
    pub(crate) settings: &'a IkSettings,
    pub(crate) chain: &'a mut IkChain,
    pub(crate) state: &'a mut ChainState,
    pub(crate) cold: &'a mut ChainCold,
    pub(crate) report: &'a mut IkReport,
    /// Its step ended in preparation (see [`prepare_plain`]): nothing to solve.
    pub(crate) settled: bool,
    /// The lanes it waits for, if any.
    pub(crate) lane: Lane,
}

/// Which of the solver's SIMD lanes a chain waits for.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Lane {
    None,
    /// A free yaw-pitch arm's ([`Solver::solve_many`]).
    Arm,
    /// A two-bone limb's in closed form ([`Solver::solve_many_preferring`]).
    Limb,
}

impl<'a> SolveJob<'a> {
    pub(crate) fn new(
        effector: Entity,
        settings: &'a IkSettings,
        chain: &'a mut IkChain,
        state: &'a mut ChainState,
        cold: &'a mut ChainCold,
        report: &'a mut IkReport,
    ) -> Self {
        Self {
            effector,
            settings,
            chain,
            state,
            cold,
            report,
            settled: false,
            lane: Lane::None,
        }
    }
}

/// What each parallel task of [`prepare_chains`] and [`solve_chains`] works with, kept from step
/// to step so that its buffers are reused.
#[derive(Default)]
pub(crate) struct TaskSolvers(Vec<TaskWork>);

impl TaskSolvers {
    /// Stages the balls' rotations the tasks left (see [`IkChain::stage_shared`]).
    pub(crate) fn stage_balls<P: Pass>(&mut self, values: &mut JointValues<P>) {
        for work in &mut self.0 {
            for (slot, kind) in work.balls.drain(..) {
                values.stage_ball(slot, kind);
            }
        }
    }
}

/// One task's solver (the lanes of a task all run through it) and the lanes' bookkeeping.
#[derive(Default)]
pub(crate) struct TaskWork {
    pub(crate) solver: Solver,
    /// The chunk index of each pair handed to the lanes.
    pub(crate) order: Vec<usize>,
    /// The lanes' results, by pair.
    pub(crate) solved: Vec<(usize, Result<SolveReport, IkError>)>,
    /// The balls of the chains it solved, by slot, staged after the tasks.
    pub(crate) balls: Vec<(u32, jacobian_ik::JointKind)>,
    /// A speed-limited chain's joints before its solve.
    pub(crate) before: Vec<jacobian_ik::Joint>,
    /// The angles of the limbs handed to the lanes before their solve, two by limb.
    pub(crate) angles: Vec<f32>,
    /// The parents placed in the world in this step's preparation.
    pub(crate) ancestors: crate::chain::Ancestors,
}

/// Chains per parallel task: a few tasks per thread (so that a slow chunk does not hold the
/// others up), but never fewer than `min_chunk` chains.
pub(crate) fn chunk_size(jobs: usize, threads: usize, min_chunk: usize) -> usize {
    jobs.div_ceil(4 * threads.max(1)).max(min_chunk.max(1))
}
