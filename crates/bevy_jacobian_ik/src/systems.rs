//! The solver systems: gather the chains and targets, solve, write the joints back. They run in
//! two passes over disjoint chains: [`Fixed`], in the plugin's schedule, and [`Layered`], each
//! frame after the animation, for chains with an [`IkLayer`].

use bevy::ecs::change_detection::{ContiguousMut, ContiguousRef, Tick};
use bevy::ecs::entity::EntityHashMap;
use bevy::ecs::query::{ArchetypeFilter, QueryFilter};
use bevy::ecs::system::SystemChangeTick;
use bevy::prelude::*;
use bevy::tasks::ComputeTaskPool;
use jacobian_ik::{IkError, SolveReport, Solver, StopReason};

use crate::chain::{
    ChainCold, ChainProblem, ChainState, Claim, Hierarchy, Placement, placed_in_world,
    position_in_world,
};
use crate::components::{drawable, unit_rotation};
use crate::structure::{IkStructure, JointSeen, JointSlots, JointValues, Staged};
use crate::{
    IkChain, IkEffector, IkExecution, IkLayer, IkReport, IkSettings, IkStatus, IkTarget, Joint,
    JointLayer, JointPose,
};

/// Which chains a run of the systems solves.
pub(crate) trait Pass: Send + Sync + 'static {
    /// The effectors of this pass.
    type Effectors: QueryFilter + ArchetypeFilter + 'static;
    /// The chains layered over an animation (their joints' [`JointLayer`] is active).
    const LAYERED: bool;
}

/// The chains the plugin alone drives, solved in its schedule (each fixed update by default).
pub(crate) struct Fixed;

/// The chains with an [`IkLayer`], solved each frame after the animation.
pub(crate) struct Layered;

impl Pass for Fixed {
    type Effectors = Without<IkLayer>;
    const LAYERED: bool = false;
}

impl Pass for Layered {
    type Effectors = With<IkLayer>;
    const LAYERED: bool = true;
}

/// Which target each effector reaches, and how many name it: worked out again only when a target
/// or an effector came, went or changed (see `structure`), and handed to each chain then.
#[derive(Default)]
pub(crate) struct TargetClaims {
    /// Per effector: the target used (the lowest entity), its rotation weight, how many name it.
    claims: EntityHashMap<Claim>,
    /// Targets already warned about for naming an entity that is not an effector.
    warned_dangling: EntityHashMap<Entity>,
    /// The generations the claims were worked out for.
    seen: Option<Generations>,
}

/// The generations of [`IkStructure`]'s hierarchy and targets at one time.
#[derive(Clone, Copy, PartialEq, Eq)]
struct Generations {
    structure: u64,
    targets: u64,
}

/// What `prepare_chains` reads and writes on each effector.
type Effectors = (
    Entity,
    Ref<'static, IkEffector>,
    Ref<'static, Transform>,
    &'static IkSettings,
    &'static mut IkChain,
    &'static mut ChainState,
    &'static mut ChainCold,
    &'static mut IkReport,
);

