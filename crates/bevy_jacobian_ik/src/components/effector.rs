//! The components on a chain's tip and on its target: [`IkEffector`], its [`IkSettings`],
//! [`IkReport`] and, over an animation, [`IkLayer`]; and the [`IkTarget`] on a gameplay entity.

use bevy::prelude::*;
use jacobian_ik::{Method, SolverSettings};

use super::IkReport;
#[cfg(doc)]
use super::IkStatus;

/// Layers a chain's IK over whatever else poses its bones (Bevy's `AnimationPlayer`, a
/// procedural system): put it on the [`IkEffector`].
///
/// Such a chain is solved once per rendered frame, in `PostUpdate` after Bevy's animation
/// ([`AnimationSystems`](bevy::app::AnimationSystems)) and before transform propagation,
/// instead of in the plugin's fixed schedule. Each joint's base is the rotation the animation
/// gave its bone that frame (see [`JointLayer`]); the IK's turn goes on top, warm-started from
/// the last frame's, and is written every frame, so no frame shows the animation alone and
/// nothing drifts. The world above the chain and the target are read after the animation too,
/// so the [`IkReport`] measures the pose that is drawn that frame.
///
/// [`weight`](Self::weight) blends the IK in: `0` draws the animated pose exactly (bit for bit),
/// `1` the solved pose, anything between the slerp of each joint from one to the other (the
/// report then describes the blended pose, and the solve's own outcome is
/// [`IkReport::solved`]). A chain without a
/// target, or disabled, draws the animation. [`fade_to`](Self::fade_to) moves the weight over
/// time; removing the component hands the bones back to the fixed-schedule solve.
///
/// ```
/// use bevy::prelude::*;
/// use bevy_jacobian_ik::prelude::*;
///
/// let mut layer = IkLayer::default();
/// assert_eq!(layer.weight, 1.0);
/// layer.fade_to(0.0, 0.5); // out over half a second
/// ```
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq)]
#[require(IkEffector)]
pub struct IkLayer {
    /// How much of the IK is drawn over the animation, in `[0, 1]` (clamped when applied).
    pub weight: f32,
    /// A fade in progress: the weight moves toward it every frame.
    pub fade: Option<IkFade>,
}

/// A change of [`IkLayer::weight`] over time.
#[derive(Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct IkFade {
    /// The weight the fade ends at.
    pub to: f32,
    /// How fast the weight moves toward it, per second (of `Time<Virtual>`).
    pub per_second: f32,
}

impl Default for IkLayer {
    /// Full IK over the animation.
    fn default() -> Self {
        Self::new(1.0)
    }
}

impl IkLayer {
    /// A layer drawing `weight` of the IK over the animation.
    #[must_use]
    pub fn new(weight: f32) -> Self {
        Self { weight, fade: None }
    }

    /// Moves the weight to `weight` linearly over `seconds` (at once when `seconds` is not
    /// positive).
    pub fn fade_to(&mut self, weight: f32, seconds: f32) {
        let weight = weight.clamp(0.0, 1.0);
        if seconds > 0.0 && seconds.is_finite() {
            let per_second = (weight - self.weight).abs() / seconds;
            self.fade = Some(IkFade {
                to: weight,
                per_second,
            });
        } else {
            self.weight = weight;
            self.fade = None;
        }
    }

    /// Advances a fade by `seconds`.
    pub fn advance(&mut self, seconds: f32) {
        let Some(fade) = self.fade else {
            return;
        };
        let step = fade.per_second * seconds;
        if !(step.is_finite()) || (fade.to - self.weight).abs() <= step {
            self.weight = fade.to;
            self.fade = None;
        } else {
            self.weight += step.copysign(fade.to - self.weight);
        }
    }

