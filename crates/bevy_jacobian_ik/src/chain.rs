//! Building a solver chain from the entity hierarchy, with transforms read fresh from
//! [`Transform`]s (a [`GlobalTransform`] is a frame stale inside the fixed schedule).

use bevy::math::Affine3A;
use bevy::prelude::*;
use jacobian_ik::{Chain, IkError};

use crate::chain_state::{ChainCold, ChainState};
use crate::slots::{JointSeen, NO_SLOT};
use crate::{IkEffector, Joint};

/// Deeper than this, a hierarchy walk assumes a `ChildOf` cycle.
const MAX_DEPTH: usize = 4096;

/// The read-only view of the hierarchy the chain builder walks.
pub(crate) type Hierarchy<'w, 's> = Query<
    'w,
    's,
    (
        &'static Transform,
        Option<&'static ChildOf>,
        Option<&'static Joint>,
        Option<&'static Children>,
        Has<IkEffector>,
    ),
>;

/// The narrower view for placing an entity in the world (a chain's parent, a target): cheaper
/// to look an entity up in than the whole [`Hierarchy`].
pub(crate) type Placement<'w, 's> =
    Query<'w, 's, (Ref<'static, Transform>, Option<&'static ChildOf>)>;

/// Whether an entity on a chain's path could be where another effector's path joins it: it
/// branches (two or more children), or is another effector.
fn may_join(children: Option<&Children>, effector: bool) -> bool {
    effector || children.is_some_and(|c| c.len() >= 2)
}

/// The solver's view of one chain, built from the hierarchy and rebuilt whenever something it
/// is built from changes; on every [`IkEffector`](crate::IkEffector).
///
/// It is what the solver saw, for games, tools and inspectors to read: the joint entities, the
/// [`Chain`] in the space of the chain's parent, the frame that maps that space to the world, the
/// target, and what keeps the chain from solving. The plugin writes it; edits are overwritten.
#[derive(Component, Reflect, Default, Debug, Clone)]
#[reflect(Component, Default, Debug)]
#[require(ChainState, ChainCold)]
pub struct IkChain {
    /// The joint entities, from the top of the chain to the effector.
    pub(crate) joints: Vec<Entity>,
    /// The chain in the space of the entity above the top joint.
    pub(crate) chain: Chain,
    /// Maps the chain parent's space to world space.
    pub(crate) parent_to_world: Affine3A,
    /// The target in world space, when there is one this step.
    pub(crate) target: Option<Vec3>,
    /// The problem that keeps the chain from solving (logged once, when it appeared).
    pub(crate) problem: Option<ChainProblem>,
    /// Solved this step together with other chains (or for a rotation) as one skeleton.
    pub(crate) grouped: bool,
}

impl IkChain {
    /// The joint entities, from the top of the chain to the effector.
    #[must_use]
    pub fn joints(&self) -> &[Entity] {
        &self.joints
    }

    /// The chain as the solver sees it, in the space of the entity above the top joint (its
    /// [`Chain::root`] is the identity there).
    #[must_use]
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// How far the effector can get from the top joint's pivot (the bones' lengths summed), in
    /// the chain parent's length units: world units unless that parent is scaled.
    #[must_use]
    pub fn reach(&self) -> f32 {
        self.chain.reach()
    }

    /// Maps the chain parent's space to world space.
    #[must_use]
    pub fn parent_to_world(&self) -> Affine3A {
        self.parent_to_world
    }

    /// The world position this chain was last asked to reach.
    #[must_use]
    pub fn target(&self) -> Option<Vec3> {
        self.target
    }

    /// The problem that keeps this chain from solving, if any (it was logged once when it
    /// appeared, not every step). `None` once the chain solves again. Several targets naming one
    /// effector are warned about once too, but do not stop the solve, so they are not reported
    /// here.
    #[must_use]
    pub fn problem(&self) -> Option<ChainProblem> {
        self.problem
    }

    /// Whether the last step solved this chain together with others that share its joints (or
    /// for an orientation target) as one skeleton, rather than on its own.
    #[must_use]
    pub fn grouped(&self) -> bool {
        self.grouped
    }