/// Gathers each chain (rebuilt from the hierarchy's `Transform`s when something it is built from
/// changed, else kept from the last step; see `structure`) and its target's position, the world
/// above the chain and the target composed fresh from `Transform`s.
#[expect(clippy::too_many_arguments, reason = "a system's parameters")]
pub(crate) fn prepare_chains<P: Pass>(
    mut effectors: Query<Effectors, P::Effectors>,
    all_effectors: Query<(), With<IkEffector>>,
    targets: Query<(Entity, &IkTarget)>,
    changed_targets: Query<(), Changed<IkTarget>>,
    hierarchy: Hierarchy,
    placement: Placement,
    joint_slots: Query<&JointSeen>,
    structure: Res<IkStructure>,
    execution: Option<Res<IkExecution>>,
    slots: Res<JointSlots>,
    mut values: ResMut<JointValues<P>>,
    mut deferred: ResMut<Deferred<P>>,
    mut claims: Local<TargetClaims>,
    mut solvers: Local<TaskSolvers>,
    mut not_dense: Local<bool>,
) {
    let generation = structure.generation;
    let TargetClaims {
        claims,
        warned_dangling,
        seen,
    } = &mut *claims;
    let now = Generations {
        structure: generation,
        targets: structure.targets,
    };
    let stale = *seen != Some(now) || !changed_targets.is_empty();
    if stale {
        *seen = Some(now);
        claims.clear();
        for (target, named) in &targets {
            let effector = &named.effector;
            if !effectors.contains(*effector) {
                // Either the other pass's, or no effector at all (one pass warns).
                if !P::LAYERED
                    && !all_effectors.contains(*effector)
                    && warned_dangling.insert(target, *effector) != Some(*effector)
                {
                    warn!(
                        "IkTarget on {target} names {effector}, which is not an IkEffector (or was despawned); \
                         to fix this, point it at an entity with IkEffector"
                    );
                }
                continue;
            }
            warned_dangling.remove(&target);
            let claim = Claim {
                target,
                rotation_weight: named.rotation_weight,
                angle_tolerance: named.angle_tolerance,
                pole: named.pole,
                rest_pull: named.rest_pull,
                count: 1,
            };
            claims
                .entry(*effector)
                .and_modify(|taken| {
                    if target < taken.target {
                        *taken = Claim {
                            count: taken.count,
                            ..claim
                        };
                    }
                    taken.count += 1;
                })
                .or_insert(claim);
        }
        // Forget targets that are gone, so churn leaves nothing behind.
        if !warned_dangling.is_empty() {
            warned_dangling.retain(|target, _| targets.contains(*target));
        }
    }

    let claims = &*claims;
    let execution = IkExecution::or_default(execution);
    let batching = execution.batching;
    let prepare = |job: &mut PrepareJob| {
        let PrepareJob {
            settings,
            settings_changed,
            tip,
            tip_changed,
            job:
                SolveJob {
                    effector,
                    settings: config,
                    chain,
                    state,
                    cold,
                    report,
                    settled,
                    ..
                },
        } = job;
        let (effector, tip, config) = (*effector, *tip, *config);
        let (chain, state, cold, report) = (&mut **chain, &mut **state, &mut **cold, &mut **report);
        // Unchanged since the last build (see `structure`): the chain as it was, its angles
        // those last solved and written; only the world above it is read again.
        let kept = state.built == Some(generation)
            && state.direct
            && !*settings_changed
            // (The effector's `Transform` is compared only when its tick says it may differ.)
            && (!*tip_changed || cold.tip_seen == *tip);
        if kept
            && batching
            && state.plain
            && !stale
            && config.enabled
            && chain.problem.is_none()
            && prepare_plain(chain, state, report, config, &placement, settled)
        {
            return;
        }
        state.deferred = false;
        state.target_local = None;
        chain.target = None;
        state.set_target_rotation(cold, None);
        chain.grouped = false;
        state.solved = false;
        state.plain = false;
        report.steps += 1;
        let built = if kept {
            chain.refresh_parent(state, &placement)
        } else {
            state.built = None;
            chain
                .rebuild(
                    state,
                    &hierarchy,
                    &placement,
                    &joint_slots,
                    effector,
                    settings.max_joints,
                )
                .map(|effector_rotation| {
                    state.built = Some(generation);
                    cold.tip_seen = *tip;
                    cold.effector_rotation = effector_rotation;
                })
        };
        let result = built.and_then(|()| {
            report.joints = chain.joints.len() as u32;
            if stale {
                cold.claim = claims.get(&effector).copied();
            }
            let Some(Claim {
                target,
                rotation_weight,
                angle_tolerance,
                pole,
                rest_pull,
                count,
            }) = cold.claim
            else {
                return Ok(None);
            };
            // The target's world transform, composed fresh (it moves every step).
            let Ok((transform, parent)) = placement.get(target) else {
                return Ok(None);
            };
            cold.rotation_weight = rotation_weight;
            cold.angle_tolerance = angle_tolerance;
            let target_world = if rotation_weight == 0.0 {
                position_in_world(&placement, &transform, parent)?
            } else {
                let world = placed_in_world(&placement, &transform, parent)?;
                let (_, rotation, _) = world.to_scale_rotation_translation();
                state.set_target_rotation(cold, Some(rotation));
                Vec3::from(world.translation)
            };
            let inverse = state.world_to_parent;
            if !inverse.is_finite() {
                return Err(ChainProblem::SingularParent(effector));
            }
            chain.target = Some(target_world);
            state.target_local = Some(inverse.transform_point3(target_world));
            // A pole that is gone (or broken) is no pole this step.
            let pole = pole
                .and_then(|pole| placement.get(pole).ok())
                .and_then(|(transform, parent)| {
                    position_in_world(&placement, &transform, parent).ok()
                })
                .map(|world| inverse.transform_point3(world))
                .filter(|p| p.is_finite());
            cold.preference = jacobian_ik::Preference {
                pole,
                pole_joint: None,
                rest_pull: rest_pull.clamp(0.0, 1.0),
            };
            Ok((count > 1).then_some(target))
        });
        match result {
            Err(problem) => {
                warn_once(chain, problem);
                state.target_local = None;
                report.status = IkStatus::Invalid;
                return;
            }
            Ok(shared) => {
                // Sharing a target is worth one warning but does not stop the solve.
                match shared {
                    Some(used) if cold.warned_shared != Some(used) => {
                        warn!("{}", ChainProblem::SharedTarget { effector, used });
                        cold.warned_shared = Some(used);
                    }
                    Some(_) => {}
                    None => cold.warned_shared = None,
                }
                // The hierarchy is fine now. A solver problem stands until a solve
                // succeeds (the solve below checks it again), or there is nothing to solve.
                let solver_problem = matches!(chain.problem, Some(ChainProblem::Solver { .. }));
                if !solver_problem || state.target_local.is_none() || !config.enabled {
                    chain.problem = None;
                }
            }
        }
        if !config.enabled {
            // Not solved, but measured: the pose as it is drawn (the joints' own angles),
            // from the target.
            report.status = IkStatus::Disabled;
            report.iterations = 0;
            report.rotation_error = f32::NAN;
            report.error = chain
                .target
                .map_or(f32::NAN, |t| chain.effector_world().distance(t));
            state.target_local = None;
        } else if state.target_local.is_none() {
            report.status = IkStatus::NoTarget;
        } else if !P::LAYERED {
            // (The layered pass solves later, after the animated pose is taken.)
            touch_joints(&chain.chain);
            // What the next step needs to know to take the plain path (`prepare_plain`).
            state.plain = !state.groupable()
                && chain.problem.is_none()
                && cold.preference.is_empty()
                && cold.warned_shared.is_none()
                && cold.claim.is_some_and(|claim| claim.count == 1);
            state.plain_target = cold.claim.map(|claim| claim.target);
        }
    };

    // Each chain is prepared and, unless it may be solved together with others (`groups`),
    // solved at once, while what it reads is in cache: one visit per chain.
    values.begin_step(&slots);
    // The effectors' components as slices, table by table (all of them are table components):
    // each task takes its rows from these, so nothing is gathered chain by chain beforehand.
    let Ok(tables) = effectors.contiguous_iter_mut() else {
        // Cannot happen (the components are all table components), but never panic here.
        if !*not_dense {
            error!("the effectors' components are not all in tables; IK cannot run");
            *not_dense = true;
        }
        return;
    };
    let tables: Vec<EffectorRows> = tables.map(EffectorRows::new).collect();
    let total = tables.iter().map(EffectorRows::len).sum();
    let threads = ComputeTaskPool::try_get().map_or(1, |pool| pool.thread_num().max(1));
    let chunk = chunk_size(total, threads, execution.min_chunk);
    let mut pieces = Vec::new();
    for mut rows in tables {
        while rows.len() > 0 {
            pieces.push(rows.take_front(chunk));
        }
    }
    let shared = &*values;
    let parallel = total.div_ceil(chunk) > 1;
    deferred.0 = run_tasks(pieces, parallel, &mut solvers, |rows, task| {
        // The layered pass solves after the animated pose is taken (`layer`), so all later.
        let defer = if P::LAYERED {
            Defer::All
        } else {
            Defer::Groupable
        };
        // A few chains at a time, each prepared and then solved while what preparing read is
        // still in cache (a whole chunk's state would not stay there).
        let mut rows = rows.into_jobs();
        let mut jobs: Vec<PrepareJob> = Vec::with_capacity(SOLVED_TOGETHER);
        let mut deferred = 0;
        loop {
            jobs.clear();
            jobs.extend(rows.by_ref().take(SOLVED_TOGETHER));
            if jobs.is_empty() {
                return deferred;
            }
            jobs.iter_mut().for_each(&prepare);
            deferred += solve_chunk(&mut jobs, task, shared, batching, defer);
        }
    });
    solvers.stage_balls(&mut values);
}

