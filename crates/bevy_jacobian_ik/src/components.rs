//! The components a game puts on its entities, and the report the solver leaves on them.

use bevy::ecs::lifecycle::HookContext;
use bevy::ecs::world::DeferredWorld;
use bevy::prelude::*;
use jacobian_ik::{Method, SolverSettings, StopReason};

use crate::IkChain;

/// A revolute joint on a bone entity: the bone turns about [`axis`](Self::axis) by
/// [`angle`](Self::angle), on top of the rotation it had when the joint was added (its rest pose).
///
/// Bones are ordinary entities in a [`ChildOf`] hierarchy. The plugin owns the rotation of a
/// joint's [`Transform`]: every step it writes `rest * Quat::from_axis_angle(axis, angle)` there,
/// so to pose a joint by hand (forward kinematics) set [`angle`](Self::angle), not the
/// `Transform`. The translation stays the game's: it is the bone from the parent joint to this
/// one, and changing it at run time changes the bone's length for the solver too.
///
/// Joints should have unit scale (glTF rigs do); a scale on the chain's ancestors is fine.
///
/// # Example
/// ```
/// use bevy::prelude::*;
/// use bevy_jacobian_ik::prelude::*;
///
/// let mut world = World::new();
/// // An elbow one unit along its parent's +X, bending about +Z, at most ±2 rad.
/// let elbow = world
///     .spawn((Joint::new(Vec3::Z).with_limits(-2.0, 2.0), Transform::from_xyz(1.0, 0.0, 0.0)))
///     .id();
/// assert_eq!(world.get::<Joint>(elbow).unwrap().rest, Quat::IDENTITY);
/// ```
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq)]
#[require(Transform, JointPose, crate::structure::JointSeen)]
#[component(on_add = capture_rest_pose)]
pub struct Joint {
    /// Unit rotation axis in the bone's rest frame.
    pub axis: Vec3,
    /// Current angle about [`axis`](Self::axis) in radians, measured from the rest pose. The
    /// solver writes it; set it yourself to pose the joint without IK.
    pub angle: f32,
    /// Optional bounds on [`angle`](Self::angle). The solver holds a joint at its limit and
    /// lets the others make up for it; it never steps past one.
    pub limits: Option<JointLimits>,
    /// How readily the solver turns this joint relative to the others: `1` (default), `0`
    /// frozen, `0.25` stiff. See [`jacobian_ik::Joint::weight`].
    pub weight: f32,
    /// The bone's rotation relative to its parent at angle 0. Captured from the entity's
    /// `Transform` when the joint is added.
    pub rest: Quat,
}

impl Default for Joint {
    fn default() -> Self {
        Self::new(Vec3::Z)
    }
}

impl Joint {
    /// A joint turning about `axis` (normalized here, in `f64` so that any finite non-zero axis
    /// keeps its direction; a zero or non-finite axis becomes +Z).
    #[must_use]
    pub fn new(axis: Vec3) -> Self {
        Self {
            axis: axis
                .as_dvec3()
                .try_normalize()
                .map_or(Vec3::Z, |a| a.as_vec3()),
            angle: 0.0,
            limits: None,
            weight: 1.0,
            rest: Quat::IDENTITY,
        }
    }

    /// This joint with an initial angle (radians).
    #[must_use]
    pub fn with_angle(mut self, angle: f32) -> Self {
        self.angle = angle;
        self
    }

    /// This joint limited to `min..=max` radians.
    #[must_use]
    pub fn with_limits(mut self, min: f32, max: f32) -> Self {
        self.limits = Some(JointLimits { min, max });
        self
    }

    /// This joint with a mobility weight (`0` freezes it).
    #[must_use]
    pub fn with_weight(mut self, weight: f32) -> Self {
        self.weight = weight;
        self
    }

    /// The bone's rotation relative to its parent at the current angle.
    #[inline]
    #[must_use]
    pub fn rotation(&self) -> Quat {
        // The same rotation the solver computes, so what is shown is what was solved.
        self.to_solver(Vec3::ZERO).local_rotation()
    }

