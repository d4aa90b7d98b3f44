//! Chains solved together: effectors whose chains share joints (two arms on one torso), and
//! effectors with an orientation target, become one [`Skeleton`] with one goal per effector.

use bevy::ecs::entity::EntityHashMap;
use bevy::prelude::*;
use bevy::tasks::{ComputeTaskPool, ParallelSliceMut};
use jacobian_ik::{Goal, Skeleton, SkeletonSolver, StopReason};

use super::pass::Pass;
use super::solving::{Deferred, warn_once, world_error};
use crate::chain::ChainProblem;
use crate::chain_state::{ChainCold, ChainState};
use crate::slots::JointValues;
use crate::{IkChain, IkEffector, IkReport, IkSettings, IkStatus};

/// The groups of this step and the scratch that finds them, kept to reuse their buffers; one
/// per [`Pass`] (a group is made of the chains of one pass).
#[derive(Resource)]
pub(crate) struct IkGroups<P: Pass> {
    groups: Vec<Group>,
    /// Union-find over the chains with targets: each one's representative.
    leaders: Vec<usize>,
    /// The chains that may be grouped: each effector, the range of its joints' slots in
    /// `joints`, and whether it reaches for a rotation.
    members: Vec<(Entity, u32, u32, bool)>,
    joints: Vec<u32>,
    /// Per joint slot (see `slots::JointSlots`): the step it was last seen in (`stamp`) and the
    /// member that saw it first then. A joint's slot is its own while it lives, so slots stand
    /// for the joint entities without hashing them.
    owner: Vec<(u32, u32)>,
    stamp: u32,
    /// Per set leader, the index of its group this step.
    slots: Vec<usize>,
    pass: core::marker::PhantomData<P>,
}

impl<P: Pass> Default for IkGroups<P> {
    fn default() -> Self {
        Self {
            groups: Vec::new(),
            leaders: Vec::new(),
            members: Vec::new(),
            joints: Vec::new(),
            owner: Vec::new(),
            stamp: 0,
            slots: Vec::new(),
            pass: core::marker::PhantomData,
        }
    }
}

#[derive(Default)]
struct Group {
    /// The effectors, in the order of the skeleton's effectors and goals.
    effectors: Vec<Entity>,
    /// The effectors again, longest chain first: the order the joints are placed in.
    order: Vec<Entity>,
    /// Some effector of the group has a rotation goal.
    rotation: bool,
    /// Each joint entity's index in the skeleton.
    index: EntityHashMap<usize>,
    skeleton: Skeleton,
    goals: Vec<Goal>,
    solver: SkeletonSolver,
    /// This step's outcome, between the parallel solve and the hand-back.
    result: Option<Result<jacobian_ik::SolveReport, jacobian_ik::IkError>>,
    /// The top chain's parent scale when uniform (world distances are the skeleton's times it).
    uniform_scale: Option<f32>,
}

fn find(leaders: &mut [usize], mut i: usize) -> usize {
    while leaders[i] != i {
        leaders[i] = leaders[leaders[i]];
        i = leaders[i];
    }
    i
}

/// The effectors' chains as grouping reads them.
type Members<'w, 's, F> = Query<
    'w,
    's,
    (
        Entity,
        &'static IkEffector,
        &'static mut IkChain,
        &'static ChainState,
        &'static ChainCold,
    ),
    F,
>;

/// Finds the chains to solve together and builds each group's skeleton and goals.
pub(crate) fn group_chains<P: Pass>(
    mut chains: Members<P::Effectors>,
    mut groups: ResMut<IkGroups<P>>,
    deferred: Res<Deferred<P>>,
) {
    if deferred.0 == 0 {
        // Every chain was solved on its own already: no groups this step.
        groups.groups.truncate(0);
        return;
    }
    let IkGroups {
        groups,
        leaders,
        members,
        joints,
        owner,
        stamp,
        slots,
        ..
    } = &mut *groups;
    members.clear();
    joints.clear();
    leaders.clear();
    // Only chains that could share joints (or reach for a rotation) are looked at: a chain whose
    // path has no branching entity and no other effector on it shares no joint with any other.
    for (entity, _, _, state, _) in &chains {
        if state.target_local.is_some() && state.groupable() {
            let (start, len) = (joints.len() as u32, state.slots.len() as u32);
            members.push((entity, start, len, state.rotation_goal));
            joints.extend_from_slice(&state.slots);
        }
    }
    members.sort_unstable();
    leaders.extend(0..members.len());
    *stamp = stamp.wrapping_add(1);
    if *stamp == 0 {
        owner.clear();
        *stamp = 1;
    }
    let step = *stamp;
    for (i, &(_, start, len, _)) in members.iter().enumerate() {
        for &slot in &joints[start as usize..(start + len) as usize] {
            let slot = slot as usize;
            if owner.len() <= slot {
                owner.resize(slot + 1, (0, 0));
            }
            match owner[slot] {
                (seen, other) if seen == step => {
                    let (a, b) = (find(leaders, i), find(leaders, other as usize));
                    leaders[a.max(b)] = a.min(b);
                }
                _ => owner[slot] = (step, i as u32),
            }
        }
    }
    // Bucket the members by their set's leader, in one pass (members stay in entity order).
    slots.clear();
    slots.resize(members.len(), usize::MAX);
    let mut used = 0;
    for (i, &(member, _, _, rotation)) in members.iter().enumerate() {
        let leader = find(leaders, i);
        if slots[leader] == usize::MAX {
            if groups.len() <= used {
                groups.push(Group::default());
            }
            groups[used].effectors.clear();
            groups[used].rotation = false;
            slots[leader] = used;
            used += 1;
        }
        let group = &mut groups[slots[leader]];
        group.effectors.push(member);
        group.rotation |= rotation;
    }
    // A group is a set of chains that share joints, or a chain with a rotation goal; a lone
    // position-only chain goes back to the single-chain solver.
    let mut kept = 0;
    for i in 0..used {
        if groups[i].effectors.len() >= 2 || groups[i].rotation {
            groups.swap(kept, i);
            groups[kept].build(&mut chains);
            kept += 1;
        }
    }
    groups.truncate(kept);
}