    /// The effector's world position after the last step.
    #[must_use]
    pub fn effector_world(&self) -> Vec3 {
        self.parent_to_world
            .transform_point3(self.chain.effector_position())
    }

    /// The effector's world position with every joint turned by `weight` of its turn
    /// ([`jacobian_ik::Joint::scaled`]): the
    /// pose drawn for a chain layered at that blend weight (see [`JointLayer`](crate::JointLayer)).
    #[must_use]
    pub fn blended_effector_world(&self, weight: f32) -> Vec3 {
        let mut frame = self.chain.root;
        for joint in &self.chain.joints {
            frame = frame.mul_frame(&joint.scaled(weight).local_frame());
        }
        self.parent_to_world
            .transform_point3(frame.transform_point(self.chain.effector))
    }
}

/// Why a chain could not be solved this step.
#[derive(Reflect, Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[reflect(Debug, PartialEq)]
pub enum ChainProblem {
    /// No ancestor of the effector has a [`Joint`].
    #[error(
        "effector {0} has no Joint among its ancestors; to fix this, spawn it as a descendant of the chain's last joint"
    )]
    NoJoints(Entity),
    /// The `ChildOf` chain above this entity loops or is absurdly deep.
    #[error("the hierarchy above {0} has a ChildOf cycle (or is over 4096 levels deep)")]
    Cycle(Entity),
    /// The chain's parent has a zero (non-invertible) scale, so world targets cannot be mapped
    /// into its space.
    #[error("the parent of the chain ending at {0} has a zero or non-finite scale")]
    SingularParent(Entity),
    /// The solver rejected the input (a NaN target, a NaN joint, bad settings).
    #[error("the chain ending at {effector} cannot be solved: {error}")]
    Solver {
        /// The effector.
        effector: Entity,
        /// What the solver said.
        error: IkError,
    },
    /// Several [`IkTarget`](crate::IkTarget)s name this effector; the lowest entity is used.
    /// Only logged: the chain still solves.
    #[error("several IkTargets name effector {effector}; using the one on {used}")]
    SharedTarget {
        /// The effector.
        effector: Entity,
        /// The target entity that is used.
        used: Entity,
    },
}

/// The world transform of `entity`, composed from the `Transform`s of it and its ancestors.
pub(crate) fn world_affine(
    hierarchy: &Placement,
    entity: Entity,
) -> Result<Affine3A, ChainProblem> {
    let mut affine = Affine3A::IDENTITY;
    let mut node = Some(entity);
    for _ in 0..MAX_DEPTH {
        let Some(current) = node else {
            return Ok(affine);
        };
        match hierarchy.get(current) {
            Ok((transform, parent)) => {
                affine = transform.compute_affine() * affine;
                node = parent.map(ChildOf::parent);
            }
            // An ancestor without a transform (or a dangling parent) ends the walk.
            Err(_) => return Ok(affine),
        }
    }
    Err(ChainProblem::Cycle(entity))
}

/// The world transforms of the last few parents [`placed_in_world`] composed in this step's
/// preparation on one task: the chains of a skeleton, prepared one after another, compose the
/// hierarchy above their common parent (a character's chest or hips, up to its root) once.
/// Each is [`world_affine`]'s, to the bit. Emptied before each task's work (a step's transforms
/// are not the next step's).
#[derive(Default)]
pub(crate) struct Ancestors {
    entries: [Option<(Entity, Affine3A)>; 4],
    next: usize,
}

impl Ancestors {
    pub(crate) fn clear(&mut self) {
        self.entries = [None; 4];
    }

    /// [`world_affine`] of `entity`, composed once a step.
    fn world_affine(
        &mut self,
        hierarchy: &Placement,
        entity: Entity,
    ) -> Result<Affine3A, ChainProblem> {
        if let Some((_, affine)) = self.entries.iter().flatten().find(|(e, _)| *e == entity) {
            return Ok(*affine);
        }
        let affine = world_affine(hierarchy, entity)?;
        self.entries[self.next] = Some((entity, affine));
        self.next = (self.next + 1) % self.entries.len();
        Ok(affine)
    }
}

