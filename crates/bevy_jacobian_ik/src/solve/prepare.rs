//! Preparing each chain for its step: rebuilt from the hierarchy when something it is built
//! from changed, else kept, with its target read and mapped into the chain's space; the chains
//! that stand alone are solved in the same visit.

use bevy::prelude::*;
use bevy::tasks::ComputeTaskPool;

use super::pass::Pass;
use super::solving::{Defer, Deferred, settle, solve_chunk, warn_once};
use super::targets::TargetClaims;
use super::tasks::{
    EffectorRows, Effectors, PrepareJob, SolveJob, TaskSolvers, chunk_size, run_tasks,
};
use crate::chain::{
    Ancestors, ChainProblem, Hierarchy, Placement, placed_in_world, position_in_world,
};
use crate::chain_state::{ChainCold, ChainState, Claim};
use crate::execution::IkExecution;
use crate::slots::{JointSeen, JointSlots, JointValues};
use crate::structure::IkStructure;
use crate::{IkChain, IkEffector, IkReport, IkSettings, IkStatus, IkTarget};

/// The effectors of a pass, as `prepare_chains` reads and writes them.
type PassEffectors<'w, 's, P> = Query<'w, 's, Effectors, <P as Pass>::Effectors>;

/// The effectors of a pass whose private per-chain state changed since the last step.
type EditedChains<'w, 's, P> = Query<
    'w,
    's,
    Entity,
    (
        <P as Pass>::Effectors,
        Or<(Changed<ChainState>, Changed<ChainCold>)>,
    ),
>;

