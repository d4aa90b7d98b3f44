//! Building a solver chain from the entity hierarchy, with transforms read fresh from
//! [`Transform`]s (a [`GlobalTransform`] is a frame stale inside the fixed schedule).

use bevy::math::Affine3A;
use bevy::prelude::*;
use jacobian_ik::{Chain, IkError, Solver};

use crate::structure::{JointSeen, NO_SLOT};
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

/// The target an effector reaches for: of the targets naming it, the lowest entity.
#[derive(Reflect, Clone, Copy, Debug, PartialEq)]
#[reflect(Debug, PartialEq)]
pub(crate) struct Claim {
    /// The target used.
    pub(crate) target: Entity,
    /// Its rotation weight ([`IkTarget::with_rotation`](crate::IkTarget::with_rotation)).
    pub(crate) rotation_weight: f32,
    /// Its [`IkTarget::angle_tolerance`](crate::IkTarget::angle_tolerance).
    pub(crate) angle_tolerance: Option<f32>,
    /// Its [`IkTarget::pole`](crate::IkTarget::pole).
    pub(crate) pole: Option<Entity>,
    /// Its [`IkTarget::rest_pull`](crate::IkTarget::rest_pull).
    pub(crate) rest_pull: f32,
    /// How many targets name the effector (more than one is warned about).
    pub(crate) count: u32,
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

/// What the systems keep per chain from one step to the next and hand each other within a step;
/// private, added with every [`IkChain`].
///
/// This is the per-chain state a step streams through, so it holds only what a step reads or
/// writes of a chain kept from the last step: the target in the chain's space, where the last
/// solve left the effector, the cached inverse of the frame above the chain, what decides
/// whether the chain is rebuilt, and a few flags (192 bytes; the component's table column is one
/// contiguous array of these). What only a rebuild, a change of target or a chain with a
/// rotation goal or a preference needs is in [`ChainCold`], a component of its own, which a step
/// of a plain chain does not read.
///
/// Reflected for inspectors to read. The plugin writes it without marking it changed, so a
/// change tick on it is an edit from outside: the chain's next preparation forgets this state
/// and its [`ChainCold`] and rebuilds the chain from the hierarchy, so an edit cannot break a
/// step.
#[derive(Component, Reflect, Default, Debug, Clone)]
#[reflect(Component, Default, Debug)]
pub(crate) struct ChainState {
    /// The inverse of [`IkChain::parent_to_world`] (not finite for a singular parent).
    pub(crate) world_to_parent: Affine3A,
    /// The target in the chain parent's space, when there is one this step.
    pub(crate) target_local: Option<Vec3>,
    /// Where the last solve left the effector (chain parent space), while the chain is kept and
    /// its angles are the ones that solve wrote.
    pub(crate) effector_local: Option<Vec3>,
    /// The structure generation the chain was last built in, if that build succeeded (see
    /// `structure`): while it is current, the chain is not rebuilt.
    pub(crate) built: Option<u64>,
    /// The entity above the top joint, whose world transform places the chain.
    pub(crate) above: Option<Entity>,
    /// The target entity, while the chain is [`plain`](Self::plain).
    pub(crate) plain_target: Option<Entity>,
    /// The parent's scale when it is uniform (then world distances are that times the
    /// solver's); `None` for a non-uniform one.
    pub(crate) uniform_scale: Option<f32>,
    /// Each joint's slot in the solved values (see `structure::JointValues`), as last built.
    pub(crate) slots: Vec<u32>,
    /// Whether `world_to_parent` and `uniform_scale` are those of `parent_to_world`.
    pub(crate) parent_cached: bool,
    /// Whether the last solve moved the angles (they must be written back).
    pub(crate) solved: bool,
    /// Some entity on the path could be where another chain joins this one (see `rebuild`).
    pub(crate) may_share: bool,
    /// This step's target asks for a rotation ([`ChainCold::target_rotation`] is set).
    pub(crate) rotation_goal: bool,
    /// The effector hangs directly on the last joint (nothing in between whose `Transform`
    /// could change unseen); only such chains are kept between steps.
    pub(crate) direct: bool,
    /// `above` had no parent when the chain was last placed (then its `Transform` alone
    /// places the chain, and while that is unchanged the chain stays where it was).
    pub(crate) above_alone: bool,
    /// The chain fits the solver's SIMD lanes ([`Chain::fits_lanes`]), as last built.
    pub(crate) lanes: bool,
    /// Left by `prepare_chains` for the grouping this step (see `solving::Deferred`).
    pub(crate) deferred: bool,
    /// As last prepared, the chain was a plain one: enabled, in the fixed pass, sharing no
    /// joint, with no problem, reaching for the position (no rotation, no pole, no rest pull)
    /// of one target, `plain_target`. While it is also kept and the targets are as they were,
    /// a step reads nothing else of it (see `prepare::prepare_chains`).
    pub(crate) plain: bool,
}

/// The per-chain state a step of a kept, plain chain does not read (see [`ChainState`]); private,
/// added with every [`IkChain`]. Reflected for inspectors to read, and an edit from outside is
/// undone as [`ChainState`]'s is.
#[derive(Component, Reflect, Default, Clone)]
#[reflect(Component, Default, Debug)]
pub(crate) struct ChainCold {
    /// The chain's own solver, for the solves that do not go through a task's lanes (made at
    /// the first such solve; boxed, as it is large). Scratch buffers and settings copied in
    /// before each solve: not reflected.
    #[reflect(ignore)]
    pub(crate) solver: Option<Box<Solver>>,
    /// The target used when several name this effector, once warned about.
    pub(crate) warned_shared: Option<Entity>,
    /// The effector's rotation in the last joint's frame (its "hand frame").
    pub(crate) effector_rotation: Quat,
    /// The target's world rotation, when its [`IkTarget`](crate::IkTarget) asks for one.
    pub(crate) target_rotation: Option<Quat>,
    /// [`IkTarget::rotation_weight`](crate::IkTarget::rotation_weight) of this step's target.
    pub(crate) rotation_weight: f32,
    /// [`IkTarget::angle_tolerance`](crate::IkTarget::angle_tolerance) of this step's target.
    pub(crate) angle_tolerance: Option<f32>,
    /// The pole (in the chain parent's space) and rest pull of this step's target.
    pub(crate) preference: jacobian_ik::Preference,
    /// The effector's `Transform` when the chain was last built.
    pub(crate) tip_seen: Transform,
    /// The target this effector reaches for, as last worked out (see `TargetClaims`).
    pub(crate) claim: Option<Claim>,
}

impl core::fmt::Debug for ChainCold {
    /// Every field but the solver's scratch buffers (as reflection shows it).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ChainCold")
            .field("warned_shared", &self.warned_shared)
            .field("effector_rotation", &self.effector_rotation)
            .field("target_rotation", &self.target_rotation)
            .field("rotation_weight", &self.rotation_weight)
            .field("angle_tolerance", &self.angle_tolerance)
            .field("preference", &self.preference)
            .field("tip_seen", &self.tip_seen)
            .field("claim", &self.claim)
            .finish()
    }
}