/// The world position of an entity (a target, a pole), from its `Transform` and parent: at the
/// top of its hierarchy, its translation (what [`placed_in_world`]'s would be, to the bit).
pub(crate) fn position_in_world(
    hierarchy: &Placement,
    ancestors: &mut Ancestors,
    transform: &Transform,
    parent: Option<&ChildOf>,
) -> Result<Vec3, ChainProblem> {
    Ok(match parent {
        None => transform.translation,
        Some(_) => {
            Vec3::from(placed_in_world(hierarchy, ancestors, transform, parent)?.translation)
        }
    })
}

/// The world transform of an entity (the one above a chain's top joint, a target), from its
/// `Transform` and parent (whose own is taken from `ancestors` when they have it).
pub(crate) fn placed_in_world(
    hierarchy: &Placement,
    ancestors: &mut Ancestors,
    transform: &Transform,
    parent: Option<&ChildOf>,
) -> Result<Affine3A, ChainProblem> {
    Ok(match parent.map(ChildOf::parent) {
        Some(up) => ancestors.world_affine(hierarchy, up)? * transform.compute_affine(),
        None => transform.compute_affine(),
    })
}

impl IkChain {
    /// Stages the chain's solved angles for the joints' write pass.
    pub(crate) fn stage<P: crate::solve::pass::Pass>(
        &self,
        state: &ChainState,
        values: &mut crate::slots::JointValues<P>,
    ) {
        values.stage(&state.slots, &self.chain);
    }

    /// Stages the chain's solved angles from a parallel task; its balls' rotations, which need
    /// the values to themselves, go to `balls`, for later.
    pub(crate) fn stage_shared<P: crate::solve::pass::Pass>(
        &self,
        state: &ChainState,
        values: &crate::slots::JointValues<P>,
        balls: &mut Vec<(u32, jacobian_ik::JointKind)>,
    ) {
        values.stage_shared(&state.slots, &self.chain);
        for (&slot, joint) in state.slots.iter().zip(&self.chain.joints) {
            if joint.is_ball() {
                balls.push((slot, joint.kind));
            }
        }
    }

