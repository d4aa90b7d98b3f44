//! What the plugin keeps per chain from one step to the next besides [`IkChain`](crate::IkChain):
//! the per-step record a step streams through ([`ChainState`]) and the rest ([`ChainCold`]).

use bevy::math::Affine3A;
use bevy::prelude::*;
use jacobian_ik::Solver;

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
    /// Its [`IkTarget::keep_bend`](crate::IkTarget::keep_bend).
    pub(crate) keep_bend: bool,
    /// How many targets name the effector (more than one is warned about).
    pub(crate) count: u32,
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
    /// Built anew this step and not yet taken over an animated pose (see
    /// `layer::activate_layers`): its joints may not be layered yet.
    pub(crate) fresh: bool,
    /// Frames in a row the level of detail left this layered chain out of the solve (see
    /// `lod::ration_chains`).
    pub(crate) waited: u32,
    /// This frame's rank under the level of detail's budget (see `lod::ration_chains`).
    pub(crate) rank: f32,
    /// The chain resumed after the level of detail skipped it and has not caught up with its
    /// solve yet: each solve turns its joints toward the solved pose at a bounded speed (see
    /// `solving::RESUME_TURN`).
    pub(crate) easing: bool,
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