    /// The same joint in the solver's terms, for a bone at `offset` from its parent.
    #[must_use]
    pub fn to_solver(&self, offset: Vec3) -> jacobian_ik::Joint {
        jacobian_ik::Joint {
            offset,
            rest: self.rest,
            axis: self.axis,
            angle: self.angle,
            limits: self
                .limits
                .map(|l| jacobian_ik::AngleLimits::new(l.min, l.max)),
            weight: self.weight,
        }
    }
}

fn capture_rest_pose(mut world: DeferredWorld, context: HookContext) {
    let rotation = world
        .get::<Transform>(context.entity)
        .map_or(Quat::IDENTITY, |t| t.rotation);
    if let Some(mut joint) = world.get_mut::<Joint>(context.entity) {
        joint.rest = rotation;
    }
    if let Some(mut pose) = world.get_mut::<JointPose>(context.entity) {
        *pose = JointPose {
            previous: rotation,
            current: rotation,
        };
    }
}

/// Inclusive bounds on a [`Joint`]'s angle, radians from the rest pose.
#[derive(Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct JointLimits {
    /// The smallest angle.
    pub min: f32,
    /// The largest angle.
    pub max: f32,
}

/// The joint's rotation after the last two solver steps, which rendering interpolates between.
///
/// Added with every [`Joint`]; the plugin keeps it up to date.
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq)]
pub struct JointPose {
    /// Rotation after the step before the last.
    pub previous: Quat,
    /// Rotation after the last step: what the fixed schedule sees in the `Transform`.
    pub current: Quat,
}

impl Default for JointPose {
    fn default() -> Self {
        Self {
            previous: Quat::IDENTITY,
            current: Quat::IDENTITY,
        }
    }
}

/// Marks the tip of a chain: the point that reaches for an [`IkTarget`].
///
/// Put it on an entity below the last joint (usually a child of the last bone, translated to the
/// bone's tip). The chain is the joints among its ancestors: the first ancestor with a [`Joint`]
/// and every consecutive ancestor with one above it, up to
/// [`max_joints`](Self::max_joints). Entities without a `Joint` between the effector and the
/// first joint are part of the last bone; one between two joints ends the chain.
///
/// The chain follows the hierarchy: bones can be re-parented, lengthened or removed, joints added
/// or changed at run time. The plugin notices such edits and rebuilds the chain in the next step;
/// a chain nothing touched is kept from the step before (its angles are the ones it wrote).
///
/// **Several effectors on one skeleton**: when the chains of effectors that have targets share
/// joints (two arms on one torso, with `max_joints` reaching down into the torso), they are solved
/// together, as one task with a stacked Jacobian: the shared joints find the compromise that
/// serves all of them, weighted by [`weight`](Self::weight), instead of the last chain solved
/// winning. Such a group solves with the [`IkSettings`] of its lowest effector entity.
///
/// The effector entity's own rotation (and that of entities between it and the last joint) is
/// the "hand frame" that an orientation target ([`IkTarget::with_rotation`]) aligns with the
/// target entity's rotation.
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq)]
#[require(Transform, IkSettings, IkReport, IkChain)]
pub struct IkEffector {
    /// Use at most this many joints above the effector (`None`: all of them). Useful when the
    /// arm hangs on a spine whose bones are joints too.
    pub max_joints: Option<u32>,
    /// How much this effector's target counts when it shares joints with other effectors and not
    /// all targets can be met: `1` by default, `0` ignored. A chain of its own is unaffected.
    pub weight: f32,
}

impl Default for IkEffector {
    fn default() -> Self {
        Self {
            max_joints: None,
            weight: 1.0,
        }
    }
}

impl IkEffector {
    /// An effector using at most `max_joints` joints above it.
    #[must_use]
    pub fn with_max_joints(mut self, max_joints: u32) -> Self {
        self.max_joints = Some(max_joints);
        self
    }

    /// This effector with a weight against the effectors it shares joints with.
    #[must_use]
    pub fn with_weight(mut self, weight: f32) -> Self {
        self.weight = weight;
        self
    }
}

