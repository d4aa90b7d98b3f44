//! Rigs from model files: bind an IK chain to named bones of a spawned glTF scene.

use bevy::prelude::*;

use crate::{AngleLimits, IkLayer, IkSettings};

mod bind;
mod body;
mod humanoid;
mod plugin;

pub use body::{IkBody, IkBodyStatus, LimbStatus, RigLimb};
pub use humanoid::{
    CONVENTIONS, FootPlanting, HumanBone, HumanLimb, HumanoidBones, HumanoidError, IkFeet,
    IkGround, IkHumanoid, IkHumanoidStatus, IkLookAt, LimbGoal,
};
pub use plugin::IkRigPlugin;

/// One bone of an [`IkRig`]: the name of its node in the model, and how it turns.
#[derive(Reflect, Debug, Clone, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct RigJoint {
    /// The bone's [`Name`] (the glTF node name).
    pub name: String,
    /// Rotation axis, in the bone's own frame unless [`space`](Self::space) says otherwise.
    pub axis: Vec3,
    /// Optional angle limits, radians from the rest pose.
    pub limits: Option<AngleLimits>,
    /// The frame [`axis`](Self::axis) is given in.
    pub space: AxisSpace,
    /// A hinge about [`axis`](Self::axis), or a ball joint.
    pub kind: RigJointKind,
}

/// How a [`RigJoint`]'s bone turns.
#[derive(Reflect, Debug, Clone, Copy, PartialEq, Default)]
#[reflect(Debug, PartialEq, Default)]
pub enum RigJointKind {
    /// About [`RigJoint::axis`], within [`RigJoint::limits`].
    #[default]
    Hinge,
    /// Three rotational degrees of freedom (a [`Joint::ball`]): [`RigJoint::axis`] is the twist
    /// axis, or, left zero, the direction from the bone to the next bone of the chain (or to
    /// the effector), found at binding; [`RigJoint::limits`] is the twist range about it.
    Ball {
        /// The half-angle of the cone the bone stays in, radians from its rest direction.
        swing: Option<f32>,
    },
}

/// The frame a [`RigJoint`]'s axis is given in.
#[derive(Reflect, Debug, Clone, Copy, PartialEq, Eq, Default)]
#[reflect(Debug, PartialEq, Default)]
pub enum AxisSpace {
    /// The bone's own frame at rest (the frame the [`Joint`] turns in). A model file's bone
    /// frames are whatever its author's tool left, so this is rarely a round axis.
    #[default]
    Bone,
    /// The model's frame: the frame of the entity holding the [`IkRig`], at the model file's rest
    /// pose (each node's transform in the file, whatever an animation has done to the bones by
    /// the time the rig binds; for a hierarchy spawned by hand, its pose when the rig binds).
    /// Converted once, at binding, into the bone's frame.
    Model,
}

impl RigJoint {
    /// A bone named `name` turning about `axis`.
    #[must_use]
    pub fn new(name: impl Into<String>, axis: Vec3) -> Self {
        Self {
            name: name.into(),
            axis,
            limits: None,
            space: AxisSpace::Bone,
            kind: RigJointKind::Hinge,
        }
    }

    /// A bone named `name` as a ball joint (a shoulder, a hip): three rotational degrees of
    /// freedom, twisting about the direction to the next bone of the chain.
    #[must_use]
    pub fn ball(name: impl Into<String>) -> Self {
        Self {
            kind: RigJointKind::Ball { swing: None },
            ..Self::new(name, Vec3::ZERO)
        }
    }

    /// This ball joint with a swing cone of half-angle `max` radians (a hinge is returned as
    /// it is).
    #[must_use]
    pub fn with_swing(mut self, max: f32) -> Self {
        if let RigJointKind::Ball { swing } = &mut self.kind {
            *swing = Some(max);
        }
        self
    }

    /// A bone named `name` turning about `axis` given in the model's frame (world up, say,
    /// for a hip that turns the leg about the vertical), whatever the bone's own frame is.
    #[must_use]
    pub fn in_model_space(name: impl Into<String>, axis: Vec3) -> Self {
        Self {
            space: AxisSpace::Model,
            ..Self::new(name, axis)
        }
    }

    /// This bone limited to `min..=max` radians.
    #[must_use]
    pub fn with_limits(mut self, min: f32, max: f32) -> Self {
        self.limits = Some(AngleLimits::new(min, max));
        self
    }