impl ChainState {
    /// Forgets this state and `cold` (after an edit from outside the plugin): the chain is
    /// rebuilt from the hierarchy and takes its target's claim again at its next preparation.
    /// The chain's own solver is kept (its buffers).
    pub(crate) fn forget(&mut self, cold: &mut ChainCold) {
        *self = Self::default();
        *cold = ChainCold {
            solver: cold.solver.take(),
            ..ChainCold::default()
        };
    }

    /// This step's target rotation (`None`: a position goal).
    pub(crate) fn set_target_rotation(&mut self, cold: &mut ChainCold, rotation: Option<Quat>) {
        cold.target_rotation = rotation;
        self.rotation_goal = rotation.is_some();
    }

    /// Whether the chain may be solved together with others (see `groups`): it may share
    /// joints, or it reaches for a rotation.
    pub(crate) fn groupable(&self) -> bool {
        self.may_share || self.rotation_goal
    }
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

/// The world position of an entity (a target, a pole), from its `Transform` and parent: at the
/// top of its hierarchy, its translation (what [`placed_in_world`]'s would be, to the bit).
pub(crate) fn position_in_world(
    hierarchy: &Placement,
    transform: &Transform,
    parent: Option<&ChildOf>,
) -> Result<Vec3, ChainProblem> {
    Ok(match parent {
        None => transform.translation,
        Some(_) => Vec3::from(placed_in_world(hierarchy, transform, parent)?.translation),
    })
}

/// The world transform of an entity (the one above a chain's top joint, a target), from its
/// `Transform` and parent.
pub(crate) fn placed_in_world(
    hierarchy: &Placement,
    transform: &Transform,
    parent: Option<&ChildOf>,
) -> Result<Affine3A, ChainProblem> {
    Ok(match parent.map(ChildOf::parent) {
        Some(up) => world_affine(hierarchy, up)? * transform.compute_affine(),
        None => transform.compute_affine(),
    })
}

impl IkChain {
    /// Stages the chain's solved angles for the joints' write pass.
    pub(crate) fn stage<P: crate::solve::pass::Pass>(
        &self,
        state: &ChainState,
        values: &mut crate::structure::JointValues<P>,
    ) {
        values.stage(&state.slots, &self.chain);
    }

    /// Stages the chain's solved angles from a parallel task; its balls' rotations, which need
    /// the values to themselves, go to `balls`, for later.
    pub(crate) fn stage_shared<P: crate::solve::pass::Pass>(
        &self,
        state: &ChainState,
        values: &crate::structure::JointValues<P>,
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
            Some((_, (transform, next, ..))) => placed_in_world(placement, transform, next)?,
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
                placed_in_world(placement, &transform, next)?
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