/// Which update rule a chain solves with.
#[derive(Reflect, Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[reflect(Debug, PartialEq, Default)]
pub enum IkMethod {
    /// `Δθ = α Jᵀe` with `α = ⟨e, JJᵀe⟩ / ⟨JJᵀe, JJᵀe⟩`: cheap, converges linearly.
    JacobianTranspose,
    /// `Δθ = Jᵀ(JJᵀ + λ²I)⁻¹e`: few iterations, smooth near singular poses.
    #[default]
    DampedLeastSquares,
    /// Damped least squares with `λ` (up to [`IkSettings::damping`]) only near singular poses,
    /// where the smallest singular value drops below [`IkSettings::singular_threshold`].
    AdaptiveDampedLeastSquares,
    /// Selectively damped least squares (Buss & Kim 2005): each singular direction damped by how
    /// far it would swing the effector; nothing to tune.
    SelectivelyDampedLeastSquares,
    /// The pseudo-inverse: undamped, for comparison (jitters near singular poses).
    PseudoInverse,
}

impl IkMethod {
    /// Every method, in the order a settings menu would list them.
    pub const ALL: [IkMethod; 5] = [
        IkMethod::DampedLeastSquares,
        IkMethod::AdaptiveDampedLeastSquares,
        IkMethod::SelectivelyDampedLeastSquares,
        IkMethod::JacobianTranspose,
        IkMethod::PseudoInverse,
    ];

    /// The solver core's method.
    #[must_use]
    pub fn to_solver(self) -> Method {
        match self {
            IkMethod::JacobianTranspose => Method::JacobianTranspose,
            IkMethod::DampedLeastSquares => Method::DampedLeastSquares,
            IkMethod::AdaptiveDampedLeastSquares => Method::AdaptiveDampedLeastSquares,
            IkMethod::SelectivelyDampedLeastSquares => Method::SelectivelyDampedLeastSquares,
            IkMethod::PseudoInverse => Method::PseudoInverse,
        }
    }

    /// A short human name ("damped least squares", …).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            IkMethod::JacobianTranspose => "Jacobian transpose",
            IkMethod::DampedLeastSquares => "damped least squares",
            IkMethod::AdaptiveDampedLeastSquares => "adaptive damped least squares",
            IkMethod::SelectivelyDampedLeastSquares => "selectively damped least squares",
            IkMethod::PseudoInverse => "pseudo-inverse",
        }
    }
}

/// How a chain is solved: put it on the [`IkEffector`] entity (it comes with a default).
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq)]
pub struct IkSettings {
    /// The update rule.
    pub method: IkMethod,
    /// `λ` for damped least squares (`λ_max` for the adaptive kind), in length units of the
    /// chain's parent (the entity above the top joint): world units unless that parent is
    /// scaled.
    pub damping: f32,
    /// `ε` for [`IkMethod::AdaptiveDampedLeastSquares`]: damping sets in when the Jacobian's
    /// smallest singular value is below it (same length units as [`damping`](Self::damping)).
    pub singular_threshold: f32,
    /// Iterations per solver step (per fixed update). Each step warm-starts from the last pose,
    /// so a moving target is tracked over several steps.
    pub iterations: u32,
    /// Stop iterating once the effector is this close to the target, in the chain parent's length
    /// units like [`damping`](Self::damping). [`IkReport::error`] is always in world units.
    pub tolerance: f32,
    /// No joint turns more than this many radians in one iteration.
    pub max_angle_step: f32,
    /// Clamp the error vector to this length per iteration (`f32::INFINITY`: off).
    pub max_error_step: f32,
    /// Whether the chain solves at all. Off, its joints keep their angles (and still follow
    /// [`Joint::angle`] when it is set by hand).
    pub enabled: bool,
}

impl Default for IkSettings {
    fn default() -> Self {
        Self {
            method: IkMethod::DampedLeastSquares,
            damping: 0.1,
            singular_threshold: 0.25,
            iterations: 10,
            tolerance: 1e-3,
            max_angle_step: 0.5,
            max_error_step: f32::INFINITY,
            enabled: true,
        }
    }
}