    /// What is wrong with this bone's description, if anything: a zero or non-finite axis, or
    /// limits that are not finite with `min <= max`.
    fn problem(&self) -> Option<&'static str> {
        // In f64: a finite axis with huge components still has a direction.
        let ball = matches!(self.kind, RigJointKind::Ball { .. });
        if self.axis.as_dvec3().try_normalize().is_none() && !(ball && self.axis == Vec3::ZERO) {
            return Some("its axis is zero or not finite");
        }
        if let RigJointKind::Ball { swing: Some(cone) } = self.kind
            && !(0.0..=std::f32::consts::PI).contains(&cone)
        {
            return Some("its swing cone is not between 0 and π");
        }
        match self.limits {
            Some(l) if !(l.min.is_finite() && l.max.is_finite() && l.min <= l.max) => {
                Some("its limits are not finite with min <= max")
            }
            _ => None,
        }
    }
}

/// Turns named bones below this entity into an IK chain once they exist: each one in
/// [`joints`](Self::joints) gets a [`Joint`], the node named [`effector`](Self::effector) gets an
/// [`IkEffector`] with [`settings`](Self::settings). Put it next to the [`WorldAssetRoot`] that
/// spawns the model; the skinned mesh then follows the IK through Bevy's own GPU skinning.
///
/// What happened is in [`IkRigStatus`]; problems (a missing or broken file, a model without a
/// skin, names that are not there) are logged once and the app keeps running.
///
/// # Example
/// ```no_run
/// use bevy::prelude::*;
/// use bevy::world_serialization::WorldAssetRoot;
/// use bevy_jacobian_ik::prelude::*;
///
/// fn spawn(mut commands: Commands, assets: Res<AssetServer>) {
///     commands.spawn((
///         WorldAssetRoot(assets.load(GltfAssetLabel::Scene(0).from_asset("arm.glb"))),
///         IkRig::new(
///             [
///                 RigJoint::new("base", Vec3::Y),
///                 RigJoint::new("shoulder", Vec3::Z),
///                 RigJoint::new("elbow", Vec3::Z),
///                 RigJoint::new("wrist", Vec3::Z),
///             ],
///             "tip",
///         ),
///     ));
/// }
/// ```
#[derive(Component, Reflect, Debug, Clone, PartialEq, Default)]
#[reflect(Component, Default, Debug, PartialEq)]
#[require(IkRigStatus)]
pub struct IkRig {
    /// The chain's bones, from the top of the chain to the last one.
    pub joints: Vec<RigJoint>,
    /// The node at the tip of the last bone.
    pub effector: String,
    /// Solver settings for the chain.
    pub settings: IkSettings,
    /// Layer the chain over the model's animation, with this [`IkLayer`] (see there): the
    /// effector gets it when the rig binds.
    pub layer: Option<IkLayer>,
    /// Where the effector point is in the frame of the [`effector`](Self::effector) node: zero
    /// for the node itself. Otherwise (a palm ahead of the wrist bone, a sole under the ankle)
    /// the [`IkEffector`] goes on a new child entity of that node, at this offset; the node may
    /// then be the chain's last joint.
    pub effector_offset: Vec3,
}

impl IkRig {
    /// A rig with default settings.
    #[must_use]
    pub fn new(joints: impl IntoIterator<Item = RigJoint>, effector: impl Into<String>) -> Self {
        Self {
            joints: joints.into_iter().collect(),
            effector: effector.into(),
            settings: IkSettings::default(),
            layer: None,
            effector_offset: Vec3::ZERO,
        }
    }

    /// This rig with its effector point at `offset` in the effector node's frame (see
    /// [`effector_offset`](Self::effector_offset)).
    #[must_use]
    pub fn with_effector_offset(mut self, offset: Vec3) -> Self {
        self.effector_offset = offset;
        self
    }

    /// This rig layered over the model's animation at blend weight `weight` (an animated
    /// character: see [`IkLayer`]).
    #[must_use]
    pub fn over_animation(mut self, weight: f32) -> Self {
        self.layer = Some(IkLayer::new(weight));
        self
    }
}