/// Prepares a plain chain kept from the last step (see [`ChainState::plain`]) and, when its
/// target is still within tolerance of where the last solve left the effector, ends its step
/// as that solve would (converged, at once, nothing changed), marking it `settled`. Reads only
/// the chain's [`ChainState`] (not its [`ChainCold`]), the target's and the parent's `Transform`s;
/// writes the report and [`IkChain::target`]. What it leaves is what the full preparation would
/// leave, to the bit. It returns `false` when something is not as the plain path expects (the
/// target gone, or under a parent that cannot be placed; a chain parent that cannot be placed or
/// inverted), having written nothing but the chain parent's placement, which the full
/// preparation that then handles the chain works out the same way.
fn prepare_plain(
    chain: &mut IkChain,
    state: &mut ChainState,
    report: &mut IkReport,
    settings: &IkSettings,
    placement: &Placement,
    settled: &mut bool,
) -> bool {
    let Some(target) = state.plain_target else {
        return false;
    };
    let Ok((transform, parent)) = placement.get(target) else {
        return false;
    };
    let Ok(target_world) = position_in_world(placement, &transform, parent) else {
        return false;
    };
    if chain.refresh_parent(state, placement).is_err() || !state.world_to_parent.is_finite() {
        return false;
    }
    report.steps += 1;
    state.solved = false;
    chain.target = Some(target_world);
    let local = state.world_to_parent.transform_point3(target_world);
    state.target_local = Some(local);
    // Every plain chain's joints, also those of the chains that end here: the loads then
    // stream from one chain to the next. (Reading only the chains that go on to solve, 45 % of
    // them in a step of the arms bench, was 5 % slower a step at 10,000 arms, though it read
    // fewer bytes: the reads for the solves came one chain at a time, far apart.)
    touch_joints(&chain.chain);
    if let Some(effector) = state.effector_local {
        // As `solve_chunk` would find it: within tolerance, the solve would end at once.
        let distance = effector.distance(local);
        if distance <= settings.tolerance {
            settle(chain, state, report, distance);
            *settled = true;
            return true;
        }
    }
    true
}