impl Group {
    /// The skeleton and goals from the member chains (each already rebuilt this step).
    fn build<F: bevy::ecs::query::QueryFilter>(&mut self, chains: &mut Members<F>) {
        self.index.clear();
        self.goals.clear();
        let skeleton = &mut self.skeleton;
        skeleton.joints.clear();
        skeleton.parents.clear();
        skeleton.effectors.clear();
        // The chains of one group nest (they are paths up one hierarchy that share a joint), so
        // the longest reaches highest: its parent's space is the skeleton's. The joints are
        // placed parent first by walking the chains longest first, each from its top down; a
        // joint already placed keeps its index.
        self.order.clone_from(&self.effectors);
        self.order.sort_by_key(|e| {
            core::cmp::Reverse(chains.get(*e).map_or(0, |(_, _, c, ..)| c.joints.len()))
        });
        let Ok((_, _, _, top, _)) = chains.get(self.order[0]) else {
            return;
        };
        self.uniform_scale = top.uniform_scale;
        let to_group = top.world_to_parent;
        let (_, to_group_rotation, _) = to_group.to_scale_rotation_translation();
        for &effector in &self.order {
            let Ok((_, _, chain, ..)) = chains.get(effector) else {
                continue;
            };
            let mut parent = None;
            for (entity, joint) in chain.joints.iter().zip(&chain.chain.joints) {
                let index = *self
                    .index
                    .entry(*entity)
                    .or_insert_with(|| skeleton.add_joint(parent, *joint));
                parent = Some(index);
            }
        }
        for &effector in &self.effectors {
            let Ok((_, config, mut chain, _, cold)) = chains.get_mut(effector) else {
                continue;
            };
            chain.grouped = true;
            let last = chain.joints.last().map_or(0, |e| self.index[e]);
            skeleton.effectors.push(jacobian_ik::Effector {
                joint: last,
                position: chain.chain.effector,
                rotation: cold.effector_rotation,
            });
            let target = chain.target.unwrap_or(Vec3::NAN);
            self.goals.push(Goal {
                position: to_group.transform_point3(target),
                rotation: cold
                    .target_rotation
                    .map(|q| (to_group_rotation * q).normalize()),
                weight: config.weight,
                rotation_weight: cold.rotation_weight,
                angle_tolerance: cold.angle_tolerance,
            });
        }
    }
}

/// Solves every group (in parallel: each touches only its own skeleton and solver), then hands
/// the angles and reports back to its chains.
pub(crate) fn solve_groups<P: Pass>(
    mut chains: Query<(&IkSettings, &mut IkChain, &mut ChainState, &mut IkReport), P::Effectors>,
    mut groups: ResMut<IkGroups<P>>,
    mut values: ResMut<JointValues<P>>,
) {
    let groups = &mut groups.groups;
    for group in groups.iter_mut() {
        let settings = group
            .effectors
            .first()
            .and_then(|e| chains.get(*e).ok())
            .map(|(settings, ..)| *settings);
        if let Some(settings) = settings {
            group.solver.settings = settings.solver;
        }
    }
    let solve = |group: &mut Group| {
        group.result = Some(group.solver.solve(&mut group.skeleton, &group.goals));
    };
    match ComputeTaskPool::try_get() {
        Some(pool) if groups.len() > 1 => {
            groups.par_splat_map_mut(pool, None, |_, chunk| chunk.iter_mut().for_each(solve));
        }
        _ => groups.iter_mut().for_each(solve),
    }
    for group in groups.iter_mut() {
        let Some(result) = group.result.take() else {
            continue;
        };
        let tolerance = group.solver.settings.tolerance;
        for (k, &effector) in group.effectors.iter().enumerate() {
            let Ok((_, mut chain, mut state, mut report)) = chains.get_mut(effector) else {
                continue;
            };
            let state = state.bypass_change_detection();
            let chain = &mut *chain;
            match &result {
                Ok(solve) => {
                    for (entity, joint) in chain.joints.iter().zip(&mut chain.chain.joints) {
                        joint.take_pose(&group.skeleton.joints[group.index[entity]]);
                    }
                    state.solved = true;
                    chain.stage(state, &mut values);
                    state.effector_local = None;
                    chain.problem = None;
                    let error = group.solver.errors()[k];
                    let goal = &group.goals[k];
                    let met = error.position <= tolerance
                        && (goal.rotation.is_none()
                            || goal.rotation_met(error.rotation, tolerance));
                    report.status = IkStatus::Stopped(if met {
                        StopReason::Converged
                    } else if !error.reachable {
                        StopReason::Unreachable
                    } else if solve.converged() {
                        StopReason::IterationBudget
                    } else {
                        solve.stop
                    });
                    report.iterations = solve.iterations;
                    report.error = world_error(chain, group.uniform_scale, error.position);
                    report.rotation_error = if goal.rotation.is_some() {
                        error.rotation
                    } else {
                        f32::NAN
                    };
                }
                Err(error) => {
                    report.status = IkStatus::Invalid;
                    report.iterations = 0;
                    warn_once(
                        chain,
                        ChainProblem::Solver {
                            effector,
                            error: *error,
                        },
                    );
                }
            }
        }
    }
}