    /// The weight as drawn: clamped to `[0, 1]`, `0` when not finite.
    #[must_use]
    pub fn drawn_weight(&self) -> f32 {
        if self.weight.is_finite() {
            self.weight.clamp(0.0, 1.0)
        } else {
            0.0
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
///
/// It brings [`IkSettings`] and an [`IkReport`]; in an app with
/// [`IkPlugin`](crate::IkPlugin) also an [`IkChain`](crate::IkChain), what the solver saw.
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq)]
#[require(Transform, IkSettings, IkReport)]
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

/// How a chain is solved: put it on the [`IkEffector`] entity (it comes with a default).
///
/// The solver's own [`SolverSettings`] (its fields read and write through `Deref`), whose
/// lengths are in the units of the chain's parent (the entity above the top joint: world units
/// unless that parent is scaled), plus whether the chain solves at all.
/// [`max_iterations`](SolverSettings::max_iterations) is the budget of one step (one fixed
/// update): each step warm-starts from the last pose, so a moving target is tracked over several
/// steps. [`IkReport::error`] is always in world units.
///
/// ```
/// use bevy_jacobian_ik::prelude::*;
///
/// let mut settings = IkSettings::from(Method::JacobianTranspose).with_max_iterations(50);
/// settings.tolerance = 1e-4;
/// assert_eq!(settings.solver.tolerance, 1e-4);
/// ```
#[derive(Component, Reflect, Debug, Clone, Copy, PartialEq, Deref, DerefMut)]
#[reflect(Component, Default, Debug, PartialEq)]
pub struct IkSettings {
    /// Method, damping, iteration budget per step, tolerance and per-iteration clamps.
    #[deref]
    pub solver: SolverSettings,
    /// Whether the chain solves at all. Off, its joints keep their angles (and still follow
    /// the joint's angle when it is set by hand).
    pub enabled: bool,
    /// The most any joint of the chain turns in a second (radians), or `None` (default): no
    /// limit. Each step the solved pose is approached at that rate from the last
    /// ([`Joint::turned_toward`](jacobian_ik::Joint::turned_toward)), so a target that jumps is
    /// followed at a bounded speed instead of in a snap; while it holds the chain back the
    /// report says [`IkStatus::SpeedLimited`]. On a chain layered over an animation it bounds
    /// the IK's own turn over the animated pose, not the animation's motion. Chains solved alone
    /// only (not those sharing joints or reaching for a rotation).
    pub max_speed: Option<f32>,
}

impl Default for IkSettings {
    /// The solver's defaults with a game's budget and tolerance: 10 iterations per step, within
    /// a millimetre (for a metre-scale rig).
    fn default() -> Self {
        Self::new(SolverSettings {
            max_iterations: 10,
            tolerance: 1e-3,
            ..SolverSettings::default()
        })
    }
}

impl From<Method> for IkSettings {
    /// The default settings with another method.
    fn from(method: Method) -> Self {
        let mut settings = Self::default();
        settings.solver.method = method;
        settings
    }
}

impl IkSettings {
    /// Solving with `solver`, enabled.
    #[must_use]
    pub fn new(solver: SolverSettings) -> Self {
        Self {
            solver,
            enabled: true,
            max_speed: None,
        }
    }

    /// These settings with a speed limit on every joint (radians a second; see
    /// [`max_speed`](Self::max_speed)).
    #[must_use]
    pub fn with_max_speed(mut self, radians_per_second: f32) -> Self {
        self.max_speed = Some(radians_per_second);
        self
    }

    /// These settings with another method.
    #[must_use]
    pub fn with_method(mut self, method: Method) -> Self {
        self.solver.method = method;
        self
    }

    /// These settings with another damping `λ`.
    #[must_use]
    pub fn with_damping(mut self, damping: f32) -> Self {
        self.solver.damping = damping;
        self
    }

    /// These settings with another tolerance.
    #[must_use]
    pub fn with_tolerance(mut self, tolerance: f32) -> Self {
        self.solver.tolerance = tolerance;
        self
    }