impl IkSettings {
    /// The same settings for the solver core.
    #[must_use]
    pub fn to_solver(&self) -> SolverSettings {
        SolverSettings {
            method: self.method.to_solver(),
            damping: self.damping,
            singular_threshold: self.singular_threshold,
            max_iterations: self.iterations,
            tolerance: self.tolerance,
            max_error_step: self.max_error_step,
            max_angle_step: self.max_angle_step,
        }
    }
}

/// Makes this entity's world position the goal of an [`IkEffector`]: put it on any gameplay
/// entity (a ball, the player, a door knob); wherever it moves, the chain follows.
///
/// If several targets name the same effector, the one on the lowest [`Entity`] is used and a
/// warning is logged once. When the target entity is despawned the chain keeps its last pose.
///
/// By default only the position counts. [`with_rotation`](Self::with_rotation) asks the effector
/// to match the target entity's world rotation too (a hand grabbing a handle the right way up).
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Debug, PartialEq)]
#[require(Transform)]
pub struct IkTarget {
    /// The effector that reaches for this entity.
    pub effector: Entity,
    /// `0` (default): position only. Above 0, the effector's rotation should match this entity's
    /// world rotation too, and one radian of misalignment counts like this many length units
    /// (of the chain parent's space, like [`IkSettings::tolerance`]) of distance. It also sets the
    /// angular tolerance: `tolerance / rotation_weight` radians.
    pub rotation_weight: f32,
}

impl IkTarget {
    /// A position-only target for `effector`.
    #[must_use]
    pub fn new(effector: Entity) -> Self {
        Self {
            effector,
            rotation_weight: 0.0,
        }
    }

    /// This target asking for the entity's rotation too, a radian weighing like `weight` units
    /// of distance (`1.0` is a good start for human-sized rigs).
    #[must_use]
    pub fn with_rotation(mut self, weight: f32) -> Self {
        self.rotation_weight = weight;
        self
    }
}

/// What the last solver step did for a chain; on every [`IkEffector`].
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq)]
pub struct IkReport {
    /// The outcome.
    pub status: IkStatus,
    /// Iterations the last step took.
    pub iterations: u32,
    /// Distance from the effector to the target after the last step (world units), or NaN when
    /// there was nothing to measure.
    pub error: f32,
    /// Angle between the effector's and the target's rotation after the last step (radians),
    /// for an orientation target ([`IkTarget::with_rotation`]); NaN otherwise.
    pub rotation_error: f32,
    /// Number of joints in the chain.
    pub joints: u32,
    /// Solver steps run since the chain appeared.
    pub steps: u64,
}

impl Default for IkReport {
    fn default() -> Self {
        Self {
            status: IkStatus::NoTarget,
            iterations: 0,
            error: f32::NAN,
            rotation_error: f32::NAN,
            joints: 0,
            steps: 0,
        }
    }
}

impl IkReport {
    /// Whether the effector is within tolerance of its target.
    #[must_use]
    pub fn converged(&self) -> bool {
        self.status == IkStatus::Converged
    }
}

/// The outcome of a chain's last solver step.
#[derive(Reflect, Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[reflect(Debug, PartialEq)]
pub enum IkStatus {
    /// Within tolerance of the target.
    Converged,
    /// Still approaching; the next step continues from here.
    Solving,
    /// The target is out of reach; the chain is stretched toward it.
    Unreachable,
    /// Stuck short of the target (joint limits, axes that cannot reach it).
    Stalled,
    /// No [`IkTarget`] names this effector (or it was despawned): the pose is kept.
    NoTarget,
    /// [`IkSettings::enabled`] is off.
    Disabled,
    /// The chain could not be solved (no joints, a non-finite target, a broken hierarchy, bad
    /// settings): the pose is kept and a warning was logged once.
    Invalid,
}

impl From<StopReason> for IkStatus {
    fn from(stop: StopReason) -> Self {
        match stop {
            StopReason::Converged => IkStatus::Converged,
            StopReason::IterationBudget => IkStatus::Solving,
            StopReason::Stalled => IkStatus::Stalled,
            StopReason::Unreachable => IkStatus::Unreachable,
        }
    }
}