/// Where an [`IkRig`] stands.
#[derive(Component, Reflect, Debug, Clone, PartialEq, Default)]
#[reflect(Component, Default, Debug, PartialEq)]
pub enum IkRigStatus {
    /// The model is still loading or spawning.
    #[default]
    Waiting,
    /// The bones are joints now.
    Bound {
        /// The joint entities, in the rig's order.
        joints: Vec<Entity>,
        /// The effector entity: point an [`IkTarget`](crate::IkTarget) at it.
        effector: Entity,
    },
    /// The rig cannot be bound; the message says why (it was also logged).
    Failed(RigError),
}

impl IkRigStatus {
    /// The effector entity once the rig is bound.
    #[must_use]
    pub fn effector(&self) -> Option<Entity> {
        match self {
            IkRigStatus::Bound { effector, .. } => Some(*effector),
            _ => None,
        }
    }
}

/// Why an [`IkRig`] could not be bound.
#[derive(Reflect, Debug, Clone, PartialEq, thiserror::Error)]
#[reflect(Debug, PartialEq)]
pub enum RigError {
    /// The model file could not be loaded: missing, not glTF, or broken.
    #[error("the model could not be loaded: {0}")]
    LoadFailed(String),
    /// The model has no bone (node) of this name.
    #[error(
        "the model has no node named {name:?}{}; to fix this, use the names of its bones (as they appear in Blender's outliner; Bevy names unnamed nodes GltfNode0, GltfNode1, …)",
        closest_names(.closest)
    )]
    MissingBone {
        /// The name the rig asked for.
        name: String,
        /// The names in the model nearest to it (fewest edits, case aside), best first, at
        /// most three.
        closest: Vec<String>,
    },
    /// The rig lists one bone twice.
    #[error(
        "the rig lists the bone {0:?} twice; each RigJoint turns a bone of its own about one axis"
    )]
    RepeatedBone(String),
    /// The named bones do not form one chain, parent before child.
    #[error(
        "{child:?} is not below {parent:?}; list the rig's bones from the top of the chain down"
    )]
    NotAChain {
        /// The bone that should be the ancestor.
        parent: String,
        /// The bone that should be below it.
        child: String,
    },
    /// A bone of the rig has an unusable description.
    #[error("the rig's bone {name:?} is unusable: {reason}")]
    InvalidJoint {
        /// The bone's name.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The rig lists no bones, so nothing could move.
    #[error("the rig lists no bones; give it at least one RigJoint")]
    NoJoints,
    /// No skinned mesh in the model uses these bones, so IK would move nothing visible.
    #[error("the model has no skin over the rig's bones (a glTF without a skin, or other bones)")]
    NoSkin,
}

fn closest_names(closest: &[String]) -> String {
    if closest.is_empty() {
        return String::new();
    }
    let list: Vec<String> = closest.iter().map(|n| format!("{n:?}")).collect();
    format!(" (the nearest names it has: {})", list.join(", "))
}

/// The (at most three) names nearest to `name` among `names`, by edit distance ignoring case.
fn nearest_names<'a>(name: &str, names: impl Iterator<Item = &'a str>) -> Vec<String> {
    let wanted = name.to_lowercase();
    fewest_edits(names, |n| strsim::levenshtein(&wanted, &n.to_lowercase()))
}

/// The (at most three) of `names` with the fewest `edits`, best first.
fn fewest_edits<'a>(
    names: impl Iterator<Item = &'a str>,
    edits: impl Fn(&str) -> usize,
) -> Vec<String> {
    let mut scored: Vec<(usize, &str)> = names.map(|n| (edits(n), n)).collect();
    scored.sort_unstable();
    scored.dedup_by(|a, b| a.1 == b.1);
    scored
        .into_iter()
        .take(3)
        .map(|(_, n)| n.to_owned())
        .collect()
}

/// A loader's message without the backtrace Bevy's errors carry (with `RUST_BACKTRACE` set):
/// its lines up to the first frame (`   1: some::function`) or backtrace heading after the first.
fn without_backtrace(message: &str) -> String {
    let frame = |line: &str| {
        let line = line.trim_start();
        let digits = line.bytes().take_while(u8::is_ascii_digit).count();
        (digits > 0 && line[digits..].starts_with(": "))
            || line.to_lowercase().contains("backtrace")
    };
    // The first line is the message itself, whatever it says.
    let mut lines = message.lines();
    let kept: Vec<&str> = lines
        .next()
        .into_iter()
        .chain(lines.take_while(|line| !frame(line)))
        .collect();
    kept.join("\n").trim_end().to_owned()
}