    /// These settings with another iteration budget per step.
    #[must_use]
    pub fn with_max_iterations(mut self, max_iterations: u32) -> Self {
        self.solver.max_iterations = max_iterations;
        self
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
#[reflect(Component, Default, Debug, PartialEq)]
#[require(Transform)]
pub struct IkTarget {
    /// The effector that reaches for this entity.
    pub effector: Entity,
    /// `0` (default): position only. Above 0, the effector's rotation should match this entity's
    /// world rotation too, and one radian of misalignment counts like this many length units
    /// (of the chain parent's space, like [`SolverSettings::tolerance`]) of distance. Unless
    /// [`angle_tolerance`](Self::angle_tolerance) is set, it also sets the angular tolerance:
    /// `tolerance / rotation_weight` radians.
    pub rotation_weight: f32,
    /// With a rotation goal: the orientation is met when within this angle (radians) of the
    /// target's, whatever the rotation weight. `None` (default): `tolerance / rotation_weight`.
    pub angle_tolerance: Option<f32>,
    /// An entity the chain's knee or elbow bends toward (a pole), met in the null space of the
    /// reach so that it never costs the effector its target (see
    /// [`Solver::solve_preferring`](jacobian_ik::Solver::solve_preferring)): the pivot of the
    /// chain's joint farthest from both its base and its effector is pulled toward it. A chain
    /// with spare freedom (a ball shoulder and an elbow, or three shoulder hinges and an elbow)
    /// follows it; position targets on chains solved alone only. Overrides
    /// [`keep_bend`](Self::keep_bend).
    pub pole: Option<Entity>,
    /// How strongly the joints are pulled back toward rest, in the null space too: for a chain
    /// layered over an animation, toward the animated pose, so that redundant joints do not
    /// wander (`0`, default: off; up to `1`). Above 0 it overrides
    /// [`keep_bend`](Self::keep_bend).
    pub rest_pull: f32,
    /// Where there is neither a pole nor a rest pull: keep a chain's spare freedom at its rest
    /// pose's, so that the elbow or knee does not drift as the target moves (see
    /// [`Preference::keep_bend`](jacobian_ik::Preference::keep_bend)). A limb of exactly a ball
    /// and a hinge (a shoulder and an elbow, a hip and a knee) is solved in closed form, exactly,
    /// its knee on the rest pose's side; a longer limb with a ball above its knee is swung round the line from the ball to
    /// the effector toward the side its rest pose bends to, in closed form, at most 0.2 rad a
    /// step, the effector left where the solve put it; a chain of two balls or more takes a rest
    /// pull in the null space. Layered over an animation, the rest pose is the animated pose:
    /// the limb keeps the bend the animation gives it. A fixed chain keeps the bend of the pose
    /// its joints were spawned in. A limb of exactly two hinges about parallel axes (a planar
    /// limb, a finger) is solved in closed form too, onto the target's projection into its
    /// plane, bending to the rest pose's side; a lone ball is aimed by the shortest arc from
    /// its rest pose (its roll does not wander). `true` by default; other chains of hinges
    /// only are not affected (give them a pole or a rest pull).
    pub keep_bend: bool,
}

impl Default for IkTarget {
    /// A target naming no effector yet ([`Entity::PLACEHOLDER`]): set
    /// [`effector`](Self::effector) (an inspector adds components this way).
    fn default() -> Self {
        Self::new(Entity::PLACEHOLDER)
    }
}

impl IkTarget {
    /// A position-only target for `effector`.
    #[must_use]
    pub fn new(effector: Entity) -> Self {
        Self {
            effector,
            rotation_weight: 0.0,
            angle_tolerance: None,
            pole: None,
            rest_pull: 0.0,
            keep_bend: true,
        }
    }

    /// This target without [`keep_bend`](Self::keep_bend): the limb's swing goes wherever the
    /// solve's smallest steps take it.
    #[must_use]
    pub fn with_free_bend(mut self) -> Self {
        self.keep_bend = false;
        self
    }

    /// This target with a pole: the chain's bend turns toward `pole` (see
    /// [`pole`](Self::pole)).
    #[must_use]
    pub fn with_pole(mut self, pole: Entity) -> Self {
        self.pole = Some(pole);
        self
    }

    /// This target with a pull toward rest (see [`rest_pull`](Self::rest_pull)).
    #[must_use]
    pub fn with_rest_pull(mut self, pull: f32) -> Self {
        self.rest_pull = pull;
        self
    }

    /// This target asking for the entity's rotation too, a radian weighing like `weight` units
    /// of distance (`1.0` is a good start for human-sized rigs).
    #[must_use]
    pub fn with_rotation(mut self, weight: f32) -> Self {
        self.rotation_weight = weight;
        self
    }

    /// This target with an orientation tolerance of its own (radians; see
    /// [`angle_tolerance`](Self::angle_tolerance)).
    #[must_use]
    pub fn with_angle_tolerance(mut self, angle: f32) -> Self {
        self.angle_tolerance = Some(angle);
        self
    }
}