/// Ends a kept chain's step whose target is within tolerance of where its last solve left the
/// effector: a solve would stop at once, converged, having changed nothing.
fn settle(chain: &mut IkChain, state: &mut ChainState, report: &mut IkReport, distance: f32) {
    state.solved = false;
    report.status = StopReason::Converged.into();
    report.iterations = 0;
    report.rotation_error = f32::NAN;
    report.error = world_error(chain, state.uniform_scale, distance);
    chain.problem = None;
}

/// How many chains a task of [`prepare_chains`] prepares before it solves them: enough to fill
/// the lanes many times over, few enough that their state (about a kilobyte a chain) stays in
/// a core's cache between the two. Measured on 10,000 arms: 128 was about 5 % faster a step than
/// a whole chunk at once; 32 and 64 were slower than 128, 256 the same.
const SOLVED_TOGETHER: usize = 128;

/// Reads a few fields of every joint of `chain`, for the solve that may follow. Chain after
/// chain, these loads stream (the chains' joints lie on the heap in the order the chains were
/// built); left to the solves, which need about half the chains in a step, they would come one
/// chain at a time, far apart. Measured on 10,000 arms: about 7 % a step faster than without,
/// and reading only the chains that then solve gained nothing.
fn touch_joints(chain: &jacobian_ik::Chain) {
    let sum = chain.joints.iter().fold(0.0, |sum, joint| {
        sum + joint.angle + joint.offset.x + joint.weight
    });
    core::hint::black_box(sum);
}