/// Gathers each chain (rebuilt from the hierarchy's `Transform`s when something it is built from
/// changed, else kept from the last step; see `structure`) and its target's position, the world
/// above the chain and the target composed fresh from `Transform`s.
#[expect(clippy::too_many_arguments, reason = "a system's parameters")]
pub(crate) fn prepare_chains<P: Pass>(
    mut chains: ParamSet<(PassEffectors<P>, EditedChains<P>)>,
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
    mut edited: Local<Vec<Entity>>,
) {
    // The private state edited from outside since the last step (the plugin writes it without
    // marking it changed): forgotten, the chain rebuilt (see `ChainState`).
    edited.clear();
    edited.extend(chains.p1().iter());
    let mut effectors = chains.p0();
    let mut forgot = false;
    for &entity in edited.iter() {
        if let Ok((.., mut state, mut cold, _)) = effectors.get_mut(entity)
            && !state.is_added()
            && !cold.is_added()
        {
            if !forgot {
                warn!(
                    "the plugin's per-chain state on {entity} was edited from outside; the chain \
                     is rebuilt (it is the plugin's bookkeeping, shown for reading)"
                );
            }
            let cold = cold.bypass_change_detection();
            state.bypass_change_detection().forget(cold);
            forgot = true;
        }
    }
    let generation = structure.generation;
    let stale = forgot
        | claims.refresh(
            &structure,
            !changed_targets.is_empty(),
            &targets,
            |effector| effectors.contains(effector),
            |effector| all_effectors.contains(effector),
            !P::LAYERED,
        );
    let claims = &claims.claims;
    let execution = IkExecution::or_default(execution);
    let batching = execution.batching;
    let prepare = |job: &mut PrepareJob, ancestors: &mut Ancestors| {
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
        // A direct chain reads two things of its tip: the translation (the effector) and the
        // rotation (the hand frame). A tip that only turned (an animated hand or foot bone, every
        // frame) keeps the chain; its hand frame is taken anew below, as a rebuild would.
        let tip_turned = *tip_changed
            && cold.tip_seen.translation == tip.translation
            && cold.tip_seen.scale == tip.scale;
        let kept = state.built == Some(generation)
            && state.direct
            && !*settings_changed
            // (The effector's `Transform` is compared only when its tick says it may differ.)
            && (!*tip_changed || cold.tip_seen == *tip || tip_turned);
        if kept && tip_turned && cold.tip_seen.rotation != tip.rotation {
            cold.tip_seen = *tip;
            cold.effector_rotation =
                crate::components::unit(tip.rotation).unwrap_or(Quat::IDENTITY);
        }
        if kept
            && batching
            && state.plain
            && !stale
            && config.enabled
            && chain.problem.is_none()
            && prepare_plain(chain, state, report, config, &placement, ancestors, settled)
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
        report.solved = None;
        report.steps += 1;
        let built = if kept {
            chain.refresh_parent(state, &placement, ancestors)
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
                    state.fresh = true;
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
                keep_bend,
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
                position_in_world(&placement, ancestors, &transform, parent)?
            } else {
                let world = placed_in_world(&placement, ancestors, &transform, parent)?;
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
                    position_in_world(&placement, ancestors, &transform, parent).ok()
                })
                .map(|world| inverse.transform_point3(world))
                .filter(|p| p.is_finite());
            cold.preference = jacobian_ik::Preference {
                pole,
                pole_joint: None,
                rest_pull: rest_pull.clamp(0.0, 1.0),
                // Only a ball above the last joint has a swing to keep, a pair of parallel
                // hinges a side to bend to and a lone ball a roll (in closed form): other
                // chains stay plain (and in the lanes).
                keep_bend: keep_bend
                    && (has_swing(&chain.chain) || chain.chain.is_closed_form_limb()),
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
        task.ancestors.clear();
        let mut jobs: Vec<PrepareJob> = Vec::with_capacity(SOLVED_TOGETHER);
        let mut deferred = 0;
        loop {
            jobs.clear();
            jobs.extend(rows.by_ref().take(SOLVED_TOGETHER));
            if jobs.is_empty() {
                return deferred;
            }
            for job in &mut jobs {
                prepare(job, &mut task.ancestors);
            }
            deferred += solve_chunk(&mut jobs, task, shared, batching, defer, 0.0);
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
pub(crate) fn prepare_plain(
    chain: &mut IkChain,
    state: &mut ChainState,
    report: &mut IkReport,
    settings: &IkSettings,
    placement: &Placement,
    ancestors: &mut Ancestors,
    settled: &mut bool,
) -> bool {
    let Some(target) = state.plain_target else {
        return false;
    };
    let Ok((transform, parent)) = placement.get(target) else {
        return false;
    };
    let Ok(target_world) = position_in_world(placement, ancestors, &transform, parent) else {
        return false;
    };
    if chain.refresh_parent(state, placement, ancestors).is_err()
        || !state.world_to_parent.is_finite()
    {
        return false;
    }
    report.steps += 1;
    state.solved = false;
    chain.target = Some(target_world);
    let local = state.world_to_parent.transform_point3(target_world);
    state.target_local = Some(local);
    // Every plain chain's joints, also those of the chains that end here: the loads then
    // stream from one chain to the next, where the solves alone would read them one chain at a
    // time, far apart.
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

/// How many chains a task of [`prepare_chains`] prepares before it solves them: enough to fill
/// the lanes many times over, few enough that their state (about a kilobyte a chain) stays in
/// a core's cache between the two.
pub(crate) const SOLVED_TOGETHER: usize = 128;

/// Reads a few fields of every joint of `chain`, for the solve that may follow. Chain after
/// chain, these loads stream (the chains' joints lie on the heap in the order the chains were
/// built); left to the solves, which need about half the chains in a step, they would come one
/// chain at a time, far apart.
pub(crate) fn touch_joints(chain: &jacobian_ik::Chain) {
    let sum = chain.joints.iter().fold(0.0, |sum, joint| {
        sum + joint.angle + joint.offset.x + joint.weight
    });
    core::hint::black_box(sum);
}

/// Whether the chain has a ball joint above its last joint: a limb that can swing round the line
/// from that ball to its effector (see [`Preference::keep_bend`](jacobian_ik::Preference::keep_bend)).
fn has_swing(chain: &jacobian_ik::Chain) -> bool {
    let above_last = chain.joints.len().saturating_sub(1);
    chain.joints[..above_last]
        .iter()
        .any(jacobian_ik::Joint::is_ball)
}