    /// Rebuilds the chain ending at `effector` from the hierarchy, reusing this chain's buffers;
    /// returns the effector's rotation in the last joint's frame (its "hand frame").
    pub(crate) fn rebuild(
        &mut self,
        state: &mut ChainState,
        hierarchy: &Hierarchy,
        placement: &Placement,
        seen: &Query<&JointSeen>,
        effector: Entity,
        max_joints: Option<u32>,
    ) -> Result<Quat, ChainProblem> {
        self.joints.clear();
        state.slots.clear();
        self.chain.joints.clear();
        self.chain.root = jacobian_ik::Frame::IDENTITY;

        // From the effector up to the last joint: those transforms place the effector on it.
        let Ok((transform, mut parent, _, children, _)) = hierarchy.get(effector) else {
            return Err(ChainProblem::NoJoints(effector));
        };
        // Another effector's path can only share joints with this one where the two paths
        // meet: at an entity with two children, or at an effector that has the other below it.
        // Chains that pass no such entity are solved on their own without looking further.
        state.may_share = children.is_some_and(|c| !c.is_empty());
        let mut tip = transform.compute_affine();
        // The hand frame, composed from the rotations (entities on a chain have unit scale).
        let mut tip_rotation = transform.rotation;
        let mut depth = 0;
        state.direct = true;
        // Each entity is looked up once: the walk hands the first joint's row to the loop below.
        let mut node = loop {
            depth += 1;
            if depth > MAX_DEPTH {
                return Err(ChainProblem::Cycle(effector));
            }
            let Some(current) = parent.map(ChildOf::parent) else {
                return Err(ChainProblem::NoJoints(effector));
            };
            let Ok(row) = hierarchy.get(current) else {
                return Err(ChainProblem::NoJoints(effector));
            };
            let (transform, next, joint, children, is_effector) = row;
            if joint.is_some() {
                break Some((current, row));
            }
            state.may_share |= may_join(children, is_effector);
            state.direct = false;
            tip = transform.compute_affine() * tip;
            tip_rotation = transform.rotation * tip_rotation;
            parent = next;
        };
        self.chain.effector = Vec3::from(tip.translation);
        let length = tip_rotation.length();
        let effector_rotation = if length.is_finite() && length > 0.0 {
            tip_rotation / length
        } else {
            Quat::IDENTITY
        };

        // The joints, collected tip first.
        let limit = max_joints.map_or(usize::MAX, |m| m as usize);
        // The chain's parent: the entity above the top joint (already looked up, when the walk
        // ended on an entity without a joint), or none.
        let mut above = None;
        while let Some((current, row)) = node {
            let (transform, next, joint, children, is_effector) = row;
            let Some(joint) = joint.filter(|_| self.joints.len() < limit) else {
                above = Some((current, row));
                break;
            };
            state.may_share |= may_join(children, is_effector);
            if self.joints.len() > MAX_DEPTH {
                return Err(ChainProblem::Cycle(effector));
            }
            self.joints.push(current);
            state
                .slots
                .push(seen.get(current).map_or(NO_SLOT, |seen| seen.slot));
            self.chain
                .joints
                .push(joint.to_solver(transform.translation));
            node = match next.map(ChildOf::parent) {
                // An ancestor without a transform (or a dangling parent) ends the chain.
                Some(parent) => hierarchy.get(parent).ok().map(|row| (parent, row)),
                None => None,
            };
        }
        self.joints.reverse();
        state.slots.reverse();
        self.chain.joints.reverse();
        state.effector_local = None;
        state.lanes = self.chain.fits_lanes();

        state.above = above.map(|(entity, _)| entity);
        state.above_alone = above.is_some_and(|(_, (_, next, ..))| next.is_none());
        let parent_to_world = match above {
            Some((_, (transform, next, ..))) => {
                // (Built anew, rarely: its parent is composed in full.)
                placed_in_world(placement, &mut Ancestors::default(), transform, next)?
            }
            None => Affine3A::IDENTITY,
        };
        self.set_parent_to_world(state, parent_to_world);
        Ok(effector_rotation)
    }

    /// For a chain kept from an earlier step: only the world transform above it, composed fresh
    /// (the same way as in [`rebuild`](Self::rebuild), to the bit).
    pub(crate) fn refresh_parent(
        &mut self,
        state: &mut ChainState,
        placement: &Placement,
        ancestors: &mut Ancestors,
    ) -> Result<(), ChainProblem> {
        let parent_to_world = match state.above.map(|above| placement.get(above)) {
            // At the top of its hierarchy as it was, and not moved since the last step: the
            // chain is where it was (most chains, most steps).
            Some(Ok((transform, None)))
                if state.above_alone && state.parent_cached && !transform.is_changed() =>
            {
                return Ok(());
            }
            Some(Ok((transform, next))) => {
                state.above_alone = next.is_none();
                placed_in_world(placement, ancestors, &transform, next)?
            }
            // Gone since (a despawn also removes the top joint's `ChildOf`, which rebuilds the
            // chain next step).
            Some(Err(_)) | None => Affine3A::IDENTITY,
        };
        self.set_parent_to_world(state, parent_to_world);
        Ok(())
    }

    fn set_parent_to_world(&mut self, state: &mut ChainState, parent_to_world: Affine3A) {
        if !state.parent_cached || parent_to_world != self.parent_to_world {
            // The parent moved (or this is the first step): its inverse and scale anew. Most
            // chains stand still in the world, so this is skipped on most steps.
            self.parent_to_world = parent_to_world;
            state.world_to_parent = parent_to_world.inverse();
            let m = parent_to_world.matrix3;
            let scales = [m.x_axis.length(), m.y_axis.length(), m.z_axis.length()];
            let uniform = (scales[0] - scales[1]).abs() <= 1e-6 * scales[0]
                && (scales[0] - scales[2]).abs() <= 1e-6 * scales[0];
            state.uniform_scale = uniform.then_some(scales[0]);
            state.parent_cached = true;
        }
    }
}