/// Which chains [`solve_chunk`] leaves for later.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Defer {
    /// None: it solves every chain with a target.
    None,
    /// Those that may be solved together with others: they may share joints, or they reach for
    /// a rotation.
    Groupable,
    /// All.
    All,
}

/// Rows of effectors from one table, as slices of their components: a task's share of
/// [`prepare_chains`].
struct EffectorRows<'w> {
    entities: &'w [Entity],
    settings: &'w [IkEffector],
    /// The change ticks of `settings`, and the ticks to read them against.
    settings_changed: &'w [Tick],
    last_run: Tick,
    this_run: Tick,
    tips: &'w [Transform],
    /// The change ticks of `tips`.
    tips_changed: &'w [Tick],
    configs: &'w [IkSettings],
    chains: &'w mut [IkChain],
    states: &'w mut [ChainState],
    colds: &'w mut [ChainCold],
    reports: &'w mut [IkReport],
}

/// One table's slices of [`Effectors`].
type EffectorSlices<'w> = (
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
    fn new(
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

    fn len(&self) -> usize {
        self.entities.len()
    }

    /// The first `n` rows (all, if fewer), taken off these.
    fn take_front(&mut self, n: usize) -> Self {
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
    fn into_jobs(self) -> impl Iterator<Item = PrepareJob<'w>> {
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
struct PrepareJob<'a> {
    settings: &'a IkEffector,
    /// Whether `settings` changed since the last step.
    settings_changed: bool,
    tip: &'a Transform,
    /// Whether `tip` may have changed since the last step.
    tip_changed: bool,
    job: SolveJob<'a>,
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

/// Runs `work` on each piece of work, in parallel on the compute pool when `parallel` (see
/// [`chunk_size`]), each piece with a [`TaskWork`] of its own; returns the sum of what the pieces
/// return.
fn run_tasks<T: Send>(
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

pub(crate) fn warn_once(chain: &mut IkChain, problem: ChainProblem) {
    if chain.problem != Some(problem) {
        warn!("{problem}; the chain keeps its last good pose");
        chain.problem = Some(problem);
    }
}

/// One chain this step's solve pass looks at: plain references, which every job writes (so
/// they are taken marked changed), small so that the jobs of many chains stay in cache.
struct SolveJob<'a> {
    effector: Entity,
    settings: &'a IkSettings,
    chain: &'a mut IkChain,
    state: &'a mut ChainState,
    cold: &'a mut ChainCold,
    report: &'a mut IkReport,
    /// Its step ended in preparation (see [`prepare_plain`]): nothing to solve.
    settled: bool,
    /// Waiting for the lanes.
    lane: bool,
}

impl<'a> SolveJob<'a> {
    fn new(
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
            lane: false,
        }
    }
}

/// What each parallel task of [`prepare_chains`] and [`solve_chains`] works with, kept from step
/// to step so that its buffers are reused.
#[derive(Default)]
pub(crate) struct TaskSolvers(Vec<TaskWork>);

impl TaskSolvers {
    /// Stages the balls' rotations the tasks left (see [`IkChain::stage_shared`]).
    fn stage_balls<P: Pass>(&mut self, values: &mut JointValues<P>) {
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
    solver: Solver,
    /// The chunk index of each pair handed to the lanes.
    order: Vec<usize>,
    /// The lanes' results, by pair.
    solved: Vec<(usize, Result<SolveReport, IkError>)>,
    /// The balls of the chains it solved, by slot, staged after the tasks.
    balls: Vec<(u32, jacobian_ik::JointKind)>,
}

/// What [`solve_chains`] reads and writes on each effector.
type Deferrals = (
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
    execution: Option<Res<IkExecution>>,
    mut values: ResMut<JointValues<P>>,
    deferred: Res<Deferred<P>>,
    mut solvers: Local<TaskSolvers>,
) {
    if deferred.0 == 0 {
        return;
    }
    let execution = IkExecution::or_default(execution);
    let mut jobs: Vec<SolveJob> = effectors
        .iter_mut()
        .filter(|(_, _, chain, state, ..)| {
            state.deferred && state.target_local.is_some() && !chain.grouped
        })
        .map(|(effector, settings, chain, state, cold, report)| {
            SolveJob::new(
                effector,
                settings,
                chain.into_inner(),
                state.into_inner(),
                cold.into_inner(),
                report.into_inner(),
            )
        })
        .collect();
    let batching = execution.batching;
    let shared = &*values;
    let threads = ComputeTaskPool::try_get().map_or(1, |pool| pool.thread_num().max(1));
    let chunk = chunk_size(jobs.len(), threads, execution.min_chunk);
    let parallel = jobs.len().div_ceil(chunk) > 1;
    run_tasks(
        jobs.chunks_mut(chunk).collect(),
        parallel,
        &mut solvers,
        |jobs, task| solve_chunk(jobs, task, shared, batching, Defer::None),
    );
    solvers.stage_balls(&mut values);
}

/// Chains per parallel task: a few tasks per thread (so that a slow chunk does not hold the
/// others up), but never fewer than `min_chunk` chains.
fn chunk_size(jobs: usize, threads: usize, min_chunk: usize) -> usize {
    jobs.div_ceil(4 * threads.max(1)).max(min_chunk.max(1))
}

/// Solves one chunk of chains: the free yaw-pitch arms with the same settings through
/// `solver`'s lanes (`batching`), every other chain through its own solver; the chains `defer`
/// names are only marked, for after the grouping. Returns how many were.
fn solve_chunk<'a, J: core::borrow::BorrowMut<SolveJob<'a>>, P: Pass>(
    jobs: &mut [J],
    work: &mut TaskWork,
    values: &JointValues<P>,
    batching: bool,
    defer: Defer,
) -> usize {
    let TaskWork {
        solver,
        order,
        solved,
        balls,
    } = work;
    let mut lanes = 0;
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
        if defer == Defer::All || (defer == Defer::Groupable && state.groupable()) {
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
        if batching && !prefers && state.lanes {
            // Solved in the lanes below.
            *lane = true;
            lanes += 1;
            continue;
        }
        let own = cold.solver.get_or_insert_with(Box::default);
        own.settings = settings.solver;
        let solved = if prefers {
            own.solve_preferring(&mut chain.chain, target, &cold.preference)
        } else {
            own.solve(&mut chain.chain, target)
        };
        finish_solve(*effector, chain, state, report, solved);
        if state.solved {
            chain.stage_shared(state, values, balls);
        }
    }
    // The lanes take one settings at a time (nearly always there is just one).
    while lanes > 0 {
        let Some(settings) = jobs
            .iter()
            .map(J::borrow)
            .find(|j| j.lane)
            .map(|j| j.settings.solver)
        else {
            break;
        };
        solver.settings = settings;
        order.clear();
        solved.clear();
        let pairs = jobs
            .iter_mut()
            .map(J::borrow_mut)
            .enumerate()
            .filter(|(_, job)| job.lane && job.settings.solver == settings)
            .map(|(index, job)| {
                order.push(index);
                job.lane = false;
                let target = job.state.target_local.unwrap_or(Vec3::NAN);
                (&mut job.chain.chain, target)
            });
        solver.solve_many(pairs, |k, result| solved.push((k, result)));
        lanes -= order.len();
        for &(k, result) in &*solved {
            let SolveJob {
                effector,
                chain,
                state,
                report,
                ..
            } = jobs[order[k]].borrow_mut();
            finish_solve(*effector, chain, state, report, result);
            if state.solved {
                chain.stage_shared(state, values, balls);
            }
        }
    }
    deferred
}

/// Records a chain's solve: where it left the effector, the report, a problem.
fn finish_solve(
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

/// Writes a staged angle (and a ball's turn) into its joint; returns whether it changed it
/// (unchanged values stay unchanged for change detection).
fn stage_into(joint: &mut Mut<Joint>, staged: &Staged) -> bool {
    let mut moved = false;
    if joint.angle != staged.angle {
        joint.angle = staged.angle;
        moved = true;
    }
    if let Some(kind) = staged.kind
        && joint.kind != *kind
    {
        joint.kind = *kind;
        moved = true;
    }
    moved
}

/// The one pass over the joints that writes them: the angles this step's solves staged (see
/// `JointValues`) into their [`Joint`]s, every changed joint's rotation into its `Transform`
/// (the one the solve staged with the angle; worked out here from the [`Joint`] when someone
/// else changed it since), and the interpolation pair shifted. The layered pass writes the
/// rotation of every joint of a layered chain, every frame (the animation wrote the bone since);
/// the fixed pass leaves those joints alone.
///
/// Joints are written here, after every chain was solved, rather than by the tasks that solve
/// them: a target or a chain's parent may hang below another chain's joint, and every solve
/// reads the world as the step found it. Streaming past every joint is also the cheaper way:
/// finding only the moved chains' joints by entity took twice as long at 10,000 arms
/// (BENCHMARKS.md).
pub(crate) fn write_joints<P: Pass>(
    mut joints: Query<(
        &mut Joint,
        &JointSeen,
        &JointLayer,
        &mut Transform,
        &mut JointPose,
    )>,
    values: Res<JointValues<P>>,
    ticks: SystemChangeTick,
    execution: Option<Res<IkExecution>>,
    mut structure: ResMut<IkStructure>,
) {
    // The tick the joints written here carry, which is not someone else's edit.
    structure.note_angles_written(P::LAYERED, &ticks);
    let write = |(mut joint, seen, layer, mut transform, mut pose): (
        Mut<Joint>,
        &JointSeen,
        &JointLayer,
        Mut<Transform>,
        Mut<JointPose>,
    )| {
        let staged = values.staged(seen.slot);
        if P::LAYERED {
            if !layer.active {
                return;
            }
            if let Some(staged) = staged {
                stage_into(&mut joint, &staged);
            }
            let rotation = layer.rotation(&joint);
            if drawable(rotation).is_none() {
                return;
            }
            // Unit already, to rounding (the base is a unit rotation, the turn too); the
            // base itself at weight 0, to the bit.
            pose.previous = rotation;
            pose.current = rotation;
            if transform.rotation != rotation {
                transform.rotation = rotation;
            }
            return;
        }
        // Changed since this pass last wrote it: by someone else.
        let foreign = joint.is_changed();
        // Nothing to do (neither solved this step nor moved the step before): whichever pass
        // the joint belongs to, the layer need not be read.
        if staged.is_none() && !foreign && pose.previous == pose.current {
            return;
        }
        if layer.active {
            return;
        }
        let moved = staged
            .as_ref()
            .is_some_and(|staged| stage_into(&mut joint, staged));
        if pose.previous != pose.current {
            pose.previous = pose.current;
        }
        let rotation = match staged {
            // Same angle as last step: the rotation is the one already there.
            _ if !moved && !foreign => return,
            // Worked out by the solve from its copy of this joint.
            Some(staged) if !foreign => staged.rotation,
            _ => unit_rotation(&joint),
        };
        // None: a NaN angle or a zero axis set by hand; the last good rotation stays.
        if let Some(rotation) = rotation {
            pose.current = rotation;
            if transform.rotation != rotation {
                transform.rotation = rotation;
            }
        }
    };
    IkExecution::or_default(execution).for_each_joint(&mut joints, write);
}
